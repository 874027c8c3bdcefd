//! `rotorsync run --plots` (issue 10, item 6): the figures are real PNGs of
//! the announced sizes; asking for them changes neither trace.csv nor
//! summary.json; `plots/spread.csv` is the max − min of the trace's q − ρ
//! at every trace row; the histogram counts every follower once and its
//! range ends at the largest final error found from the trace; large teams
//! get PNG-only scatter figures; bad `--plot-times` are input errors. With
//! stderr not a terminal (as here) nothing but the closing line is printed.

use assert_cmd::Command;
use rotorsync::Scenario;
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

/// Runs `rotorsync run FILE --out OUT ARGS…`; returns (exit code, stdout, stderr).
fn run(file: &Path, out: &Path, args: &[&str]) -> (i32, String, String) {
    let o = rotorsync()
        .arg("run")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn run_ok(file: &Path, out: &Path, args: &[&str]) -> String {
    let (code, stdout, stderr) = run(file, out, args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
    assert_eq!(stderr, "", "no progress output without a terminal");
    stdout
}

/// Width and height of a PNG file (its IHDR chunk), after checking the
/// signature.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(b.len() > 2000, "{}: only {} bytes", path.display(), b.len());
    assert!(b.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", path.display());
    assert_eq!(&b[12..16], b"IHDR");
    let be = |k: usize| u32::from_be_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
    (be(16), be(20))
}

/// Header and rows of a CSV of numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    for r in &rows {
        assert_eq!(r.len(), header.len());
    }
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

fn scenario(file: &Path) -> Scenario {
    let src = std::fs::read_to_string(file).unwrap();
    Scenario::from_toml_str(&src, "s").unwrap()
}

#[test]
fn plots_are_pngs_of_their_sizes_and_change_neither_trace_nor_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let file = repo("scenarios/examples/formation_triangle.toml");
    let (plain, plotted) = (tmp.path().join("plain"), tmp.path().join("plotted"));
    let out = run_ok(&file, &plain, &[]);
    assert_eq!(out.lines().count(), 1, "{out}");
    let out = run_ok(&file, &plotted, &["--plots"]);
    assert_eq!(out.lines().count(), 1, "{out}");
    assert!(out.contains("plots in"), "{out}");
    assert!(!plain.join("plots").exists());

    assert_eq!(
        std::fs::read(plain.join("trace.csv")).unwrap(),
        std::fs::read(plotted.join("trace.csv")).unwrap(),
        "trace.csv changed by --plots"
    );
    assert_eq!(summary_less_timing(&plain), summary_less_timing(&plotted));

    let p = plotted.join("plots");
    // Three top-view panels (start, middle, end) of 720 px side by side.
    assert_eq!(png_size(&p.join("top_view.png")), (3 * 720, 56 + 720 + 44));
    assert_eq!(png_size(&p.join("snapshot_3d.png")), (1200, 1000));
    assert_eq!(png_size(&p.join("spread.png")), (1200, 800));
    assert_eq!(png_size(&p.join("formation_error.png")), (1200, 800));
    for stem in ["top_view", "snapshot_3d", "spread", "formation_error"] {
        let svg = std::fs::read_to_string(p.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{stem}.svg");
    }
    let svg = std::fs::read_to_string(p.join("top_view.svg")).unwrap();
    assert!(svg.contains("x [m]") && svg.contains("y [m]") && svg.contains("t = 6 s"));

    // --quiet: nothing at all on stdout, the same files.
    let quiet = tmp.path().join("quiet");
    assert_eq!(run_ok(&file, &quiet, &["--plots", "--quiet"]), "");
    assert_eq!(
        std::fs::read(quiet.join("plots/spread.csv")).unwrap(),
        std::fs::read(p.join("spread.csv")).unwrap()
    );
}

#[test]
fn the_spread_is_max_minus_min_of_the_traces_q_minus_rho_at_every_row() {
    // Offsets that switch at 25, 50 and 75 s (Section 4.5), inertial frame.
    let tmp = tempfile::tempdir().unwrap();
    let file = repo("scenarios/paper/switching.toml");
    let sc = scenario(&file);
    let out = tmp.path().join("sw");
    run_ok(&file, &out, &["--plots"]);
    let (th, trace) = read_csv(&out.join("trace.csv"));
    let (sh, spread) = read_csv(&out.join("plots/spread.csv"));
    assert_eq!(sh, ["t", "x", "y", "altitude", "psi"]);
    assert_eq!(spread.len(), trace.len(), "one spread sample per trace row");
    let columns = ["x", "y", "altitude", "psi"];
    let dt = sc.sim.dt;
    let mut moved = [false; 4];
    for (row, s) in trace.iter().zip(&spread) {
        assert_eq!(row[0], s[0], "same instants");
        // The simulation's own time, k·dt.
        let t = (row[0] / dt).round() * dt;
        for (c, name) in columns.iter().enumerate() {
            let v: Vec<f64> = sc
                .agents
                .iter()
                .map(|a| row[col(&th, &format!("{}.{name}", a.id))] - a.offsets.eval(t, 0.0)[c])
                .collect();
            let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            assert_eq!(s[1 + c], max - min, "t = {}, {name}", row[0]);
            moved[c] |= s[1 + c] > 1e-3;
        }
    }
    assert!(moved[0] && moved[1], "x and y spreads are not trivial");

    // The spread does not depend on what the trace keeps, or on a trace at all.
    let less = tmp.path().join("less");
    run_ok(&file, &less, &["--plots", "--trace-agents", "L"]);
    let none = tmp.path().join("none");
    run_ok(&file, &none, &["--plots", "--no-trace"]);
    assert!(!none.join("trace.csv").exists());
    let bytes = |d: &Path| std::fs::read(d.join("plots/spread.csv")).unwrap();
    assert_eq!(bytes(&less), bytes(&out));
    assert_eq!(bytes(&none), bytes(&out));
}

/// swarm_grid.toml (leader + 24 followers) shortened to `t_final`.
fn short_swarm_grid(dir: &Path, t_final: f64) -> PathBuf {
    let src = std::fs::read_to_string(repo("scenarios/examples/swarm_grid.toml"))
        .unwrap()
        .replace("t_final = 60.0", &format!("t_final = {t_final}"))
        .replace("settle_time = 50.0", "settle_time = 0.0");
    assert!(src.contains(&format!("t_final = {t_final}")));
    let path = dir.join("swarm_grid.toml");
    std::fs::write(&path, src).unwrap();
    path
}

#[test]
fn the_histogram_counts_every_follower_and_ends_at_the_largest_error() {
    let tmp = tempfile::tempdir().unwrap();
    let file = short_swarm_grid(tmp.path(), 3.0);
    let sc = scenario(&file);
    let out = tmp.path().join("grid");
    run_ok(&file, &out, &["--plots", "--plot-edges"]);
    let (h, bins) = read_csv(&out.join("plots/formation_error.csv"));
    assert_eq!(h, ["bin_start_m", "bin_end_m", "count"]);
    let total: f64 = bins.iter().map(|b| b[2]).sum();
    assert_eq!(total, 24.0, "one count per follower");
    assert_eq!(bins[0][0], 0.0);
    for w in bins.windows(2) {
        assert_eq!(w[0][1], w[1][0], "contiguous bins");
    }

    // The final errors from the trace's last row: ‖(q_i − q_L) − (ρ_i − ρ_L)‖.
    let (th, trace) = read_csv(&out.join("trace.csv"));
    let last = trace.last().unwrap();
    let q = |id: &str| ["x", "y", "altitude"].map(|c| last[col(&th, &format!("{id}.{c}"))]);
    let t = sc.sim.t_final;
    let rho_l = sc.agents[0].offsets.eval(t, 0.0);
    let ql = q("L");
    let errors: Vec<f64> = sc.agents[1..]
        .iter()
        .map(|a| {
            let (qi, ri) = (q(&a.id), a.offsets.eval(t, 0.0));
            (0..3)
                .map(|c| ((qi[c] - ql[c]) - (ri[c] - rho_l[c])).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let max = errors.iter().copied().fold(0.0, f64::max);
    let end = bins.last().unwrap()[1];
    assert!(
        (end - max).abs() <= 1e-9 * max,
        "histogram ends at {end}, largest error {max}"
    );
    assert!(max > 0.01, "the team is still gathering at 3 s: {max}");
    // Each error in the bin the CSV says (counted again from the trace).
    let width = end / bins.len() as f64;
    let mut counts = vec![0.0; bins.len()];
    for e in &errors {
        counts[((e / width) as usize).min(bins.len() - 1)] += 1.0;
    }
    assert_eq!(counts, bins.iter().map(|b| b[2]).collect::<Vec<_>>());
}

#[test]
fn plot_times_choose_the_panels_and_bad_ones_are_input_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let file = repo("scenarios/examples/formation_triangle.toml");
    let out = tmp.path().join("two");
    run_ok(&file, &out, &["--plots", "--plot-times", "0,4.5"]);
    assert_eq!(
        png_size(&out.join("plots/top_view.png")),
        (2 * 720, 56 + 720 + 44)
    );
    let svg = std::fs::read_to_string(out.join("plots/top_view.svg")).unwrap();
    assert!(svg.contains("t = 4.5 s") && !svg.contains("(end)"));

    let out = tmp.path().join("grid");
    run_ok(&file, &out, &["--plots", "--plot-times", "0,1,2,3,12"]);
    assert_eq!(
        png_size(&out.join("plots/top_view.png")),
        (3 * 720, 56 + 2 * 720 + 44)
    );

    // (arguments, what the error says, whether it is rotorsync's one line
    // rather than clap's usage message)
    for (args, says, own) in [
        (
            &["--plots", "--plot-times", "13"][..],
            "--plot-times: 13 s",
            true,
        ),
        (
            &["--plots", "--plot-times=-1"][..],
            "--plot-times: -1 s",
            true,
        ),
        (
            &["--plots", "--plot-times", "0,1,2,3,4,5,6,7,8,9"][..],
            "1 to 9",
            true,
        ),
        (&["--plot-times", "1"][..], "--plots", false),
        (&["--plot-edges"][..], "--plots", false),
    ] {
        let bad = tmp.path().join("bad");
        let (code, _, stderr) = run(&file, &bad, args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        if own {
            assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        }
        assert!(!bad.join("trace.csv").exists(), "{args:?}: nothing run");
    }
}

#[test]
fn a_large_team_gets_png_only_scatter_figures() {
    // 2 500 agents (above the SVG limit of 2 000), a few steps.
    let tmp = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(repo("scenarios/examples/swarm_grid.toml"))
        .unwrap()
        .replace("t_final = 60.0", "t_final = 0.02")
        .replace("record_every = 0.1", "record_every = 0.01")
        .replace("count = 24", "count = 2499")
        .replace("columns = 6", "columns = 50")
        .replace(
            "[-3.0, -3.0, 1.0], max = [3.0, 3.0, 1.0]",
            "[-40.0, -40.0, 1.0], max = [40.0, 40.0, 1.0]",
        )
        .replace("settle_time = 50.0", "settle_time = 0.0");
    assert!(src.contains("count = 2499"));
    let file = tmp.path().join("big.toml");
    std::fs::write(&file, src).unwrap();
    let out = tmp.path().join("big");
    // A stale SVG from an earlier run into the same folder goes away.
    std::fs::create_dir_all(out.join("plots")).unwrap();
    std::fs::write(out.join("plots/top_view.svg"), "<svg/>").unwrap();
    run_ok(&file, &out, &["--plots", "--no-trace"]);
    let p = out.join("plots");
    assert_eq!(png_size(&p.join("top_view.png")), (3 * 720, 56 + 720 + 44));
    assert_eq!(png_size(&p.join("snapshot_3d.png")), (1200, 1000));
    assert!(!p.join("top_view.svg").exists() && !p.join("snapshot_3d.svg").exists());
    assert!(p.join("spread.svg").exists() && p.join("formation_error.svg").exists());
    let (_, bins) = read_csv(&p.join("formation_error.csv"));
    assert_eq!(
        bins.iter().map(|b| b[2]).sum::<f64>(),
        2499.0,
        "every follower"
    );
    assert_eq!(bins.len(), 50, "⌈√2499⌉ bins");
    let (_, spread) = read_csv(&p.join("spread.csv"));
    assert_eq!(spread.len(), 3, "t = 0, 0.01, 0.02");
}
