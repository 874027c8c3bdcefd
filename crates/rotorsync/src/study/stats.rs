//! Statistics of a study's runs.
//!
//! Over the runs where a metric is a number (null values — a consensus
//! never reached, a run that diverged before the metric existed — are
//! counted as `missing`, not averaged):
//!
//! * `mean` = Σx / n, summed in run order;
//! * `sd`, the sample standard deviation √(Σ(x − mean)² / (n − 1))
//!   (null for n < 2);
//! * `min`, `max`;
//! * percentiles 5, 25, 50, 75, 95 by linear interpolation between order
//!   statistics (Hyndman & Fan type 7, NumPy's and R's default): with the
//!   values sorted x₀ ≤ … ≤ x_{n−1} and h = (n − 1)·p, the percentile is
//!   x_⌊h⌋ + (h − ⌊h⌋)(x_⌊h⌋₊₁ − x_⌊h⌋).

use serde::{Deserialize, Serialize};

/// The percentiles reported, in percent.
pub const PERCENTILES: [f64; 5] = [5.0, 25.0, 50.0, 75.0, 95.0];

/// Statistics of one metric over a set of runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricStats {
    /// Runs where the metric is a number.
    pub count: usize,
    /// Runs where it is null.
    pub missing: usize,
    /// Mean (null without values).
    pub mean: Option<f64>,
    /// Sample standard deviation (null for fewer than two values).
    pub sd: Option<f64>,
    /// Least value.
    pub min: Option<f64>,
    /// Greatest value.
    pub max: Option<f64>,
    /// 5th percentile.
    pub p5: Option<f64>,
    /// 25th percentile.
    pub p25: Option<f64>,
    /// Median.
    pub p50: Option<f64>,
    /// 75th percentile.
    pub p75: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
}

/// Percentile `p` (in `[0, 1]`) of sorted values, type 7 (see the module
/// docs); `None` for no values.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

impl MetricStats {
    /// The statistics of `values` (in run order; `None` is missing).
    pub fn of(values: impl IntoIterator<Item = Option<f64>>) -> Self {
        let mut xs = Vec::new();
        let mut missing = 0;
        for v in values {
            match v {
                Some(x) if x.is_finite() => xs.push(x),
                _ => missing += 1,
            }
        }
        let n = xs.len();
        let mean = (n > 0).then(|| xs.iter().sum::<f64>() / n as f64);
        let sd = match (mean, n) {
            (Some(m), n) if n >= 2 => {
                Some((xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64).sqrt())
            }
            _ => None,
        };
        xs.sort_by(f64::total_cmp);
        let q = |p: f64| percentile(&xs, p / 100.0);
        MetricStats {
            count: n,
            missing,
            mean,
            sd,
            min: xs.first().copied(),
            max: xs.last().copied(),
            p5: q(PERCENTILES[0]),
            p25: q(PERCENTILES[1]),
            p50: q(PERCENTILES[2]),
            p75: q(PERCENTILES[3]),
            p95: q(PERCENTILES[4]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_small_hand_computed_case() {
        // 1, 2, 3, 4, 10 (and a missing value, and a NaN: both missing).
        let s = MetricStats::of([
            Some(4.0),
            None,
            Some(1.0),
            Some(10.0),
            Some(f64::NAN),
            Some(3.0),
            Some(2.0),
        ]);
        assert_eq!(s.count, 5);
        assert_eq!(s.missing, 2);
        assert_eq!(s.mean, Some(4.0));
        // Σ(x − 4)² = 9 + 4 + 1 + 0 + 36 = 50; / 4 = 12.5.
        assert_eq!(s.sd, Some(12.5f64.sqrt()));
        assert_eq!((s.min, s.max), (Some(1.0), Some(10.0)));
        // h = 4p: p5 → 0.2 → 1 + 0.2·1; p25 → 1 → 2; p50 → 2 → 3;
        // p75 → 3 → 4; p95 → 3.8 → 4 + 0.8·6.
        assert!((s.p5.unwrap() - 1.2).abs() < 1e-12);
        assert_eq!(s.p25, Some(2.0));
        assert_eq!(s.p50, Some(3.0));
        assert_eq!(s.p75, Some(4.0));
        assert!((s.p95.unwrap() - 8.8).abs() < 1e-12);
        let one = MetricStats::of([Some(7.0)]);
        assert_eq!(
            (one.mean, one.sd, one.p5, one.p95),
            (Some(7.0), None, Some(7.0), Some(7.0))
        );
        let none = MetricStats::of([None, None]);
        assert_eq!(
            (none.count, none.missing, none.mean, none.p50),
            (0, 2, None, None)
        );
    }
}
