//! `[network]` through the binary: an ideal network writes the same
//! trace.csv, byte for byte, as no network (and the same summary, less the
//! added `metrics.network`); a lossy one writes `metrics.network` with the
//! documented keys and the same outputs for the same seed on one and two
//! threads; bad `[network]` parameters are refused with exit code 2 and one
//! line naming the file and the field.

use crate::common;

use assert_cmd::Command;
use common::summary_less_timing;
use std::path::{Path, PathBuf};

fn rotorsync() -> Command {
    let mut c = Command::cargo_bin("rotorsync").expect("binary built");
    c.env("RUST_BACKTRACE", "1");
    c
}

fn consensus() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper/consensus.toml"),
    )
    .unwrap()
}

/// Writes `text` to `dir/name`.
fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `run FILE --out DIR [args]`: the exit code and stderr.
fn run(file: &Path, out: &Path, args: &[&str]) -> (Option<i32>, String) {
    let o = rotorsync()
        .arg("run")
        .arg(file)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap();
    (o.status.code(), String::from_utf8(o.stderr).unwrap())
}

#[test]
fn an_ideal_network_writes_the_same_trace_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let src = consensus().replace("t_final = 10.0", "t_final = 3.0");
    let plain = write(tmp.path(), "plain.toml", &src);
    let ideal = write(
        tmp.path(),
        "ideal.toml",
        &format!(
            "{src}\n[network]\ndelay_model = \"neighbours\"\nbroadcast_period = 0.001\n\
             latency = 0.0\nloss = 0.0\njitter = 0.0\n"
        ),
    );
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    assert_eq!(run(&plain, &a, &[]).0, Some(0));
    assert_eq!(run(&ideal, &b, &[]).0, Some(0));
    let (ta, tb) = (
        std::fs::read(a.join("trace.csv")).unwrap(),
        std::fs::read(b.join("trace.csv")).unwrap(),
    );
    assert!(ta.len() > 100_000);
    assert!(ta == tb, "trace.csv differs with an ideal network");
    let (sa, mut sb) = (summary_less_timing(&a), summary_less_timing(&b));
    assert!(sa["metrics"].get("network").is_none());
    let net = sb["metrics"]
        .as_object_mut()
        .unwrap()
        .remove("network")
        .expect("metrics.network");
    assert_eq!(sa, sb, "summary.json differs beyond metrics.network");
    assert_eq!(net["lost"], 0);
    assert_eq!(net["sent"], 4 * 3000);
}

#[test]
fn a_lossy_network_is_reported_and_reproducible() {
    let tmp = tempfile::tempdir().unwrap();
    let src = format!(
        "{}\n[network]\nloss = 0.1\nlatency = {{ dist = \"uniform\", min = 0.0, max = 0.002 }}\n",
        consensus().replace("t_final = 10.0", "t_final = 2.0")
    );
    let file = write(tmp.path(), "lossy.toml", &src);
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    assert_eq!(run(&file, &a, &["--threads", "1"]).0, Some(0));
    assert_eq!(run(&file, &b, &["--threads", "2"]).0, Some(0));
    assert_eq!(run(&file, &c, &["--seed", "3"]).0, Some(0));
    let read = |d: &Path| std::fs::read(d.join("trace.csv")).unwrap();
    assert!(read(&a) == read(&b), "1 and 2 threads");
    assert!(read(&a) != read(&c), "--seed 3 changes nothing");
    let s = summary_less_timing(&a);
    assert_eq!(s, summary_less_timing(&b));
    let net = &s["metrics"]["network"];
    for key in [
        "delay_model",
        "broadcasts",
        "sent",
        "delivered",
        "lost",
        "lost_channel",
        "lost_range",
        "lost_link_down",
        "stale",
        "expired",
        "in_flight",
        "loss_rate",
        "age",
        "own_age",
        "agents",
        "edges",
    ] {
        assert!(
            net.get(key).is_some(),
            "metrics.network.{key} missing: {net}"
        );
    }
    assert_eq!(net["delay_model"], "neighbours");
    let rate = net["loss_rate"].as_f64().unwrap();
    assert!((rate - 0.1).abs() < 0.015, "loss rate {rate}");
    assert_eq!(net["edges"]["L->F1"]["sent"], 2000);
    assert_eq!(net["agents"]["L"]["broadcasts"], 2000);
    assert!(net["age"]["max"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_network_parameters_exit_2_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let src = consensus();
    for (k, (lines, needles)) in [
        (
            "loss = 1.2",
            &["field `network.loss`", "probability in [0, 1]"][..],
        ),
        (
            "loss = { model = \"gilbert_elliott\", p_gb = -0.1, p_bg = 0.5 }",
            &["field `network.loss.p_gb`", "probability"],
        ),
        (
            "latency = -0.002",
            &["field `network.latency`", "must be >= 0"],
        ),
        (
            "latency = { dist = \"normal\", mean = 0.003, sd = -1.0, max = 0.01 }",
            &["field `network.latency.sd`", "positive"],
        ),
        (
            "latency = { dist = \"exponential\", mean = 0.003 }",
            &["field `network.latency`", "missing field `max`"],
        ),
        (
            "latency = { dist = \"lognormal\", mean = 0.003 }",
            &[
                "field `network.latency.dist`",
                "unknown variant `lognormal`",
            ],
        ),
        (
            "broadcast_period = 0.0025",
            &[
                "field `network.broadcast_period`",
                "whole multiple of the control period",
            ],
        ),
        (
            "trigger = { threshold = -0.01 }",
            &["field `network.trigger.threshold`", "positive"],
        ),
        (
            "[[network.links]]\nfrom = \"F1\"\nto = \"L\"\nloss = 0.5",
            &[
                "field `network.links[0]`",
                "`F1 -> L` is not an edge of any graph",
            ],
        ),
        (
            "[[network.agents]]\nid = \"F9\"",
            &["field `network.agents[0].id`", "unknown agent `F9`"],
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let file = write(
            tmp.path(),
            &format!("bad{k}.toml"),
            &format!("{src}\n[network]\n{lines}\n"),
        );
        for cmd in ["check", "run"] {
            let out = tmp.path().join(format!("out{k}"));
            let mut c = rotorsync();
            c.arg(cmd).arg(&file);
            if cmd == "run" {
                c.arg("--out").arg(&out);
            }
            let o = c.output().unwrap();
            let err = String::from_utf8(o.stderr).unwrap();
            assert_eq!(o.status.code(), Some(2), "{cmd} {lines}: {err}");
            assert_eq!(err.lines().count(), 1, "{cmd} {lines}: {err}");
            assert!(err.starts_with("error: ") && err.contains(&file.display().to_string()));
            for n in needles {
                assert!(err.contains(n), "{cmd} {lines}: `{n}` missing in {err}");
            }
            assert!(!err.contains("panicked"));
            assert!(!out.exists(), "run wrote outputs for bad input");
        }
    }
}
