//! Rotor model, Eq. (A14), a plus layout, and its exact inverse.
//!
//! f_t = b ΣΩᵢ², τ_x = b l (Ω3² − Ω1²), τ_y = b l (Ω4² − Ω2²),
//! τ_z = d (Ω2² + Ω4² − Ω1² − Ω3²).

use super::{Vehicle, Wrench};

/// Four rotor speeds Ω1..Ω4 [rad/s].
pub type RotorSpeeds = [f64; 4];

/// Eq. (A14): thrust and torques from the squared rotor speeds.
#[inline]
pub fn mix(v: &Vehicle, omega_sq: &[f64; 4]) -> Wrench {
    let [w1, w2, w3, w4] = *omega_sq;
    Wrench {
        ft: v.b * (w1 + w2 + w3 + w4),
        tau: [
            v.b * v.l * (w3 - w1),
            v.b * v.l * (w4 - w2),
            v.d * (w2 + w4 - w1 - w3),
        ],
    }
}

/// The exact inverse of Eq. (A14): the squared rotor speeds Ωᵢ² that produce
/// `w`. They may come out negative when `w` is not physically realisable.
#[inline]
pub fn unmix(v: &Vehicle, w: &Wrench) -> [f64; 4] {
    let a = w.ft / (4.0 * v.b);
    let bx = w.tau[0] / (2.0 * v.b * v.l);
    let by = w.tau[1] / (2.0 * v.b * v.l);
    let c = w.tau[2] / (4.0 * v.d);
    [a - bx - c, a - by + c, a + bx - c, a + by + c]
}

/// Rotor speeds from squared speeds, clamped to `[lo, hi]`; a negative square
/// gives speed 0 (then `lo`).
#[inline]
pub fn speeds_from_squares(sq: &[f64; 4], lo: f64, hi: f64) -> RotorSpeeds {
    let mut out = [0.0; 4];
    for i in 0..4 {
        out[i] = sq[i].max(0.0).sqrt().clamp(lo, hi);
    }
    out
}

/// Net rotor speed Ω1 − Ω2 + Ω3 − Ω4 of the gyroscopic sum (A12).
#[inline]
pub fn net_speed(omega: &RotorSpeeds) -> f64 {
    omega[0] - omega[1] + omega[2] - omega[3]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let v = Vehicle::paper();
        let w = Wrench {
            ft: 11.3,
            tau: [0.05, -0.02, 0.003],
        };
        let back = mix(&v, &unmix(&v, &w));
        assert!((back.ft - w.ft).abs() < 1e-12);
        for k in 0..3 {
            assert!((back.tau[k] - w.tau[k]).abs() < 1e-14);
        }
        let sq = [30000.0, 31000.0, 29000.0, 30500.0];
        let again = unmix(&v, &mix(&v, &sq));
        for k in 0..4 {
            assert!((again[k] - sq[k]).abs() < 1e-8);
        }
    }

    #[test]
    fn hover_speeds_are_equal() {
        let v = Vehicle::paper();
        let sq = unmix(
            &v,
            &Wrench {
                ft: v.m * v.g,
                tau: [0.0; 3],
            },
        );
        let omega = speeds_from_squares(&sq, 0.0, f64::INFINITY);
        for w in omega {
            assert!((w - v.hover_rotor_speed()).abs() < 1e-9);
        }
    }
}
