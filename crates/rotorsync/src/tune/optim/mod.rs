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
pub(crate) mod exact;
pub use exact::hex_bits;
mod ga;
pub mod testfns;

pub use cmaes::{CmaEs, CmaEsConfig};
pub use de::{De, DeConfig};
pub use ga::{Crossover, Ga, GaConfig, Mutation, Selection};

use crate::scenario::{ScenarioError, with_defaults};
use serde::de::DeserializeOwned;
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
    /// No optimizer of this name is registered.
    #[error("unknown optimizer `{kind}`, expected {expected}")]
    UnknownKind {
        /// The name asked for.
        kind: String,
        /// The registered names, e.g. `ga, cmaes or de`.
        expected: String,
    },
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

// ---------------------------------------------------------------------------
// The registry of optimizers.
//
// Adding an optimizer `Foo`: a file `foo.rs` with its configuration `FooConfig`
// (serde, `Default`, `#[serde(default, deny_unknown_fields)]`), the optimizer
// `Foo` (serde, `#[serde(deny_unknown_fields)]`, its shared bookkeeping in a
// `#[serde(flatten)] core: Core`), `impl Algorithm for Foo`, `impl Kind for
// FooConfig` and `exact_via_json!(FooConfig)`; here `mod foo;`, its `pub use`
// and one entry `Foo(FooConfig) = "foo"` in `optimizers!` below. The variant
// is named like the optimizer type.

/// The per-algorithm part of an optimizer: everything but the bookkeeping in
/// its field `pub(super) core: Core`. The [`Optimizer`] implementation is
/// generated by `optimizers!`.
pub(crate) trait Algorithm: Sized {
    /// Its configuration.
    type Config;
    /// The optimizer of `config` for `dim` variables seeded with `seed`;
    /// `initial` (already checked and clipped) is a known good point.
    fn new(
        config: Self::Config,
        dim: usize,
        seed: u64,
        initial: Option<&[f64]>,
    ) -> Result<Self, OptimError>;
    /// One generation's update after [`Core::receive`] accepted `fitness` for
    /// the candidates `told` (the core's generation counter already counts
    /// this generation): sets the core's next `pending` candidates and its
    /// stop reason.
    fn advance(&mut self, told: Vec<Vec<f64>>, fitness: &[f64]);
    /// Checks a deserialised checkpoint (whose core format was checked) and
    /// rebuilds derived data.
    fn validate_restored(&mut self) -> Result<(), OptimError>;
}

/// What the registry needs of an optimizer's configuration: how to build the
/// optimizer, its budget, its presets and how it is read from `[optimizer]`.
pub(crate) trait Kind: Clone + Default + Serialize + DeserializeOwned {
    /// The optimizer it configures.
    type Optimizer: Optimizer + Algorithm<Config = Self> + DeserializeOwned + 'static;
    /// Builds the optimizer (`initial` already checked and clipped).
    fn build(
        &self,
        dim: usize,
        seed: u64,
        initial: Option<&[f64]>,
    ) -> Result<Self::Optimizer, OptimError> {
        Self::Optimizer::new(self.clone(), dim, seed, initial)
    }
    /// Candidates per generation for `dim` variables.
    fn population_size(&self, dim: usize) -> usize;
    /// Maximum number of generations for `dim` variables.
    fn max_generations(&self, dim: usize) -> usize;
    /// Upper bound on the evaluations of a full run.
    fn planned_evaluations(&self, dim: usize) -> usize {
        self.population_size(dim)
            .saturating_mul(self.max_generations(dim))
    }
    /// Replaces the population size and the maximum number of generations
    /// where given (see [`set_budget_fields`]).
    fn set_budget(&mut self, population: Option<usize>, generations: Option<usize>);
    /// Names accepted by `preset = "…"` besides `"default"` (none: presets
    /// are refused).
    const PRESETS: &'static [&'static str] = &[];
    /// The preset of that name.
    fn preset(_name: &str) -> Option<Self> {
        None
    }
    /// `[optimizer]`'s other keys over `base` (the default or a preset).
    fn from_table(base: Self, table: &toml::Table) -> Result<Self, ScenarioError> {
        with_defaults(&base, Some(table), "optimizer")
    }
}

/// Generates, from one entry per optimizer, the configuration enum, its
/// dispatch, checkpoint restoring and the [`Optimizer`] implementations.
macro_rules! optimizers {
    ($($(#[$doc:meta])* $variant:ident($config:ty) = $name:literal,)*) => {
        /// Configuration of one of the optimizers, tagged by `kind` in serde
        /// formats, e.g. `{"kind": "cmaes", "sigma0": 0.2}`; omitted fields take
        /// their defaults and unknown fields are rejected.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind")]
        pub enum OptimizerConfig {
            $($(#[$doc])* #[serde(rename = $name)] $variant($config),)*
        }

        /// Names of the registered optimizers, as `kind` spells them.
        pub const KINDS: &[&str] = &[$($name),*];

        impl OptimizerConfig {
            /// Name of the algorithm, as `kind` spells it: `ga`, `cmaes` or `de`.
            pub fn kind(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => $name,)*
                }
            }

            /// The default configuration of the optimizer named `kind`.
            pub fn default_of(kind: &str) -> Option<Self> {
                match kind {
                    $($name => Some(Self::$variant(<$config>::default())),)*
                    _ => None,
                }
            }

            /// Candidates per generation for `dim` variables (the GA evaluates
            /// only `population − elites` from its second generation on).
            pub fn population_size(&self, dim: usize) -> usize {
                match self {
                    $(Self::$variant(c) => Kind::population_size(c, dim),)*
                }
            }

            /// Maximum number of generations for `dim` variables.
            pub fn max_generations(&self, dim: usize) -> usize {
                match self {
                    $(Self::$variant(c) => Kind::max_generations(c, dim),)*
                }
            }

            /// Upper bound on the evaluations of a full run for `dim`
            /// variables (stall or tolerance stops end earlier).
            pub fn planned_evaluations(&self, dim: usize) -> usize {
                match self {
                    $(Self::$variant(c) => Kind::planned_evaluations(c, dim),)*
                }
            }

            /// Replaces the population size and the maximum number of
            /// generations where given (the GA's `generations` also drops
            /// `generations_per_dim`).
            pub fn set_budget(&mut self, population: Option<usize>, generations: Option<usize>) {
                match self {
                    $(Self::$variant(c) => Kind::set_budget(c, population, generations),)*
                }
            }

            fn build_checked(
                &self,
                dim: usize,
                seed: u64,
                initial: Option<&[f64]>,
            ) -> Result<Box<dyn Optimizer>, OptimError> {
                Ok(match self {
                    $(Self::$variant(c) => Box::new(Kind::build(c, dim, seed, initial)?),)*
                })
            }

            fn parse_kind(
                kind: &str,
                preset: Option<&str>,
                table: &toml::Table,
            ) -> Option<Result<Self, ScenarioError>> {
                match kind {
                    $($name => Some(parse_as::<$config>(preset, table).map(Self::$variant)),)*
                    _ => None,
                }
            }

            fn has_presets(kind: &str) -> bool {
                match kind {
                    $($name => !<$config as Kind>::PRESETS.is_empty(),)*
                    _ => false,
                }
            }
        }

        fn restore_kind(kind: &str, state: serde_json::Value) -> Result<Box<dyn Optimizer>, OptimError> {
            match kind {
                $($name => restore_as::<$variant>(state, |o| &o.core),)*
                other => Err(OptimError::InvalidState(format!(
                    "unknown optimizer `{other}`, expected {}", expected_kinds()
                ))),
            }
        }

        $(
        impl Optimizer for $variant {
            fn name(&self) -> &'static str {
                $name
            }
            fn dim(&self) -> usize {
                self.core.dim
            }
            fn ask(&mut self) -> Vec<Vec<f64>> {
                self.core.ask()
            }
            fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimError> {
                let told = self.core.receive(fitness)?;
                self.advance(told, fitness);
                Ok(())
            }
            fn best(&self) -> Option<(Vec<f64>, f64)> {
                self.core.tracker.best()
            }
            fn generation(&self) -> usize {
                self.core.generation
            }
            fn evaluations(&self) -> usize {
                self.core.evaluations
            }
            fn stop_reason(&self) -> Option<StopReason> {
                self.core.stop
            }
            fn state(&self) -> serde_json::Value {
                tagged_state($name, self)
            }
        }
        )*
    };
}

optimizers! {
    /// Real-coded genetic algorithm.
    Ga(GaConfig) = "ga",
    /// Covariance matrix adaptation evolution strategy.
    CmaEs(CmaEsConfig) = "cmaes",
    /// Differential evolution.
    De(DeConfig) = "de",
}

impl Default for OptimizerConfig {
    fn default() -> Self {
        Self::Ga(GaConfig::default())
    }
}

/// [`Kind::set_budget`] of a configuration whose population is optional
/// (`None`: the optimizer's rule for the dimension).
pub(crate) fn set_budget_fields(
    (population, generations): (&mut Option<usize>, &mut usize),
    new_population: Option<usize>,
    new_generations: Option<usize>,
) {
    if new_population.is_some() {
        *population = new_population;
    }
    if let Some(g) = new_generations {
        *generations = g;
    }
}

/// The registered names for messages: `ga, cmaes or de`.
pub fn expected_kinds() -> String {
    match KINDS.split_last() {
        None => String::new(),
        Some((last, [])) => (*last).to_string(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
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
        self.build_checked(dim, seed, initial.as_deref())
    }

    /// Parses a tuning file's `[optimizer]` table: `kind` (default `"ga"`),
    /// an optional `preset` (`"default"` or one of the optimizer's presets,
    /// e.g. the GA's `"matlab"`), and any field of the chosen configuration
    /// (the rest keep their defaults; unknown keys refused). `None` is the
    /// default GA.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the field under `optimizer`.
    pub fn from_table(table: Option<&toml::Table>) -> Result<Self, ScenarioError> {
        let Some(t) = table else {
            return Ok(Self::default());
        };
        let mut t = t.clone();
        let kind = match t.remove("kind") {
            None => "ga".to_string(),
            Some(toml::Value::String(s)) => s,
            Some(_) => return Err(ScenarioError::field("optimizer.kind", "must be a string")),
        };
        let preset = match t.remove("preset") {
            None => None,
            Some(toml::Value::String(s)) => Some(s),
            Some(_) => return Err(ScenarioError::field("optimizer.preset", "must be a string")),
        };
        if preset.is_some() && !Self::has_presets(&kind) {
            let with: Vec<String> = KINDS
                .iter()
                .filter(|k| Self::has_presets(k))
                .map(|k| format!("kind = \"{k}\""))
                .collect();
            return Err(ScenarioError::field(
                "optimizer.preset",
                format!("presets exist only for {}, not \"{kind}\"", with.join(", ")),
            ));
        }
        Self::parse_kind(&kind, preset.as_deref(), &t).unwrap_or_else(|| {
            Err(ScenarioError::field(
                "optimizer.kind",
                format!("unknown optimizer `{kind}`, expected {}", expected_kinds()),
            ))
        })
    }

    /// Applies command-line style overrides.
    ///
    /// `kind` switches the algorithm (its defaults, but keeping the population
    /// and the maximum number of generations of `self` for `dim` variables,
    /// so the budget stays comparable); `population` and `generations` then
    /// replace those.
    ///
    /// # Errors
    /// [`OptimError::UnknownKind`] for a `kind` that is not registered.
    pub fn with_overrides(
        &self,
        dim: usize,
        kind: Option<&str>,
        population: Option<usize>,
        generations: Option<usize>,
    ) -> Result<Self, OptimError> {
        let mut out = self.clone();
        if let Some(k) = kind
            && k != self.kind()
        {
            out = Self::default_of(k).ok_or_else(|| OptimError::UnknownKind {
                kind: k.to_string(),
                expected: expected_kinds(),
            })?;
            out.set_budget(
                Some(self.population_size(dim)),
                Some(self.max_generations(dim)),
            );
        }
        out.set_budget(population, generations);
        Ok(out)
    }
}

/// `[optimizer]` as the configuration `K`, after `kind` and `preset` were taken out.
fn parse_as<K: Kind>(preset: Option<&str>, table: &toml::Table) -> Result<K, ScenarioError> {
    let base = match preset {
        None | Some("default") => K::default(),
        Some(name) => K::preset(name).ok_or_else(|| {
            let names: Vec<String> = K::PRESETS
                .iter()
                .chain(&["default"])
                .map(|p| format!("\"{p}\""))
                .collect();
            let (last, rest) = names
                .split_last()
                .map_or(("", &[][..]), |(l, r)| (l.as_str(), r));
            ScenarioError::field(
                "optimizer.preset",
                format!(
                    "unknown preset `{name}`, expected {} or {last}",
                    rest.join(", ")
                ),
            )
        })?,
    };
    K::from_table(base, table)
}

/// The checkpoint of an optimizer: its fields and `kind`.
fn tagged_state<T: Serialize>(kind: &str, optimizer: &T) -> serde_json::Value {
    // Serialising plain structs with string keys cannot fail; keep a visible
    // marker rather than panicking if it ever does.
    match serde_json::to_value(optimizer) {
        Ok(serde_json::Value::Object(mut map)) => {
            map.insert("kind".into(), serde_json::Value::String(kind.into()));
            serde_json::Value::Object(map)
        }
        Ok(_) => serde_json::json!({ "kind": "error", "error": "not an object" }),
        Err(e) => serde_json::json!({ "kind": "error", "error": e.to_string() }),
    }
}

fn restore_as<T>(
    state: serde_json::Value,
    core: fn(&T) -> &Core,
) -> Result<Box<dyn Optimizer>, OptimError>
where
    T: Optimizer + Algorithm + DeserializeOwned + 'static,
{
    let mut o: T =
        serde_json::from_value(state).map_err(|e| OptimError::InvalidState(e.to_string()))?;
    require_state(
        core(&o).format == STATE_FORMAT,
        "unsupported checkpoint format",
    )?;
    o.validate_restored()?;
    Ok(Box::new(o))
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
    let mut state = state.clone();
    let kind = match state.as_object_mut().map(|m| m.remove("kind")) {
        Some(Some(serde_json::Value::String(k))) => k,
        Some(Some(_)) => {
            return Err(OptimError::InvalidState(
                "field `kind` is not a string".into(),
            ));
        }
        Some(None) => return Err(OptimError::InvalidState("missing field `kind`".into())),
        None => return Err(OptimError::InvalidState("not an object".into())),
    };
    restore_kind(&kind, state)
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

/// Random numbers of one generation: the stream numbered by the generation
/// of the run's seed ([`crate::rng::Stream`]).
pub(crate) use crate::rng::Stream;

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

/// The bookkeeping every optimizer shares, flattened into its checkpoint:
/// format, dimension, seed, counters, the outstanding candidates, whether
/// they were asked, the best so far and the stop reason.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Core {
    pub(crate) format: u32,
    pub(crate) dim: usize,
    #[serde(with = "exact")]
    pub(crate) seed: u64,
    pub(crate) generation: usize,
    pub(crate) evaluations: usize,
    /// Candidates to evaluate next.
    #[serde(with = "exact")]
    pub(crate) pending: Vec<Vec<f64>>,
    pub(crate) awaiting: bool,
    pub(crate) tracker: BestTracker,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) stop: Option<StopReason>,
}

impl Core {
    /// Generation 0 of a run seeded with `seed`, `pending` its candidates.
    pub(crate) fn new(dim: usize, seed: u64, pending: Vec<Vec<f64>>) -> Self {
        Self {
            format: STATE_FORMAT,
            dim,
            seed,
            generation: 0,
            evaluations: 0,
            pending,
            awaiting: false,
            tracker: BestTracker::default(),
            stop: None,
        }
    }

    /// Generation 0 of a population: `count` points drawn uniformly from
    /// stream 0, the first replaced by `initial` if given.
    pub(crate) fn random_population(
        dim: usize,
        seed: u64,
        count: usize,
        initial: Option<&[f64]>,
    ) -> Self {
        let mut rng = Stream::new(seed, 0);
        let mut pending: Vec<Vec<f64>> = (0..count)
            .map(|_| (0..dim).map(|_| rng.uniform()).collect())
            .collect();
        if let (Some(x), Some(first)) = (initial, pending.first_mut()) {
            *first = x.to_vec();
        }
        Self::new(dim, seed, pending)
    }

    /// The random numbers of the current generation.
    pub(crate) fn stream(&self) -> Stream {
        Stream::new(self.seed, self.generation as u64)
    }

    /// [`Optimizer::ask`]: the pending candidates, now outstanding.
    pub(crate) fn ask(&mut self) -> Vec<Vec<f64>> {
        self.awaiting = true;
        self.pending.clone()
    }

    /// The checks and counting of [`Optimizer::tell`]: refuses an unasked or
    /// wrong-length `fitness` without changing anything; otherwise records
    /// the best, counts the evaluations and the generation, and hands the
    /// told candidates back (`pending` is left empty for the algorithm).
    pub(crate) fn receive(&mut self, fitness: &[f64]) -> Result<Vec<Vec<f64>>, OptimError> {
        if !self.awaiting {
            return Err(OptimError::NotAsked);
        }
        if fitness.len() != self.pending.len() {
            return Err(OptimError::WrongLength {
                expected: self.pending.len(),
                got: fitness.len(),
            });
        }
        self.awaiting = false;
        self.tracker.observe(&self.pending, fitness);
        self.tracker.end_generation();
        self.evaluations += fitness.len();
        self.generation += 1;
        Ok(std::mem::take(&mut self.pending))
    }

    /// The GA's and DE's stop test: the generation limit, then the stall test.
    pub(crate) fn limit_or_stall(
        &self,
        max_generations: usize,
        stall_generations: usize,
        tolerance: f64,
    ) -> Option<StopReason> {
        if self.generation >= max_generations {
            Some(StopReason::MaxGenerations)
        } else if self.tracker.stalled(stall_generations, tolerance) {
            Some(StopReason::Stall)
        } else {
            None
        }
    }

    /// Checks a restored core: `pending_len` candidates inside the cube and a
    /// best-so-far history as long as the run.
    pub(crate) fn validate(&self, pending_len: usize, what: &str) -> Result<(), OptimError> {
        require_state(
            self.pending.len() == pending_len && points_ok(&self.pending, self.dim),
            &format!("{what} candidates malformed or inconsistent with the configuration"),
        )?;
        self.tracker.validate(self.dim, self.generation)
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
