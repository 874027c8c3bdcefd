//! The paper's data, typed once: the tables of Section 4 (Tables 2–8 and the
//! switching instants of Table 13) and the other printed figures that
//! `rotorsync reproduce` checks (the consensus bounds of Section 4.1, the
//! ramp slope of 4.3, the disturbance step of 4.6, the offsets of Table 11).
//!
//! Every value is written exactly as printed (the same decimal literal, so
//! the same `f64`). The constructors that give the defaults —
//! [`Vehicle::paper`](crate::model::Vehicle::paper),
//! [`IadrcParams::paper_altitude`](crate::control::IadrcParams::paper_altitude) and
//! its siblings, [`NlpidParams::paper_x`](crate::control::nlpid::NlpidParams::paper_x),
//! [`ItdParams::paper`](crate::control::itd::ItdParams::paper) and
//! [`ConsensusGains::paper`](crate::control::ConsensusGains::paper) — read
//! them from here, and so do the tests and the reproduction report.
//!
//! Where the printed table cannot be used literally, the resolution is
//! applied by the consumer and listed in `docs/paper-deviations.md`; the
//! values here stay as printed. Two tables carry a correction of a plain
//! typo, noted on the constant: Table 7's second "K_z1" is K_z2 (deviation
//! 14), and Table 11's follower-1 ρ_x (deviation 18).

use crate::channel::PerChannel;
use crate::control::ConsensusGains;
use crate::control::gain::NonlinearGain;
use crate::control::nlpid::NlpidParams;
use crate::model::Vehicle;

// ------------------------------------------------------------ Table 2

/// Table 2, the quadrotor model parameters (the same for every agent):
/// I_xx = I_yy = 8.5532·10⁻³ kg·m², I_zz = 1.476·10⁻² kg·m², g = 9.81 m/s²,
/// m = 0.964 kg, b = 7.66·10⁻⁵ N·s², d = 5.63·10⁻⁶ N·m·s², l = 0.22 m.
///
/// The fields the paper leaves out are its own choices: the gyroscopic
/// moments (A12) are neglected (`J_p = 0`), and it sets no rotor limits, no
/// motor lag and no airframe drag.
pub const VEHICLE: Vehicle = Vehicle {
    m: 0.964,
    g: 9.81,
    ixx: 8.5532e-3,
    iyy: 8.5532e-3,
    izz: 1.476e-2,
    b: 7.66e-5,
    d: 5.63e-6,
    l: 0.22,
    jp: 0.0,
    omega_min: None,
    omega_max: None,
    motor_tau: None,
    drag_linear: [0.0; 3],
    drag_quadratic: [0.0; 3],
};

// ------------------------------------------------------- Tables 3 – 5

/// One value per IADRC channel of the leader, in the column order of
/// Tables 3 and 5: altitude ("z"), roll φ, pitch θ, yaw ψ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IadrcChannels<T> {
    /// Altitude h = −z (the tables' "z" column), input thrust f_t.
    pub altitude: T,
    /// Roll φ, input τx.
    pub roll: T,
    /// Pitch θ, input τy.
    pub pitch: T,
    /// Yaw ψ, input τz.
    pub yaw: T,
}

/// One column of Table 3: the LESO of one channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LesoColumn {
    /// Observer bandwidth ω0 [rad/s].
    pub omega0: f64,
    /// The tabulated b0 (read as an inertia-like estimate, deviation 5).
    pub b0: f64,
}

/// Table 3, the leader's LESO parameters (ω0, b0) per channel.
pub const LESO: IadrcChannels<LesoColumn> = IadrcChannels {
    altitude: LesoColumn {
        omega0: 300.0,
        b0: 0.5,
    },
    roll: LesoColumn {
        omega0: 861.36,
        b0: 0.0041,
    },
    pitch: LesoColumn {
        omega0: 671.76,
        b0: 0.005,
    },
    yaw: LesoColumn {
        omega0: 749.05,
        b0: 0.0047,
    },
};

/// Table 4, the leader's ITD parameters, the same for the four channels, in
/// the printed row order `[α, β, γ, R]` (Eq. 20).
pub const ITD: [f64; 4] = [0.9789, 2.7936, 16.7728, 26.5005];

/// Table 5, the leader's NLPD parameters (Eq. 22) per channel, each column in
/// the printed row order `[k11, k12, k21, k22, μ1, μ2, α1, α2]`: term 1 acts
/// on the error, term 2 on its derivative.
pub const NLPD: IadrcChannels<[f64; 8]> = IadrcChannels {
    altitude: [
        32.4800, 11.4360, 9.0756, 0.1518, 0.2814, 0.4234, 0.9684, 0.9580,
    ],
    roll: [
        5.6390, 0.0764, 0.7495, 0.0471, 0.0763, 0.5997, 0.9591, 0.9547,
    ],
    pitch: [
        0.51080, 0.0390, 0.0660, 0.0666, 0.5191, 0.7747, 0.9574, 1.0034,
    ],
    yaw: [
        0.6993, 0.2109, 0.2415, 0.1024, 0.1272, 0.3760, 0.9741, 0.9417,
    ],
};

// ------------------------------------------------------------ Table 6

/// Table 6, x column: the leader's NLPID of the x position loop (Eq. 17).
/// Term 1 = error (`k11, k12, μ1, α1`), term 2 = its derivative, term 3 = its
/// integral.
pub const NLPID_X: NlpidParams = NlpidParams {
    p: NonlinearGain::new(3.0735, 0.5674, 0.1214, 0.9106),
    d: NonlinearGain::new(6.0204, 2.0076, 0.9859, 0.9999),
    i: NonlinearGain::new(2.2409e-4, 5.5135e-7, 0.7656, 0.9140),
};

/// Table 6, y column: the leader's NLPID of the y position loop (Eq. 17).
pub const NLPID_Y: NlpidParams = NlpidParams {
    p: NonlinearGain::new(2.3046, 0.1108, 0.1057, 0.9101),
    d: NonlinearGain::new(4.5269, 2.0040, 0.9744, 0.9994),
    i: NonlinearGain::new(2.3828e-4, 6.8046e-7, 0.6008, 0.9137),
};

// ------------------------------------------------------------ Table 7

/// Table 7, the followers' consensus gains found by the paper's GA
/// (Eqs. 25–26, 29, 32). The table prints "K_z1" twice; the second is
/// K_z2 = 427.2904 (deviation 14). The paper's altitude law has no gravity
/// feed-forward.
pub const CONSENSUS_GAINS: ConsensusGains = ConsensusGains {
    k_x: 4.0259,
    K_x: 0.9798,
    k_y: 3.9732,
    K_y: 1.0631,
    K_z1: 14169.9808,
    K_z2: 427.2904,
    K_psi1: 13.8067,
    K_psi2: 0.5709,
    gravity_feedforward: false,
};

/// Table 7's eight gains in the table's order (k_x, K_x, k_y, K_y, K_z1,
/// K_z2, K_ψ1, K_ψ2), the order of `ConsensusGains::as_array` and of the
/// parameters of `scenarios/paper/tune.toml`.
pub const CONSENSUS_GAINS_IN_ORDER: [f64; 8] = [
    CONSENSUS_GAINS.k_x,
    CONSENSUS_GAINS.K_x,
    CONSENSUS_GAINS.k_y,
    CONSENSUS_GAINS.K_y,
    CONSENSUS_GAINS.K_z1,
    CONSENSUS_GAINS.K_z2,
    CONSENSUS_GAINS.K_psi1,
    CONSENSUS_GAINS.K_psi2,
];

// ------------------------------------------------------------ Table 8

/// Table 8, the IAE of each pairwise error of the tuning case with the
/// Table 7 gains, as printed: one row per channel (x, y, "z" = altitude h,
/// ψ), each `[L−F1, L−F2, F1−F2]` (the columns ITAE1–ITAE3; the paper's
/// "ITAE = ∫|e|dt" is the IAE, deviation 24).
///
/// The altitude row (0.839) contradicts the linear analysis of the same
/// gains, which gives a few hundredths: it cannot be matched (PAPER-NOTES,
/// deviation 25).
pub const TUNING_CASE_IAE: PerChannel<[f64; 3]> = PerChannel([
    [1.076761, 1.009015, 1.879853],
    [1.203705, 1.177282, 2.106002],
    [0.838854, 0.838702, 0.001418],
    [0.005238, 0.005962, 0.001104],
]);

/// Table 8, the printed OPI of the tuning case with the Table 7 gains
/// (Eq. 33: the mean of the twelve IAE values of [`TUNING_CASE_IAE`]).
pub const TUNING_CASE_OPI: f64 = 0.845325;

/// [`TUNING_CASE_IAE`] transposed to one row per pair `[x, y, h, ψ]`: the
/// layout of `Metrics::iae_table` and of `metrics::opi::opi`'s input.
pub const fn tuning_case_iae_by_pair() -> [[f64; 4]; 3] {
    let t = TUNING_CASE_IAE.0;
    let mut out = [[0.0; 4]; 3];
    let mut p = 0;
    while p < 3 {
        let mut c = 0;
        while c < 4 {
            out[p][c] = t[c][p];
            c += 1;
        }
        p += 1;
    }
    out
}

// ------------------------------------------- printed figures of Section 4

/// Section 4.1: "less than 4 s" to reach consensus in x and y [s].
pub const CONSENSUS_TIME_XY: f64 = 4.0;

/// Section 4.1: "less than 0.5 s" to reach consensus in altitude and ψ [s].
pub const CONSENSUS_TIME_ALTITUDE_PSI: f64 = 0.5;

/// Section 4.3 (and 4.6): slope of the leader's x and y ramps [m/s].
pub const RAMP_SLOPE: f64 = 0.01;

/// Section 4.3 (and 4.6): start of the leader's x and y ramps [s].
pub const RAMP_START: f64 = 10.0;

/// Section 4.6: the step of f_wz on the leader [N] (positive pushes down,
/// deviation 23) …
pub const DISTURBANCE_FWZ: f64 = 100.0;

/// … applied from this time on [s].
pub const DISTURBANCE_FWZ_AT: f64 = 50.0;

/// Table 10: start of the leader's helix in x and y [s].
pub const HELIX_START: f64 = 25.0;

/// Table 11 read as a rotation R(θ_L) of fixed offsets `[ρ_x, ρ_y]`, for
/// follower 1 and follower 2: (−1, +1) and (−1, −1). Follower 1's printed
/// ρ_x = −cosθ_L + sinθ_L is a typo for −cosθ_L − sinθ_L (deviation 18).
pub const HELIX_OFFSETS: [[f64; 2]; 2] = [[-1.0, 1.0], [-1.0, -1.0]];

/// Table 13: the instants [s] at which the formation switches (the steps
/// u(t − 25), u(t − 50), u(t − 75)), giving four intervals up to Table 12's
/// t_f.
pub const SWITCHING_INSTANTS: [f64; 3] = [25.0, 50.0, 75.0];

/// Table 12: the final time of the switching test [s].
pub const SWITCHING_T_FINAL: f64 = 100.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table8_transposed_keeps_every_value() {
        let by_pair = tuning_case_iae_by_pair();
        for (c, row) in TUNING_CASE_IAE.0.iter().enumerate() {
            for (p, v) in row.iter().enumerate() {
                assert_eq!(by_pair[p][c].to_bits(), v.to_bits());
            }
        }
    }

    #[test]
    fn table7_in_order_matches_the_gains() {
        assert_eq!(CONSENSUS_GAINS.as_array(), CONSENSUS_GAINS_IN_ORDER);
    }
}
