//! `rotorsync run`.

use super::{check_out_dir, limits, load_scenario};
use crate::cli::TraceFormat;
use crate::error::{CliError, CliResult};
use crate::output::scene::SceneRecorder;
use crate::output::swarm_plot::{self, PlotOptions, SwarmRecorder};
use crate::output::{self, CsvTrace, parquet::ParquetTrace};
use rotorsync::sim::{TraceSelection, TraceSink};
use rotorsync::{Scenario, Simulation};
use std::io::IsTerminal;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What the run shows besides its files.
#[derive(Clone, Debug, Default)]
pub struct ViewArgs {
    /// No progress bar, no closing line.
    pub quiet: bool,
    /// Figures under `DIR/plots/` (`None`: none).
    pub plots: Option<PlotOptions>,
}

/// What part of the trace to write.
pub struct TraceArgs {
    /// Agent ids (all if `None`).
    pub agents: Option<Vec<String>>,
    /// Per-agent columns (all if `None`).
    pub columns: Option<Vec<String>>,
    /// Keep one row in `every`.
    pub every: usize,
    /// The file format.
    pub format: TraceFormat,
}

impl TraceArgs {
    fn selection(&self, sc: &Scenario) -> CliResult<TraceSelection> {
        let ids: Vec<String> = sc.agents.iter().map(|a| a.id.clone()).collect();
        fn names(v: &Option<Vec<String>>) -> Option<Vec<&str>> {
            v.as_ref().map(|v| v.iter().map(String::as_str).collect())
        }
        let (agents, columns) = (names(&self.agents), names(&self.columns));
        TraceSelection::by_name(&ids, agents.as_deref(), columns.as_deref(), self.every).map_err(
            |e| {
                let flag = match e {
                    rotorsync::sim::SelectionError::UnknownAgent(_) => "--trace-agents",
                    rotorsync::sim::SelectionError::UnknownColumn(_) => "--trace-columns",
                    rotorsync::sim::SelectionError::ZeroPeriod => "--trace-every",
                };
                CliError::Input(format!("{flag}: {e}"))
            },
        )
    }
}

/// Rows × `columns` of a series recorded every `every` trace rows (`what`)
/// against the `trace_values` limit.
fn trace_budget(sc: &Scenario, every: usize, columns: usize, what: &str, path: &Path) -> CliResult {
    let every = (sc.sim.record_every as f64) * every.max(1) as f64;
    let rows = (sc.sim.steps as f64 / every).floor() + 2.0;
    limits()
        .check(
            rotorsync::Limit::TraceValues,
            rows * columns as f64,
            &format!(
                "{what} ({} rows × {columns} columns)",
                rotorsync::limits::num(rows),
            ),
            "sim.record_every, --trace-every, --trace-agents or --trace-columns, or use --no-trace",
        )
        .map_err(|e| CliError::Input(format!("{}: {e}", path.display())))
}

/// Runs one scenario on `threads` threads (all cores if `None`), streaming
/// its trace to `out/trace.csv` (or `trace.parquet`), and writes the summary (and the figures
/// of `view.plots` under `out/plots/`). A progress bar is shown on stderr
/// when it is a terminal, unless `view.quiet`. `seed` replaces the file's
/// `[sim] seed`.
pub fn run(
    path: &Path,
    out: &Path,
    trace: Option<TraceArgs>,
    threads: Option<usize>,
    seed: Option<u64>,
    view: &ViewArgs,
) -> CliResult {
    let threads = match threads {
        Some(0) => return Err(CliError::Input("--threads: must be at least 1".into())),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let mut sc = load_scenario(path)?;
    if let Some(seed) = seed {
        sc.sim.seed = seed;
    }
    let sc = Arc::new(sc);
    let selection = trace.as_ref().map(|t| t.selection(&sc)).transpose()?;
    let mut recorder = view
        .plots
        .as_ref()
        .map(|o| SwarmRecorder::new(&sc, o))
        .transpose()
        .map_err(CliError::Input)?;
    if let Some(sel) = &selection {
        let mut cells = 0usize;
        sel.for_each_cell(sc.agents.len(), |_, _| cells += 1);
        trace_budget(&sc, sel.every, cells + 1, "the trace", path)?;
        // scene.json keeps the time and four spreads per trace row.
        trace_budget(&sc, sel.every, 5, "the scene's spread series", path)?;
    }
    if view.plots.is_some() {
        // The figures keep the time and the spread of four channels per
        // trace row in memory.
        trace_budget(&sc, 1, 5, "the plots' series", path)?;
    }
    // Every refusal before the folder is made: a refused run leaves nothing
    // behind, and nothing is simulated for a folder that cannot take it.
    check_out_dir(out, "--out")?;
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", out.display())))?;
    let format = trace.as_ref().map_or(TraceFormat::Csv, |t| t.format);
    // With a trace, `scene.json` for `rotorsync view`: the spread at the
    // trace's rows, the graphs, the roles.
    let mut scene = trace.as_ref().map(|t| SceneRecorder::new(&sc, t.every));
    let trace_path = out.join(match format {
        TraceFormat::Csv => "trace.csv",
        TraceFormat::Parquet => "trace.parquet",
    });
    let sink: Box<dyn TraceSink + Send> = match (selection, format) {
        (None, _) => Box::new(rotorsync::sim::NoTrace),
        (Some(sel), TraceFormat::Csv) => Box::new(CsvTrace::create(&trace_path, sel)?),
        (Some(sel), TraceFormat::Parquet) => Box::new(ParquetTrace::create(&trace_path, sel)?),
    };
    let mut sim =
        Simulation::with_sink(Arc::clone(&sc), sink).map_err(|e| CliError::Input(e.to_string()))?;
    sim.set_threads(threads)
        .map_err(|e| CliError::Other(format!("--threads: {e}")))?;
    let mut progress = Progress::new(!view.quiet && std::io::stderr().is_terminal(), &sim);
    let res = stepped_run(&mut sim, &mut progress, recorder.as_mut(), scene.as_mut());
    progress.finish();
    if let Some(e) = &res.outcome.trace_error {
        return Err(CliError::Other(format!("{}: {e}", trace_path.display())));
    }
    output::write_json(&out.join("summary.json"), &output::summary_json(&sc, &res))?;
    if let Some(scene) = scene {
        scene.write(&out.join("scene.json"), &sc)?;
    }
    let mut plotted = String::new();
    if let (Some(rec), Some(opts)) = (&recorder, &view.plots) {
        let dir = out.join("plots");
        let t0 = Instant::now();
        swarm_plot::write_all(&dir, &sc, rec, opts)
            .map_err(|e| CliError::Other(format!("{}: {e:#}", dir.display())))?;
        plotted = format!(", plots in {:.2} s", t0.elapsed().as_secs_f64());
    }
    if !view.quiet {
        println!(
            "{}: {} agents, {} steps in {:.3} s ({:.2e} agent-steps/s, {} thread{}) -> {}{plotted}",
            sc.name,
            sc.agents.len(),
            res.outcome.steps,
            res.wall_time_s,
            res.agent_steps_per_s(sc.agents.len()),
            sim.threads(),
            if sim.threads() == 1 { "" } else { "s" },
            out.display()
        );
    }
    if let Some(f) = &res.outcome.failure {
        return Err(CliError::Diverged(format!(
            "{}: {f} (trace and summary written up to there)",
            path.display()
        )));
    }
    Ok(())
}

/// Steps `sim` to its end with the very calls of `Simulation::run` (`step`
/// until it returns false, so the same numbers bit for bit), pausing between
/// chunks of steps to move the progress bar and to let `rec` sample the
/// team at its instants. Only the stepping (and the final `outcome`, as
/// `output::timed_run` counts it) is timed, not the pauses; `scene` samples
/// the spread at the trace's rows. With neither a bar nor plots nor a scene
/// it is one chunk.
fn stepped_run<S: TraceSink>(
    sim: &mut Simulation<S>,
    progress: &mut Progress,
    mut rec: Option<&mut SwarmRecorder>,
    mut scene: Option<&mut SceneRecorder>,
) -> output::RunResult {
    if let Some(r) = rec.as_deref_mut() {
        r.observe(sim);
    }
    if let Some(r) = scene.as_deref_mut() {
        r.observe(sim);
    }
    let mut stepping = Duration::ZERO;
    loop {
        let done = sim.steps_done();
        let mut next = progress.chunk.map_or(usize::MAX, |c| (done / c + 1) * c);
        if let Some(r) = &rec {
            next = next.min(r.next_step(done));
        }
        if let Some(r) = &scene {
            next = next.min(r.next_step(done));
        }
        let t0 = Instant::now();
        let going = loop {
            if !sim.step() {
                break false;
            }
            if sim.steps_done() >= next {
                break true;
            }
        };
        stepping += t0.elapsed();
        if let Some(r) = rec.as_deref_mut() {
            r.observe(sim);
        }
        if let Some(r) = scene.as_deref_mut() {
            r.observe(sim);
        }
        progress.update(sim, stepping);
        if !going {
            break;
        }
    }
    let t0 = Instant::now();
    let outcome = sim.outcome();
    stepping += t0.elapsed();
    output::RunResult {
        outcome,
        trace: None,
        wall_time_s: stepping.as_secs_f64(),
    }
}

/// Agent-steps between two updates of the progress bar (about 0.1 s at
/// the usual 1–3 million agent-steps per second).
const AGENT_STEPS_PER_UPDATE: usize = 200_000;
/// The bar appears only once a run has lasted this long.
const SHOW_AFTER: Duration = Duration::from_secs(1);

/// The progress bar of a run on stderr: simulated time, percent,
/// agent-steps per second of stepping and ETA.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    /// Steps between updates (`None`: no bar, one chunk).
    chunk: Option<usize>,
    shown: bool,
    started: Instant,
    agents: usize,
    t_final: f64,
}

impl Progress {
    fn new<S: TraceSink>(on: bool, sim: &Simulation<S>) -> Self {
        let s = &sim.scenario().sim;
        let (agents, total) = (sim.len(), s.steps);
        let bar = on.then(|| {
            let bar = indicatif::ProgressBar::with_draw_target(
                Some(total as u64),
                indicatif::ProgressDrawTarget::hidden(),
            );
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "[{bar:30.cyan/blue}] {percent:>3}%  {msg}  ETA {eta}",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar
        });
        let chunk = bar.as_ref().map(|_| {
            (total / 100)
                .min(AGENT_STEPS_PER_UPDATE / agents.max(1))
                .max(1)
        });
        Progress {
            bar,
            chunk,
            shown: false,
            started: Instant::now(),
            agents,
            t_final: s.t_final,
        }
    }

    /// Moves the bar to where `sim` is; `stepping` is the wall time spent
    /// stepping so far.
    fn update<S: TraceSink>(&mut self, sim: &Simulation<S>, stepping: Duration) {
        let Some(bar) = &self.bar else {
            return;
        };
        if !self.shown && self.started.elapsed() >= SHOW_AFTER {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            self.shown = true;
        }
        let steps = sim.steps_done();
        if self.shown {
            let rate = (steps * self.agents) as f64 / stepping.as_secs_f64().max(1e-9);
            bar.set_message(format!(
                "t = {:.2} / {} s  {rate:.2e} agent-steps/s",
                sim.time(),
                self.t_final
            ));
        }
        bar.set_position(steps as u64);
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
