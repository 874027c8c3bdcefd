//! Hostile and extreme input (issue 15), one test per class: budgets
//! checked at load, input files checked before reading, ids and messages,
//! non-finite values, refusals before any work. Every refusal is exit code 2
//! and one short line naming the file (or flag), the field and the reason;
//! never a panic, an abort or a hang; a refused command leaves nothing
//! behind.

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The three agents of Section 4.1 (leader, two followers), `t_final` 1 s.
const TEAM: &str = r#"
[sim]
dt = 0.001
t_final = 1.0

[[agents]]
id = "L"
initial = { altitude = 0.5 }
[agents.controller]
kind = "leader"

[[agents]]
id = "F1"
initial = { x = 0.5, altitude = 0.5 }
[agents.controller]
kind = "follower"

[[agents]]
id = "F2"
initial = { x = -0.5, altitude = 0.5 }
[agents.controller]
kind = "follower"

[graph]
edges = [{ from = "L", to = "F1" }, { from = "F1", to = "F2" }]
"#;

fn rotorsync() -> Command {
    let mut c = Command::cargo_bin("rotorsync").expect("binary built");
    c.env("RUST_BACKTRACE", "1")
        .env_remove("ROTORSYNC_TUNE_STOP_AFTER")
        .timeout(Duration::from_secs(60));
    c
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs `rotorsync args…`, expects exit code `code` and, unless 0, one
/// line on stderr holding every needle, at most 600 characters long;
/// returns that line.
fn expect(args: &[&std::ffi::OsStr], code: i32, needles: &[&str]) -> String {
    let o = rotorsync().args(args).output().unwrap();
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(code), "{args:?}: {stderr}");
    let line = stderr.trim_end_matches('\n').to_string();
    assert!(
        stderr.lines().count() == 1 && line.starts_with("error: "),
        "{args:?}: not one error line:\n{stderr}"
    );
    assert!(
        line.chars().count() <= 600,
        "{args:?}: {} chars",
        line.len()
    );
    for n in needles {
        assert!(line.contains(n), "{args:?}: `{n}` missing in: {line}");
    }
    for bad in ["panicked", "backtrace", "memory allocation"] {
        assert!(!line.contains(bad), "{args:?}: {line}");
    }
    line
}

fn os<'a>(v: &'a [&'a str]) -> Vec<&'a std::ffi::OsStr> {
    v.iter().map(std::ffi::OsStr::new).collect()
}

/// `check` and `run` refuse `text` with exit 2 and the needles; `run`
/// creates no output folder.
fn refused(text: &str, needles: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let f = write(tmp.path(), "s.toml", text);
    let out = tmp.path().join("out");
    let f = f.to_str().unwrap();
    let line = expect(&os(&["check", f]), 2, needles);
    expect(
        &os(&["run", f, "--quiet", "--out", out.to_str().unwrap()]),
        2,
        needles,
    );
    assert!(!out.exists(), "a refused run left {}", out.display());
    line
}

#[test]
fn unbounded_step_counts_are_refused_at_load_naming_the_keys_and_the_limit() {
    // 1e308 s: `check` reported 18446744073709551615 steps, `run` never ended.
    let t0 = Instant::now();
    let line = refused(
        &TEAM.replace("t_final = 1.0", "t_final = 1e308"),
        &[
            "field `sim.t_final`",
            "steps",
            "over the limit of 1000000000",
            "sim.t_final or sim.dt",
            "--limit steps=N",
        ],
    );
    assert!(!line.contains("18446744073709551615"), "{line}");
    // dt = 1e-308: `run` never returned.
    refused(
        &TEAM.replace("dt = 0.001", "dt = 1e-308"),
        &["field `sim.t_final`", "1e-308", "steps"],
    );
    // A 2·10⁸ s flight: the whole trace was reserved (2 TB), then aborted.
    refused(
        &TEAM.replace("t_final = 1.0", "t_final = 2e8"),
        &["200000000000 steps"],
    );
    assert!(t0.elapsed() < Duration::from_secs(30), "{:?}", t0.elapsed());
    // The limit is a flag: lowered, a 1 s run is refused; raised, accepted.
    let tmp = tempfile::tempdir().unwrap();
    let f = write(tmp.path(), "s.toml", TEAM);
    let f = f.to_str().unwrap();
    expect(
        &os(&["check", f, "--limit", "steps=100"]),
        2,
        &["asks for 1000 steps, over the limit of 100"],
    );
    rotorsync()
        .args(["check", f, "--limit", "steps=1000"])
        .assert()
        .success();
    expect(
        &os(&["check", f, "--limit", "stepz=1"]),
        2,
        &["--limit: unknown limit `stepz`"],
    );
    // The agents × steps budget.
    expect(
        &os(&["check", f, "--limit", "agent_steps=2999"]),
        2,
        &["3 agents × 1000 steps asks for 3000 agent-steps"],
    );
}

#[test]
fn tuning_budgets_are_refused_before_any_allocation_or_run() {
    let tmp = tempfile::tempdir().unwrap();
    let tuning = "scenario = \"team.toml\"\n[[parameters]]\npath = \"consensus.K_x\"\nlower = 0.1\nupper = 10.0\n[optimizer]\nkind = \"ga\"\npopulation = 4\ngenerations = 1\n".to_string();
    write(tmp.path(), "team.toml", TEAM);
    let f = write(tmp.path(), "tune.toml", &tuning);
    let out = tmp.path().join("tuned");
    let (f, o) = (f.to_str().unwrap(), out.to_str().unwrap());
    // A population of 10¹¹ aborted with `memory allocation … failed`.
    expect(
        &os(&[
            "tune",
            f,
            "--quiet",
            "--out",
            o,
            "--population",
            "100000000000",
        ]),
        2,
        &[
            "--population",
            "100000000000",
            "over the limit",
            "--limit population=N",
        ],
    );
    assert!(!out.exists());
    expect(
        &os(&[
            "tune",
            f,
            "--quiet",
            "--out",
            o,
            "--population",
            "1000",
            "--generations",
            "100000",
        ]),
        2,
        &["1000 × 100000 generations asks for 100000000 evaluations"],
    );
    assert!(!out.exists());
    // A refused --population 0 left an empty folder behind.
    expect(
        &os(&["tune", f, "--quiet", "--out", o, "--population", "0"]),
        2,
        &["population must be at least 2"],
    );
    assert!(!out.exists(), "a refused tune left {}", out.display());
    // A parameter whose bounds reach a huge run hung the tuner.
    let long = write(
        tmp.path(),
        "long.toml",
        &tuning.replace(
            "path = \"consensus.K_x\"\nlower = 0.1\nupper = 10.0",
            "path = \"sim.t_final\"\nlower = 1.0\nupper = 1e12",
        ),
    );
    expect(
        &os(&["tune", long.to_str().unwrap(), "--quiet", "--out", o]),
        2,
        &[
            "field `parameters[0].",
            "`sim.t_final` = ",
            "steps",
            "over the limit",
        ],
    );
    // Within the step budget but not the run's (lowered to 10⁹ here):
    // 4 candidates × 3 agents × 10⁸ steps.
    let slow = write(
        tmp.path(),
        "slow.toml",
        &tuning.replace(
            "path = \"consensus.K_x\"\nlower = 0.1\nupper = 10.0",
            "path = \"sim.t_final\"\nlower = 1.0\nupper = 1e5",
        ),
    );
    expect(
        &os(&[
            "tune",
            slow.to_str().unwrap(),
            "--quiet",
            "--out",
            o,
            "--limit",
            "tune_agent_steps=1000000000",
        ]),
        2,
        &[
            "4 evaluations × ",
            "(`sim.t_final` at parameters[0].upper)",
            "--limit tune_agent_steps=N",
        ],
    );
    assert!(!out.exists());
}

#[test]
fn oversized_and_non_regular_inputs_are_refused_before_reading() {
    let t0 = Instant::now();
    // `check /dev/zero` read until memory ran out.
    expect(
        &os(&["check", "/dev/zero"]),
        2,
        &["/dev/zero", "not a regular file"],
    );
    let tmp = tempfile::tempdir().unwrap();
    expect(
        &os(&["check", tmp.path().to_str().unwrap()]),
        2,
        &["a folder"],
    );
    #[cfg(unix)]
    {
        let fifo = tmp.path().join("fifo.toml");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        expect(
            &os(&["check", fifo.to_str().unwrap()]),
            2,
            &["not a regular file"],
        );
    }
    // A file over the input limit (16 MiB), accepted otherwise: refused at once.
    let big = format!("{TEAM}\n#{}\n", "x".repeat(17 << 20));
    let f = write(tmp.path(), "big.toml", &big);
    let f = f.to_str().unwrap();
    expect(
        &os(&["check", f]),
        2,
        &["over the limit of 16777216 bytes", "--limit input_bytes=N"],
    );
    rotorsync()
        .args(["check", f, "--limit", "input_bytes=20000000"])
        .assert()
        .success();
    assert!(t0.elapsed() < Duration::from_secs(40), "{:?}", t0.elapsed());
}

#[test]
fn edge_budget_is_checked_before_generating() {
    // 2 000 agents each hearing from their 1 999 nearest: the 4·10⁶ edges
    // were made before anything was checked.
    let text = r#"
[sim]
dt = 0.001
t_final = 0.01
[[agents]]
id = "L"
[agents.controller]
kind = "leader"
[[groups]]
count = 1999
id = "F{i}"
initial = { layout = "grid", spacing = 1.0 }
controller = { kind = "follower" }
[graph]
generate = { kind = "nearest", k = 1999 }
"#;
    let tmp = tempfile::tempdir().unwrap();
    let f = write(tmp.path(), "s.toml", text);
    expect(
        &os(&["check", f.to_str().unwrap(), "--limit", "edges=1000000"]),
        2,
        &[
            "field `graph.generate`",
            "the graphs (2000 agents) asks for 3998000 edges",
            "--limit edges=N",
        ],
    );
}

#[test]
fn ids_are_restricted_and_messages_name_agents_by_id() {
    for (bad, shown) in [
        ("F\\n1", "'\\n'"),
        ("F\\t1", "'\\t'"),
        ("F\\r1", "'\\r'"),
        ("F\\\"1", "'\"'"),
        ("F.1", "'.'"),
        ("Fé", "'é'"),
    ] {
        let text = TEAM.replace("id = \"F2\"", &format!("id = \"{bad}\""));
        refused(
            &text,
            &[
                "field `agents[2].id`",
                shown,
                "ASCII letters, digits, '_' or '-'",
            ],
        );
    }
    let long = "A".repeat(65);
    refused(
        &TEAM.replace("id = \"F2\"", &format!("id = \"{long}\"")),
        &["is 65 characters long"],
    );
    // Edges named by id, not by index (`edge (1 -> 2)`).
    refused(
        &TEAM.replace(
            "{ from = \"F1\", to = \"F2\" }",
            "{ from = \"F1\", to = \"F2\" }, { from = \"F1\", to = \"F2\" }",
        ),
        &["edge `F1` -> `F2` is given more than once"],
    );
    refused(
        &TEAM.replace(
            "{ from = \"F1\", to = \"F2\" }",
            "{ from = \"F2\", to = \"F2\" }",
        ),
        &["edge `F2` -> `F2` is a self loop"],
    );
    refused(
        &TEAM.replace("to = \"F2\" }", "to = \"F2\", weight = -1e300 }"),
        &["edge `F1` -> `F2` has weight -1e300"],
    );
    // The leaderless refusal names the groups that cannot agree.
    let leaderless = TEAM
        .replace("kind = \"leader\"", "kind = \"follower\"")
        .replace("id = \"L\"", "id = \"F0\"")
        .replace(
            "edges = [{ from = \"L\", to = \"F1\" }, { from = \"F1\", to = \"F2\" }]",
            "edges = [{ from = \"F0\", to = \"F1\" }, { from = \"F1\", to = \"F0\" }]",
        );
    refused(
        &leaderless,
        &[
            "leaderless graph at t = 0 has no directed spanning tree",
            "2 groups hear from no one outside themselves and cannot agree: {F0, F1}, {F2}",
        ],
    );
}

#[test]
fn long_formulas_and_huge_numbers_are_shortened_in_messages() {
    let deep = format!("{}t{}", "sin(".repeat(200), ")".repeat(200));
    let line = refused(
        &TEAM.replace(
            "id = \"F2\"",
            &format!("id = \"F2\"\nformation = {{ x = \"{deep}\" }}"),
        ),
        &[
            "field `agents[2].formation.x`",
            "(1001 characters) at column",
            "too deeply nested",
        ],
    );
    assert!(line.len() < 400, "{} chars: {line}", line.len());
    let line = refused(
        &TEAM.replace("dt = 0.001", "dt = -1e300"),
        &["field `sim.dt`: must be a positive number, got -1e300"],
    );
    assert!(line.len() < 200, "{line}");
}

#[test]
fn non_finite_constants_are_refused_at_load() {
    for (key, value, needle) in [
        (
            "references",
            "{ x = nan }",
            "references.x`: must be finite, got NaN",
        ),
        (
            "references",
            "{ altitude = inf }",
            "references.altitude`: must be finite, got inf",
        ),
        (
            "references",
            "{ y = \"1/0\" }",
            "formula \"1/0\" is the constant inf: must be finite",
        ),
        ("references", "{ psi = \"0/0 + 2\" }", "is the constant NaN"),
    ] {
        let text = TEAM.replace(
            "kind = \"leader\"",
            &format!("kind = \"leader\"\n{key} = {value}"),
        );
        refused(&text, &["field `agents[0].controller.", needle]);
    }
    refused(
        &TEAM.replace("id = \"F2\"", "id = \"F2\"\nformation = { y = -inf }"),
        &["field `agents[2].formation.y`: must be finite, got -inf"],
    );
}

#[test]
fn a_formula_non_finite_during_a_run_stops_it_as_a_divergence_naming_its_key() {
    let tmp = tempfile::tempdir().unwrap();
    for (edit, agent, key, at) in [
        (
            (
                "kind = \"leader\"",
                "kind = \"leader\"\nreferences = { x = \"ln(0.5 - t)\" }",
            ),
            "L",
            "controller.references.x",
            "t = 0.50",
        ),
        (
            (
                "id = \"F2\"",
                "id = \"F2\"\nformation = { altitude = \"sqrt(0.25 - t)\" }",
            ),
            "F2",
            "formation.altitude",
            "t = 0.25",
        ),
    ] {
        let f = write(tmp.path(), "s.toml", &TEAM.replace(edit.0, edit.1));
        let out = tmp.path().join(format!("out-{agent}"));
        let line = expect(
            &os(&[
                "run",
                f.to_str().unwrap(),
                "--quiet",
                "--out",
                out.to_str().unwrap(),
            ]),
            3,
            &[
                &format!("diverged at {at}"),
                &format!(" s: agent `{agent}`, state {key} ="),
                "is not finite at this time",
            ],
        );
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        assert!(
            summary.contains(&format!("\"state\": \"{key}\"")),
            "{line}\n{summary}"
        );
    }
}

#[test]
fn output_folders_are_checked_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = write(
        tmp.path(),
        "s.toml",
        &TEAM.replace("t_final = 1.0", "t_final = 30.0"),
    );
    let scenario = scenario.to_str().unwrap();
    let file = write(tmp.path(), "a-file", "");
    let under_file = file.join("sub");
    for out in [
        file.as_path(),
        under_file.as_path(),
        Path::new("/proc/self"),
    ] {
        let o = out.to_str().unwrap();
        let t0 = Instant::now();
        expect(
            &os(&["run", scenario, "--quiet", "--no-trace", "--out", o]),
            2,
            &["--out", o],
        );
        // Refused before the 30 s of flight were simulated.
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "{o}: {:?}",
            t0.elapsed()
        );
        expect(
            &os(&["reproduce", "--no-tune", "--only", "consensus", "--out", o]),
            2,
            &["--out", o],
        );
    }
    assert!(!under_file.exists());
    assert_eq!(std::fs::read(&file).unwrap(), b"");
    // tune: an unwritable folder was found after the first generation.
    write(tmp.path(), "team.toml", TEAM);
    let tuning = write(
        tmp.path(),
        "tune.toml",
        "scenario = \"team.toml\"\n[[parameters]]\npath = \"consensus.K_x\"\nlower = 0.1\nupper = 10.0\n[optimizer]\nkind = \"ga\"\npopulation = 4\ngenerations = 1\n",
    );
    let t = tuning.to_str().unwrap();
    for out in [
        file.as_path(),
        under_file.as_path(),
        Path::new("/proc/self"),
    ] {
        let o = out.to_str().unwrap();
        expect(&os(&["tune", t, "--quiet", "--out", o]), 2, &["--out", o]);
    }
    // A run refused for its input leaves no folder (a nested one neither).
    let nested = tmp.path().join("a/b/c");
    expect(
        &os(&[
            "run",
            scenario,
            "--quiet",
            "--limit",
            "steps=10",
            "--out",
            nested.to_str().unwrap(),
        ]),
        2,
        &["steps"],
    );
    assert!(!tmp.path().join("a").exists());
    // The trace's rows × columns are a budget too.
    expect(
        &os(&[
            "run",
            scenario,
            "--quiet",
            "--limit",
            "trace_values=1000",
            "--out",
            nested.to_str().unwrap(),
        ]),
        2,
        &[
            "the trace (3002 rows × 76 columns)",
            "--no-trace",
            "--limit trace_values=N",
        ],
    );
    assert!(!tmp.path().join("a").exists());
}

#[test]
fn references_whose_derivative_grows_quadratically_are_refused_at_once() {
    // 400 references of 250 factors: their derivatives (O(250²) nodes each)
    // took 8 s to build for a 700 kB file, minutes for a 16 MiB one.
    let product = vec!["sin(t)"; 250].join("*");
    let mut text = TEAM.replace("t_final = 1.0", "t_final = 0.01");
    for i in 0..200 {
        text += &format!(
            "[[agents]]\nid = \"S{i}\"\nrole = \"solo\"\n[agents.controller]\nkind = \"leader\"\nreferences = {{ x = \"{product}\", y = \"{product}\" }}\n"
        );
    }
    let t0 = Instant::now();
    refused(
        &text,
        &[
            "field `agents[3].controller.references`",
            "(1749 characters) at column 1: its time derivative",
            "more than 20000: write it shorter",
        ],
    );
    assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
}
