//! Formation offsets ρ (Eqs. 26, 29, 32 and Tables 11, 13).
//!
//! Each agent carries offsets ρ_x, ρ_y, ρ_h (altitude, up-positive) and ρ_ψ,
//! each a number or a formula of t. In a leader frame the x–y offsets are
//! rotated by a heading angle θ_L: `ρ = R(θ_L)·(ρ_x, ρ_y)`, which is Table 11
//! for offsets (−1, +1) and (−1, −1).

pub mod layout;

use crate::signal::Formula;
use serde::{Deserialize, Serialize};

/// Frame in which the x–y offsets are written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FormationFrame {
    /// Offsets are inertial (Sections 4.2, 4.3, 4.5).
    #[default]
    Inertial,
    /// Rotated by the leader's yaw ψ_L.
    LeaderYaw,
    /// Rotated by the leader's velocity heading atan2(ẏ_L, ẋ_L) (held when
    /// the leader is nearly still).
    LeaderVelocity,
    /// Rotated by the leader's polar angle atan2(y_L, x_L) (Table 11; the
    /// printed tan⁻¹(y/x) flips by 180° when x_L changes sign, see
    /// `docs/paper-deviations.md`).
    LeaderPolar,
    /// Table 11 literally: θ_L = atan(y_L/x_L).
    LeaderPolarPrinted,
}

/// How the offsets enter the consensus sum.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FormationLaw {
    /// Σⱼ ℓᵢⱼ[(κᵢ − ρᵢ) − (κⱼ − ρⱼ)]: each agent's offset on its own side (PAPER-NOTES).
    #[default]
    Intended,
    /// Σⱼ ℓᵢⱼ(κᵢ − κⱼ − ρᵢ) as printed: since Laplacian rows sum to zero, ρ drops out.
    Printed,
}

/// One agent's offsets as formulas of time.
#[derive(Clone, Debug, PartialEq)]
pub struct Offsets {
    /// ρ_x [m].
    pub x: Formula,
    /// ρ_y [m].
    pub y: Formula,
    /// ρ_h [m], altitude (up-positive).
    pub altitude: Formula,
    /// ρ_ψ [rad].
    pub psi: Formula,
}

impl Default for Offsets {
    fn default() -> Self {
        Offsets {
            x: Formula::constant(0.0),
            y: Formula::constant(0.0),
            altitude: Formula::constant(0.0),
            psi: Formula::constant(0.0),
        }
    }
}

impl Offsets {
    /// Whether every offset is identically zero.
    pub fn is_zero(&self) -> bool {
        [&self.x, &self.y, &self.altitude, &self.psi]
            .iter()
            .all(|f| f.as_constant() == Some(0.0))
    }

    /// Offsets `[x, y, h, ψ]` at time `t` with the x–y part rotated by `heading`.
    #[inline]
    pub fn eval(&self, t: f64, heading: f64) -> [f64; 4] {
        self.eval_rotated(t, heading.sin_cos())
    }

    /// [`Offsets::eval`] with the heading given as its `(sin, cos)` (taken
    /// once for a whole team: the same numbers).
    #[inline]
    pub fn eval_rotated(&self, t: f64, (s, c): (f64, f64)) -> [f64; 4] {
        let (a, b) = (self.x.eval(t), self.y.eval(t));
        [
            c * a - s * b,
            s * a + c * b,
            self.altitude.eval(t),
            self.psi.eval(t),
        ]
    }
}

/// Below this distance from the origin [m] the polar angle of the leader is
/// held at its last value (it is undefined at the origin, and noise there
/// would spin the formation).
pub const POLAR_MIN_RADIUS: f64 = 0.05;

/// Tracks the heading angle θ_L of a leader frame from the leader's state.
#[derive(Clone, Copy, Debug)]
pub struct HeadingTracker {
    frame: FormationFrame,
    last: f64,
}

impl HeadingTracker {
    /// Starts with heading 0.
    pub fn new(frame: FormationFrame) -> Self {
        HeadingTracker { frame, last: 0.0 }
    }

    /// Heading for the leader's position `(x, y)`, inertial velocity `(vx, vy)`
    /// and yaw `psi`.
    #[inline]
    pub fn update(&mut self, x: f64, y: f64, vx: f64, vy: f64, psi: f64) -> f64 {
        let h = match self.frame {
            FormationFrame::Inertial => 0.0,
            FormationFrame::LeaderYaw => psi,
            FormationFrame::LeaderVelocity => {
                if vx.hypot(vy) > 1e-3 {
                    vy.atan2(vx)
                } else {
                    self.last
                }
            }
            // The polar angle is undefined at the origin: hold it there.
            FormationFrame::LeaderPolar | FormationFrame::LeaderPolarPrinted
                if x.hypot(y) < POLAR_MIN_RADIUS =>
            {
                self.last
            }
            FormationFrame::LeaderPolar => y.atan2(x),
            FormationFrame::LeaderPolarPrinted => (y / x).atan(),
        };
        self.last = h;
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leader_frame_rotation_is_table_11() {
        let f1 = Offsets {
            x: Formula::constant(-1.0),
            y: Formula::constant(1.0),
            ..Offsets::default()
        };
        let f2 = Offsets {
            x: Formula::constant(-1.0),
            y: Formula::constant(-1.0),
            ..Offsets::default()
        };
        for th in [0.0, 0.4, 1.3, 2.9, -2.0] {
            let (s, c) = f64::sin_cos(th);
            let r1 = f1.eval(0.0, th);
            let r2 = f2.eval(0.0, th);
            // Table 11 with follower 1's ρ_x typo corrected: −cos − sin.
            assert!((r1[0] - (-c - s)).abs() < 1e-12);
            assert!((r1[1] - (c - s)).abs() < 1e-12);
            assert!((r2[0] - (-c + s)).abs() < 1e-12);
            assert!((r2[1] - (-c - s)).abs() < 1e-12);
        }
    }

    #[test]
    fn polar_printed_flips() {
        let mut a = HeadingTracker::new(FormationFrame::LeaderPolar);
        let mut b = HeadingTracker::new(FormationFrame::LeaderPolarPrinted);
        let (x, y) = (-1.0, 0.1);
        let ha = a.update(x, y, 0.0, 0.0, 0.0);
        let hb = b.update(x, y, 0.0, 0.0, 0.0);
        assert!(((ha - hb).abs() - std::f64::consts::PI).abs() < 1e-12);
    }
}
