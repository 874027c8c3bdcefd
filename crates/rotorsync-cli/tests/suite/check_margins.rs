//! `rotorsync check`'s delay margins: the figures it prints for the paper's
//! graph and gains are consistent with the characteristic equation, the
//! spectrum it prints and the library; the summary's bounds bracket the full
//! analysis's margins; the control period enters the sampled figure.

use assert_cmd::Command;
use rotorsync::Scenario;
use rotorsync::graph::delay::{Analysis, DelayMargin, scenario_delay_margins};
use rotorsync::graph::{Complex64, ModeModel};
use rotorsync::paper::{CONSENSUS_GAINS as TABLE7, VEHICLE as TABLE2};
use std::path::{Path, PathBuf};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../")
        .join(rel)
}

fn check(args: &[&str], path: &Path) -> String {
    let o = Command::cargo_bin("rotorsync")
        .unwrap()
        .arg("check")
        .args(args)
        .arg(path)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// The text after `prefix` up to `end`.
fn between<'a>(s: &'a str, prefix: &str, end: &str) -> &'a str {
    let at = s
        .find(prefix)
        .unwrap_or_else(|| panic!("no `{prefix}` in `{s}`"))
        + prefix.len();
    let tail = &s[at..];
    &tail[..tail
        .find(end)
        .unwrap_or_else(|| panic!("no `{end}` in `{tail}`"))]
}

/// "1.1622 ms" or "1.9396 s" in seconds.
fn seconds(s: &str) -> f64 {
    let (v, unit) = s.trim().split_once(' ').unwrap();
    let v: f64 = v.parse().unwrap();
    match unit {
        "s" => v,
        "ms" => v * 1e-3,
        _ => panic!("unit `{unit}`"),
    }
}

/// "3.0000" or "3.6543-1.5868i".
fn complex(s: &str) -> Complex64 {
    let s = s.trim();
    match s[1..].find(['+', '-']) {
        Some(k) if s.ends_with('i') => Complex64::new(
            s[..k + 1].parse().unwrap(),
            s[k + 1..s.len() - 1].parse().unwrap(),
        ),
        _ => Complex64::new(s.parse().unwrap(), 0.0),
    }
}

/// The whole periods of a sampled figure: "0 periods (…" or "1939 period(s)
/// = …"; −1 for "not stable…" or "no bound…".
fn periods(s: &str) -> i64 {
    let s = s.trim_start().trim_start_matches("≥ ");
    if s.starts_with("not stable") || s.starts_with("no bound") {
        return -1;
    }
    s.split_whitespace().next().unwrap().parse().unwrap()
}

/// The margin lines of the first graph, by channel name.
fn margin_lines(out: &str) -> Vec<(String, String)> {
    let block = &out[out.find("  delay margins (").expect("no delay margins")..];
    block
        .lines()
        .skip(1)
        .take(4)
        .map(|l| {
            let l = l.trim_start();
            let (name, rest) = l.split_once(' ').unwrap();
            (name.to_string(), rest.trim_start().to_string())
        })
        .collect()
}

#[test]
fn the_paper_figures_satisfy_the_characteristic_equation() {
    let path = repo("scenarios/paper/consensus.toml");
    let out = check(&[], &path);
    let lines = margin_lines(&out);
    assert_eq!(
        lines.iter().map(|l| l.0.as_str()).collect::<Vec<_>>(),
        ["x", "y", "altitude", "psi"]
    );
    let spectrum = between(&out, "followers' eigenvalues λ = {", "}");
    let eigen: Vec<Complex64> = spectrum.split(", ").map(complex).collect();
    let models = [
        ModeModel::translational(TABLE7.k_x, TABLE7.K_x),
        ModeModel::translational(TABLE7.k_y, TABLE7.K_y),
        ModeModel::altitude(TABLE7.K_z1, TABLE7.K_z2, TABLE2.m),
        ModeModel::yaw(TABLE7.K_psi1, TABLE7.K_psi2, TABLE2.izz),
    ];
    let period = seconds(&format!("{} s", between(&out, "held over T = ", " s")));
    assert_eq!(period, 1e-3);
    let sc =
        Scenario::from_toml_str(&std::fs::read_to_string(&path).unwrap(), "consensus").unwrap();
    let lib = &scenario_delay_margins(&sc, Analysis::Dense).unwrap()[0];
    let mut taus = Vec::new();
    for ((name, line), m) in lines.iter().zip(models) {
        let tau = seconds(between(line, "uniform τ* = ", " (ω"));
        let omega: f64 = between(line, "(ω = ", " rad/s)").parse().unwrap();
        let lambda = complex(between(line, " at λ = ", ", sampled"));
        // λ is one of the printed eigenvalues and τ*, ω a root on the axis
        // (to the 5 digits printed).
        assert!(
            eigen.iter().any(|&e| (e - lambda).norm() < 1e-4),
            "{name}: {lambda}"
        );
        let p = m.uniform_delay();
        let s = Complex64::new(0.0, omega);
        let r = p.characteristic(lambda, tau, s).norm()
            / (p.undelayed(s).norm() + (lambda * p.delayed(s)).norm());
        assert!(r < 1e-3, "{name}: residual {r} at τ {tau}, ω {omega}");
        // Every other printed eigenvalue tolerates at least as much.
        for &e in &eigen {
            assert!(rotorsync::graph::delay::uniform_margin(&m, e).tau() >= tau * (1.0 - 1e-4));
        }
        // The sampled loop: whole periods, below τ*, and the hold costs
        // less than a period more than T/2.
        let sampled = between(line, ", sampled ", "; neighbours");
        let d = periods(sampled);
        assert!(d >= 0, "{name}: {sampled}");
        assert!(
            (d as f64) * period <= tau,
            "{name}: {d} periods vs τ* {tau}"
        );
        assert!(
            (d + 1) as f64 * period > tau - period,
            "{name}: {d} periods vs τ* {tau}"
        );
        if d > 0 {
            let shown = seconds(between(sampled, "= ", " (unstable"));
            assert!(
                (shown - d as f64 * period).abs() < 1e-9,
                "{name}: {sampled}"
            );
        }
        // The library says the same.
        let c = &lib.channels.0[taus.len()];
        assert!((c.uniform.tau() - tau).abs() <= 1e-4 * tau, "{name}");
        assert_eq!(c.sampled.key(), d as f64, "{name}");
        if c.neighbours.continuous == Some(DelayMargin::Unbounded) {
            assert!(line.contains("; neighbours any delay"), "{name}: {line}");
        }
        taus.push((tau, name.clone()));
    }
    // The binding channel has the least τ*: altitude, about a millisecond.
    let least = taus.iter().min_by(|a, b| a.0.total_cmp(&b.0)).unwrap();
    let binding = between(&out, "binding channel: ", " (");
    assert_eq!(binding, least.1);
    assert_eq!(binding, lib.binding().name());
    assert!(least.0 < 2e-3, "{least:?}");
}

/// A leader and `n − 1` followers on a generated graph (as check_scale.rs).
fn swarm(n: usize, graph: &str, control_period: &str) -> String {
    format!(
        r#"name = "swarm"
[sim]
dt = 0.001
t_final = 1.0
{control_period}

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

#[test]
fn the_summary_bounds_bracket_the_full_margins() {
    // 80 agents: the summary's lower bounds (the eigenvalue region) and
    // upper bounds (λ_min) against the full analysis's exact margins.
    let dir = tempfile::tempdir().unwrap();
    for (name, graph) in [
        ("random", r#"{ kind = "random_in", k = 2, seed = 9 }"#),
        ("grid", r#"{ kind = "grid", columns = 9 }"#),
        (
            "nearest",
            r#"[{ kind = "nearest", k = 2, by = "initial" }, { kind = "star" }]"#,
        ),
    ] {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, swarm(80, graph, "")).unwrap();
        let summary = check(&[], &path);
        let full = check(&["--full"], &path);
        assert!(
            summary.contains("margins over it are lower bounds"),
            "{summary}"
        );
        let mut lowers = Vec::new();
        for ((ch, s), (_, f)) in margin_lines(&summary).iter().zip(margin_lines(&full)) {
            let exact = seconds(between(&f, "uniform τ* = ", " (ω"));
            // "no bound" where a λ of the region is unstable without delay.
            let lower = if s.starts_with("uniform no bound") {
                0.0
            } else {
                seconds(between(s, "uniform τ* ≥ ", " (ω"))
            };
            let upper = seconds(between(s, "), τ* = ", " (ω"));
            let slack = 1e-4;
            assert!(
                lower <= exact * (1.0 + slack) && exact <= upper * (1.0 + slack),
                "{name} {ch}: {lower} ≤ {exact} ≤ {upper}"
            );
            let d_exact = periods(between(&f, ", sampled ", "; neighbours"));
            let sampled = between(s, "; sampled ", "; neighbours");
            let d_lower = periods(sampled);
            let d_upper = periods(
                sampled[..sampled.find(" at λ_min").unwrap()]
                    .rsplit_once(", ")
                    .unwrap()
                    .1,
            );
            assert!(
                d_lower <= d_exact && d_exact <= d_upper,
                "{name} {ch}: {d_lower} {d_exact} {d_upper}"
            );
            lowers.push((s.starts_with("uniform no bound"), lower, ch.clone()));
        }
        // The binding channel by the bounds is the least lower bound, unless
        // a channel has none.
        let binding = between(&summary, "    binding channel", "\n");
        if lowers.iter().any(|l| l.0) {
            assert!(
                binding.starts_with(": not decided by the bounds"),
                "{name}: {binding}"
            );
        } else {
            let least = lowers.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
            assert!(
                binding.starts_with(&format!(" (by the bounds): {} (", least.2)),
                "{name}: {binding}"
            );
        }
    }
}

#[test]
fn the_control_period_sets_the_sampled_figure() {
    // A 3-agent scenario with control every 2 ms: the x channel tolerates
    // about (τ* − T/2)/T whole periods of T = 2 ms.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("slow.toml");
    std::fs::write(
        &path,
        swarm(3, r#"{ kind = "complete" }"#, "control_period = 0.002"),
    )
    .unwrap();
    let out = check(&[], &path);
    assert!(out.contains("held over T = 0.002 s"), "{out}");
    let (_, x) = &margin_lines(&out)[0];
    let tau = seconds(between(x, "uniform τ* = ", " (ω"));
    let d = periods(between(x, ", sampled ", "; neighbours")) as f64;
    let estimate = (tau - 0.001) / 0.002;
    assert!((d - estimate).abs() <= 1.0, "{d} periods, τ* = {tau}");
}

/// With a `[network]`, `check` sets the ages of information its links give
/// beside the sampled margin of the delay model in force: the uniform
/// example's 1 ms (10 periods) is within the 11 periods altitude tolerates,
/// 1.2 ms (12) beyond; under `neighbours` every channel tolerates any delay.
#[test]
fn check_sets_the_network_against_the_margin() {
    let tmp = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(repo("scenarios/examples/network_uniform.toml")).unwrap();
    let within = check(&[], &repo("scenarios/examples/network_uniform.toml"));
    assert!(
        within.contains("the information used is 10 to 10 control period(s) old"),
        "{within}"
    );
    assert!(
        within.contains(
            "predicted under `uniform`: within the margin: altitude tolerates 11 period(s)"
        ),
        "{within}"
    );
    let beyond = tmp.path().join("beyond.toml");
    std::fs::write(
        &beyond,
        src.replace("latency = 0.001 ", "latency = 0.0012 "),
    )
    .unwrap();
    let out = check(&[], &beyond);
    assert!(
        out.contains("predicted under `uniform`: beyond the margin: altitude tolerates 11 period(s) of constant delay, the newest information is already 12"),
        "{out}"
    );
    let neighbours = tmp.path().join("neighbours.toml");
    std::fs::write(
        &neighbours,
        src.replace("delay_model = \"uniform\"", "delay_model = \"neighbours\""),
    )
    .unwrap();
    let out = check(&[], &neighbours);
    assert!(
        out.contains("predicted under `neighbours`: within the margin: every channel tolerates any number of periods"),
        "{out}"
    );
    // Without a [network] nothing of it is printed.
    let none = check(&[], &repo("scenarios/paper/consensus.toml"));
    assert!(!none.contains("  network:"), "{none}");
}
