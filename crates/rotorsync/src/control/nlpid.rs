//! Nonlinear PID (Eq. 17) and nonlinear PD (Eq. 22 with ρ = 2) controllers
//! built from the nonlinear gain terms fᵢ of [`NonlinearGain`].

use serde::{Deserialize, Serialize};

use super::gain::NonlinearGain;
use super::iadrc::ControlError;

/// Parameters of the nonlinear PID controller of Eq. (17):
/// `U = f1(e) + f2(ė) + f3(∫e dt)`.
///
/// Table 6 (leader x, y position loops) lists term 1 = error (`p`), term 2 =
/// error derivative (`d`), term 3 = error integral (`i`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NlpidParams {
    /// Term 1, `f1(e)` on the error `e`.
    pub p: NonlinearGain,
    /// Term 2, `f2(ė)` on the error derivative `ė`.
    pub d: NonlinearGain,
    /// Term 3, `f3(∫e dt)` on the time integral of the error.
    pub i: NonlinearGain,
}

impl NlpidParams {
    /// Table 6, x position loop of the leader ([`crate::paper::NLPID_X`]).
    pub const fn paper_x() -> Self {
        crate::paper::NLPID_X
    }

    /// Table 6, y position loop of the leader ([`crate::paper::NLPID_Y`]).
    pub const fn paper_y() -> Self {
        crate::paper::NLPID_Y
    }

    /// Checks every term (see [`NonlinearGain::validate`]); `what` prefixes names.
    pub fn validate(&self, what: &str) -> Result<(), ControlError> {
        self.p.validate(&format!("{what}.p"))?;
        self.d.validate(&format!("{what}.d"))?;
        self.i.validate(&format!("{what}.i"))
    }
}

/// Nonlinear PID controller of Eq. (17) with its integrator state.
///
/// Sampled: call [`Nlpid::update`] once per control period. The error
/// integral uses the trapezoid rule on consecutive samples of `e`; the first
/// call after construction or [`Nlpid::reset`] integrates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Nlpid {
    params: NlpidParams,
    integral: f64,
    e_prev: Option<f64>,
}

impl Nlpid {
    /// A controller with zero integral. The parameters are not checked
    /// (see [`NlpidParams::validate`] and [`Nlpid::try_new`]); out-of-range
    /// values never panic, they just make a poor controller.
    pub fn new(params: NlpidParams) -> Self {
        Self {
            params,
            integral: 0.0,
            e_prev: None,
        }
    }

    /// [`Nlpid::new`] after [`NlpidParams::validate`] (names prefixed `nlpid`).
    pub fn try_new(params: NlpidParams) -> Result<Self, ControlError> {
        params.validate("nlpid")?;
        Ok(Self::new(params))
    }

    /// The parameters.
    pub fn params(&self) -> &NlpidParams {
        &self.params
    }

    /// Clears the integral and forgets the previous error sample.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.e_prev = None;
    }

    /// The current error integral `∫e dt`.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// One control period (hot path): adds `dt·(e_prev + e)/2` to the
    /// integral (nothing on the first call after a reset), then returns
    /// `f1(e) + f2(ė) + f3(∫e dt)`. `dt` is the time since the previous call, in s.
    #[inline]
    pub fn update(&mut self, dt: f64, e: f64, e_dot: f64) -> f64 {
        if let Some(e_prev) = self.e_prev {
            self.integral += 0.5 * dt * (e_prev + e);
        }
        self.e_prev = Some(e);
        self.params.p.eval(e) + self.params.d.eval(e_dot) + self.params.i.eval(self.integral)
    }
}

/// Parameters of the nonlinear PD state-error feedback of Eq. (22) for a
/// second-order channel (ρ = 2): `u0 = f1(e) + f2(ė)`, used inside the IADRC
/// with `e = r1 − z1`, `ė = r2 − z2`.
///
/// Table 5 lists term 1 = error (`e1`), term 2 = error derivative (`e2`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NlpdParams {
    /// Term 1, `f1(e)` on the error.
    pub e1: NonlinearGain,
    /// Term 2, `f2(ė)` on the error derivative.
    pub e2: NonlinearGain,
}

impl NlpdParams {
    /// Checks both terms (see [`NonlinearGain::validate`]); `what` prefixes names.
    pub fn validate(&self, what: &str) -> Result<(), ControlError> {
        self.e1.validate(&format!("{what}.e1"))?;
        self.e2.validate(&format!("{what}.e2"))
    }

    /// `u0 = f1(e) + f2(ė)` of Eq. (22) with ρ = 2 (hot path).
    #[inline]
    pub fn eval(&self, e: f64, e_dot: f64) -> f64 {
        self.e1.eval(e) + self.e2.eval(e_dot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Linear gains make the controller an ordinary PID: kp = 1, kd = 10, ki = 100.
    fn linear() -> NlpidParams {
        NlpidParams {
            p: NonlinearGain::new(1.0, 0.0, 0.0, 1.0),
            d: NonlinearGain::new(10.0, 0.0, 0.0, 1.0),
            i: NonlinearGain::new(100.0, 0.0, 0.0, 1.0),
        }
    }

    #[test]
    fn integral_is_trapezoidal_and_starts_empty() {
        let mut c = Nlpid::new(linear());
        // First call: no integral yet.
        assert_eq!(c.update(0.1, 2.0, 0.5), 2.0 + 5.0);
        assert_eq!(c.integral(), 0.0);
        // Second: (2 + 4)/2·0.1 = 0.3.
        let u = c.update(0.1, 4.0, 0.0);
        assert_relative_eq!(c.integral(), 0.3, max_relative = 1e-15);
        assert_relative_eq!(u, 4.0 + 30.0, max_relative = 1e-15);
        // Third with another dt: + (4 + 0)/2·0.2 = 0.4.
        c.update(0.2, 0.0, 0.0);
        assert_relative_eq!(c.integral(), 0.7, max_relative = 1e-15);
        // Exact for a linear ramp e = t: ∫0^1 t dt = 0.5.
        c.reset();
        for k in 0..=1000 {
            c.update(1e-3, k as f64 * 1e-3, 1.0);
        }
        assert_relative_eq!(c.integral(), 0.5, max_relative = 1e-12);
        c.reset();
        assert_eq!(c.integral(), 0.0);
        assert_eq!(c.update(0.1, 1.0, 0.0), 1.0);
    }

    #[test]
    fn nlpid_sums_the_three_terms() {
        let prm = NlpidParams::paper_x();
        let mut c = Nlpid::new(prm);
        c.update(0.01, 0.2, 0.0);
        let u = c.update(0.01, 0.4, -0.3);
        let expected = prm.p.eval(0.4) + prm.d.eval(-0.3) + prm.i.eval(0.003);
        assert_relative_eq!(u, expected, max_relative = 1e-15);
        assert!(
            Nlpid::try_new(NlpidParams {
                i: NonlinearGain::new(-1.0, 0.0, 0.0, 1.0),
                ..prm
            })
            .is_err()
        );
    }

    #[test]
    fn nlpd_is_the_sum_of_two_terms() {
        let p = NlpdParams {
            e1: NonlinearGain::new(2.0, 0.0, 0.0, 1.0),
            e2: NonlinearGain::new(3.0, 2.0, 1.0, 0.5),
        };
        let expected = 2.0 * 0.5 - (3.0 + 2.0 / (1.0 + 4f64.exp())) * 2f64.sqrt();
        assert_relative_eq!(p.eval(0.5, -2.0), expected, max_relative = 1e-15);
        assert_eq!(p.eval(0.0, 0.0), 0.0);
    }
}
