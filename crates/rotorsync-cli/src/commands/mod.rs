//! The commands. Each turns arguments into library calls and files.

mod check;
mod claims;
mod compare;
mod links;
mod merge;
mod reproduce;
mod run;
mod sweep;
mod tune;
pub mod view;

use crate::cli::{Cli, Command};
use crate::error::{CliError, CliResult};
use rotorsync::{Limit, Limits, Scenario};
use std::path::Path;

/// The budgets of this process: the defaults with the `--limit`s applied
/// (set once by [`dispatch`]).
static LIMITS: std::sync::OnceLock<Limits> = std::sync::OnceLock::new();

/// The budgets in force (see [`rotorsync::limits`]).
pub fn limits() -> &'static Limits {
    LIMITS.get_or_init(Limits::default)
}

/// Runs the chosen command.
pub fn dispatch(cli: Cli) -> CliResult {
    let mut limits = Limits::default();
    for a in &cli.limits {
        limits
            .apply(a)
            .map_err(|e| CliError::Input(format!("--limit: {e}")))?;
    }
    // (Set once per process; a second dispatch keeps the first's limits.)
    let _ = LIMITS.set(limits);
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
        Command::View {
            dir,
            out,
            max_frames,
        } => view::view(&dir, out.as_deref(), max_frames),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Merge(args) => merge::merge(args),
    }
}

/// Reads a text file; a missing or unreadable file is an input error.
/// Only regular files are read, and only up to the `input_bytes` limit:
/// a device, a FIFO or a folder, or a larger file, is refused before
/// reading.
pub fn read_text(path: &Path) -> CliResult<String> {
    read_input(path).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))
}

/// The text of an input file, or why not (one line, without the path):
/// not a regular file, larger than the `input_bytes` limit, unreadable, not
/// UTF-8.
pub fn read_input(path: &Path) -> Result<String, String> {
    use std::io::Read;
    let max = limits().get(Limit::InputBytes);
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read: {e}"))?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a device, FIFO or socket)"
        };
        return Err(format!("cannot read: {what}; give a file"));
    }
    let too_big = |n: u64| {
        format!(
            "cannot read: {n} bytes, over the limit of {max} bytes (raise it with --limit input_bytes=N)"
        )
    };
    if meta.len() > max {
        return Err(too_big(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    // The file may grow after the check: read one byte past the limit at most.
    let mut bytes = Vec::new();
    file.take(max.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > max {
        return Err(too_big(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "cannot read: not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        )
    })
}

/// Loads and validates a scenario file; errors name the file.
pub fn load_scenario(path: &Path) -> CliResult<Scenario> {
    let src = read_text(path)?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario");
    let dir = path.parent().unwrap_or(Path::new(""));
    Scenario::from_toml_str_limited(&src, stem, &mut |f| read_input(&dir.join(f)), limits())
        .map_err(|e| CliError::Input(format!("{}: {e}", path.display())))
}

/// Checks, before any work, that `dir` can take the outputs: an existing
/// folder in which a file can be created, or a path that can be created
/// (its nearest existing ancestor is such a folder). Leaves nothing behind.
pub fn check_out_dir(dir: &Path, flag: &str) -> CliResult {
    let bad = |why: String| CliError::Input(format!("{flag} {}: {why}", dir.display()));
    let mut at = dir;
    let existing = loop {
        match std::fs::metadata(at) {
            Ok(m) if m.is_dir() => break at,
            Ok(_) if at == dir => return Err(bad("is a file, not a folder".into())),
            Ok(_) => {
                return Err(bad(format!(
                    "cannot be created: {} is a file",
                    at.display()
                )));
            }
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(bad(format!("cannot be used: {e}")));
            }
            Err(_) => match at.parent() {
                Some(p) if !p.as_os_str().is_empty() => at = p,
                _ => break Path::new("."),
            },
        }
    };
    let probe = existing.join(format!(".rotorsync-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) if existing == dir => Err(bad(format!("cannot write in it: {e}"))),
        Err(e) => Err(bad(format!(
            "cannot be created in {}: {e}",
            existing.display()
        ))),
    }
}
