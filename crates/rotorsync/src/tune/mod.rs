//! Tuning: optimizers ([`optim`]) and the simulation as an objective.
//!
//! A tuning file (TOML, see `docs/tuning.md`) names a base scenario, the
//! parameters to tune — each by its path in the scenario's TOML, with bounds
//! and a linear or logarithmic scale —, the objective (the OPI of Eq. 33 or a
//! weighted sum of metrics), penalties and the optimizer settings.
//! [`TuningProblem`] turns it into a pure function from the unit cube
//! `[0,1]^n` (where the optimizers search) to an objective value:
//!
//! ```text
//! u ∈ [0,1]^n → physical values (linear or log map) → written by path into a
//! clone of the base scenario's table → Scenario::from_table → Simulation::run
//! → objective from the metrics + penalties
//! ```
//!
//! [`executor`] runs an optimizer against the problem: batches evaluated in
//! parallel, a [`Checkpoint`] after each, resume, stop conditions and an
//! [`Observer`] for progress.
//!
//! No IO happens here: the caller reads the files and hands the text in, and
//! stores the checkpoints it is handed.

pub mod executor;
pub mod optim;
pub mod path;

pub use executor::{
    CHECKPOINT_FORMAT, Checkpoint, CheckpointError, ExecError, Executor, GenerationRow, Observer,
    ObserverError, Outcome, Plan, Report, RunState, Stop, evaluate_batch, settings_id,
};

use crate::limits::{Limit, Limits, num};
use crate::metrics::opi::OpiWeights;
use crate::metrics::{MetricKey, Metrics};
use crate::scenario::{ScenarioError, from_value, parse_toml, with_defaults};
use crate::{Scenario, Simulation};
use optim::OptimizerConfig;
use serde::{Deserialize, Serialize};

/// How a unit-cube coordinate maps to a parameter's physical value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// `v = lower + u·(upper − lower)`.
    #[default]
    Linear,
    /// `v = lower·(upper/lower)^u` (needs `lower > 0`).
    Log,
}

/// One tuned parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    /// Path of the value in the scenario's TOML, e.g. `consensus.K_x` or
    /// `agents.F1.controller.gains.k_x` (agents by id).
    pub path: String,
    /// Lower bound (physical units).
    pub lower: f64,
    /// Upper bound, greater than `lower`.
    pub upper: f64,
    /// Scale of the search (default linear).
    #[serde(default)]
    pub scale: Scale,
    /// Known good value, injected into the first generation (GA, DE) or used
    /// as the CMA-ES mean.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<f64>,
}

impl Parameter {
    /// Physical value of the unit coordinate `u` (clamped into `[0, 1]`);
    /// the bounds are returned exactly at `u = 0` and `u = 1`.
    pub fn value(&self, u: f64) -> f64 {
        let u = if u.is_nan() { 0.5 } else { u.clamp(0.0, 1.0) };
        if u == 0.0 {
            return self.lower;
        }
        if u == 1.0 {
            return self.upper;
        }
        match self.scale {
            Scale::Linear => self.lower + u * (self.upper - self.lower),
            Scale::Log => {
                let (a, b) = (self.lower.ln(), self.upper.ln());
                (a + u * (b - a)).exp().clamp(self.lower, self.upper)
            }
        }
    }

    /// Unit coordinate of the physical value `v` (clamped into `[0, 1]`).
    pub fn unit(&self, v: f64) -> f64 {
        let u = match self.scale {
            Scale::Linear => (v - self.lower) / (self.upper - self.lower),
            Scale::Log => (v.ln() - self.lower.ln()) / (self.upper.ln() - self.lower.ln()),
        };
        if u.is_nan() { 0.5 } else { u.clamp(0.0, 1.0) }
    }

    fn check(&self, field: &str) -> Result<(), ScenarioError> {
        path::segments(&self.path).map_err(|r| ScenarioError::field(format!("{field}.path"), r))?;
        if !self.lower.is_finite() {
            return Err(ScenarioError::field(
                format!("{field}.lower"),
                "must be finite",
            ));
        }
        if !(self.upper.is_finite() && self.upper > self.lower) {
            return Err(ScenarioError::field(
                format!("{field}.upper"),
                format!(
                    "must be finite and greater than lower = {}, got {}",
                    self.lower, self.upper
                ),
            ));
        }
        if self.scale == Scale::Log && self.lower <= 0.0 {
            return Err(ScenarioError::field(
                format!("{field}.lower"),
                format!("scale = \"log\" needs lower > 0, got {}", self.lower),
            ));
        }
        if let Some(v) = self.initial
            && !(v >= self.lower && v <= self.upper)
        {
            return Err(ScenarioError::field(
                format!("{field}.initial"),
                format!(
                    "must lie in [lower, upper] = [{}, {}], got {v}",
                    self.lower, self.upper
                ),
            ));
        }
        Ok(())
    }
}

/// One term of a weighted-sum objective.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricTerm {
    /// Path into the run's metrics (`summary.json`'s `metrics`), e.g.
    /// `consensus.x.time`, `pairs.0.x.iae`, `pairs.L-F1.altitude.ise`,
    /// `formation.max_error`, `demands.F1.max_rotor_speed`, `opi`.
    pub metric: String,
    /// Weight (default 1).
    #[serde(default = "one")]
    pub weight: f64,
    /// Value used when the metric is null (e.g. a consensus never reached);
    /// without it such a run counts as failed and gets the divergence penalty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub missing: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// What is minimised.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Objective {
    /// The OPI of Eq. (33) from the run's IAE table.
    Opi {
        /// Weights (default: the paper's, ω̂ = 0.25, ω = 1/pairs).
        #[serde(default)]
        weights: OpiWeights,
    },
    /// `Σ weight · metric`.
    Metrics {
        /// The terms.
        terms: Vec<MetricTerm>,
    },
}

impl Default for Objective {
    fn default() -> Self {
        Objective::Opi {
            weights: OpiWeights::default(),
        }
    }
}

/// Penalties added to (or replacing) the objective.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Penalties {
    /// Objective of a run that diverged (or a candidate whose scenario is
    /// invalid, or whose objective is not a finite number): this constant
    /// plus `divergence_per_second` times the simulated time it did not reach
    /// (default 1000).
    pub divergence: f64,
    /// See `divergence` (default 100 per second).
    pub divergence_per_second: f64,
    /// Weight of the infeasible fraction: added is this times the sum, over
    /// `infeasible_agents`, of `demands.<id>.infeasible_fraction` — the
    /// fraction of control instants whose command the rotors cannot give
    /// (Ωᵢ² < 0 or outside the rotor speed limits). Default 0 (off).
    pub infeasible_fraction: f64,
    /// Agents whose infeasible fraction is penalised (default: all).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub infeasible_agents: Option<Vec<String>>,
}

impl Default for Penalties {
    fn default() -> Self {
        Penalties {
            divergence: 1000.0,
            divergence_per_second: 100.0,
            infeasible_fraction: 0.0,
            infeasible_agents: None,
        }
    }
}

/// The tuning file, minus the scenario and the optimizer (handled by hand).
/// `overrides` is deep-merged into the base scenario's table (tables key by
/// key, anything else replaced) before anything else.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TuningFile {
    name: Option<String>,
    description: Option<String>,
    #[serde(default)]
    seed: u64,
    overrides: Option<toml::Table>,
    #[serde(default)]
    parameters: Vec<Parameter>,
    objective: Option<toml::Table>,
    #[serde(default)]
    penalties: Penalties,
}

/// A tuning file that cannot be used.
#[derive(Clone, Debug, PartialEq)]
pub enum TuneError {
    /// In the tuning file itself (field paths relative to it; an inline
    /// scenario's fields start with `scenario.`).
    Tuning(ScenarioError),
    /// The base scenario file named by `scenario = "…"` could not be read.
    Load {
        /// The path as written in the tuning file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The base scenario file named by `scenario = "…"` is invalid.
    Base {
        /// The path as written in the tuning file.
        path: String,
        /// What is wrong, with field paths relative to that file.
        error: ScenarioError,
    },
}

impl std::fmt::Display for TuneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TuneError::Tuning(e) => write!(f, "{e}"),
            TuneError::Load { path, reason } => {
                write!(f, "field `scenario`: cannot read `{path}`: {reason}")
            }
            TuneError::Base { path, error } => write!(f, "base scenario `{path}`: {error}"),
        }
    }
}

impl std::error::Error for TuneError {}

impl From<ScenarioError> for TuneError {
    fn from(e: ScenarioError) -> Self {
        TuneError::Tuning(e)
    }
}

/// Where the base scenario came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ScenarioSource {
    /// `scenario = "path"`: the path as written (relative to the tuning file).
    File(String),
    /// An inline `[scenario]` table.
    Inline,
}

/// The result of evaluating one candidate.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// Objective including penalties (always finite).
    pub objective: f64,
    /// Physical values of the parameters, in file order.
    pub values: Vec<f64>,
    /// Metrics of the run (`None` if the candidate's scenario was invalid).
    pub metrics: Option<Metrics>,
    /// Why the candidate failed (divergence, invalid scenario, missing
    /// metric), `None` if it ran to the end.
    pub failed: Option<String>,
    /// Simulated time reached [s].
    pub t_end: f64,
}

/// A tuning problem: base scenario, parameters, objective, penalties,
/// optimizer settings. Evaluation is a pure function of the unit point.
#[derive(Clone, Debug)]
pub struct TuningProblem {
    /// Name (the file's `name`, else the name given to the parser).
    pub name: String,
    /// Free text.
    pub description: String,
    /// Where the base scenario came from.
    pub source: ScenarioSource,
    /// The tuned parameters, in file order.
    pub parameters: Vec<Parameter>,
    /// What is minimised.
    pub objective: Objective,
    /// Penalties.
    pub penalties: Penalties,
    /// Optimizer settings (`[optimizer]`, default GA).
    pub optimizer: OptimizerConfig,
    /// Seed (default 0).
    pub seed: u64,
    base: toml::Table,
    base_name: String,
    base_scenario: Scenario,
    fingerprint: String,
    /// The objective's metric paths, resolved at load (one per term).
    metric_keys: Vec<MetricKey>,
    /// The limits and the work of the costliest candidate.
    run_budget: RunBudget,
}

/// What [`TuningProblem::check_budget`] checks an optimizer's settings
/// against.
#[derive(Clone, Debug)]
struct RunBudget {
    limits: Limits,
    /// Agent-steps of the costliest candidate found at load.
    work: f64,
    /// Which candidate that is, for messages.
    costliest: String,
}

impl RunBudget {
    fn check(&self, cfg: &OptimizerConfig, dim: usize) -> Result<(), String> {
        let l = &self.limits;
        let (pop, gens) = (
            cfg.population_size(dim) as f64,
            cfg.max_generations(dim) as f64,
        );
        let change = "population or generations ([optimizer], --population, --generations)";
        l.check(Limit::Population, pop, "the population", change)?;
        l.check(Limit::Generations, gens, "the generations", change)?;
        let evals = pop * gens;
        l.check(
            Limit::Evaluations,
            evals,
            &format!("{} × {} generations", num(pop), num(gens)),
            change,
        )?;
        l.check(
            Limit::TuneAgentSteps,
            evals * self.work,
            &format!(
                "{} evaluations × {} agent-steps ({})",
                num(evals),
                num(self.work),
                self.costliest
            ),
            "the population, the generations, or the bounds of the parameters that lengthen a run",
        )
    }
}

/// FNV-1a (64 bit) of a text, as 16 hex digits: an identity for checkpoints,
/// not a cryptographic hash.
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Parses `[optimizer]`: `kind` (default `"ga"`), for the GA an optional
/// `preset = "matlab"` ([`GaConfig::matlab_like`](optim::GaConfig::matlab_like))
/// or `"default"`, and any field of the chosen configuration (the rest keep
/// their defaults; unknown keys refused). For the GA, `generations` without
/// `generations_per_dim` replaces a preset's per-dimension rule. See
/// [`OptimizerConfig::from_table`].
pub fn parse_optimizer(table: Option<&toml::Table>) -> Result<OptimizerConfig, ScenarioError> {
    OptimizerConfig::from_table(table)
}

/// Name of an optimizer configuration's algorithm: `ga`, `cmaes` or `de`.
pub fn optimizer_kind(cfg: &OptimizerConfig) -> &'static str {
    cfg.kind()
}

/// Candidates per generation of `cfg` for `dim` variables (the GA evaluates
/// only `population − elites` from its second generation on).
pub fn population_size(cfg: &OptimizerConfig, dim: usize) -> usize {
    cfg.population_size(dim)
}

/// Maximum number of generations of `cfg` for `dim` variables.
pub fn max_generations(cfg: &OptimizerConfig, dim: usize) -> usize {
    cfg.max_generations(dim)
}

/// Upper bound on the evaluations of a full run of `cfg` (stall or
/// tolerance stops end earlier).
pub fn planned_evaluations(cfg: &OptimizerConfig, dim: usize) -> usize {
    cfg.planned_evaluations(dim)
}

/// Applies command-line style overrides to an optimizer configuration; see
/// [`OptimizerConfig::with_overrides`].
///
/// # Errors
/// [`optim::OptimError::UnknownKind`] for an unknown `kind`.
pub fn override_optimizer(
    cfg: &OptimizerConfig,
    dim: usize,
    kind: Option<&str>,
    population: Option<usize>,
    generations: Option<usize>,
) -> Result<OptimizerConfig, optim::OptimError> {
    cfg.with_overrides(dim, kind, population, generations)
}

/// The metrics of `sc` without running it: a zero-length run, used to check
/// metric paths against the scenario's agents and pairs.
pub(crate) fn metrics_skeleton(sc: &Scenario) -> Result<Metrics, String> {
    let mut s = sc.clone();
    s.sim.steps = 0;
    s.metrics.settle_time = 0.0;
    let mut sim = Simulation::new(s).map_err(|e| e.to_string())?;
    Ok(sim.run().metrics)
}

/// The base scenario of a tuning or study file, loaded and validated.
pub(crate) struct BaseScenario {
    /// Where it came from.
    pub source: ScenarioSource,
    /// Its table, with the file's `overrides` merged in.
    pub table: toml::Table,
    /// Its name (the file stem, or the name given to the parser).
    pub name: String,
    /// The base file's text (empty for an inline table).
    pub text: String,
    /// The validated scenario.
    pub scenario: Scenario,
}

/// Loads the base scenario `scenario` (a path or an inline table) of a
/// tuning or study file, merges `overrides` into it and validates it.
pub(crate) fn load_base<F>(
    scenario: Option<toml::Value>,
    overrides: Option<&toml::Table>,
    name: &str,
    load: &mut F,
    limits: &Limits,
) -> Result<BaseScenario, TuneError>
where
    F: FnMut(&str) -> Result<String, String>,
{
    let (source, base, base_name, base_text) = match scenario {
        None => {
            return Err(ScenarioError::field(
                "scenario",
                "missing: give a file (scenario = \"base.toml\") or an inline [scenario] table",
            )
            .into());
        }
        Some(toml::Value::String(p)) => {
            let text = load(&p).map_err(|reason| TuneError::Load {
                path: p.clone(),
                reason,
            })?;
            let mut t = parse_toml(&text).map_err(|error| TuneError::Base {
                path: p.clone(),
                error,
            })?;
            // Files the base names are relative to it.
            let dir = std::path::Path::new(&p).parent().map(|d| d.to_path_buf());
            crate::scenario::files::inline_csv_layouts(&mut t, &mut |f| {
                let f = match &dir {
                    Some(d) => d.join(f).to_string_lossy().into_owned(),
                    None => f.to_string(),
                };
                load(&f)
            })
            .map_err(|error| TuneError::Base {
                path: p.clone(),
                error,
            })?;
            let stem = std::path::Path::new(&p)
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("scenario")
                .to_string();
            (ScenarioSource::File(p), t, stem, text)
        }
        Some(toml::Value::Table(mut t)) => {
            crate::scenario::files::inline_csv_layouts(&mut t, &mut *load).map_err(
                |e| match e {
                    ScenarioError::Field { field, reason } => {
                        ScenarioError::field(format!("scenario.{field}"), reason)
                    }
                    other => other,
                },
            )?;
            (ScenarioSource::Inline, t, name.to_string(), String::new())
        }
        Some(_) => {
            return Err(ScenarioError::field(
                "scenario",
                "must be a file path (a string) or a table",
            )
            .into());
        }
    };
    let mut base = base;
    if let Some(over) = overrides {
        // The base file must be valid on its own: its errors name it.
        if let ScenarioSource::File(p) = &source {
            Scenario::from_table_limited(base.clone(), &base_name, limits).map_err(|error| {
                TuneError::Base {
                    path: p.clone(),
                    error,
                }
            })?;
        }
        let mut v = toml::Value::Table(base);
        crate::scenario::merge_into(&mut v, &toml::Value::Table(over.clone()));
        let toml::Value::Table(t) = v else {
            unreachable!("merging tables gives a table")
        };
        base = t;
        Scenario::from_table_limited(base.clone(), &base_name, limits).map_err(|e| {
            ScenarioError::field(
                "overrides",
                format!("the base scenario with these overrides is invalid: {e}"),
            )
        })?;
    }
    let base_scenario =
        Scenario::from_table_limited(base.clone(), &base_name, limits).map_err(|error| {
            match &source {
                ScenarioSource::File(p) => TuneError::Base {
                    path: p.clone(),
                    error,
                },
                ScenarioSource::Inline => TuneError::Tuning(match error {
                    ScenarioError::Field { field, reason } => ScenarioError::field(
                        if field.is_empty() {
                            "scenario".to_string()
                        } else {
                            format!("scenario.{field}")
                        },
                        reason,
                    ),
                    other => other,
                }),
            }
        })?;
    Ok(BaseScenario {
        source,
        table: base,
        name: base_name,
        text: base_text,
        scenario: base_scenario,
    })
}

impl TuningProblem {
    /// Parses a tuning file's text. `name` names a problem without `name`
    /// (typically the file stem). `load` returns the text of the base
    /// scenario file for `scenario = "path"` (the path as written; resolve it
    /// relative to the tuning file) or a reason it cannot.
    ///
    /// # Errors
    /// [`TuneError`] naming the field and the reason, in one line.
    pub fn from_toml_str<F>(src: &str, name: &str, load: F) -> Result<TuningProblem, TuneError>
    where
        F: FnMut(&str) -> Result<String, String>,
    {
        Self::from_toml_str_limited(src, name, load, &Limits::default())
    }

    /// As [`TuningProblem::from_toml_str`], with the budgets `limits`: the
    /// base scenario's (agents, edges, steps, pairs), each candidate's, and
    /// the run's (population, generations, evaluations, and the agent-steps
    /// of the whole run at the costliest parameter bound), checked here for
    /// the file's optimizer settings and by [`TuningProblem::check_budget`]
    /// for overridden ones.
    ///
    /// # Errors
    /// [`TuneError`] naming the field and the reason, in one line.
    pub fn from_toml_str_limited<F>(
        src: &str,
        name: &str,
        mut load: F,
        limits: &Limits,
    ) -> Result<TuningProblem, TuneError>
    where
        F: FnMut(&str) -> Result<String, String>,
    {
        let mut table = parse_toml(src)?;
        let scenario = table.remove("scenario");
        let optimizer = match table.remove("optimizer") {
            None => None,
            Some(toml::Value::Table(t)) => Some(t),
            Some(_) => {
                return Err(ScenarioError::field("optimizer", "must be a table").into());
            }
        };
        let file: TuningFile = from_value(toml::Value::Table(table), "")?;
        let optimizer = parse_optimizer(optimizer.as_ref())?;

        let BaseScenario {
            source,
            table: base,
            name: base_name,
            text: base_text,
            scenario: base_scenario,
        } = load_base(scenario, file.overrides.as_ref(), name, &mut load, limits)?;

        // Parameters.
        if file.parameters.is_empty() {
            return Err(ScenarioError::field(
                "parameters",
                "nothing to tune: add at least one [[parameters]] table",
            )
            .into());
        }
        for (k, p) in file.parameters.iter().enumerate() {
            let field = format!("parameters[{k}]");
            p.check(&field)?;
            if let Some(j) = file.parameters[..k].iter().position(|q| q.path == p.path) {
                return Err(ScenarioError::field(
                    format!("{field}.path"),
                    format!("`{}` is already tuned by parameters[{j}]", p.path),
                )
                .into());
            }
            let mut t = base.clone();
            let probe = p.value(0.5);
            path::set_number(&mut t, &p.path, probe)
                .map_err(|r| ScenarioError::field(format!("{field}.path"), r))?;
            Scenario::from_table_limited(t, &base_name, limits).map_err(|e| {
                ScenarioError::field(
                    format!("{field}.path"),
                    format!(
                        "`{}` = {probe} is not accepted by the scenario: {e}",
                        p.path
                    ),
                )
            })?;
        }

        // The costliest candidate the bounds allow: each parameter at each
        // bound (the others at the base), validated without the step
        // budgets, its agent-steps counted; over a budget, refused here
        // rather than by every candidate (or after hours of runs).
        let mut unbounded = *limits;
        unbounded.set(Limit::Steps, u64::MAX);
        unbounded.set(Limit::AgentSteps, u64::MAX);
        let work_of = |sc: &Scenario| sc.agents.len() as f64 * (sc.sim.t_final / sc.sim.dt).ceil();
        let mut costliest = (work_of(&base_scenario), "the base scenario".to_string());
        for (k, p) in file.parameters.iter().enumerate() {
            for (end, u) in [("lower", 0.0), ("upper", 1.0)] {
                let mut t = base.clone();
                let v = p.value(u);
                if path::set_number(&mut t, &p.path, v).is_err() {
                    continue;
                }
                let Ok(sc) = Scenario::from_table_limited(t, &base_name, &unbounded) else {
                    continue;
                };
                let field = format!("parameters[{k}].{end}");
                let steps = (sc.sim.t_final / sc.sim.dt).ceil();
                let what = format!("`{}` = {} (a candidate)", p.path, num(v));
                limits
                    .check(Limit::Steps, steps, &what, &field)
                    .and_then(|()| limits.check(Limit::AgentSteps, work_of(&sc), &what, &field))
                    .map_err(|r| ScenarioError::field(&field, r))?;
                if work_of(&sc) > costliest.0 {
                    costliest = (work_of(&sc), format!("`{}` at {field}", p.path));
                }
            }
        }

        // Objective.
        let objective = match file.objective {
            None => Objective::default(),
            Some(mut t) => {
                if !t.contains_key("kind") {
                    t.insert("kind".into(), toml::Value::String("opi".into()));
                }
                from_value::<Objective>(toml::Value::Table(t), "objective")?
            }
        };
        let skeleton = metrics_skeleton(&base_scenario)
            .map_err(|r| ScenarioError::field("scenario", format!("cannot be simulated: {r}")))?;
        let mut metric_keys = Vec::new();
        match &objective {
            Objective::Opi { weights } => {
                let pairs = skeleton.pairs.len();
                if pairs == 0 {
                    return Err(ScenarioError::field(
                        "objective.kind",
                        "the OPI needs at least two team agents (a pair) in the scenario",
                    )
                    .into());
                }
                weights
                    .validate(pairs)
                    .map_err(|e| ScenarioError::field("objective.weights", e.to_string()))?;
            }
            Objective::Metrics { terms } => {
                if terms.is_empty() {
                    return Err(ScenarioError::field(
                        "objective.terms",
                        "needs at least one { metric = \"…\", weight = … }",
                    )
                    .into());
                }
                for (k, term) in terms.iter().enumerate() {
                    let f = format!("objective.terms[{k}]");
                    metric_keys.push(
                        MetricKey::resolve(&term.metric, &skeleton)
                            .map_err(|r| ScenarioError::field(format!("{f}.metric"), r))?,
                    );
                    if !term.weight.is_finite() {
                        return Err(
                            ScenarioError::field(format!("{f}.weight"), "must be finite").into(),
                        );
                    }
                    if let Some(m) = term.missing
                        && !m.is_finite()
                    {
                        return Err(
                            ScenarioError::field(format!("{f}.missing"), "must be finite").into(),
                        );
                    }
                }
            }
        }

        // Penalties.
        let pen = &file.penalties;
        for (key, v) in [
            ("divergence", pen.divergence),
            ("divergence_per_second", pen.divergence_per_second),
            ("infeasible_fraction", pen.infeasible_fraction),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ScenarioError::field(
                    format!("penalties.{key}"),
                    format!("must be finite and non-negative, got {v}"),
                )
                .into());
            }
        }
        if let Some(ids) = &pen.infeasible_agents {
            for (k, id) in ids.iter().enumerate() {
                if !base_scenario.agents.iter().any(|a| &a.id == id) {
                    return Err(ScenarioError::field(
                        format!("penalties.infeasible_agents[{k}]"),
                        format!("no agent with id `{id}` in the scenario"),
                    )
                    .into());
                }
            }
        }
        let dim = file.parameters.len();
        let run_budget = RunBudget {
            limits: *limits,
            work: costliest.0,
            costliest: costliest.1,
        };
        run_budget
            .check(&optimizer, dim)
            .map_err(|r| ScenarioError::field("optimizer", r))?;
        optimizer
            .build(dim, file.seed, None)
            .map_err(|e| ScenarioError::field("optimizer", e.to_string()))?;

        let fingerprint = if base_text.is_empty() {
            fingerprint(src)
        } else {
            fingerprint(&format!("{src}\u{0}{base_text}"))
        };
        Ok(TuningProblem {
            name: file.name.unwrap_or_else(|| name.to_string()),
            description: file.description.unwrap_or_default(),
            source,
            parameters: file.parameters,
            objective,
            penalties: file.penalties,
            optimizer,
            seed: file.seed,
            base,
            base_name,
            base_scenario,
            fingerprint,
            metric_keys,
            run_budget,
        })
    }

    /// Checks the run budget of the optimizer settings `cfg` (population,
    /// generations, evaluations, agent-steps of the whole run) against the
    /// limits the problem was loaded with, before anything is allocated.
    ///
    /// # Errors
    /// One line: what was asked, the limit, what to change.
    pub fn check_budget(&self, cfg: &OptimizerConfig) -> Result<(), String> {
        self.run_budget.check(cfg, self.dim())
    }

    /// Number of tuned parameters.
    pub fn dim(&self) -> usize {
        self.parameters.len()
    }

    /// Identity of the problem: [`fingerprint`] of the tuning file's text
    /// and the base scenario file's text.
    pub fn fingerprint(&self) -> &str {
        &self.fingerprint
    }

    /// The base scenario's table, as parsed, with the file's `overrides` merged in.
    pub fn base_table(&self) -> &toml::Table {
        &self.base
    }

    /// The base scenario, validated.
    pub fn base_scenario(&self) -> &Scenario {
        &self.base_scenario
    }

    /// Physical values of the unit point `x`.
    pub fn values(&self, x: &[f64]) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(x)
            .map(|(p, &u)| p.value(u))
            .collect()
    }

    /// Unit point of the physical values `v`.
    pub fn unit_point(&self, v: &[f64]) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(v)
            .map(|(p, &v)| p.unit(v))
            .collect()
    }

    /// The base scenario's table with the values of `x` written in.
    ///
    /// # Panics
    /// Never for a problem built by [`TuningProblem::from_toml_str`] (every
    /// path was checked to be writable).
    pub fn apply(&self, x: &[f64]) -> toml::Table {
        self.apply_values(&self.values(x))
    }

    /// The base scenario's table with the physical values `v` written in.
    pub fn apply_values(&self, v: &[f64]) -> toml::Table {
        let mut t = self.base.clone();
        for (p, &value) in self.parameters.iter().zip(v) {
            path::set_number(&mut t, &p.path, value).expect("path checked at load time");
        }
        t
    }

    /// The value the base scenario gives the parameter at `path`: written in
    /// its table, or for `consensus.*` Table 7's default, or for
    /// `agents.<id>.controller.*` the validated controller's value.
    pub fn base_value(&self, p: &str) -> Option<f64> {
        if let Some(v) = path::get_number(&self.base, p) {
            return Some(v);
        }
        let segs = path::segments(p).ok()?;
        if segs.len() == 2 && segs[0] == "consensus" {
            let over = self.base.get("consensus").and_then(|v| v.as_table());
            let gains: crate::control::ConsensusGains =
                with_defaults(&crate::control::ConsensusGains::paper(), over, "consensus").ok()?;
            let t = toml::Table::try_from(gains).ok()?;
            return path::get_number(&t, segs[1]);
        }
        if segs.len() > 3 && segs[0] == "agents" && segs[2] == "controller" {
            let a = self.base_scenario.agents.iter().find(|a| a.id == segs[1])?;
            let t = match &a.controller {
                crate::scenario::ControllerSpec::Leader(c) => toml::Table::try_from(c.as_ref()),
                crate::scenario::ControllerSpec::Follower(c) => toml::Table::try_from(c.as_ref()),
                _ => return None,
            }
            .ok()?;
            return path::get_number(&t, &segs[3..].join("."));
        }
        None
    }

    /// The base scenario's own values of the parameters (see
    /// [`TuningProblem::base_value`]), `None` where unknown.
    pub fn base_values(&self) -> Vec<Option<f64>> {
        self.parameters
            .iter()
            .map(|p| self.base_value(&p.path))
            .collect()
    }

    /// The initial point handed to the optimizer: `None` unless some
    /// parameter has `initial`; then those values, and for the others the
    /// base scenario's value (clamped into the bounds) or the middle of the
    /// range.
    pub fn initial_point(&self) -> Option<Vec<f64>> {
        if self.parameters.iter().all(|p| p.initial.is_none()) {
            return None;
        }
        Some(
            self.parameters
                .iter()
                .map(|p| match p.initial.or_else(|| self.base_value(&p.path)) {
                    Some(v) => p.unit(v),
                    None => 0.5,
                })
                .collect(),
        )
    }

    /// Builds the optimizer `cfg` for this problem, seeded with `seed`, with
    /// [`TuningProblem::initial_point`].
    pub fn build_optimizer(
        &self,
        cfg: &OptimizerConfig,
        seed: u64,
    ) -> Result<Box<dyn optim::Optimizer>, optim::OptimError> {
        cfg.build(self.dim(), seed, self.initial_point().as_deref())
    }

    /// A fresh [`RunState`] of the optimizer `cfg` seeded with `seed` (built
    /// by [`TuningProblem::build_optimizer`]), for [`Executor::run`] with
    /// [`TuningProblem::objective`].
    ///
    /// # Errors
    /// [`optim::OptimError`] for a configuration that does not build.
    pub fn start(&self, cfg: &OptimizerConfig, seed: u64) -> Result<RunState, optim::OptimError> {
        Ok(RunState::new(
            self.build_optimizer(cfg, seed)?,
            cfg.clone(),
            seed,
            self.fingerprint(),
        ))
    }

    /// The objective of the unit point `x` ([`TuningProblem::evaluate`]'s),
    /// the function the executor minimises.
    pub fn objective(&self, x: &[f64]) -> f64 {
        self.evaluate(x).objective
    }

    fn failure_penalty(&self, t_final: f64, t_end: f64) -> f64 {
        let remaining = (t_final - t_end).max(0.0);
        self.penalties.divergence + self.penalties.divergence_per_second * remaining
    }

    /// Evaluates the unit point `x`: a pure, deterministic function.
    pub fn evaluate(&self, x: &[f64]) -> Evaluation {
        let values = self.values(x);
        let table = self.apply_values(&values);
        self.evaluate_table(table, values)
    }

    /// Evaluates the base scenario as it is (its own values).
    pub fn evaluate_base(&self) -> Evaluation {
        let values = self
            .base_values()
            .into_iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect();
        self.evaluate_scenario(&self.base_scenario, values)
    }

    fn evaluate_table(&self, table: toml::Table, values: Vec<f64>) -> Evaluation {
        let t_final = self.base_scenario.sim.t_final;
        match Scenario::from_table_limited(table, &self.base_name, &self.run_budget.limits) {
            Ok(sc) => self.evaluate_scenario(&sc, values),
            Err(e) => Evaluation {
                objective: self.failure_penalty(t_final, 0.0),
                values,
                metrics: None,
                failed: Some(format!("invalid scenario: {e}")),
                t_end: 0.0,
            },
        }
    }

    fn evaluate_scenario(&self, sc: &Scenario, values: Vec<f64>) -> Evaluation {
        let t_final = sc.sim.t_final;
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Simulation::new(sc.clone()).map(|mut s| s.run())
        }));
        let outcome = match run {
            Ok(Ok(o)) => o,
            Ok(Err(e)) => {
                return Evaluation {
                    objective: self.failure_penalty(t_final, 0.0),
                    values,
                    metrics: None,
                    failed: Some(format!("cannot simulate: {e}")),
                    t_end: 0.0,
                };
            }
            Err(_) => {
                return Evaluation {
                    objective: self.failure_penalty(t_final, 0.0),
                    values,
                    metrics: None,
                    failed: Some("the simulation panicked".into()),
                    t_end: 0.0,
                };
            }
        };
        let t_end = outcome.t_end;
        if let Some(f) = &outcome.failure {
            return Evaluation {
                objective: self.failure_penalty(t_final, t_end),
                values,
                failed: Some(f.to_string()),
                metrics: Some(outcome.metrics),
                t_end,
            };
        }
        let (objective, failed) = match self.score(&outcome.metrics) {
            Ok(v) if v.is_finite() => (v, None),
            Ok(v) => (
                self.failure_penalty(t_final, 0.0),
                Some(format!("objective is {v}")),
            ),
            Err(r) => (self.failure_penalty(t_final, 0.0), Some(r)),
        };
        Evaluation {
            objective,
            values,
            metrics: Some(outcome.metrics),
            failed,
            t_end,
        }
    }

    /// Objective plus the infeasibility penalty, from a complete run's metrics.
    fn score(&self, m: &Metrics) -> Result<f64, String> {
        let mut value = match &self.objective {
            Objective::Opi { weights } => {
                crate::metrics::opi::opi(&m.iae_table(), weights).map_err(|e| e.to_string())?
            }
            Objective::Metrics { terms } => {
                let mut sum = 0.0;
                for (term, key) in terms.iter().zip(&self.metric_keys) {
                    let v = match key.get(m)? {
                        Some(v) => v,
                        None => term
                            .missing
                            .ok_or_else(|| format!("metric `{}` is null", term.metric))?,
                    };
                    if term.weight != 0.0 {
                        sum += term.weight * v;
                    }
                }
                sum
            }
        };
        let w = self.penalties.infeasible_fraction;
        if w != 0.0 {
            let total: f64 = m
                .demands
                .iter()
                .filter(|(id, _)| {
                    self.penalties
                        .infeasible_agents
                        .as_ref()
                        .is_none_or(|ids| ids.iter().any(|x| x == *id))
                })
                .map(|(_, d)| d.infeasible_fraction)
                .sum();
            value += w * total;
        }
        Ok(value)
    }
}

#[cfg(test)]
mod tests {
    use super::optim::{CmaEsConfig, GaConfig};
    use super::*;

    #[test]
    fn fingerprint_is_fnv1a() {
        assert_eq!(fingerprint(""), "cbf29ce484222325");
        assert_eq!(fingerprint("a"), "af63dc4c8601ec8c");
        assert_ne!(fingerprint("ab"), fingerprint("ba"));
    }

    #[test]
    fn override_switches_kind_keeping_the_budget() {
        let ga = OptimizerConfig::Ga(GaConfig {
            population: 40,
            generations: 12,
            ..GaConfig::default()
        });
        let c = override_optimizer(&ga, 8, Some("cmaes"), None, None).unwrap();
        assert_eq!(population_size(&c, 8), 40);
        assert_eq!(max_generations(&c, 8), 12);
        let c = override_optimizer(&ga, 8, Some("ga"), Some(8), Some(3)).unwrap();
        assert_eq!(planned_evaluations(&c, 8), 8 + 2 * 7);
        let m = OptimizerConfig::Ga(GaConfig::matlab_like());
        assert_eq!(max_generations(&m, 8), 800);
        let m = override_optimizer(&m, 8, None, None, Some(5)).unwrap();
        assert_eq!(max_generations(&m, 8), 5);
        assert!(override_optimizer(&ga, 8, Some("pso"), None, None).is_err());
    }

    #[test]
    fn optimizer_tables_parse_with_presets() {
        let t: toml::Table = "preset = \"matlab\"\ngenerations = 7".parse().unwrap();
        let c = parse_optimizer(Some(&t)).unwrap();
        let OptimizerConfig::Ga(g) = &c else {
            panic!("not ga")
        };
        assert_eq!(g.population, 200);
        assert_eq!(c_max(&c), 7);
        let t: toml::Table = "kind = \"cmaes\"\nsigma0 = 0.2".parse().unwrap();
        assert!(matches!(
            parse_optimizer(Some(&t)).unwrap(),
            OptimizerConfig::CmaEs(CmaEsConfig { sigma0: 0.2, .. })
        ));
        for bad in [
            "kind = \"cmaes\"\npreset = \"matlab\"",
            "preset = \"octave\"",
            "kind = \"pso\"",
            "popsize = 3",
        ] {
            let t: toml::Table = bad.parse().unwrap();
            let e = parse_optimizer(Some(&t)).unwrap_err();
            assert!(e.to_string().contains("optimizer"), "{bad}: {e}");
        }
    }

    fn c_max(c: &OptimizerConfig) -> usize {
        max_generations(c, 8)
    }
}
