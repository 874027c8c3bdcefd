//! Files of a study (`rotorsync sweep`, `rotorsync merge`): `runs.csv`
//! (streamed, one line per run), `runs.parquet`, `summary.json`, plots
//! under `plots/` and `report.html`. Everything here is a function of the
//! study's [`StudyInfo`] and its rows in run order, so a merge of shards
//! writes exactly the files of the unsharded run; the only time-dependent
//! file, `timing.json`, is written by the commands.

use crate::error::{CliError, CliResult};
use crate::output::report::Report;
use parquet::basic::{Compression, LogicalType, Repetition, Type as PhysicalType};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use rotorsync::study::rows::LEAD;
use rotorsync::study::{Row, StudyInfo, Summary};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use rotorsync::study::rows::{header_line, row_line};

/// Reads the rows of `runs.csv` (the first `bytes` bytes, which end on a
/// line: what a checkpoint covers); errors name the file and line.
pub fn read_rows(path: &Path, info: &StudyInfo, bytes: Option<u64>) -> CliResult<Vec<Row>> {
    let bad = |why: String| CliError::Input(format!("{}: {why}", path.display()));
    let data = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let data = match bytes {
        Some(n) if (n as usize) <= data.len() => &data[..n as usize],
        Some(n) => {
            return Err(bad(format!(
                "{} bytes, fewer than the {n} its checkpoint covers",
                data.len()
            )));
        }
        None => &data[..],
    };
    rotorsync::study::rows::parse_rows(data, info).map_err(bad)
}

/// Writes `runs.csv` from rows (a merge; a sweep streams it).
pub fn write_csv(path: &Path, info: &StudyInfo, rows: &[Row]) -> CliResult<u64> {
    use std::io::Write;
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    let f = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(f);
    let mut n = 0u64;
    let h = header_line(info);
    w.write_all(&h).map_err(io)?;
    n += h.len() as u64;
    for r in rows {
        let l = row_line(r);
        w.write_all(&l).map_err(io)?;
        n += l.len() as u64;
    }
    w.flush().map_err(io)?;
    Ok(n)
}

/// Writes `runs.parquet`: the columns of `runs.csv`, typed (run, point,
/// replicate, seed INT64; parameters, t_end and metrics DOUBLE, metrics
/// nullable; status, agent, state, reason strings; success BOOLEAN), one
/// row group.
pub fn write_parquet(path: &Path, info: &StudyInfo, rows: &[Row]) -> CliResult {
    let other = |e: &dyn std::fmt::Display| CliError::Other(format!("{}: {e}", path.display()));
    let col = |name: &str, t: PhysicalType, rep: Repetition, logical: Option<LogicalType>| {
        Type::primitive_type_builder(name, t)
            .with_repetition(rep)
            .with_logical_type(logical)
            .build()
            .map(Arc::new)
    };
    let build = || -> parquet::errors::Result<Type> {
        let mut f = Vec::new();
        for n in LEAD {
            f.push(col(n, PhysicalType::INT64, Repetition::REQUIRED, None)?);
        }
        for p in &info.parameters {
            f.push(col(
                &p.path,
                PhysicalType::DOUBLE,
                Repetition::REQUIRED,
                None,
            )?);
        }
        let s = Some(LogicalType::String);
        f.push(col(
            "status",
            PhysicalType::BYTE_ARRAY,
            Repetition::REQUIRED,
            s.clone(),
        )?);
        f.push(col(
            "success",
            PhysicalType::BOOLEAN,
            Repetition::REQUIRED,
            None,
        )?);
        f.push(col(
            "t_end",
            PhysicalType::DOUBLE,
            Repetition::REQUIRED,
            None,
        )?);
        for n in ["agent", "state", "reason"] {
            f.push(col(
                n,
                PhysicalType::BYTE_ARRAY,
                Repetition::OPTIONAL,
                s.clone(),
            )?);
        }
        for m in &info.metrics {
            f.push(col(m, PhysicalType::DOUBLE, Repetition::OPTIONAL, None)?);
        }
        Type::group_type_builder("runs").with_fields(f).build()
    };
    let schema = build().map_err(|e| other(&e))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_created_by(format!("rotorsync {}", env!("CARGO_PKG_VERSION")))
        .build();
    let file = std::fs::File::create(path).map_err(|e| other(&e))?;
    let mut w = SerializedFileWriter::new(file, Arc::new(schema), Arc::new(props))
        .map_err(|e| other(&e))?;
    let np = info.parameters.len();
    let nm = info.metrics.len();
    let mut g = w.next_row_group().map_err(|e| other(&e))?;
    let mut k = 0usize;
    while let Some(mut c) = g.next_column().map_err(|e| other(&e))? {
        let res = if k < 4 {
            let v: Vec<i64> = rows
                .iter()
                .map(|r| match k {
                    0 => r.run as i64,
                    1 => r.point as i64,
                    2 => r.replicate as i64,
                    _ => r.seed as i64,
                })
                .collect();
            c.typed::<Int64Type>()
                .write_batch(&v, None, None)
                .map(|_| ())
        } else if k < 4 + np {
            let v: Vec<f64> = rows.iter().map(|r| r.values[k - 4]).collect();
            c.typed::<DoubleType>()
                .write_batch(&v, None, None)
                .map(|_| ())
        } else {
            let j = k - 4 - np;
            match j {
                0 => {
                    let v: Vec<ByteArray> = rows
                        .iter()
                        .map(|r| ByteArray::from(r.status.name()))
                        .collect();
                    c.typed::<ByteArrayType>()
                        .write_batch(&v, None, None)
                        .map(|_| ())
                }
                1 => {
                    let v: Vec<bool> = rows.iter().map(|r| r.success).collect();
                    c.typed::<BoolType>()
                        .write_batch(&v, None, None)
                        .map(|_| ())
                }
                2 => {
                    let v: Vec<f64> = rows.iter().map(|r| r.t_end).collect();
                    c.typed::<DoubleType>()
                        .write_batch(&v, None, None)
                        .map(|_| ())
                }
                3..=5 => {
                    let get = |r: &Row| match j {
                        3 => r.agent.clone(),
                        4 => r.state.clone(),
                        _ => r.reason.clone(),
                    };
                    let def: Vec<i16> = rows.iter().map(|r| i16::from(get(r).is_some())).collect();
                    let v: Vec<ByteArray> = rows
                        .iter()
                        .filter_map(|r| get(r).map(|s| ByteArray::from(s.as_str())))
                        .collect();
                    c.typed::<ByteArrayType>()
                        .write_batch(&v, Some(&def), None)
                        .map(|_| ())
                }
                _ => {
                    let m = j - 6;
                    debug_assert!(m < nm);
                    let val = |r: &Row| r.metrics[m].filter(|v| v.is_finite());
                    let def: Vec<i16> = rows.iter().map(|r| i16::from(val(r).is_some())).collect();
                    let v: Vec<f64> = rows.iter().filter_map(val).collect();
                    c.typed::<DoubleType>()
                        .write_batch(&v, Some(&def), None)
                        .map(|_| ())
                }
            }
        };
        res.map_err(|e| other(&e))?;
        c.close().map_err(|e| other(&e))?;
        k += 1;
    }
    g.close().map_err(|e| other(&e))?;
    w.close().map_err(|e| other(&e))?;
    Ok(())
}

/// Writes `runs.parquet`, `summary.json`, the plots and `report.html` of
/// the rows (in run order) into `dir`; returns the summary.
pub fn write_results(dir: &Path, info: &StudyInfo, rows: &[Row]) -> CliResult<Summary> {
    write_parquet(&dir.join("runs.parquet"), info, rows)?;
    let summary = Summary::of(info, rows);
    let p = dir.join("summary.json");
    std::fs::write(&p, rotorsync::study::rows::summary_json(info, &summary))
        .map_err(|e| CliError::Other(format!("{}: {e}", p.display())))?;
    let plots = super::study_plot::write_all(&dir.join("plots"), info, rows, &summary)
        .map_err(|e| CliError::Other(format!("{e:#}")))?;
    let report = report(info, &summary, &plots, dir);
    let p = dir.join("report.html");
    std::fs::write(&p, report.to_html())
        .map_err(|e| CliError::Other(format!("{}: {e}", p.display())))?;
    Ok(summary)
}

fn cell(v: Option<f64>) -> String {
    match v {
        Some(v) => format!("{v:.6}"),
        None => "–".into(),
    }
}

/// The report: what was run, the outcome counts, the statistics table, the
/// divergences and every figure.
fn report(info: &StudyInfo, s: &Summary, plots: &[(PathBuf, String)], dir: &Path) -> Report {
    let mut r = Report::new(format!("Study {}", info.name));
    if !info.description.is_empty() {
        r.paragraph(info.description.clone());
    }
    r.paragraph(format!(
        "Base scenario `{}`; {} design, {} points × {} replicate(s) = {} runs; seed {} ({} seeds); fingerprint {}.",
        info.scenario,
        info.design,
        info.points,
        info.replicates,
        info.runs,
        info.seed,
        match info.seeds {
            rotorsync::study::SeedMode::PerRun => "per-run",
            rotorsync::study::SeedMode::PerReplicate => "per-replicate",
        },
        info.fingerprint
    ));
    let params: Vec<Vec<String>> = info
        .parameters
        .iter()
        .map(|p| {
            vec![
                p.path.clone(),
                p.axis.as_ref().map_or("drawn by the design".into(), |a| {
                    a.iter()
                        .map(|v| format!("{v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                }),
            ]
        })
        .collect();
    if !params.is_empty() {
        r.heading(2, "Parameters");
        r.table(vec!["path".into(), "values".into()], params);
    }
    r.heading(2, "Outcome");
    r.paragraph(format!(
        "{} runs: {} reached t_final, {} diverged, {} invalid; {} met the success criterion (rate {}).",
        s.runs,
        s.ok,
        s.diverged,
        s.invalid,
        s.successes,
        s.success_rate.map_or("–".into(), |v| format!("{:.1} %", 100.0 * v))
    ));
    if !s.divergences.by_agent_state.is_empty() {
        r.table(
            vec!["agent.state".into(), "divergences".into()],
            s.divergences
                .by_agent_state
                .iter()
                .map(|(k, v)| vec![k.clone(), v.to_string()])
                .collect(),
        );
    }
    r.heading(2, "Statistics");
    r.paragraph(
        "Over the runs where the metric is a number; sd is the sample standard deviation; percentiles by linear interpolation (type 7).",
    );
    r.table(
        [
            "metric", "count", "missing", "mean", "sd", "min", "p5", "p25", "p50", "p75", "p95",
            "max",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        s.metrics
            .iter()
            .map(|m| {
                let t = &m.stats;
                vec![
                    m.metric.clone(),
                    t.count.to_string(),
                    t.missing.to_string(),
                    cell(t.mean),
                    cell(t.sd),
                    cell(t.min),
                    cell(t.p5),
                    cell(t.p25),
                    cell(t.p50),
                    cell(t.p75),
                    cell(t.p95),
                    cell(t.max),
                ]
            })
            .collect(),
    );
    measured_against_predicted(&mut r, info, s);
    if !plots.is_empty() {
        r.heading(2, "Figures");
        for (p, caption) in plots {
            let rel = p.strip_prefix(dir).unwrap_or(p);
            r.image(rel.to_string_lossy().into_owned(), caption.clone());
        }
    }
    r
}

/// For each measured `consensus.<channel>.time` collected beside its
/// `predicted.<channel>.time`, per design point of a grid: the measured
/// median over the replicates, the prediction and their ratio.
fn measured_against_predicted(r: &mut Report, info: &StudyInfo, s: &Summary) {
    let pairs: Vec<(usize, usize)> = (0..info.metrics.len())
        .filter_map(|k| Some((k, super::study_plot::predicted_companion(info, k)?)))
        .collect();
    if pairs.is_empty() || s.points.is_empty() {
        return;
    }
    r.heading(2, "Measured against predicted");
    r.paragraph(
        "The prediction is of the linear, unsaturated dynamics: 4/σ, the 2 % settling time of the \
         slowest mode λ_min of the graph at t = 0, for the first follower's gains (what `rotorsync \
         check` prints). Saturated commands (thrust limits, `saturation`), delays and losses are not \
         in it; and a consensus time is measured to the tolerance (by default 5 % of the initial \
         spread), which a pure slowest mode reaches at about ln 20/σ ≈ 0.75 × 4/σ.",
    );
    let mut header: Vec<String> = info.parameters.iter().map(|p| p.path.clone()).collect();
    for &(k, j) in &pairs {
        header.push(format!("{} (median)", info.metrics[k]));
        header.push(info.metrics[j].clone());
        header.push("measured / predicted".into());
    }
    let rows = s
        .points
        .iter()
        .map(|p| {
            let mut row: Vec<String> = p.values.iter().map(|v| format!("{v}")).collect();
            for &(k, j) in &pairs {
                let (m, q) = (p.metrics[k].stats.p50, p.metrics[j].stats.p50);
                row.push(cell(m));
                row.push(cell(q));
                row.push(match (m, q) {
                    (Some(m), Some(q)) if q > 0.0 => format!("{:.3}", m / q),
                    _ => "–".into(),
                });
            }
            row
        })
        .collect();
    r.table(header, rows);
}
