//! `rotorsync merge DIR... --out DIR`: combines the shards of a study.
//!
//! Every folder must hold a complete shard (`checkpoint.json` with every
//! run done) of the same study (the same fingerprint: the same study file
//! and base scenario, hence the same seed), and the shards must be
//! `0/N … (N−1)/N`, each once. The rows are put back in run order and every
//! output is written by the same functions as an unsharded `sweep`'s, so
//! `runs.csv`, `runs.parquet`, `summary.json`, `study.json`,
//! `checkpoint.json`, `plots/` and `report.html` are byte for byte those of
//! the unsharded run; `timing.json` (wall time, runs per second, threads)
//! is the shards' summed.

use super::check_out_dir;
use super::sweep::{
    CheckpointFile, RUNS_FILE, STUDY_FILE, read_checkpoint, write_atomic, write_checkpoint,
    write_timing,
};
use crate::error::{CliError, CliResult};
use crate::output::study as out;
use rotorsync::study::{Row, Shard, StudyInfo};

pub use crate::cli::MergeArgs;

fn read_info(dir: &std::path::Path) -> CliResult<StudyInfo> {
    let p = dir.join(STUDY_FILE);
    let text = std::fs::read_to_string(&p).map_err(|e| {
        CliError::Input(format!(
            "{}: cannot read: {e} (not the output folder of `rotorsync sweep`?)",
            p.display()
        ))
    })?;
    serde_json::from_str(&text)
        .map_err(|e| CliError::Input(format!("{}: not a study description: {e}", p.display())))
}

/// `rotorsync merge`.
pub fn merge(args: MergeArgs) -> CliResult {
    let mut shards: Vec<(std::path::PathBuf, StudyInfo, CheckpointFile)> = Vec::new();
    for dir in &args.dirs {
        let info = read_info(dir)?;
        let c = read_checkpoint(dir)?;
        if let Some((d0, i0, c0)) = shards.first() {
            if info.seed != i0.seed {
                return Err(CliError::Input(format!(
                    "{}: a shard of seed {}, {} is of seed {}: shards of one study only",
                    dir.display(),
                    info.seed,
                    d0.display(),
                    i0.seed
                )));
            }
            if info.fingerprint != i0.fingerprint
                || c.checkpoint.fingerprint != c0.checkpoint.fingerprint
            {
                return Err(CliError::Input(format!(
                    "{}: a shard of another study file (fingerprint {}, {} has {}): shards of one study only",
                    dir.display(),
                    info.fingerprint,
                    d0.display(),
                    i0.fingerprint
                )));
            }
            if c.checkpoint.shard.count != c0.checkpoint.shard.count {
                return Err(CliError::Input(format!(
                    "{}: shard {} of a study split in {}, {} is shard {}",
                    dir.display(),
                    c.checkpoint.shard,
                    c.checkpoint.shard.count,
                    d0.display(),
                    c0.checkpoint.shard
                )));
            }
        }
        if c.checkpoint.fingerprint != info.fingerprint {
            return Err(CliError::Input(format!(
                "{}: its checkpoint and study.json are of different studies",
                dir.display()
            )));
        }
        if !c.checkpoint.complete() {
            return Err(CliError::Input(format!(
                "{}: shard {} is incomplete ({} of {} runs); finish it with `rotorsync sweep FILE --resume {}`",
                dir.display(),
                c.checkpoint.shard,
                c.checkpoint.done,
                c.checkpoint.runs,
                dir.display()
            )));
        }
        if let Some((d, _, _)) = shards
            .iter()
            .find(|(_, _, o)| o.checkpoint.shard == c.checkpoint.shard)
        {
            return Err(CliError::Input(format!(
                "{}: duplicate shard {} (also in {})",
                dir.display(),
                c.checkpoint.shard,
                d.display()
            )));
        }
        shards.push((dir.clone(), info, c));
    }
    let (_, info, c0) = shards
        .first()
        .ok_or_else(|| CliError::Input("merge: no folders".into()))?;
    let info = info.clone();
    let n = c0.checkpoint.shard.count;
    if shards.len() != n {
        let missing: Vec<String> = (0..n)
            .filter(|i| {
                !shards
                    .iter()
                    .any(|(_, _, c)| c.checkpoint.shard.index == *i)
            })
            .map(|i| format!("{i}/{n}"))
            .collect();
        return Err(CliError::Input(format!(
            "merge: missing shard{} {} of {n} (given {})",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            shards.len()
        )));
    }
    check_out_dir(&args.out, "--out")?;
    if args.dirs.iter().any(|d| d == &args.out) {
        return Err(CliError::Input(format!(
            "--out {}: is one of the shards; merge into another folder",
            args.out.display()
        )));
    }
    // The rows, back in run order: run i is the (i / N)-th of shard i mod N.
    let mut by_shard: Vec<Vec<Row>> = vec![Vec::new(); n];
    for (dir, _, c) in &shards {
        let rows = out::read_rows(&dir.join(RUNS_FILE), &info, Some(c.csv_bytes))?;
        let sh = c.checkpoint.shard;
        if rows.len() != sh.len(info.runs)
            || rows.iter().enumerate().any(|(k, r)| r.run != sh.run(k))
        {
            return Err(CliError::Input(format!(
                "{}: its rows are not those of shard {sh} ({} rows)",
                dir.join(RUNS_FILE).display(),
                rows.len()
            )));
        }
        by_shard[sh.index] = rows;
    }
    let mut iters: Vec<_> = by_shard.into_iter().map(|v| v.into_iter()).collect();
    let mut rows = Vec::with_capacity(info.runs);
    for i in 0..info.runs {
        // Checked above: shard i mod N has the row.
        if let Some(r) = iters[i % n].next() {
            rows.push(r);
        }
    }
    let dir = &args.out;
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", dir.display())))?;
    write_atomic(
        &dir.join(STUDY_FILE),
        &rotorsync::study::rows::study_json(&info),
    )?;
    let csv_bytes = out::write_csv(&dir.join(RUNS_FILE), &info, &rows)?;
    write_checkpoint(
        dir,
        &CheckpointFile::finished(&info, Shard::default(), csv_bytes),
    )?;
    let summary = out::write_results(dir, &info, &rows)?;
    // The shards' timing, summed.
    let (mut wall, mut threads) = (0.0, 0);
    for (d, _, _) in &shards {
        if let Ok(t) = std::fs::read_to_string(d.join("timing.json"))
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(&t)
        {
            wall += v["wall_time_s"].as_f64().unwrap_or(0.0);
            threads += v["threads"].as_u64().unwrap_or(0) as usize;
        }
    }
    write_timing(
        dir,
        info.runs,
        wall,
        threads,
        &format!("merge of {n} shards (wall time and threads summed)"),
    )?;
    println!(
        "{}: merged {n} shards, {} runs: {} ok, {} diverged, {} invalid -> {}",
        info.name,
        info.runs,
        summary.ok,
        summary.diverged,
        summary.invalid,
        dir.display()
    );
    Ok(())
}
