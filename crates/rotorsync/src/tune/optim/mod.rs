//! Generic, deterministic ask/tell minimisers on the unit hypercube `[0,1]^n`.
//!
//! Three population-based, derivative-free optimizers share one interface,
//! [`Optimizer`]:
//!
//! * [`Ga`] — a real-coded genetic algorithm (tournament or rank-scaled
//!   stochastic-uniform selection, SBX / BLX-α / scattered crossover,
//!   polynomial or shrinking Gaussian mutation, elitism), with a
//!   [`GaConfig::matlab_like`] preset resembling MATLAB's `ga` defaults;
//! * [`CmaEs`] — the (μ/μ_w, λ) covariance matrix adaptation evolution
//!   strategy of Hansen's tutorial, with rank-one and rank-μ updates and
//!   cumulative step-size adaptation;
//! * [`De`] — differential evolution, DE/rand/1/bin.
//!
//! # Protocol
//!
//! The caller loops: [`Optimizer::ask`] returns one whole generation of
//! candidates; the caller evaluates them (in parallel if it likes) and hands
//! the fitness values back, in the same order, to [`Optimizer::tell`]; it stops
//! when [`Optimizer::stop_reason`] is `Some`. [`minimize`] is that loop.
//!
//! * Minimisation. A non-finite fitness (NaN, ±∞) ranks worse than every
//!   finite one, so a failed evaluation may simply be reported as NaN.
//! * Candidates always lie inside `[0,1]^n`; the caller maps them to physical
//!   values (linear or logarithmic scales).
//! * Reproducibility: all randomness of generation `g` comes from
//!   `ChaCha8Rng::seed_from_u64(seed)` with `set_stream(g)`, so a seed fixes
//!   the whole run bit for bit, independently of how the caller evaluates.
//! * Checkpoints: [`Optimizer::state`] serialises everything (floats as exact
//!   bit patterns, see `exact.rs`); [`restore`] rebuilds an optimizer that
//!   continues exactly like the uninterrupted one, whether the checkpoint was
//!   taken after a `tell` or between an `ask` and its `tell`.

mod cmaes;
mod de;
mod exact;
mod ga;
pub mod testfns;

pub use cmaes::{CmaEs, CmaEsConfig};
pub use de::{De, DeConfig};
pub use ga::{Crossover, Ga, GaConfig, Mutation, Selection};

use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Version number written into every checkpoint; [`restore`] rejects others.
pub const STATE_FORMAT: u32 = 1;

/// An ask/tell minimiser over the unit hypercube `[0,1]^n`.
pub trait Optimizer: Send {
    /// Short name of the algorithm: `"ga"`, `"cmaes"` or `"de"`.
    fn name(&self) -> &'static str;
    /// Number of decision variables `n`.
    fn dim(&self) -> usize;
    /// The next generation of candidates, each of length `n` and inside
    /// `[0,1]^n`. Calling it again before [`tell`](Optimizer::tell) returns the
    /// same candidates. Asking after a stop continues the search; the stop
    /// reason is advisory and the caller's loop should end.
    fn ask(&mut self) -> Vec<Vec<f64>>;
    /// Reports the fitness of the candidates of the last [`ask`](Optimizer::ask),
    /// in the same order, and advances one generation.
    ///
    /// # Errors
    /// [`OptimError::WrongLength`] if `fitness` does not have one value per
    /// candidate, [`OptimError::NotAsked`] if no generation is outstanding; the
    /// optimizer is unchanged in both cases.
    fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimError>;
    /// Best candidate with a finite fitness seen so far, with its fitness
    /// exactly as told (no penalty); `None` before any finite fitness.
    fn best(&self) -> Option<(Vec<f64>, f64)>;
    /// Number of completed generations (successful `tell` calls).
    fn generation(&self) -> usize;
    /// Number of fitness values told so far.
    fn evaluations(&self) -> usize;
    /// Why the search should stop, once it should.
    fn stop_reason(&self) -> Option<StopReason>;
    /// Complete checkpoint of the optimizer; see [`restore`].
    fn state(&self) -> serde_json::Value;
}

/// Why an optimizer considers its search finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The configured maximum number of generations was completed.
    MaxGenerations,
    /// The best fitness improved by no more than the tolerance over the
    /// configured number of stall generations.
    Stall,
    /// CMA-ES: recent fitness values span less than `tol_fun`.
    FunctionTolerance,
    /// CMA-ES: the search distribution is narrower than `tol_x`.
    StepTolerance,
    /// CMA-ES: the covariance matrix condition number exceeds `max_condition`.
    IllConditioned,
    /// CMA-ES: the distribution parameters stopped being finite numbers.
    NumericalFailure,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::MaxGenerations => "maximum number of generations reached",
            Self::Stall => "best fitness stalled",
            Self::FunctionTolerance => "fitness range below tolerance",
            Self::StepTolerance => "step size below tolerance",
            Self::IllConditioned => "covariance matrix ill-conditioned",
            Self::NumericalFailure => "numerical failure of the search distribution",
        })
    }
}

/// Errors of the optimizers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptimError {
    /// `tell` received a number of fitness values different from the number of
    /// candidates asked.
    #[error("got {got} fitness values for a generation of {expected} candidates")]
    WrongLength {
        /// Candidates in the outstanding generation.
        expected: usize,
        /// Fitness values received.
        got: usize,
    },
    /// `tell` was called without an outstanding `ask`.
    #[error("tell called without a preceding ask")]
    NotAsked,
    /// A configuration value is out of range.
    #[error("invalid optimizer configuration: {0}")]
    InvalidConfig(String),
    /// The initial point does not have `dim` coordinates.
    #[error("initial point has {got} coordinates but the problem has {expected}")]
    InitialDimension {
        /// Problem dimension.
        expected: usize,
        /// Coordinates given.
        got: usize,
    },
    /// A coordinate of the initial point is NaN or infinite.
    #[error("coordinate {index} of the initial point is not finite")]
    InitialNotFinite {
        /// Index of the offending coordinate.
        index: usize,
    },
    /// A checkpoint could not be restored.
    #[error("invalid optimizer checkpoint: {0}")]
    InvalidState(String),
}

/// Configuration of one of the optimizers, tagged by `kind` in serde formats,
/// e.g. `{"kind": "cmaes", "sigma0": 0.2}`; omitted fields take their defaults
/// and unknown fields are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum OptimizerConfig {
    /// Real-coded genetic algorithm.
    Ga(GaConfig),
    /// Covariance matrix adaptation evolution strategy.
    CmaEs(CmaEsConfig),
    /// Differential evolution.
    De(DeConfig),
}

impl Default for OptimizerConfig {
    fn default() -> Self {
        Self::Ga(GaConfig::default())
    }
}

impl OptimizerConfig {
    /// Builds the optimizer for `dim` variables, seeded with `seed`.
    ///
    /// `initial` (length `dim`, clipped into `[0,1]`) is a known good point,
    /// e.g. published gains: the GA and DE inject it as a member of generation
    /// 0, CMA-ES uses it as the initial mean.
    ///
    /// # Errors
    /// [`OptimError::InvalidConfig`] for out-of-range settings or `dim == 0`,
    /// [`OptimError::InitialDimension`] / [`OptimError::InitialNotFinite`] for
    /// a bad initial point.
    pub fn build(
        &self,
        dim: usize,
        seed: u64,
        initial: Option<&[f64]>,
    ) -> Result<Box<dyn Optimizer>, OptimError> {
        if dim == 0 {
            return Err(OptimError::InvalidConfig(
                "the problem needs at least one variable".into(),
            ));
        }
        let initial = check_initial(initial, dim)?;
        Ok(match self {
            Self::Ga(c) => Box::new(Ga::new(c.clone(), dim, seed, initial.as_deref())?),
            Self::CmaEs(c) => Box::new(CmaEs::new(c.clone(), dim, seed, initial.as_deref())?),
            Self::De(c) => Box::new(De::new(c.clone(), dim, seed, initial.as_deref())?),
        })
    }
}

/// Checkpoint envelope for deserialisation, tagged like [`OptimizerConfig`].
#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum SavedState {
    Ga(Ga),
    CmaEs(CmaEs),
    De(De),
}

/// Checkpoint envelope for serialisation (borrows the optimizer).
#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum SavedStateRef<'a> {
    Ga(&'a Ga),
    CmaEs(&'a CmaEs),
    De(&'a De),
}

impl SavedStateRef<'_> {
    fn to_value(&self) -> serde_json::Value {
        // Serialising plain structs with string keys cannot fail; keep a
        // visible marker rather than panicking if it ever does.
        serde_json::to_value(self)
            .unwrap_or_else(|e| serde_json::json!({ "kind": "error", "error": e.to_string() }))
    }
}

/// Rebuilds an optimizer from a checkpoint produced by [`Optimizer::state`]
/// (possibly after a round trip through JSON or TOML text). The restored
/// optimizer produces exactly the candidates and results the original would
/// have.
///
/// # Errors
/// [`OptimError::InvalidState`] if the value is not a checkpoint of this
/// format version or is internally inconsistent.
pub fn restore(state: &serde_json::Value) -> Result<Box<dyn Optimizer>, OptimError> {
    let saved: SavedState = serde_json::from_value(state.clone())
        .map_err(|e| OptimError::InvalidState(e.to_string()))?;
    Ok(match saved {
        SavedState::Ga(mut o) => {
            o.validate_restored()?;
            Box::new(o)
        }
        SavedState::CmaEs(mut o) => {
            o.validate_restored()?;
            Box::new(o)
        }
        SavedState::De(mut o) => {
            o.validate_restored()?;
            Box::new(o)
        }
    })
}

/// Runs the ask/evaluate/tell loop until the optimizer reports a stop reason
/// and returns its best point. `evaluate` receives one generation and must
/// return one fitness per candidate, in order.
///
/// # Errors
/// [`OptimError::WrongLength`] if `evaluate` returns the wrong number of
/// values.
pub fn minimize<E>(
    optimizer: &mut dyn Optimizer,
    mut evaluate: E,
) -> Result<Option<(Vec<f64>, f64)>, OptimError>
where
    E: FnMut(&[Vec<f64>]) -> Vec<f64>,
{
    while optimizer.stop_reason().is_none() {
        let candidates = optimizer.ask();
        let fitness = evaluate(&candidates);
        optimizer.tell(&fitness)?;
    }
    Ok(optimizer.best())
}

// ---------------------------------------------------------------------------
// Shared internals.

/// Random numbers of one generation: ChaCha8 seeded from the run's seed, on
/// the stream numbered by the generation. The conversions below are written
/// out here so that the sequence depends only on ChaCha8's output words.
pub(crate) struct Stream(ChaCha8Rng);

impl Stream {
    /// The stream `stream` of the run seeded with `seed`.
    pub(crate) fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self(rng)
    }

    /// Uniform in `[0, 1)`, 53 random bits.
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform index in `0..n` (`n ≥ 1`), by multiply-shift (bias < 2⁻⁵⁰).
    pub(crate) fn index(&mut self, n: usize) -> usize {
        ((u128::from(self.0.next_u64()) * n as u128) >> 64) as usize
    }

    /// True with probability `p`.
    pub(crate) fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }

    /// Standard normal deviate (Box–Muller, one of the pair).
    pub(crate) fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Fisher–Yates shuffle.
    pub(crate) fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.index(i + 1);
            items.swap(i, j);
        }
    }
}

/// Ranking key of a fitness value: non-finite values rank last.
pub(crate) fn fitness_key(f: f64) -> f64 {
    if f.is_finite() { f } else { f64::INFINITY }
}

/// Indices sorted by ascending key, ties broken by index.
pub(crate) fn ranking(keys: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..keys.len()).collect();
    order.sort_by(|&a, &b| keys[a].total_cmp(&keys[b]).then(a.cmp(&b)));
    order
}

/// Clips into `[0, 1]`; NaN becomes 0.5.
pub(crate) fn clip_unit(x: f64) -> f64 {
    if x.is_nan() { 0.5 } else { x.clamp(0.0, 1.0) }
}

/// Reflects into `[0, 1]` at both bounds (a triangle wave of period 2);
/// non-finite values become 0.5.
pub(crate) fn reflect_unit(x: f64) -> f64 {
    if !x.is_finite() {
        return 0.5;
    }
    if (0.0..=1.0).contains(&x) {
        return x;
    }
    let y = x.rem_euclid(2.0);
    clip_unit(if y > 1.0 { 2.0 - y } else { y })
}

fn check_initial(initial: Option<&[f64]>, dim: usize) -> Result<Option<Vec<f64>>, OptimError> {
    let Some(x) = initial else { return Ok(None) };
    if x.len() != dim {
        return Err(OptimError::InitialDimension {
            expected: dim,
            got: x.len(),
        });
    }
    if let Some(index) = x.iter().position(|v| !v.is_finite()) {
        return Err(OptimError::InitialNotFinite { index });
    }
    Ok(Some(x.iter().map(|&v| clip_unit(v)).collect()))
}

/// Fails with `InvalidConfig(what)` unless `ok`.
pub(crate) fn require(ok: bool, what: &str) -> Result<(), OptimError> {
    if ok {
        Ok(())
    } else {
        Err(OptimError::InvalidConfig(what.to_string()))
    }
}

/// Fails with `InvalidState(what)` unless `ok`.
pub(crate) fn require_state(ok: bool, what: &str) -> Result<(), OptimError> {
    if ok {
        Ok(())
    } else {
        Err(OptimError::InvalidState(what.to_string()))
    }
}

/// True if every point has `dim` coordinates, all inside `[0, 1]`.
pub(crate) fn points_ok(points: &[Vec<f64>], dim: usize) -> bool {
    points
        .iter()
        .all(|p| p.len() == dim && p.iter().all(|v| (0.0..=1.0).contains(v)))
}

/// Best point ever seen and the best-so-far value after each generation.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct BestTracker {
    #[serde(with = "exact", default, skip_serializing_if = "Option::is_none")]
    x: Option<Vec<f64>>,
    #[serde(with = "exact")]
    f: f64,
    /// Best finite fitness after each completed generation (∞ while none).
    #[serde(with = "exact")]
    history: Vec<f64>,
}

impl Default for BestTracker {
    fn default() -> Self {
        Self {
            x: None,
            f: f64::INFINITY,
            history: Vec::new(),
        }
    }
}

impl BestTracker {
    /// Records evaluated points; the first of equally good points is kept.
    pub(crate) fn observe(&mut self, points: &[Vec<f64>], fitness: &[f64]) {
        for (x, &f) in points.iter().zip(fitness) {
            if f.is_finite() && f < self.f {
                self.f = f;
                self.x = Some(x.clone());
            }
        }
    }

    /// Closes a generation.
    pub(crate) fn end_generation(&mut self) {
        self.history.push(self.f);
    }

    pub(crate) fn best(&self) -> Option<(Vec<f64>, f64)> {
        self.x.as_ref().map(|x| (x.clone(), self.f))
    }

    /// True if, over the last `window` generations, the best fitness improved
    /// by at most `tolerance · (1 + |f_old|)` (relative, with MATLAB's `+1` so
    /// that a best value near zero does not make the test unreachable).
    /// `window == 0` disables the test.
    pub(crate) fn stalled(&self, window: usize, tolerance: f64) -> bool {
        let n = self.history.len();
        if window == 0 || n <= window {
            return false;
        }
        let old = self.history[n - 1 - window];
        let new = self.history[n - 1];
        old.is_finite() && new.is_finite() && old - new <= tolerance * (1.0 + old.abs())
    }

    pub(crate) fn validate(&self, dim: usize, generations: usize) -> Result<(), OptimError> {
        require_state(
            self.history.len() == generations,
            "best-value history length differs from the generation count",
        )?;
        match &self.x {
            Some(x) => require_state(
                points_ok(std::slice::from_ref(x), dim) && self.f.is_finite(),
                "best point malformed",
            ),
            None => require_state(self.f == f64::INFINITY, "best value without a best point"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testfns::{OPTIMUM, sphere};
    use super::*;

    /// A small configuration of every algorithm and variant.
    fn variants() -> Vec<OptimizerConfig> {
        let ga = GaConfig {
            population: 20,
            generations: 15,
            ..GaConfig::default()
        };
        let matlab = GaConfig {
            population: 20,
            generations_per_dim: None,
            generations: 15,
            ..GaConfig::matlab_like()
        };
        let blend = GaConfig {
            crossover: Crossover::Blend,
            mutation: Mutation::Gaussian,
            ..ga.clone()
        };
        vec![
            OptimizerConfig::Ga(ga),
            OptimizerConfig::Ga(matlab),
            OptimizerConfig::Ga(blend),
            OptimizerConfig::CmaEs(CmaEsConfig {
                generations: 15,
                ..CmaEsConfig::default()
            }),
            OptimizerConfig::De(DeConfig {
                generations: 15,
                ..DeConfig::default()
            }),
        ]
    }

    fn eval_all(f: fn(&[f64]) -> f64) -> impl FnMut(&[Vec<f64>]) -> Vec<f64> {
        move |c: &[Vec<f64>]| c.iter().map(|x| f(x)).collect()
    }

    /// Runs to completion, returning every generation's candidates as bits.
    fn history(opt: &mut dyn Optimizer, f: fn(&[f64]) -> f64) -> Vec<Vec<Vec<u64>>> {
        let mut out = Vec::new();
        while opt.stop_reason().is_none() {
            let c = opt.ask();
            out.push(bits(&c));
            let fit: Vec<f64> = c.iter().map(|x| f(x)).collect();
            opt.tell(&fit).unwrap();
        }
        out
    }

    fn bits(c: &[Vec<f64>]) -> Vec<Vec<u64>> {
        c.iter()
            .map(|x| x.iter().map(|v| v.to_bits()).collect())
            .collect()
    }

    fn best_bits(opt: &dyn Optimizer) -> (Vec<u64>, u64) {
        let (x, f) = opt.best().unwrap();
        (x.iter().map(|v| v.to_bits()).collect(), f.to_bits())
    }

    #[test]
    fn same_seed_gives_identical_history_and_different_seeds_differ() {
        for cfg in variants() {
            let mut a = cfg.build(4, 7, None).unwrap();
            let mut b = cfg.build(4, 7, None).unwrap();
            let mut c = cfg.build(4, 8, None).unwrap();
            let ha = history(a.as_mut(), sphere);
            let hb = history(b.as_mut(), sphere);
            let hc = history(c.as_mut(), sphere);
            assert!(ha.len() >= 2, "{}", a.name());
            assert_eq!(ha, hb, "{}", a.name());
            assert_eq!(best_bits(a.as_ref()), best_bits(b.as_ref()));
            assert_ne!(ha[0], hc[0], "{}", a.name());
            assert_ne!(ha[ha.len() - 1], hc[hc.len() - 1], "{}", a.name());
        }
    }

    #[test]
    fn checkpoint_after_any_tell_or_ask_resumes_identically() {
        for cfg in variants() {
            let mut reference = cfg.build(3, 11, Some(&[0.9, 0.1, 0.5])).unwrap();
            let full = history(reference.as_mut(), sphere);
            let n = full.len();
            for k in [0, 1, n / 2, n - 1] {
                for mid_generation in [false, true] {
                    let mut opt = cfg.build(3, 11, Some(&[0.9, 0.1, 0.5])).unwrap();
                    let mut seen = Vec::new();
                    for _ in 0..k {
                        let c = opt.ask();
                        seen.push(bits(&c));
                        opt.tell(&eval_all(sphere)(&c)).unwrap();
                    }
                    if mid_generation {
                        opt.ask();
                    }
                    // Through text, as a checkpoint file would go.
                    let text = serde_json::to_string(&opt.state()).unwrap();
                    drop(opt);
                    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
                    let mut resumed = restore(&value).unwrap();
                    assert_eq!(resumed.generation(), k);
                    if mid_generation {
                        // The outstanding generation can be told directly.
                        let c = resumed.ask();
                        seen.push(bits(&c));
                        resumed.tell(&eval_all(sphere)(&c)).unwrap();
                    }
                    seen.extend(history(resumed.as_mut(), sphere));
                    assert_eq!(seen, full, "{} k={k}", resumed.name());
                    assert_eq!(best_bits(resumed.as_ref()), best_bits(reference.as_ref()));
                    assert_eq!(resumed.evaluations(), reference.evaluations());
                    assert_eq!(resumed.stop_reason(), reference.stop_reason());
                }
            }
        }
    }

    #[test]
    fn candidates_stay_inside_the_unit_cube() {
        // Optima outside the cube push every algorithm against the bounds.
        fn outside(x: &[f64]) -> f64 {
            x.iter()
                .enumerate()
                .map(|(i, v)| {
                    let t = if i % 2 == 0 { -0.5 } else { 1.5 };
                    (v - t).powi(2)
                })
                .sum()
        }
        for cfg in variants() {
            let mut opt = cfg.build(5, 3, None).unwrap();
            let mut count = 0;
            // 60 generations: asking past the stop keeps searching.
            for _ in 0..60 {
                let c = opt.ask();
                for x in &c {
                    assert_eq!(x.len(), 5);
                    assert!(
                        x.iter().all(|v| (0.0..=1.0).contains(v)),
                        "{}: {x:?}",
                        opt.name()
                    );
                }
                count += c.len();
                opt.tell(&eval_all(outside)(&c)).unwrap();
            }
            assert_eq!(count, opt.evaluations());
            let (x, _) = opt.best().unwrap();
            // The constrained optimum is the corner (0, 1, 0, 1, 0).
            for (i, v) in x.iter().enumerate() {
                let corner = if i % 2 == 0 { 0.0 } else { 1.0 };
                assert!((v - corner).abs() < 0.25, "{}: {x:?}", opt.name());
            }
        }
    }

    #[test]
    fn non_finite_fitness_ranks_last() {
        // Fails (NaN or ±∞) on half of the cube; the optimum lies in the other half.
        fn flaky(x: &[f64]) -> f64 {
            if x[0] > 0.6 {
                f64::NAN
            } else if x[1] > 0.8 {
                f64::NEG_INFINITY
            } else if x[2] > 0.8 {
                f64::INFINITY
            } else {
                sphere(x)
            }
        }
        for cfg in variants() {
            let mut opt = cfg.build(3, 5, None).unwrap();
            let (x, f) = minimize(opt.as_mut(), eval_all(flaky)).unwrap().unwrap();
            assert!(f.is_finite() && f < 5.0, "{}: {f}", opt.name());
            assert!(x[0] <= 0.6 && x[1] <= 0.8 && x[2] <= 0.8);
            let initial = sphere(&[0.5; 3]);
            assert!(
                f < initial,
                "{}: {f} not better than the centre",
                opt.name()
            );
        }
    }

    #[test]
    fn all_failed_evaluations_leave_no_best_but_keep_running() {
        for cfg in variants() {
            let mut opt = cfg.build(2, 1, None).unwrap();
            let best = minimize(opt.as_mut(), |c| vec![f64::NAN; c.len()]).unwrap();
            assert!(best.is_none());
            assert_eq!(opt.stop_reason(), Some(StopReason::MaxGenerations));
            assert!(
                opt.ask()
                    .iter()
                    .all(|x| x.iter().all(|v| (0.0..=1.0).contains(v)))
            );
        }
    }

    #[test]
    fn wrong_length_and_unasked_tell_are_errors_without_side_effects() {
        for cfg in variants() {
            let mut opt = cfg.build(3, 2, None).unwrap();
            assert_eq!(opt.tell(&[1.0]), Err(OptimError::NotAsked));
            let c = opt.ask();
            let short = vec![1.0; c.len() - 1];
            assert_eq!(
                opt.tell(&short),
                Err(OptimError::WrongLength {
                    expected: c.len(),
                    got: c.len() - 1
                })
            );
            assert_eq!(opt.generation(), 0);
            assert_eq!(bits(&opt.ask()), bits(&c));
            opt.tell(&vec![1.0; c.len()]).unwrap();
            assert_eq!(opt.generation(), 1);
            assert_eq!(opt.tell(&vec![1.0; c.len()]), Err(OptimError::NotAsked));
        }
    }

    #[test]
    fn configs_parse_with_defaults_and_reject_unknown_fields() {
        let ga: OptimizerConfig = serde_json::from_str(r#"{"kind":"ga"}"#).unwrap();
        assert_eq!(ga, OptimizerConfig::Ga(GaConfig::default()));
        let cma: OptimizerConfig =
            serde_json::from_str(r#"{"kind":"cmaes","sigma0":0.2}"#).unwrap();
        let OptimizerConfig::CmaEs(c) = &cma else {
            panic!("not cmaes")
        };
        assert_eq!(c.sigma0, 0.2);
        assert_eq!(c.population, None);
        let de: OptimizerConfig =
            serde_json::from_str(r#"{"kind":"de","f":0.5,"population":12}"#).unwrap();
        assert!(matches!(
            de,
            OptimizerConfig::De(DeConfig {
                population: Some(12),
                ..
            })
        ));
        let ga2: OptimizerConfig =
            serde_json::from_str(r#"{"kind":"ga","crossover_probability":0.7}"#).unwrap();
        assert!(matches!(
            ga2,
            OptimizerConfig::Ga(GaConfig {
                crossover_fraction: 0.7,
                ..
            })
        ));
        assert!(serde_json::from_str::<OptimizerConfig>(r#"{"kind":"ga","popsize":3}"#).is_err());
        assert!(serde_json::from_str::<OptimizerConfig>(r#"{"kind":"pso"}"#).is_err());
        for cfg in [OptimizerConfig::Ga(GaConfig::matlab_like()), cma, de] {
            let text = serde_json::to_string(&cfg).unwrap();
            assert_eq!(serde_json::from_str::<OptimizerConfig>(&text).unwrap(), cfg);
        }
    }

    #[test]
    fn invalid_build_arguments_are_errors() {
        let cfg = OptimizerConfig::default();
        assert!(matches!(
            cfg.build(0, 1, None),
            Err(OptimError::InvalidConfig(_))
        ));
        assert_eq!(
            cfg.build(3, 1, Some(&[0.5, 0.5])).err(),
            Some(OptimError::InitialDimension {
                expected: 3,
                got: 2
            })
        );
        assert_eq!(
            cfg.build(2, 1, Some(&[0.5, f64::NAN])).err(),
            Some(OptimError::InitialNotFinite { index: 1 })
        );
        let bad = [
            OptimizerConfig::Ga(GaConfig {
                population: 1,
                ..GaConfig::default()
            }),
            OptimizerConfig::Ga(GaConfig {
                crossover_fraction: 1.5,
                ..GaConfig::default()
            }),
            OptimizerConfig::CmaEs(CmaEsConfig {
                sigma0: -1.0,
                ..CmaEsConfig::default()
            }),
            OptimizerConfig::De(DeConfig {
                population: Some(3),
                ..DeConfig::default()
            }),
        ];
        for b in bad {
            assert!(
                matches!(b.build(3, 1, None), Err(OptimError::InvalidConfig(_))),
                "{b:?}"
            );
        }
        // An initial point outside the cube is clipped, not rejected.
        let mut opt = OptimizerConfig::Ga(GaConfig::default())
            .build(2, 1, Some(&[-3.0, 1.0000001]))
            .unwrap();
        assert_eq!(opt.ask()[0], vec![0.0, 1.0]);
    }

    #[test]
    fn restore_rejects_garbage_and_inconsistent_states() {
        assert!(restore(&serde_json::json!(null)).is_err());
        assert!(restore(&serde_json::json!({"kind": "ga"})).is_err());
        for cfg in variants() {
            let mut opt = cfg.build(3, 1, None).unwrap();
            let c = opt.ask();
            opt.tell(&eval_all(sphere)(&c)).unwrap();
            let good = opt.state();
            assert!(restore(&good).is_ok());
            let mut wrong_dim = good.clone();
            wrong_dim["dim"] = serde_json::json!(4);
            assert!(
                matches!(restore(&wrong_dim), Err(OptimError::InvalidState(_))),
                "{}",
                opt.name()
            );
            let mut wrong_version = good.clone();
            wrong_version["format"] = serde_json::json!(99);
            assert!(restore(&wrong_version).is_err());
            let mut unknown = good.clone();
            unknown["extra"] = serde_json::json!(1);
            assert!(restore(&unknown).is_err());
        }
    }

    #[test]
    fn optimizers_are_send() {
        fn assert_send<T: Send>(_: &T) {}
        let opt = OptimizerConfig::default().build(2, 0, None).unwrap();
        assert_send(&opt);
        assert_eq!(OPTIMUM, 0.3);
    }

    #[test]
    fn reflection_and_clipping_land_in_the_unit_interval() {
        for x in [-2.3, -0.2, 0.0, 0.4, 1.0, 1.3, 7.9, f64::NAN, f64::INFINITY] {
            let r = reflect_unit(x);
            assert!((0.0..=1.0).contains(&r), "{x} -> {r}");
            assert!((0.0..=1.0).contains(&clip_unit(x)));
        }
        assert!((reflect_unit(1.3) - 0.7).abs() < 1e-12);
        assert!((reflect_unit(-0.2) - 0.2).abs() < 1e-12);
    }
}
