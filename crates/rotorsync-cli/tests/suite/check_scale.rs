//! `rotorsync check` at scale: the summary above `SUMMARY_ABOVE` agents,
//! `--full`, and its limit.

use assert_cmd::Command;
use rotorsync::Scenario;
use rotorsync::graph::SlowestOptions;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn rotorsync() -> Command {
    Command::cargo_bin("rotorsync").expect("binary built")
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../")
        .join(rel)
}

/// A leader and `n − 1` followers from a group on a generated graph.
fn swarm(n: usize, graph: &str) -> String {
    format!(
        r#"name = "swarm"
description = "Leader and {f} followers"
[sim]
dt = 0.001
t_final = 1.0

[[agents]]
id = "L"
initial = {{ altitude = 1.0 }}
controller = {{ kind = "leader", references = {{ altitude = "1.0" }} }}

[[groups]]
count = {f}
id = "F{{i}}"
controller = {{ kind = "follower", gains = {{ gravity_feedforward = true }} }}
initial = {{ layout = "grid", spacing = 2.0, center = [0.0, 0.0, 1.0] }}

[graph]
generate = {graph}
"#,
        f = n - 1
    )
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn check(args: &[&str], path: &Path) -> (Option<i32>, String, String) {
    let o = rotorsync()
        .arg("check")
        .args(args)
        .arg(path)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8(o.stdout).unwrap(),
        String::from_utf8(o.stderr).unwrap(),
    )
}

/// The number after `prefix` on the line that has it.
fn number_after(s: &str, prefix: &str) -> f64 {
    let at = s
        .find(prefix)
        .unwrap_or_else(|| panic!("no `{prefix}` in:\n{s}"))
        + prefix.len();
    let tail = &s[at..];
    let end = tail.find([' ', ',', '}']).unwrap_or(tail.len());
    tail[..end]
        .parse()
        .unwrap_or_else(|e| panic!("`{}`: {e}", &tail[..end]))
}

#[test]
fn two_thousand_agents_get_a_fast_sparse_summary() {
    let dir = tempfile::tempdir().unwrap();
    let text = swarm(2000, r#"{ kind = "random_in", k = 3, seed = 4 }"#);
    let path = write(&dir, "swarm.toml", &text);
    let start = Instant::now();
    let (code, s, err) = check(&[], &path);
    let took = start.elapsed();
    assert_eq!(code, Some(0), "{err}");
    // The dense analysis of 1 999 followers (a 2000 × 2000 Schur
    // decomposition) takes minutes; the summary well under a second.
    assert!(took < Duration::from_secs(20), "{took:?}");
    assert!(s.lines().count() < 40, "{s}");
    for absent in [
        "Laplacian L = Δ − A",
        "eig(L)",
        "->",
        "followers' eigenvalues",
    ] {
        assert!(!s.contains(absent), "`{absent}` in the summary:\n{s}");
    }
    for present in [
        "agents: 2000; roles: leader × 1, follower × 1999",
        "… and 1995 more",
        "graph from t = 0 s: 5997 edge(s)",
        "in-degree of the followers: 3 to 3 edge(s)",
        "every follower is reachable from it",
        "fastest mode: |λ| ≤ 6.0000",
    ] {
        assert!(s.contains(present), "no `{present}` in:\n{s}");
    }
    // λ_min as the library computes it, to the 5 digits printed.
    let sc = Scenario::from_toml_str(&text, "swarm").unwrap();
    let want = sc.graphs[0]
        .1
        .reduced_laplacian_slowest_mode(0, &SlowestOptions::default())
        .unwrap()
        .lambda;
    let got = number_after(&s, "slowest mode λ_min = ");
    assert!((got - want).abs() < 1e-4 * want, "{got} vs {want}");
    // One slowest and one fastest prediction per channel.
    assert_eq!(s.matches("(λ_min)").count(), 4, "{s}");
    assert_eq!(s.matches("(at the bound").count(), 4, "{s}");
    assert!(!s.contains("UNSTABLE"), "{s}");
}

#[test]
fn full_beyond_the_limit_is_refused_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "big.toml", &swarm(5001, r#"{ kind = "star" }"#));
    let (code, out, err) = check(&["--full"], &path);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(out.is_empty(), "{out}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("big.toml"), "{err}");
    assert!(
        err.contains("5001 agents is beyond the limit of 5000"),
        "{err}"
    );
    // Without --full the same file is summarised.
    let (code, out, err) = check(&[], &path);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("slowest mode λ_min = 1.0000"), "{out}");
}

#[test]
fn the_summary_agrees_with_the_full_analysis() {
    // 80 agents: summary by default, everything with --full; the summary's
    // λ_min is the least of the dense eigenvalues that --full lists.
    let dir = tempfile::tempdir().unwrap();
    for (name, graph) in [
        ("random", r#"{ kind = "random_in", k = 2, seed = 9 }"#),
        ("grid", r#"{ kind = "grid", columns = 9 }"#),
        ("chain", r#"{ kind = "chain" }"#),
    ] {
        let path = write(&dir, &format!("{name}.toml"), &swarm(80, graph));
        let (code, summary, err) = check(&[], &path);
        assert_eq!(code, Some(0), "{err}");
        assert!(!summary.contains("Laplacian L"), "{summary}");
        let (code, full, err) = check(&["--full"], &path);
        assert_eq!(code, Some(0), "{err}");
        assert!(full.contains("Laplacian L = Δ − A"), "{full}");
        assert!(full.lines().any(|l| l.contains(" -> ")), "{full}");
        let list = &full[full.find("followers' eigenvalues λ = {").unwrap()..];
        let list = &list[list.find('{').unwrap() + 1..list.find('}').unwrap()];
        let dense = list
            .split(", ")
            .map(|z| {
                // "a", "a+bi" or "a-bi": the real part.
                let end = z[1..].find(['+', '-']).map_or(z.len(), |k| k + 1);
                z[..end].parse::<f64>().unwrap()
            })
            .fold(f64::INFINITY, f64::min);
        let sparse = number_after(&summary, "slowest mode λ_min = ");
        assert!(
            (sparse - dense).abs() <= 5e-5 + 1e-4 * dense,
            "{name}: summary {sparse}, dense {dense}"
        );
    }
}

#[test]
fn shipped_scenarios_print_the_same_with_and_without_full() {
    // Every shipped scenario up to the summary size; the large ones summarise.
    let mut seen = 0;
    for folder in ["scenarios/examples", "scenarios/paper"] {
        for entry in std::fs::read_dir(repo(folder)).unwrap() {
            let path = entry.unwrap().path();
            let (code, plain, _) = check(&[], &path);
            if code != Some(0) {
                continue; // tuning files are not scenarios
            }
            if plain.contains("summary above 60 agents") {
                // A large shipped swarm (swarm_1000): the summary, with
                // the sparse slowest mode and no dense lines.
                assert!(
                    plain.contains("slowest mode λ_min = "),
                    "{}",
                    path.display()
                );
                assert!(!plain.contains("Laplacian L"), "{}", path.display());
                continue;
            }
            let (_, full, _) = check(&["--full"], &path);
            assert_eq!(plain, full, "{}", path.display());
            assert!(plain.contains("agents:\n"), "{}", path.display());
            seen += 1;
        }
    }
    assert!(seen >= 20, "{seen}");
}
