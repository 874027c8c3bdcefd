//! `rotorsync run`.

use super::load_scenario;
use crate::error::{CliError, CliResult};
use crate::output;
use std::path::Path;

/// Runs one scenario and writes its trace and summary.
pub fn run(path: &Path, out: &Path, trace: bool) -> CliResult {
    let sc = load_scenario(path)?;
    let res = output::simulate(&sc, trace)?;
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", out.display())))?;
    if let Some(t) = &res.trace {
        output::write_trace(&out.join("trace.csv"), t)?;
    }
    output::write_json(&out.join("summary.json"), &output::summary_json(&sc, &res))?;
    println!(
        "{}: {} agents, {} steps in {:.3} s ({:.2e} agent-steps/s) -> {}",
        sc.name,
        sc.agents.len(),
        res.outcome.steps,
        res.wall_time_s,
        res.agent_steps_per_s(sc.agents.len()),
        out.display()
    );
    if let Some(f) = &res.outcome.failure {
        return Err(CliError::Diverged(format!(
            "{}: {f} (trace and summary written up to there)",
            path.display()
        )));
    }
    Ok(())
}
