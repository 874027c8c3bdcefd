//! The commands. Each turns arguments into library calls and files.

mod check;
mod claims;
mod compare;
mod reproduce;
mod run;
mod tune;

use crate::cli::{Cli, Command};
use crate::error::{CliError, CliResult};
use rotorsync::Scenario;
use std::path::Path;

/// Runs the chosen command.
pub fn dispatch(cli: Cli) -> CliResult {
    match cli.command {
        Command::Run {
            scenario,
            out,
            no_trace,
            trace_agents,
            trace_columns,
            trace_every,
            trace_format,
            threads,
            seed,
            quiet,
            plots,
            plot_times,
            plot_edges,
        } => run::run(
            &scenario,
            &out,
            (!no_trace).then_some(run::TraceArgs {
                agents: trace_agents,
                columns: trace_columns,
                every: trace_every,
                format: trace_format,
            }),
            threads,
            seed,
            &run::ViewArgs {
                quiet,
                plots: plots.then_some(crate::output::swarm_plot::PlotOptions {
                    times: plot_times,
                    edges: plot_edges,
                }),
            },
        ),
        Command::Check { scenario, full } => check::check(&scenario, full),
        Command::Reproduce {
            out,
            only,
            list,
            no_tune,
        } => reproduce::reproduce(&out, only.as_deref(), list, no_tune),
        Command::Tune(args) => tune::tune(args),
    }
}

/// Reads a text file; a missing or unreadable file is an input error.
pub fn read_text(path: &Path) -> CliResult<String> {
    std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", path.display())))
}

/// Loads and validates a scenario file; errors name the file.
pub fn load_scenario(path: &Path) -> CliResult<Scenario> {
    let src = read_text(path)?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario");
    let dir = path.parent().unwrap_or(Path::new(""));
    Scenario::from_toml_str_with(&src, stem, &mut |f| {
        std::fs::read_to_string(dir.join(f)).map_err(|e| e.to_string())
    })
    .map_err(|e| CliError::Input(format!("{}: {e}", path.display())))
}
