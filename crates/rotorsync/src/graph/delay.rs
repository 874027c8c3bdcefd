//! Delay margins of the consensus channels: how long a communication delay
//! τ each linearised channel ([`ModeModel`]) tolerates before a root of its
//! characteristic equation reaches the imaginary axis (continuous time) or
//! the unit circle (the loop sampled at the control period). Three delay
//! models, after issue 11's network:
//!
//! * **uniform** — the whole consensus term delayed, the agent's own damping
//!   not: `q̈ = −a·q̇(t) − L·(b·q̇(t−τ) + c·q(t−τ))`. It decouples by the
//!   eigenvalues λ of the followers' block `L_ff` of the Laplacian, complex λ
//!   included ([`uniform_margin`], [`uniform_sampled_margin`]);
//! * **uniform, sampled** — the same loop with the control computed from
//!   samples every `T` and held (a zero-order hold, as the simulation does),
//!   the consensus term `d` whole periods old;
//! * **neighbours** — own state current, neighbours' delayed
//!   ([`neighbours`]): it does not decouple.
//!
//! # The equations
//!
//! **(D1) The characteristic quasi-polynomial** ([`DelayQuasiPolynomial`]).
//! Every case below is one second-order loop with one delayed feedback,
//!
//! ```text
//! P(s) + μ·Q(s)·e^{−sτ} = 0,   P(s) = s² + p₁s + p₀,   Q(s) = q₁s + q₀,
//! ```
//!
//! with real `p₁, p₀, q₁, q₀` and a complex multiplier μ. The uniform model's
//! mode λ ([`ModeModel::uniform_delay`]) is `p₁ = a, p₀ = 0, q₁ = b, q₀ = c,
//! μ = λ`:
//!
//! ```text
//! s² + a·s + λ·(b·s + c)·e^{−sτ} = 0.                                   (U)
//! ```
//!
//! x and y (Eq. 26): `a = k`, `b = 0`, `c = K`, i.e. `s² + k s + Kλ e^{−sτ}`;
//! altitude (Eq. 29) and yaw (Eq. 32) feed back relative rates too: `a = 0`,
//! `s² + λ(b s + c) e^{−sτ}` with `b, c` the rate and position gains over the
//! mass or the inertia `I_zz`.
//!
//! **(D2) Crossing frequencies.** A root at `s = jω` needs
//! `|P(jω)| = |μ|·|Q(jω)|`; squared, with `u = ω²`,
//!
//! ```text
//! F(u) = u² + (p₁² − 2p₀ − |μ|²q₁²)·u + p₀² − |μ|²q₀² = 0,
//! ```
//!
//! a quadratic in ω² solved without cancellation ([`real_quadratic_roots`])
//! after scaling the frequencies to unit size. For (U) its constant term is
//! `−|λ|²c² < 0`: exactly one positive root, so one crossing frequency
//! (`ω² = (|λ|²b² − a² + √((a² − |λ|²b²)² + 4|λ|²c²))/2`).
//!
//! **(D3) Phase condition.** At a crossing `e^{jωτ} = ν(ω) := −μQ(jω)/P(jω)`
//! (|ν| = 1), so the delays are `τ_k = (arg ν mod 2π)/ω + 2πk/ω` for ω > 0.
//! A complex μ breaks the symmetry between `jω` and `−jω`: the negative
//! root `−√u` is a crossing too, with `τ_k = (−arg ν mod 2π)/|ω| + 2πk/|ω|`.
//! For the x channel and a real λ this is `τ₀ = atan(a/ω)/ω`.
//!
//! **(D4) Direction.** `sign Re(ds/dτ) = sign F′(ω²)` at a crossing (Cooke
//! and van den Driessche 1986; it follows from differentiating (D1) and also
//! holds for complex μ because `|P|² − |μ|²|Q|²` is even in ω): a root
//! enters the right half-plane where `F′ > 0`.
//!
//! **(D5) Margin.** `τ* = min τ₀` over the crossings when (D1) is stable at
//! τ = 0 (both roots of `s² + (p₁ + μq₁)s + p₀ + μq₀` in the open left
//! half-plane); the roots move continuously with τ and (D1) is of retarded
//! type (the delay multiplies at most s¹), so nothing changes before the
//! first crossing, which is therefore destabilising. `τ* = 0` when the loop
//! is not stable without delay ([`DelayMargin::UnstableWithoutDelay`]; e.g.
//! `a = b = 0`: `s² + cλ` is undamped), `τ* = ∞` without a crossing
//! ([`DelayMargin::Unbounded`]; impossible for (U), but the general form
//! reaches it, e.g. in the neighbours model).
//!
//! # Sampling
//!
//! The simulation computes each control from samples at the control
//! instants `kT` and holds it for one period. For a slow loop
//! (`ωT ≪ 1`) the hold acts as about `T/2` of extra delay
//! (`(1 − e^{−sT})/(sT) ≈ e^{−sT/2}`), so the margin of the sampled loop is
//! near `τ* − T/2`. The paper's altitude loop crosses at `ωT ≈ 1.3` at
//! `T = 1 ms`, where that estimate means nothing, so rotorsync computes the
//! sampled loop exactly instead ([`uniform_sampled_margin`]).
//!
//! **(D6) The sampled loop.** A double integrator held over `T`:
//! `q_{k+1} = q_k + T·v_k + T²/2·u_k`, `v_{k+1} = v_k + T·u_k`, with
//! `u_k = −(p₁v_k + p₀q_k) − μ(q₁v_{k−d} + q₀q_{k−d})`, the consensus term
//! `d` whole periods old (what a receiver holding the latest message sees
//! when messages are broadcast at the control instants with a latency in
//! `((d − 1)T, dT]`). Its characteristic polynomial, of degree `d + 2`, is
//!
//! ```text
//! z^d·D_T(z) + μ·N_T(z) = 0,   D_T = (z−1)² + p₁T(z−1) + p₀T²(z+1)/2,
//!                               N_T = q₁T(z−1) + q₀T²(z+1)/2.
//! ```
//!
//! **(D7) Unit-circle crossings.** A root at `z = e^{jθ}` needs
//! `|D_T| = |μ|·|N_T|`, a quadratic in `y = 1 − cos θ` (both polynomials are
//! written in powers of `z − 1`, so small θ keeps its digits); the phase gives
//! the delays `δ_k = (±arg ν mod 2π)/|θ| + 2πk/|θ|`, `ν = −μN_T/D_T`, now in
//! periods and real-valued. Only whole `d` exist, so the count of roots
//! outside the circle is taken from the argument principle: with
//! `W_δ(θ) = D_T(e^{jθ}) + μN_T(e^{jθ})e^{−jδθ}` on `θ ∈ [−π, π]`, the number
//! of unstable roots at a whole `d` is
//!
//! ```text
//! N_u(d) = Σ_c s_c·#{k ≥ 0 : δ_{c,k} ≤ d} + d·[|ν(π)| > 1],
//! ```
//!
//! where `s_c = +1` at a crossing where `|D_T|² − |μ|²|N_T|²` increases with
//! y (a root leaves the circle, as (D4)), `−1` where it decreases, and the last
//! term is the end point `θ = ±π`, where `W_δ` is not closed for a fractional
//! δ. The sampled margin is the number of whole periods before the first `d`
//! with `N_u(d) > 0` ([`SampledMargin`]). A unit test checks `N_u` against the
//! roots of the degree-`d + 2` polynomial for every `d` up to 60.
//!
//! # Large graphs
//!
//! Without the spectrum, every eigenvalue of `L_ff` lies in
//! [`EigenvalueRegion`]: `L_ff = s·I − P` with `P ≥ 0` for `s = max d_in`,
//! so `|λ − s| ≤ ρ(P) = s − λ_min` (λ_min the Perron eigenvalue, bounded below
//! by the certified enclosure of [`super::SlowestMode`]), and
//! `|λ| ≤` [`super::Digraph::gershgorin_bound`]. The set of μ for which (D1)
//! has a root on the axis at delay τ is the curve
//! `Γ_τ = {−P(jω)e^{jωτ}/Q(jω) : ω ∈ ℝ}`, which passes through `μ = 0`
//! (`P(0) = 0` for (U)) and leaves to infinity; the region does not contain
//! 0, so `Γ_τ` meets the region only by crossing its boundary. Hence the
//! least margin over the region is the least over its boundary
//! ([`region_uniform_margin`]; for the sampled loop `Γ_d` is a closed curve
//! through 0, and the same holds, [`region_sampled_margin`]). A symmetric
//! block (undirected links, equal weights) has real eigenvalues: the region
//! is then the real segment, minimised over. It is a lower
//! bound on the channel's margin (a guaranteed one up to the numerical
//! minimisation along the boundary: 256 samples per arc and a golden-section
//! refinement of the best), while the margin at λ_min, a mode that exists,
//! is an upper bound.

pub mod neighbours;
pub mod scenario;
#[cfg(test)]
mod tests;

pub use scenario::{
    Analysis, ChannelDelayMargins, DelayMarginError, GraphDelayMargins, NeighboursMargins,
    NeighboursMethod, follower_channel_models, graph_delay_margins, scenario_delay_margins,
};

use super::modes::{ModeModel, quadratic_roots};
use super::{Complex64, Digraph, GraphError};
use serde::Serialize;
use std::f64::consts::{PI, TAU};

/// The characteristic quasi-polynomial (D1) of a second-order loop with one
/// delayed feedback: `s² + p₁s + p₀ + μ·(q₁s + q₀)·e^{−sτ}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DelayQuasiPolynomial {
    /// Undelayed velocity feedback p₁ (the uniform model's `a`) [1/s].
    pub p1: f64,
    /// Undelayed position feedback p₀ (0 in the uniform model) [1/s²].
    pub p0: f64,
    /// Delayed velocity feedback q₁ (the channel's `b`) [1/s].
    pub q1: f64,
    /// Delayed position feedback q₀ (the channel's `c`) [1/s²].
    pub q0: f64,
}

/// The delay margin τ* of a continuous-time loop (D5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DelayMargin {
    /// Not asymptotically stable even without delay: margin 0.
    UnstableWithoutDelay,
    /// At `tau` a root reaches the imaginary axis at `s = j·omega`.
    Finite {
        /// τ* [s].
        tau: f64,
        /// The crossing frequency ω [rad/s]; negative for a root at `−j|ω|`
        /// (possible with a complex λ).
        omega: f64,
    },
    /// No root ever reaches the axis: stable for every constant delay.
    Unbounded,
}

impl DelayMargin {
    /// τ* [s]: 0 when unstable without delay, +∞ when unbounded.
    pub fn tau(&self) -> f64 {
        match *self {
            DelayMargin::UnstableWithoutDelay => 0.0,
            DelayMargin::Finite { tau, .. } => tau,
            DelayMargin::Unbounded => f64::INFINITY,
        }
    }
}

/// The delay margin of the sampled loop (D6): how many whole control
/// periods of delay it tolerates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SampledMargin {
    /// The sampled loop is not stable even without delay.
    UnstableWithoutDelay,
    /// Stable for `0..=periods` periods of delay, unstable at `periods + 1`.
    Periods {
        /// Whole periods tolerated.
        periods: u64,
        /// The control period T [s].
        period: f64,
    },
    /// Stable for every whole number of periods (none of the crossings (D7)
    /// destabilises it).
    Unbounded,
}

impl SampledMargin {
    /// The longest delay tolerated [s]: `periods·T`; 0 when unstable
    /// without delay, +∞ when unbounded.
    pub fn tolerated(&self) -> f64 {
        match *self {
            SampledMargin::UnstableWithoutDelay => 0.0,
            SampledMargin::Periods { periods, period } => periods as f64 * period,
            SampledMargin::Unbounded => f64::INFINITY,
        }
    }

    /// The shortest delay that destabilises the loop [s]: `(periods + 1)·T`,
    /// 0 when unstable without delay, `None` when unbounded.
    pub fn first_unstable(&self) -> Option<f64> {
        match *self {
            SampledMargin::UnstableWithoutDelay => Some(0.0),
            SampledMargin::Periods { periods, period } => Some((periods + 1) as f64 * period),
            SampledMargin::Unbounded => None,
        }
    }

    /// An ordering key: −1 when unstable without delay, the periods
    /// tolerated, +∞ when unbounded.
    pub fn key(&self) -> f64 {
        match *self {
            SampledMargin::UnstableWithoutDelay => -1.0,
            SampledMargin::Periods { periods, .. } => periods as f64,
            SampledMargin::Unbounded => f64::INFINITY,
        }
    }
}

/// One crossing of the imaginary axis (D2)–(D4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Crossing {
    /// ω [rad/s], negative for a root at `−j|ω|`.
    pub omega: f64,
    /// The first delay at which the root is there [s].
    pub tau: f64,
    /// It is there again every `repeat = 2π/|ω|` seconds of delay.
    pub repeat: f64,
    /// True when the root moves into the right half-plane as τ grows (D4).
    pub destabilising: bool,
}

/// One family of unit-circle crossings of a sampled loop (D7): at
/// `start + k·step` periods (k = 0, 1, …) `weight` roots cross (positive:
/// outwards).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Progression {
    /// First crossing delay δ₀ [periods], real-valued.
    pub start: f64,
    /// `2π/|θ|` [periods].
    pub step: f64,
    /// Roots leaving the circle at each crossing (negative: entering).
    pub weight: i64,
}

/// Largest number of delay periods [`first_unstable_periods`] examines.
const MAX_SCAN: u64 = 1 << 26;

/// `N_u(d)` of (D7): roots outside the unit circle at `d` whole periods of
/// delay, for crossings `progressions` and `endpoint` roots leaving per
/// period at `θ = ±π`, given none outside at `d = 0`.
pub(crate) fn unstable_count(progressions: &[Progression], endpoint: i64, d: u64) -> i64 {
    let x = d as f64;
    endpoint * d as i64
        + progressions
            .iter()
            .map(|p| {
                if x < p.start {
                    0
                } else {
                    p.weight * (((x - p.start) / p.step).floor() as i64 + 1)
                }
            })
            .sum::<i64>()
}

/// The first whole number of periods `d ≥ 1` with `N_u(d) > 0` (D7), for
/// crossings `progressions` and `endpoint` roots leaving per period at
/// `θ = ±π`; `None` if there is none (no crossing, or a non-positive drift
/// and none found over many repeats of every progression).
pub(crate) fn first_unstable_periods(progressions: &[Progression], endpoint: i64) -> Option<u64> {
    let count = |d: u64| unstable_count(progressions, endpoint, d);
    if progressions.is_empty() && endpoint <= 0 {
        return None;
    }
    let min_start = progressions
        .iter()
        .map(|p| p.start)
        .fold(f64::INFINITY, f64::min);
    let first = if endpoint > 0 {
        1
    } else {
        (min_start.ceil().max(1.0)).min(MAX_SCAN as f64) as u64
    };
    // N_u(d) ≥ drift·d − slack for d beyond every start: where it is
    // positive for sure.
    let drift = endpoint as f64
        + progressions
            .iter()
            .map(|p| p.weight as f64 / p.step)
            .sum::<f64>();
    let max_start = progressions.iter().map(|p| p.start).fold(0.0, f64::max);
    let max_step = progressions.iter().map(|p| p.step).fold(1.0, f64::max);
    let last = if drift > 0.0 {
        let slack: f64 = progressions
            .iter()
            .map(|p| p.weight.unsigned_abs() as f64 * (1.0 + p.start / p.step))
            .sum();
        (max_start + (slack + 1.0) / drift + 1.0).ceil()
    } else {
        max_start + 64.0 * max_step + 1024.0
    };
    let last = last.min((first + MAX_SCAN) as f64) as u64;
    (first..=last).find(|&d| count(d) > 0)
}

/// Real roots of `a₂x² + a₁x + a₀` (none, one or two, in no order), without
/// cancellation: the root of larger magnitude from `−(a₁ + sign(a₁)√Δ)/2a₂`,
/// the other from the product `a₀/a₂`. A zero `a₂` gives the linear root.
pub fn real_quadratic_roots(a2: f64, a1: f64, a0: f64) -> Vec<f64> {
    if a2 == 0.0 {
        return if a1 == 0.0 {
            Vec::new()
        } else {
            vec![-a0 / a1]
        };
    }
    let scale = a2.abs().max(a1.abs()).max(a0.abs());
    let (a2, a1, a0) = (a2 / scale, a1 / scale, a0 / scale);
    let disc = a1 * a1 - 4.0 * a2 * a0;
    if disc < 0.0 || !disc.is_finite() {
        return Vec::new();
    }
    let q = -(a1 + a1.signum() * disc.sqrt()) / 2.0;
    if q == 0.0 {
        // a1 = 0 and a2·a0 = 0 with a2 ≠ 0: a double root at 0.
        return vec![0.0, 0.0];
    }
    vec![q / a2, a0 / q]
}

/// `|e2·w² + e1·w + e0|²` at `w = e^{jθ} − 1` as `[c2, c1, c0]`, a quadratic in
/// `y = 1 − cos θ` (so `|w|² = 2y`, `Re w = −y`, `Re w² = 2y² − 2y`).
pub(crate) fn circle_square(e: [f64; 3]) -> [f64; 3] {
    let [e2, e1, e0] = e;
    [
        4.0 * e2 * (e2 - e1 + e0),
        2.0 * e1 * e1 - 4.0 * e2 * e0 - 2.0 * e1 * e0,
        e0 * e0,
    ]
}

/// `e2·w² + e1·w + e0` at `w = e^{jθ} − 1`, with `y = 1 − cos θ` given so
/// that `Re w = −y` keeps its digits for small θ.
pub(crate) fn eval_in_w(e: [f64; 3], theta: f64, y: f64) -> Complex64 {
    let w = Complex64::new(-y, theta.sin());
    (w * e[0] + e[1]) * w + e[2]
}

/// `θ = 2·asin(√(y/2))` for `y = 1 − cos θ ∈ [0, 2]`.
pub(crate) fn theta_of(y: f64) -> f64 {
    2.0 * (y / 2.0).clamp(0.0, 1.0).sqrt().asin()
}

impl DelayQuasiPolynomial {
    /// `P(s) = s² + p₁s + p₀`, the undelayed part.
    pub fn undelayed(&self, s: Complex64) -> Complex64 {
        s * s + s * self.p1 + self.p0
    }

    /// `Q(s) = q₁s + q₀`, the delayed part (before μ).
    pub fn delayed(&self, s: Complex64) -> Complex64 {
        s * self.q1 + self.q0
    }

    /// The characteristic function (D1), `P(s) + μQ(s)e^{−sτ}`.
    pub fn characteristic(&self, mu: Complex64, tau: f64, s: Complex64) -> Complex64 {
        self.undelayed(s) + mu * self.delayed(s) * (-s * tau).exp()
    }

    /// Roots without delay: `s² + (p₁ + μq₁)s + p₀ + μq₀`.
    pub fn roots_without_delay(&self, mu: Complex64) -> [Complex64; 2] {
        quadratic_roots(mu * self.q1 + self.p1, mu * self.q0 + self.p0)
    }

    /// Both roots without delay in the open left half-plane.
    pub fn stable_without_delay(&self, mu: Complex64) -> bool {
        self.roots_without_delay(mu).iter().all(|r| r.re < 0.0)
    }

    /// A frequency scale of the loop [rad/s]: the larger of `|p₁|`, `√|p₀|`,
    /// `|μ|·|q₁|`, `√(|μ|·|q₀|)`.
    fn frequency_scale(&self, mu: Complex64) -> f64 {
        let m = mu.norm();
        self.p1
            .abs()
            .max(self.p0.abs().sqrt())
            .max(m * self.q1.abs())
            .max((m * self.q0.abs()).sqrt())
    }

    /// Every crossing of the imaginary axis (D2)–(D4), whatever the
    /// stability without delay; each repeats every [`Crossing::repeat`].
    pub fn crossings(&self, mu: Complex64) -> Vec<Crossing> {
        let scale = self.frequency_scale(mu);
        if !(scale > 0.0 && scale.is_finite()) {
            return Vec::new();
        }
        let (p1, p0) = (self.p1 / scale, self.p0 / scale / scale);
        let (q1, q0) = (self.q1 / scale, self.q0 / scale / scale);
        let m = mu.norm_sqr();
        let b = p1 * p1 - 2.0 * p0 - m * q1 * q1;
        let c = p0 * p0 - m * q0 * q0;
        let mut out = Vec::new();
        for u in real_quadratic_roots(1.0, b, c) {
            if !(u > 0.0 && u.is_finite()) {
                continue;
            }
            let w = u.sqrt();
            let slope = 2.0 * u + b;
            for omega in [w, -w] {
                let s = Complex64::new(0.0, omega);
                let p = s * s + s * p1 + p0;
                let q = mu * (s * q1 + q0);
                if p.norm() == 0.0 {
                    // A root at jω for every τ: the loop is marginal.
                    continue;
                }
                let nu = -q / p;
                let phase = (omega.signum() * nu.arg()).rem_euclid(TAU);
                out.push(Crossing {
                    omega: omega * scale,
                    tau: phase / w / scale,
                    repeat: TAU / w / scale,
                    destabilising: slope > 0.0,
                });
            }
        }
        out
    }

    /// The delay margin τ* (D5) for the multiplier μ.
    pub fn margin(&self, mu: Complex64) -> DelayMargin {
        if !self.stable_without_delay(mu) {
            return DelayMargin::UnstableWithoutDelay;
        }
        self.crossings(mu)
            .into_iter()
            .min_by(|a, b| a.tau.total_cmp(&b.tau))
            .map_or(DelayMargin::Unbounded, |c| DelayMargin::Finite {
                tau: c.tau,
                omega: c.omega,
            })
    }

    /// `D_T` and `N_T` of the sampled loop (D6) at period `T`, in powers of
    /// `w = z − 1`: `D_T = w² + (p₁T + p₀T²/2)·w + p₀T²`,
    /// `N_T = (q₁T + q₀T²/2)·w + q₀T²`.
    pub fn zero_order_hold(&self, period: f64) -> ([f64; 3], [f64; 3]) {
        let t = period;
        (
            [1.0, self.p1 * t + self.p0 * t * t / 2.0, self.p0 * t * t],
            [0.0, self.q1 * t + self.q0 * t * t / 2.0, self.q0 * t * t],
        )
    }

    /// The sampled loop without delay (`d = 0`) has both roots inside the
    /// unit circle: `z = 1 + w` with `w² + (e₁ + μn₁)w + e₀ + μn₀ = 0` and
    /// `|z|² < 1 ⟺ 2·Re w + |w|² < 0`.
    pub fn sampled_stable_without_delay(&self, mu: Complex64, period: f64) -> bool {
        let (d, n) = self.zero_order_hold(period);
        quadratic_roots(mu * n[1] + d[1], mu * n[2] + d[2])
            .iter()
            .all(|w| 2.0 * w.re + w.norm_sqr() < 0.0)
    }

    /// The unit-circle crossings (D7) of the sampled loop, as progressions
    /// in periods, and the roots leaving per period at `θ = ±π`.
    pub(crate) fn sampled_crossings(&self, mu: Complex64, period: f64) -> (Vec<Progression>, i64) {
        let (d, n) = self.zero_order_hold(period);
        let m = mu.norm_sqr();
        let cd = circle_square(d);
        let cn = circle_square(n);
        let f = [cd[0] - m * cn[0], cd[1] - m * cn[1], cd[2] - m * cn[2]];
        let mut out = Vec::new();
        for y in real_quadratic_roots(f[0], f[1], f[2]) {
            if !(y > 0.0 && y < 2.0) {
                continue;
            }
            let slope = 2.0 * f[0] * y + f[1];
            let theta = theta_of(y);
            let weight = if slope > 0.0 {
                1
            } else if slope < 0.0 {
                -1
            } else {
                0
            };
            for th in [theta, -theta] {
                let nu = -mu * eval_in_w(n, th, y) / eval_in_w(d, th, y);
                out.push(Progression {
                    start: (th.signum() * nu.arg()).rem_euclid(TAU) / theta,
                    step: TAU / theta,
                    weight,
                });
            }
        }
        let (dm, nm) = (eval_in_w(d, PI, 2.0).re, eval_in_w(n, PI, 2.0).re);
        let endpoint = i64::from((mu * nm).norm() > dm.abs());
        (out, endpoint)
    }

    /// The margin of the sampled loop (D6)–(D7) at control period `period`.
    pub fn sampled_margin(&self, mu: Complex64, period: f64) -> SampledMargin {
        if !self.sampled_stable_without_delay(mu, period) {
            return SampledMargin::UnstableWithoutDelay;
        }
        let (progressions, endpoint) = self.sampled_crossings(mu, period);
        match first_unstable_periods(&progressions, endpoint) {
            Some(d) => SampledMargin::Periods {
                periods: d - 1,
                period,
            },
            None => SampledMargin::Unbounded,
        }
    }
}

/// The uniform-delay margin τ*(λ) of one mode (U): the smallest delay of
/// the whole consensus term at which a root of `s² + a s + λ(b s + c)e^{−sτ}`
/// reaches the imaginary axis.
pub fn uniform_margin(model: &ModeModel, lambda: Complex64) -> DelayMargin {
    model.uniform_delay().margin(lambda)
}

/// The margin of the same mode sampled at the control period `period`
/// (D6)–(D7): whole periods of delay tolerated.
pub fn uniform_sampled_margin(model: &ModeModel, lambda: Complex64, period: f64) -> SampledMargin {
    model.uniform_delay().sampled_margin(lambda, period)
}

/// The least uniform margin over the eigenvalues `lambdas` and the λ that
/// binds (the first of equals); `None` for no eigenvalue.
pub fn spectrum_uniform_margin(
    model: &ModeModel,
    lambdas: &[Complex64],
) -> Option<(DelayMargin, Complex64)> {
    lambdas
        .iter()
        .map(|&l| (uniform_margin(model, l), l))
        .min_by(|a, b| a.0.tau().total_cmp(&b.0.tau()))
}

/// The least sampled margin over the eigenvalues `lambdas` and the λ that
/// binds; `None` for no eigenvalue.
pub fn spectrum_sampled_margin(
    model: &ModeModel,
    lambdas: &[Complex64],
    period: f64,
) -> Option<(SampledMargin, Complex64)> {
    lambdas
        .iter()
        .map(|&l| (uniform_sampled_margin(model, l, period), l))
        .min_by(|a, b| a.0.key().total_cmp(&b.0.key()))
}

/// A region of the complex plane that holds every eigenvalue of a
/// followers' block `L_ff`: the disc `|λ − centre| ≤ radius` intersected
/// with `|λ| ≤ modulus` (module docs, "Large graphs"); only its real
/// segment when the block is symmetric (undirected links of equal weights
/// both ways, as a grid), whose eigenvalues are real. Symmetric about the
/// real axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EigenvalueRegion {
    /// `s = max_i d_in(i)` over the followers.
    pub centre: f64,
    /// `s − λ_lo`, with λ_lo a lower bound on λ_min.
    pub radius: f64,
    /// The Gershgorin bound on |λ|.
    pub modulus: f64,
    /// The block is symmetric: the region is the segment
    /// `[centre − radius, min(centre + radius, modulus)]` of the real axis.
    pub real: bool,
}

/// A piece of a region's boundary, parametrised by `t ∈ [0, 1]`.
#[derive(Clone, Copy, Debug)]
enum Piece {
    /// The arc of the circle `(centre, radius)` between two angles.
    Arc(f64, f64, f64, f64),
    /// A segment of the real axis.
    Segment(f64, f64),
}

impl Piece {
    fn at(&self, t: f64) -> Complex64 {
        match *self {
            Piece::Arc(c, r, from, to) => Complex64::from_polar(r, from + (to - from) * t) + c,
            Piece::Segment(lo, hi) => Complex64::new(lo + (hi - lo) * t, 0.0),
        }
    }

    fn is_point(&self) -> bool {
        match *self {
            Piece::Arc(_, r, ..) => r == 0.0,
            Piece::Segment(lo, hi) => lo == hi,
        }
    }
}

/// Samples per boundary arc in the region minimisation.
const REGION_SAMPLES: usize = 256;

/// Local minima refined per arc.
const REGION_REFINED: usize = 3;

impl EigenvalueRegion {
    /// The region of the followers' block of `graph` with leader `leader`,
    /// given a lower bound `lambda_lower` on its least eigenvalue λ_min
    /// (e.g. [`super::SlowestMode::enclosure`]`.0`). O(E).
    pub fn followers(
        graph: &Digraph,
        leader: usize,
        lambda_lower: f64,
    ) -> Result<Self, GraphError> {
        let modulus = graph.gershgorin_bound(Some(leader))?;
        let centre = (0..graph.len())
            .filter(|&i| i != leader)
            .map(|i| graph.in_degree_of(i))
            .fold(0.0, f64::max);
        let lower = lambda_lower.clamp(0.0, centre);
        let real = (0..graph.len()).filter(|&i| i != leader).all(|i| {
            graph
                .neighbors_in(i)
                .all(|(j, w)| j == leader || graph.weight(j, i) == w)
        });
        Ok(EigenvalueRegion {
            centre,
            radius: centre - lower,
            modulus,
            real,
        })
    }

    /// True if `z` lies in the region (to a relative 1e-12).
    pub fn contains(&self, z: Complex64) -> bool {
        let tol = 1e-12 * self.centre.max(self.modulus).max(1.0);
        (z - self.centre).norm() <= self.radius + tol
            && z.norm() <= self.modulus + tol
            && (!self.real || z.im.abs() <= tol)
    }

    /// The upper half of the boundary: the disc's arc that lies within
    /// `|λ| ≤ modulus` and the modulus circle's arc within the disc; for a
    /// symmetric block, the real segment itself.
    fn boundary(&self) -> Vec<Piece> {
        let (c, r, g) = (self.centre, self.radius, self.modulus);
        if r <= 1e-12 * c.max(1.0) {
            return vec![Piece::Segment(c, c)];
        }
        if self.real {
            return vec![Piece::Segment(c - r, (c + r).min(g).max(c - r))];
        }
        // |c + r e^{jφ}| ≤ g ⟺ cos φ ≤ (g² − c² − r²)/(2cr).
        let cos_star = (g * g - c * c - r * r) / (2.0 * c * r);
        if cos_star >= 1.0 {
            return vec![Piece::Arc(c, r, 0.0, PI)];
        }
        let phi = cos_star.max(-1.0).acos();
        let corner = Complex64::from_polar(r, phi) + c;
        vec![
            Piece::Arc(c, r, phi, PI),
            Piece::Arc(0.0, g, 0.0, corner.arg()),
        ]
    }

    /// The least of `f` over the upper half of the boundary (where
    /// `key(f(λ))` is least), with the λ where it is reached: samples, then
    /// a golden-section refinement of the best local minima.
    fn minimise<T: Copy>(
        &self,
        f: impl Fn(Complex64) -> T,
        key: impl Fn(&T) -> f64,
    ) -> (T, Complex64) {
        let mut best: Option<(T, Complex64)> = None;
        let consider = |v: T, z: Complex64, best: &mut Option<(T, Complex64)>| {
            if best.as_ref().is_none_or(|b| key(&v) < key(&b.0)) {
                *best = Some((v, z));
            }
        };
        for piece in self.boundary() {
            let at = |t: f64| piece.at(t);
            let n = if piece.is_point() { 0 } else { REGION_SAMPLES };
            let ts: Vec<f64> = (0..=n).map(|k| k as f64 / n.max(1) as f64).collect();
            let mut vals = Vec::with_capacity(ts.len());
            for &t in &ts {
                let z = at(t);
                let v = f(z);
                vals.push(key(&v));
                consider(v, z, &mut best);
            }
            // Local minima among the samples, best first.
            let mut minima: Vec<usize> = (0..ts.len())
                .filter(|&k| {
                    (k == 0 || vals[k] <= vals[k - 1])
                        && (k + 1 == ts.len() || vals[k] <= vals[k + 1])
                })
                .collect();
            minima.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
            for &k in minima.iter().take(REGION_REFINED) {
                let lo = ts[k.saturating_sub(1)];
                let hi = ts[(k + 1).min(ts.len() - 1)];
                let t = golden_minimum(|t| key(&f(at(t))), lo, hi);
                let z = at(t);
                consider(f(z), z, &mut best);
            }
        }
        best.expect("a region has a boundary point")
    }
}

/// The minimiser of `g` on `[lo, hi]` by golden-section search (60
/// iterations: the bracket shrinks by 0.618⁶⁰ ≈ 3e-13).
fn golden_minimum(g: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut g1, mut g2) = (g(x1), g(x2));
    for _ in 0..60 {
        if g1 <= g2 {
            hi = x2;
            x2 = x1;
            g2 = g1;
            x1 = hi - r * (hi - lo);
            g1 = g(x1);
        } else {
            lo = x1;
            x1 = x2;
            g1 = g2;
            x2 = lo + r * (hi - lo);
            g2 = g(x2);
        }
    }
    if g1 <= g2 { x1 } else { x2 }
}

/// A lower bound on the uniform margin over every eigenvalue in `region`:
/// the least τ*(λ) over its boundary (module docs), with the λ that gives
/// it. [`DelayMargin::UnstableWithoutDelay`] if a boundary point is
/// unstable without delay.
pub fn region_uniform_margin(
    model: &ModeModel,
    region: &EigenvalueRegion,
) -> (DelayMargin, Complex64) {
    region.minimise(|l| uniform_margin(model, l), DelayMargin::tau)
}

/// A lower bound on the sampled margin over every eigenvalue in `region`:
/// the least over its boundary, with the λ that gives it.
pub fn region_sampled_margin(
    model: &ModeModel,
    region: &EigenvalueRegion,
    period: f64,
) -> (SampledMargin, Complex64) {
    region.minimise(
        |l| uniform_sampled_margin(model, l, period),
        SampledMargin::key,
    )
}
