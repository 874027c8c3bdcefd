//! The `neighbours` delay model: each follower's own state current, its
//! in-neighbours' delayed by τ (what a receiver of the neighbours' messages
//! has), the leader held still (its delayed state is the constant
//! reference):
//!
//! ```text
//! q̈_i = −a·q̇_i − Σ_j a_ij·[b·(q̇_i(t) − q̇_j(t−τ)) + c·(q_i(t) − q_j(t−τ))].
//! ```
//!
//! **(N1)** Its characteristic equation no longer decouples by eigenvalue:
//! `det(P(s)·I + Q(s)·(Δ − A·e^{−sτ})) = 0` with `P = s² + a s`,
//! `Q = b s + c`, `Δ` the followers' in-degrees (the leader's weight
//! included: it grounds them) and `A` the adjacency among the followers
//! (the leader's row and column removed, as for `L_ff = Δ − A`).
//!
//! **(N2) Generalised Nyquist.** `P·I + Q·Δ − Q·A·e^{−sτ} =
//! M(s)·(I − e^{−sτ}K(s))` with `M = diag(P + d_i Q)` and
//! `K = M⁻¹·Q·A`, so `s = jω` is a root iff `e^{jωτ}` is an eigenvalue ν of
//! `K(jω)`: a crossing needs `|ν(ω)| = 1` and then `τ = (arg ν mod 2π)/ω`
//! (the system is real, so ω > 0 suffices). At τ = 0 the equation is the
//! uniform one, `det(P I + Q L_ff)`, stable iff every mode λ of `L_ff` is.
//!
//! **(N3) Where to look.** For any positive w, `ρ(K) ≤ max_i |Q|·r_i/|P +
//! d_iQ|` with `r_i = (A w)_i / w_i` (the ∞-norm after the similarity
//! `diag(w)`); `w = L_ff⁻¹Δ·1` gives `r_i < d_i`. A crossing therefore
//! needs `|P + d_iQ|² ≤ r_i²|Q|²` for some i: for each follower the
//! crossing quadratic (D2) of its own loop `(p₁ + d_iq₁, p₀ + d_iq₀)` with
//! `|μ| = r_i`, which gives closed frequency intervals. Outside them no
//! eigenvalue reaches the unit circle.
//!
//! **(N4) The sweep** ([`neighbours_margin`]): on a logarithmic grid of
//! [`GRID_PER_DECADE`] points per decade (at least [`GRID_MIN`] per
//! interval) the eigenvalues of `K(jω)` (nalgebra's complex Schur
//! decomposition, `n × n`); where the number outside the unit circle
//! changes between two grid points, bisection to a relative 1e-13 locates
//! the crossing; a local maximum of the spectral radius above 0.9 with no
//! change of count is refined by golden-section search, so that a locus that
//! touches the circle between two grid points is not missed. The grid's
//! eigenvalue problems run in parallel (rayon), collected in order. The margin is
//! the least τ over the crossings. A graph where every follower hears only
//! the leader has `A = 0`: no crossing, every delay tolerated.
//!
//! **(N5) Sampled** ([`neighbours_sampled_margin`]): the loop of (D6) with
//! the neighbours' samples `d` periods old,
//! `det(z^d·M_T(z) − N_T(z)·A) = 0`, `M_T = diag(D_T,i)` with `D_T,i` the
//! hold polynomial of follower i's own loop. On `z = e^{jθ}` a root needs an
//! eigenvalue `ν = e^{jdθ}` of `K_T(θ) = M_T⁻¹N_T·A`; the sweep runs over
//! `θ ∈ (0, π)` (intervals from the quadratic in `1 − cos θ`, as (D7)), and
//! the count (D7) takes each crossing twice (its mirror at −θ) plus the
//! eigenvalues of `K_T(π)` outside the circle for the end point.
//!
//! **(N6) Small gain** ([`neighbours_small_gain`]): if the bound of (N3) is
//! below 1 at every frequency, no root ever reaches the axis (circle) and a
//! loop stable without delay stays stable for every delay. Sufficient, not
//! necessary; O(E) with w from [`JACOBI_SWEEPS`] Jacobi sweeps of
//! `w ← 1 + Δ⁻¹A w` (any positive w is valid). This is what large graphs
//! get: the sweep needs an `n × n` eigenvalue problem per frequency.
//!
//! **Validation** (unit tests): on circulant graphs (every follower hears
//! the leader with one weight and its followers in a ring) (N1) factors
//! into (D1) with `p₁ = a + b d`, `p₀ = c d`, `μ = −α` for each eigenvalue
//! α of A, and the sweep agrees with the closed form; a time-domain
//! simulation of the delayed linear system converges at 0.9× the margin and
//! diverges at 1.1×; the sampled margin agrees with the recursion of the
//! sampled system run at `d` and `d + 1` periods.

use super::{
    DelayMargin, DelayQuasiPolynomial, Progression, SampledMargin, circle_square, eval_in_w,
    first_unstable_periods, real_quadratic_roots, theta_of,
};
use crate::graph::spectrum::SCHUR_EPSILON;
use crate::graph::{Complex64, Digraph, GraphError, ModeModel};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};

/// Largest followers' block the sweep is run on: each frequency costs an
/// `n × n` complex eigenvalue problem (nalgebra's complex Schur
/// decomposition, about 7 ms at n = 59 on one core, O(n³)) and a sweep takes
/// several hundred frequencies per channel; above, [`neighbours_small_gain`].
pub const SWEEP_MAX_FOLLOWERS: usize = 40;

/// Grid points per decade of frequency in the continuous sweep.
pub const GRID_PER_DECADE: usize = 120;

/// Grid points per interval at least.
pub const GRID_MIN: usize = 48;

/// Grid points over `θ ∈ [0, π]` in the sampled sweep (pro rata for an
/// interval, at least [`GRID_MIN`]).
pub const GRID_THETA: usize = 320;

/// Relative widening of the sweep's intervals beyond the roots of the
/// bound (N3), where an eigenvalue can sit on the circle (a circulant graph
/// makes the bound tight).
const WIDEN: f64 = 1e-6;

/// Jacobi sweeps for the weights of the small-gain test.
pub const JACOBI_SWEEPS: usize = 64;

/// Why the sweep failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// The Schur iteration did not converge at one frequency.
    #[error(
        "the eigenvalue iteration did not converge on the {size}×{size} loop matrix at frequency {frequency}"
    )]
    EigenNoConvergence {
        /// Size of the block.
        size: usize,
        /// ω [rad/s] or θ [rad].
        frequency: f64,
    },
}

/// The followers' block of a leader–follower graph, dense: what (N1)–(N5)
/// need.
#[derive(Clone, Debug, PartialEq)]
pub struct FollowerBlock {
    /// The agents of the block (every agent but the leader), in order.
    pub agents: Vec<usize>,
    /// Their in-degrees `d_i` (the leader's weight included).
    pub degree: Vec<f64>,
    /// `A`: the adjacency among them (row i = what agent i receives).
    pub adjacency: DMatrix<f64>,
    /// `r_i = (A w)_i / w_i` with `w = L_ff⁻¹Δ·1` (N3).
    pub weighted: Vec<f64>,
    /// The eigenvalues of `L_ff = Δ − A`.
    pub lambdas: Vec<Complex64>,
}

impl FollowerBlock {
    /// The block of `graph` without `leader`. Dense: callers keep it to
    /// [`SWEEP_MAX_FOLLOWERS`].
    pub fn new(graph: &Digraph, leader: usize) -> Result<Self, GraphError> {
        let lambdas = graph.reduced_laplacian_eigenvalues(leader)?;
        let agents: Vec<usize> = (0..graph.len()).filter(|&i| i != leader).collect();
        let n = agents.len();
        let index = |j: usize| if j < leader { j } else { j - 1 };
        let mut adjacency = DMatrix::zeros(n, n);
        let degree: Vec<f64> = agents.iter().map(|&i| graph.in_degree_of(i)).collect();
        for (r, &i) in agents.iter().enumerate() {
            for (j, w) in graph.neighbors_in(i) {
                if j != leader {
                    adjacency[(r, index(j))] = w;
                }
            }
        }
        let l_ff = DMatrix::from_diagonal(&DVector::from_vec(degree.clone())) - &adjacency;
        let w = l_ff
            .lu()
            .solve(&DVector::from_vec(degree.clone()))
            .filter(|w| w.iter().all(|&x| x > 0.0 && x.is_finite()))
            .unwrap_or_else(|| DVector::from_element(n, 1.0));
        let aw = &adjacency * &w;
        let weighted = (0..n).map(|i| aw[i] / w[i]).collect();
        Ok(FollowerBlock {
            agents,
            degree,
            adjacency,
            weighted,
            lambdas,
        })
    }

    /// Number of agents in the block.
    pub fn len(&self) -> usize {
        self.agents.len()
    }

    /// True for a block of no agent.
    pub fn is_empty(&self) -> bool {
        self.agents.is_empty()
    }
}

/// Follower i's own loop: the undelayed part `P + d_i Q`, the delayed `Q`.
pub(super) fn own_loop(base: &DelayQuasiPolynomial, d: f64) -> DelayQuasiPolynomial {
    DelayQuasiPolynomial {
        p1: base.p1 + d * base.q1,
        p0: base.p0 + d * base.q0,
        q1: base.q1,
        q0: base.q0,
    }
}

/// The u = ω² interval where `|P + dQ|² ≤ r²|Q|²` (N3), if any.
fn continuous_interval(l: &DelayQuasiPolynomial, r: f64) -> Option<(f64, f64)> {
    let m = r * r;
    let b = l.p1 * l.p1 - 2.0 * l.p0 - m * l.q1 * l.q1;
    let c = l.p0 * l.p0 - m * l.q0 * l.q0;
    let roots = real_quadratic_roots(1.0, b, c);
    let hi = roots.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let lo = roots.iter().copied().fold(f64::INFINITY, f64::min);
    (roots.len() == 2 && hi > 0.0 && hi.is_finite()).then_some((lo.max(0.0), hi))
}

/// The y = 1 − cos θ intervals in [0, 2] where `|D_T,i|² ≤ r²|N_T|²` (N5).
pub(super) fn sampled_intervals(d: [f64; 3], n: [f64; 3], r: f64) -> Vec<(f64, f64)> {
    let (cd, cn) = (circle_square(d), circle_square(n));
    let m = r * r;
    let f = [cd[0] - m * cn[0], cd[1] - m * cn[1], cd[2] - m * cn[2]];
    let value = |y: f64| (f[0] * y + f[1]) * y + f[2];
    let mut cuts: Vec<f64> = real_quadratic_roots(f[0], f[1], f[2])
        .into_iter()
        .filter(|&y| y > 0.0 && y < 2.0)
        .collect();
    cuts.push(0.0);
    cuts.push(2.0);
    cuts.sort_by(f64::total_cmp);
    cuts.windows(2)
        .filter(|w| w[1] > w[0] && value((w[0] + w[1]) / 2.0) <= 0.0)
        .map(|w| (w[0], w[1]))
        .collect()
}

/// Merges overlapping intervals (sorted by start).
fn merge(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (lo, hi) in v {
        match out.last_mut() {
            Some(last) if lo <= last.1 => last.1 = last.1.max(hi),
            _ => out.push((lo, hi)),
        }
    }
    out
}

/// The eigenvalues of a complex matrix (complex Schur decomposition).
/// Deflation at [`SCHUR_EPSILON`] from the start: at `f64::EPSILON` the
/// iteration often never deflates on these matrices and would spend its
/// whole iteration limit first (see [`crate::graph::spectrum`]).
fn eigenvalues(k: DMatrix<Complex64>, frequency: f64) -> Result<Vec<Complex64>, SweepError> {
    let size = k.nrows();
    if size == 1 {
        return Ok(vec![k[(0, 0)]]);
    }
    nalgebra::linalg::Schur::try_new(k, SCHUR_EPSILON, 1000 * size)
        .and_then(|s| s.eigenvalues())
        .map(|v| v.iter().copied().collect())
        .ok_or(SweepError::EigenNoConvergence { size, frequency })
}

/// A crossing found by the sweep: an eigenvalue ν of K with |ν| = 1 at
/// frequency `at`.
#[derive(Clone, Copy, Debug)]
struct SweepCrossing {
    at: f64,
    nu: Complex64,
    /// The count outside the circle drops as the frequency grows (D4, (D7)).
    destabilising: bool,
}

/// The sweep (N4) over `intervals` of a frequency (ω, logarithmic grid, or
/// θ, linear grid), with `k_at(x)` the loop matrix at x.
struct Sweep<F: Fn(f64) -> DMatrix<Complex64> + Sync> {
    k_at: F,
    log: bool,
}

impl<F: Fn(f64) -> DMatrix<Complex64> + Sync> Sweep<F> {
    fn eig(&self, x: f64) -> Result<Vec<Complex64>, SweepError> {
        eigenvalues((self.k_at)(x), x)
    }

    fn mid(&self, a: f64, b: f64) -> f64 {
        if self.log && a > 0.0 {
            (a * b).sqrt()
        } else {
            (a + b) / 2.0
        }
    }

    fn run(&self, intervals: &[(f64, f64)]) -> Result<Vec<SweepCrossing>, SweepError> {
        let mut out = Vec::new();
        for &(lo, hi) in intervals {
            if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
                continue;
            }
            let n = if self.log {
                GRID_MIN.max((GRID_PER_DECADE as f64 * (hi / lo).log10()).ceil() as usize)
            } else {
                GRID_MIN.max((GRID_THETA as f64 * (hi - lo) / PI).ceil() as usize)
            };
            let xs: Vec<f64> = (0..=n)
                .map(|k| {
                    let t = k as f64 / n as f64;
                    if self.log {
                        lo * (hi / lo).powf(t)
                    } else {
                        lo + (hi - lo) * t
                    }
                })
                .collect();
            // The grid in parallel, collected in order.
            let grid: Vec<(usize, f64)> = xs
                .par_iter()
                .map(|&x| {
                    let ev = self.eig(x)?;
                    Ok((
                        count_outside(&ev),
                        ev.iter().map(|z| z.norm()).fold(0.0, f64::max),
                    ))
                })
                .collect::<Result<_, SweepError>>()?;
            let (counts, radii): (Vec<usize>, Vec<f64>) = grid.into_iter().unzip();
            for k in 0..xs.len() - 1 {
                self.locate(xs[k], counts[k], xs[k + 1], counts[k + 1], 64, &mut out)?;
            }
            // A locus that touches the circle between grid points.
            for k in 1..xs.len() - 1 {
                let peak = radii[k] > radii[k - 1] && radii[k] > radii[k + 1];
                if !peak
                    || radii[k] <= 0.9
                    || counts[k - 1] != counts[k]
                    || counts[k] != counts[k + 1]
                {
                    continue;
                }
                let (mut a, mut b) = (xs[k - 1], xs[k + 1]);
                let r = (5f64.sqrt() - 1.0) / 2.0;
                let mut x1 = b - r * (b - a);
                let mut x2 = a + r * (b - a);
                let radius = |x: f64| -> Result<f64, SweepError> {
                    Ok(self.eig(x)?.iter().map(|z| z.norm()).fold(0.0, f64::max))
                };
                let (mut g1, mut g2) = (radius(x1)?, radius(x2)?);
                for _ in 0..40 {
                    if g1 >= g2 {
                        b = x2;
                        x2 = x1;
                        g2 = g1;
                        x1 = b - r * (b - a);
                        g1 = radius(x1)?;
                    } else {
                        a = x1;
                        x1 = x2;
                        g1 = g2;
                        x2 = a + r * (b - a);
                        g2 = radius(x2)?;
                    }
                }
                let top = if g1 >= g2 { x1 } else { x2 };
                let c_top = count_outside(&self.eig(top)?);
                if c_top != counts[k] {
                    self.locate(xs[k - 1], counts[k - 1], top, c_top, 64, &mut out)?;
                    self.locate(top, c_top, xs[k + 1], counts[k + 1], 64, &mut out)?;
                }
            }
        }
        Ok(out)
    }

    /// Bisects `[a, b]` (counts `ca`, `cb` outside the circle) down to the
    /// points where the count changes and records the eigenvalues that
    /// cross there.
    fn locate(
        &self,
        a: f64,
        ca: usize,
        b: f64,
        cb: usize,
        depth: usize,
        out: &mut Vec<SweepCrossing>,
    ) -> Result<(), SweepError> {
        if ca == cb {
            return Ok(());
        }
        let m = self.mid(a, b);
        if depth == 0 || b - a <= 1e-13 * b.abs() || m <= a || m >= b {
            let mut ev = self.eig(m)?;
            ev.sort_by(|x, y| (x.norm() - 1.0).abs().total_cmp(&(y.norm() - 1.0).abs()));
            for &nu in ev.iter().take(ca.abs_diff(cb)) {
                out.push(SweepCrossing {
                    at: m,
                    nu,
                    destabilising: ca > cb,
                });
            }
            return Ok(());
        }
        let cm = count_outside(&self.eig(m)?);
        self.locate(a, ca, m, cm, depth - 1, out)?;
        self.locate(m, cm, b, cb, depth - 1, out)
    }
}

fn count_outside(ev: &[Complex64]) -> usize {
    ev.iter().filter(|z| z.norm() > 1.0).count()
}

/// `K = diag(row_scale)·A` (N2).
fn scaled_rows(a: &DMatrix<f64>, row_scale: impl Fn(usize) -> Complex64) -> DMatrix<Complex64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| row_scale(i) * a[(i, j)])
}

/// The continuous-time margin of the neighbours model (N1)–(N4) for one
/// channel on `block`.
pub fn neighbours_margin(
    model: &ModeModel,
    block: &FollowerBlock,
) -> Result<DelayMargin, SweepError> {
    let base = model.uniform_delay();
    if !block.lambdas.iter().all(|&l| base.stable_without_delay(l)) {
        return Ok(DelayMargin::UnstableWithoutDelay);
    }
    let intervals = merge(
        block
            .degree
            .iter()
            .zip(&block.weighted)
            .filter_map(|(&d, &r)| continuous_interval(&own_loop(&base, d), r))
            .map(|(lo, hi)| {
                // Slightly wider than the bound's roots, where |ν| can be 1.
                let lo = lo.max(hi * 1e-16).sqrt() * (1.0 - WIDEN);
                (lo, hi.sqrt() * (1.0 + WIDEN))
            })
            .collect(),
    );
    let sweep = Sweep {
        k_at: |omega: f64| {
            let s = Complex64::new(0.0, omega);
            let (p, q) = (base.undelayed(s), base.delayed(s));
            scaled_rows(&block.adjacency, |i| q / (p + q * block.degree[i]))
        },
        log: true,
    };
    Ok(sweep
        .run(&intervals)?
        .into_iter()
        .map(|c| (c.nu.arg().rem_euclid(TAU) / c.at, c.at))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(DelayMargin::Unbounded, |(tau, omega)| DelayMargin::Finite {
            tau,
            omega,
        }))
}

/// The margin of the neighbours model sampled at the control period
/// `period` (N5): whole periods of delay of the neighbours' samples.
pub fn neighbours_sampled_margin(
    model: &ModeModel,
    block: &FollowerBlock,
    period: f64,
) -> Result<SampledMargin, SweepError> {
    let base = model.uniform_delay();
    if !block
        .lambdas
        .iter()
        .all(|&l| base.sampled_stable_without_delay(l, period))
    {
        return Ok(SampledMargin::UnstableWithoutDelay);
    }
    let (_, n) = base.zero_order_hold(period);
    let own: Vec<[f64; 3]> = block
        .degree
        .iter()
        .map(|&d| own_loop(&base, d).zero_order_hold(period).0)
        .collect();
    let intervals = merge(
        own.iter()
            .zip(&block.weighted)
            .flat_map(|(&d, &r)| sampled_intervals(d, n, r))
            .map(|(lo, hi)| {
                (
                    theta_of(lo) * (1.0 - WIDEN),
                    (theta_of(hi) * (1.0 + WIDEN)).min(PI),
                )
            })
            .collect(),
    );
    let k_at = |theta: f64| {
        let y = 2.0 * (theta / 2.0).sin().powi(2);
        let nz = eval_in_w(n, theta, y);
        scaled_rows(&block.adjacency, |i| nz / eval_in_w(own[i], theta, y))
    };
    let endpoint = count_outside(&eigenvalues(k_at(PI), PI)?) as i64;
    let sweep = Sweep { k_at, log: false };
    let progressions: Vec<Progression> = sweep
        .run(&intervals)?
        .into_iter()
        .filter(|c| c.at > 0.0 && c.at < PI)
        .map(|c| Progression {
            start: c.nu.arg().rem_euclid(TAU) / c.at,
            step: TAU / c.at,
            weight: if c.destabilising { 2 } else { -2 },
        })
        .collect();
    Ok(match first_unstable_periods(&progressions, endpoint) {
        Some(d) => SampledMargin::Periods {
            periods: d - 1,
            period,
        },
        None => SampledMargin::Unbounded,
    })
}

/// What the small-gain test (N6) proves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SmallGain {
    /// No root reaches the imaginary axis for any delay (continuous time).
    pub continuous: bool,
    /// No root reaches the unit circle for any whole number of periods.
    pub sampled: bool,
}

/// The small-gain test (N6) on a graph of any size, O(E·[`JACOBI_SWEEPS`]):
/// true where the bound of (N3) stays below 1 at every frequency. Together
/// with stability without delay (checked separately) it proves the
/// neighbours model stable for every delay.
pub fn neighbours_small_gain(
    model: &ModeModel,
    graph: &Digraph,
    leader: usize,
    period: f64,
) -> Result<SmallGain, GraphError> {
    if leader >= graph.len() {
        return Err(GraphError::AgentOutOfRange {
            agent: leader,
            agents: graph.len(),
        });
    }
    let n = graph.len();
    let in_block = |j: usize| j != leader;
    let mut w = vec![1.0; n];
    let mut next = vec![1.0; n];
    let mut proves = SmallGain {
        continuous: true,
        sampled: true,
    };
    for i in (0..n).filter(|&i| in_block(i)) {
        if graph.in_degree_of(i).partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            proves = SmallGain {
                continuous: false,
                sampled: false,
            };
        }
    }
    if !proves.continuous {
        return Ok(proves);
    }
    for _ in 0..JACOBI_SWEEPS {
        for i in (0..n).filter(|&i| in_block(i)) {
            let s: f64 = graph
                .neighbors_in(i)
                .filter(|&(j, _)| in_block(j))
                .map(|(j, a)| a * w[j])
                .sum();
            next[i] = 1.0 + s / graph.in_degree_of(i);
        }
        std::mem::swap(&mut w, &mut next);
    }
    let base = model.uniform_delay();
    let (_, nh) = base.zero_order_hold(period);
    for i in (0..n).filter(|&i| in_block(i)) {
        let r: f64 = graph
            .neighbors_in(i)
            .filter(|&(j, _)| in_block(j))
            .map(|(j, a)| a * w[j])
            .sum::<f64>()
            / w[i];
        let own = own_loop(&base, graph.in_degree_of(i));
        if proves.continuous {
            // |P + dQ|² − r²|Q|² > 0 for all ω² ≥ 0.
            let zero = own.p0 * own.p0 - r * r * own.q0 * own.q0;
            proves.continuous = zero > 0.0 && continuous_interval(&own, r).is_none();
        }
        if proves.sampled {
            let d = own.zero_order_hold(period).0;
            proves.sampled = sampled_intervals(d, nh, r).is_empty();
        }
        if !proves.continuous && !proves.sampled {
            break;
        }
    }
    Ok(proves)
}
