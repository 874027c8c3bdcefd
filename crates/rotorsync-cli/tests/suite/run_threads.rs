//! `rotorsync run --threads N` (issue 10, item 5): on a 200-agent swarm
//! (the parallel path), `--threads 1` and `--threads 2` write byte-identical
//! trace.csv and summary.json (less the two wall-clock fields), also when
//! the run diverges (exit 3, same failure); `--threads 0` is refused.

use crate::swarm;

use assert_cmd::Command;
use std::path::Path;
use swarm::Swarm;

use crate::common;
use common::summary_less_timing;

fn rotorsync() -> Command {
    Command::cargo_bin("rotorsync").expect("binary built")
}

/// Runs `file` on `threads` threads into `out`; exit code and stdout.
fn run(file: &Path, out: &Path, threads: &str) -> (i32, String) {
    let o = rotorsync()
        .arg("run")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(["--threads", threads])
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

fn compare(sw: &Swarm, expect_code: i32) -> serde_json::Value {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("swarm.toml");
    std::fs::write(&file, sw.toml()).unwrap();
    let (a, b) = (tmp.path().join("one"), tmp.path().join("two"));
    let (code1, out1) = run(&file, &a, "1");
    let (code2, out2) = run(&file, &b, "2");
    assert_eq!((code1, code2), (expect_code, expect_code), "{out1}\n{out2}");
    assert!(out1.contains("1 thread)"), "{out1}");
    assert!(out2.contains("2 threads)"), "{out2}");
    let (t1, t2) = (
        std::fs::read(a.join("trace.csv")).unwrap(),
        std::fs::read(b.join("trace.csv")).unwrap(),
    );
    assert!(t1.len() > 100_000, "trace of {} bytes", t1.len());
    assert!(t1 == t2, "trace.csv differs between 1 and 2 threads");
    let (s1, s2) = (summary_less_timing(&a), summary_less_timing(&b));
    assert_eq!(s1, s2, "summary.json differs between 1 and 2 threads");
    s1
}

#[test]
fn one_and_two_threads_write_identical_outputs() {
    let s = compare(
        &Swarm {
            t_final: 0.2,
            record_every: 0.002,
            ..Swarm::default()
        },
        0,
    );
    assert_eq!(s["status"], "ok");
    assert_eq!(s["agents"].as_array().unwrap().len(), 200);
}

#[test]
fn one_and_two_threads_write_identical_outputs_when_the_run_diverges() {
    let s = compare(
        &Swarm {
            t_final: 0.1,
            record_every: 0.005,
            runaways: vec![120, 121, 150],
            ..Swarm::default()
        },
        3,
    );
    assert_eq!(s["failure"]["agent"], "F120", "{s}");
    assert_eq!(s["failure"]["state"], "x", "{s}");
}

#[test]
fn zero_threads_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("swarm.toml");
    std::fs::write(&file, Swarm::default().toml()).unwrap();
    let o = rotorsync()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(tmp.path().join("o"))
        .args(["--threads", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--threads"), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
}

#[test]
fn help_documents_threads() {
    let o = rotorsync().args(["run", "--help"]).output().unwrap();
    let h = String::from_utf8_lossy(&o.stdout);
    assert!(h.contains("--threads"), "{h}");
    assert!(h.contains("default: all cores"), "{h}");
}
