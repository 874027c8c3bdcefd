//! `rotorsync tune FILE`: tunes scenario parameters with an optimizer.
//!
//! Each generation's candidates are evaluated in parallel on a rayon pool of
//! `--threads` threads; `par_iter().map().collect()` keeps the order, and
//! every candidate's objective is a pure function of its point, so the run
//! does not depend on the number of threads. After every generation a
//! checkpoint (optimizer state with bit-exact floats, history, the problem's
//! fingerprint) is written atomically to `DIR/checkpoint.json`; `--resume
//! DIR` continues from it to exactly the result of an uninterrupted run.
//!
//! Outputs in DIR: `best.toml`, `history.csv`, `summary.json`,
//! `convergence.png` / `.svg`. See `docs/tuning.md`.

use super::read_text;
use crate::error::{CliError, CliResult};
use crate::output::{self, plot};
use rayon::prelude::*;
use rotorsync::Channel;
use rotorsync::metrics::Metrics;
use rotorsync::tune::optim::{self, Optimizer, OptimizerConfig, StopReason};
use rotorsync::tune::{self, Evaluation, TuneError, TuningProblem};
use serde_json::{Value, json};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Test hook: stop (as if killed) right after the checkpoint of this
/// generation, without writing the final outputs.
pub const STOP_AFTER_ENV: &str = "ROTORSYNC_TUNE_STOP_AFTER";
/// Name of the checkpoint file in the output folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";
const CHECKPOINT_FORMAT: u64 = 1;

/// Arguments.
pub struct TuneArgs {
    pub file: PathBuf,
    pub seed: Option<u64>,
    pub optimizer: Option<String>,
    pub population: Option<usize>,
    pub generations: Option<usize>,
    pub threads: Option<usize>,
    pub out: PathBuf,
    pub resume: Option<PathBuf>,
    pub quiet: bool,
}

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

/// One line of `history.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct GenerationRow {
    /// Generation number, from 1.
    pub generation: usize,
    /// Best objective so far.
    pub best: f64,
    /// Mean objective of the candidates evaluated in this generation.
    pub mean: f64,
    /// Worst objective of the candidates evaluated in this generation.
    pub worst: f64,
    /// Evaluations so far.
    pub evaluations: usize,
    /// Wall time so far [s] (summed over resumed sessions).
    pub wall_time_s: f64,
}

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
    TuningProblem::from_toml_str(&text, stem, |p| {
        std::fs::read_to_string(dir.join(p)).map_err(|e| e.to_string())
    })
    .map_err(|e| input_error(file, e))
}

fn hex(v: f64) -> String {
    format!("{:016x}", v.to_bits())
}

fn unhex(v: &Value) -> Option<f64> {
    u64::from_str_radix(v.as_str()?, 16)
        .ok()
        .map(f64::from_bits)
}

fn settings_id(cfg: &OptimizerConfig, seed: u64) -> String {
    tune::fingerprint(&format!(
        "{seed}\u{0}{}",
        serde_json::to_string(cfg).unwrap_or_default()
    ))
}

/// What a checkpoint holds besides the optimizer.
struct Resumed {
    optimizer: Box<dyn Optimizer>,
    history: Vec<GenerationRow>,
    wall_time_s: f64,
}

fn read_checkpoint(
    dir: &Path,
    file: &Path,
    problem: &TuningProblem,
    opts: &TuneOptions,
) -> CliResult<(Resumed, OptimizerConfig, u64)> {
    let path = dir.join(CHECKPOINT_FILE);
    let bad = |why: String| CliError::Input(format!("{}: {why}", path.display()));
    let text = std::fs::read_to_string(&path)
        .map_err(|e| bad(format!("cannot read the checkpoint to resume from: {e}")))?;
    let ck: Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not a tuning checkpoint: {e}")))?;
    if ck.get("format").and_then(Value::as_u64) != Some(CHECKPOINT_FORMAT) {
        return Err(bad(format!(
            "not a tuning checkpoint of format {CHECKPOINT_FORMAT}"
        )));
    }
    let fp = ck.get("fingerprint").and_then(Value::as_str).unwrap_or("");
    if fp != problem.fingerprint() {
        return Err(CliError::Input(format!(
            "{}: is not the tuning problem of the checkpoint in {} (fingerprint {} of this file and its base scenario, {fp} in the checkpoint); resume with the same, unchanged files",
            file.display(),
            dir.display(),
            problem.fingerprint()
        )));
    }
    let seed0 = ck
        .get("seed")
        .and_then(Value::as_u64)
        .ok_or_else(|| bad("field `seed` missing".into()))?;
    let cfg0: OptimizerConfig = serde_json::from_value(
        ck.get("optimizer_config")
            .cloned()
            .ok_or_else(|| bad("field `optimizer_config` missing".into()))?,
    )
    .map_err(|e| bad(format!("field `optimizer_config`: {e}")))?;
    let id0 = ck.get("settings").and_then(Value::as_str).unwrap_or("");
    let seed = seed0;
    let overridden =
        opts.optimizer.is_some() || opts.population.is_some() || opts.generations.is_some();
    let kind0 = tune::optimizer_kind(&cfg0);
    let cfg = if overridden {
        effective_config(problem, opts)?
    } else {
        cfg0
    };
    let same_seed = opts.seed.is_none_or(|s| s == seed0);
    // The stored configuration went through JSON: compare the fresh one by
    // its fingerprint, which was taken before.
    if !same_seed || (overridden && settings_id(&cfg, seed0) != id0) {
        return Err(CliError::Input(format!(
            "{}: --seed/--optimizer/--population/--generations differ from the run being resumed (seed {seed0}, {kind0}); give the same values or none",
            dir.display(),
        )));
    }
    let optimizer = optim::restore(ck.get("state").unwrap_or(&Value::Null))
        .map_err(|e| bad(format!("field `state`: {e}")))?;
    let mut history = Vec::new();
    for (k, r) in ck
        .get("history")
        .and_then(Value::as_array)
        .ok_or_else(|| bad("field `history` missing".into()))?
        .iter()
        .enumerate()
    {
        let row = (|| {
            Some(GenerationRow {
                generation: r.get("generation")?.as_u64()? as usize,
                best: unhex(r.get("best")?)?,
                mean: unhex(r.get("mean")?)?,
                worst: unhex(r.get("worst")?)?,
                evaluations: r.get("evaluations")?.as_u64()? as usize,
                wall_time_s: r.get("wall_time_s")?.as_f64()?,
            })
        })()
        .ok_or_else(|| bad(format!("field `history[{k}]` malformed")))?;
        history.push(row);
    }
    if history.len() != optimizer.generation() {
        return Err(bad(
            "history and optimizer state disagree on the generation".into(),
        ));
    }
    let wall_time_s = ck.get("wall_time_s").and_then(Value::as_f64).unwrap_or(0.0);
    Ok((
        Resumed {
            optimizer,
            history,
            wall_time_s,
        },
        cfg,
        seed,
    ))
}

/// What identifies a run in its checkpoint.
struct RunId<'a> {
    problem: &'a TuningProblem,
    file: &'a Path,
    cfg: &'a OptimizerConfig,
    seed: u64,
}

fn write_checkpoint(
    dir: &Path,
    id: &RunId,
    opt: &dyn Optimizer,
    history: &[GenerationRow],
    wall_time_s: f64,
) -> CliResult {
    let rows: Vec<Value> = history
        .iter()
        .map(|r| {
            json!({
                "generation": r.generation,
                "best": hex(r.best),
                "mean": hex(r.mean),
                "worst": hex(r.worst),
                "evaluations": r.evaluations,
                "wall_time_s": r.wall_time_s,
            })
        })
        .collect();
    let v = json!({
        "format": CHECKPOINT_FORMAT,
        "tuning_file": id.file.display().to_string(),
        "fingerprint": id.problem.fingerprint(),
        "seed": id.seed,
        "settings": settings_id(id.cfg, id.seed),
        "optimizer_config": id.cfg,
        "generation": opt.generation(),
        "evaluations": opt.evaluations(),
        "wall_time_s": wall_time_s,
        "history": rows,
        "state": opt.state(),
    });
    let text = serde_json::to_string(&v).map_err(|e| CliError::Other(e.to_string()))?;
    let path = dir.join(CHECKPOINT_FILE);
    let tmp = dir.join(format!("{CHECKPOINT_FILE}.tmp"));
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(io)
}

fn effective_config(problem: &TuningProblem, opts: &TuneOptions) -> CliResult<OptimizerConfig> {
    let cfg = tune::override_optimizer(
        &problem.optimizer,
        problem.dim(),
        opts.optimizer.as_deref(),
        opts.population,
        opts.generations,
    )
    .map_err(|e| CliError::Input(format!("--optimizer: {e}")))?;
    // Builds once to report bad overrides (population 1, …) as input errors.
    cfg.build(problem.dim(), 0, None).map_err(|e| {
        CliError::Input(format!(
            "--population/--generations: {e} (optimizer {})",
            tune::optimizer_kind(&cfg)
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

/// Runs a tuning file to the end without writing outputs (only the
/// checkpoint, if `opts.checkpoint_dir` is set) and returns the result;
/// used by `tune` and by `reproduce`.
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CliError::Other(format!("cannot start {threads} threads: {e}")))?;
    let (mut opt, cfg, seed, mut history, wall0) = match (&opts.checkpoint_dir, opts.resume) {
        (Some(dir), true) => {
            let (r, cfg, seed) = read_checkpoint(dir, file, &problem, opts)?;
            (r.optimizer, cfg, seed, r.history, r.wall_time_s)
        }
        (None, true) => {
            return Err(CliError::Input(
                "resume needs the folder of the checkpoint".into(),
            ));
        }
        (dir, false) => {
            if let Some(dir) = dir {
                std::fs::create_dir_all(dir).map_err(|e| {
                    CliError::Other(format!("{}: cannot create: {e}", dir.display()))
                })?;
            }
            let cfg = effective_config(&problem, opts)?;
            let seed = opts.seed.unwrap_or(problem.seed);
            let opt = problem
                .build_optimizer(&cfg, seed)
                .map_err(|e| CliError::Input(format!("{}: {e}", file.display())))?;
            (opt, cfg, seed, Vec::new(), 0.0)
        }
    };
    let dim = problem.dim();
    let max_gen = tune::max_generations(&cfg, dim);
    let planned = tune::planned_evaluations(&cfg, dim);
    let stop_after: Option<usize> = std::env::var(STOP_AFTER_ENV)
        .ok()
        .and_then(|s| s.trim().parse().ok());
    let evals_at_start = opt.evaluations();
    let progress = Progress::new(opts.progress, planned, evals_at_start, max_gen);
    let t0 = Instant::now();
    let mut interrupted = false;
    while opt.stop_reason().is_none() {
        let candidates = opt.ask();
        let objectives: Vec<f64> = pool.install(|| {
            candidates
                .par_iter()
                .map(|x| {
                    let f = problem.evaluate(x).objective;
                    progress.tick();
                    f
                })
                .collect()
        });
        opt.tell(&objectives)
            .map_err(|e| CliError::Other(format!("optimizer: {e}")))?;
        let n = objectives.len().max(1) as f64;
        let row = GenerationRow {
            generation: opt.generation(),
            best: opt.best().map_or(f64::INFINITY, |b| b.1),
            mean: objectives.iter().sum::<f64>() / n,
            worst: objectives.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            evaluations: opt.evaluations(),
            wall_time_s: wall0 + t0.elapsed().as_secs_f64(),
        };
        let elapsed = t0.elapsed().as_secs_f64().max(1e-9);
        let rate = (opt.evaluations() - evals_at_start) as f64 / elapsed;
        let eta = planned.saturating_sub(opt.evaluations()) as f64 / rate.max(1e-9);
        progress.generation(&row, max_gen, rate, eta);
        history.push(row);
        if let Some(dir) = &opts.checkpoint_dir {
            let id = RunId {
                problem: &problem,
                file,
                cfg: &cfg,
                seed,
            };
            write_checkpoint(
                dir,
                &id,
                opt.as_ref(),
                &history,
                wall0 + t0.elapsed().as_secs_f64(),
            )?;
        }
        if stop_after == Some(opt.generation()) && opt.stop_reason().is_none() {
            interrupted = true;
            break;
        }
    }
    progress.finish();
    let session = t0.elapsed().as_secs_f64();
    let evaluations_per_s = (opt.evaluations() - evals_at_start) as f64 / session.max(1e-9);
    let (best_x, best_objective) = opt
        .best()
        .unwrap_or_else(|| (vec![0.5; dim], f64::INFINITY));
    let best = problem.evaluate(&best_x);
    let base = problem.evaluate_base();
    Ok(TuningRun {
        file: file.to_path_buf(),
        seed,
        config: cfg,
        history,
        best_x,
        best_objective,
        best,
        base,
        evaluations: opt.evaluations(),
        wall_time_s: wall0 + session,
        evaluations_per_s,
        threads,
        stop_reason: opt.stop_reason(),
        interrupted,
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
        "optimizer": tune::optimizer_kind(&run.config),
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
        tune::optimizer_kind(&run.config),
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
                tune::optimizer_kind(&run.config),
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
        tune::optimizer_kind(&run.config),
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
