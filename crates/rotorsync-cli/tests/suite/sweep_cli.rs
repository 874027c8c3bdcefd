//! `rotorsync sweep` and `rotorsync merge`: threads, shards and merge,
//! kill and resume, outputs, refused inputs. Every comparison is byte for
//! byte over every output file but `timing.json` (wall time, runs per
//! second, threads).

use assert_cmd::Command;
use rotorsync::Channel;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A 0.3 s three-agent consensus case over lossy, delayed links; a 3 × 2
/// grid with two replicates: 12 runs, the losses drawn from each run's seed.
const SMALL: &str = r#"
name = "small"
seed = 5
metrics = ["consensus.altitude.time", "formation.max_error", "opi", "consensus.altitude.final_spread"]

[design]
kind = "grid"
replicates = 2

[[parameters]]
path = "network.loss"
values = [0.0, 0.2, 0.4]

[[parameters]]
path = "consensus.K_z2"
linspace = { from = 400.0, to = 450.0, count = 2 }

[success]
consensus = ["altitude"]

[scenario]
name = "small-base"
[scenario.sim]
dt = 0.001
t_final = 0.3
[[scenario.agents]]
id = "L"
initial = { x = 0.001, y = 0.001, altitude = 0.001 }
controller = { kind = "leader" }
[[scenario.agents]]
id = "F1"
initial = { x = 0.5, y = 0.5, altitude = 0.8 }
controller = { kind = "follower" }
[[scenario.agents]]
id = "F2"
initial = { x = -0.5, y = -0.5, altitude = 0.4 }
controller = { kind = "follower" }
[scenario.graph]
edges = [{ from = "L", to = "F1" }, { from = "L", to = "F2" }, { from = "F1", to = "F2" }, { from = "F2", to = "F1" }]
[scenario.network]
latency = 0.0
"#;

fn bin() -> Command {
    let mut c = Command::cargo_bin("rotorsync").unwrap();
    c.env_remove("ROTORSYNC_SWEEP_STOP_AFTER");
    c.env_remove("ROTORSYNC_SWEEP_BATCH");
    c
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(extra)
        .output()
        .unwrap()
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "status {:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Exit code 2 and one line naming `want`.
fn refused(o: &std::process::Output, want: &[&str]) {
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(!e.contains("panicked"), "{e}");
    for w in want {
        assert!(e.contains(w), "want `{w}` in: {e}");
    }
}

/// Every file under `dir` but `timing.json`, by relative path.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                if rel != "timing.json" {
                    out.insert(rel, std::fs::read(&p).unwrap());
                }
            }
        }
    }
    out
}

fn same(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "the same files"
    );
    for (k, v) in &fa {
        assert!(
            v == &fb[k],
            "{k} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn outputs_are_complete_and_independent_of_the_thread_count() {
    let t = tempfile::tempdir().unwrap();
    let f = write(t.path(), "small.toml", SMALL);
    let (a, b) = (t.path().join("a"), t.path().join("b"));
    ok(&sweep(&f, &a, &["--threads", "1"]));
    ok(&sweep(&f, &b, &["--threads", "2"]));
    same(&a, &b);
    let names = files(&a);
    for want in [
        "runs.csv",
        "runs.parquet",
        "summary.json",
        "study.json",
        "checkpoint.json",
        "report.html",
        "plots/heatmap_opi.png",
        "plots/heatmap_opi.svg",
        "plots/hist_opi.png",
        "plots/ecdf_opi.svg",
    ] {
        assert!(
            names.contains_key(want),
            "{want} missing: {:?}",
            names.keys()
        );
    }
    assert!(a.join("timing.json").exists());
    // runs.csv: a header and one line per run, in run order, grid order
    // (the first parameter slowest), two replicates per point.
    let csv = std::fs::read_to_string(a.join("runs.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 13);
    assert!(
        lines[0].starts_with(
            "run,point,replicate,seed,network.loss,consensus.K_z2,status,success,t_end"
        )
    );
    let cols: Vec<Vec<&str>> = lines[1..].iter().map(|l| l.split(',').collect()).collect();
    for (i, c) in cols.iter().enumerate() {
        assert_eq!(c[0], i.to_string());
        assert_eq!(c[1], (i / 2).to_string());
        assert_eq!(c[2], (i % 2).to_string());
    }
    let loss: Vec<&str> = cols.iter().map(|c| c[4]).collect();
    assert_eq!(
        loss,
        [
            "0", "0", "0", "0", "0.2", "0.2", "0.2", "0.2", "0.4", "0.4", "0.4", "0.4"
        ]
    );
    let kz2: Vec<&str> = cols.iter().step_by(2).map(|c| c[5]).collect();
    assert_eq!(kz2, ["400", "450", "400", "450", "400", "450"]);
    // The seeds differ per run; with losses the replicates differ.
    let seeds: std::collections::BTreeSet<&str> = cols.iter().map(|c| c[3]).collect();
    assert_eq!(seeds.len(), 12);
    let spread = |i: usize| cols[i].last().unwrap().to_string();
    assert_ne!(spread(4), spread(5), "replicates of a lossy point");
    // summary.json: the statistics of the rows.
    let s = summary(&a);
    let sum = &s["summary"];
    assert_eq!(sum["runs"], 12);
    assert_eq!(sum["points"].as_array().unwrap().len(), 6);
    let m = &sum["metrics"][2];
    assert_eq!(m["metric"], "opi");
    assert_eq!(
        m["count"].as_u64().unwrap() + m["missing"].as_u64().unwrap(),
        12
    );
    let opi: Vec<f64> = cols
        .iter()
        .map(|c| c[c.len() - 2].parse().unwrap())
        .collect();
    let mean = opi.iter().sum::<f64>() / 12.0;
    assert!((m["mean"].as_f64().unwrap() - mean).abs() <= 1e-12 * mean.abs());
    let mut sorted = opi.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(m["min"].as_f64().unwrap(), sorted[0]);
    assert_eq!(m["max"].as_f64().unwrap(), sorted[11]);
    // Median of 12 (type 7): halfway between the 6th and 7th.
    let med = sorted[5] + 0.5 * (sorted[6] - sorted[5]);
    assert!((m["p50"].as_f64().unwrap() - med).abs() <= 1e-12 * med.abs());
    let report = std::fs::read_to_string(a.join("report.html")).unwrap();
    assert!(report.contains("plots/heatmap_opi.png") && report.contains("Statistics"));
}

#[test]
fn shards_merge_into_the_unsharded_output_byte_for_byte() {
    let t = tempfile::tempdir().unwrap();
    let f = write(t.path(), "small.toml", SMALL);
    let whole = t.path().join("whole");
    ok(&sweep(&f, &whole, &["--threads", "2"]));
    let mut dirs = Vec::new();
    for i in [2, 0, 1, 3, 4] {
        let d = t.path().join(format!("shard{i}"));
        ok(&sweep(
            &f,
            &d,
            &["--shard", &format!("{i}/5"), "--threads", "1"],
        ));
        let csv = std::fs::read_to_string(d.join("runs.csv")).unwrap();
        // Round robin: shard i holds the runs i, i + 5, …
        let runs: Vec<usize> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect();
        assert_eq!(runs, (i..12).step_by(5).collect::<Vec<_>>());
        dirs.push(d);
    }
    let merged = t.path().join("merged");
    let o = bin()
        .arg("merge")
        .args(&dirs)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    ok(&o);
    same(&whole, &merged);
}

#[test]
fn merge_refuses_mismatched_duplicate_missing_and_incomplete_shards() {
    let t = tempfile::tempdir().unwrap();
    let f = write(t.path(), "small.toml", SMALL);
    let g = write(
        t.path(),
        "other.toml",
        &SMALL.replace("seed = 5", "seed = 6"),
    );
    let h = write(
        t.path(),
        "third.toml",
        &SMALL.replace("t_final = 0.3", "t_final = 0.25"),
    );
    let d = |n: &str| t.path().join(n);
    ok(&sweep(&f, &d("a0"), &["--shard", "0/2"]));
    ok(&sweep(&f, &d("a1"), &["--shard", "1/2"]));
    ok(&sweep(&g, &d("b1"), &["--shard", "1/2"]));
    ok(&sweep(&h, &d("c1"), &["--shard", "1/2"]));
    ok(&sweep(&f, &d("t1"), &["--shard", "1/3"]));
    let merge = |dirs: &[&str]| {
        bin()
            .arg("merge")
            .args(dirs.iter().map(|n| d(n)))
            .arg("--out")
            .arg(d("m"))
            .output()
            .unwrap()
    };
    refused(&merge(&["a0", "b1"]), &["b1", "seed 6", "seed 5"]);
    refused(&merge(&["a0", "c1"]), &["c1", "another study file"]);
    refused(&merge(&["a0", "a0"]), &["duplicate shard 0/2"]);
    refused(&merge(&["a0"]), &["missing shard 1/2"]);
    refused(&merge(&["a0", "t1"]), &["t1", "split in 3"]);
    // An interrupted shard.
    let o = bin()
        .env("ROTORSYNC_SWEEP_STOP_AFTER", "2")
        .env("ROTORSYNC_SWEEP_BATCH", "2")
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(d("i1"))
        .args(["--shard", "1/2", "--quiet"])
        .output()
        .unwrap();
    ok(&o);
    refused(&merge(&["a0", "i1"]), &["incomplete", "2 of 6", "--resume"]);
    refused(&merge(&["a0", "nowhere"]), &["nowhere", "study.json"]);
    assert!(!d("m").exists(), "a refused merge writes nothing");
    ok(&merge(&["a1", "a0"]));
}

#[test]
fn a_killed_sweep_resumes_to_the_uninterrupted_output() {
    let t = tempfile::tempdir().unwrap();
    let f = write(t.path(), "small.toml", SMALL);
    let whole = t.path().join("whole");
    ok(&sweep(&f, &whole, &[]));
    let part = t.path().join("part");
    let o = bin()
        .env("ROTORSYNC_SWEEP_STOP_AFTER", "5")
        .env("ROTORSYNC_SWEEP_BATCH", "3")
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&part)
        .args(["--quiet", "--threads", "2"])
        .output()
        .unwrap();
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    assert!(
        !part.join("summary.json").exists(),
        "stopped before the outputs"
    );
    let c: Value =
        serde_json::from_str(&std::fs::read_to_string(part.join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(c["done"], 6);
    // A kill after rows were appended but before their checkpoint: the
    // partial line is dropped on resume.
    let mut csv = std::fs::read(part.join("runs.csv")).unwrap();
    assert_eq!(csv.len() as u64, c["csv_bytes"].as_u64().unwrap());
    csv.extend_from_slice(b"6,3,0,123,0.2,4");
    std::fs::write(part.join("runs.csv"), csv).unwrap();
    let o = bin()
        .arg("sweep")
        .arg(&f)
        .arg("--resume")
        .arg(&part)
        .args(["--quiet", "--threads", "1"])
        .output()
        .unwrap();
    ok(&o);
    same(&whole, &part);
    // Resuming with another study file is refused.
    let g = write(
        t.path(),
        "other.toml",
        &SMALL.replace("seed = 5", "seed = 9"),
    );
    refused(
        &bin()
            .arg("sweep")
            .arg(&g)
            .arg("--resume")
            .arg(&part)
            .output()
            .unwrap(),
        &["other.toml", "not the study of the checkpoint"],
    );
    refused(
        &bin()
            .arg("sweep")
            .arg(&f)
            .arg("--resume")
            .arg(&part)
            .args(["--shard", "1/2"])
            .output()
            .unwrap(),
        &["--shard 1/2", "shard 0/1"],
    );
}

#[test]
fn bad_study_files_and_flags_are_refused_with_one_line() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    let case = |name: &str, text: String, want: &[&str]| {
        let f = write(t.path(), name, &text);
        let o = sweep(&f, &out, &[]);
        let mut w = vec![name];
        w.extend_from_slice(want);
        refused(&o, &w);
        assert!(!out.exists(), "{name}: a refused sweep leaves nothing");
    };
    case(
        "unknown_path.toml",
        SMALL.replace("path = \"consensus.K_z2\"", "path = \"consensus.K_zz\""),
        &["parameters[1]", "K_zz"],
    );
    case(
        "empty.toml",
        SMALL.replace("values = [0.0, 0.2, 0.4]", "values = []"),
        &["parameters[0].values", "empty design"],
    );
    case(
        "inverted.toml",
        SMALL
            .replace("kind = \"grid\"", "kind = \"lhs\"\npoints = 4")
            .replace("values = [0.0, 0.2, 0.4]", "lower = 0.4\nupper = 0.1")
            .replace(
                "linspace = { from = 400.0, to = 450.0, count = 2 }",
                "lower = 400.0\nupper = 450.0",
            ),
        &["parameters[0].upper", "inverted bounds"],
    );
    case(
        "metric.toml",
        SMALL.replace("\"opi\"", "\"opi.nope\""),
        &["metrics[2]"],
    );
    case(
        "predicted.toml",
        SMALL.replace("\"opi\"", "\"predicted.x.speed\""),
        &[
            "metrics[2]",
            "`predicted.x.speed` is not a predicted metric",
        ],
    );
    case(
        "too_many.toml",
        SMALL.replace("replicates = 2", "replicates = 100000000"),
        &["design", "evaluations"],
    );
    let f = write(t.path(), "small.toml", SMALL);
    refused(
        &sweep(&f, &out, &["--shard", "5/4"]),
        &["--shard", "5/4", "does not exist"],
    );
    refused(&sweep(&f, &out, &["--shard", "1/0"]), &["--shard"]);
    refused(&sweep(&f, &out, &["--threads", "0"]), &["--threads"]);
    assert!(!out.exists());
}

#[test]
fn the_shipped_studies_load_and_the_grid_runs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/studies");
    let t = tempfile::tempdir().unwrap();
    // Each loads (a zero-step run of each would need the whole sweep: the
    // latency × loss grid, about a second, runs in full).
    for name in ["gain_monte_carlo.toml", "swarm_size.toml"] {
        let o = bin()
            .arg("sweep")
            .arg(root.join(name))
            .arg("--out")
            .arg(t.path().join(name))
            .args(["--quiet", "--shard", "0/1000"])
            .env("ROTORSYNC_SWEEP_STOP_AFTER", "0")
            .output()
            .unwrap();
        // Shard 0/1000 holds run 0 only.
        ok(&o);
    }
    let out = t.path().join("ll");
    ok(&sweep(&root.join("latency_loss.toml"), &out, &[]));
    let s = summary(&out);
    let points = s["summary"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 18);
    // The predicted margin (the library's, for the base at the study's
    // dt = 0.1 ms): latencies up to the periods the sampled loop tolerates
    // converge, longer ones diverge, whatever the loss.
    let base = std::fs::read_to_string(root.join("../paper/consensus.toml"))
        .unwrap()
        .replace("dt = 0.001", "dt = 0.0001");
    let sc = rotorsync::Scenario::from_toml_str(&base, "base").unwrap();
    let m = rotorsync::graph::delay::graph_delay_margins(
        &sc,
        0,
        rotorsync::graph::delay::Analysis::Dense,
    )
    .unwrap();
    let tolerated = Channel::ALL
        .into_iter()
        .map(|c| m.channels[c].sampled.tolerated())
        .fold(f64::INFINITY, f64::min);
    assert!((tolerated - 0.0011).abs() < 1e-12, "{tolerated}");
    let mut both = [false; 2];
    for p in points {
        let latency = p["values"][0].as_f64().unwrap();
        let beyond = latency > tolerated + 1e-12;
        both[usize::from(beyond)] = true;
        assert_eq!(p["diverged"].as_u64().unwrap() > 0, beyond, "{p}");
    }
    assert_eq!(both, [true, true], "points on both sides of the margin");
}

#[test]
fn the_swarm_size_study_reaches_consensus_beside_its_prediction() {
    // The shipped study cut to N = 10 and 30 (its 14 s in full: a few
    // seconds of wall time).
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/studies");
    let full = std::fs::read_to_string(root.join("swarm_size.toml")).unwrap();
    let text = full.replace("values = [10, 30, 100, 300, 1000]", "values = [10, 30]");
    assert_ne!(text, full, "the study's axis");
    let t = tempfile::tempdir().unwrap();
    let f = write(t.path(), "swarm_size.toml", &text);
    let out = t.path().join("out");
    ok(&sweep(&f, &out, &[]));
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2);
    let num = |r: &[&str], name: &str| -> f64 {
        r[col(name)]
            .parse()
            .unwrap_or_else(|_| panic!("{name} of {r:?}"))
    };
    let study =
        rotorsync::study::Study::from_toml_str(&text, "swarm_size", |_| Err("inline base".into()))
            .unwrap();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[col("status")], "ok", "{r:?}");
        assert_eq!(r[col("success")], "true", "{r:?}");
        // The prediction is the library's graph analysis of the run's scenario.
        let sc = rotorsync::Scenario::from_table(study.run_table(i).0, "s").unwrap();
        let (l, g) = (sc.leader.unwrap(), &sc.graphs[0].1);
        let lambda = g
            .reduced_laplacian_slowest_mode(l, &rotorsync::graph::SlowestOptions::default())
            .unwrap()
            .lambda;
        assert_eq!(num(r, "predicted.lambda_min"), lambda);
        let (_, models) = rotorsync::graph::delay::follower_channel_models(&sc).unwrap();
        for c in [Channel::X, Channel::Y, Channel::Altitude] {
            let p = models[c].predict_one(rotorsync::graph::Complex64::new(lambda, 0.0));
            let predicted = num(r, &format!("predicted.{}.time", c.name()));
            assert_eq!(predicted, p.settling_time_2pct);
            // Every channel reaches consensus within t_final.
            let measured = num(r, &format!("consensus.{}.time", c.name()));
            assert!(measured > 0.0 && measured < 14.0, "{c:?}: {measured}");
            if c == Channel::Altitude {
                continue; // thrust-bound at any practical error: not linear
            }
            // x and y fly the linear regime: the slowest mode alone, from
            // rest, e(t) = (r₂e^{r₁t} − r₁e^{r₂t})/(r₂ − r₁), falls to the 5 %
            // tolerance when the run's consensus is measured (within 5 %).
            let [r1, r2] = [p.roots[0].re, p.roots[1].re];
            let e = |t: f64| (r2 * (r1 * t).exp() - r1 * (r2 * t).exp()) / (r2 - r1);
            let (mut lo, mut hi) = (0.0, 100.0);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if e(mid) > 0.05 { lo = mid } else { hi = mid }
            }
            assert!(
                (measured - lo).abs() < 0.05 * lo,
                "{c:?}: measured {measured} s, the linear slowest mode {lo} s"
            );
        }
    }
    // The report puts them side by side.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Measured against predicted"));
    assert!(html.contains("linear, unsaturated"));
}
