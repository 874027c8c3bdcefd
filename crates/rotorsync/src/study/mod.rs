//! Studies: a designed set of runs of one base scenario, summarised.
//!
//! A study file (TOML, see `docs/studies.md`) names a base scenario (a path
//! or an inline table, with `overrides`, exactly as a tuning file does), the
//! parameters to vary — each by its path in the scenario's TOML
//! ([`crate::tune::path`]) —, a [`design`] (full grid, random, Latin
//! hypercube, Sobol), the number of replicates per design point, the metrics
//! to collect (by their paths in `summary.json`'s `metrics`, as a tuning
//! objective names them: [`crate::metrics::key`]) and an optional success
//! criterion.
//!
//! ```text
//! run i → point p = i / replicates, replicate r = i % replicates
//!       → values of p (the design) and the run's seed (derived from the
//!         study's seed and (p, r)) written by path into a clone of the base
//!         table → Scenario::from_table → Simulation::run → Row
//! ```
//!
//! [`Study::run_point`] runs one run by its index — a pure function, the
//! entry point of front ends that schedule runs themselves —, and
//! [`executor::SweepExecutor`] runs a shard's runs in parallel, handing the
//! rows to an [`executor::SweepObserver`] in index order (whatever the
//! thread count) with a checkpoint after each batch. [`stats`] summarises
//! rows; [`rows`] is the text of the output files (`runs.csv`,
//! `study.json`, `summary.json`, `checkpoint.json`). The library does no IO: the caller reads the files and stores the
//! rows and the checkpoints it is handed.

pub mod design;
pub mod executor;
pub mod predicted;
pub mod rows;
pub mod stats;

pub use design::{Design, Distribution};
pub use executor::{
    SWEEP_CHECKPOINT_FORMAT, Shard, SweepCheckpoint, SweepExecutor, SweepObserver, SweepOutcome,
};
pub use predicted::{PredictedKey, Prediction};
pub use rows::CheckpointFile;
pub use stats::{MetricStats, PERCENTILES};

use crate::channel::Channel;
use crate::limits::{Limit, Limits, num};
use crate::metrics::MetricKey;
use crate::rng::Stream;
use crate::scenario::{ScenarioError, from_value, parse_toml};
use crate::tune::{Parameter, Scale, ScenarioSource, TuneError, fingerprint, path};
use crate::{Scenario, Simulation};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Version of `study.json`'s layout ([`StudyInfo`]).
pub const STUDY_INFO_FORMAT: u64 = 1;

/// How each run's seed is derived from the study's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SeedMode {
    /// Every run its own seed, from (point, replicate).
    #[default]
    PerRun,
    /// Replicate r gets the same seed at every point (common random
    /// numbers: points differ by their parameters only).
    PerReplicate,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    name: Option<String>,
    description: Option<String>,
    #[serde(default)]
    seed: u64,
    overrides: Option<toml::Table>,
    design: Option<DesignFile>,
    #[serde(default)]
    parameters: Vec<ParamFile>,
    #[serde(default)]
    metrics: Vec<String>,
    #[serde(default)]
    success: SuccessFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignFile {
    kind: String,
    points: Option<usize>,
    #[serde(default = "one")]
    replicates: usize,
    #[serde(default)]
    seeds: SeedMode,
    #[serde(default)]
    seed_paths: Vec<String>,
}

fn one() -> usize {
    1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Space {
    from: f64,
    to: f64,
    count: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamFile {
    path: String,
    values: Option<Vec<f64>>,
    linspace: Option<Space>,
    logspace: Option<Space>,
    distribution: Option<String>,
    lower: Option<f64>,
    upper: Option<f64>,
    mean: Option<f64>,
    sd: Option<f64>,
    scale: Option<Scale>,
}

/// When a run counts as a success.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuccessFile {
    /// The run reached `t_final` without divergence (default true).
    pub no_divergence: bool,
    /// Channels whose consensus must be reached (a consensus time).
    pub consensus: Vec<String>,
    /// `formation.max_error` must be below this [m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_formation_error: Option<f64>,
}

impl Default for SuccessFile {
    fn default() -> Self {
        SuccessFile {
            no_divergence: true,
            consensus: Vec::new(),
            max_formation_error: None,
        }
    }
}

/// One varied parameter, as `study.json` records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamInfo {
    /// Path in the scenario's TOML.
    pub path: String,
    /// The grid axis (grids only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<Vec<f64>>,
}

/// What outputs and merges need of a study (written as `study.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyInfo {
    /// Layout version, [`STUDY_INFO_FORMAT`].
    pub format: u64,
    /// Name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Identity: FNV-1a of the study file's and the base file's texts.
    pub fingerprint: String,
    /// The study's seed.
    pub seed: u64,
    /// Name of the base scenario.
    pub scenario: String,
    /// `grid`, `random`, `lhs` or `sobol`.
    pub design: String,
    /// Design points.
    pub points: usize,
    /// Runs per point.
    pub replicates: usize,
    /// Runs in all (points × replicates).
    pub runs: usize,
    /// How run seeds are derived.
    pub seeds: SeedMode,
    /// The varied parameters, in file order.
    pub parameters: Vec<ParamInfo>,
    /// The collected metrics, in file order.
    pub metrics: Vec<String>,
    /// The success criterion.
    pub success: SuccessFile,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Reached `t_final`.
    Ok,
    /// Diverged (agent and state named).
    Diverged,
    /// The run's scenario was refused or could not be simulated.
    Invalid,
}

impl Status {
    /// `ok`, `diverged`, `invalid`.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::Invalid => "invalid",
        }
    }

    /// The status of a name.
    pub fn from_name(s: &str) -> Option<Status> {
        [Status::Ok, Status::Diverged, Status::Invalid]
            .into_iter()
            .find(|v| v.name() == s)
    }
}

/// One run's result: a line of `runs.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Run index, from 0.
    pub run: usize,
    /// Design point.
    pub point: usize,
    /// Replicate of the point.
    pub replicate: usize,
    /// The run's seed (written to `[sim] seed` and the `seed_paths`).
    pub seed: u64,
    /// Parameter values, in file order.
    pub values: Vec<f64>,
    /// How it ended.
    pub status: Status,
    /// The success criterion held.
    pub success: bool,
    /// Simulated time reached [s].
    pub t_end: f64,
    /// Agent that diverged.
    pub agent: Option<String>,
    /// State that diverged.
    pub state: Option<String>,
    /// Why it diverged or was refused.
    pub reason: Option<String>,
    /// Metric values, in file order (`None`: null).
    pub metrics: Vec<Option<f64>>,
}

/// A collected metric, resolved: read off the run's metrics, or predicted
/// from its scenario ([`predicted`]).
#[derive(Clone, Debug)]
enum Collected {
    /// A path of `summary.json`'s `metrics` ([`MetricKey`]).
    Run(MetricKey),
    /// A `predicted.*` path.
    Predicted(PredictedKey),
}

/// A study, loaded and checked: every run's scenario is one write of
/// numbers into the base table away.
#[derive(Clone, Debug)]
pub struct Study {
    info: StudyInfo,
    source: ScenarioSource,
    base: toml::Table,
    base_name: String,
    base_scenario: Scenario,
    design: Design,
    seed_paths: Vec<String>,
    metric_keys: Vec<Collected>,
    success_channels: Vec<Channel>,
    limits: Limits,
}

/// The base scenario as the messages of a study's probes name it.
fn probe_error(field: &str, what: &str, e: ScenarioError) -> ScenarioError {
    ScenarioError::field(
        field,
        format!("{what} is not accepted by the scenario: {e}"),
    )
}

impl Study {
    /// Parses a study file's text with the default budgets; see
    /// [`Study::from_toml_str_limited`].
    ///
    /// # Errors
    /// [`TuneError`] naming the field and the reason, in one line.
    pub fn from_toml_str<F>(src: &str, name: &str, load: F) -> Result<Study, TuneError>
    where
        F: FnMut(&str) -> Result<String, String>,
    {
        Self::from_toml_str_limited(src, name, load, &Limits::default())
    }

    /// Parses a study file's text. `name` names a study without `name`
    /// (typically the file stem); `load` returns the text of the base
    /// scenario file (path as written, relative to the study file). The
    /// budgets: the base scenario's, each parameter's extreme values' (steps,
    /// agent-steps), the number of runs (`evaluations`) and the agent-steps
    /// of all the runs at the costliest extreme (`tune_agent_steps`).
    ///
    /// # Errors
    /// [`TuneError`] naming the field and the reason, in one line.
    pub fn from_toml_str_limited<F>(
        src: &str,
        name: &str,
        mut load: F,
        limits: &Limits,
    ) -> Result<Study, TuneError>
    where
        F: FnMut(&str) -> Result<String, String>,
    {
        let mut table = parse_toml(src)?;
        let scenario = table.remove("scenario");
        let file: StudyFile = from_value(toml::Value::Table(table), "")?;
        let base =
            crate::tune::load_base(scenario, file.overrides.as_ref(), name, &mut load, limits)?;
        let Some(df) = &file.design else {
            return Err(ScenarioError::field(
                "design",
                "missing: add a [design] table with kind = \"grid\", \"random\", \"lhs\" or \"sobol\"",
            )
            .into());
        };
        let field = |f: &str, r: String| TuneError::from(ScenarioError::field(f, r));

        // Replicates and seeds.
        if df.replicates == 0 {
            return Err(field("design.replicates", "must be at least 1".into()));
        }
        for (k, p) in df.seed_paths.iter().enumerate() {
            let f = format!("design.seed_paths[{k}]");
            let mut t = base.table.clone();
            path::set_integer(&mut t, p, 1).map_err(|r| field(&f, r))?;
            Scenario::from_table_limited(t, &base.name, limits)
                .map_err(|e| probe_error(&f, &format!("a seed at `{p}`"), e))?;
        }

        // The number of runs of a design of `points` points, before
        // anything is sized by it (a grid's, once its axes are known).
        let check_runs = |points: f64| -> Result<usize, TuneError> {
            let runs = points * df.replicates as f64;
            limits
                .check(
                    Limit::Evaluations,
                    runs,
                    &format!(
                        "{} points × {} replicates",
                        num(points),
                        num(df.replicates as f64)
                    ),
                    "design.points, the axes or design.replicates",
                )
                .map_err(|r| field("design", r))?;
            Ok(runs as usize)
        };
        if let Some(p) = df.points {
            check_runs(p as f64)?;
        }

        // Parameters.
        let kind = df.kind.as_str();
        let n = file.parameters.len();
        for (k, p) in file.parameters.iter().enumerate() {
            let f = format!("parameters[{k}].path");
            path::segments(&p.path).map_err(|r| field(&f, r))?;
            if let Some(j) = file.parameters[..k].iter().position(|q| q.path == p.path) {
                return Err(field(
                    &f,
                    format!("`{}` is already varied by parameters[{j}]", p.path),
                ));
            }
            if p.path == "sim.seed" || df.seed_paths.contains(&p.path) {
                return Err(field(
                    &f,
                    format!("`{}` receives each run's seed; it cannot be varied", p.path),
                ));
            }
        }
        let points_of = |what: &str| -> Result<usize, TuneError> {
            match df.points {
                None => Err(field(
                    "design.points",
                    format!("missing: a {what} design needs the number of points"),
                )),
                Some(0) => Err(field("design.points", "must be at least 1".into())),
                Some(p) => Ok(p),
            }
        };
        let design = match kind {
            "grid" => {
                if df.points.is_some() {
                    return Err(field(
                        "design.points",
                        "a grid's points are the product of its axes; remove `points`".into(),
                    ));
                }
                if n == 0 {
                    return Err(field(
                        "parameters",
                        "empty design: a grid needs at least one [[parameters]] table".into(),
                    ));
                }
                let mut axes = Vec::new();
                for (k, p) in file.parameters.iter().enumerate() {
                    axes.push(grid_axis(k, p)?);
                }
                check_runs(axes.iter().map(|a| a.len() as f64).product())?;
                Design::Grid { axes }
            }
            "random" => {
                let points = points_of("random")?;
                let mut dists = Vec::new();
                for (k, p) in file.parameters.iter().enumerate() {
                    dists.push(distribution(k, p)?);
                }
                Design::Random {
                    points,
                    dists,
                    seed: file.seed,
                }
            }
            "lhs" | "sobol" => {
                let points = points_of(kind)?;
                if n == 0 {
                    return Err(field(
                        "parameters",
                        format!(
                            "empty design: a {kind} design needs at least one [[parameters]] table"
                        ),
                    ));
                }
                let mut ranges = Vec::new();
                for (k, p) in file.parameters.iter().enumerate() {
                    ranges.push(range(k, p, kind)?);
                }
                if kind == "lhs" {
                    if points > u32::MAX as usize {
                        return Err(field(
                            "design.points",
                            format!("at most {} points", u32::MAX),
                        ));
                    }
                    Design::lhs(points, ranges, file.seed)
                } else {
                    if points > design::SOBOL_MAX_POINTS {
                        return Err(field(
                            "design.points",
                            format!(
                                "a Sobol design has at most {} points (sobol_burley), got {points}",
                                design::SOBOL_MAX_POINTS
                            ),
                        ));
                    }
                    if n > design::SOBOL_MAX_DIMENSIONS {
                        return Err(field(
                            "parameters",
                            format!(
                                "a Sobol design has at most {} parameters, got {n}",
                                design::SOBOL_MAX_DIMENSIONS
                            ),
                        ));
                    }
                    Design::Sobol {
                        points,
                        ranges,
                        seed: file.seed as u32,
                    }
                }
            }
            other => {
                return Err(field(
                    "design.kind",
                    format!(
                        "unknown design `{}`: expected grid, random, lhs or sobol",
                        crate::limits::excerpt(other, 40)
                    ),
                ));
            }
        };

        let runs = check_runs(design.points() as f64)?;

        // Every parameter at its extremes: accepted by the scenario, within
        // the step budgets; the costliest run's agent-steps × runs within
        // the study's.
        let mut unbounded = *limits;
        unbounded.set(Limit::Steps, u64::MAX);
        unbounded.set(Limit::AgentSteps, u64::MAX);
        let work_of = |sc: &Scenario| sc.agents.len() as f64 * (sc.sim.t_final / sc.sim.dt).ceil();
        let mut costliest = (work_of(&base.scenario), "the base scenario".to_string());
        for (k, p) in file.parameters.iter().enumerate() {
            for (end, v) in extremes(&design, k) {
                let f = format!("parameters[{k}].{end}");
                let mut t = base.table.clone();
                path::set_value(&mut t, &p.path, v)
                    .map_err(|r| field(&format!("parameters[{k}].path"), r))?;
                let what = format!("`{}` = {}", p.path, num(v));
                let sc = Scenario::from_table_limited(t, &base.name, &unbounded)
                    .map_err(|e| probe_error(&f, &what, e))?;
                let steps = (sc.sim.t_final / sc.sim.dt).ceil();
                limits
                    .check(Limit::Steps, steps, &what, &f)
                    .and_then(|()| limits.check(Limit::AgentSteps, work_of(&sc), &what, &f))
                    .map_err(|r| field(&f, r))?;
                if work_of(&sc) > costliest.0 {
                    costliest = (work_of(&sc), format!("`{}` at {f}", p.path));
                }
            }
        }
        limits
            .check(
                Limit::TuneAgentSteps,
                runs as f64 * costliest.0,
                &format!(
                    "{} runs × {} agent-steps ({})",
                    num(runs as f64),
                    num(costliest.0),
                    costliest.1
                ),
                "the number of runs or the parameter values that lengthen a run",
            )
            .map_err(|r| field("design", r))?;

        // Metrics and success.
        if file.metrics.is_empty() {
            return Err(field(
                "metrics",
                "name at least one metric, e.g. metrics = [\"consensus.x.time\"]".into(),
            ));
        }
        let skeleton = crate::tune::metrics_skeleton(&base.scenario)
            .map_err(|r| field("scenario", format!("cannot be simulated: {r}")))?;
        let mut metric_keys = Vec::new();
        for (k, m) in file.metrics.iter().enumerate() {
            let at = || format!("metrics[{k}]");
            metric_keys.push(match PredictedKey::resolve(m) {
                Some(key) => {
                    let key = key.map_err(|r| field(&at(), r))?;
                    // The base must have a prediction (a run's may still
                    // fail: its value is then null).
                    predicted::predict(&base.scenario)
                        .map_err(|r| field(&at(), format!("`{m}` cannot be predicted: {r}")))?;
                    Collected::Predicted(key)
                }
                None => {
                    Collected::Run(MetricKey::resolve(m, &skeleton).map_err(|r| field(&at(), r))?)
                }
            });
        }
        let mut success_channels = Vec::new();
        for (k, c) in file.success.consensus.iter().enumerate() {
            let ch = Channel::from_name(c).ok_or_else(|| {
                field(
                    &format!("success.consensus[{k}]"),
                    format!(
                        "unknown channel `{}`: expected x, y, altitude or psi",
                        crate::limits::excerpt(c, 40)
                    ),
                )
            })?;
            if skeleton.consensus.is_none() {
                return Err(field(
                    &format!("success.consensus[{k}]"),
                    "the scenario has no consensus metric (fewer than two team agents)".into(),
                ));
            }
            success_channels.push(ch);
        }
        if let Some(b) = file.success.max_formation_error {
            if !(b.is_finite() && b > 0.0) {
                return Err(field(
                    "success.max_formation_error",
                    format!("must be finite and positive, got {b}"),
                ));
            }
            if skeleton.formation.is_none() {
                return Err(field(
                    "success.max_formation_error",
                    "the scenario has no formation metric (no reference agent and followers)"
                        .into(),
                ));
            }
        }

        let fp = if base.text.is_empty() {
            fingerprint(src)
        } else {
            fingerprint(&format!("{src}\u{0}{}", base.text))
        };
        let parameters = file
            .parameters
            .iter()
            .enumerate()
            .map(|(k, p)| ParamInfo {
                path: p.path.clone(),
                axis: match &design {
                    Design::Grid { axes } => Some(axes[k].clone()),
                    _ => None,
                },
            })
            .collect();
        let info = StudyInfo {
            format: STUDY_INFO_FORMAT,
            name: file.name.clone().unwrap_or_else(|| name.to_string()),
            description: file.description.clone().unwrap_or_default(),
            fingerprint: fp,
            seed: file.seed,
            scenario: base.scenario.name.clone(),
            design: design.kind().to_string(),
            points: design.points(),
            replicates: df.replicates,
            runs,
            seeds: df.seeds,
            parameters,
            metrics: file.metrics.clone(),
            success: file.success.clone(),
        };
        Ok(Study {
            info,
            source: base.source,
            base: base.table,
            base_name: base.name,
            base_scenario: base.scenario,
            design,
            seed_paths: df.seed_paths.clone(),
            metric_keys,
            success_channels,
            limits: *limits,
        })
    }

    /// What outputs need of the study (`study.json`).
    pub fn info(&self) -> &StudyInfo {
        &self.info
    }

    /// Number of runs (points × replicates).
    pub fn runs(&self) -> usize {
        self.info.runs
    }

    /// The design.
    pub fn design(&self) -> &Design {
        &self.design
    }

    /// Where the base scenario came from.
    pub fn source(&self) -> &ScenarioSource {
        &self.source
    }

    /// The base scenario, validated.
    pub fn base_scenario(&self) -> &Scenario {
        &self.base_scenario
    }

    /// Identity of the study: [`fingerprint`] of the study file's and the
    /// base file's texts.
    pub fn fingerprint(&self) -> &str {
        &self.info.fingerprint
    }

    /// The seed of run `(point, replicate)`: 63 bits of the stream
    /// `rng::Stream::keyed(seed, "study.run", key)`, the key `"<point>/<replicate>"`
    /// (or `"<replicate>"` with `seeds = "per-replicate"`).
    pub fn run_seed(&self, point: usize, replicate: usize) -> u64 {
        let key = match self.info.seeds {
            SeedMode::PerRun => format!("{point}/{replicate}"),
            SeedMode::PerReplicate => replicate.to_string(),
        };
        Stream::keyed(self.info.seed, "study.run", &key).next_u64() >> 1
    }

    /// The scenario table of run `i`, with its values and seed, and the values.
    pub fn run_table(&self, i: usize) -> (toml::Table, Vec<f64>, u64) {
        let r = self.info.replicates;
        let (point, replicate) = (i / r, i % r);
        let values = self.design.values(point);
        let seed = self.run_seed(point, replicate);
        let mut t = self.base.clone();
        for (p, &v) in self.info.parameters.iter().zip(&values) {
            // Checked at load: writable; a value the scenario refuses makes
            // the run invalid.
            let _ = path::set_value(&mut t, &p.path, v);
        }
        let _ = path::set_integer(&mut t, "sim.seed", seed as i64);
        for p in &self.seed_paths {
            let _ = path::set_integer(&mut t, p, seed as i64);
        }
        (t, values, seed)
    }

    /// Runs run `i` (`i < runs()`): a pure, deterministic function of the
    /// study and `i`.
    pub fn run_point(&self, i: usize) -> Row {
        let r = self.info.replicates;
        let (table, values, seed) = self.run_table(i);
        let mut row = Row {
            run: i,
            point: i / r,
            replicate: i % r,
            seed,
            values,
            status: Status::Invalid,
            success: false,
            t_end: 0.0,
            agent: None,
            state: None,
            reason: None,
            metrics: vec![None; self.metric_keys.len()],
        };
        let sc = match Scenario::from_table_limited(table, &self.base_name, &self.limits) {
            Ok(sc) => sc,
            Err(e) => {
                row.reason = Some(format!("invalid scenario: {e}"));
                return row;
            }
        };
        // Predictions are of this run's scenario (O(N + E), no dense matrix).
        let prediction = self
            .metric_keys
            .iter()
            .any(|k| matches!(k, Collected::Predicted(_)))
            .then(|| predicted::predict(&sc).ok())
            .flatten();
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Simulation::new(sc).map(|mut s| s.run())
        }));
        let outcome = match run {
            Ok(Ok(o)) => o,
            Ok(Err(e)) => {
                row.reason = Some(format!("cannot simulate: {e}"));
                return row;
            }
            Err(_) => {
                row.reason = Some("the simulation panicked".into());
                return row;
            }
        };
        row.t_end = outcome.t_end;
        for (slot, key) in row.metrics.iter_mut().zip(&self.metric_keys) {
            *slot = match key {
                Collected::Run(k) => k.get(&outcome.metrics).ok().flatten(),
                Collected::Predicted(k) => prediction.as_ref().and_then(|p| k.get(p)),
            };
        }
        match &outcome.failure {
            Some(f) => {
                row.status = Status::Diverged;
                row.agent = Some(f.agent.clone());
                row.state = Some(f.state.clone());
                row.reason = Some(f.to_string());
            }
            None => row.status = Status::Ok,
        }
        let crit = &self.info.success;
        let m = &outcome.metrics;
        row.success = (!crit.no_divergence || row.status == Status::Ok)
            && row.status != Status::Invalid
            && self
                .success_channels
                .iter()
                .all(|&c| m.consensus_of(c).is_some_and(|c| c.time.is_some()))
            && crit.max_formation_error.is_none_or(|b| {
                m.formation
                    .as_ref()
                    .is_some_and(|f| f.max_error.is_finite() && f.max_error < b)
            });
        row
    }
}

/// The values of a grid axis.
fn grid_axis(k: usize, p: &ParamFile) -> Result<Vec<f64>, TuneError> {
    let f = |key: &str| format!("parameters[{k}].{key}");
    let err = |key: &str, r: String| TuneError::from(ScenarioError::field(f(key), r));
    for key in ["distribution", "lower", "upper", "mean", "sd", "scale"] {
        let set = match key {
            "distribution" => p.distribution.is_some(),
            "lower" => p.lower.is_some(),
            "upper" => p.upper.is_some(),
            "mean" => p.mean.is_some(),
            "sd" => p.sd.is_some(),
            _ => p.scale.is_some(),
        };
        if set {
            return Err(err(
                key,
                "not a grid key: give values, linspace or logspace".into(),
            ));
        }
    }
    let given = [
        p.values.is_some(),
        p.linspace.is_some(),
        p.logspace.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        return Err(err(
            "path",
            "a grid parameter needs exactly one of values = [...], linspace = { from, to, count }, logspace = { from, to, count }".into(),
        ));
    }
    let axis = if let Some(v) = &p.values {
        if v.is_empty() {
            return Err(err(
                "values",
                "empty design: give at least one value".into(),
            ));
        }
        v.clone()
    } else {
        let (key, s, log) = match (&p.linspace, &p.logspace) {
            (Some(s), _) => ("linspace", s, false),
            (_, Some(s)) => ("logspace", s, true),
            _ => unreachable!("one of them is given"),
        };
        if s.count == 0 {
            return Err(err(
                &format!("{key}.count"),
                "empty design: must be at least 1".into(),
            ));
        }
        if !(s.from.is_finite() && s.to.is_finite()) {
            return Err(err(key, "from and to must be finite".into()));
        }
        if log && !(s.from > 0.0 && s.to > 0.0) {
            return Err(err(
                key,
                format!("needs from > 0 and to > 0, got {} and {}", s.from, s.to),
            ));
        }
        if s.count > Limit::Evaluations.default_value() as usize {
            return Err(err(
                &format!("{key}.count"),
                format!(
                    "{} values in one axis is over {}",
                    num(s.count as f64),
                    num(Limit::Evaluations.default_value() as f64)
                ),
            ));
        }
        if log {
            design::logspace(s.from, s.to, s.count)
        } else {
            design::linspace(s.from, s.to, s.count)
        }
    };
    if let Some(j) = axis.iter().position(|v| !v.is_finite()) {
        return Err(err("values", format!("value {j} is not finite")));
    }
    Ok(axis)
}

fn finite(k: usize, key: &str, v: Option<f64>, what: &str) -> Result<f64, TuneError> {
    let f = format!("parameters[{k}].{key}");
    match v {
        None => Err(ScenarioError::field(f, format!("missing: {what}")).into()),
        Some(v) if !v.is_finite() => {
            Err(ScenarioError::field(f, format!("must be finite, got {v}")).into())
        }
        Some(v) => Ok(v),
    }
}

fn bounds(k: usize, p: &ParamFile, what: &str) -> Result<(f64, f64), TuneError> {
    let lower = finite(k, "lower", p.lower, what)?;
    let upper = finite(k, "upper", p.upper, what)?;
    if upper <= lower {
        return Err(ScenarioError::field(
            format!("parameters[{k}].upper"),
            format!("inverted bounds: must be greater than lower = {lower}, got {upper}"),
        )
        .into());
    }
    Ok((lower, upper))
}

fn no_grid_keys(k: usize, p: &ParamFile, kind: &str) -> Result<(), TuneError> {
    for (key, set) in [
        ("values", p.values.is_some()),
        ("linspace", p.linspace.is_some()),
        ("logspace", p.logspace.is_some()),
    ] {
        if set {
            return Err(ScenarioError::field(
                format!("parameters[{k}].{key}"),
                format!("a grid key in a {kind} design (use kind = \"grid\", or lower/upper)"),
            )
            .into());
        }
    }
    Ok(())
}

/// A random design's distribution.
fn distribution(k: usize, p: &ParamFile) -> Result<Distribution, TuneError> {
    no_grid_keys(k, p, "random")?;
    if p.scale.is_some() {
        return Err(ScenarioError::field(
            format!("parameters[{k}].scale"),
            "not a random-design key: choose distribution = \"log-uniform\" instead",
        )
        .into());
    }
    let kind = p.distribution.as_deref().unwrap_or("uniform");
    let unused = |keys: &[(&str, bool)]| -> Result<(), TuneError> {
        for (key, set) in keys {
            if *set {
                return Err(ScenarioError::field(
                    format!("parameters[{k}].{key}"),
                    format!("not a key of distribution `{kind}`"),
                )
                .into());
            }
        }
        Ok(())
    };
    match kind {
        "uniform" | "log-uniform" => {
            unused(&[("mean", p.mean.is_some()), ("sd", p.sd.is_some())])?;
            let (lower, upper) = bounds(k, p, "a uniform distribution needs lower and upper")?;
            if kind == "uniform" {
                Ok(Distribution::Uniform { lower, upper })
            } else {
                if lower <= 0.0 {
                    return Err(ScenarioError::field(
                        format!("parameters[{k}].lower"),
                        format!("a log-uniform distribution needs lower > 0, got {lower}"),
                    )
                    .into());
                }
                Ok(Distribution::LogUniform { lower, upper })
            }
        }
        "normal" => {
            unused(&[("lower", p.lower.is_some()), ("upper", p.upper.is_some())])?;
            let mean = finite(k, "mean", p.mean, "a normal distribution needs mean and sd")?;
            let sd = finite(k, "sd", p.sd, "a normal distribution needs mean and sd")?;
            if sd <= 0.0 {
                return Err(ScenarioError::field(
                    format!("parameters[{k}].sd"),
                    format!("must be positive, got {sd}"),
                )
                .into());
            }
            Ok(Distribution::Normal { mean, sd })
        }
        other => Err(ScenarioError::field(
            format!("parameters[{k}].distribution"),
            format!(
                "unknown distribution `{}`: expected uniform, normal or log-uniform",
                crate::limits::excerpt(other, 40)
            ),
        )
        .into()),
    }
}

/// A Latin hypercube's or Sobol design's range.
fn range(k: usize, p: &ParamFile, kind: &str) -> Result<Parameter, TuneError> {
    no_grid_keys(k, p, kind)?;
    for (key, set) in [
        ("distribution", p.distribution.is_some()),
        ("mean", p.mean.is_some()),
        ("sd", p.sd.is_some()),
    ] {
        if set {
            return Err(ScenarioError::field(
                format!("parameters[{k}].{key}"),
                format!("not a key of a {kind} design (lower, upper, scale)"),
            )
            .into());
        }
    }
    let (lower, upper) = bounds(k, p, "the design needs lower and upper")?;
    let scale = p.scale.unwrap_or_default();
    if scale == Scale::Log && lower <= 0.0 {
        return Err(ScenarioError::field(
            format!("parameters[{k}].lower"),
            format!("scale = \"log\" needs lower > 0, got {lower}"),
        )
        .into());
    }
    Ok(Parameter {
        path: p.path.clone(),
        lower,
        upper,
        scale,
        initial: None,
    })
}

/// The extreme values parameter `k` takes (or, for a normal, its mean and
/// ±4 sd), with the key naming them in messages.
fn extremes(d: &Design, k: usize) -> Vec<(&'static str, f64)> {
    match d {
        Design::Grid { axes } => {
            let a = &axes[k];
            let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            vec![("values", lo), ("values", hi)]
        }
        Design::Random { dists, .. } => match dists[k] {
            Distribution::Uniform { lower, upper } | Distribution::LogUniform { lower, upper } => {
                vec![("lower", lower), ("upper", upper)]
            }
            Distribution::Normal { mean, .. } => vec![("mean", mean)],
        },
        Design::Lhs { ranges, .. } | Design::Sobol { ranges, .. } => {
            vec![("lower", ranges[k].lower), ("upper", ranges[k].upper)]
        }
    }
}

/// Divergences of a set of runs by agent, by state and by both (`agent.state`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Divergences {
    /// Runs that diverged.
    pub runs: usize,
    /// By the agent that diverged.
    pub by_agent: BTreeMap<String, usize>,
    /// By the state that diverged.
    pub by_state: BTreeMap<String, usize>,
    /// By `agent.state`.
    pub by_agent_state: BTreeMap<String, usize>,
}

/// One metric's statistics, named.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NamedStats {
    /// The metric's path.
    pub metric: String,
    /// Its statistics.
    #[serde(flatten)]
    pub stats: MetricStats,
}

/// The runs of one design point (grids).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// Point index.
    pub point: usize,
    /// Its parameter values.
    pub values: Vec<f64>,
    /// Runs.
    pub runs: usize,
    /// Runs that met the success criterion.
    pub successes: usize,
    /// Runs that diverged.
    pub diverged: usize,
    /// Runs that were invalid.
    pub invalid: usize,
    /// Per metric, over the point's replicates.
    pub metrics: Vec<NamedStats>,
}

/// The summary of a set of rows (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Runs summarised.
    pub runs: usize,
    /// Reached `t_final`.
    pub ok: usize,
    /// Diverged.
    pub diverged: usize,
    /// Refused or not simulable.
    pub invalid: usize,
    /// Met the success criterion.
    pub successes: usize,
    /// successes / runs (null without runs).
    pub success_rate: Option<f64>,
    /// Divergences by agent and state.
    pub divergences: Divergences,
    /// Per metric, over every run.
    pub metrics: Vec<NamedStats>,
    /// Per design point (grids only; empty otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<PointSummary>,
}

fn stats_of(info: &StudyInfo, rows: &[&Row]) -> Vec<NamedStats> {
    info.metrics
        .iter()
        .enumerate()
        .map(|(k, m)| NamedStats {
            metric: m.clone(),
            stats: MetricStats::of(rows.iter().map(|r| r.metrics.get(k).copied().flatten())),
        })
        .collect()
}

impl Summary {
    /// The summary of `rows` (in run order) of the study `info`.
    pub fn of(info: &StudyInfo, rows: &[Row]) -> Summary {
        let all: Vec<&Row> = rows.iter().collect();
        let count = |s: Status| rows.iter().filter(|r| r.status == s).count();
        let successes = rows.iter().filter(|r| r.success).count();
        let mut div = Divergences::default();
        for r in rows.iter().filter(|r| r.status == Status::Diverged) {
            div.runs += 1;
            let a = r.agent.clone().unwrap_or_default();
            let s = r.state.clone().unwrap_or_default();
            *div.by_agent.entry(a.clone()).or_default() += 1;
            *div.by_state.entry(s.clone()).or_default() += 1;
            *div.by_agent_state.entry(format!("{a}.{s}")).or_default() += 1;
        }
        let mut points = Vec::new();
        if info.design == "grid" {
            let mut by_point: BTreeMap<usize, Vec<&Row>> = BTreeMap::new();
            for r in rows {
                by_point.entry(r.point).or_default().push(r);
            }
            for (p, rs) in by_point {
                points.push(PointSummary {
                    point: p,
                    values: rs[0].values.clone(),
                    runs: rs.len(),
                    successes: rs.iter().filter(|r| r.success).count(),
                    diverged: rs.iter().filter(|r| r.status == Status::Diverged).count(),
                    invalid: rs.iter().filter(|r| r.status == Status::Invalid).count(),
                    metrics: stats_of(info, &rs),
                });
            }
        }
        Summary {
            runs: rows.len(),
            ok: count(Status::Ok),
            diverged: count(Status::Diverged),
            invalid: count(Status::Invalid),
            successes,
            success_rate: (!rows.is_empty()).then(|| successes as f64 / rows.len() as f64),
            divergences: div,
            metrics: stats_of(info, &all),
            points,
        }
    }
}

#[cfg(test)]
mod tests;
