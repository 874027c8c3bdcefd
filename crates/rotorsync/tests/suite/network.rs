//! Issue 11, items 1, 4, 6, 8: the network between agents, end to end.
//!
//! * An ideal `[network]` (latency 0, no loss, a broadcast every control
//!   period; either delay model) gives traces and metrics bit-identical to
//!   no `[network]`, on scenarios with offsets, a leader frame and a
//!   switching graph.
//! * Same seed, same run on one thread and on two (a swarm large enough
//!   for the parallel path); another seed, another run.
//! * Adding an agent that nobody listens to changes neither the other
//!   agents' trajectories nor any other link's messages, over lossy links
//!   with random latency, jitter and random phases (the draws are keyed by
//!   names, not positions).
//! * Under `uniform` with a constant latency of m control periods and a
//!   broadcast every control period, every consensus term reads states
//!   exactly m control periods old, own state included; under
//!   `neighbours` the own state is current.
//! * The achieved loss rate and the ages match the configuration.

use crate::swarm;

use rotorsync::control::{ChannelSample, Command, Controller, OwnView, TeamView};
use rotorsync::model::Wrench;
use rotorsync::{Outcome, Scenario, Simulation, Trace};
use std::sync::{Arc, Mutex};

fn scenario(src: &str, name: &str) -> Scenario {
    Scenario::from_toml_str(src, name).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// `src` with a `[network]` table of `lines` appended.
fn with_network(src: &str, lines: &str) -> String {
    format!("{src}\n[network]\n{lines}\n")
}

fn run(sc: Scenario, threads: usize) -> (Outcome, Trace) {
    let mut sim = Simulation::with_sink(sc, Trace::new()).expect("builds");
    sim.set_threads(threads).expect("threads");
    assert_eq!(
        sim.threads(),
        threads.min(if sim.len() >= 64 { threads } else { 1 })
    );
    let out = sim.run();
    (out, sim.into_sink())
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Every trace value of the two runs, bit for bit.
fn same_trace(a: &Trace, b: &Trace, what: &str) {
    assert_eq!(a.columns, b.columns, "{what}: columns");
    assert_eq!(a.rows(), b.rows(), "{what}: rows");
    for k in 0..a.rows() {
        assert!(bits(a.row(k)) == bits(b.row(k)), "{what}: row {k} differs");
    }
}

/// The metrics as JSON (the shortest text that reads back to the same
/// bits), without the network's own.
fn metrics_json(o: &Outcome) -> String {
    let mut m = o.metrics.clone();
    m.network = None;
    serde_json::to_string(&m).unwrap()
}

#[test]
fn an_ideal_network_changes_nothing() {
    let files = [
        (
            "consensus",
            include_str!("../../../../scenarios/paper/consensus.toml"),
        ),
        (
            "formation_triangle",
            include_str!("../../../../scenarios/examples/formation_triangle.toml"),
        ),
        (
            "leader_frame",
            include_str!("../../../../scenarios/examples/leader_frame.toml"),
        ),
        (
            "switching_graph",
            include_str!("../../../../scenarios/examples/switching_graph.toml"),
        ),
        (
            "six_agents",
            include_str!("../../../../scenarios/examples/six_agents.toml"),
        ),
    ];
    let ideal = [
        "",
        "delay_model = \"neighbours\"\nlatency = 0.0\nloss = 0.0\njitter = 0.0\nphase = 0.0\nextrapolate = false",
        "delay_model = \"uniform\"\nlatency = { dist = \"constant\", value = 0.0 }",
        "loss = { model = \"bernoulli\", p = 0.0 }\nmax_age = 1e6\nrange = 1e9",
    ];
    for (name, src) in files {
        // Shortened: long enough for switches, steps and offsets to act.
        let src = src
            .replace("t_final = 500.0", "t_final = 60.0")
            .replace("t_final = 200.0", "t_final = 40.0");
        let (base, base_trace) = run(scenario(&src, name), 1);
        assert!(base.failure.is_none(), "{name}: {:?}", base.failure);
        for lines in ideal {
            let what = format!("{name} with [network] {lines:?}");
            let (out, trace) = run(scenario(&with_network(&src, lines), name), 1);
            same_trace(&base_trace, &trace, &what);
            assert_eq!(metrics_json(&base), metrics_json(&out), "{what}: metrics");
            let net = out.metrics.network.as_ref().expect("network metrics");
            assert_eq!((net.lost, net.stale, net.expired), (0, 0, 0), "{what}");
            assert_eq!(net.age.max, Some(0.0), "{what}: information is never old");
        }
    }
}

/// A swarm of `n` on lossy, delayed links.
fn lossy_swarm(n: usize, seed: u64) -> Scenario {
    let sw = swarm::Swarm {
        n,
        t_final: 0.3,
        record_every: 0.002,
        sim_extra: format!("seed = {seed}\n"),
        ..swarm::Swarm::default()
    };
    let lines = "loss = { model = \"gilbert_elliott\", p_gb = 0.05, p_bg = 0.3, loss_good = 0.02 }\n\
                 latency = { dist = \"exponential\", shift = 0.0005, mean = 0.002, max = 0.01 }\n\
                 broadcast_period = 0.002\nphase = \"random\"\njitter = 0.0007\nextrapolate = true\nrange = 1.2\nmax_age = 0.05";
    scenario(&with_network(&sw.toml(), lines), "swarm")
}

#[test]
fn same_seed_same_run_on_any_thread_count() {
    let one = run(lossy_swarm(80, 5), 1);
    let two = run(lossy_swarm(80, 5), 2);
    assert!(one.0.failure.is_none(), "{:?}", one.0.failure);
    same_trace(&one.1, &two.1, "1 vs 2 threads");
    assert_eq!(
        serde_json::to_string(&one.0.metrics).unwrap(),
        serde_json::to_string(&two.0.metrics).unwrap(),
        "1 vs 2 threads: metrics (network included)"
    );
    let net = one.0.metrics.network.as_ref().unwrap();
    assert!(
        net.lost_channel > 0 && net.lost_range > 0 && net.stale > 0,
        "{net:?}"
    );
    // Another seed: other losses and latencies, another trace.
    let other = run(lossy_swarm(80, 6), 2);
    let n_other = other.0.metrics.network.as_ref().unwrap();
    assert_ne!(n_other.lost_channel, net.lost_channel);
    let last = one.1.rows() - 1;
    assert_ne!(
        bits(one.1.row(last)),
        bits(other.1.row(last)),
        "seed 5 vs 6: same final row"
    );
}

/// Leader `L`, followers `F1`…`F4` (L → F1, L → F2, F1 → F3, F2 → F3,
/// F3 → F4, F4 → F2), and with `extra` a follower `X` inserted after `L`
/// that listens to F2 and to which nobody listens.
fn team(extra: bool) -> String {
    let mut s = String::from(
        "[sim]\ndt = 0.001\nt_final = 3.0\nrecord_every = 0.01\nseed = 9\n\n\
         [[agents]]\nid = \"L\"\ninitial = { altitude = 1.0 }\n\
         controller = { kind = \"leader\", references = { x = \"u(t-0.5)\", altitude = \"1 + 0.5*u(t-1)\" } }\n",
    );
    if extra {
        s += "\n[[agents]]\nid = \"X\"\ninitial = { x = 3.0, altitude = 2.0 }\ncontroller = { kind = \"follower\" }\n";
    }
    for (k, (x, y)) in [(0.5, 0.5), (-0.5, 0.5), (0.3, -0.6), (-0.4, -0.2)]
        .iter()
        .enumerate()
    {
        s += &format!(
            "\n[[agents]]\nid = \"F{}\"\ninitial = {{ x = {x}, y = {y}, altitude = 1.0 }}\ncontroller = {{ kind = \"follower\" }}\n",
            k + 1
        );
    }
    s += "\n[graph]\nedges = [\n  { from = \"L\", to = \"F1\" }, { from = \"L\", to = \"F2\" }, { from = \"F1\", to = \"F3\" },\n  \
          { from = \"F2\", to = \"F3\" }, { from = \"F3\", to = \"F4\" }, { from = \"F4\", to = \"F2\" },\n";
    if extra {
        s += "  { from = \"F2\", to = \"X\" },\n";
    }
    s += "]\n";
    with_network(
        &s,
        "loss = 0.15\nlatency = { dist = \"normal\", mean = 0.003, sd = 0.002, max = 0.01 }\n\
         broadcast_period = 0.002\nphase = \"random\"\njitter = 0.001\n\
         [[network.links]]\nfrom = \"F3\"\nto = \"F4\"\nloss = { model = \"gilbert_elliott\", p_gb = 0.1, p_bg = 0.2 }",
    )
}

#[test]
fn an_unrelated_agent_changes_no_other_draws() {
    let (a, ta) = run(scenario(&team(false), "team"), 1);
    let (b, tb) = run(scenario(&team(true), "team_x"), 1);
    assert!(a.failure.is_none() && b.failure.is_none());
    // Every column of the five agents of the first file, bit for bit.
    for name in &ta.columns {
        let (ca, cb) = (
            ta.column(name).unwrap(),
            tb.column(name).expect("same column"),
        );
        assert!(bits(&ca) == bits(&cb), "{name} differs after adding X");
    }
    // Every link's messages, the same.
    let (na, nb) = (a.metrics.network.unwrap(), b.metrics.network.unwrap());
    let (ea, eb) = (na.edges.unwrap(), nb.edges.unwrap());
    assert_eq!(ea.len() + 1, eb.len());
    for (k, e) in &ea {
        assert_eq!(Some(e), eb.get(k), "link {k}");
    }
    assert!(ea.values().map(|e| e.lost).sum::<u64>() > 100);
    // And X did hear F2.
    assert!(eb["F2->X"].delivered > 0);
}

/// What a recording controller saw at one control instant.
#[derive(Clone, Debug, Default)]
struct Seen {
    own: ChannelSample,
    consensus_own: ChannelSample,
    neighbours: Vec<ChannelSample>,
}

/// Hovers (thrust m·g, nothing else) and records its views.
#[derive(Debug)]
struct Recorder {
    mg: f64,
    seen: Arc<Mutex<Vec<Seen>>>,
}

impl Controller for Recorder {
    fn reset(&mut self, _: &TeamView<'_>, _: &OwnView<'_>) {}
    fn update(&mut self, team: &TeamView<'_>, _: &OwnView<'_>) -> Command {
        self.seen.lock().unwrap().push(Seen {
            own: *team.own(),
            consensus_own: *team.consensus_own(),
            neighbours: team.in_neighbours().map(|(s, _)| *s).collect(),
        });
        Command::Wrench(Wrench {
            ft: self.mg,
            tau: [0.0; 3],
        })
    }
}

/// Three drifting agents (L → A, L → B, A → B), each with a recorder, at
/// dt = 1 ms and a control period of 2 ms; what each saw per instant.
fn recorded(lines: &str) -> Vec<Vec<Seen>> {
    let src = with_network(
        "[sim]\ndt = 0.001\nt_final = 0.2\ncontrol_period = 0.002\n\
         [[agents]]\nid = \"L\"\ninitial = { u = 1.0, altitude = 1.0, r = 0.5 }\n\
         [[agents]]\nid = \"A\"\ninitial = { v = -0.5, x = 1.0, altitude = 1.0 }\nformation = { x = \"t\" }\n\
         [[agents]]\nid = \"B\"\ninitial = { w = 0.3, y = 1.0, altitude = 1.0 }\n\
         [graph]\nedges = [{ from = \"L\", to = \"A\" }, { from = \"L\", to = \"B\" }, { from = \"A\", to = \"B\" }]\n",
        lines,
    );
    let sc = scenario(&src, "recorded");
    let mg = sc.agents[0].vehicle.m * sc.agents[0].vehicle.g;
    let mut sim = Simulation::new(sc).unwrap();
    let logs: Vec<Arc<Mutex<Vec<Seen>>>> = (0..3).map(|_| Arc::default()).collect();
    for (i, log) in logs.iter().enumerate() {
        sim.set_controller(
            i,
            Box::new(Recorder {
                mg,
                seen: Arc::clone(log),
            }),
        );
    }
    assert!(sim.run().failure.is_none());
    logs.iter().map(|l| l.lock().unwrap().clone()).collect()
}

#[test]
fn uniform_delays_every_consensus_term_by_the_latency() {
    // Latency 3 control periods (6 ms = 6 dt).
    let seen = recorded("delay_model = \"uniform\"\nlatency = 0.006");
    let senders = [vec![], vec![0], vec![0, 1]];
    let m = 3;
    let n = seen[0].len();
    assert_eq!(n, 100);
    for (i, log) in seen.iter().enumerate() {
        for k in 0..n {
            let old = k.saturating_sub(m);
            // Own: what i measured m instants ago (or at 0), offsets too.
            assert_eq!(log[k].consensus_own, log[old].own, "agent {i}, instant {k}");
            // Each neighbour: what it measured m instants ago.
            let want: Vec<ChannelSample> = senders[i].iter().map(|&j| seen[j][old].own).collect();
            assert_eq!(log[k].neighbours, want, "agent {i}, instant {k}");
        }
        // The agents move: the test would see a wrong delay.
        assert_ne!(log[n - 1].own, log[n - 1 - m].own);
    }
    // Under `neighbours` the own state is current, the neighbours' as old.
    let seen = recorded("latency = 0.006");
    for (i, log) in seen.iter().enumerate() {
        for k in 0..n {
            assert_eq!(log[k].consensus_own, log[k].own);
            let want: Vec<ChannelSample> = senders[i]
                .iter()
                .map(|&j| seen[j][k.saturating_sub(m)].own)
                .collect();
            assert_eq!(log[k].neighbours, want);
        }
    }
}

#[test]
fn achieved_loss_and_age_match_the_configuration() {
    let src = include_str!("../../../../scenarios/paper/consensus.toml");
    // Bernoulli 10 % over 4 links × 10 000 messages.
    let (out, _) = run(
        scenario(&with_network(src, "loss = 0.1\nlatency = 0.003"), "c"),
        1,
    );
    let net = out.metrics.network.unwrap();
    assert_eq!(net.sent, 40_000);
    assert_eq!(net.sent, net.delivered + net.lost + net.in_flight);
    let settled = (net.sent - net.in_flight) as f64;
    let rate = net.loss_rate.unwrap();
    assert!(
        (rate - 0.1).abs() < 4.0 * (0.09 / settled).sqrt(),
        "loss rate {rate}"
    );
    // A Gilbert–Elliott channel on every link: its stationary rate.
    let ge = "loss = { model = \"gilbert_elliott\", p_gb = 0.02, p_bg = 0.18, loss_good = 0.0, loss_bad = 1.0 }";
    let (out, _) = run(scenario(&with_network(src, ge), "c"), 1);
    let rate = out.metrics.network.unwrap().loss_rate.unwrap();
    // Stationary 0.1; correlated losses widen the standard error by
    // √((1 + ρ)/(1 − ρ)), ρ = 1 − p_gb − p_bg = 0.8: by 3.
    assert!(
        (rate - 0.1).abs() < 4.0 * 3.0 * (0.09 / 40_000.0f64).sqrt(),
        "GE rate {rate}"
    );
    // Constant latency 3 ms, no loss: from 3 ms on everything used is
    // exactly 3 ms old (before, the initial state, 0, 1, 2 ms old).
    let (out, _) = run(scenario(&with_network(src, "latency = 0.003"), "c"), 1);
    let age = out.metrics.network.unwrap().age;
    assert_eq!(age.samples, 40_000);
    assert!((age.max.unwrap() - 0.003).abs() < 1e-15);
    let want = (0.0 + 0.001 + 0.002 + 0.003 * 9_997.0) / 10_000.0;
    assert!(
        (age.mean.unwrap() - want).abs() < 1e-12,
        "{:?} vs {want}",
        age.mean
    );
}

#[test]
fn message_buffers_beyond_the_budget_are_refused_at_load() {
    // A latency window of 10⁶ s over a 1 ms broadcast period: 10⁹ messages
    // per link, refused before anything is allocated (found by the fuzzer:
    // it aborted on the allocation).
    let src = "[sim]\ndt = 0.001\nt_final = 0.01\n\
        [[agents]]\nid = \"L\"\ncontroller = { kind = \"leader\" }\n\
        [[agents]]\nid = \"F1\"\ncontroller = { kind = \"follower\" }\n\
        [graph]\nedges = [{ from = \"L\", to = \"F1\" }]\n\
        [network]\nlatency = { dist = \"uniform\", min = 0.0, max = 1e6 }\n";
    let e = rotorsync::Scenario::from_toml_str(src, "s").expect_err("refused");
    let msg = e.to_string();
    assert!(
        msg.contains("network.latency") && msg.contains("message buffers"),
        "{msg}"
    );
    // A window within the budget loads.
    let ok = src.replace("max = 1e6", "max = 0.01");
    rotorsync::Scenario::from_toml_str(&ok, "s").expect("a 10 ms window loads");
}
