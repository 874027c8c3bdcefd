//! Files: CSV and Parquet ([`parquet`]) traces, JSON summaries, plots
//! ([`plot`]), reports ([`report`]) and the replay's `scene.json`
//! ([`scene`]).

pub mod parquet;
pub mod plot;
pub mod report;
pub mod scene;
pub mod study;
pub mod study_plot;
pub mod swarm_plot;

use crate::error::{CliError, CliResult};
use rotorsync::sim::trace::RowCounter;
use rotorsync::sim::{TraceError, TraceRow, TraceSelection, TraceSink};
use rotorsync::{Outcome, Scenario, Simulation, Trace};
use std::io::Write;
use std::path::Path;

/// A finished simulation with its timing.
pub struct RunResult {
    /// Outcome and metrics.
    pub outcome: Outcome,
    /// The trace, if recorded.
    pub trace: Option<Trace>,
    /// Wall time of the stepping loop [s].
    pub wall_time_s: f64,
}

impl RunResult {
    /// Agent-steps per second of wall time.
    pub fn agent_steps_per_s(&self, agents: usize) -> f64 {
        rotorsync::sim::summary::agent_steps_per_s(self.outcome.steps, agents, self.wall_time_s)
    }
}

/// Runs a built simulation to the end, timing the loop.
pub fn timed_run<S: TraceSink>(sim: &mut Simulation<S>) -> RunResult {
    let t0 = std::time::Instant::now();
    let outcome = sim.run();
    let wall_time_s = t0.elapsed().as_secs_f64();
    RunResult {
        outcome,
        trace: None,
        wall_time_s,
    }
}

/// Builds and runs a simulation, timing the loop; with `trace`, the whole
/// trace is kept in memory (for plots and analysis of small teams).
pub fn simulate(sc: &Scenario, trace: bool) -> CliResult<RunResult> {
    let input = |e: rotorsync::sim::SimError| CliError::Input(e.to_string());
    if trace {
        let mut sim = Simulation::with_sink(sc.clone(), Trace::new()).map_err(input)?;
        let res = timed_run(&mut sim);
        Ok(RunResult {
            trace: Some(sim.into_sink()),
            ..res
        })
    } else {
        let mut sim = Simulation::new(sc.clone()).map_err(input)?;
        Ok(timed_run(&mut sim))
    }
}

/// Streams a trace to a CSV file: the header, then one line per row kept,
/// written as the simulation produces them (bounded memory).
pub struct CsvTrace {
    path: std::path::PathBuf,
    w: std::io::BufWriter<std::fs::File>,
    selection: TraceSelection,
    counter: RowCounter,
    line: String,
}

impl CsvTrace {
    /// Creates (truncates) the file.
    pub fn create(path: &Path, selection: TraceSelection) -> CliResult<Self> {
        let f = std::fs::File::create(path)
            .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
        Ok(CsvTrace {
            path: path.to_path_buf(),
            w: std::io::BufWriter::new(f),
            selection,
            counter: RowCounter::default(),
            line: String::new(),
        })
    }

    fn io(&self, e: std::io::Error) -> TraceError {
        TraceError(format!("{}: {e}", self.path.display()))
    }
}

pub use rotorsync::sim::trace_time;

/// Formats one CSV line of a trace row: the time ([`trace_time`]), then the
/// values.
fn csv_line(line: &mut String, t: f64, values: impl FnOnce(&mut dyn FnMut(f64))) {
    use std::fmt::Write as _;
    line.clear();
    let _ = write!(line, "{}", trace_time(t));
    values(&mut |v| {
        let _ = write!(line, ",{v}");
    });
    line.push('\n');
}

impl TraceSink for CsvTrace {
    fn begin(&mut self, ids: &[String]) -> Result<(), TraceError> {
        let header = self.selection.header(ids).join(",");
        writeln!(self.w, "{header}").map_err(|e| self.io(e))
    }

    fn row(&mut self, row: &TraceRow<'_>) -> Result<(), TraceError> {
        if !self.counter.keep(self.selection.every, row.last) {
            return Ok(());
        }
        let sel = &self.selection;
        csv_line(&mut self.line, row.t, |f| sel.for_each_value(row, f));
        self.w
            .write_all(self.line.as_bytes())
            .map_err(|e| TraceError(format!("{}: {e}", self.path.display())))
    }

    fn finish(&mut self) -> Result<(), TraceError> {
        self.w.flush().map_err(|e| self.io(e))
    }
}

/// Writes an in-memory trace as CSV (header, then one row per record).
pub fn write_trace(path: &Path, t: &Trace) -> CliResult {
    let f = std::fs::File::create(path)
        .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
    let mut w = std::io::BufWriter::new(f);
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    writeln!(w, "{}", t.columns.join(",")).map_err(io)?;
    let mut line = String::new();
    for k in 0..t.rows() {
        let row = t.row(k);
        csv_line(&mut line, row[0], |f| row[1..].iter().for_each(|&v| f(v)));
        w.write_all(line.as_bytes()).map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Writes pretty JSON, streamed to the file (no copy of the document in
/// memory: a 10 000-agent summary is tens of MB).
pub fn write_json<T: serde::Serialize + ?Sized>(path: &Path, v: &T) -> CliResult {
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    let f = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(f);
    serde_json::to_writer_pretty(&mut w, v)
        .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
    writeln!(w).map_err(io)?;
    w.flush().map_err(io)
}

/// The summary of a run (`summary.json`), serialized straight from the
/// outcome: the library's [`rotorsync::sim::RunSummary`].
pub use rotorsync::sim::RunSummary;

/// The summary of a run.
pub fn summary_json<'a>(sc: &'a Scenario, r: &'a RunResult) -> RunSummary<'a> {
    RunSummary::new(sc, &r.outcome, r.wall_time_s)
}
