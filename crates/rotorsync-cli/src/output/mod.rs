//! Files: CSV traces, JSON summaries, plots ([`plot`]) and reports ([`report`]).

pub mod plot;
pub mod report;

use crate::error::{CliError, CliResult};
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
        (self.outcome.steps * agents) as f64 / self.wall_time_s.max(1e-12)
    }
}

/// Builds and runs a simulation, timing the loop.
pub fn simulate(sc: &Scenario, trace: bool) -> CliResult<RunResult> {
    let mut sim = Simulation::new(sc, trace).map_err(CliError::Input)?;
    let t0 = std::time::Instant::now();
    let outcome = sim.run();
    let wall_time_s = t0.elapsed().as_secs_f64();
    Ok(RunResult {
        outcome,
        trace: sim.take_trace(),
        wall_time_s,
    })
}

/// Writes a trace as CSV (header, then one row per record).
pub fn write_trace(path: &Path, t: &Trace) -> CliResult {
    let f = std::fs::File::create(path)
        .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
    let mut w = std::io::BufWriter::new(f);
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    writeln!(w, "{}", t.columns.join(",")).map_err(io)?;
    for k in 0..t.rows() {
        let row = t.row(k);
        for (j, v) in row.iter().enumerate() {
            if j > 0 {
                w.write_all(b",").map_err(io)?;
                write!(w, "{v}").map_err(io)?;
            } else {
                // Time as k·dt, printed without the binary rounding noise.
                write!(w, "{}", (v * 1e9).round() / 1e9).map_err(io)?;
            }
        }
        w.write_all(b"\n").map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Writes pretty JSON.
pub fn write_json(path: &Path, v: &serde_json::Value) -> CliResult {
    let s = serde_json::to_string_pretty(v).map_err(|e| CliError::Other(e.to_string()))?;
    std::fs::write(path, s + "\n").map_err(|e| CliError::Other(format!("{}: {e}", path.display())))
}

/// The summary of a run.
pub fn summary_json(sc: &Scenario, r: &RunResult) -> serde_json::Value {
    let status = match &r.outcome.failure {
        None => "ok".to_string(),
        Some(f) => f.to_string(),
    };
    serde_json::json!({
        "scenario": sc.name,
        "description": sc.description,
        "dt": sc.sim.dt,
        "t_final": sc.sim.t_final,
        "t_end": r.outcome.t_end,
        "steps": r.outcome.steps,
        "agents": sc.agents.iter().map(|a| a.id.clone()).collect::<Vec<_>>(),
        "integrator": format!("{:?}", sc.sim.integrator).to_lowercase(),
        "wall_time_s": r.wall_time_s,
        "agent_steps_per_s": r.agent_steps_per_s(sc.agents.len()),
        "status": status,
        "failure": r.outcome.failure,
        "metrics": r.outcome.metrics,
    })
}
