//! `rotorsync view` in a real browser (issue 14, item 6): headless Chromium
//! (Debian's `chromium`; `scripts/test.sh` and `.ci/run` install it) loads
//! each generated page; no console message but the GL driver's performance
//! notes and no error the page caught; the page's test hook (`?t=`) puts the
//! replay at a time and the positions it holds — read back from the scene's
//! objects, glyphs and instanced points — equal the trace's at that time
//! within float32; screenshots at two instants are non-empty and differ.
//!
//! These tests fail, not skip, when Chromium cannot be found or started
//! (set `ROTORSYNC_CHROMIUM` to its path if it is not `chromium` on PATH).

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../")
        .join(rel)
}

fn rotorsync(args: &[&std::ffi::OsStr]) -> String {
    let o = Command::cargo_bin("rotorsync")
        .expect("binary built")
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "rotorsync {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// The Chromium binary: `ROTORSYNC_CHROMIUM`, else `chromium` on PATH.
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("ROTORSYNC_CHROMIUM") {
        return PathBuf::from(p);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser"] {
            let p = dir.join(name);
            if p.is_file() {
                return p;
            }
        }
    }
    panic!(
        "the browser tests need headless Chromium: `apt-get install -y chromium` \
         (scripts/test.sh does it), or set ROTORSYNC_CHROMIUM to its path"
    );
}

/// What one headless Chromium run gave: stdout (the DOM with
/// `--dump-dom`) and stderr (the console, with `--enable-logging=stderr`).
struct Load {
    stdout: String,
    stderr: String,
}

/// Opens `page?query` in headless Chromium with `mode` (`--dump-dom`, or
/// `--screenshot=FILE`), on a fresh profile, with no network.
fn load(page: &Path, query: &str, mode: &str) -> Load {
    let profile = tempfile::tempdir().unwrap();
    let url = format!("file://{}?{query}", page.canonicalize().unwrap().display());
    let mut child = std::process::Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            // WebGL on the CPU (SwiftShader): --disable-gpu alone has none.
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1280,800",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(mode)
        .arg(&url)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: cannot start: {e}", chromium().display()));
    // Read both pipes on threads (a full pipe would block the browser).
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut out, &mut s).unwrap();
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut err, &mut s).unwrap();
        s
    });
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if started.elapsed() > Duration::from_secs(180) {
            let _ = child.kill();
            panic!("chromium did not finish {url} in 180 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let load = Load {
        stdout: t_out.join().unwrap(),
        stderr: t_err.join().unwrap(),
    };
    assert!(
        status.success(),
        "chromium {url}: {status}\n{}",
        load.stderr
    );
    load
}

/// Console lines that are not the GL driver's performance notes (SwiftShader
/// reports each `readPixels` stall): the page's errors, warnings and logs.
fn console_problems(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        .filter(|l| !l.contains("GL Driver Message (OpenGL, Performance"))
        .collect()
}

/// The page's probe (the JSON of `<pre id="rotorsync-probe">`) in a DOM
/// dump.
fn probe(dom: &str) -> serde_json::Value {
    let tag = "<pre id=\"rotorsync-probe\">";
    let at = dom
        .rfind(tag)
        .unwrap_or_else(|| panic!("no probe in the page: it did not run to the end"));
    let rest = &dom[at + tag.len()..];
    let text = &rest[..rest.find("</pre>").unwrap()];
    let text = text
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&");
    serde_json::from_str(&text).unwrap()
}

/// Loads `page` at time `t`: the probe, after checking the console and the
/// page's own error list are empty.
fn probe_at(page: &Path, t: f64) -> serde_json::Value {
    let l = load(page, &format!("t={t}"), "--dump-dom");
    let p = probe(&l.stdout);
    assert_eq!(p["errors"], serde_json::json!([]), "{}", page.display());
    let bad = console_problems(&l.stderr);
    assert!(bad.is_empty(), "{}: console: {bad:#?}", page.display());
    p
}

/// The trace.csv row at time `t`: (header, values).
fn csv_row(path: &Path, t: f64) -> (Vec<String>, Vec<f64>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|s| s.parse().unwrap()).collect();
        if (v[0] - t).abs() < 1e-9 {
            return (header, v);
        }
    }
    panic!("no row at t = {t} in {}", path.display());
}

/// `held` (x, y, altitude per agent, as the page holds them) equals the
/// trace's values rounded to float32.
fn assert_f32_equal(held: &[f64], want: &[f64], what: &str) {
    assert_eq!(held.len(), want.len(), "{what}");
    for (k, (&h, &w)) in held.iter().zip(want).enumerate() {
        let w32 = f64::from(w as f32);
        assert!(
            h == w32 || (h - w).abs() <= w.abs() * f64::from(f32::EPSILON),
            "{what}: value {k} (agent {}, channel {}): page {h}, trace {w}",
            k / 3,
            k % 3
        );
    }
}

fn positions(p: &serde_json::Value) -> Vec<f64> {
    p["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// Decodes a PNG screenshot to RGB.
fn rgb(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

#[test]
fn a_small_team_replays_the_trace_and_moves_between_instants() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    rotorsync(&[
        "run".as_ref(),
        repo("scenarios/examples/six_agents.toml").as_os_str(),
        "--out".as_ref(),
        run.as_os_str(),
        "--quiet".as_ref(),
    ]);
    let said = rotorsync(&["view".as_ref(), run.as_os_str()]);
    let page = run.join("replay.html");
    assert!(said.contains("replay.html"), "{said}");

    // At a frame's time: the page holds the trace's positions.
    let p = probe_at(&page, 7.5);
    assert_eq!(p["glyphs"], true);
    assert_eq!(p["agents"], 6);
    assert_eq!(p["frame_time"].as_f64(), Some(7.5));
    assert_eq!(p["weight"].as_f64(), Some(0.0));
    let (header, row) = csv_row(&run.join("trace.csv"), 7.5);
    let col = |id: &str, q: &str| {
        header
            .iter()
            .position(|h| *h == format!("{id}.{q}"))
            .unwrap()
    };
    let ids = ["L", "F1", "F2", "F3", "F4", "F5"];
    let want: Vec<f64> = ids
        .iter()
        .flat_map(|id| ["x", "y", "altitude"].map(|q| row[col(id, q)]))
        .collect();
    assert_f32_equal(&positions(&p), &want, "six_agents at 7.5 s");

    // Between two frames: between the two rows' positions.
    let mid = probe_at(&page, 7.525);
    let (_, before) = csv_row(&run.join("trace.csv"), 7.5);
    let (_, after) = csv_row(&run.join("trace.csv"), 7.55);
    for (k, v) in positions(&mid).iter().enumerate() {
        let c = col(ids[k / 3], ["x", "y", "altitude"][k % 3]);
        let (a, b) = (before[c].min(after[c]), before[c].max(after[c]));
        assert!(
            *v >= a - 1e-6 && *v <= b + 1e-6,
            "value {k}: {v} not in [{a}, {b}]"
        );
    }

    // Screenshots at the start and at the end: drawn, and different.
    let shots: Vec<image::RgbImage> = [0.0, 20.0]
        .iter()
        .map(|t| {
            let png = dir.path().join(format!("at-{t}.png"));
            let l = load(
                &page,
                &format!("t={t}"),
                &format!("--screenshot={}", png.display()),
            );
            let bad = console_problems(&l.stderr);
            assert!(bad.is_empty(), "console: {bad:#?}");
            rgb(&png)
        })
        .collect();
    for s in &shots {
        assert_eq!((s.width(), s.height()), (1280, 800));
        // Not blank: many pixels away from the white background, in colour.
        let inked = s.pixels().filter(|p| p.0.iter().any(|&c| c < 200)).count();
        let coloured = s
            .pixels()
            .filter(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap() > 60)
            .count();
        assert!(inked > 5_000, "{inked} inked pixels");
        assert!(coloured > 500, "{coloured} coloured pixels");
    }
    let differ = shots[0]
        .pixels()
        .zip(shots[1].pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differ > 2_000,
        "{differ} pixels differ between 0 s and 20 s"
    );
}

#[test]
fn a_large_team_from_parquet_is_drawn_as_instanced_points() {
    let dir = tempfile::tempdir().unwrap();
    // The 100-agent example, shortened to 2 s.
    let src = std::fs::read_to_string(repo("scenarios/examples/swarm_gather.toml")).unwrap();
    let short = src.replace("t_final = 120.0", "t_final = 2.0");
    assert_ne!(short, src);
    let file = dir.path().join("swarm_gather.toml");
    std::fs::write(&file, short).unwrap();
    let run = dir.path().join("run");
    rotorsync(&[
        "run".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        run.as_os_str(),
        "--quiet".as_ref(),
        "--trace-format".as_ref(),
        "parquet".as_ref(),
        "--trace-columns".as_ref(),
        "x,y,altitude,x_ref,y_ref,altitude_ref".as_ref(),
    ]);
    let page = dir.path().join("gather.html");
    rotorsync(&[
        "view".as_ref(),
        run.as_os_str(),
        "--out".as_ref(),
        page.as_os_str(),
    ]);
    let p = probe_at(&page, 1.5);
    assert_eq!(p["glyphs"], false);
    assert_eq!(p["agents"], 100);
    assert_eq!(p["frame_time"].as_f64(), Some(1.5));

    // The trace's x, y, altitude at 1.5 s, agent by agent, from the Parquet
    // file (long layout: t, agent, then the quantities).
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::RowAccessor;
    let f = std::fs::File::open(run.join("trace.parquet")).unwrap();
    let reader = SerializedFileReader::new(f).unwrap();
    let mut want = Vec::new();
    for row in reader.get_row_iter(None).unwrap() {
        let row = row.unwrap();
        if (row.get_double(0).unwrap() - 1.5).abs() < 1e-9 {
            want.extend([2, 3, 4].map(|c| row.get_double(c).unwrap()));
        }
    }
    assert_eq!(want.len(), 300);
    assert_f32_equal(&positions(&p), &want, "swarm_gather at 1.5 s");
}

#[test]
fn reproduce_writes_a_replay_per_experiment_that_loads() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    let o = Command::cargo_bin("rotorsync")
        .unwrap()
        .args(["reproduce", "--only", "helix", "--no-tune", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        report.contains("<a href=\"helix/replay.html\">"),
        "no link in report.html"
    );
    let page = out.join("helix/replay.html");
    // 100 s falls between two frames (the 10 001 rows are decimated): ask
    // again at the frame's own time.
    let p = probe_at(&page, 100.0);
    assert_eq!(p["agents"], 3);
    assert_eq!(p["glyphs"], true);
    let t = p["frame_time"].as_f64().unwrap();
    assert!(t <= 100.0 && t > 99.0, "{t}");
    let p = probe_at(&page, t);
    assert_eq!(p["weight"].as_f64(), Some(0.0));
    let (header, row) = csv_row(&out.join("helix/trace.csv"), t);
    let ids: Vec<String> = header[1..]
        .iter()
        .filter_map(|h| h.strip_suffix(".x").map(String::from))
        .collect();
    let want: Vec<f64> = ids
        .iter()
        .flat_map(|id| {
            ["x", "y", "altitude"].map(|q| {
                row[header
                    .iter()
                    .position(|h| *h == format!("{id}.{q}"))
                    .unwrap()]
            })
        })
        .collect();
    assert_f32_equal(&positions(&p), &want, "helix");

    // `view` on the reproduce folder: one page per experiment.
    let pages = dir.path().join("pages");
    let said = rotorsync(&[
        "view".as_ref(),
        out.as_os_str(),
        "--out".as_ref(),
        pages.as_os_str(),
    ]);
    assert!(said.contains("helix.html"), "{said}");
    assert_eq!(probe_at(&pages.join("helix.html"), 0.0)["agents"], 3);
}
