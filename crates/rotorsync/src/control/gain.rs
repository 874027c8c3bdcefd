//! The nonlinear gain function fᵢ of Eq. (17) (also used by Eqs. 21–22):
//! a power law |ε|^α·sign(ε) scaled by a gain that grows for small errors.

use serde::{Deserialize, Serialize};

use super::iadrc::{ControlError, check_non_negative, check_positive};

/// One nonlinear gain term of Eq. (17):
/// `f(ε) = k(ε)·|ε|^α·sign(ε)` with `k(ε) = k1 + k2 / (1 + exp(μ·ε²))`.
///
/// `k(ε)` lies in `[k1, k1 + k2/2]` (for `μ ≥ 0`): it is largest, `k1 + k2/2`,
/// at `ε = 0` and falls to `k1` for large errors, which makes the term more
/// sensitive to small errors than a linear gain. The paper's tables name the
/// coefficients `(k_i1, k_i2, μ_i, α_i)` for term `i`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NonlinearGain {
    /// Large-error gain `k_i1` (≥ 0).
    pub k1: f64,
    /// Small-error extra gain `k_i2` (≥ 0): `k(0) = k1 + k2/2`.
    pub k2: f64,
    /// Width parameter `μ_i` (≥ 0, units 1/ε²): the extra gain fades for `|ε| ≫ 1/√μ`.
    pub mu: f64,
    /// Exponent `α_i` (> 0) of the power law `|ε|^α`; `α = 1` is linear.
    pub alpha: f64,
}

impl NonlinearGain {
    /// A gain term from its four coefficients `(k1, k2, μ, α)`.
    pub const fn new(k1: f64, k2: f64, mu: f64, alpha: f64) -> Self {
        Self { k1, k2, mu, alpha }
    }

    /// Checks the paper's admissible ranges (`k1, k2, μ ≥ 0`, `α > 0`, all
    /// finite); `what` prefixes the parameter name in the error.
    pub fn validate(&self, what: &str) -> Result<(), ControlError> {
        check_non_negative(&format!("{what}.k1"), self.k1)?;
        check_non_negative(&format!("{what}.k2"), self.k2)?;
        check_non_negative(&format!("{what}.mu"), self.mu)?;
        check_positive(&format!("{what}.alpha"), self.alpha)
    }

    /// The variable gain `k(ε) = k1 + k2 / (1 + exp(μ·ε²))` of Eq. (17).
    ///
    /// For large `μ·ε²` the exponential overflows to `+∞` and the second term
    /// becomes exactly 0, which is the correct limit.
    #[inline]
    pub fn gain(&self, e: f64) -> f64 {
        self.k1 + self.k2 / (1.0 + (self.mu * e * e).exp())
    }

    /// `f(ε) = k(ε)·|ε|^α·sign(ε)` of Eq. (17), with `sign(0) = 0` (hot path).
    #[inline]
    pub fn eval(&self, e: f64) -> f64 {
        if e == 0.0 {
            return 0.0;
        }
        let a = e.abs();
        let power = if self.alpha == 1.0 {
            a
        } else {
            a.powf(self.alpha)
        };
        let magnitude = self.gain(e) * power;
        if e > 0.0 { magnitude } else { -magnitude }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const G: NonlinearGain = NonlinearGain::new(32.48, 11.436, 0.2814, 0.9684);

    #[test]
    fn values_match_hand_computation() {
        // e = 0.5: k = 32.48 + 11.436/(1 + e^{0.07035}), |e|^α = 0.5^0.9684.
        let k = 32.48 + 11.436 / (1.0 + (0.2814f64 * 0.25).exp());
        assert_relative_eq!(G.gain(0.5), k, max_relative = 1e-15);
        assert_relative_eq!(G.eval(0.5), k * 0.5f64.powf(0.9684), max_relative = 1e-15);
        // Linear special case: f(e) = (k1 + k2/2)·e at μ = 0.
        let lin = NonlinearGain::new(2.0, 4.0, 0.0, 1.0);
        assert_eq!(lin.eval(1.5), 6.0);
        assert_eq!(lin.eval(-1.5), -6.0);
    }

    #[test]
    fn zero_maps_to_zero_and_function_is_odd() {
        assert_eq!(G.eval(0.0), 0.0);
        assert_eq!(G.eval(-0.0), 0.0);
        for &e in &[1e-9, 1e-3, 0.1, 0.7, 3.0, 40.0, 1e6] {
            assert_eq!(G.eval(-e), -G.eval(e));
            assert!(G.eval(e) > 0.0);
        }
    }

    #[test]
    fn gain_stays_within_paper_bounds() {
        let (lo, hi) = (G.k1, G.k1 + G.k2 / 2.0);
        assert_eq!(G.gain(0.0), hi);
        for i in 0..2000 {
            let e = -50.0 + 0.05 * i as f64;
            let k = G.gain(e);
            assert!((lo..=hi).contains(&k), "k({e}) = {k}");
        }
        // exp overflows for huge errors: the extra gain vanishes, no NaN.
        assert_eq!(G.gain(1e200), lo);
        assert!(G.eval(1e200).is_finite());
    }

    #[test]
    fn validation_rejects_out_of_range_coefficients() {
        assert!(G.validate("g").is_ok());
        let bad = NonlinearGain { alpha: 0.0, ..G };
        let err = bad.validate("nlpd.e1").unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid control parameter nlpd.e1.alpha = 0: must be positive and finite"
        );
        assert!(NonlinearGain { k2: f64::NAN, ..G }.validate("g").is_err());
        assert!(NonlinearGain { mu: -1.0, ..G }.validate("g").is_err());
    }

    #[test]
    fn serde_rejects_unknown_fields() {
        let ok: NonlinearGain =
            toml::from_str("k1 = 1.0\nk2 = 2.0\nmu = 0.5\nalpha = 0.9").unwrap();
        assert_eq!(ok, NonlinearGain::new(1.0, 2.0, 0.5, 0.9));
        let bad =
            toml::from_str::<NonlinearGain>("k1 = 1.0\nk2 = 2.0\nmu = 0.5\nalpha = 0.9\nk3 = 1.0");
        assert!(bad.is_err());
    }
}
