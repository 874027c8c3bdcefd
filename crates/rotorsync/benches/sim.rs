//! Throughput of the stepping loop, in agent-steps per second
//! (`Throughput::Elements(steps × agents)`), for the speed targets of
//! issues 2–4 (see `docs/performance.md`):
//!
//! * `open_loop_hover_1`: one agent, open-loop hover, RK4 (target ≥ 3 M/s);
//! * `leader_step_1`: the leader's NLPID/IADRC cascade on a step scenario
//!   like `scenarios/examples/leader_step.toml` (target ≥ 1.5 M/s);
//! * `consensus_3`: `scenarios/paper/consensus.toml`, leader + two followers
//!   (target ≥ 1.5 M/s);
//! * `chain_12`: a leader and eleven followers on a directed chain graph;
//! * `tuning_eval_3`: one GA evaluation, `scenarios/paper/tuning.toml`
//!   (10 s of the 3-agent tuning case);
//! * `plain_rk4_eq1_1`: for calibration, a bare RK4 loop of Eq. (1) with a
//!   constant input and no simulation around it (issue 2 quotes about 4 M
//!   steps/s for it on this machine): a figure well below that means the
//!   machine is loaded and every other figure is low by about as much.
//!
//! Every scenario is built from TOML text with `Scenario::from_toml_str` and
//! timed as `Simulation::new(&sc, false)` + `run()` (no trace).
//!
//! Multi-core stepping (group `par`, `run()` alone, from inside the
//! simulation's pool as `rotorsync run` does, no trace), `{case}_{N}_t{threads}`:
//!
//! * `swarm_N`: a leader and N − 1 followers, each receiving from 1–2 random
//!   earlier agents (the tests' swarm), with the team metrics as they are
//!   (all pairs: O(N²) per control instant, on the calling thread);
//! * `solo_N`: a leader, one follower and N − 2 agents flying the leader
//!   cascade outside the team (`role = "solo"`): the stepping loop with
//!   one pair of team metrics, i.e. the per-agent work alone.
//!
//! Swarm sizes (group `scale`, as `par`): `scale_{N}_t{threads}` runs the
//! benchmark swarm `scenarios/bench/swarm_10000.toml` resized to N = 3, 100,
//! 1 000, 10 000 agents (the table of docs/performance.md, "Swarms at scale").
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-perf cargo bench -p rotorsync --bench sim
//! CARGO_TARGET_DIR=/work/target-perf cargo bench -p rotorsync --bench sim -- par/
//! CARGO_TARGET_DIR=/work/target-perf cargo bench -p rotorsync --bench sim -- scale/
//! ```

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use rotorsync::integrate::rk4_step;
use rotorsync::model::{PlantConstants, Vehicle, Wind, Wrench, rigid_body_derivatives};
use rotorsync::{Scenario, Simulation};
use std::hint::black_box;
use std::time::Duration;

#[path = "../tests/common/swarm.rs"]
mod swarm;

/// Open loop: hover thrust f_t = m·g held for 10 s.
const HOVER: &str = r#"
name = "bench_hover"
[sim]
dt = 0.001
t_final = 10.0
[[agents]]
id = "Q"
initial = { altitude = 1.0 }
[agents.controller]
kind = "open_loop"
schedule = [[0.0, 9.45684, 0.0, 0.0, 0.0]]
"#;

/// The leader's cascade: altitude, x and yaw steps (as
/// `scenarios/examples/leader_step.toml`).
const LEADER_STEP: &str = r#"
name = "bench_leader_step"
[sim]
dt = 0.001
t_final = 20.0
[[agents]]
id = "L"
[agents.controller]
kind = "leader"
[agents.controller.references]
altitude = "u(t)"
x = "u(t-5)"
psi = "0.785398*u(t-12)"
"#;

const CONSENSUS: &str = include_str!("../../../scenarios/paper/consensus.toml");
const TUNING: &str = include_str!("../../../scenarios/paper/tuning.toml");

/// A leader and `n - 1` followers on the chain L → F1 → F2 → … (10 s).
fn chain_toml(n: usize) -> String {
    let mut s = String::from(
        "name = \"bench_chain\"\n[sim]\ndt = 0.001\nt_final = 10.0\n\n\
         [[agents]]\nid = \"L\"\ninitial = { altitude = 1.0 }\n\
         [agents.controller]\nkind = \"leader\"\n\
         [agents.controller.references]\naltitude = \"1 + 0.5*u(t-1)\"\nx = \"0.5*u(t-2)\"\n",
    );
    for k in 1..n {
        let (x, y) = ((k as f64 * 0.7).cos() * 0.5, (k as f64 * 0.7).sin() * 0.5);
        s += &format!(
            "\n[[agents]]\nid = \"F{k}\"\ninitial = {{ x = {x}, y = {y}, altitude = 1.0 }}\n\
             [agents.controller]\nkind = \"follower\"\n"
        );
    }
    s += "\n[graph]\nedges = [\n";
    for k in 1..n {
        let from = if k == 1 {
            "L".to_string()
        } else {
            format!("F{}", k - 1)
        };
        s += &format!("  {{ from = \"{from}\", to = \"F{k}\" }},\n");
    }
    s += "]\n";
    s
}

fn scenario(text: &str, name: &str) -> Scenario {
    Scenario::from_toml_str(text, name).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn bench_scenario(c: &mut Criterion, name: &str, sc: &Scenario) {
    // One checked run first: the benchmark must time a run that completes.
    let out = Simulation::new(sc.clone()).unwrap().run();
    let sc = std::sync::Arc::new(sc.clone());
    assert!(out.failure.is_none(), "{name}: {:?}", out.failure);
    let agent_steps = (sc.sim.steps * sc.agents.len()) as u64;
    let mut g = c.benchmark_group("sim");
    g.throughput(Throughput::Elements(agent_steps));
    g.bench_function(name, |b| {
        b.iter(|| {
            let mut sim = Simulation::new(black_box(std::sync::Arc::clone(&sc))).unwrap();
            black_box(sim.run().steps)
        })
    });
    g.finish();
}

/// The calibration loop: 10 000 RK4 steps of Eq. (1) alone, slightly tilted.
fn bench_plain_rk4(c: &mut Criterion) {
    const STEPS: usize = 10_000;
    let v = Vehicle::paper();
    let plant = PlantConstants::new(&v);
    let w = Wrench {
        ft: 1.001 * v.m * v.g,
        tau: [1e-5, -2e-5, 3e-6],
    };
    let mut g = c.benchmark_group("sim");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.bench_function("plain_rk4_eq1_1", |b| {
        b.iter(|| {
            let mut y = [0.0; 12];
            (y[3], y[4], y[5]) = (0.05, -0.03, 0.2);
            let w = black_box(w);
            let mut f = |_t: f64, s: &[f64; 12]| {
                rigid_body_derivatives(&plant, s, &w, &Wind::default(), 0.0)
            };
            for k in 0..STEPS {
                y = rk4_step(&mut f, k as f64 * 1e-3, &y, 1e-3);
            }
            black_box(y)
        })
    });
    g.finish();
}

/// A leader, a follower and `n - 2` solo agents on the leader cascade, for
/// `t_final` seconds: the per-agent work without the team metrics.
fn solo_toml(n: usize, t_final: f64) -> String {
    let mut s = format!(
        "name = \"bench_solo\"\n[sim]\ndt = 0.001\nt_final = {t_final}\n\n\
         [[agents]]\nid = \"L\"\ninitial = {{ altitude = 1.0 }}\n\
         [agents.controller]\nkind = \"leader\"\n\
         [agents.controller.references]\naltitude = \"1 + 0.5*u(t-1)\"\n\n\
         [[agents]]\nid = \"F1\"\ninitial = {{ x = 0.3, altitude = 1.0 }}\n\
         [agents.controller]\nkind = \"follower\"\n"
    );
    for k in 2..n {
        let (x, y) = ((k as f64 * 0.7).cos() * 0.5, (k as f64 * 0.7).sin() * 0.5);
        s += &format!(
            "\n[[agents]]\nid = \"S{k}\"\nrole = \"solo\"\n\
             initial = {{ x = {x}, y = {y}, altitude = 1.0 }}\n\
             [agents.controller]\nkind = \"leader\"\n\
             [agents.controller.references]\naltitude = \"1 + 0.5*u(t-0.01)\"\nx = \"{x}\"\ny = \"{y}\"\n"
        );
    }
    s += "\n[graph]\nedges = [{ from = \"L\", to = \"F1\" }]\n";
    s
}

/// `run()` alone on `threads` threads (benchmark `group/name_t{threads}`).
fn bench_par(c: &mut Criterion, group: &str, name: &str, sc: &Scenario, threads: usize) {
    let sc = std::sync::Arc::new(sc.clone());
    let build = || {
        let mut sim = Simulation::new(std::sync::Arc::clone(&sc)).unwrap();
        sim.set_threads(threads).unwrap();
        sim
    };
    let mut sim = build();
    let out = sim.run();
    assert!(out.failure.is_none(), "{name}: {:?}", out.failure);
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(
        (sc.sim.steps * sc.agents.len()) as u64,
    ));
    g.bench_function(format!("{name}_t{threads}"), |b| {
        b.iter_batched(
            build,
            |mut sim| black_box(sim.run().steps),
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

fn benches_par(c: &mut Criterion) {
    // About 2·10⁵ agent-steps per iteration.
    let t_final = |n: usize| ((200_000 / n).max(20) as f64) * 1e-3;
    for n in [16, 32, 64, 128, 1000, 10_000] {
        let sc = scenario(&solo_toml(n, t_final(n)), "solo");
        for threads in [1, 2] {
            bench_par(c, "par", &format!("solo_{n}"), &sc, threads);
        }
    }
    for n in [100, 1000] {
        let text = swarm::Swarm {
            n,
            t_final: t_final(n),
            ..swarm::Swarm::default()
        }
        .toml();
        let sc = scenario(&text, "swarm");
        for threads in [1, 2] {
            bench_par(c, "par", &format!("swarm_{n}"), &sc, threads);
        }
    }
}

/// The benchmark swarm `scenarios/bench/swarm_10000.toml` at `n` agents
/// for `t_final` seconds (as `scripts/scale-table.sh` resizes it).
fn scale_toml(n: usize, t_final: f64) -> String {
    let y = ((n - 1) as f64).sqrt().ceil() + 3.0;
    include_str!("../../../scenarios/bench/swarm_10000.toml")
        .replace("count = 9999", &format!("count = {}", n - 1))
        .replace(
            "center = [0.0, -103.0,",
            &format!("center = [0.0, -{y:.1},"),
        )
        .replace("t_final = 2.0", &format!("t_final = {t_final}"))
}

/// Group `scale`: the benchmark swarm at N = 3 … 10 000 (about 3·10⁵
/// agent-steps an iteration), on 1 and 2 threads (the issue-10 targets).
fn benches_scale(c: &mut Criterion) {
    for n in [3, 100, 1000, 10_000] {
        let t_final = ((300_000 / n).max(30) as f64) * 1e-3;
        let sc = scenario(&scale_toml(n, t_final), "scale");
        for threads in [1, 2] {
            bench_par(c, "scale", &format!("scale_{n}"), &sc, threads);
        }
    }
}

fn benches(c: &mut Criterion) {
    bench_plain_rk4(c);
    bench_scenario(c, "open_loop_hover_1", &scenario(HOVER, "hover"));
    bench_scenario(c, "leader_step_1", &scenario(LEADER_STEP, "leader_step"));
    bench_scenario(c, "consensus_3", &scenario(CONSENSUS, "consensus"));
    bench_scenario(c, "chain_12", &scenario(&chain_toml(12), "chain"));
    bench_scenario(c, "tuning_eval_3", &scenario(TUNING, "tuning"));
}

criterion_group! {
    name = sim;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = benches
}
criterion_group! {
    name = par;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = benches_par
}
criterion_group! {
    name = scale;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = benches_scale
}
criterion_main!(sim, par, scale);
