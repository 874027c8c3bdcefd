//! `rotorsync run`, `check` and `--help` on the shipped scenarios.

use assert_cmd::Command;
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

/// Header and rows of a trace.csv.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| {
                    v.parse::<f64>()
                        .unwrap_or_else(|_| panic!("bad number `{v}`"))
                })
                .collect()
        })
        .collect();
    for r in &rows {
        assert_eq!(r.len(), header.len());
    }
    (header, rows)
}

fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    rows.iter().map(|r| r[i]).collect()
}

#[test]
fn run_hover_writes_trace_and_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("hover");
    let o = rotorsync()
        .arg("run")
        .arg(repo("scenarios/examples/hover.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert!(
        stdout.contains("hover") && stdout.contains("5000 steps"),
        "{stdout}"
    );

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "dt",
        "t_final",
        "steps",
        "agents",
        "wall_time_s",
        "agent_steps_per_s",
        "status",
    ] {
        assert!(
            summary.get(key).is_some(),
            "summary lacks `{key}`: {summary}"
        );
    }
    assert_eq!(summary["scenario"], "hover");
    assert_eq!(summary["status"], "ok");
    assert_eq!(summary["dt"].as_f64(), Some(0.001));
    assert_eq!(summary["t_final"].as_f64(), Some(5.0));
    assert_eq!(summary["steps"], 5000);
    assert_eq!(summary["agents"], serde_json::json!(["Q"]));
    assert!(summary["wall_time_s"].as_f64().unwrap() >= 0.0);
    assert!(summary["agent_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(summary["failure"].is_null());

    // trace.csv: record_every = 0.01 s over 5 s → 501 rows, and the agent hovers.
    let (header, rows) = read_csv(&out.join("trace.csv"));
    assert_eq!(header[0], "t");
    assert_eq!(header.len(), 1 + 25);
    assert_eq!(rows.len(), 501);
    assert_eq!(rows[0][0], 0.0);
    assert!((rows[500][0] - 5.0).abs() < 1e-9);
    let z = column(&header, &rows, "Q.z");
    // 9.45684 N is m·g of Table 2 to the last printed digit: z stays at −1.
    assert!(z.iter().all(|z| (z + 1.0).abs() < 1e-6), "z drifted");
}

#[test]
fn run_without_trace_writes_only_the_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    rotorsync()
        .arg("run")
        .arg(repo("scenarios/examples/free_fall.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--no-trace")
        .assert()
        .success();
    assert!(out.join("summary.json").is_file());
    assert!(!out.join("trace.csv").exists());
}

#[test]
fn run_rotor_schedule_example_follows_a14() {
    // Rotor speeds with a motor lag of 20 ms; between t = 1 s and 2 s rotors
    // 2 and 4 spin faster: τ_z = d (Ω2² + Ω4² − Ω1² − Ω3²) > 0, so ψ grows.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rs");
    rotorsync()
        .arg("run")
        .arg(repo("scenarios/examples/rotor_schedule.toml"))
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let (h, rows) = read_csv(&out.join("trace.csv"));
    let t = column(&h, &rows, "t");
    let psi = column(&h, &rows, "Q.psi");
    let o2 = column(&h, &rows, "Q.omega2");
    let o1 = column(&h, &rows, "Q.omega1");
    let at = |x: f64| t.iter().position(|v| (v - x).abs() < 1e-9).unwrap();
    // Hover speeds reached after 50 lag constants.
    assert!((o1[at(1.0)] - 175.7).abs() < 1e-6);
    // Manoeuvre: the lagged speeds settle at the commands well before t = 2 s.
    assert!((o2[at(1.9)] - 181.3).abs() < 1e-6 && (o1[at(1.9)] - 170.0).abs() < 1e-6);
    assert!(psi[at(1.0)].abs() < 1e-9);
    assert!(psi[at(2.0)] > psi[at(1.5)] && psi[at(1.5)] > 0.0);
    // After the yaw torque stops, ψ̇ = r stays (no yaw damping in Eq. (1)).
    let r = column(&h, &rows, "Q.r");
    assert!(r[at(2.9)] > 0.0 && (r[at(2.9)] - r[at(2.5)]).abs() < 1e-6);
}

#[test]
fn check_prints_laplacian_and_consensus_modes() {
    let o = rotorsync()
        .arg("check")
        .arg(repo("scenarios/paper/consensus.toml"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(s.contains("scenario `consensus` is valid"), "{s}");
    assert!(s.contains("Laplacian"), "{s}");
    // Figure 7: F1 and F2 both hear L and each other: rows [−1 2 −1], [−1 −1 2].
    let lap = &s[s.find("Laplacian").unwrap()..];
    let row = |id: &str| {
        lap.lines()
            .find(|l| l.trim_start().starts_with(id) && l.contains('['))
            .unwrap_or_else(|| panic!("no Laplacian row for {id}:\n{s}"))
            .to_string()
    };
    let nums = |l: &str| -> Vec<f64> {
        let inner = &l[l.find('[').unwrap() + 1..l.find(']').unwrap()];
        inner
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect()
    };
    assert_eq!(nums(&row("F1")), vec![-1.0, 2.0, -1.0]);
    assert_eq!(nums(&row("F2")), vec![-1.0, -1.0, 2.0]);
    // Reduced Laplacian eigenvalues λ = 1 and 3, each with its predicted modes.
    assert!(s.contains("λ = {1.0000, 3.0000}"), "{s}");
    for ch in ["x", "y", "altitude", "psi"] {
        assert!(
            s.lines()
                .any(|l| l.trim_start().starts_with(ch) && l.contains("roots of")),
            "no mode prediction for {ch}"
        );
    }
    let l1 = s.lines().filter(|l| l.contains("λ = 1.0000 ")).count();
    let l3 = s.lines().filter(|l| l.contains("λ = 3.0000 ")).count();
    assert_eq!((l1, l3), (4, 4), "{s}");
    assert!(!s.contains("UNSTABLE"));
}

#[test]
fn help_works_for_every_subcommand() {
    let o = rotorsync().arg("--help").output().unwrap();
    assert!(o.status.success());
    let top = String::from_utf8(o.stdout).unwrap();
    for sub in ["run", "check", "reproduce", "tune"] {
        assert!(top.contains(sub), "top-level help lacks {sub}");
        for flag in ["--help", "-h"] {
            let o = rotorsync().arg(sub).arg(flag).output().unwrap();
            assert!(o.status.success(), "{sub} {flag}");
            let s = String::from_utf8(o.stdout).unwrap();
            assert!(s.contains(&format!("Usage: rotorsync {sub}")), "{sub}: {s}");
        }
        let o = rotorsync().arg("help").arg(sub).output().unwrap();
        assert!(o.status.success(), "help {sub}");
    }
}

#[test]
fn run_streams_a_selected_trace() {
    let tmp = tempfile::tempdir().unwrap();
    let (all, part) = (tmp.path().join("all"), tmp.path().join("part"));
    let scenario = repo("scenarios/paper/consensus.toml");
    rotorsync()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&all)
        .assert()
        .success();
    rotorsync()
        .arg("run")
        .arg(&scenario)
        .args(["--trace-agents", "F1,L", "--trace-columns", "x,psi_ref"])
        .args(["--trace-every", "10", "--out"])
        .arg(&part)
        .assert()
        .success();
    let (h_all, r_all) = read_csv(&all.join("trace.csv"));
    let (h, r) = read_csv(&part.join("trace.csv"));
    assert_eq!(h, ["t", "F1.x", "F1.psi_ref", "L.x", "L.psi_ref"]);
    // One row in ten, and the final row.
    let want: Vec<usize> = (0..r_all.len())
        .step_by(10)
        .chain(std::iter::once(r_all.len() - 1))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert_eq!(r.len(), want.len());
    for name in &h {
        let full = column(&h_all, &r_all, name);
        let sel = column(&h, &r, name);
        let picked: Vec<f64> = want.iter().map(|&k| full[k]).collect();
        assert_eq!(
            sel.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            picked.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{name}"
        );
    }
    // The summary does not depend on the trace selection.
    assert_eq!(summary_less_timing(&all), summary_less_timing(&part));
}

#[test]
fn run_refuses_a_bad_trace_selection_before_running() {
    for (flag, value, says) in [
        (
            "--trace-agents",
            "L,nobody",
            "--trace-agents: no agent `nobody`",
        ),
        (
            "--trace-columns",
            "x,speed",
            "--trace-columns: no trace column `speed`",
        ),
        ("--trace-every", "0", "--trace-every: the record period"),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("o");
        let o = rotorsync()
            .arg("run")
            .arg(repo("scenarios/paper/consensus.toml"))
            .args([flag, value, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{flag}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{flag}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!out.exists(), "{flag}: output written before the refusal");
    }
}

#[test]
fn reproduce_tuning_reports_the_printed_opi_as_differing() {
    let tmp = tempfile::tempdir().unwrap();
    let o = rotorsync()
        .args(["reproduce", "--only", "tuning", "--no-tune", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("6 claims: 1 hold, 5 differ from the paper's printed figures, 0 fail"),
        "{err}"
    );
    let md = std::fs::read_to_string(tmp.path().join("report.md")).unwrap();
    let claim = format!(
        "| the Table 7 gains give OPI = {} (Table 8) |",
        rotorsync::paper::TUNING_CASE_OPI
    );
    let opi_row = md.lines().find(|l| l.starts_with(&claim)).expect("OPI row");
    assert!(opi_row.contains("OPI = 0.494230"), "{opi_row}");
    assert!(opi_row.contains("≠ differs<br>"), "{opi_row}");
    assert!(opi_row.contains("cannot be matched"), "{opi_row}");
    assert!(!opi_row.contains("holds"), "{opi_row}");
    assert!(md.contains("Summary: 6 claims: 1 hold, 5 differ"));
    let html = std::fs::read_to_string(tmp.path().join("report.html")).unwrap();
    assert!(html.contains("<td class=\"differs\">≠ differs<br>Table 8&#39;s altitude IAE"));
}

/// Issue 11, item 7: `reproduce`'s section beyond the paper. The runs below
/// and above the binding delay margin behave as predicted (every row of
/// that table holds), the paper's claims are judged again per condition,
/// and the figures and per-condition files are written.
#[test]
fn reproduce_links_section_judges_the_margin_and_the_imperfect_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let o = rotorsync()
        .args(["reproduce", "--only", "links", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(tmp.path().join("report.md")).unwrap();
    assert!(md.contains("## Beyond the paper: delays, packet loss"));
    assert!(md.contains(
        "under the uniform model the paper's gains tolerate only 1.1622 ms of delay in altitude"
    ));
    let margin_rows: Vec<&str> = md
        .lines()
        .filter(|l| l.contains("latency") && l.contains("period(s) of"))
        .collect();
    assert_eq!(margin_rows.len(), 5, "{margin_rows:#?}");
    for r in &margin_rows {
        assert!(r.ends_with("| ✔ holds |"), "{r}");
    }
    assert!(margin_rows.iter().any(|r| r.contains("| converges |")));
    assert!(
        margin_rows
            .iter()
            .any(|r| r.contains("| does not converge |"))
    );
    // The ideal row meets every claim of each experiment; the 10 Hz GPS row
    // diverges.
    for exp in ["4.1 Consensus", "4.3 Ramp"] {
        let verdict = md
            .lines()
            .find(|l| l.starts_with(&format!("Verdict for {exp}")))
            .expect("verdict paragraph");
        assert!(
            verdict.contains("holds under ideal links and sensors (the paper)"),
            "{verdict}"
        );
    }
    let gps = md
        .lines()
        .find(|l| l.starts_with("| GPS-grade position and velocity"))
        .expect("GPS row");
    assert!(gps.contains("diverged at t ="), "{gps}");
    for f in [
        "links/uniform_margin.png",
        "links/loss.png",
        "links/broadcast.png",
        "links/consensus-00/summary.json",
        "links/ramp-05/scenario.toml",
    ] {
        assert!(tmp.path().join(f).is_file(), "{f}");
    }
    // A lossy row's summary has the achieved loss rate near the configured 30 %.
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("links/consensus-05/summary.json")).unwrap(),
    )
    .unwrap();
    let rate = s["metrics"]["network"]["loss_rate"].as_f64().unwrap();
    assert!((rate - 0.3).abs() < 0.02, "{rate}");
}
