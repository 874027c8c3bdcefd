//! `rotorsync run --trace-format parquet`: `trace.parquet`, read back with
//! the parquet crate, holds exactly the values of `trace.csv` (long layout:
//! one row per time and agent), for the whole trace and for selections, over
//! several row groups, and after a divergence.

use assert_cmd::Command;
use parquet::column::reader::get_typed_column_reader;
use parquet::data_type::{ByteArrayType, DoubleType};
use parquet::file::reader::{FileReader, SerializedFileReader};
use std::path::{Path, PathBuf};

use crate::common;
use common::summary_less_timing;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../")
        .join(rel)
}

fn rotorsync() -> Command {
    Command::cargo_bin("rotorsync").expect("binary built")
}

/// Runs `rotorsync run SCENARIO ARGS… --out OUT`, expecting exit `code`.
fn run(scenario: &Path, out: &Path, args: &[&str], code: i32) {
    let o = rotorsync()
        .arg("run")
        .arg(scenario)
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(code),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Header and rows of a trace.csv (Rust's `{}` of an f64 parses back to the
/// same bits; `NaN` parses to a NaN).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    assert!(rows.iter().all(|r| r.len() == header.len()));
    (header, rows)
}

/// A trace.parquet read back column by column.
struct Long {
    /// Column names, in file order.
    names: Vec<String>,
    /// The `agent` column.
    agent: Vec<String>,
    /// The DOUBLE columns by name (`t` and the quantities).
    doubles: std::collections::HashMap<String, Vec<f64>>,
    /// Rows per row group.
    groups: Vec<usize>,
    /// The `rotorsync.agents` key-value metadata.
    agents_meta: Vec<String>,
}

fn read_parquet(path: &Path) -> Long {
    let reader = SerializedFileReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let meta = reader.metadata().file_metadata();
    let names: Vec<String> = (meta.schema_descr().columns().iter())
        .map(|c| c.name().to_string())
        .collect();
    let kv = meta.key_value_metadata().expect("key-value metadata");
    let agents = kv.iter().find(|k| k.key == "rotorsync.agents").unwrap();
    let agents_meta = serde_json::from_str(agents.value.as_deref().unwrap()).unwrap();
    let mut long = Long {
        names: names.clone(),
        agent: Vec::new(),
        doubles: Default::default(),
        groups: Vec::new(),
        agents_meta,
    };
    for g in 0..reader.num_row_groups() {
        let group = reader.get_row_group(g).unwrap();
        let n = group.metadata().num_rows() as usize;
        long.groups.push(n);
        for (i, name) in names.iter().enumerate() {
            let col = group.get_column_reader(i).unwrap();
            if name == "agent" {
                let mut values = Vec::new();
                let mut r = get_typed_column_reader::<ByteArrayType>(col);
                assert_eq!(r.read_records(n, None, None, &mut values).unwrap().0, n);
                (long.agent).extend(values.iter().map(|b| b.as_utf8().unwrap().to_string()));
            } else {
                let values = long.doubles.entry(name.clone()).or_default();
                let mut r = get_typed_column_reader::<DoubleType>(col);
                assert_eq!(r.read_records(n, None, None, values).unwrap().0, n);
            }
        }
    }
    long
}

/// Same bits, or both NaN.
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Asserts that `long` holds exactly the CSV's values: for each CSV row and
/// each agent of its header (in header order) one row of `long`, in that
/// order, with the CSV's `t` and the agent's columns in header order.
/// Returns the number of rows compared.
fn assert_same_as_csv(csv: &Path, long: &Long) -> usize {
    let (header, rows) = read_csv(csv);
    // The header's agents and, per agent, its columns, in order.
    let mut agents: Vec<(String, Vec<(String, usize)>)> = Vec::new();
    for (i, h) in header.iter().enumerate().skip(1) {
        let (id, col) = h.rsplit_once('.').unwrap();
        match agents.last_mut() {
            Some((last, cols)) if last == id => cols.push((col.to_string(), i)),
            _ => agents.push((id.to_string(), vec![(col.to_string(), i)])),
        }
    }
    let quantities: Vec<&str> = agents[0].1.iter().map(|(c, _)| c.as_str()).collect();
    let mut want_names = vec!["t", "agent"];
    want_names.extend(&quantities);
    assert_eq!(long.names, want_names);
    let ids: Vec<&str> = agents.iter().map(|(id, _)| id.as_str()).collect();
    assert_eq!(long.agents_meta, ids);
    let n = rows.len() * agents.len();
    assert_eq!(long.agent.len(), n);
    assert_eq!(long.groups.iter().sum::<usize>(), n);
    let t = &long.doubles["t"];
    for (k, row) in rows.iter().enumerate() {
        for (a, (id, cols)) in agents.iter().enumerate() {
            let j = k * agents.len() + a;
            assert_eq!(&long.agent[j], id, "row {j}");
            assert_eq!(t[j].to_bits(), row[0].to_bits(), "row {j}: t");
            let names: Vec<&str> = cols.iter().map(|(c, _)| c.as_str()).collect();
            assert_eq!(names, quantities, "{id}");
            for (c, i) in cols {
                let (got, want) = (long.doubles[c][j], row[*i]);
                assert!(
                    same(got, want),
                    "row {j} ({id}, t = {}): {c} = {got} vs {want}",
                    row[0]
                );
            }
        }
    }
    n
}

#[test]
fn parquet_trace_holds_the_csv_values() {
    let tmp = tempfile::tempdir().unwrap();
    let (csv, pq) = (tmp.path().join("csv"), tmp.path().join("pq"));
    let scenario = repo("scenarios/examples/swarm_grid.toml");
    run(&scenario, &csv, &[], 0);
    run(&scenario, &pq, &["--trace-format", "parquet"], 0);
    assert!(!pq.join("trace.csv").exists());
    let long = read_parquet(&pq.join("trace.parquet"));
    // 601 rows of 25 agents, all 25 quantities.
    assert_eq!(assert_same_as_csv(&csv.join("trace.csv"), &long), 601 * 25);
    assert_eq!(long.names.len(), 27);
    // The summary does not depend on the trace format.
    assert_eq!(summary_less_timing(&csv), summary_less_timing(&pq));
}

#[test]
fn parquet_trace_follows_the_selection() {
    let tmp = tempfile::tempdir().unwrap();
    let (csv, pq) = (tmp.path().join("csv"), tmp.path().join("pq"));
    let scenario = repo("scenarios/examples/swarm_grid.toml");
    let sel = [
        "--trace-agents",
        "F10,L,F3",
        "--trace-columns",
        "altitude,x,psi_ref,omega2",
        "--trace-every",
        "7",
    ];
    run(&scenario, &csv, &sel, 0);
    run(
        &scenario,
        &pq,
        &[&sel[..], &["--trace-format", "parquet"]].concat(),
        0,
    );
    let long = read_parquet(&pq.join("trace.parquet"));
    assert_eq!(
        long.names,
        ["t", "agent", "altitude", "x", "psi_ref", "omega2"]
    );
    assert_eq!(long.agents_meta, ["F10", "L", "F3"]);
    // 601 rows, one in 7 and the last: 0, 7, …, 595, 600.
    assert_eq!(assert_same_as_csv(&csv.join("trace.csv"), &long), 87 * 3);
}

#[test]
fn parquet_trace_spans_several_row_groups_in_order() {
    // swarm_grid traced at every step for 30 s: 30 001 rows of 25 agents,
    // one quantity: 750 025 long rows of 3 values, ⌈750 025 / ⌊2²⁰/3⌋⌉ = 3
    // row groups.
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo("scenarios/examples/swarm_grid.toml")).unwrap();
    let text = text
        .replace("t_final = 60.0", "t_final = 30.0")
        .replace("record_every = 0.1", "record_every = 0.001")
        .replace("settle_time = 50.0", "settle_time = 20.0");
    let scenario = tmp.path().join("long.toml");
    std::fs::write(&scenario, text).unwrap();
    let (csv, pq) = (tmp.path().join("csv"), tmp.path().join("pq"));
    let sel = ["--trace-columns", "x"];
    run(&scenario, &csv, &sel, 0);
    run(
        &scenario,
        &pq,
        &[&sel[..], &["--trace-format", "parquet"]].concat(),
        0,
    );
    let long = read_parquet(&pq.join("trace.parquet"));
    let per_group = (1 << 20) / 3;
    assert_eq!(long.groups, [per_group, per_group, 750_025 - 2 * per_group]);
    assert_eq!(assert_same_as_csv(&csv.join("trace.csv"), &long), 750_025);
    // Times never decrease, across the row-group boundaries too.
    assert!(long.doubles["t"].windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn parquet_trace_is_complete_after_a_divergence() {
    let tmp = tempfile::tempdir().unwrap();
    let (csv, pq) = (tmp.path().join("csv"), tmp.path().join("pq"));
    let scenario = repo("crates/rotorsync-cli/tests/fixtures/diverges.toml");
    run(&scenario, &csv, &[], 3);
    run(&scenario, &pq, &["--trace-format", "parquet"], 3);
    // t = 0, 0.01, …, 0.16, then the last good state at 0.163.
    let long = read_parquet(&pq.join("trace.parquet"));
    assert_eq!(assert_same_as_csv(&csv.join("trace.csv"), &long), 18);
    assert_eq!(long.doubles["t"].last(), Some(&0.163));
}

#[test]
fn parquet_write_error_is_one_line_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    // A folder where the file should go: it cannot be created.
    std::fs::create_dir_all(out.join("trace.parquet")).unwrap();
    let o = rotorsync()
        .arg("run")
        .arg(repo("scenarios/examples/hover.toml"))
        .args(["--trace-format", "parquet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("trace.parquet"), "{stderr}");
    assert!(!out.join("summary.json").exists());
}

#[cfg(target_os = "linux")]
#[test]
fn parquet_write_error_during_the_run_is_one_line_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    std::fs::create_dir_all(&out).unwrap();
    // Every write fails (ENOSPC) once the first row group is flushed.
    std::os::unix::fs::symlink("/dev/full", out.join("trace.parquet")).unwrap();
    let o = rotorsync()
        .arg("run")
        .arg(repo("scenarios/examples/hover.toml"))
        .args(["--trace-format", "parquet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("trace.parquet"), "{stderr}");
    assert!(stderr.contains("No space left"), "{stderr}");
}

#[test]
fn unknown_trace_format_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let o = rotorsync()
        .arg("run")
        .arg(repo("scenarios/examples/hover.toml"))
        .args(["--trace-format", "arrow", "--out"])
        .arg(tmp.path().join("o"))
        .output()
        .unwrap();
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--trace-format") && stderr.contains("parquet"),
        "{stderr}"
    );
}
