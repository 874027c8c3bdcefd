//! Aerodynamic drag of the airframe: how the air's velocity (mean wind and
//! gusts, [`super::turbulence`]) becomes a force in Eq. (1).
//!
//! With `v_r` the velocity of the vehicle relative to the air in the body
//! frame, `v_r = [u v w] − R(φ,θ,ψ)ᵀ·w_air` (R the body-to-world rotation
//! of Eq. 1 a–c, `w_air` the air velocity in the world frame), each body
//! axis k gets
//!
//! ```text
//! f_k = −D_k·v_r,k − C_k·|v_r,k|·v_r,k
//! ```
//!
//! with `D` the linear coefficients (`drag_linear` [N·s/m]: rotor-induced
//! drag, the dominant term for a quadrotor at low speed) and `C` the
//! quadratic ones (`drag_quadratic` [N·s²/m²], ½ρ·C_d·A of each axis:
//! bluff-body drag). The force acts at the centre of mass (no torque) and
//! is added to the body-frame wind force f_w of Eq. (1). Both default to
//! 0: no drag, and Eq. (1) as printed.
//!
//! The force depends on the state, so it is evaluated at every stage of
//! the integrator; the air velocity is held over each step.

use super::turbulence::{Air, AirSpec};
use super::{EulerTrig, Vehicle, Wind};
use crate::rng::Stream;

/// The drag coefficients of one vehicle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Drag {
    /// D_x, D_y, D_z [N·s/m].
    pub linear: [f64; 3],
    /// C_x, C_y, C_z [N·s²/m²].
    pub quadratic: [f64; 3],
}

impl Drag {
    /// The coefficients of `v` (`drag_linear`, `drag_quadratic`).
    pub fn of(v: &Vehicle) -> Self {
        Drag {
            linear: v.drag_linear,
            quadratic: v.drag_quadratic,
        }
    }

    /// Whether every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.linear.iter().chain(&self.quadratic).all(|&c| c == 0.0)
    }

    /// The body-frame drag force [N] on a vehicle with body velocity
    /// `uvw` and attitude `trig` in air moving at `air` (world frame).
    #[inline(always)]
    pub(crate) fn force(&self, trig: &EulerTrig, uvw: [f64; 3], air: &[f64; 3]) -> [f64; 3] {
        let a = trig.rotate_transpose(air);
        let mut f = [0.0; 3];
        for k in 0..3 {
            let vr = uvw[k] - a[k];
            f[k] = -(self.linear[k] * vr + self.quadratic[k] * vr.abs() * vr);
        }
        f
    }

    /// `wind` with the drag force on the state `s` (trigonometry `trig`)
    /// in air moving at `air` added to its force.
    #[inline(always)]
    pub(crate) fn add_to(&self, wind: Wind, trig: &EulerTrig, s: &[f64], air: &[f64; 3]) -> Wind {
        let f = self.force(trig, [s[6], s[7], s[8]], air);
        Wind {
            force: [
                wind.force[0] + f[0],
                wind.force[1] + f[1],
                wind.force[2] + f[2],
            ],
            torque: wind.torque,
        }
    }
}

/// Drag and the air of one agent at run time: present when the vehicle
/// has drag or the agent has a `[wind]`.
pub struct Aero {
    /// The drag coefficients.
    pub drag: Drag,
    /// The air the agent flies in.
    pub air: Air,
}

impl Aero {
    /// The aerodynamics of an agent with vehicle `v` in the air `air`
    /// (steps of `dt`; its gust from `Stream::keyed(seed, "turbulence",
    /// id)`), or `None` without drag and without wind (nothing to add).
    pub fn new(v: &Vehicle, air: Option<&AirSpec>, dt: f64, seed: u64, id: &str) -> Option<Self> {
        let drag = Drag::of(v);
        if drag.is_zero() && air.is_none() {
            return None;
        }
        Some(Aero {
            drag,
            air: match air {
                Some(spec) => Air::new(spec, dt, || Stream::keyed(seed, "turbulence", id)),
                None => Air::still(),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drag_opposes_the_relative_velocity_in_every_attitude() {
        let d = Drag {
            linear: [0.3, 0.3, 0.3],
            quadratic: [0.0; 3],
        };
        // Isotropic linear drag: the world-frame force is −D (v − w_air)
        // whatever the attitude.
        let s = [0.0, 0.0, 0.0, 0.2, -0.3, 1.1, 1.0, -2.0, 0.5, 0.0, 0.0, 0.0];
        let trig = EulerTrig::of(&s);
        let air = [3.0, 1.0, -0.5];
        let fb = d.force(&trig, [s[6], s[7], s[8]], &air);
        let fw = super::super::inertial_velocity(&[
            0.0, 0.0, 0.0, s[3], s[4], s[5], fb[0], fb[1], fb[2],
        ]);
        let v = super::super::inertial_velocity(&s);
        for k in 0..3 {
            assert!((fw[k] + 0.3 * (v[k] - air[k])).abs() < 1e-12, "{k}: {fw:?}");
        }
        // Quadratic: −C |v_r| v_r per body axis.
        let q = Drag {
            linear: [0.0; 3],
            quadratic: [0.1, 0.2, 0.3],
        };
        let level = EulerTrig::of(&[0.0; 6]);
        let f = q.force(&level, [2.0, -1.0, 0.0], &[0.0, 1.0, 3.0]);
        assert_eq!(f, [-0.1 * 4.0, 0.2 * 4.0, 0.3 * 9.0]);
    }

    #[test]
    fn no_drag_and_no_wind_is_nothing_to_add() {
        let v = Vehicle::paper();
        assert!(Aero::new(&v, None, 0.001, 0, "L").is_none());
        let spec = AirSpec {
            mean: [1.0, 0.0, 0.0],
            dryden: None,
        };
        assert!(Aero::new(&v, Some(&spec), 0.001, 0, "L").is_some());
    }
}
