//! Flight control: the paper's building blocks (NLPID, NLPD, LESO, ITD,
//! IADRC; Sections 3.1–3.2), the leader's cascade (Figure 4) and the
//! followers' consensus laws (Sections 3.3–3.4, Figure 6).

pub mod gain;
pub mod iadrc;
pub mod itd;
pub mod leso;
pub mod nlpid;

pub mod controller;
pub mod registry;

// The controller kinds: one module each, and one line each in the list below.
pub mod follower;
pub mod leader;
pub mod open_loop;

registry::controllers! {
    OpenLoop(OpenLoopConfig),
    Leader(LeaderConfig),
    Follower(FollowerConfig),
}

pub use controller::{BuildContext, Command, Controller, Idle, OwnView, TeamView};
pub use follower::{ConsensusGains, Follower, FollowerConfig};
pub use gain::NonlinearGain;
pub use iadrc::ControlError;
pub use iadrc::{Iadrc, IadrcParams};
pub use leader::{Leader, LeaderConfig};
pub use nlpid::{Nlpid, NlpidParams};
pub use open_loop::{OpenLoop, OpenLoopConfig};
pub use registry::{ControllerConfig, ParseContext};

use serde::{Deserialize, Serialize};

/// Optional actuator and command limits (off by default: the paper has none).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandLimits {
    /// Largest commanded |φ_d|, |θ_d| [deg].
    pub max_tilt_deg: Option<f64>,
    /// Thrust range `[min, max]` [N]; the saturated value is fed back to the observer.
    pub thrust: Option<[f64; 2]>,
    /// Largest |τ_x|, |τ_y|, |τ_z| [N·m].
    pub torque: Option<[f64; 3]>,
}

impl CommandLimits {
    /// Checks that the limits make sense; the first problem, naming its field.
    pub fn validate(&self) -> Result<(), LimitsError> {
        if let Some(t) = self.max_tilt_deg
            && !(t > 0.0 && t < 90.0)
        {
            return Err(LimitsError::MaxTilt(t));
        }
        if let Some([lo, hi]) = self.thrust
            && !(lo.is_finite() && hi.is_finite() && lo < hi)
        {
            return Err(LimitsError::Thrust(lo, hi));
        }
        if let Some(t) = self.torque
            && !t.iter().all(|v| v.is_finite() && *v > 0.0)
        {
            return Err(LimitsError::Torque(t));
        }
        Ok(())
    }

    /// Clamps a thrust command.
    #[inline]
    pub fn clamp_thrust(&self, ft: f64) -> f64 {
        match self.thrust {
            Some([lo, hi]) => ft.clamp(lo, hi),
            None => ft,
        }
    }

    /// Clamps a torque command about axis `k`.
    #[inline]
    pub fn clamp_torque(&self, k: usize, tau: f64) -> f64 {
        match self.torque {
            Some(t) => tau.clamp(-t[k], t[k]),
            None => tau,
        }
    }
}

/// Why [`CommandLimits::validate`] refuses limits: the field (by its key in
/// a scenario file, see [`LimitsError::field`]) and the reason.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum LimitsError {
    /// `max_tilt_deg` outside (0, 90).
    #[error("must be in (0, 90), got {0}")]
    MaxTilt(f64),
    /// `thrust = [min, max]` with min not below max (or not finite).
    #[error("needs min < max, got [{0}, {1}]")]
    Thrust(f64, f64),
    /// A `torque` limit that is not positive and finite.
    #[error("limits must be positive, got {0:?}")]
    Torque([f64; 3]),
}

impl LimitsError {
    /// Key of the refused limit in a `limits` table.
    pub fn field(&self) -> &'static str {
        match self {
            LimitsError::MaxTilt(_) => "max_tilt_deg",
            LimitsError::Thrust(..) => "thrust",
            LimitsError::Torque(_) => "torque",
        }
    }
}

/// Inverse of Eq. (2) in the down-z frame: desired roll and pitch that turn
/// the virtual accelerations `(U_x, U_y)` into thrust direction at yaw ψ, with
/// the thrust taken as `m·g` (PAPER-NOTES: follower thrust transients are
/// huge): φ_d = asin[(U_y cψ − U_x sψ)/g], θ_d = asin[−(U_x cψ + U_y sψ)/(g cφ_d)].
/// Arguments of asin are clamped to [−1, 1]; `max_tilt` [rad] clamps the result.
#[inline]
pub fn tilt_from_acceleration(ux: f64, uy: f64, psi: f64, g: f64, max_tilt: f64) -> (f64, f64) {
    leader::tilt_from_acceleration_sc(ux, uy, crate::math::sin_cos(psi), g, max_tilt)
}

/// One agent's view of the team at a control instant, per channel
/// `[x, y, h, ψ]`: positions, rates (ẋ, ẏ, ḣ inertial; body r for ψ as in
/// Eq. 32) and formation offsets ρ.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ChannelSample {
    /// x, y, h = −z [m], ψ [rad].
    pub q: [f64; 4],
    /// ẋ, ẏ, ḣ [m/s], r [rad/s].
    pub qd: [f64; 4],
    /// ρ_x, ρ_y, ρ_h [m], ρ_ψ [rad].
    pub rho: [f64; 4],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_inverts_eq2() {
        // Eq. (2) with f_t = m g: ẍ = −g[sφ sψ + cφ cψ sθ], ÿ = −g[cφ sψ sθ − cψ sφ].
        let g = 9.81;
        for (ux, uy, psi) in [(0.5, -0.3, 0.0), (-1.0, 0.7, 0.8), (0.2, 0.2, -2.0)] {
            let (phi, th) = tilt_from_acceleration(ux, uy, psi, g, 1.5);
            let (sp, cp) = f64::sin_cos(phi);
            let (st, _) = f64::sin_cos(th);
            let (ss, cs) = f64::sin_cos(psi);
            let ax = -g * (sp * ss + cp * cs * st);
            let ay = -g * (cp * ss * st - cs * sp);
            assert!((ax - ux).abs() < 1e-9, "{ax} {ux}");
            assert!((ay - uy).abs() < 1e-9, "{ay} {uy}");
        }
    }
}
