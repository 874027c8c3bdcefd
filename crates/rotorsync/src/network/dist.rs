//! The random parts of a link: the latency distributions
//! ([`Latency`]: constant, uniform, truncated normal, truncated shifted
//! exponential) and the loss models ([`Loss`]: Bernoulli, Gilbert–Elliott),
//! each drawn from a [`Stream`] by inverse transform (one uniform per
//! latency, so a link's sequence depends only on its own stream), with the
//! moments the configuration implies (for the statistics tests and the
//! documentation).
//!
//! ## References
//!
//! - E. N. Gilbert, "Capacity of a burst-noise channel", Bell Syst. Tech. J.
//!   39 (1960); E. O. Elliott, "Estimates of error rates for codes on
//!   burst-noise channels", Bell Syst. Tech. J. 42 (1963).
//! - P. J. Acklam, "An algorithm for computing the inverse normal
//!   cumulative distribution function" (2003), refined by one Halley step.
//! - N. L. Johnson, S. Kotz, N. Balakrishnan, *Continuous Univariate
//!   Distributions*, vol. 1, 2nd ed. (1994), the truncated normal's moments.

use crate::rng::Stream;
use serde::Serialize;

/// The latency of a message on a link [s], drawn once per message.
///
/// The normal and the exponential are truncated (conditioned on the
/// window `[min, max]`, not clamped): a latency is never above `max`,
/// which bounds the messages in flight on a link (see the module
/// documentation of [`crate::network`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "dist", rename_all = "snake_case")]
pub enum Latency {
    /// Every message takes `value`.
    Constant {
        /// Latency [s], ≥ 0.
        value: f64,
    },
    /// Uniform on `[min, max]`.
    Uniform {
        /// Smallest latency [s], ≥ 0.
        min: f64,
        /// Largest latency [s], ≥ `min`.
        max: f64,
    },
    /// Normal N(`mean`, `sd`²) conditioned on `[min, max]`.
    Normal {
        /// Mean of the untruncated normal [s].
        mean: f64,
        /// Standard deviation of the untruncated normal [s], > 0.
        sd: f64,
        /// Lower truncation [s], ≥ 0.
        min: f64,
        /// Upper truncation [s], > `min`.
        max: f64,
    },
    /// `shift` plus an exponential of mean `mean`, conditioned on at most
    /// `max`.
    Exponential {
        /// Smallest latency [s], ≥ 0.
        shift: f64,
        /// Mean of the untruncated exponential part [s], > 0.
        mean: f64,
        /// Upper truncation [s], > `shift`.
        max: f64,
    },
}

impl Default for Latency {
    fn default() -> Self {
        Latency::Constant { value: 0.0 }
    }
}

/// Standard normal density φ(x).
fn phi(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Standard normal distribution function Φ(x), accurate in the lower tail.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// Inverse of [`normal_cdf`] for `p` in (0, 1): Acklam's rational
/// approximation (relative error below 1.2·10⁻⁹) and one Halley step on
/// the erfc-based Φ, which brings it to about full precision.
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const LOW: f64 = 0.02425;
    let tail = |q: f64| {
        let r = (-2.0 * q.ln()).sqrt();
        (((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    };
    let x = if p < LOW {
        tail(p)
    } else if p <= 1.0 - LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail(1.0 - p)
    };
    // Halley's step on Φ(x) − p.
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (0.5 * x * x).exp();
    x - u / (1.0 + 0.5 * x * u)
}

impl Latency {
    /// The smallest latency this distribution can give [s].
    pub fn min(&self) -> f64 {
        match *self {
            Latency::Constant { value } => value,
            Latency::Uniform { min, .. } | Latency::Normal { min, .. } => min,
            Latency::Exponential { shift, .. } => shift,
        }
    }

    /// The largest latency this distribution can give [s].
    pub fn max(&self) -> f64 {
        match *self {
            Latency::Constant { value } => value,
            Latency::Uniform { max, .. }
            | Latency::Normal { max, .. }
            | Latency::Exponential { max, .. } => max,
        }
    }

    /// Whether a draw needs random numbers (not a constant).
    pub fn is_random(&self) -> bool {
        !matches!(self, Latency::Constant { .. })
    }

    /// The mass of the untruncated normal inside `[min, max]` (1 for the
    /// other distributions; for the exponential, that below `max`).
    pub fn kept_mass(&self) -> f64 {
        match *self {
            Latency::Normal { mean, sd, min, max } => {
                let (a, b) = ((min - mean) / sd, (max - mean) / sd);
                // The tail away from the mean, computed where Φ is accurate.
                if a > 0.0 {
                    normal_cdf(-a) - normal_cdf(-b)
                } else {
                    normal_cdf(b) - normal_cdf(a)
                }
            }
            Latency::Exponential { shift, mean, max } => -(-(max - shift) / mean).exp_m1(),
            _ => 1.0,
        }
    }

    /// The mean latency of the (truncated) distribution [s].
    pub fn mean(&self) -> f64 {
        self.moments().0
    }

    /// The variance of the (truncated) distribution [s²].
    pub fn variance(&self) -> f64 {
        self.moments().1
    }

    /// Mean and variance, in closed form.
    fn moments(&self) -> (f64, f64) {
        match *self {
            Latency::Constant { value } => (value, 0.0),
            Latency::Uniform { min, max } => (0.5 * (min + max), (max - min).powi(2) / 12.0),
            Latency::Normal { mean, sd, min, max } => {
                let (a, b) = ((min - mean) / sd, (max - mean) / sd);
                let z = self.kept_mass();
                let d = (phi(a) - phi(b)) / z;
                let var = 1.0 + (a * phi(a) - b * phi(b)) / z - d * d;
                (mean + sd * d, sd * sd * var)
            }
            Latency::Exponential { shift, mean, max } => {
                let w = max - shift;
                let e = (-w / mean).exp();
                let c = -(-w / mean).exp_m1(); // 1 − e
                (shift + mean - w * e / c, mean * mean - w * w * e / (c * c))
            }
        }
    }

    /// One latency [s] from `rng` (not touched by a constant): inverse
    /// transform of one uniform, so the result lies in `[min, max]` (as
    /// [`LatencySampler::sample`], which keeps the constants of the
    /// transform).
    pub fn sample(&self, rng: Option<&mut Stream>) -> f64 {
        LatencySampler::new(*self).sample(rng)
    }
}

/// A [`Latency`] with the constants of its inverse transform worked out
/// once (a link keeps one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatencySampler {
    latency: Latency,
    /// Normal: Φ at the ends of the window (mirrored to the lower tail
    /// when the window lies above the mean); exponential: the kept mass
    /// in `lo`.
    lo: f64,
    hi: f64,
    /// Normal: −1 when mirrored, else 1.
    sign: f64,
}

impl LatencySampler {
    /// The sampler of `latency`.
    pub fn new(latency: Latency) -> Self {
        let (mut lo, mut hi, mut sign) = (0.0, 0.0, 1.0);
        match latency {
            Latency::Normal { mean, sd, min, max } => {
                let (a, b) = ((min - mean) / sd, (max - mean) / sd);
                // Work in the tail nearer the window: mirror an upper window
                // to the lower tail, where Φ keeps its precision.
                let (l, h) = if a > 0.0 {
                    sign = -1.0;
                    (-b, -a)
                } else {
                    (a, b)
                };
                (lo, hi) = (normal_cdf(l), normal_cdf(h));
            }
            Latency::Exponential { shift, mean, max } => {
                lo = -(-(max - shift) / mean).exp_m1();
            }
            _ => {}
        }
        LatencySampler {
            latency,
            lo,
            hi,
            sign,
        }
    }

    /// The distribution.
    pub fn latency(&self) -> &Latency {
        &self.latency
    }

    /// One latency [s] from `rng` (not touched by a constant): inverse
    /// transform of one uniform, so the result lies in `[min, max]`.
    #[inline]
    pub fn sample(&self, rng: Option<&mut Stream>) -> f64 {
        if let Latency::Constant { value } = self.latency {
            return value;
        }
        let Some(rng) = rng else {
            // (A random latency always has its stream; the bound if not.)
            return self.latency.max();
        };
        let u = rng.uniform();
        let x = match self.latency {
            Latency::Constant { value } => value,
            Latency::Uniform { min, max } => min + (max - min) * u,
            Latency::Normal { mean, sd, .. } => {
                let p = (self.lo + u * (self.hi - self.lo))
                    .clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON);
                mean + self.sign * sd * normal_quantile(p)
            }
            Latency::Exponential { shift, mean, .. } => shift - mean * (-u * self.lo).ln_1p(),
        };
        // Rounding must not leave the window (it bounds the messages in flight).
        match self.latency {
            Latency::Constant { .. } => x,
            Latency::Uniform { min, max } | Latency::Normal { min, max, .. } => x.clamp(min, max),
            Latency::Exponential { shift, max, .. } => x.clamp(shift, max),
        }
    }
}

/// How messages on a link are lost (on top of range limits and link
/// failures).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum Loss {
    /// Nothing is lost.
    #[default]
    None,
    /// Each message independently with probability `p`.
    Bernoulli {
        /// Loss probability, in [0, 1].
        p: f64,
    },
    /// The two-state Gilbert–Elliott channel: before each message the
    /// channel moves from good to bad with probability `p_gb` and from bad
    /// to good with `p_bg`; the message is then lost with `loss_good` or
    /// `loss_bad`. The first message finds the channel in its stationary
    /// distribution (bad with probability p_gb / (p_gb + p_bg)).
    GilbertElliott {
        /// P(good → bad) per message.
        p_gb: f64,
        /// P(bad → good) per message.
        p_bg: f64,
        /// Loss probability in the good state.
        loss_good: f64,
        /// Loss probability in the bad state.
        loss_bad: f64,
    },
}

impl Loss {
    /// Whether a draw needs random numbers.
    pub fn is_random(&self) -> bool {
        !matches!(self, Loss::None)
    }

    /// The long-run fraction of messages lost.
    pub fn stationary_rate(&self) -> f64 {
        match *self {
            Loss::None => 0.0,
            Loss::Bernoulli { p } => p,
            Loss::GilbertElliott {
                loss_good,
                loss_bad,
                ..
            } => {
                let pb = self.stationary_bad();
                (1.0 - pb) * loss_good + pb * loss_bad
            }
        }
    }

    /// The stationary probability of the bad state (0 without one).
    pub fn stationary_bad(&self) -> f64 {
        match *self {
            Loss::GilbertElliott { p_gb, p_bg, .. } if p_gb + p_bg > 0.0 => p_gb / (p_gb + p_bg),
            _ => 0.0,
        }
    }

    /// The mean number of consecutive messages lost in a burst when losses
    /// happen only in the bad state and always there (`loss_good = 0`,
    /// `loss_bad = 1`): the mean sojourn in the bad state, 1/p_bg; for a
    /// Bernoulli channel 1/(1 − p).
    pub fn mean_burst(&self) -> f64 {
        match *self {
            Loss::None => 0.0,
            Loss::Bernoulli { p } => 1.0 / (1.0 - p),
            Loss::GilbertElliott { p_bg, .. } => 1.0 / p_bg,
        }
    }
}

/// A link's loss process: its model and, for Gilbert–Elliott, the state.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LossProcess {
    model: Loss,
    /// In the bad state (Gilbert–Elliott).
    bad: bool,
    /// The state has been drawn from the stationary distribution.
    started: bool,
}

impl LossProcess {
    /// The process of `model`, started at its first message.
    pub(crate) fn new(model: Loss) -> Self {
        LossProcess {
            model,
            bad: false,
            started: false,
        }
    }

    /// Whether the next message is lost. A Bernoulli message takes one
    /// uniform; a Gilbert–Elliott message two (the transition, then the
    /// loss), and the first one more (the stationary start).
    pub(crate) fn lost(&mut self, rng: Option<&mut Stream>) -> bool {
        let Some(rng) = rng else {
            return false;
        };
        match self.model {
            Loss::None => false,
            Loss::Bernoulli { p } => rng.chance(p),
            Loss::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            } => {
                if !self.started {
                    self.started = true;
                    self.bad = rng.chance(self.model.stationary_bad());
                } else {
                    let flip = if self.bad { p_bg } else { p_gb };
                    if rng.chance(flip) {
                        self.bad = !self.bad;
                    }
                }
                rng.chance(if self.bad { loss_bad } else { loss_good })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantile_inverts_the_distribution_function() {
        for &p in &[
            1e-300, 1e-12, 1e-4, 0.01, 0.02425, 0.2, 0.5, 0.7, 0.975, 0.999,
        ] {
            let x = normal_quantile(p);
            let back = normal_cdf(x);
            assert!(
                ((back - p) / p).abs() < 1e-12,
                "p = {p}: x = {x}, Φ(x) = {back}"
            );
        }
        // Known values.
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-12);
        assert!(normal_quantile(0.5).abs() < 1e-15);
    }

    #[test]
    fn closed_form_moments_match_a_quadrature() {
        // Midpoint rule over the density of each truncated distribution.
        let cases = [
            Latency::Normal {
                mean: 0.004,
                sd: 0.002,
                min: 0.0,
                max: 0.01,
            },
            Latency::Normal {
                mean: 0.0,
                sd: 0.003,
                min: 0.001,
                max: 0.004,
            },
            Latency::Exponential {
                shift: 0.001,
                mean: 0.002,
                max: 0.006,
            },
        ];
        for l in cases {
            let (lo, hi) = match l {
                Latency::Normal { min, max, .. } => (min, max),
                Latency::Exponential { shift, max, .. } => (shift, max),
                _ => unreachable!(),
            };
            let pdf = |x: f64| match l {
                Latency::Normal { mean, sd, .. } => phi((x - mean) / sd),
                Latency::Exponential { shift, mean, .. } => (-(x - shift) / mean).exp(),
                _ => unreachable!(),
            };
            let n = 200_000;
            let h = (hi - lo) / n as f64;
            let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
            for k in 0..n {
                let x = lo + (k as f64 + 0.5) * h;
                let w = pdf(x) * h;
                m0 += w;
                m1 += w * x;
                m2 += w * x * x;
            }
            let mean = m1 / m0;
            let var = m2 / m0 - mean * mean;
            assert!(
                (l.mean() - mean).abs() < 1e-9 * mean.abs().max(1e-3),
                "{l:?}"
            );
            assert!(
                (l.variance() - var).abs() < 1e-6 * var,
                "{l:?}: {} vs {var}",
                l.variance()
            );
        }
    }
}
