//! Bad input gives exit code 2 and exactly one line on stderr,
//! `error: FILE: field `path`: reason`, never a panic; divergence gives exit
//! code 3 with the outputs written up to there.
//!
//! The bad scenarios live in `tests/fixtures/` (one file per class, each with
//! a comment saying what is wrong).

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn rotorsync() -> Command {
    let mut c = Command::cargo_bin("rotorsync").expect("binary built");
    // A panic would print a backtrace: make it visible to the checks below.
    c.env("RUST_BACKTRACE", "1");
    c
}

/// Checks one stderr text: a single line `error: …` with the path and every needle.
fn check_one_line(stderr: &str, path: &Path, needles: &[&str], what: &str) {
    assert!(
        stderr.ends_with('\n') && stderr.lines().count() == 1,
        "{what}: stderr is not exactly one line:\n{stderr}"
    );
    let line = stderr.trim_end_matches('\n');
    assert!(line.starts_with("error: "), "{what}: {line}");
    let p = path.display().to_string();
    assert!(line.contains(&p), "{what}: path `{p}` missing in: {line}");
    for n in needles {
        assert!(line.contains(n), "{what}: `{n}` missing in: {line}");
    }
    for bad in ["panicked", "backtrace", "RUST_BACKTRACE", "stack"] {
        assert!(!line.contains(bad), "{what}: {line}");
    }
}

/// `check FILE` and `run FILE --out DIR` both refuse the file with exit code
/// 2 and one line naming the file, the field and a reason; `run` writes nothing.
/// Returns the line.
fn expect_input_error(path: &Path, needles: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("out");
    let mut line = String::new();
    for cmd in ["check", "run"] {
        let mut c = rotorsync();
        c.arg(cmd).arg(path);
        if cmd == "run" {
            c.arg("--out").arg(&out_dir);
        }
        let o = c.output().unwrap();
        let stderr = String::from_utf8(o.stderr).unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{cmd} {}: exit code {:?}, stderr: {stderr}",
            path.display(),
            o.status.code()
        );
        assert!(o.stdout.is_empty(), "{cmd}: stdout not empty");
        check_one_line(&stderr, path, needles, cmd);
        if cmd == "run" {
            assert!(
                !out_dir.exists(),
                "run wrote {} for bad input",
                out_dir.display()
            );
        }
        line = stderr;
    }
    line
}

#[test]
fn missing_file() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("no_such_scenario.toml");
    expect_input_error(&path, &["cannot read"]);
}

#[test]
fn toml_syntax_error_has_line_and_column() {
    expect_input_error(&fixture("syntax_error.toml"), &["line 5, column 16", "="]);
}

#[test]
fn unknown_top_level_key() {
    expect_input_error(
        &fixture("unknown_top_key.toml"),
        &["`integrater`", "unknown field"],
    );
}

#[test]
fn unknown_key_in_sim() {
    expect_input_error(
        &fixture("unknown_sim_key.toml"),
        &["`sim.t_end`", "unknown field"],
    );
}

#[test]
fn unknown_key_in_agent() {
    expect_input_error(
        &fixture("unknown_agent_key.toml"),
        &["`agents[0].mass`", "unknown field"],
    );
}

#[test]
fn misspelt_initial_state() {
    expect_input_error(
        &fixture("unknown_initial_state.toml"),
        &["`agents[0].initial.thetta`", "unknown state", "theta"],
    );
}

#[test]
fn wrong_type() {
    expect_input_error(
        &fixture("wrong_type.toml"),
        &["`sim.dt`", "invalid type", "fast"],
    );
}

#[test]
fn non_positive_mass() {
    expect_input_error(
        &fixture("zero_mass.toml"),
        &["`agents[0].vehicle.m`", "positive"],
    );
}

#[test]
fn non_positive_inertia() {
    expect_input_error(
        &fixture("negative_inertia.toml"),
        &["`vehicle.Iyy`", "positive"],
    );
}

#[test]
fn non_positive_dt() {
    expect_input_error(&fixture("zero_dt.toml"), &["`sim.dt`", "positive"]);
    // Also a negative one, from a temporary file.
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("negative dt.toml");
    std::fs::write(
        &p,
        "[sim]\ndt = -0.001\nt_final = 1.0\n[[agents]]\nid = \"Q\"\n",
    )
    .unwrap();
    expect_input_error(&p, &["`sim.dt`", "positive", "-0.001"]);
}

#[test]
fn t_final_below_dt() {
    expect_input_error(
        &fixture("t_final_below_dt.toml"),
        &["`sim.t_final`", "at least dt"],
    );
}

#[test]
fn empty_file() {
    // No field exists yet: the message names what is needed.
    expect_input_error(&fixture("empty.toml"), &["empty", "[sim]", "[[agents]]"]);
    // Whitespace and comments only count as empty too.
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("blank.toml");
    std::fs::write(&p, "\n   \n# nothing here\n").unwrap();
    expect_input_error(&p, &["empty", "[sim]"]);
}

#[test]
fn no_agents() {
    expect_input_error(&fixture("no_agents.toml"), &["`agents`", "no agents"]);
}

#[test]
fn agent_id_used_twice() {
    expect_input_error(
        &fixture("duplicate_id.toml"),
        &["`agents[2].id`", "`Q`", "twice"],
    );
}

#[test]
fn disturbance_naming_no_agent() {
    expect_input_error(
        &fixture("disturbance_unknown_agent.toml"),
        &["`disturbances[0].agent`", "`Z`"],
    );
}

#[test]
fn schedule_not_sorted_in_time() {
    expect_input_error(
        &fixture("schedule_unsorted.toml"),
        &[
            "`agents[0].controller.schedule[2]`",
            "not sorted",
            "0.4",
            "0.6",
        ],
    );
}

#[test]
fn pulse_without_width() {
    expect_input_error(
        &fixture("pulse_without_width.toml"),
        &["`disturbances[0].width`", "pulse needs a width"],
    );
}

#[test]
fn bad_formula_in_a_reference() {
    expect_input_error(
        &fixture("bad_formula.toml"),
        &[
            "`agents[0].controller.references.altitude`",
            "1 + sine(t)",
            "column 5",
            "sine",
        ],
    );
}

#[test]
fn unknown_controller_kind() {
    expect_input_error(
        &fixture("unknown_controller_kind.toml"),
        &["`agents[0].controller.kind`", "`pid`", "open_loop"],
    );
}

#[test]
fn follower_without_graph() {
    expect_input_error(
        &fixture("follower_without_graph.toml"),
        &["`graph`", "followers need a communication graph"],
    );
}

#[test]
fn graph_without_spanning_tree_names_the_followers() {
    let line = expect_input_error(
        &fixture("no_spanning_tree.toml"),
        &["`graph`", "spanning tree", "`L`", "F2", "F3"],
    );
    // F1 is reachable and must not be blamed.
    assert!(!line.contains("F1"), "{line}");
}

#[test]
fn bad_controller_parameter() {
    expect_input_error(
        &fixture("bad_controller_gain.toml"),
        &["`agents[0].controller.altitude.omega0`", "positive"],
    );
}

#[test]
fn divergence_exits_3_with_outputs_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("div");
    let path = fixture("diverges.toml");
    let o = rotorsync()
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(3), "stderr: {stderr}");
    check_one_line(
        &stderr,
        &path,
        &["diverged", "Flipper", "theta", "0.163"],
        "run",
    );

    // summary.json: status is not "ok" and names time, agent and state.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let status = summary["status"].as_str().unwrap();
    assert_ne!(status, "ok");
    for n in ["Flipper", "theta", "0.163"] {
        assert!(status.contains(n), "status: {status}");
    }
    let f = &summary["failure"];
    assert_eq!(f["agent"], "Flipper");
    assert_eq!(f["state"], "theta");
    let t = f["t"].as_f64().unwrap();
    // θ = ½ (τ/I_yy) t² reaches 89° at t* ≈ 0.16301 s; t is the last good step.
    assert!((t - 0.163).abs() < 1e-9, "t = {t}");
    assert!(f["value"].as_f64().unwrap() > 89f64.to_radians());
    assert!((summary["t_end"].as_f64().unwrap() - t).abs() < 1e-9);
    assert_eq!(summary["steps"], 163);

    // trace.csv up to there: t = 0, 0.01, …, 0.16, then the last good state at 0.163.
    let csv = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t");
    let ti = header.iter().position(|h| *h == "Flipper.theta").unwrap();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 18);
    let last = rows.last().unwrap();
    assert!((last[0] - 0.163).abs() < 1e-9);
    assert!(last[ti] < 89f64.to_radians() && last[ti] > 1.5);
}

/// `check` piped into a reader that stops early ends quietly: no panic on
/// the closed pipe.
#[cfg(unix)]
#[test]
fn output_into_a_closed_pipe_is_not_a_panic() {
    let bin = assert_cmd::cargo::cargo_bin("rotorsync");
    let scenario =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/examples/swarm_1000.toml");
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "'{}' check --full '{}' | head -n 1 > /dev/null",
            bin.display(),
            scenario.display()
        ))
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.is_empty(), "{err}");
}
