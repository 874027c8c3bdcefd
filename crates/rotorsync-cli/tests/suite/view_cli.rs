//! `rotorsync view` without a browser (issue 14): what `run` writes for it
//! (`scene.json`: its spread is exactly `plots/spread.csv`'s series), the
//! decimation of `--max-frames`, and bad input refused with one line and
//! exit code 2.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../")
        .join(rel)
}

/// `rotorsync ARGS…`: (exit code, stdout, stderr).
fn rotorsync<I, S>(args: I) -> (i32, String, String)
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let o = Command::cargo_bin("rotorsync")
        .unwrap()
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8(o.stdout).unwrap(),
        String::from_utf8(o.stderr).unwrap(),
    )
}

/// A run of six_agents (20 s, 401 trace rows) into `dir/run`, with `extra`
/// flags.
fn six_agents(dir: &Path, extra: &[&str]) -> PathBuf {
    let run = dir.join("run");
    let mut args: Vec<std::ffi::OsString> = vec![
        "run".into(),
        repo("scenarios/examples/six_agents.toml").into(),
        "--out".into(),
        run.clone().into(),
        "--quiet".into(),
    ];
    args.extend(extra.iter().map(Into::into));
    let (code, _, err) = rotorsync(args);
    assert_eq!(code, 0, "{err}");
    run
}

/// A one-line error with exit code 2 containing every one of `needles`.
fn refused(args: &[&std::ffi::OsStr], needles: &[&str]) {
    let (code, out, err) = rotorsync(args);
    assert_eq!(code, 2, "exit code; stdout {out}, stderr {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

#[test]
fn scene_json_holds_the_roles_the_graph_and_the_plots_spread() {
    let dir = tempfile::tempdir().unwrap();
    let run = six_agents(dir.path(), &["--plots"]);
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("scene.json")).unwrap()).unwrap();
    assert_eq!(scene["format"], 1);
    assert_eq!(scene["agents"][0], "L");
    assert_eq!(scene["roles"][0], "leader");
    assert_eq!(scene["roles"][5], "follower");
    assert_eq!(scene["leader"], 0);
    let edges = scene["graphs"][0]["edges"].as_array().unwrap();
    assert!(edges.contains(&serde_json::json!([0, 1])), "L → F1");
    // The spread: the same instants and values as plots/spread.csv.
    let csv = std::fs::read_to_string(run.join("plots/spread.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let s = &scene["spread"];
    assert_eq!(s["t"].as_array().unwrap().len(), rows.len());
    assert_eq!(rows.len(), 401);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(s["t"][k].as_f64(), Some(r[0]), "row {k}");
        for (c, name) in ["x", "y", "h", "psi"].iter().enumerate() {
            // serde_json's default float parser may be one ulp off the
            // correctly rounded value, so within 2 ulps.
            let v = s[name][k].as_f64().unwrap();
            let w = r[c + 1];
            assert!(
                (v - w).abs() <= 2.0 * f64::EPSILON * w.abs(),
                "row {k}, {name}: {v} against {w}"
            );
        }
    }
}

#[test]
fn max_frames_decimates_and_the_page_is_self_contained() {
    let dir = tempfile::tempdir().unwrap();
    let run = six_agents(dir.path(), &[]);
    let page = dir.path().join("p.html");
    let (code, out, err) = rotorsync([
        "view".as_ref(),
        run.as_os_str(),
        "--out".as_ref(),
        page.as_os_str(),
        "--max-frames".as_ref(),
        "5".as_ref(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("p.html"), "{out}");
    let html = std::fs::read_to_string(&page).unwrap();
    // 401 rows, one in 100: rows 0, 100, 200, 300 and 400.
    assert!(html.contains("6 agents · 5 frames of 401 trace rows (one in 100)"));
    // Nothing fetched: no http(s) URL in a src, href or import.
    for bad in [
        "src=\"http",
        "href=\"http",
        "from \"http",
        "from 'http",
        "import(\"http",
    ] {
        assert!(!html.contains(bad), "{bad}");
    }
    assert!(html.contains("data:text/javascript;base64,"));
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nowhere");
    refused(
        &["view".as_ref(), missing.as_os_str()],
        &["nowhere", "cannot read"],
    );
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    refused(
        &["view".as_ref(), empty.as_os_str()],
        &["empty", "no trace.csv or trace.parquet"],
    );

    let run = six_agents(dir.path(), &[]);
    refused(
        &[
            "view".as_ref(),
            run.as_os_str(),
            "--max-frames".as_ref(),
            "1".as_ref(),
        ],
        &["--max-frames", "outside 2 to"],
    );
    let scene = run.join("scene.json");
    let good = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(&scene, "{").unwrap();
    refused(
        &["view".as_ref(), run.as_os_str()],
        &["scene.json", "not a scene file"],
    );
    std::fs::write(&scene, good.replace("\"leader\":0", "\"leader\":17")).unwrap();
    refused(
        &["view".as_ref(), run.as_os_str()],
        &["scene.json", "leader", "17"],
    );
    std::fs::remove_file(&scene).unwrap();
    refused(
        &["view".as_ref(), run.as_os_str()],
        &["scene.json", "missing"],
    );

    // A trace without the altitude.
    let dir2 = tempfile::tempdir().unwrap();
    let run2 = six_agents(dir2.path(), &["--trace-columns", "x,y"]);
    refused(
        &["view".as_ref(), run2.as_os_str()],
        &["trace.csv", "x, y and altitude (or z)"],
    );
    // A damaged row.
    let dir3 = tempfile::tempdir().unwrap();
    let run3 = six_agents(dir3.path(), &["--trace-columns", "x,y,altitude"]);
    let trace = run3.join("trace.csv");
    let text = std::fs::read_to_string(&trace).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[3] = "0.1,1,2,oops";
    std::fs::write(&trace, lines.join("\n") + "\n").unwrap();
    refused(
        &["view".as_ref(), run3.as_os_str()],
        &["trace.csv", "line 4"],
    );
}
