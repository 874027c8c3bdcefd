//! Names and indices of the 12 states of Eq. (1), in the paper's order.

/// State names in the order of the state vector: positions (inertial, z down),
/// ZYX Euler angles, body velocities, body rates.
pub const STATE_NAMES: [&str; 12] = [
    "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
];

/// Index of each state in the 12-vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(usize)]
pub enum StateIndex {
    /// Inertial x [m].
    X = 0,
    /// Inertial y [m].
    Y,
    /// Inertial z [m], pointing down.
    Z,
    /// Roll φ [rad].
    Phi,
    /// Pitch θ [rad].
    Theta,
    /// Yaw ψ [rad].
    Psi,
    /// Body velocity u [m/s].
    U,
    /// Body velocity v [m/s].
    V,
    /// Body velocity w [m/s].
    W,
    /// Body rate p [rad/s].
    P,
    /// Body rate q [rad/s].
    Q,
    /// Body rate r [rad/s].
    R,
}

/// Looks a state up by its name (`"phi"`, `"u"`, …).
pub fn state_index(name: &str) -> Option<usize> {
    STATE_NAMES.iter().position(|n| *n == name)
}

/// The integrated state of one agent: the 12 rigid-body states of Eq. (1)
/// followed by the four rotor speeds Ω1..Ω4 [rad/s] (dynamic only with a
/// motor lag; otherwise the last commanded speeds, kept for the trace).
pub type AgentState = [f64; 16];
