//! The text of a study's outputs: the lines of `runs.csv` (written and read
//! back), `study.json`, `summary.json` and `checkpoint.json` — formats
//! only, no IO. Every front end (the CLI's `sweep` and `merge`, the Python
//! package's `sweep` and its Ray runner) writes them through these
//! functions, so their folders are byte for byte alike and any of them can
//! be resumed or merged by another.
//!
//! `runs.csv`: one header line, then one line per run in run order:
//! `run, point, replicate, seed`, the parameter paths, `status, success,
//! t_end, agent, state, reason`, the metric paths. Numbers are Rust's
//! shortest representation that reads back to the same bits; a null metric
//! (or a non-finite number) is an empty field.

use super::{Row, Shard, Status, StudyInfo, Summary, SweepCheckpoint};
use serde::{Deserialize, Serialize};

/// The fixed columns before the parameters.
pub const LEAD: [&str; 4] = ["run", "point", "replicate", "seed"];
/// The fixed columns between the parameters and the metrics.
pub const MID: [&str; 6] = ["status", "success", "t_end", "agent", "state", "reason"];

/// The columns of `runs.csv`: run, point, replicate, seed, the parameter
/// paths, status, success, t_end, agent, state, reason, the metric paths.
pub fn header(info: &StudyInfo) -> Vec<String> {
    LEAD.iter()
        .map(|s| s.to_string())
        .chain(info.parameters.iter().map(|p| p.path.clone()))
        .chain(MID.iter().map(|s| s.to_string()))
        .chain(info.metrics.iter().cloned())
        .collect()
}

fn csv_bytes(record: &[String]) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(record);
    w.into_inner().unwrap_or_default()
}

/// The header line of `runs.csv` (with its line end).
pub fn header_line(info: &StudyInfo) -> Vec<u8> {
    csv_bytes(&header(info))
}

/// A number as the CSV holds it: Rust's shortest representation that reads
/// back to the same bits (null or not finite: empty).
fn number(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v}"),
        _ => String::new(),
    }
}

/// One line of `runs.csv` (with its line end).
pub fn row_line(row: &Row) -> Vec<u8> {
    let mut rec: Vec<String> = vec![
        row.run.to_string(),
        row.point.to_string(),
        row.replicate.to_string(),
        row.seed.to_string(),
    ];
    rec.extend(row.values.iter().map(|v| number(Some(*v))));
    rec.push(row.status.name().to_string());
    rec.push(row.success.to_string());
    rec.push(number(Some(row.t_end)));
    rec.push(row.agent.clone().unwrap_or_default());
    rec.push(row.state.clone().unwrap_or_default());
    rec.push(row.reason.clone().unwrap_or_default());
    rec.extend(row.metrics.iter().map(|v| number(*v)));
    csv_bytes(&rec)
}

/// The whole of `runs.csv` for rows in run order.
pub fn csv_text(info: &StudyInfo, rows: &[Row]) -> Vec<u8> {
    let mut out = header_line(info);
    for r in rows {
        out.extend_from_slice(&row_line(r));
    }
    out
}

/// Reads the rows of a `runs.csv` text of the study `info` (header line
/// first).
///
/// # Errors
/// One line naming the line and column at fault (the caller adds the file).
pub fn parse_rows(data: &[u8], info: &StudyInfo) -> Result<Vec<Row>, String> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(data);
    let want = header(info);
    let got: Vec<String> = r
        .headers()
        .map_err(|e| e.to_string())?
        .iter()
        .map(str::to_string)
        .collect();
    if got != want {
        return Err(format!(
            "its header is not the study's ({} columns, {} expected)",
            got.len(),
            want.len()
        ));
    }
    let np = info.parameters.len();
    let mut rows = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let line = line + 2;
        let rec = rec.map_err(|e| format!("line {line}: {e}"))?;
        let at = |k: usize| rec.get(k).unwrap_or("");
        let int = |k: usize| -> Result<u64, String> {
            at(k)
                .parse()
                .map_err(|_| format!("line {line}, column `{}`: not an integer", want[k]))
        };
        let opt = |k: usize| -> Result<Option<f64>, String> {
            let s = at(k);
            if s.is_empty() {
                return Ok(None);
            }
            s.parse()
                .map(Some)
                .map_err(|_| format!("line {line}, column `{}`: not a number", want[k]))
        };
        let text = |k: usize| Some(at(k).to_string()).filter(|s| !s.is_empty());
        let m0 = 4 + np;
        let status = Status::from_name(at(m0))
            .ok_or_else(|| format!("line {line}, column `status`: unknown status"))?;
        let success = match at(m0 + 1) {
            "true" => true,
            "false" => false,
            _ => return Err(format!("line {line}, column `success`: not true/false")),
        };
        let mut values = Vec::with_capacity(np);
        for k in 0..np {
            values.push(opt(4 + k)?.unwrap_or(f64::NAN));
        }
        let mut metrics = Vec::with_capacity(info.metrics.len());
        for k in 0..info.metrics.len() {
            metrics.push(opt(m0 + 6 + k)?);
        }
        rows.push(Row {
            run: int(0)? as usize,
            point: int(1)? as usize,
            replicate: int(2)? as usize,
            seed: int(3)?,
            values,
            status,
            success,
            t_end: opt(m0 + 2)?.unwrap_or(f64::NAN),
            agent: text(m0 + 3),
            state: text(m0 + 4),
            reason: text(m0 + 5),
            metrics,
        });
    }
    Ok(rows)
}

/// `checkpoint.json`: the library's checkpoint and the length of
/// `runs.csv` that holds its rows (header and the `done` rows).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointFile {
    /// Where the shard stands.
    #[serde(flatten)]
    pub checkpoint: SweepCheckpoint,
    /// Bytes of `runs.csv` (header and the `done` rows).
    pub csv_bytes: u64,
}

impl CheckpointFile {
    /// The checkpoint of `shard` of the study `info` with its first `done`
    /// runs held by the first `csv_bytes` bytes of `runs.csv` (`done = 0`:
    /// a sweep's first checkpoint, before any run).
    pub fn at(info: &StudyInfo, shard: Shard, done: usize, csv_bytes: u64) -> Self {
        CheckpointFile {
            checkpoint: SweepCheckpoint {
                format: super::SWEEP_CHECKPOINT_FORMAT,
                fingerprint: info.fingerprint.clone(),
                seed: info.seed,
                shard,
                runs: shard.len(info.runs),
                done,
            },
            csv_bytes,
        }
    }

    /// The checkpoint of a finished `shard` of the study `info` whose
    /// `runs.csv` has `csv_bytes` bytes: what a folder every run of which is
    /// done holds (a sweep's last checkpoint, a merge's).
    pub fn finished(info: &StudyInfo, shard: Shard, csv_bytes: u64) -> Self {
        Self::at(info, shard, shard.len(info.runs), csv_bytes)
    }
}

/// Pretty JSON with a final line end: the layout of every JSON file of a
/// study's folder.
fn pretty<T: Serialize + ?Sized>(v: &T) -> String {
    // Serializing these plain structs to a string cannot fail.
    let mut s = serde_json::to_string_pretty(v).unwrap_or_default();
    s.push('\n');
    s
}

/// The text of `study.json`.
pub fn study_json(info: &StudyInfo) -> String {
    pretty(info)
}

/// The text of `summary.json`: `{"study": …, "summary": …}`.
pub fn summary_json(info: &StudyInfo, summary: &Summary) -> String {
    pretty(&serde_json::json!({ "study": info, "summary": summary }))
}

/// The text of `checkpoint.json`.
pub fn checkpoint_json(c: &CheckpointFile) -> String {
    pretty(c)
}

/// Reads a `checkpoint.json` text.
///
/// # Errors
/// Why it is not a checkpoint of this version (the caller adds the file).
pub fn parse_checkpoint(text: &str) -> Result<CheckpointFile, String> {
    let c: CheckpointFile =
        serde_json::from_str(text).map_err(|e| format!("not a study checkpoint: {e}"))?;
    if c.checkpoint.format != super::SWEEP_CHECKPOINT_FORMAT {
        return Err(format!(
            "checkpoint format {} is not supported (this version reads {})",
            c.checkpoint.format,
            super::SWEEP_CHECKPOINT_FORMAT
        ));
    }
    Ok(c)
}
