//! `rotorsync tune`: determinism across threads, kill-and-resume, outputs, errors.

use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A 2 s three-agent tuning case, three gains, a GA of 8 for 4 generations.
const SMALL: &str = include_str!("../fixtures/checkpoint-v1/small.toml");

fn bin() -> Command {
    let mut c = Command::cargo_bin("rotorsync").unwrap();
    c.env_remove("ROTORSYNC_TUNE_STOP_AFTER");
    c
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn tune(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .arg("tune")
        .arg(file)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(extra)
        .output()
        .unwrap()
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The bit-exact best: objective, unit point and parameter values in hex.
fn best_bits(dir: &Path) -> (Value, Value, Value) {
    let s = summary(dir);
    let b = &s["best"];
    (
        b["objective_hex"].clone(),
        b["unit_hex"].clone(),
        b["parameters_hex"].clone(),
    )
}

/// history.csv without the wall-time column.
fn history(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("history.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "status {:?}\nstdout: {}\nstderr: {}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn thread_count_does_not_change_the_result() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write(tmp.path(), "small.toml", SMALL);
    let (a, b) = (tmp.path().join("t1"), tmp.path().join("t2"));
    ok(&tune(&file, &a, &["--threads", "1"]));
    ok(&tune(&file, &b, &["--threads", "2"]));
    assert_eq!(best_bits(&a), best_bits(&b));
    assert_eq!(history(&a), history(&b));
    assert_eq!(
        std::fs::read_to_string(a.join("best.toml")).unwrap(),
        std::fs::read_to_string(b.join("best.toml")).unwrap()
    );
    let s = summary(&a);
    assert_eq!(s["threads"], 1);
    assert_eq!(summary(&b)["threads"], 2);
    assert_eq!(s["evaluations"], 8 + 3 * 7);
    assert_eq!(s["generations"], 4);
    assert_eq!(s["optimizer"], "ga");
    assert_eq!(s["seed"], 3);
    assert_eq!(s["stop_reason"], "max_generations");
    // The outputs exist and are consistent.
    for f in [
        "best.toml",
        "history.csv",
        "convergence.png",
        "convergence.svg",
        "checkpoint.json",
    ] {
        assert!(a.join(f).is_file(), "{f}");
    }
    let h = history(&a);
    assert_eq!(h[0], "generation,best,mean,worst,evaluations");
    assert_eq!(h.len(), 5);
    let best = s["best"]["objective"].as_f64().unwrap();
    assert!(best.is_finite() && s["base"]["objective"].as_f64().unwrap().is_finite());
    for ch in ["x", "y", "altitude", "psi"] {
        assert_eq!(s["best"]["iae"][ch].as_array().unwrap().len(), 3, "{ch}");
    }
    assert_eq!(s["best"]["iae"]["pairs"][2], "F1-F2");
    // best.toml runs, and its OPI is the tuned objective.
    let run_dir = tmp.path().join("run");
    ok(&bin()
        .arg("run")
        .arg(a.join("best.toml"))
        .arg("--out")
        .arg(&run_dir)
        .arg("--no-trace")
        .output()
        .unwrap());
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(r["metrics"]["opi"].as_f64().unwrap(), best);
}

#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write(tmp.path(), "small.toml", SMALL);
    let (full, part) = (tmp.path().join("full"), tmp.path().join("part"));
    ok(&tune(&file, &full, &[]));

    let o = bin()
        .env("ROTORSYNC_TUNE_STOP_AFTER", "2")
        .arg("tune")
        .arg(&file)
        .arg("--out")
        .arg(&part)
        .arg("--quiet")
        .output()
        .unwrap();
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stderr).contains("stopped after generation 2"));
    assert!(part.join("checkpoint.json").is_file());
    assert!(!part.join("best.toml").exists());
    let ck: Value =
        serde_json::from_str(&std::fs::read_to_string(part.join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(ck["generation"], 2);

    // A different file is refused.
    let other = write(
        tmp.path(),
        "other.toml",
        &SMALL.replace("seed = 3", "seed = 4"),
    );
    let o = bin()
        .arg("tune")
        .arg(&other)
        .arg("--resume")
        .arg(&part)
        .arg("--quiet")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("is not the tuning problem of the checkpoint"),
        "{err}"
    );
    // So are different settings.
    for setting in [["--seed", "9"], ["--generations", "5"]] {
        let o = bin()
            .args(["tune", "--quiet"])
            .args(setting)
            .arg("--resume")
            .arg(&part)
            .arg(&file)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{setting:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }

    // Resumed (with the same settings spelled out): identical to the full run.
    ok(&bin()
        .args([
            "tune",
            "--quiet",
            "--seed",
            "3",
            "--threads",
            "1",
            "--resume",
        ])
        .arg(&part)
        .arg(&file)
        .output()
        .unwrap());
    assert_eq!(best_bits(&full), best_bits(&part));
    assert_eq!(history(&full), history(&part));
    assert_eq!(
        std::fs::read_to_string(full.join("best.toml")).unwrap(),
        std::fs::read_to_string(part.join("best.toml")).unwrap()
    );
    assert_eq!(summary(&part)["evaluations"], summary(&full)["evaluations"]);
}

#[test]
fn other_optimizers_and_overrides() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write(tmp.path(), "small.toml", SMALL);
    let out = tmp.path().join("cma");
    ok(&tune(
        &file,
        &out,
        &[
            "--optimizer",
            "cmaes",
            "--population",
            "6",
            "--generations",
            "2",
            "--seed",
            "11",
        ],
    ));
    let s = summary(&out);
    assert_eq!(s["optimizer"], "cmaes");
    assert_eq!(s["seed"], 11);
    assert_eq!(s["evaluations"], 12);
    assert_eq!(s["optimizer_config"]["population"], 6);
    let out = tmp.path().join("de");
    ok(&tune(
        &file,
        &out,
        &["--optimizer", "de", "--generations", "1"],
    ));
    assert_eq!(summary(&out)["evaluations"], 8);
}

fn input_error(args: &[&str], file: &Path) -> String {
    let o = bin().arg("tune").arg(file).args(args).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
    err
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let out = out.to_str().unwrap();
    let bad = write(
        tmp.path(),
        "bad.toml",
        &SMALL.replacen("upper = 10.0", "upper = 0.01", 1),
    );
    let e = input_error(&["--out", out], &bad);
    assert!(
        e.contains("bad.toml: field `parameters[0].upper`: must be finite and greater than lower"),
        "{e}"
    );
    let unknown = write(
        tmp.path(),
        "unknown.toml",
        &SMALL.replace("seed = 3", "sede = 3"),
    );
    let e = input_error(&["--out", out], &unknown);
    assert!(
        e.contains("unknown.toml: ") && e.contains("unknown field `sede`"),
        "{e}"
    );
    // A base scenario file with an error is named.
    write(tmp.path(), "base.toml", "[sim]\ndt = -1.0\nt_final = 1.0\n");
    let based = write(
        tmp.path(),
        "based.toml",
        "scenario = \"base.toml\"\n[[parameters]]\npath = \"consensus.K_x\"\nlower = 1\nupper = 2\n",
    );
    let e = input_error(&["--out", out], &based);
    assert!(e.contains("base.toml: field `sim.dt`"), "{e}");
    let missing = write(
        tmp.path(),
        "missing.toml",
        "scenario = \"nothere.toml\"\n[[parameters]]\npath = \"consensus.K_x\"\nlower = 1\nupper = 2\n",
    );
    let e = input_error(&["--out", out], &missing);
    assert!(
        e.contains("missing.toml: field `scenario`: cannot read"),
        "{e}"
    );
    let good = write(tmp.path(), "good.toml", SMALL);
    let e = input_error(&["--out", out, "--optimizer", "pso"], &good);
    assert!(e.contains("unknown optimizer `pso`"), "{e}");
    let e = input_error(&["--out", out, "--population", "1"], &good);
    assert!(e.contains("population"), "{e}");
    let e = input_error(&["--out", out, "--threads", "0"], &good);
    assert!(e.contains("--threads"), "{e}");
    let e = input_error(
        &["--resume", tmp.path().join("none").to_str().unwrap()],
        &good,
    );
    assert!(e.contains("checkpoint"), "{e}");
    let e = input_error(&["--out", out], &tmp.path().join("absent.toml"));
    assert!(e.contains("absent.toml: cannot read"), "{e}");
}

/// A checkpoint written by the release before the library executor
/// (`tests/fixtures/checkpoint-v1`, format 1, see its README) still resumes,
/// to that release's uninterrupted result and to this build's, bit for bit.
#[test]
fn a_checkpoint_of_the_previous_release_resumes_to_the_uninterrupted_result() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/checkpoint-v1");
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("small.toml");
    std::fs::copy(fixtures.join("small.toml"), &file).unwrap();
    for (kind, args) in [
        ("ga", &[][..]),
        (
            "cmaes",
            &[
                "--optimizer",
                "cmaes",
                "--population",
                "6",
                "--generations",
                "4",
            ][..],
        ),
        (
            "de",
            &[
                "--optimizer",
                "de",
                "--population",
                "6",
                "--generations",
                "4",
            ][..],
        ),
    ] {
        let part = tmp.path().join(format!("{kind}-part"));
        std::fs::create_dir_all(&part).unwrap();
        std::fs::copy(
            fixtures.join(format!("{kind}.checkpoint.json")),
            part.join("checkpoint.json"),
        )
        .unwrap();
        ok(&bin()
            .args(["tune", "--quiet", "--resume"])
            .arg(&part)
            .arg(&file)
            .output()
            .unwrap());
        let expected: Value = serde_json::from_str(
            &std::fs::read_to_string(fixtures.join(format!("{kind}.expected.json"))).unwrap(),
        )
        .unwrap();
        let (objective, unit, params) = best_bits(&part);
        assert_eq!(objective, expected["objective_hex"], "{kind}");
        assert_eq!(unit, expected["unit_hex"], "{kind}");
        assert_eq!(params, expected["parameters_hex"], "{kind}");
        assert_eq!(
            serde_json::json!(history(&part)),
            expected["history"],
            "{kind}"
        );
        let s = summary(&part);
        assert_eq!(s["optimizer"], kind);
        assert_eq!(s["evaluations"], expected["evaluations"], "{kind}");
        // The same run uninterrupted with this build.
        let full = tmp.path().join(format!("{kind}-full"));
        let mut full_args = vec!["--seed", "1"];
        full_args.extend_from_slice(args);
        ok(&tune(&file, &full, &full_args));
        assert_eq!(best_bits(&full), best_bits(&part), "{kind}");
        assert_eq!(history(&full), history(&part), "{kind}");
        assert_eq!(
            std::fs::read_to_string(full.join("best.toml")).unwrap(),
            std::fs::read_to_string(part.join("best.toml")).unwrap(),
            "{kind}"
        );
    }
}

#[test]
fn a_checkpoint_of_another_format_is_refused_naming_the_version() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write(tmp.path(), "small.toml", SMALL);
    let part = tmp.path().join("part");
    let mut stopped = bin();
    stopped.env("ROTORSYNC_TUNE_STOP_AFTER", "1");
    ok(&stopped
        .args(["tune", "--quiet", "--out"])
        .arg(&part)
        .arg(&file)
        .output()
        .unwrap());
    let path = part.join("checkpoint.json");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(!part.join("checkpoint.json.tmp").exists());
    std::fs::write(&path, text.replace("\"format\":1", "\"format\":7")).unwrap();
    let e = input_error(&["--resume", part.to_str().unwrap()], &file);
    assert!(e.contains("checkpoint.json: checkpoint format 7"), "{e}");
    assert!(e.contains("reads format 1"), "{e}");
}
