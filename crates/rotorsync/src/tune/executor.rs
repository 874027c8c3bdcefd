//! The parallel executor: runs an [`Optimizer`] against an objective, one
//! generation (batch) at a time, with checkpoints, resume, stop conditions
//! and progress reports.
//!
//! ```text
//! loop: ask → evaluate the batch in parallel (rayon, order kept) → tell
//!       → history row → Observer::on_generation → Observer::on_checkpoint
//!       until the optimizer's stop reason, a generation limit or a stop flag
//! ```
//!
//! * **Determinism.** The candidates of a batch are evaluated independently
//!   and collected in their order (`par_iter().map().collect()`); the
//!   optimizers draw their randomness from the seed and the generation number
//!   only. With a pure objective the history and the best point are therefore
//!   bit-identical whatever the number of threads.
//! * **Checkpoints.** After every batch the observer receives a
//!   [`Checkpoint`]: the optimizer's complete state (floats as bit patterns),
//!   the history so far (floats as bit patterns), the seed, the optimizer
//!   configuration and the identity of the problem. [`Checkpoint::to_json`]
//!   and [`Checkpoint::from_json`] turn it into text and back;
//!   [`RunState::resume`] continues it to exactly the result of an
//!   uninterrupted run. Storing the text (atomically) is the caller's job:
//!   the library does no IO.
//! * **Stopping.** The run ends when the optimizer reports a
//!   [`StopReason`], after the generation given to
//!   [`Executor::stop_after`] (as if killed right after its checkpoint), or
//!   when the flag given to [`Executor::stop_flag`] is set (checked before
//!   each batch).

use super::optim::{self, OptimError, Optimizer, OptimizerConfig, StopReason};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Version of the checkpoint layout; [`Checkpoint::from_json`] reads only
/// this one. Format 1 is the layout `rotorsync tune` has written since its
/// first release.
pub const CHECKPOINT_FORMAT: u64 = 1;

/// One generation of a run (a line of `history.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenerationRow {
    /// Generation number, from 1.
    pub generation: usize,
    /// Best objective so far (serialised as its bit pattern).
    #[serde(with = "super::optim::exact")]
    pub best: f64,
    /// Mean objective of the candidates evaluated in this generation.
    #[serde(with = "super::optim::exact")]
    pub mean: f64,
    /// Worst objective of the candidates evaluated in this generation.
    #[serde(with = "super::optim::exact")]
    pub worst: f64,
    /// Evaluations so far.
    pub evaluations: usize,
    /// Wall time so far (s) (summed over resumed sessions).
    pub wall_time_s: f64,
}

/// A resumable snapshot of a run, taken after a batch. Serialised by
/// [`Checkpoint::to_json`] in format [`CHECKPOINT_FORMAT`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Layout version, [`CHECKPOINT_FORMAT`].
    pub format: u64,
    /// A label of the problem for people (the CLI writes the tuning file's path).
    #[serde(default)]
    pub tuning_file: String,
    /// Identity of the problem (see [`super::TuningProblem::fingerprint`]).
    pub fingerprint: String,
    /// Seed of the run.
    pub seed: u64,
    /// [`settings_id`] of the configuration and seed.
    pub settings: String,
    /// The optimizer configuration (for reports; the optimizer's own exact
    /// copy is in `state`).
    pub optimizer_config: OptimizerConfig,
    /// Completed generations.
    pub generation: usize,
    /// Evaluations so far.
    pub evaluations: usize,
    /// Wall time so far (s).
    #[serde(default)]
    pub wall_time_s: f64,
    /// One row per completed generation.
    pub history: Vec<GenerationRow>,
    /// [`Optimizer::state`].
    pub state: serde_json::Value,
}

/// A checkpoint that cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// Not JSON, or not a checkpoint's fields.
    #[error("not a tuning checkpoint: {0}")]
    Malformed(String),
    /// A checkpoint of another layout version.
    #[error(
        "checkpoint format {found} is not supported: this version of rotorsync reads format {CHECKPOINT_FORMAT}"
    )]
    Format {
        /// The checkpoint's `format`.
        found: u64,
    },
    /// The checkpoint belongs to another problem.
    #[error(
        "not the tuning problem of the checkpoint (fingerprint {expected} of the problem, {found} in the checkpoint)"
    )]
    Problem {
        /// Fingerprint of the problem given.
        expected: String,
        /// Fingerprint in the checkpoint.
        found: String,
    },
    /// The seed or optimizer configuration given differs from the run's.
    #[error("seed or optimizer settings differ from the run being resumed (seed {seed}, {kind})")]
    Settings {
        /// Seed of the checkpointed run.
        seed: u64,
        /// Optimizer of the checkpointed run.
        kind: &'static str,
    },
    /// The optimizer state does not restore.
    #[error("field `state`: {0}")]
    State(OptimError),
    /// The history does not match the optimizer state.
    #[error(
        "history and optimizer state disagree on the generation ({rows} rows, generation {generation})"
    )]
    History {
        /// History rows.
        rows: usize,
        /// The optimizer's completed generations.
        generation: usize,
    },
}

impl Checkpoint {
    /// Parses a checkpoint's JSON text. The format is checked first, so a
    /// checkpoint of another version gets [`CheckpointError::Format`].
    ///
    /// # Errors
    /// [`CheckpointError::Malformed`] or [`CheckpointError::Format`].
    pub fn from_json(text: &str) -> Result<Self, CheckpointError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| CheckpointError::Malformed(e.to_string()))?;
        match value.get("format") {
            None => {
                return Err(CheckpointError::Malformed("missing field `format`".into()));
            }
            Some(f) => match f.as_u64() {
                Some(CHECKPOINT_FORMAT) => {}
                Some(found) => return Err(CheckpointError::Format { found }),
                None => {
                    return Err(CheckpointError::Malformed(format!(
                        "field `format` is {f}, not a version number"
                    )));
                }
            },
        }
        serde_json::from_value(value).map_err(|e| CheckpointError::Malformed(e.to_string()))
    }

    /// The checkpoint as JSON text (one line).
    ///
    /// # Errors
    /// [`CheckpointError::Malformed`] if it cannot be serialised (not
    /// expected: every field has a JSON form).
    pub fn to_json(&self) -> Result<String, CheckpointError> {
        serde_json::to_string(self).map_err(|e| CheckpointError::Malformed(e.to_string()))
    }
}

/// Identity of a run's settings, stored in checkpoints: the FNV-1a
/// [`fingerprint`](super::fingerprint) of the seed and the configuration's
/// JSON.
pub fn settings_id(config: &OptimizerConfig, seed: u64) -> String {
    super::fingerprint(&format!(
        "{seed}\u{0}{}",
        serde_json::to_string(config).unwrap_or_default()
    ))
}

/// A run between batches: the optimizer, its configuration and seed, the
/// problem's identity, the history and the wall time so far.
pub struct RunState {
    optimizer: Box<dyn Optimizer>,
    config: OptimizerConfig,
    seed: u64,
    fingerprint: String,
    label: String,
    history: Vec<GenerationRow>,
    wall_time_s: f64,
}

impl RunState {
    /// A fresh run of `optimizer`, built from `config` with `seed` (e.g. by
    /// [`super::TuningProblem::build_optimizer`]), on the problem identified
    /// by `fingerprint`.
    pub fn new(
        optimizer: Box<dyn Optimizer>,
        config: OptimizerConfig,
        seed: u64,
        fingerprint: impl Into<String>,
    ) -> Self {
        Self {
            optimizer,
            config,
            seed,
            fingerprint: fingerprint.into(),
            label: String::new(),
            history: Vec::new(),
            wall_time_s: 0.0,
        }
    }

    /// Sets the label stored in checkpoints as `tuning_file`.
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// Continues the run of `checkpoint` on the problem identified by
    /// `fingerprint`. `seed` and `config`, when given, must be the run's
    /// (compared by value, and the configuration by [`settings_id`]); the
    /// run then reports `config` as its configuration.
    ///
    /// # Errors
    /// [`CheckpointError::Problem`] for another problem,
    /// [`CheckpointError::Settings`] for other settings,
    /// [`CheckpointError::State`] / [`CheckpointError::History`] for an
    /// inconsistent checkpoint.
    pub fn resume(
        checkpoint: Checkpoint,
        fingerprint: &str,
        seed: Option<u64>,
        config: Option<OptimizerConfig>,
    ) -> Result<Self, CheckpointError> {
        if checkpoint.fingerprint != fingerprint {
            return Err(CheckpointError::Problem {
                expected: fingerprint.to_string(),
                found: checkpoint.fingerprint,
            });
        }
        let same_seed = seed.is_none_or(|s| s == checkpoint.seed);
        // The stored configuration went through JSON: compare a given one by
        // the identity taken before.
        let same_config = config
            .as_ref()
            .is_none_or(|c| settings_id(c, checkpoint.seed) == checkpoint.settings);
        if !same_seed || !same_config {
            return Err(CheckpointError::Settings {
                seed: checkpoint.seed,
                kind: checkpoint.optimizer_config.kind(),
            });
        }
        let optimizer = optim::restore(&checkpoint.state).map_err(CheckpointError::State)?;
        if checkpoint.history.len() != optimizer.generation() {
            return Err(CheckpointError::History {
                rows: checkpoint.history.len(),
                generation: optimizer.generation(),
            });
        }
        Ok(Self {
            optimizer,
            config: config.unwrap_or(checkpoint.optimizer_config),
            seed: checkpoint.seed,
            fingerprint: checkpoint.fingerprint,
            label: checkpoint.tuning_file,
            history: checkpoint.history,
            wall_time_s: checkpoint.wall_time_s,
        })
    }

    /// The checkpoint of the run as it is now.
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            format: CHECKPOINT_FORMAT,
            tuning_file: self.label.clone(),
            fingerprint: self.fingerprint.clone(),
            seed: self.seed,
            settings: settings_id(&self.config, self.seed),
            optimizer_config: self.config.clone(),
            generation: self.optimizer.generation(),
            evaluations: self.optimizer.evaluations(),
            wall_time_s: self.wall_time_s,
            history: self.history.clone(),
            state: self.optimizer.state(),
        }
    }

    /// The optimizer.
    pub fn optimizer(&self) -> &dyn Optimizer {
        self.optimizer.as_ref()
    }

    /// The optimizer configuration.
    pub fn config(&self) -> &OptimizerConfig {
        &self.config
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The problem's identity.
    pub fn fingerprint(&self) -> &str {
        &self.fingerprint
    }

    /// One row per completed generation.
    pub fn history(&self) -> &[GenerationRow] {
        &self.history
    }

    /// Wall time so far (s), summed over resumed sessions.
    pub fn wall_time_s(&self) -> f64 {
        self.wall_time_s
    }

    /// Completed generations.
    pub fn generation(&self) -> usize {
        self.optimizer.generation()
    }

    /// Evaluations so far.
    pub fn evaluations(&self) -> usize {
        self.optimizer.evaluations()
    }

    /// Best point and objective so far (`None` before any finite objective).
    pub fn best(&self) -> Option<(Vec<f64>, f64)> {
        self.optimizer.best()
    }

    /// The optimizer's stop reason, once it has one.
    pub fn stop_reason(&self) -> Option<StopReason> {
        self.optimizer.stop_reason()
    }

    /// Dissolves the run into its history (e.g. for reports).
    pub fn into_history(self) -> Vec<GenerationRow> {
        self.history
    }
}

/// What a run is set to do, reported once before its first batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Plan {
    /// Upper bound on the evaluations of the whole run.
    pub planned_evaluations: usize,
    /// Maximum number of generations of the whole run.
    pub max_generations: usize,
    /// Evaluations already done (by the sessions before a resume).
    pub evaluations_done: usize,
    /// Generations already done.
    pub generations_done: usize,
}

/// Progress after a batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report<'a> {
    /// The row just appended to the history.
    pub row: &'a GenerationRow,
    /// The plan of [`Observer::on_start`].
    pub plan: Plan,
    /// Evaluations per second of this session.
    pub evaluations_per_s: f64,
    /// Estimated time to the planned evaluations (s).
    pub eta_s: f64,
}

/// What an observer's checkpoint hook may fail with; the run stops with
/// [`ExecError::Observer`].
pub type ObserverError = Box<dyn std::error::Error + Send + Sync>;

/// Receives the progress of a run (after argmin's `Observe`). Every method
/// has a default that does nothing.
pub trait Observer {
    /// Once, before the first batch of this session.
    fn on_start(&mut self, _plan: &Plan) {}
    /// After each candidate's evaluation, from the worker thread that did it
    /// (in any order): e.g. a progress bar's tick.
    fn on_evaluation(&self) {}
    /// After each batch, once the optimizer was told and the row appended.
    fn on_generation(&mut self, _report: &Report<'_>) {}
    /// After each batch, after [`on_generation`](Observer::on_generation):
    /// the checkpoint to store. An error stops the run.
    ///
    /// # Errors
    /// Whatever storing it failed with.
    fn on_checkpoint(&mut self, _checkpoint: &Checkpoint) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// An observer that ignores everything.
impl Observer for () {}

/// Why [`Executor::run`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The optimizer finished.
    Finished(StopReason),
    /// The generation limit of [`Executor::stop_after`] was reached (after
    /// its checkpoint, before the optimizer finished).
    AfterGeneration(usize),
    /// The stop flag was set.
    Requested,
}

/// The result of one session of [`Executor::run`]; the run itself is in the
/// [`RunState`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Why the session ended.
    pub stop: Stop,
    /// Evaluations of this session.
    pub evaluations: usize,
    /// Wall time of this session (s).
    pub wall_time_s: f64,
    /// Threads of the pool (the global pool's when none was asked for).
    pub threads: usize,
}

/// Errors of [`Executor::run`].
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// [`Executor::threads`] was given 0.
    #[error("the executor needs at least one thread")]
    NoThreads,
    /// The thread pool could not be started.
    #[error("cannot start {threads} threads: {source}")]
    ThreadPool {
        /// Threads asked for.
        threads: usize,
        /// Why not.
        source: rayon::ThreadPoolBuildError,
    },
    /// The optimizer refused the batch's results.
    #[error("optimizer: {0}")]
    Optimizer(#[from] OptimError),
    /// [`Observer::on_checkpoint`] failed.
    #[error("{0}")]
    Observer(ObserverError),
}

/// The pool of `threads` workers (`None`: the global rayon pool, no pool
/// built) and the number of threads it runs on; 0 threads is refused.
pub(crate) fn thread_pool(
    threads: Option<usize>,
) -> Result<(Option<rayon::ThreadPool>, usize), ExecError> {
    let pool = match threads {
        Some(0) => return Err(ExecError::NoThreads),
        Some(threads) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|source| ExecError::ThreadPool { threads, source })?,
        ),
        None => None,
    };
    let n = pool.as_ref().map_or_else(
        rayon::current_num_threads,
        rayon::ThreadPool::current_num_threads,
    );
    Ok((pool, n))
}

/// Evaluates `candidates` in parallel on `pool` (the global rayon pool if
/// `None`), calling `on_each` after each evaluation; the results are in the
/// candidates' order, whatever the number of threads.
pub fn evaluate_batch<F, T>(
    pool: Option<&rayon::ThreadPool>,
    candidates: &[Vec<f64>],
    objective: F,
    on_each: T,
) -> Vec<f64>
where
    F: Fn(&[f64]) -> f64 + Sync,
    T: Fn() + Sync,
{
    let work = || {
        candidates
            .par_iter()
            .map(|x| {
                let f = objective(x);
                on_each();
                f
            })
            .collect()
    };
    match pool {
        Some(p) => p.install(work),
        None => work(),
    }
}

/// Runs the ask → evaluate → tell loop; see the module documentation.
#[derive(Clone, Debug, Default)]
pub struct Executor {
    threads: Option<usize>,
    stop_after: Option<usize>,
    stop: Option<Arc<AtomicBool>>,
}

impl Executor {
    /// An executor on the global rayon pool, without limits.
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates on a pool of its own with `n` threads (started by
    /// [`Executor::run`]; `0` is refused there).
    pub fn threads(mut self, n: usize) -> Self {
        self.threads = Some(n);
        self
    }

    /// Ends the session right after generation `generation`'s checkpoint
    /// unless the optimizer finished with it (`None`: no limit).
    pub fn stop_after(mut self, generation: Option<usize>) -> Self {
        self.stop_after = generation;
        self
    }

    /// Ends the session before the next batch once `flag` is set (e.g. by a
    /// Ctrl-C handler).
    pub fn stop_flag(mut self, flag: Arc<AtomicBool>) -> Self {
        self.stop = Some(flag);
        self
    }

    /// Runs `run` on `objective` (a pure function of the unit point, called
    /// from several threads) until it stops, reporting to `observer`.
    ///
    /// # Errors
    /// [`ExecError::NoThreads`] / [`ExecError::ThreadPool`] if the pool
    /// cannot be started, [`ExecError::Observer`] if the observer's
    /// checkpoint hook fails (the run keeps every completed batch),
    /// [`ExecError::Optimizer`] if the optimizer refuses a batch (not
    /// expected).
    pub fn run<F, O>(
        &self,
        run: &mut RunState,
        objective: F,
        observer: &mut O,
    ) -> Result<Outcome, ExecError>
    where
        F: Fn(&[f64]) -> f64 + Sync,
        O: Observer + Sync + ?Sized,
    {
        let (pool, threads) = thread_pool(self.threads)?;
        let dim = run.optimizer.dim();
        let plan = Plan {
            planned_evaluations: run.config.planned_evaluations(dim),
            max_generations: run.config.max_generations(dim),
            evaluations_done: run.evaluations(),
            generations_done: run.generation(),
        };
        observer.on_start(&plan);
        let t0 = Instant::now();
        let wall0 = run.wall_time_s;
        let evals0 = run.evaluations();
        let stop = loop {
            if let Some(reason) = run.optimizer.stop_reason() {
                break Stop::Finished(reason);
            }
            if self.stop.as_ref().is_some_and(|f| f.load(Ordering::SeqCst)) {
                break Stop::Requested;
            }
            let candidates = run.optimizer.ask();
            let shared: &O = observer;
            let objectives = evaluate_batch(pool.as_ref(), &candidates, &objective, || {
                shared.on_evaluation()
            });
            run.optimizer.tell(&objectives)?;
            let n = objectives.len().max(1) as f64;
            let elapsed = t0.elapsed().as_secs_f64();
            run.wall_time_s = wall0 + elapsed;
            let row = GenerationRow {
                generation: run.optimizer.generation(),
                best: run.optimizer.best().map_or(f64::INFINITY, |b| b.1),
                mean: objectives.iter().sum::<f64>() / n,
                worst: objectives.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                evaluations: run.optimizer.evaluations(),
                wall_time_s: run.wall_time_s,
            };
            let rate = (run.evaluations() - evals0) as f64 / elapsed.max(1e-9);
            observer.on_generation(&Report {
                row: &row,
                plan,
                evaluations_per_s: rate,
                eta_s: plan.planned_evaluations.saturating_sub(run.evaluations()) as f64
                    / rate.max(1e-9),
            });
            run.history.push(row);
            observer
                .on_checkpoint(&run.checkpoint())
                .map_err(ExecError::Observer)?;
            let generation = run.generation();
            if self.stop_after == Some(generation) && run.optimizer.stop_reason().is_none() {
                break Stop::AfterGeneration(generation);
            }
        };
        let session = t0.elapsed().as_secs_f64();
        run.wall_time_s = wall0 + session;
        Ok(Outcome {
            stop,
            evaluations: run.evaluations() - evals0,
            wall_time_s: session,
            threads,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::optim::testfns::{rastrigin, sphere};
    use super::super::optim::{CmaEsConfig, DeConfig, GaConfig};
    use super::*;
    use std::sync::atomic::AtomicUsize;

    /// A small configuration of each optimizer (a few generations each).
    fn configs() -> Vec<OptimizerConfig> {
        vec![
            OptimizerConfig::Ga(GaConfig {
                population: 12,
                generations: 7,
                ..GaConfig::default()
            }),
            OptimizerConfig::Ga(GaConfig {
                population: 12,
                generations: 7,
                generations_per_dim: None,
                ..GaConfig::matlab_like()
            }),
            OptimizerConfig::CmaEs(CmaEsConfig {
                generations: 9,
                ..CmaEsConfig::default()
            }),
            OptimizerConfig::De(DeConfig {
                population: Some(10),
                generations: 6,
                ..DeConfig::default()
            }),
        ]
    }

    const DIM: usize = 4;
    const FINGERPRINT: &str = "0123456789abcdef";

    fn start(cfg: &OptimizerConfig, seed: u64) -> RunState {
        let opt = cfg.build(DIM, seed, None).unwrap();
        RunState::new(opt, cfg.clone(), seed, FINGERPRINT)
    }

    /// Records what the executor reports.
    #[derive(Default)]
    struct Recorder {
        plans: Vec<Plan>,
        evaluations: AtomicUsize,
        rows: Vec<GenerationRow>,
        checkpoints: Vec<String>,
        fail_checkpoint_at: Option<usize>,
        stop_at: Option<(usize, Arc<AtomicBool>)>,
    }

    impl Observer for Recorder {
        fn on_start(&mut self, plan: &Plan) {
            self.plans.push(*plan);
        }
        fn on_evaluation(&self) {
            self.evaluations.fetch_add(1, Ordering::SeqCst);
        }
        fn on_generation(&mut self, report: &Report<'_>) {
            self.rows.push(report.row.clone());
            if let Some((g, flag)) = &self.stop_at
                && report.row.generation == *g
            {
                flag.store(true, Ordering::SeqCst);
            }
        }
        fn on_checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), ObserverError> {
            if self.fail_checkpoint_at == Some(checkpoint.generation) {
                return Err("disk full".into());
            }
            self.checkpoints.push(checkpoint.to_json()?);
            Ok(())
        }
    }

    /// Everything of a run that must be bit-identical: the history less the
    /// wall times, the best point and objective, the counters, the stop.
    fn outcome_bits(run: &RunState) -> (Vec<[u64; 5]>, Vec<u64>, u64, usize, Option<StopReason>) {
        let rows = run
            .history()
            .iter()
            .map(|r| {
                [
                    r.generation as u64,
                    r.best.to_bits(),
                    r.mean.to_bits(),
                    r.worst.to_bits(),
                    r.evaluations as u64,
                ]
            })
            .collect();
        let (x, f) = run.best().unwrap();
        (
            rows,
            x.iter().map(|v| v.to_bits()).collect(),
            f.to_bits(),
            run.evaluations(),
            run.stop_reason(),
        )
    }

    #[test]
    fn results_do_not_depend_on_the_number_of_threads() {
        for cfg in configs() {
            let mut reference = start(&cfg, 5);
            let out = Executor::new()
                .run(&mut reference, rastrigin, &mut ())
                .unwrap();
            assert!(matches!(out.stop, Stop::Finished(_)), "{}", cfg.kind());
            for threads in [1, 2, 4] {
                let mut run = start(&cfg, 5);
                let mut rec = Recorder::default();
                let out = Executor::new()
                    .threads(threads)
                    .run(&mut run, rastrigin, &mut rec)
                    .unwrap();
                assert_eq!(out.threads, threads);
                assert_eq!(
                    outcome_bits(&run),
                    outcome_bits(&reference),
                    "{} on {threads} threads",
                    cfg.kind()
                );
                // And the final optimizer states agree bit for bit.
                assert_eq!(run.optimizer().state(), reference.optimizer().state());
                // Every evaluation and generation was reported.
                assert_eq!(rec.evaluations.load(Ordering::SeqCst), run.evaluations());
                assert_eq!(out.evaluations, run.evaluations());
                assert_eq!(rec.rows, run.history());
                assert_eq!(rec.checkpoints.len(), run.generation());
                assert_eq!(
                    rec.plans,
                    [Plan {
                        planned_evaluations: cfg.planned_evaluations(DIM),
                        max_generations: cfg.max_generations(DIM),
                        evaluations_done: 0,
                        generations_done: 0,
                    }]
                );
            }
        }
    }

    #[test]
    fn a_run_killed_after_any_generation_resumes_bit_identically() {
        for cfg in configs() {
            let mut full = start(&cfg, 9);
            Executor::new().run(&mut full, sphere, &mut ()).unwrap();
            let n = full.generation();
            assert!(n >= 3, "{}", cfg.kind());
            for k in [1, 2, n - 1] {
                let mut part = start(&cfg, 9);
                let mut rec = Recorder::default();
                let out = Executor::new()
                    .threads(2)
                    .stop_after(Some(k))
                    .run(&mut part, sphere, &mut rec)
                    .unwrap();
                assert_eq!(out.stop, Stop::AfterGeneration(k), "{}", cfg.kind());
                assert_eq!(part.generation(), k);
                // Only the text of the last checkpoint survives the "kill".
                let text = rec.checkpoints.pop().unwrap();
                drop(part);
                let ck = Checkpoint::from_json(&text).unwrap();
                assert_eq!((ck.format, ck.generation), (CHECKPOINT_FORMAT, k));
                let mut resumed = RunState::resume(ck, FINGERPRINT, Some(9), None).unwrap();
                let mut rec = Recorder::default();
                let out = Executor::new()
                    .threads(1)
                    .run(&mut resumed, sphere, &mut rec)
                    .unwrap();
                assert!(matches!(out.stop, Stop::Finished(_)));
                assert_eq!(rec.plans[0].generations_done, k);
                assert_eq!(
                    outcome_bits(&resumed),
                    outcome_bits(&full),
                    "{} resumed after {k}",
                    cfg.kind()
                );
                assert_eq!(resumed.optimizer().state(), full.optimizer().state());
                assert_eq!(
                    out.evaluations,
                    full.evaluations() - rec.plans[0].evaluations_done
                );
            }
        }
    }

    #[test]
    fn a_checkpoint_of_another_format_is_refused_naming_the_version() {
        let mut run = start(&configs()[0], 1);
        Executor::new()
            .stop_after(Some(1))
            .run(&mut run, sphere, &mut ())
            .unwrap();
        let text = run.checkpoint().to_json().unwrap();
        assert!(text.contains("\"format\":1"), "{text}");
        let other = text.replace("\"format\":1", "\"format\":2");
        let e = Checkpoint::from_json(&other).unwrap_err();
        assert_eq!(e, CheckpointError::Format { found: 2 });
        let msg = e.to_string();
        assert!(
            msg.contains("format 2") && msg.contains("format 1"),
            "{msg}"
        );
        // No format at all, or not JSON: not a checkpoint.
        let none = text.replace("\"format\":1,", "");
        assert!(matches!(
            Checkpoint::from_json(&none),
            Err(CheckpointError::Malformed(_))
        ));
        assert!(matches!(
            Checkpoint::from_json("{\"format\":\"one\"}"),
            Err(CheckpointError::Malformed(_))
        ));
        assert!(matches!(
            Checkpoint::from_json("not json"),
            Err(CheckpointError::Malformed(_))
        ));
        // A history row with a float that is not a bit pattern is malformed.
        let ck = Checkpoint::from_json(&text).unwrap();
        let bits = crate::tune::optim::hex_bits(ck.history[0].best);
        let bad = text.replacen(&bits, "0.25", 1);
        assert!(matches!(
            Checkpoint::from_json(&bad),
            Err(CheckpointError::Malformed(_))
        ));
    }

    #[test]
    fn resume_refuses_another_problem_other_settings_and_inconsistent_checkpoints() {
        let cfg = configs()[2].clone();
        let mut run = start(&cfg, 3);
        Executor::new()
            .stop_after(Some(2))
            .run(&mut run, sphere, &mut ())
            .unwrap();
        let ck = run.checkpoint();
        assert!(matches!(
            RunState::resume(ck.clone(), "ffffffffffffffff", None, None),
            Err(CheckpointError::Problem { .. })
        ));
        assert_eq!(
            RunState::resume(ck.clone(), FINGERPRINT, Some(4), None).err(),
            Some(CheckpointError::Settings {
                seed: 3,
                kind: "cmaes"
            })
        );
        let mut other = cfg.clone();
        other.set_budget(None, Some(50));
        assert!(matches!(
            RunState::resume(ck.clone(), FINGERPRINT, None, Some(other)),
            Err(CheckpointError::Settings { .. })
        ));
        // The same settings spelled out are accepted.
        assert!(RunState::resume(ck.clone(), FINGERPRINT, Some(3), Some(cfg)).is_ok());
        let mut short = ck.clone();
        short.history.pop();
        assert_eq!(
            RunState::resume(short, FINGERPRINT, None, None).err(),
            Some(CheckpointError::History {
                rows: 1,
                generation: 2
            })
        );
        let mut broken = ck;
        broken.state["dim"] = serde_json::json!(7);
        assert!(matches!(
            RunState::resume(broken, FINGERPRINT, None, None),
            Err(CheckpointError::State(_))
        ));
    }

    #[test]
    fn stop_flag_and_failing_checkpoints_end_the_run_keeping_the_batches_done() {
        let cfg = configs()[0].clone();
        // A flag set before the start: nothing is evaluated.
        let flag = Arc::new(AtomicBool::new(true));
        let mut run = start(&cfg, 1);
        let out = Executor::new()
            .stop_flag(flag.clone())
            .run(&mut run, sphere, &mut ())
            .unwrap();
        assert_eq!(
            (out.stop, out.evaluations, run.generation()),
            (Stop::Requested, 0, 0)
        );
        // Set during generation 3 (as a Ctrl-C handler would): the run ends
        // after that batch and resumes to the uninterrupted result.
        flag.store(false, Ordering::SeqCst);
        let mut rec = Recorder {
            stop_at: Some((3, flag.clone())),
            ..Recorder::default()
        };
        let out = Executor::new()
            .stop_flag(flag)
            .run(&mut run, sphere, &mut rec)
            .unwrap();
        assert_eq!((out.stop, run.generation()), (Stop::Requested, 3));
        let ck = Checkpoint::from_json(rec.checkpoints.last().unwrap()).unwrap();
        let mut resumed = RunState::resume(ck, FINGERPRINT, None, None).unwrap();
        Executor::new().run(&mut resumed, sphere, &mut ()).unwrap();
        let mut full = start(&cfg, 1);
        Executor::new().run(&mut full, sphere, &mut ()).unwrap();
        assert_eq!(outcome_bits(&resumed), outcome_bits(&full));
        // A checkpoint that cannot be stored stops the run with that error.
        let mut run = start(&cfg, 1);
        let mut rec = Recorder {
            fail_checkpoint_at: Some(2),
            ..Recorder::default()
        };
        let e = Executor::new().run(&mut run, sphere, &mut rec).unwrap_err();
        assert!(matches!(e, ExecError::Observer(_)));
        assert_eq!(e.to_string(), "disk full");
        assert_eq!(run.generation(), 2);
        assert_eq!(run.history().len(), 2);
        // No threads is refused.
        assert!(matches!(
            Executor::new().threads(0).run(&mut run, sphere, &mut ()),
            Err(ExecError::NoThreads)
        ));
    }

    #[test]
    fn batches_keep_their_order_on_any_pool() {
        let candidates: Vec<Vec<f64>> = (0..97).map(|i| vec![i as f64 / 97.0, 0.5]).collect();
        let serial: Vec<f64> = candidates.iter().map(|x| rastrigin(x)).collect();
        let count = AtomicUsize::new(0);
        let global = evaluate_batch(None, &candidates, rastrigin, || {
            count.fetch_add(1, Ordering::SeqCst);
        });
        assert_eq!(global, serial);
        assert_eq!(count.load(Ordering::SeqCst), 97);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        assert_eq!(
            evaluate_batch(Some(&pool), &candidates, rastrigin, || {}),
            serial
        );
    }
}
