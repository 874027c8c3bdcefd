//! Designs: which parameter values each design point gets.
//!
//! * **Grid** — the full factorial of each parameter's list of values
//!   (`values`, `linspace`, `logspace`), in the order of nested loops over
//!   the parameters in file order: the **first** parameter varies slowest,
//!   the last fastest (point `p`'s index in axis `k` is the `k`-th digit of
//!   `p` in the mixed radix of the axis lengths).
//! * **Random** — each point draws each parameter, in file order, from its
//!   distribution (uniform, normal, log-uniform) on the point's own stream
//!   `rng::Stream::keyed(seed, "study.random", "<point>")`: a point's values
//!   depend on the seed and its index only (not on the shard or thread).
//! * **Latin hypercube** — `n` points; for each parameter `k` a permutation
//!   π_k of `0..n` (Fisher–Yates on the stream `("study.lhs", "<k>")`) and
//!   per point an offset `o ∈ [0, 1)` (stream `("study.lhs.offset",
//!   "<point>")`); the unit coordinate is `(π_k(p) + o) / n`, so each of the
//!   `n` strata of each parameter holds exactly one point.
//! * **Sobol** — `sobol_burley::sample(p, k, seed)` (Owen-scrambled Sobol
//!   points, Burley 2020; at most 2¹⁶ points and 256 parameters), the seed
//!   being the low 32 bits of the study's seed.
//!
//! Latin hypercube and Sobol coordinates `u ∈ [0, 1)` map to values by the
//! parameter's `scale` (linear or log) between `lower` and `upper`, as in a
//! tuning file ([`crate::tune::Parameter::value`]).

use crate::rng::Stream;
use crate::tune::Parameter;
use serde::{Deserialize, Serialize};

/// Largest Sobol design (`sobol_burley`'s sequence length).
pub const SOBOL_MAX_POINTS: usize = 1 << 16;
/// Most parameters of a Sobol design (`sobol_burley::NUM_DIMENSIONS`).
pub const SOBOL_MAX_DIMENSIONS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// A distribution of a random design's parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "distribution", rename_all = "kebab-case")]
pub enum Distribution {
    /// Uniform in `[lower, upper)`.
    Uniform {
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// Normal with `mean` and standard deviation `sd` (Box–Muller from the
    /// point's stream).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// `exp` of a uniform in `[ln lower, ln upper)`.
    LogUniform {
        /// Lower bound (> 0).
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
}

impl Distribution {
    /// One draw from `s`.
    pub fn draw(&self, s: &mut Stream) -> f64 {
        match *self {
            Distribution::Uniform { lower, upper } => lower + s.uniform() * (upper - lower),
            Distribution::Normal { mean, sd } => mean + sd * s.normal(),
            Distribution::LogUniform { lower, upper } => {
                let (a, b) = (lower.ln(), upper.ln());
                (a + s.uniform() * (b - a)).exp().clamp(lower, upper)
            }
        }
    }
}

/// A design, resolved at load.
#[derive(Clone, Debug, PartialEq)]
pub enum Design {
    /// Full factorial of the axes (one list of values per parameter).
    Grid {
        /// The values of each parameter.
        axes: Vec<Vec<f64>>,
    },
    /// Independent draws.
    Random {
        /// Points.
        points: usize,
        /// One distribution per parameter.
        dists: Vec<Distribution>,
        /// Seed of the draws.
        seed: u64,
    },
    /// Latin hypercube.
    Lhs {
        /// Points.
        points: usize,
        /// Bounds and scale of each parameter.
        ranges: Vec<Parameter>,
        /// Stratum of each point, per parameter (`perms[k][p]`).
        perms: Vec<Vec<u32>>,
        /// Seed of the offsets.
        seed: u64,
    },
    /// Owen-scrambled Sobol points.
    Sobol {
        /// Points.
        points: usize,
        /// Bounds and scale of each parameter.
        ranges: Vec<Parameter>,
        /// `sobol_burley`'s seed.
        seed: u32,
    },
}

impl Design {
    /// A Latin hypercube of `points` points over `ranges`, seeded with `seed`.
    pub fn lhs(points: usize, ranges: Vec<Parameter>, seed: u64) -> Self {
        let perms = (0..ranges.len())
            .map(|k| {
                let mut p: Vec<u32> = (0..points as u32).collect();
                Stream::keyed(seed, "study.lhs", &k.to_string()).shuffle(&mut p);
                p
            })
            .collect();
        Design::Lhs {
            points,
            ranges,
            perms,
            seed,
        }
    }

    /// Name of the design kind as in the file: `grid`, `random`, `lhs`, `sobol`.
    pub fn kind(&self) -> &'static str {
        match self {
            Design::Grid { .. } => "grid",
            Design::Random { .. } => "random",
            Design::Lhs { .. } => "lhs",
            Design::Sobol { .. } => "sobol",
        }
    }

    /// Number of design points.
    pub fn points(&self) -> usize {
        match self {
            Design::Grid { axes } => axes.iter().map(Vec::len).product(),
            Design::Random { points, .. }
            | Design::Lhs { points, .. }
            | Design::Sobol { points, .. } => *points,
        }
    }

    /// Grid coordinates of point `p` (index into each axis); `None` for
    /// other designs.
    pub fn grid_index(&self, p: usize) -> Option<Vec<usize>> {
        let Design::Grid { axes } = self else {
            return None;
        };
        let mut idx = vec![0; axes.len()];
        let mut rest = p;
        for k in (0..axes.len()).rev() {
            idx[k] = rest % axes[k].len();
            rest /= axes[k].len();
        }
        Some(idx)
    }

    /// Unit coordinates of point `p` of a Latin hypercube or Sobol design.
    pub fn unit(&self, p: usize) -> Option<Vec<f64>> {
        match self {
            Design::Lhs {
                points,
                perms,
                seed,
                ..
            } => {
                let mut s = Stream::keyed(*seed, "study.lhs.offset", &p.to_string());
                Some(
                    perms
                        .iter()
                        .map(|perm| (f64::from(perm[p]) + s.uniform()) / *points as f64)
                        .collect(),
                )
            }
            Design::Sobol { ranges, seed, .. } => Some(
                (0..ranges.len())
                    .map(|k| f64::from(sobol_burley::sample(p as u32, k as u32, *seed)))
                    .collect(),
            ),
            _ => None,
        }
    }

    /// Parameter values of point `p` (`p < points()`), in file order.
    pub fn values(&self, p: usize) -> Vec<f64> {
        match self {
            Design::Grid { axes } => {
                let idx = self.grid_index(p).unwrap_or_default();
                axes.iter().zip(idx).map(|(a, i)| a[i]).collect()
            }
            Design::Random { dists, seed, .. } => {
                let mut s = Stream::keyed(*seed, "study.random", &p.to_string());
                dists.iter().map(|d| d.draw(&mut s)).collect()
            }
            Design::Lhs { ranges, .. } | Design::Sobol { ranges, .. } => {
                let u = self.unit(p).unwrap_or_default();
                ranges.iter().zip(u).map(|(r, u)| r.value(u)).collect()
            }
        }
    }
}

/// `count` values from `from` to `to`, evenly spaced (both ends included;
/// one value is `from`).
pub fn linspace(from: f64, to: f64, count: usize) -> Vec<f64> {
    match count {
        0 => Vec::new(),
        1 => vec![from],
        n => (0..n)
            .map(|k| {
                if k == n - 1 {
                    to
                } else {
                    from + (to - from) * k as f64 / (n - 1) as f64
                }
            })
            .collect(),
    }
}

/// `count` values from `from` to `to` (both > 0), evenly spaced in the
/// logarithm (both ends included exactly).
pub fn logspace(from: f64, to: f64, count: usize) -> Vec<f64> {
    let (a, b) = (from.ln(), to.ln());
    linspace(a, b, count)
        .into_iter()
        .enumerate()
        .map(|(k, l)| {
            if k == 0 {
                from
            } else if k + 1 == count {
                to
            } else {
                l.exp()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tune::Scale;

    fn range(lower: f64, upper: f64, scale: Scale) -> Parameter {
        Parameter {
            path: "p".into(),
            lower,
            upper,
            scale,
            initial: None,
        }
    }

    #[test]
    fn grid_order_is_nested_loops_first_parameter_slowest() {
        let d = Design::Grid {
            axes: vec![vec![1.0, 2.0], vec![10.0, 20.0, 30.0]],
        };
        assert_eq!(d.points(), 6);
        let all: Vec<Vec<f64>> = (0..6).map(|p| d.values(p)).collect();
        assert_eq!(
            all,
            vec![
                vec![1.0, 10.0],
                vec![1.0, 20.0],
                vec![1.0, 30.0],
                vec![2.0, 10.0],
                vec![2.0, 20.0],
                vec![2.0, 30.0],
            ]
        );
        assert_eq!(d.grid_index(4), Some(vec![1, 1]));
    }

    #[test]
    fn spaces_include_both_ends() {
        assert_eq!(linspace(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(linspace(3.0, 9.0, 1), vec![3.0]);
        let l = logspace(10.0, 1000.0, 3);
        assert_eq!(l[0], 10.0);
        assert_eq!(l[2], 1000.0);
        assert!((l[1] - 100.0).abs() < 1e-9);
    }

    #[test]
    fn latin_hypercube_has_one_point_per_stratum_per_dimension() {
        let n = 37;
        let ranges = vec![
            range(0.0, 1.0, Scale::Linear),
            range(-5.0, 5.0, Scale::Linear),
            range(1.0, 100.0, Scale::Log),
        ];
        let d = Design::lhs(n, ranges.clone(), 11);
        for (k, r) in ranges.iter().enumerate() {
            let mut hit = vec![0usize; n];
            for p in 0..n {
                let u = d.unit(p).unwrap()[k];
                assert!((0.0..1.0).contains(&u));
                hit[(u * n as f64) as usize] += 1;
                // The value is the unit coordinate mapped by the scale.
                assert_eq!(d.values(p)[k], r.value(u));
            }
            assert!(hit.iter().all(|&h| h == 1), "dimension {k}: {hit:?}");
        }
        // Another seed, another design; the same seed, the same one.
        assert_ne!(Design::lhs(n, ranges.clone(), 12).values(0), d.values(0));
        assert_eq!(Design::lhs(n, ranges, 11).values(5), d.values(5));
    }

    #[test]
    fn sobol_points_are_the_crates() {
        let ranges = vec![
            range(0.0, 1.0, Scale::Linear),
            range(2.0, 4.0, Scale::Linear),
        ];
        let d = Design::Sobol {
            points: 64,
            ranges,
            seed: 7,
        };
        for p in 0..64u32 {
            let u = d.unit(p as usize).unwrap();
            assert_eq!(u[0], f64::from(sobol_burley::sample(p, 0, 7)));
            assert_eq!(u[1], f64::from(sobol_burley::sample(p, 1, 7)));
            let v = d.values(p as usize);
            assert_eq!(v[0], u[0]);
            assert_eq!(v[1], 2.0 + u[1] * 2.0);
        }
        // A (0, m, 2)-net in base 2: the first 64 points fill each of the
        // 8 × 8 cells once.
        let mut cells = [0u8; 64];
        for p in 0..64 {
            let u = d.unit(p).unwrap();
            cells[(u[0] * 8.0) as usize * 8 + (u[1] * 8.0) as usize] += 1;
        }
        assert!(cells.iter().all(|&c| c == 1));
    }

    #[test]
    fn random_points_depend_on_seed_and_index_only() {
        let d = Design::Random {
            points: 1000,
            dists: vec![
                Distribution::Uniform {
                    lower: 2.0,
                    upper: 3.0,
                },
                Distribution::Normal { mean: 5.0, sd: 0.5 },
                Distribution::LogUniform {
                    lower: 1.0,
                    upper: 1e4,
                },
            ],
            seed: 3,
        };
        assert_eq!(d.values(17), d.values(17));
        assert_ne!(d.values(17), d.values(18));
        let n = 1000.0;
        let (mut m0, mut m1, mut below100) = (0.0, 0.0, 0);
        for p in 0..1000 {
            let v = d.values(p);
            assert!((2.0..3.0).contains(&v[0]));
            assert!((1.0..=1e4).contains(&v[2]));
            m0 += v[0] / n;
            m1 += v[1] / n;
            below100 += usize::from(v[2] < 100.0);
        }
        // Means within 5 standard errors; half the log-uniform below 100.
        assert!((m0 - 2.5).abs() < 5.0 * (1.0f64 / 12.0 / n).sqrt(), "{m0}");
        assert!((m1 - 5.0).abs() < 5.0 * 0.5 / n.sqrt(), "{m1}");
        assert!((below100 as f64 / n - 0.5).abs() < 5.0 * (0.25f64 / n).sqrt());
    }
}
