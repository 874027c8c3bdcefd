//! Every scenario in `scenarios/examples/` parses, validates and runs to its
//! final time without diverging (the longest swarms to a time of their
//! own, [`SHORTENED`]), and shows what it is there to show
//! ([`what_it_shows`]). The examples are documentation
//! (`docs/scenario.md` points to them), so a change of the file format or of
//! the controllers that breaks one of them must fail here.

use rotorsync::{Outcome, Scenario, Simulation};
use std::path::{Path, PathBuf};

/// Examples left out of the run, with the bug that stops them. Each entry
/// must name a file that exists, so a fixed bug is not forgotten here.
const SKIP: &[(&str, &str)] = &[];

/// Examples that must exist: the six basic ones and one per feature.
const EXPECTED: &[&str] = &[
    "free_fall",
    "hover",
    "rotor_schedule",
    "wind_gust",
    "leader_step",
    "leader_helix",
    "formation_triangle",
    "leader_frame",
    "switching_graph",
    "leaderless",
    "adjacency",
    "six_agents",
    "actuator_limits",
    "gyroscopic",
    "printed_variant",
    "per_agent_vehicle",
    "swarm_grid",
    "swarm_gather",
    "swarm_1000",
    "gust_hover",
    "noisy_sensors",
    "network_lossy",
    "network_delayed",
    "network_event_triggered",
    "network_range",
    "network_uniform",
];

/// Examples run only up to a time of their own (to keep this test short),
/// with what that part of the run shows.
const SHORTENED: &[(&str, f64, &str)] = &[
    (
        "swarm_gather",
        60.0,
        "100 agents for 120 s; by 60 s the bounded gathering is over and every channel in consensus",
    ),
    (
        "swarm_1000",
        20.0,
        "1 000 agents for 30 s; by 20 s every channel is in consensus",
    ),
];

fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/examples")
}

/// `scenarios/examples/*.toml`, sorted by name.
fn example_files() -> Vec<PathBuf> {
    let dir = examples_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("readable directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .and_then(|s| s.to_str())
        .expect("UTF-8 file name")
        .to_string()
}

/// Parses, validates and runs one example; `Err` says what went wrong.
fn run_example(path: &Path) -> Result<(), String> {
    let src = std::fs::read_to_string(path).map_err(|e| format!("cannot read: {e}"))?;
    let sc = Scenario::from_toml_str(&src, &stem(path)).map_err(|e| format!("invalid: {e}"))?;
    let mut sim = Simulation::new(sc.clone()).map_err(|e| format!("cannot build: {e}"))?;
    // The large swarms on two threads (bit-identical to one).
    if sc.agents.len() >= 1000 {
        sim.set_threads(2).map_err(|e| format!("threads: {e}"))?;
    }
    let name = stem(path);
    let t_end = match SHORTENED.iter().find(|(n, ..)| *n == name) {
        Some(&(_, t, _)) => {
            sim.advance_to(t);
            t
        }
        None => {
            sim.run();
            sc.sim.t_final
        }
    };
    let out = sim.outcome();
    if let Some(f) = &out.failure {
        return Err(format!("failed: {f}"));
    }
    if t_end == sc.sim.t_final && out.steps != sc.sim.steps {
        return Err(format!("ran {} of {} steps", out.steps, sc.sim.steps));
    }
    if (out.t_end - t_end).abs() > sc.sim.dt {
        return Err(format!("stopped at t = {} instead of {t_end}", out.t_end));
    }
    // Every metric that was computed is a number (no NaN leaking out of a run
    // that was not flagged as diverged).
    if let Some(opi) = out.metrics.opi
        && !opi.is_finite()
    {
        return Err(format!("OPI is {opi}"));
    }
    for p in &out.metrics.pairs {
        for (ch, e) in [
            ("x", p.x),
            ("y", p.y),
            ("altitude", p.altitude),
            ("psi", p.psi),
        ] {
            if !(e.iae.is_finite() && e.itae.is_finite() && e.ise.is_finite()) {
                return Err(format!("pair {:?} channel {ch}: {e:?}", p.pair));
            }
        }
    }
    what_it_shows(&name, &out)
}

/// Every channel in consensus (spread within its tolerance, 5 % of the
/// initial one) from `t` on, and still at the end of the run.
fn in_consensus_by(out: &Outcome, t: f64) -> Result<(), String> {
    let c = out
        .metrics
        .consensus
        .as_ref()
        .ok_or("no consensus metrics")?;
    for (ch, m) in c.iter() {
        if m.time.is_none_or(|tc| tc > t) || m.final_spread > m.tolerance {
            return Err(format!("{ch:?} not in consensus by {t} s: {m:?}"));
        }
    }
    Ok(())
}

/// The network metrics of a run with `[network]`.
fn network(out: &Outcome) -> Result<&rotorsync::network::NetworkMetrics, String> {
    out.metrics
        .network
        .as_ref()
        .ok_or_else(|| "no network metrics".into())
}

/// `x` within `tol` of `want`.
fn near(what: &str, x: f64, want: f64, tol: f64) -> Result<(), String> {
    if (x - want).abs() <= tol {
        Ok(())
    } else {
        Err(format!("{what} = {x}, expected {want} ± {tol}"))
    }
}

/// What an example is there to show, beyond running without diverging.
fn what_it_shows(name: &str, out: &Outcome) -> Result<(), String> {
    match name {
        // Gathering from a 50 m box with bounded consensus commands (without
        // them the same file diverges within 0.4 s): every channel in
        // consensus (spread within 5 % of the initial one) by 55 s, and
        // still at 60 s (48 s and 46 s for x and y when this was written).
        "swarm_gather" => in_consensus_by(out, 55.0),
        // A thousand agents gathering from a 50 m box on nearest neighbours
        // plus the leader's broadcast: every channel in consensus by 18 s
        // and still at 20 s (x at 15.8 s when this was written).
        "swarm_1000" => in_consensus_by(out, 18.0),
        // The paper's consensus under IMU-grade attitude and rates and a
        // noisy position fix: every channel in consensus by 4.5 s (x at
        // 3.8 s when this was written), measured on the true states.
        "noisy_sensors" => in_consensus_by(out, 4.5),
        // Consensus over lossy links: x and y within 4 s as in 4.1, the
        // achieved loss rate that of the configuration (10 % Bernoulli on
        // three links, 1/6 on the bursty one, plus the 2 s failure of
        // L -> F1, 2 000 of its 10 000 messages).
        "network_lossy" => {
            in_consensus_by(out, 4.0)?;
            let n = network(out)?;
            let e = n.edges.as_ref().ok_or("no edge metrics")?;
            // Of the messages the channel carried (a failure drops first).
            let rate = |k: &str| {
                let m = &e[k];
                m.lost_channel as f64 / (m.sent - m.lost_link_down - m.in_flight) as f64
            };
            for k in ["L->F1", "L->F2", "F2->F1"] {
                near(&format!("{k} loss"), rate(k), 0.1, 0.012)?;
            }
            near("F1->F2 loss", rate("F1->F2"), 1.0 / 6.0, 0.03)?;
            if e["L->F1"].lost_link_down != 2000 {
                return Err(format!("L->F1 down: {:?}", e["L->F1"]));
            }
            Ok(())
        }
        // Delayed links: nothing lost, the information used at most one
        // period + jitter + the slow link's 40 ms old, the run as good as
        // with ideal links (six_agents.toml: formation RMS error 0.042 m).
        "network_delayed" => {
            let n = network(out)?;
            let max = n.age.max.ok_or("no age")?;
            if n.lost != 0 || max > 0.01 + 0.001 + 0.04 + 1e-9 || n.stale == 0 {
                return Err(format!("{n:?}"));
            }
            let f = out.metrics.formation.ok_or("no formation metric")?;
            near("formation RMS error", f.rms_error, 0.042, 0.005)
        }
        // Event-triggered: far fewer broadcasts than the 6 × 20 000 of
        // periodic broadcasting, every agent silent for at most its 0.5 s
        // heartbeat, and the formation still kept.
        "network_event_triggered" => {
            let n = network(out)?;
            if n.broadcasts > 6 * 20_000 / 50 || n.age.max.is_none_or(|a| a > 0.5 + 1e-9) {
                return Err(format!("{n:?}"));
            }
            let f = out.metrics.formation.ok_or("no formation metric")?;
            near("formation RMS error", f.rms_error, 0.044, 0.005)
        }
        // Range-limited: the leader's broadcast is lost beyond 8 m and its
        // stale edges are left out; the team still holds the leader's
        // altitude (a spread of 4 cm at the end; 0.97 m without max_age).
        "network_range" => {
            let n = network(out)?;
            if n.lost_range == 0 || n.expired == 0 || n.age.max.is_none_or(|a| a > 0.2 + 1e-9) {
                return Err(format!("{n:?}"));
            }
            let c = out
                .metrics
                .consensus_of(rotorsync::Channel::Altitude)
                .ok_or("no consensus")?;
            if c.final_spread > 0.1 {
                return Err(format!("altitude spread {}", c.final_spread));
            }
            Ok(())
        }
        // The uniform delay model inside its margin: the own samples in the
        // consensus terms are 1 ms old like the neighbours', and altitude and
        // ψ still reach consensus (12 periods instead of 10 diverge: the
        // test uniform_margin.rs).
        "network_uniform" => {
            let n = network(out)?;
            let own = n.own_age.ok_or("no own age under uniform")?;
            if own.max.is_none_or(|a| (a - 0.001).abs() > 1e-9) {
                return Err(format!("own age {own:?}"));
            }
            for c in [rotorsync::Channel::Altitude, rotorsync::Channel::Psi] {
                let m = out.metrics.consensus_of(c).ok_or("no consensus")?;
                if m.time.is_none() || m.final_spread > 1e-3 * m.initial_spread {
                    return Err(format!("{c}: {m:?}"));
                }
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

#[test]
fn every_expected_example_exists() {
    let names: Vec<String> = example_files().iter().map(|p| stem(p)).collect();
    let missing: Vec<&&str> = EXPECTED
        .iter()
        .filter(|n| !names.iter().any(|m| m == *n))
        .collect();
    assert!(
        missing.is_empty(),
        "missing examples {missing:?} in {}",
        examples_dir().display()
    );
    for (name, ..) in SHORTENED {
        assert!(
            names.iter().any(|m| m == name),
            "shortened list names `{name}` but there is no such example"
        );
    }
    for (name, bug) in SKIP {
        assert!(
            names.iter().any(|m| m == name),
            "skip list names `{name}` ({bug}) but there is no such example"
        );
    }
}

#[test]
fn every_example_runs_to_the_end() {
    let files = example_files();
    assert!(
        files.len() >= EXPECTED.len(),
        "only {} examples found",
        files.len()
    );
    let mut failures = Vec::new();
    let mut ran = 0;
    for path in &files {
        let name = stem(path);
        if let Some((_, bug)) = SKIP.iter().find(|(n, _)| *n == name) {
            eprintln!("skipping {name}: {bug}");
            continue;
        }
        match run_example(path) {
            Ok(()) => ran += 1,
            Err(e) => failures.push(format!("{}: {e}", path.display())),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_eq!(ran + SKIP.len(), files.len());
}
