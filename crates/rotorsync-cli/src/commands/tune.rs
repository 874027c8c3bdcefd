//! `rotorsync tune FILE`: tunes scenario parameters with an optimizer.
//!
//! Arguments and files only: the run is the library's
//! [`rotorsync::tune::Executor`] (batches evaluated in parallel on a pool of
//! `--threads` threads, results independent of it). After every generation
//! the executor hands over a checkpoint, written here atomically to
//! `DIR/checkpoint.json`; `--resume DIR` reads it back and continues to
//! exactly the result of an uninterrupted run.
//!
//! Outputs in DIR: `best.toml`, `history.csv`, `summary.json`,
//! `convergence.png` / `.svg`. See `docs/tuning.md`.

use super::{check_out_dir, limits, read_input, read_text};
use crate::error::{CliError, CliResult};
use crate::output::{self, plot};
use rotorsync::Channel;
use rotorsync::metrics::Metrics;
use rotorsync::tune::optim::{OptimizerConfig, StopReason, hex_bits as hex};
use rotorsync::tune::{
    Checkpoint, CheckpointError, Evaluation, ExecError, Executor, Observer, ObserverError, Plan,
    Report, RunState, Stop, TuneError, TuningProblem,
};
use serde_json::{Value, json};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Test hook: stop (as if killed) right after the checkpoint of this
/// generation, without writing the final outputs.
pub const STOP_AFTER_ENV: &str = "ROTORSYNC_TUNE_STOP_AFTER";
/// Name of the checkpoint file in the output folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";

pub use crate::cli::TuneArgs;

/// Settings of [`run_tuning`]; `Default` is a quiet run of the file's own
/// settings on all cores without a checkpoint.
#[derive(Clone, Debug, Default)]
pub struct TuneOptions {
    /// Seed (default: the file's `seed`).
    pub seed: Option<u64>,
    /// Optimizer `ga`, `cmaes` or `de` (default: the file's `[optimizer]`).
    pub optimizer: Option<String>,
    /// Population size override.
    pub population: Option<usize>,
    /// Generation count override.
    pub generations: Option<usize>,
    /// Worker threads (default: all cores); results do not depend on it.
    pub threads: Option<usize>,
    /// Folder of the checkpoint, written after every generation (none if `None`).
    pub checkpoint_dir: Option<PathBuf>,
    /// Continue from the checkpoint in `checkpoint_dir`.
    pub resume: bool,
    /// Show progress on stderr (a bar on a terminal, else one line per generation).
    pub progress: bool,
}

/// One line of `history.csv` (the library's).
pub use rotorsync::tune::GenerationRow;

/// A finished (or interrupted) tuning run.
#[allow(dead_code)] // some fields are for `reproduce`
pub struct TuningRun {
    /// The tuning file.
    pub file: PathBuf,
    /// The problem.
    pub problem: TuningProblem,
    /// Seed used.
    pub seed: u64,
    /// Optimizer configuration used.
    pub config: OptimizerConfig,
    /// Per-generation history.
    pub history: Vec<GenerationRow>,
    /// Best unit point.
    pub best_x: Vec<f64>,
    /// Best objective as seen by the optimizer (bit-exact).
    pub best_objective: f64,
    /// The best point re-evaluated (values, metrics).
    pub best: Evaluation,
    /// The base scenario evaluated with its own values.
    pub base: Evaluation,
    /// Evaluations.
    pub evaluations: usize,
    /// Wall time of the optimisation [s], summed over resumed sessions.
    pub wall_time_s: f64,
    /// Evaluations per second of wall time (this session's).
    pub evaluations_per_s: f64,
    /// Threads used.
    pub threads: usize,
    /// Why the optimizer stopped (`None` if interrupted).
    pub stop_reason: Option<StopReason>,
    /// Stopped by the [`STOP_AFTER_ENV`] hook.
    pub interrupted: bool,
}

/// `rotorsync tune`.
pub fn tune(args: TuneArgs) -> CliResult {
    let dir = args.resume.clone().unwrap_or_else(|| args.out.clone());
    let opts = TuneOptions {
        seed: args.seed,
        optimizer: args.optimizer.clone(),
        population: args.population,
        generations: args.generations,
        threads: args.threads,
        checkpoint_dir: Some(dir.clone()),
        resume: args.resume.is_some(),
        progress: !args.quiet,
    };
    let run = run_tuning(&args.file, &opts)?;
    if run.interrupted {
        eprintln!(
            "stopped after generation {} ({STOP_AFTER_ENV}); continue with --resume {}",
            run.history.last().map_or(0, |r| r.generation),
            dir.display()
        );
        return Ok(());
    }
    write_outputs(&dir, &run)?;
    print_result(&run, &dir);
    Ok(())
}

fn input_error(file: &Path, e: TuneError) -> CliError {
    let base_dir = base_dir(file);
    CliError::Input(match e {
        TuneError::Tuning(e) => format!("{}: {e}", file.display()),
        TuneError::Load { path, reason } => format!(
            "{}: field `scenario`: cannot read {}: {reason}",
            file.display(),
            base_dir.join(path).display()
        ),
        TuneError::Base { path, error } => {
            format!("{}: {error}", base_dir.join(path).display())
        }
    })
}

fn base_dir(file: &Path) -> PathBuf {
    match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Loads a tuning file; errors name the file (or the base scenario file).
pub fn load_problem(file: &Path) -> CliResult<TuningProblem> {
    let text = read_text(file)?;
    let stem = file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("tuning");
    let dir = base_dir(file);
    TuningProblem::from_toml_str_limited(&text, stem, |p| read_input(&dir.join(p)), limits())
        .map_err(|e| input_error(file, e))
}

/// Reads the checkpoint in `dir` and continues its run; errors name the
/// checkpoint (or, for another problem, the tuning file).
fn resume_run(
    dir: &Path,
    file: &Path,
    problem: &TuningProblem,
    opts: &TuneOptions,
) -> CliResult<RunState> {
    let path = dir.join(CHECKPOINT_FILE);
    let bad = |why: String| CliError::Input(format!("{}: {why}", path.display()));
    let text = std::fs::read_to_string(&path)
        .map_err(|e| bad(format!("cannot read the checkpoint to resume from: {e}")))?;
    let checkpoint = Checkpoint::from_json(&text).map_err(|e| bad(e.to_string()))?;
    let overridden =
        opts.optimizer.is_some() || opts.population.is_some() || opts.generations.is_some();
    let cfg = if overridden {
        Some(effective_config(problem, opts)?)
    } else {
        None
    };
    RunState::resume(checkpoint, problem.fingerprint(), opts.seed, cfg).map_err(|e| match e {
        CheckpointError::Problem { expected, found } => CliError::Input(format!(
            "{}: is not the tuning problem of the checkpoint in {} (fingerprint {expected} of this file and its base scenario, {found} in the checkpoint); resume with the same, unchanged files",
            file.display(),
            dir.display(),
        )),
        CheckpointError::Settings { seed, kind } => CliError::Input(format!(
            "{}: --seed/--optimizer/--population/--generations differ from the run being resumed (seed {seed}, {kind}); give the same values or none",
            dir.display(),
        )),
        other => bad(other.to_string()),
    })
}

/// Writes `checkpoint` to `DIR/checkpoint.json` atomically: to a temporary
/// file in the same folder, then renamed over the old one.
fn write_checkpoint(dir: &Path, checkpoint: &Checkpoint) -> CliResult {
    let path = dir.join(CHECKPOINT_FILE);
    let text = checkpoint
        .to_json()
        .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
    let tmp = dir.join(format!("{CHECKPOINT_FILE}.tmp"));
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(io)
}

fn effective_config(problem: &TuningProblem, opts: &TuneOptions) -> CliResult<OptimizerConfig> {
    let cfg = problem
        .optimizer
        .with_overrides(
            problem.dim(),
            opts.optimizer.as_deref(),
            opts.population,
            opts.generations,
        )
        .map_err(|e| CliError::Input(format!("--optimizer: {e}")))?;
    // The run's budget before anything is allocated for it.
    problem.check_budget(&cfg).map_err(|e| {
        CliError::Input(format!(
            "--population/--generations: {e} (optimizer {})",
            cfg.kind()
        ))
    })?;
    // Builds once to report bad overrides (population 1, …) as input errors.
    cfg.build(problem.dim(), 0, None).map_err(|e| {
        CliError::Input(format!(
            "--population/--generations: {e} (optimizer {})",
            cfg.kind()
        ))
    })?;
    Ok(cfg)
}

/// Progress display on stderr.
enum Progress {
    Off,
    Lines,
    Bar(indicatif::ProgressBar),
}

impl Progress {
    fn new(on: bool, planned: usize, done: usize, max_gen: usize) -> Self {
        if !on {
            return Progress::Off;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines;
        }
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(planned.max(done) as u64),
            indicatif::ProgressDrawTarget::stderr(),
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "gen {prefix} [{bar:24.cyan/blue}] {pos}/{len} evals  ETA {eta}  {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_position(done as u64);
        bar.set_prefix(format!("0/{max_gen}"));
        bar.reset_eta();
        Progress::Bar(bar)
    }

    fn tick(&self) {
        if let Progress::Bar(b) = self {
            b.inc(1);
        }
    }

    fn generation(&self, row: &GenerationRow, max_gen: usize, rate: f64, eta_s: f64) {
        match self {
            Progress::Off => {}
            Progress::Lines => eprintln!(
                "gen {}/{max_gen}: best {:.6} mean {:.6} worst {:.6} | {} evals, {rate:.1} evals/s, ETA {eta_s:.0} s",
                row.generation, row.best, row.mean, row.worst, row.evaluations
            ),
            Progress::Bar(b) => {
                b.set_prefix(format!("{}/{max_gen}", row.generation));
                b.set_message(format!(
                    "{rate:.1} evals/s  best {:.6}  mean {:.6}",
                    row.best, row.mean
                ));
            }
        }
    }

    fn finish(&self) {
        if let Progress::Bar(b) = self {
            b.finish_and_clear();
        }
    }
}

/// The executor's observer: progress on stderr, checkpoints into a folder.
struct CliObserver<'a> {
    show: bool,
    progress: Progress,
    checkpoint_dir: Option<&'a Path>,
}

impl Observer for CliObserver<'_> {
    fn on_start(&mut self, plan: &Plan) {
        self.progress = Progress::new(
            self.show,
            plan.planned_evaluations,
            plan.evaluations_done,
            plan.max_generations,
        );
    }

    fn on_evaluation(&self) {
        self.progress.tick();
    }

    fn on_generation(&mut self, r: &Report<'_>) {
        self.progress
            .generation(r.row, r.plan.max_generations, r.evaluations_per_s, r.eta_s);
    }

    fn on_checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), ObserverError> {
        match self.checkpoint_dir {
            Some(dir) => write_checkpoint(dir, checkpoint).map_err(|e| e.to_string().into()),
            None => Ok(()),
        }
    }
}

/// Runs a tuning file to the end without writing outputs (only the
/// checkpoint, if `opts.checkpoint_dir` is set) and returns the result;
/// used by `tune` and by `reproduce`. The run itself is the library's
/// [`Executor`].
///
/// # Errors
/// [`CliError::Input`] for a bad tuning file, overrides or checkpoint,
/// [`CliError::Other`] for IO errors.
pub fn run_tuning(file: &Path, opts: &TuneOptions) -> CliResult<TuningRun> {
    let problem = load_problem(file)?;
    let threads = match opts.threads {
        Some(0) => return Err(CliError::Input("--threads: must be at least 1".into())),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    let run = match (&opts.checkpoint_dir, opts.resume) {
        (Some(dir), true) => resume_run(dir, file, &problem, opts)?,
        (None, true) => {
            return Err(CliError::Input(
                "resume needs the folder of the checkpoint".into(),
            ));
        }
        (dir, false) => {
            // Every refusal before the folder is made: a refused command
            // leaves nothing behind.
            let cfg = effective_config(&problem, opts)?;
            if let Some(dir) = dir {
                check_out_dir(dir, "--out")?;
                std::fs::create_dir_all(dir).map_err(|e| {
                    CliError::Other(format!("{}: cannot create: {e}", dir.display()))
                })?;
            }
            let seed = opts.seed.unwrap_or(problem.seed);
            problem
                .start(&cfg, seed)
                .map_err(|e| CliError::Input(format!("{}: {e}", file.display())))?
        }
    };
    let mut run = run.with_label(file.display().to_string());
    let stop_after: Option<usize> = std::env::var(STOP_AFTER_ENV)
        .ok()
        .and_then(|s| s.trim().parse().ok());
    let mut observer = CliObserver {
        show: opts.progress,
        progress: Progress::Off,
        checkpoint_dir: opts.checkpoint_dir.as_deref(),
    };
    let outcome = Executor::new()
        .threads(threads)
        .stop_after(stop_after)
        .run(&mut run, |x| problem.objective(x), &mut observer)
        .map_err(|e| match e {
            ExecError::NoThreads => CliError::Input("--threads: must be at least 1".into()),
            other => CliError::Other(other.to_string()),
        })?;
    observer.progress.finish();
    let evaluations_per_s = outcome.evaluations as f64 / outcome.wall_time_s.max(1e-9);
    let (best_x, best_objective) = run
        .best()
        .unwrap_or_else(|| (vec![0.5; problem.dim()], f64::INFINITY));
    let best = problem.evaluate(&best_x);
    let base = problem.evaluate_base();
    Ok(TuningRun {
        file: file.to_path_buf(),
        seed: run.seed(),
        config: run.config().clone(),
        best_x,
        best_objective,
        best,
        base,
        evaluations: run.evaluations(),
        wall_time_s: run.wall_time_s(),
        evaluations_per_s,
        threads,
        stop_reason: run.stop_reason(),
        interrupted: !matches!(outcome.stop, Stop::Finished(_)),
        history: run.into_history(),
        problem,
    })
}

/// The IAE values in Table 8's layout: rows x, y, altitude, ψ; one column per pair.
pub fn table8_json(m: &Metrics) -> Value {
    let mut rows = serde_json::Map::new();
    rows.insert(
        "pairs".into(),
        json!(
            m.pairs
                .iter()
                .map(|p| format!("{}-{}", p.pair[0], p.pair[1]))
                .collect::<Vec<_>>()
        ),
    );
    let table = m.iae_table();
    for (c, name) in Channel::names().iter().enumerate() {
        rows.insert(
            (*name).into(),
            json!(table.iter().map(|r| r[c]).collect::<Vec<_>>()),
        );
    }
    Value::Object(rows)
}

fn evaluation_json(problem: &TuningProblem, e: &Evaluation) -> Value {
    let mut params = serde_json::Map::new();
    let mut params_hex = serde_json::Map::new();
    for (p, v) in problem.parameters.iter().zip(&e.values) {
        params.insert(
            p.path.clone(),
            if v.is_finite() { json!(v) } else { Value::Null },
        );
        params_hex.insert(p.path.clone(), json!(hex(*v)));
    }
    let m = e.metrics.as_ref();
    json!({
        "objective": e.objective,
        "failed": e.failed,
        "t_end": e.t_end,
        "parameters": params,
        "parameters_hex": params_hex,
        "opi": m.and_then(|m| m.opi),
        "iae": m.map(table8_json),
        "consensus_time": m.map(|m| m.consensus.iter().flat_map(|p| p.iter()).map(|(k, c)| (k.name().to_string(), json!(c.time))).collect::<serde_json::Map<_, _>>()),
        "infeasible_fraction": m.map(|m| m.demands.iter().map(|(k, d)| (k.clone(), json!(d.infeasible_fraction))).collect::<serde_json::Map<_, _>>()),
        "max_rotor_speed": m.map(|m| m.demands.iter().map(|(k, d)| (k.clone(), json!(d.max_rotor_speed))).collect::<serde_json::Map<_, _>>()),
        "metrics": m,
    })
}

/// The summary written to `summary.json`.
pub fn summary_json(run: &TuningRun) -> Value {
    let mut best = evaluation_json(&run.problem, &run.best);
    best["objective"] = json!(run.best_objective);
    best["objective_hex"] = json!(hex(run.best_objective));
    best["unit_hex"] = json!(run.best_x.iter().map(|v| hex(*v)).collect::<Vec<_>>());
    json!({
        "problem": run.problem.name,
        "description": run.problem.description,
        "tuning_file": run.file.display().to_string(),
        "fingerprint": run.problem.fingerprint(),
        "scenario": run.problem.base_scenario().name,
        "objective": run.problem.objective,
        "penalties": run.problem.penalties,
        "optimizer": run.config.kind(),
        "optimizer_config": run.config,
        "seed": run.seed,
        "stop_reason": run.stop_reason,
        "generations": run.history.len(),
        "evaluations": run.evaluations,
        "wall_time_s": run.wall_time_s,
        "evaluations_per_s": run.evaluations_per_s,
        "threads": run.threads,
        "best": best,
        "base": evaluation_json(&run.problem, &run.base),
    })
}

/// Writes `best.toml`, `history.csv`, `summary.json` and `convergence.png`/`.svg` into `dir`.
pub fn write_outputs(dir: &Path, run: &TuningRun) -> CliResult {
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", dir.display())))?;
    let io = |p: &Path, e: std::io::Error| CliError::Other(format!("{}: {e}", p.display()));

    // best.toml
    let table = run.problem.apply(&run.best_x);
    let body = toml::to_string(&table).map_err(|e| CliError::Other(e.to_string()))?;
    let mut head = format!(
        "# Tuned by `rotorsync tune {}` ({}, seed {}, {} evaluations): objective {} (base scenario: {}).\n",
        run.file.display(),
        run.config.kind(),
        run.seed,
        run.evaluations,
        run.best_objective,
        run.base.objective
    );
    for (p, v) in run.problem.parameters.iter().zip(&run.best.values) {
        head.push_str(&format!("#   {} = {v}\n", p.path));
    }
    let p = dir.join("best.toml");
    std::fs::write(&p, format!("{head}\n{body}")).map_err(|e| io(&p, e))?;

    // history.csv
    let mut csv = String::from("generation,best,mean,worst,evaluations,wall_time_s\n");
    for r in &run.history {
        csv.push_str(&format!(
            "{},{},{},{},{},{:.3}\n",
            r.generation, r.best, r.mean, r.worst, r.evaluations, r.wall_time_s
        ));
    }
    let p = dir.join("history.csv");
    std::fs::write(&p, csv).map_err(|e| io(&p, e))?;

    output::write_json(&dir.join("summary.json"), &summary_json(run))?;

    // convergence plot
    let gens: Vec<f64> = run.history.iter().map(|r| r.generation as f64).collect();
    let best: Vec<f64> = run.history.iter().map(|r| r.best).collect();
    let mean: Vec<f64> = run.history.iter().map(|r| r.mean).collect();
    let log_y = best.iter().chain(&mean).all(|v| *v > 0.0);
    let base_x = [
        gens.first().copied().unwrap_or(0.0),
        gens.last().copied().unwrap_or(1.0),
    ];
    let base_y = [run.base.objective; 2];
    let mut series = vec![
        plot::Series::new("best so far", &gens, &best),
        plot::Series::new("generation mean", &gens, &mean),
    ];
    if run.base.objective.is_finite() {
        series.push(plot::Series {
            colour: Some(2),
            ..plot::Series::new("base scenario", &base_x, &base_y).dashed()
        });
    }
    if !gens.is_empty() {
        plot::line_plot(
            &dir.join("convergence"),
            &format!(
                "Convergence: {} ({}, seed {})",
                run.problem.name,
                run.config.kind(),
                run.seed
            ),
            "generation",
            "objective",
            &series,
            log_y,
        )?;
    }
    Ok(())
}

fn print_result(run: &TuningRun, dir: &Path) {
    println!(
        "{}: {} seed {}, {} generations, {} evaluations in {:.1} s ({:.1} evaluations/s on {} thread{}){} -> {}",
        run.problem.name,
        run.config.kind(),
        run.seed,
        run.history.len(),
        run.evaluations,
        run.wall_time_s,
        run.evaluations_per_s,
        run.threads,
        if run.threads == 1 { "" } else { "s" },
        run.stop_reason
            .map_or(String::new(), |r| format!(", stopped: {r}")),
        dir.display()
    );
    println!(
        "  best objective {} (base scenario {}){}",
        run.best_objective,
        run.base.objective,
        run.best
            .failed
            .as_ref()
            .map_or(String::new(), |f| format!(" [best failed: {f}]"))
    );
    let base = run.problem.base_values();
    for ((p, v), b) in run
        .problem
        .parameters
        .iter()
        .zip(&run.best.values)
        .zip(base)
    {
        match b {
            Some(b) => println!("  {} = {v:.6} (base {b})", p.path),
            None => println!("  {} = {v:.6}", p.path),
        }
    }
}
