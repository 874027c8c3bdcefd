//! `rotorsync sweep FILE`: runs a study.
//!
//! Arguments and files only: the runs are the library's
//! [`rotorsync::study::SweepExecutor`] (batches in parallel on `--threads`
//! threads, rows in run order whatever the thread count). Each row is
//! appended to `DIR/runs.csv` as it is handed over; after every batch the
//! checkpoint (how many runs of the shard are done, and the length of
//! `runs.csv` that holds them) is written atomically to
//! `DIR/checkpoint.json`. `--resume DIR` cuts `runs.csv` back to that
//! length, reads its rows and continues.
//!
//! At the end: `runs.parquet`, `summary.json`, `plots/`, `report.html`
//! (functions of the study and the rows only: [`crate::output::study`]) and
//! `timing.json` (wall time, runs per second, threads: the one file that
//! depends on the machine). See `docs/studies.md`.

use super::{check_out_dir, limits, read_input, read_text};
use crate::error::{CliError, CliResult};
use crate::output::study as out;
use rotorsync::study::{Row, Shard, Study, SweepCheckpoint, SweepExecutor, SweepObserver};
use rotorsync::tune::{ExecError, ObserverError, TuneError};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

pub use crate::cli::SweepArgs;

/// Test hook: stop (as if killed) after the first checkpoint that covers at
/// least this many runs of the shard, without writing the final outputs.
pub const STOP_AFTER_ENV: &str = "ROTORSYNC_SWEEP_STOP_AFTER";
/// Runs per batch (between checkpoints), for tests; default 32 per thread.
pub const BATCH_ENV: &str = "ROTORSYNC_SWEEP_BATCH";
/// The checkpoint file.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";
/// The study's description for outputs and merges.
pub const STUDY_FILE: &str = "study.json";
/// The rows.
pub const RUNS_FILE: &str = "runs.csv";

pub use rotorsync::study::CheckpointFile;

fn base_dir(file: &Path) -> PathBuf {
    match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Loads a study file; errors name the file (or the base scenario file).
pub fn load_study(file: &Path) -> CliResult<Study> {
    let text = read_text(file)?;
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("study");
    let dir = base_dir(file);
    Study::from_toml_str_limited(&text, stem, |p| read_input(&dir.join(p)), limits()).map_err(|e| {
        CliError::Input(match e {
            TuneError::Tuning(e) => format!("{}: {e}", file.display()),
            TuneError::Load { path, reason } => format!(
                "{}: field `scenario`: cannot read {}: {reason}",
                file.display(),
                dir.join(path).display()
            ),
            TuneError::Base { path, error } => {
                format!("{}: {error}", dir.join(path).display())
            }
        })
    })
}

/// Writes `text` to `path` atomically (a temporary file, then renamed).
pub fn write_atomic(path: &Path, text: &str) -> CliResult {
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads `DIR/checkpoint.json`.
pub fn read_checkpoint(dir: &Path) -> CliResult<CheckpointFile> {
    let path = dir.join(CHECKPOINT_FILE);
    let bad = |why: String| CliError::Input(format!("{}: {why}", path.display()));
    let text = std::fs::read_to_string(&path)
        .map_err(|e| bad(format!("cannot read the checkpoint of a study: {e}")))?;
    rotorsync::study::rows::parse_checkpoint(&text).map_err(bad)
}

/// Writes `DIR/checkpoint.json` atomically.
pub fn write_checkpoint(dir: &Path, c: &CheckpointFile) -> CliResult {
    write_atomic(
        &dir.join(CHECKPOINT_FILE),
        &rotorsync::study::rows::checkpoint_json(c),
    )
}

/// `timing.json`: the machine-dependent figures of a run (or a merge).
pub fn write_timing(
    dir: &Path,
    runs: usize,
    wall_time_s: f64,
    threads: usize,
    what: &str,
) -> CliResult {
    crate::output::write_json(
        &dir.join("timing.json"),
        &serde_json::json!({
            "what": what,
            "runs": runs,
            "wall_time_s": wall_time_s,
            "runs_per_s": runs as f64 / wall_time_s.max(1e-9),
            "threads": threads,
        }),
    )
}

enum Progress {
    Off,
    Lines,
    Bar(indicatif::ProgressBar),
}

struct CliObserver {
    dir: PathBuf,
    csv: std::io::BufWriter<std::fs::File>,
    csv_bytes: u64,
    rows: Vec<Row>,
    show: bool,
    progress: Progress,
    t0: std::time::Instant,
    session_start: usize,
}

impl SweepObserver for CliObserver {
    fn on_start(&mut self, runs: usize, done: usize) {
        self.session_start = done;
        self.t0 = std::time::Instant::now();
        if !self.show {
            return;
        }
        if !std::io::stderr().is_terminal() {
            self.progress = Progress::Lines;
            return;
        }
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(runs as u64),
            indicatif::ProgressDrawTarget::stderr(),
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "runs [{bar:24.cyan/blue}] {pos}/{len}  {per_sec}  ETA {eta}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_position(done as u64);
        bar.reset_eta();
        self.progress = Progress::Bar(bar);
    }

    fn on_run(&self) {
        if let Progress::Bar(b) = &self.progress {
            b.inc(1);
        }
    }

    fn on_row(&mut self, row: &Row) -> Result<(), ObserverError> {
        let line = out::row_line(row);
        self.csv.write_all(&line)?;
        self.csv_bytes += line.len() as u64;
        self.rows.push(row.clone());
        Ok(())
    }

    fn on_checkpoint(&mut self, c: &SweepCheckpoint) -> Result<(), ObserverError> {
        self.csv.flush()?;
        self.csv.get_ref().sync_data()?;
        write_checkpoint(
            &self.dir,
            &CheckpointFile {
                checkpoint: c.clone(),
                csv_bytes: self.csv_bytes,
            },
        )
        .map_err(|e| e.to_string())?;
        if let Progress::Lines = self.progress {
            let s = self.t0.elapsed().as_secs_f64();
            eprintln!(
                "runs {}/{}: {:.1} runs/s",
                c.done,
                c.runs,
                (c.done - self.session_start) as f64 / s.max(1e-9)
            );
        }
        Ok(())
    }
}

/// `rotorsync sweep`.
pub fn sweep(args: SweepArgs) -> CliResult {
    let study = load_study(&args.file)?;
    let threads = match args.threads {
        Some(0) => return Err(CliError::Input("--threads: must be at least 1".into())),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    let shard_arg = match &args.shard {
        Some(s) => Some(
            s.parse::<Shard>()
                .map_err(|e| CliError::Input(format!("--shard: {e}")))?,
        ),
        None => None,
    };
    let info = study.info().clone();
    let (dir, shard, done, rows, csv_bytes) = match &args.resume {
        Some(dir) => {
            let c = read_checkpoint(dir)?;
            if c.checkpoint.fingerprint != study.fingerprint() {
                return Err(CliError::Input(format!(
                    "{}: is not the study of the checkpoint in {} (fingerprint {} of this file and its base scenario, {} in the checkpoint); resume with the same, unchanged files",
                    args.file.display(),
                    dir.display(),
                    study.fingerprint(),
                    c.checkpoint.fingerprint
                )));
            }
            let shard = c.checkpoint.shard;
            if let Some(s) = shard_arg
                && s != shard
            {
                return Err(CliError::Input(format!(
                    "--shard {s}: the checkpoint in {} is of shard {shard}; give the same or none",
                    dir.display()
                )));
            }
            let path = dir.join(RUNS_FILE);
            let rows = out::read_rows(&path, &info, Some(c.csv_bytes))?;
            if rows.len() != c.checkpoint.done {
                return Err(CliError::Input(format!(
                    "{}: {} rows, the checkpoint says {}",
                    path.display(),
                    rows.len(),
                    c.checkpoint.done
                )));
            }
            // Drop what was written after the checkpoint.
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(&path)
                .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
            f.set_len(c.csv_bytes)
                .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
            (dir.clone(), shard, c.checkpoint.done, rows, c.csv_bytes)
        }
        None => {
            check_out_dir(&args.out, "--out")?;
            let dir = args.out.clone();
            std::fs::create_dir_all(&dir)
                .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", dir.display())))?;
            write_atomic(
                &dir.join(STUDY_FILE),
                &rotorsync::study::rows::study_json(&info),
            )?;
            let header = out::header_line(&info);
            let p = dir.join(RUNS_FILE);
            std::fs::write(&p, &header)
                .map_err(|e| CliError::Other(format!("{}: {e}", p.display())))?;
            let shard = shard_arg.unwrap_or_default();
            // A checkpoint from the start: a sweep killed in its first
            // batch resumes too.
            write_checkpoint(
                &dir,
                &CheckpointFile::at(&info, shard, 0, header.len() as u64),
            )?;
            (dir, shard, 0, Vec::new(), header.len() as u64)
        }
    };
    let path = dir.join(RUNS_FILE);
    let f = std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
    let mut observer = CliObserver {
        dir: dir.clone(),
        csv: std::io::BufWriter::new(f),
        csv_bytes,
        rows,
        show: !args.quiet,
        progress: Progress::Off,
        t0: std::time::Instant::now(),
        session_start: done,
    };
    let env = |name: &str| -> Option<usize> { std::env::var(name).ok()?.trim().parse().ok() };
    let mut exec = SweepExecutor::new()
        .threads(threads)
        .stop_after(env(STOP_AFTER_ENV));
    if let Some(b) = env(BATCH_ENV) {
        exec = exec.batch(b);
    }
    let outcome = exec
        .run(&study, shard, done, &mut observer)
        .map_err(|e| match e {
            ExecError::NoThreads => CliError::Input("--threads: must be at least 1".into()),
            other => CliError::Other(other.to_string()),
        })?;
    if let Progress::Bar(b) = &observer.progress {
        b.finish_and_clear();
    }
    if !outcome.complete() {
        eprintln!(
            "stopped after {} of {} runs ({STOP_AFTER_ENV}); continue with --resume {}",
            outcome.done,
            outcome.runs,
            dir.display()
        );
        return Ok(());
    }
    observer
        .csv
        .flush()
        .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
    let rows = std::mem::take(&mut observer.rows);
    let summary = out::write_results(&dir, &info, &rows)?;
    write_timing(
        &dir,
        outcome.session_runs,
        outcome.wall_time_s,
        outcome.threads,
        &format!("sweep, shard {shard}, this session"),
    )?;
    if !args.quiet {
        println!(
            "{}: {} runs (shard {shard}) in {:.1} s ({:.1} runs/s on {} thread{}): {} ok, {} diverged, {} invalid, success rate {} -> {}",
            info.name,
            outcome.runs,
            outcome.wall_time_s,
            outcome.session_runs as f64 / outcome.wall_time_s.max(1e-9),
            outcome.threads,
            if outcome.threads == 1 { "" } else { "s" },
            summary.ok,
            summary.diverged,
            summary.invalid,
            summary
                .success_rate
                .map_or("–".into(), |r| format!("{:.1} %", 100.0 * r)),
            dir.display()
        );
    }
    Ok(())
}
