//! Exogenous disturbances: wind forces f_w and torques τ_w of Eq. (1) as
//! step or pulse signals of time (Section 4.6).

use super::Wind;
use serde::{Deserialize, Serialize};

/// Which component of the wind vector a disturbance drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[allow(non_camel_case_types)]
pub enum WindQuantity {
    /// Body-x force f_wx [N].
    f_wx,
    /// Body-y force f_wy [N].
    f_wy,
    /// Body-z force f_wz [N] (positive pushes down).
    f_wz,
    /// Roll torque τ_wx [N·m].
    tau_wx,
    /// Pitch torque τ_wy [N·m].
    tau_wy,
    /// Yaw torque τ_wz [N·m].
    tau_wz,
}

/// Time shape of a disturbance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WindShape {
    /// `amplitude` for t ≥ start.
    Step,
    /// `amplitude` for start ≤ t < start + width.
    Pulse,
}

/// One disturbance acting on one agent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disturbance {
    /// Driven component.
    pub quantity: WindQuantity,
    /// Time shape.
    pub shape: WindShape,
    /// Start time [s].
    pub start: f64,
    /// Pulse width [s] (ignored for steps).
    pub width: f64,
    /// Amplitude [N] or [N·m].
    pub amplitude: f64,
}

impl Disturbance {
    /// Value of the disturbance at time `t`.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        let on = match self.shape {
            WindShape::Step => t >= self.start,
            WindShape::Pulse => t >= self.start && t < self.start + self.width,
        };
        if on { self.amplitude } else { 0.0 }
    }
}

/// Sum of the disturbances at time `t` as a [`Wind`] (hot path, no allocation).
#[inline]
pub fn wind_at(ds: &[Disturbance], t: f64) -> Wind {
    let mut w = Wind::default();
    for d in ds {
        let v = d.value(t);
        match d.quantity {
            WindQuantity::f_wx => w.force[0] += v,
            WindQuantity::f_wy => w.force[1] += v,
            WindQuantity::f_wz => w.force[2] += v,
            WindQuantity::tau_wx => w.torque[0] += v,
            WindQuantity::tau_wy => w.torque[1] += v,
            WindQuantity::tau_wz => w.torque[2] += v,
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_and_pulse() {
        let ds = [
            Disturbance {
                quantity: WindQuantity::f_wz,
                shape: WindShape::Step,
                start: 50.0,
                width: 0.0,
                amplitude: 100.0,
            },
            Disturbance {
                quantity: WindQuantity::tau_wx,
                shape: WindShape::Pulse,
                start: 150.0,
                width: 50.0,
                amplitude: 1.0,
            },
        ];
        assert_eq!(wind_at(&ds, 49.9), Wind::default());
        assert_eq!(wind_at(&ds, 50.0).force[2], 100.0);
        assert_eq!(wind_at(&ds, 160.0).torque[0], 1.0);
        assert_eq!(wind_at(&ds, 200.0).torque[0], 0.0);
    }
}
