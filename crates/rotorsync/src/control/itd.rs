//! Improved tracking differentiator (ITD), Eq. (20) of order ρ = 2: a smooth
//! approximation `r1` of the reference and its derivative `r2`.
//!
//! ```text
//! ṙ1 = r2
//! ṙ2 = −R²·tanh(arg/γ) − R·r2
//! ```
//!
//! As printed, `arg = β·r1 − (1 − α)·r`, whose equilibrium is
//! `r1 = (1 − α)/β · r` (≈ 0.0076·r with Table 4): the output does not follow
//! the reference. rotorsync uses the unit-gain form `arg = β·(r1 − r)`, whose
//! equilibrium is `r1 = r`; the printed form stays selectable
//! ([`ItdForm::Printed`]).

use serde::{Deserialize, Serialize};

use super::iadrc::{ControlError, check_finite, check_positive};

/// Which argument the tanh of Eq. (20) takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ItdForm {
    /// `arg = β·(r1 − r)`: settles at `r1 = r` (the default).
    #[default]
    UnitGain,
    /// As printed, `arg = β·r1 − (1 − α)·r`: settles at `r1 = (1 − α)/β · r`.
    Printed,
}

/// Parameters of the tracking differentiator of Eq. (20); the default is
/// Table 4 (the same for all four channels) with the unit-gain form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ItdParams {
    /// α of Eq. (20) (only used by the printed form), dimensionless.
    pub alpha: f64,
    /// β of Eq. (20) (> 0), dimensionless.
    pub beta: f64,
    /// γ of Eq. (20) (> 0), in units of the reference: the tanh is linear for
    /// `|arg| ≪ γ`.
    pub gamma: f64,
    /// The rate `R` of Eq. (20) (> 0), in 1/s.
    pub r: f64,
    /// Argument of the tanh (default `unit_gain`).
    pub form: ItdForm,
}

impl Default for ItdParams {
    fn default() -> Self {
        Self::paper()
    }
}

impl ItdParams {
    /// Table 4 ([`crate::paper::ITD`]: α = 0.9789, β = 2.7936, γ = 16.7728,
    /// R = 26.5005), unit-gain form.
    pub const fn paper() -> Self {
        let [alpha, beta, gamma, r] = crate::paper::ITD;
        Self {
            alpha,
            beta,
            gamma,
            r,
            form: ItdForm::UnitGain,
        }
    }

    /// Checks the admissible ranges; `what` prefixes the parameter names.
    pub fn validate(&self, what: &str) -> Result<(), ControlError> {
        check_finite(&format!("{what}.alpha"), self.alpha)?;
        check_positive(&format!("{what}.beta"), self.beta)?;
        check_positive(&format!("{what}.gamma"), self.gamma)?;
        check_positive(&format!("{what}.r"), self.r)
    }

    /// The steady-state ratio `r1/r` for a constant reference: 1 for the
    /// unit-gain form, `(1 − α)/β` for the printed one.
    pub fn dc_gain(&self) -> f64 {
        match self.form {
            ItdForm::UnitGain => 1.0,
            ItdForm::Printed => (1.0 - self.alpha) / self.beta,
        }
    }
}

/// Second-order tracking differentiator of Eq. (20), advanced once per
/// control period by classic RK4 with the reference linearly interpolated
/// between consecutive samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Itd {
    params: ItdParams,
    dt: f64,
    r_sq: f64,
    /// Coefficient of r1 in arg/γ.
    c1: f64,
    /// Coefficient of the reference in arg/γ (negative).
    cr: f64,
    r1: f64,
    r2: f64,
}

impl Itd {
    /// A differentiator at rest at zero for control period `dt` (s, > 0).
    pub fn new(params: ItdParams, dt: f64) -> Result<Self, ControlError> {
        params.validate("itd")?;
        check_positive("itd.dt", dt)?;
        let c1 = params.beta / params.gamma;
        let cr = match params.form {
            ItdForm::UnitGain => -c1,
            ItdForm::Printed => -(1.0 - params.alpha) / params.gamma,
        };
        Ok(Self {
            params,
            dt,
            r_sq: params.r * params.r,
            c1,
            cr,
            r1: 0.0,
            r2: 0.0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ItdParams {
        &self.params
    }

    /// Sets the state: tracked reference `r1` and its derivative `r2`.
    pub fn reset(&mut self, r1: f64, r2: f64) {
        self.r1 = r1;
        self.r2 = r2;
    }

    #[inline]
    fn deriv(&self, r1: f64, r2: f64, reference: f64) -> (f64, f64) {
        let arg = self.c1 * r1 + self.cr * reference;
        (r2, -self.r_sq * crate::math::tanh(arg) - self.params.r * r2)
    }

    /// Advances one control period (hot path): the reference moves linearly
    /// from `r_prev` (start of the period) to `r_now` (its end).
    #[inline]
    pub fn advance(&mut self, r_prev: f64, r_now: f64) {
        let h = self.dt;
        let r_mid = 0.5 * (r_prev + r_now);
        let (x, v) = (self.r1, self.r2);
        let (a1, b1) = self.deriv(x, v, r_prev);
        let (a2, b2) = self.deriv(x + 0.5 * h * a1, v + 0.5 * h * b1, r_mid);
        let (a3, b3) = self.deriv(x + 0.5 * h * a2, v + 0.5 * h * b2, r_mid);
        let (a4, b4) = self.deriv(x + h * a3, v + h * b3, r_now);
        self.r1 = x + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        self.r2 = v + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
    }

    /// [`Itd::advance`] for several differentiators at once, bit-identical to
    /// advancing each in turn: the RK4 stages are interleaved across the
    /// channels so that their independent `tanh` chains overlap in the CPU
    /// (one channel's four stages form a serial dependency chain).
    #[inline]
    pub(crate) fn advance_all<const N: usize>(
        itds: &mut [&mut Itd; N],
        r_prev: [f64; N],
        r_now: [f64; N],
    ) {
        let mut x = [0.0; N];
        let mut v = [0.0; N];
        let mut r_mid = [0.0; N];
        let mut a = [[0.0; N]; 4];
        let mut b = [[0.0; N]; 4];
        for k in 0..N {
            (x[k], v[k]) = (itds[k].r1, itds[k].r2);
            r_mid[k] = 0.5 * (r_prev[k] + r_now[k]);
            (a[0][k], b[0][k]) = itds[k].deriv(x[k], v[k], r_prev[k]);
        }
        for k in 0..N {
            let h = itds[k].dt;
            (a[1][k], b[1][k]) =
                itds[k].deriv(x[k] + 0.5 * h * a[0][k], v[k] + 0.5 * h * b[0][k], r_mid[k]);
        }
        for k in 0..N {
            let h = itds[k].dt;
            (a[2][k], b[2][k]) =
                itds[k].deriv(x[k] + 0.5 * h * a[1][k], v[k] + 0.5 * h * b[1][k], r_mid[k]);
        }
        for k in 0..N {
            let h = itds[k].dt;
            (a[3][k], b[3][k]) = itds[k].deriv(x[k] + h * a[2][k], v[k] + h * b[2][k], r_now[k]);
        }
        for k in 0..N {
            let h = itds[k].dt;
            itds[k].r1 = x[k] + h / 6.0 * (a[0][k] + 2.0 * a[1][k] + 2.0 * a[2][k] + a[3][k]);
            itds[k].r2 = v[k] + h / 6.0 * (b[0][k] + 2.0 * b[1][k] + 2.0 * b[2][k] + b[3][k]);
        }
    }

    /// The tracked reference `r1`.
    pub fn r1(&self) -> f64 {
        self.r1
    }

    /// The tracked reference derivative `r2`.
    pub fn r2(&self) -> f64 {
        self.r2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    #[test]
    fn unit_gain_tracks_a_step() {
        let mut itd = Itd::new(ItdParams::paper(), DT).unwrap();
        itd.advance(0.0, 1.0);
        for _ in 1..2000 {
            itd.advance(1.0, 1.0);
        }
        assert!((itd.r1() - 1.0).abs() < 1e-3, "r1 = {}", itd.r1());
        assert!(itd.r2().abs() < 1e-2, "r2 = {}", itd.r2());
        // It is smooth: never overshoots much and r1 is monotone early on.
        let mut itd = Itd::new(ItdParams::paper(), DT).unwrap();
        let mut max: f64 = 0.0;
        for _ in 0..5000 {
            itd.advance(1.0, 1.0);
            max = max.max(itd.r1());
        }
        assert!(max < 1.01, "overshoot to {max}");
    }

    #[test]
    fn r2_differentiates_a_slow_sine() {
        let p = ItdParams::paper();
        let w = 0.2;
        let mut itd = Itd::new(p, DT).unwrap();
        itd.reset(0.0, w);
        // Linearised ITD: r1/r = K/(s² + R s + K), K = R²β/γ.
        let k = p.r * p.r * p.beta / p.gamma;
        let h = nalgebra::Complex::new(k, 0.0) / nalgebra::Complex::new(k - w * w, p.r * w);
        let mut worst_true: f64 = 0.0;
        let mut worst_lin: f64 = 0.0;
        for n in 0..20_000 {
            let t0 = n as f64 * DT;
            let t1 = t0 + DT;
            itd.advance((w * t0).sin(), (w * t1).sin());
            if t1 > 5.0 {
                worst_true = worst_true.max((itd.r2() - w * (w * t1).cos()).abs());
                let lin = w * h.norm() * (w * t1 + h.arg()).cos();
                worst_lin = worst_lin.max((itd.r2() - lin).abs());
            }
        }
        assert!(
            worst_true < 0.05 * w,
            "r2 off the true derivative by {worst_true}"
        );
        assert!(
            worst_lin < 1e-4 * w,
            "r2 off the linear prediction by {worst_lin}"
        );
    }

    #[test]
    fn printed_form_settles_at_a_fraction_of_the_reference() {
        let p = ItdParams {
            form: ItdForm::Printed,
            ..ItdParams::paper()
        };
        let mut itd = Itd::new(p, DT).unwrap();
        for _ in 0..5000 {
            itd.advance(1.0, 1.0);
        }
        let expected = (1.0 - p.alpha) / p.beta;
        assert!((expected - 0.00755).abs() < 1e-5);
        assert_eq!(p.dc_gain(), expected);
        assert!((itd.r1() - expected).abs() < 1e-6, "r1 = {}", itd.r1());
        // The failure: a 1 m step yields under 8 mm.
        assert!(itd.r1() < 0.008);
    }

    #[test]
    fn advance_all_is_bit_identical_to_advance() {
        let params = [
            ItdParams::paper(),
            ItdParams {
                r: 40.0,
                gamma: 0.5,
                ..ItdParams::paper()
            },
            ItdParams {
                form: ItdForm::Printed,
                ..ItdParams::paper()
            },
        ];
        let mut one = params.map(|p| Itd::new(p, DT).unwrap());
        let mut all = one.clone();
        let r = |k: usize, n: usize| {
            let t = n as f64 * DT;
            3.0 * (t * (k + 1) as f64).sin() + if n >= 500 { 2.0 } else { 0.0 }
        };
        for n in 0..3000 {
            let r_prev = [r(0, n), r(1, n), r(2, n)];
            let r_now = [r(0, n + 1), r(1, n + 1), r(2, n + 1)];
            for k in 0..3 {
                one[k].advance(r_prev[k], r_now[k]);
            }
            Itd::advance_all(&mut all.each_mut(), r_prev, r_now);
            for k in 0..3 {
                assert_eq!(one[k].r1().to_bits(), all[k].r1().to_bits(), "n {n} k {k}");
                assert_eq!(one[k].r2().to_bits(), all[k].r2().to_bits(), "n {n} k {k}");
            }
        }
    }

    #[test]
    fn rejects_bad_parameters_and_parses_overrides() {
        assert!(
            Itd::new(
                ItdParams {
                    gamma: 0.0,
                    ..ItdParams::paper()
                },
                DT
            )
            .is_err()
        );
        assert!(Itd::new(ItdParams::paper(), 0.0).is_err());
        let p: ItdParams = toml::from_str("r = 30.0").unwrap();
        assert_eq!(
            p,
            ItdParams {
                r: 30.0,
                ..ItdParams::paper()
            }
        );
        let p: ItdParams = toml::from_str("form = \"printed\"").unwrap();
        assert_eq!(p.form, ItdForm::Printed);
        assert!(toml::from_str::<ItdParams>("rr = 30.0").is_err());
    }
}
