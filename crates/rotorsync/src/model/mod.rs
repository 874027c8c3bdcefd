//! The plant: the full nonlinear 6-DoF quadrotor model of the paper.
//!
//! * [`Vehicle`] holds the physical parameters (Table 2 as defaults) and the
//!   options beyond the paper (rotor-speed limits, first-order motor lag,
//!   gyroscopic moments).
//! * [`rigid_body_derivatives`] is Eq. (1) / (A15) exactly as printed, plus the
//!   optional gyroscopic moments of Eq. (A12).
//! * [`rotor`] is the rotor model of Eq. (A14) and its exact inverse.
//! * Beyond the paper: [`drag`] (airframe drag, coefficients in
//!   [`Vehicle`]), [`turbulence`] (mean wind and Dryden gusts) and
//!   [`sensors`] (what an agent measures of itself).
//!
//! Frames: the inertial z axis points **down** (hover needs `f_t = m·g`), the
//! thrust acts along −z_body, velocities `u v w` and rates `p q r` are in the
//! body frame, angles are ZYX Euler angles. Altitude is `h = −z`.

pub mod drag;
pub mod rotor;
pub mod sensors;
pub mod state;
pub mod turbulence;
pub mod wind;

pub use rotor::{RotorSpeeds, mix, unmix};
pub use state::{AgentState, STATE_NAMES, StateIndex};

use serde::{Deserialize, Serialize};

/// Physical parameters of one quadrotor, named by the paper's symbols
/// (Table 2), plus options beyond the paper that are off by default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Total mass m [kg] (Table 2: 0.964).
    pub m: f64,
    /// Gravitational acceleration g [m/s²] (Table 2: 9.81).
    pub g: f64,
    /// Moment of inertia about body x, I_xx [kg·m²] (Table 2: 8.5532e-3).
    #[serde(rename = "Ixx")]
    pub ixx: f64,
    /// Moment of inertia about body y, I_yy [kg·m²] (Table 2: 8.5532e-3).
    #[serde(rename = "Iyy")]
    pub iyy: f64,
    /// Moment of inertia about body z, I_zz [kg·m²] (Table 2: 1.476e-2).
    #[serde(rename = "Izz")]
    pub izz: f64,
    /// Thrust coefficient b [N·s²] (Table 2: 7.66e-5), Eq. (A14).
    pub b: f64,
    /// Drag (yaw-torque) coefficient d [N·m·s²] (Table 2: 5.63e-6), Eq. (A14).
    pub d: f64,
    /// Motor-to-centre arm length l [m] (Table 2: 0.22), Eq. (A14).
    pub l: f64,
    /// Rotor inertia J_p [kg·m²] for the gyroscopic moments of Eq. (A12).
    /// 0 (the paper's choice, "small enough to be neglected") switches them off.
    #[serde(rename = "Jp")]
    pub jp: f64,
    /// Lower rotor-speed limit Ω_min [rad/s]; with `omega_max`, switches on the
    /// rotor model: commands go through the inverse mixer and are clamped.
    pub omega_min: Option<f64>,
    /// Upper rotor-speed limit Ω_max [rad/s].
    pub omega_max: Option<f64>,
    /// First-order motor time constant τ_m [s]: Ω̇ = (Ω_cmd − Ω)/τ_m.
    /// Absent: rotors reach the commanded speed at once.
    pub motor_tau: Option<f64>,
    /// Linear drag coefficients D_x, D_y, D_z per body axis [N·s/m]
    /// ([`drag`]: f = −D·v_r); 0 (the paper's model): no drag.
    #[serde(default)]
    pub drag_linear: [f64; 3],
    /// Quadratic drag coefficients C_x, C_y, C_z per body axis
    /// [N·s²/m²], ½ρ·C_d·A ([`drag`]: f = −C·|v_r|·v_r); 0: none.
    #[serde(default)]
    pub drag_quadratic: [f64; 3],
}

impl Default for Vehicle {
    fn default() -> Self {
        Self::paper()
    }
}

impl Vehicle {
    /// Table 2 of the paper ([`crate::paper::VEHICLE`]).
    pub fn paper() -> Self {
        crate::paper::VEHICLE
    }

    /// Whether commands pass through the rotor model (limits or motor lag on).
    pub fn uses_rotor_model(&self) -> bool {
        self.omega_min.is_some() || self.omega_max.is_some() || self.motor_tau.is_some()
    }

    /// Rotor speed at hover, √(m g / 4b) [rad/s] (≈ 175.7 for Table 2).
    pub fn hover_rotor_speed(&self) -> f64 {
        (self.m * self.g / (4.0 * self.b)).sqrt()
    }

    /// Checks physical sense; the first problem found, naming its field.
    pub fn validate(&self) -> Result<(), VehicleError> {
        let positive = [
            ("m", self.m),
            ("g", self.g),
            ("Ixx", self.ixx),
            ("Iyy", self.iyy),
            ("Izz", self.izz),
            ("b", self.b),
            ("d", self.d),
            ("l", self.l),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(VehicleError::NotPositive { field, value });
            }
        }
        if !(self.jp.is_finite() && self.jp >= 0.0) {
            return Err(VehicleError::Negative {
                field: "Jp",
                value: self.jp,
            });
        }
        if let Some(value) = self.omega_min
            && !(value.is_finite() && value >= 0.0)
        {
            return Err(VehicleError::Negative {
                field: "omega_min",
                value,
            });
        }
        if let Some(value) = self.omega_max
            && !(value.is_finite() && value > 0.0)
        {
            return Err(VehicleError::NotAboveZero {
                field: "omega_max",
                value,
            });
        }
        if let (Some(omega_min), Some(omega_max)) = (self.omega_min, self.omega_max)
            && omega_min >= omega_max
        {
            return Err(VehicleError::RotorRange {
                omega_min,
                omega_max,
            });
        }
        if let Some(value) = self.motor_tau
            && !(value.is_finite() && value > 0.0)
        {
            return Err(VehicleError::NotAboveZero {
                field: "motor_tau",
                value,
            });
        }
        for (field, values) in [
            ("drag_linear", self.drag_linear),
            ("drag_quadratic", self.drag_quadratic),
        ] {
            if let Some(&value) = values.iter().find(|c| !(c.is_finite() && **c >= 0.0)) {
                return Err(VehicleError::Negative { field, value });
            }
        }
        Ok(())
    }
}

/// Why [`Vehicle::validate`] refuses a vehicle: the field (by its key in a
/// scenario file, see [`VehicleError::field`]) and the reason.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum VehicleError {
    /// A parameter that must be positive and finite (m, g, inertias, b, d, l).
    #[error("must be a positive finite number, got {value}")]
    NotPositive {
        /// Key of the parameter.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter that must be finite and `>= 0` (`Jp`, `omega_min`, the
    /// drag coefficients).
    #[error("must be >= 0, got {value}")]
    Negative {
        /// Key of the parameter.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// An optional parameter that must be finite and `> 0` (`omega_max`, `motor_tau`).
    #[error("must be > 0, got {value}")]
    NotAboveZero {
        /// Key of the parameter.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// `omega_max` not above `omega_min`.
    #[error("must exceed omega_min ({omega_min}), got {omega_max}")]
    RotorRange {
        /// Lower rotor-speed limit [rad/s].
        omega_min: f64,
        /// Upper rotor-speed limit [rad/s].
        omega_max: f64,
    },
}

impl VehicleError {
    /// Key of the refused parameter, as written in a scenario file (`m`, `Ixx`, `omega_max`, …).
    pub fn field(&self) -> &'static str {
        match self {
            VehicleError::NotPositive { field, .. }
            | VehicleError::Negative { field, .. }
            | VehicleError::NotAboveZero { field, .. } => field,
            VehicleError::RotorRange { .. } => "omega_max",
        }
    }
}

/// The four plant inputs of Eq. (1): total thrust and body torques.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Total thrust f_t [N], acting along −z_body.
    pub ft: f64,
    /// Body torques τ_x, τ_y, τ_z [N·m].
    pub tau: [f64; 3],
}

/// Exogenous wind forces f_w (body frame, [N]) and torques τ_w ([N·m]) of Eq. (1).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wind {
    /// f_wx, f_wy, f_wz [N].
    pub force: [f64; 3],
    /// τ_wx, τ_wy, τ_wz [N·m].
    pub torque: [f64; 3],
}

/// Precomputed constants of [`rigid_body_derivatives`], built once per agent.
#[derive(Clone, Copy, Debug)]
pub struct PlantConstants {
    inv_m: f64,
    g: f64,
    inv_ixx: f64,
    inv_iyy: f64,
    inv_izz: f64,
    a_p: f64,
    a_q: f64,
    a_r: f64,
    jp: f64,
}

impl PlantConstants {
    /// Precomputes the inertia ratios of Eq. (1)(d–f).
    pub fn new(v: &Vehicle) -> Self {
        PlantConstants {
            inv_m: 1.0 / v.m,
            g: v.g,
            inv_ixx: 1.0 / v.ixx,
            inv_iyy: 1.0 / v.iyy,
            inv_izz: 1.0 / v.izz,
            a_p: (v.iyy - v.izz) / v.ixx,
            a_q: (v.izz - v.ixx) / v.iyy,
            a_r: (v.ixx - v.iyy) / v.izz,
            jp: v.jp,
        }
    }
}

/// Sines and cosines of the Euler angles `φ, θ, ψ` of one state: computed
/// once and shared by [`rigid_body_derivatives`] and [`inertial_velocity`]
/// (the simulation evaluates both at the same state every step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct EulerTrig {
    sphi: f64,
    cphi: f64,
    sth: f64,
    cth: f64,
    spsi: f64,
    cpsi: f64,
}

impl EulerTrig {
    /// The trigonometry of the angles `s[3..6]` of a state.
    #[inline]
    pub(crate) fn of(s: &[f64]) -> Self {
        let (sphi, cphi) = crate::math::sin_cos(s[3]);
        let (sth, cth) = crate::math::sin_cos(s[4]);
        let (spsi, cpsi) = crate::math::sin_cos(s[5]);
        EulerTrig {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
        }
    }

    /// `(sin ψ, cos ψ)`.
    #[inline]
    pub(crate) fn psi_sin_cos(&self) -> (f64, f64) {
        (self.spsi, self.cpsi)
    }

    /// Euler-angle rates `[φ̇ θ̇ ψ̇]` from the body rates `p, q, r`
    /// (Eq. (1)(d)-(f), A6).
    #[inline(always)]
    fn euler_rates(&self, p: f64, q: f64, r: f64) -> [f64; 3] {
        let tth = self.sth / self.cth;
        [
            p + self.sphi * tth * q + self.cphi * tth * r,
            self.cphi * q - self.sphi * r,
            (self.sphi * q + self.cphi * r) / self.cth,
        ]
    }

    /// A world-frame vector `a` in the body frame: R_zyxᵀ · `a` (the
    /// transpose of [`EulerTrig::rotate`]).
    #[inline(always)]
    pub(crate) fn rotate_transpose(&self, a: &[f64; 3]) -> [f64; 3] {
        let EulerTrig {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
        } = *self;
        [
            cpsi * cth * a[0] + cth * spsi * a[1] - sth * a[2],
            (cpsi * sphi * sth - cphi * spsi) * a[0]
                + (cphi * cpsi + sphi * spsi * sth) * a[1]
                + cth * sphi * a[2],
            (sphi * spsi + cphi * cpsi * sth) * a[0]
                + (cphi * spsi * sth - cpsi * sphi) * a[1]
                + cphi * cth * a[2],
        ]
    }

    /// Inertial velocity `[ẋ ẏ ż]` = R_zyx · `[u v w]` (Eq. (1)(a)-(c)).
    #[inline]
    fn rotate(&self, u: f64, v: f64, w: f64) -> [f64; 3] {
        let EulerTrig {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
        } = *self;
        [
            cpsi * cth * u
                + (cpsi * sphi * sth - cphi * spsi) * v
                + (sphi * spsi + cphi * cpsi * sth) * w,
            cth * spsi * u
                + (cphi * cpsi + sphi * spsi * sth) * v
                + (cphi * spsi * sth - cpsi * sphi) * w,
            -sth * u + cth * sphi * v + cphi * cth * w,
        ]
    }
}

/// Eq. (1) / (A15): time derivative of the 12 rigid-body states
/// `[x y z φ θ ψ u v w p q r]` under thrust/torques `w`, wind `wind` and, when
/// `J_p > 0`, the gyroscopic moments of Eq. (A12) with the net rotor speed
/// `omega_r = Ω1 − Ω2 + Ω3 − Ω4` (the `(−1)^{i+1}` sum).
///
/// Hot path: no allocation. The caller guards |θ| away from 90° (tan θ, 1/cos θ).
#[inline]
pub fn rigid_body_derivatives(
    c: &PlantConstants,
    s: &[f64; 12],
    w: &Wrench,
    wind: &Wind,
    omega_r: f64,
) -> [f64; 12] {
    rigid_body_derivatives_trig(c, s, &EulerTrig::of(s), w, wind, omega_r)
}

/// [`rigid_body_derivatives`] with the trigonometry of `s` already computed
/// (`trig` must be `EulerTrig::of(s)`; the result is then bit-identical).
#[inline(always)]
pub(crate) fn rigid_body_derivatives_trig(
    c: &PlantConstants,
    s: &[f64; 12],
    trig: &EulerTrig,
    w: &Wrench,
    wind: &Wind,
    omega_r: f64,
) -> [f64; 12] {
    let [_, _, _, _, _, _, u, v, wv, p, q, r] = *s;
    let EulerTrig {
        sphi,
        cphi,
        sth,
        cth,
        ..
    } = *trig;
    // Eq. (1)(a)-(c), kinematics: inertial velocity = R_zyx · body velocity (A4, A7).
    let [xd, yd, zd] = trig.rotate(u, v, wv);
    // Translational dynamics, body frame.
    let ud = r * v - q * wv - c.g * sth + wind.force[0] * c.inv_m;
    let vd = -r * u + p * wv + c.g * sphi * cth + wind.force[1] * c.inv_m;
    let wd = q * u - p * v + c.g * cth * cphi + (wind.force[2] - w.ft) * c.inv_m;
    // Eq. (1)(d)-(f), Euler-angle kinematics (A6).
    let [phid, thetad, psid] = trig.euler_rates(p, q, r);
    // Rotational dynamics; m_B = τ + τ_w − m_g (A11) with m_g = J_p (q, −p, 0) Ω_r (A12).
    let (gx, gy) = if c.jp > 0.0 {
        (c.jp * q * omega_r, -c.jp * p * omega_r)
    } else {
        (0.0, 0.0)
    };
    let pd = c.a_p * r * q + (w.tau[0] + wind.torque[0] - gx) * c.inv_ixx;
    let qd = c.a_q * p * r + (w.tau[1] + wind.torque[1] - gy) * c.inv_iyy;
    let rd = c.a_r * p * q + (w.tau[2] + wind.torque[2]) * c.inv_izz;
    [xd, yd, zd, phid, thetad, psid, ud, vd, wd, pd, qd, rd]
}

/// Inertial velocity `[ẋ ẏ ż]` of a state (Eq. (1)(a)-(c)).
#[inline]
pub fn inertial_velocity(s: &[f64]) -> [f64; 3] {
    inertial_velocity_trig(s, &EulerTrig::of(s))
}

/// [`inertial_velocity`] with `trig = EulerTrig::of(s)` already computed.
#[inline]
pub(crate) fn inertial_velocity_trig(s: &[f64], trig: &EulerTrig) -> [f64; 3] {
    trig.rotate(s[6], s[7], s[8])
}

/// Euler-angle rates `[φ̇ θ̇ ψ̇]` of a state (Eq. (1)(d)-(f)).
#[inline]
pub fn euler_rates(s: &[f64]) -> [f64; 3] {
    EulerTrig::of(s).euler_rates(s[9], s[10], s[11])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_is_an_equilibrium() {
        let v = Vehicle::paper();
        let c = PlantConstants::new(&v);
        let d = rigid_body_derivatives(
            &c,
            &[1.0, 2.0, -3.0, 0.0, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            &Wrench {
                ft: v.m * v.g,
                tau: [0.0; 3],
            },
            &Wind::default(),
            0.0,
        );
        assert!(d.iter().all(|x| x.abs() < 1e-12), "{d:?}");
        assert!((v.hover_rotor_speed() - 175.7).abs() < 0.1);
    }

    #[test]
    fn kinematics_match_rotation_matrix() {
        // Eq. (1)(a)-(c) is R_zyx (A4) times the body velocity.
        let s = [0.0, 0.0, 0.0, 0.3, -0.2, 1.1, 0.5, -0.4, 0.9, 0.0, 0.0, 0.0];
        let (phi, th, psi) = (s[3], s[4], s[5]);
        let r = nalgebra::Rotation3::from_euler_angles(phi, th, psi);
        let vb = nalgebra::Vector3::new(s[6], s[7], s[8]);
        let vi = r * vb;
        let got = inertial_velocity(&s);
        for k in 0..3 {
            assert!((got[k] - vi[k]).abs() < 1e-12);
        }
    }

    #[test]
    fn gyroscopic_moment_sign() {
        let mut v = Vehicle::paper();
        v.jp = 1e-4;
        let c = PlantConstants::new(&v);
        let mut s = [0.0; 12];
        s[10] = 1.0; // q
        let d = rigid_body_derivatives(&c, &s, &Wrench::default(), &Wind::default(), 100.0);
        // ṗ = −J_p q Ω_r / I_xx
        assert!((d[9] + 1e-4 * 100.0 / v.ixx).abs() < 1e-12);
    }

    #[test]
    fn validate_rejects_bad_mass() {
        let v = Vehicle {
            m: -1.0,
            ..Vehicle::paper()
        };
        assert_eq!(v.validate().unwrap_err().field(), "m");
        let v = Vehicle {
            omega_min: Some(500.0),
            omega_max: Some(100.0),
            ..Vehicle::paper()
        };
        assert_eq!(v.validate().unwrap_err().field(), "omega_max");
    }
}
