//! Issue 10, item 5: multi-core stepping. A 200-agent swarm (leader and
//! followers on a random sparse graph) stepped on one thread and on two
//! gives bit-identical traces, metrics and final states, on both integrators,
//! whether the caller runs it through or steps it in chunks (reading states
//! between chunks, pausing long enough for the crew to fall asleep), and
//! with more threads than cores (simulations side by side); a
//! divergence on the parallel path reports the same time, agent and state
//! (the lowest-index failing agent) and leaves the same trace and states as
//! one thread does.

use crate::swarm;

use rotorsync::sim::{Failure, PARALLEL_MIN_AGENTS};
use rotorsync::{Outcome, Scenario, Simulation, Trace};
use swarm::Swarm;

fn scenario(sw: &Swarm) -> Scenario {
    let src = sw.toml();
    Scenario::from_toml_str(&src, "swarm").unwrap_or_else(|e| panic!("refused: {e}\n{src}"))
}

/// How the run is driven.
#[derive(Clone, Copy, Debug)]
enum Drive {
    /// `set_threads(n)`, then `run()`.
    Threads(usize),
    /// `set_threads(n)`, then `step()` in chunks of `chunk` steps with the
    /// states and formation offsets read between chunks (as `rotorsync
    /// run` does for its progress bar and plots), and every fifth chunk a
    /// pause longer than the crew stays awake (its threads park and must
    /// be woken).
    Chunked(usize, usize),
}

struct Run {
    outcome: Outcome,
    trace: Trace,
    finals: Vec<[f64; 16]>,
    threads: usize,
}

fn run(sc: &Scenario, drive: Drive) -> Run {
    let mut sim = Simulation::with_sink(sc.clone(), Trace::new()).expect("builds");
    let outcome = match drive {
        Drive::Threads(n) => {
            sim.set_threads(n).expect("threads");
            sim.run()
        }
        Drive::Chunked(n, chunk) => {
            sim.set_threads(n).expect("threads");
            let mut seen = 0.0;
            let mut chunks = 0;
            loop {
                let going = loop {
                    if !sim.step() {
                        break false;
                    }
                    if sim.steps_done().is_multiple_of(chunk) {
                        break true;
                    }
                };
                let rho: f64 = sim.formation_offsets().map(|r| r[0]).sum();
                seen += sim.states().map(|s| s[0]).sum::<f64>() + rho;
                chunks += 1;
                if chunks % 5 == 0 {
                    std::thread::sleep(rotorsync::sim::crew::SPIN_TIME * 3);
                }
                if !going {
                    break;
                }
            }
            assert!(seen.is_finite());
            sim.outcome()
        }
    };
    Run::of(outcome, sim)
}

impl Run {
    /// The outcome and what the simulation holds at its end.
    fn of(outcome: Outcome, sim: Simulation<Trace>) -> Run {
        let finals = sim.states().copied().collect();
        let threads = sim.threads();
        Run {
            outcome,
            trace: sim.into_sink(),
            finals,
            threads,
        }
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn failure_bits(f: &Option<Failure>) -> Option<(u64, String, String, u64, String)> {
    f.as_ref().map(|f| {
        (
            f.t.to_bits(),
            f.agent.clone(),
            f.state.clone(),
            f.value.to_bits(),
            f.reason.clone(),
        )
    })
}

/// Everything a run produces, bit for bit.
fn assert_identical(a: &Run, b: &Run, what: &str) {
    assert_eq!(a.outcome.steps, b.outcome.steps, "{what}: steps");
    assert_eq!(
        a.outcome.t_end.to_bits(),
        b.outcome.t_end.to_bits(),
        "{what}: t_end"
    );
    assert_eq!(
        failure_bits(&a.outcome.failure),
        failure_bits(&b.outcome.failure),
        "{what}: failure"
    );
    assert_eq!(a.trace.columns, b.trace.columns, "{what}: trace columns");
    assert_eq!(a.trace.rows(), b.trace.rows(), "{what}: trace rows");
    for k in 0..a.trace.rows() {
        assert!(
            bits(a.trace.row(k)) == bits(b.trace.row(k)),
            "{what}: trace row {k} (t = {}) differs",
            a.trace.row(k)[0]
        );
    }
    // serde_json writes the shortest text that reads back to the same bits.
    assert_eq!(
        serde_json::to_string(&a.outcome.metrics).unwrap(),
        serde_json::to_string(&b.outcome.metrics).unwrap(),
        "{what}: metrics"
    );
    for (i, (x, y)) in a.finals.iter().zip(&b.finals).enumerate() {
        assert!(bits(x) == bits(y), "{what}: final state of agent {i}");
    }
}

#[test]
fn two_threads_step_a_200_agent_swarm_bit_identically() {
    let sc = scenario(&Swarm::default());
    assert!(sc.agents.len() >= PARALLEL_MIN_AGENTS);
    let one = run(&sc, Drive::Threads(1));
    assert!(one.outcome.failure.is_none(), "{:?}", one.outcome.failure);
    assert_eq!(one.threads, 1);
    assert_eq!(one.trace.rows(), 301);
    for drive in [Drive::Threads(2), Drive::Threads(3), Drive::Chunked(2, 7)] {
        let par = run(&sc, drive);
        assert!(par.threads > 1, "{drive:?}: the parallel path did not run");
        assert_identical(&one, &par, &format!("{drive:?}"));
    }
    // The swarm moved (not a trivially equal hover): the leader's step.
    let x = one.trace.column("L.x").unwrap();
    assert!(x.last().unwrap().abs() > 1e-3, "leader x = {:?}", x.last());
}

#[test]
fn two_threads_match_one_on_dopri5() {
    let sc = scenario(&Swarm {
        t_final: 0.1,
        record_every: 0.004,
        sim_extra: "integrator = \"dopri5\"\n".into(),
        ..Swarm::default()
    });
    let one = run(&sc, Drive::Threads(1));
    assert!(one.outcome.failure.is_none(), "{:?}", one.outcome.failure);
    let two = run(&sc, Drive::Threads(2));
    assert_eq!(two.threads, 2);
    assert_identical(&one, &two, "dopri5");
}

#[test]
fn a_divergence_on_two_threads_reports_the_lowest_failing_agent_as_one_thread_does() {
    // F120, F121 (one chunk) and F150 (a later chunk) run away identically:
    // they cross the position bound at the same step, mid-way between two
    // trace rows. One thread stops at F120 and leaves F121… un-integrated.
    let sw = Swarm {
        t_final: 0.1,
        record_every: 0.005,
        runaways: vec![120, 121, 150],
        ..Swarm::default()
    };
    let sc = scenario(&sw);
    let one = run(&sc, Drive::Threads(1));
    let f = one.outcome.failure.as_ref().expect("the runaways diverge");
    assert_eq!(f.agent, "F120", "{f}");
    assert_eq!(f.state, "x", "{f}");
    assert!(f.reason.contains("position beyond"), "{f}");
    let steps = one.outcome.steps;
    assert!(
        !steps.is_multiple_of(5),
        "the failing step is not a trace row: {steps}"
    );
    // The last row is the last good state: agents before F120 moved on by
    // the failing step, the others not (the sequential loop's semantics).
    let last = one.trace.rows() - 1;
    assert!(one.trace.row(last)[0] > one.trace.row(last - 1)[0]);
    for drive in [Drive::Threads(2), Drive::Chunked(2, 3)] {
        let two = run(&sc, drive);
        assert_eq!(two.threads, 2);
        assert_identical(&one, &two, &format!("divergence, {drive:?}"));
    }

    // Only the later-chunk runaway: it is the one reported, on both paths.
    let sc = scenario(&Swarm {
        runaways: vec![150],
        ..sw
    });
    let one = run(&sc, Drive::Threads(1));
    assert_eq!(one.outcome.failure.as_ref().unwrap().agent, "F150");
    let two = run(&sc, Drive::Threads(2));
    assert_identical(&one, &two, "divergence of F150");
}

#[test]
fn small_teams_stay_on_the_sequential_loop() {
    let sc = scenario(&Swarm {
        n: PARALLEL_MIN_AGENTS - 1,
        t_final: 0.05,
        ..Swarm::default()
    });
    let mut sim = Simulation::new(sc.clone()).unwrap();
    sim.set_threads(2).unwrap();
    assert_eq!(sim.threads(), 1);
    // One thread asked for: sequential too.
    let sc = scenario(&Swarm {
        t_final: 0.05,
        ..Swarm::default()
    });
    let mut sim = Simulation::new(sc).unwrap();
    sim.set_threads(2).unwrap();
    assert_eq!(sim.threads(), 2);
    sim.set_threads(1).unwrap();
    assert_eq!(sim.threads(), 1);
    assert!(sim.set_threads(0).is_err());
}

#[test]
fn simulations_side_by_side_with_more_threads_than_cores_match_one_thread() {
    // Three simulations stepped at once, each on three threads: more
    // threads than cores, so a crew's worker is often not running when a
    // phase starts (the caller then takes its chunks) or is held up in one.
    let sc = scenario(&Swarm {
        t_final: 0.1,
        ..Swarm::default()
    });
    let one = run(&sc, Drive::Threads(1));
    let runs: Vec<Run> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..3)
            .map(|k| {
                let sc = &sc;
                s.spawn(move || {
                    let drive = if k == 0 {
                        Drive::Chunked(3, 5)
                    } else {
                        Drive::Threads(3)
                    };
                    run(sc, drive)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for r in &runs {
        assert_eq!(r.threads, 3);
        assert_identical(&one, r, "side by side, oversubscribed");
    }
}

#[test]
fn a_formula_failing_mid_run_stops_two_threads_where_it_stops_one() {
    // The leader's x reference becomes −∞ at t = 0.05 (ln of 0): the run
    // stops at that control instant, before the step; on two threads the
    // controllers and the integration of that step ran fused, so the step
    // is undone — the same failure, trace and states as one thread.
    let sw = Swarm {
        t_final: 0.1,
        record_every: 0.003,
        ..Swarm::default()
    };
    let src = sw
        .toml()
        .replace("x = \"0.5*u(t-0.1)\"", "x = \"ln(max(0.05 - t, 0))\"");
    assert!(src.contains("ln(max("), "the reference was replaced");
    let sc = Scenario::from_toml_str(&src, "swarm").unwrap_or_else(|e| panic!("refused: {e}"));
    let one = run(&sc, Drive::Threads(1));
    let f = one.outcome.failure.as_ref().expect("the formula fails");
    assert!(f.state.contains("references.x"), "{f}");
    assert!((f.t - 0.05).abs() < 1e-9, "{f}");
    for drive in [Drive::Threads(2), Drive::Chunked(2, 4)] {
        let two = run(&sc, drive);
        assert_eq!(two.threads, 2);
        assert_identical(&one, &two, &format!("formula failure, {drive:?}"));
    }
}

/// Formation offsets for every agent of a swarm's text (before its
/// `initial`), so that the snapshot's offsets are not all zero.
fn with_offsets(src: &str) -> String {
    src.replace(
        "\ninitial = { ",
        "\nformation = { x = \"0.5*sin(t)\", y = -0.25, altitude = 0.1 }\ninitial = { ",
    )
}

#[test]
fn the_snapshot_taken_ahead_in_the_integration_matches_one_thread() {
    // The parallel path samples each agent for the next control instant
    // right after integrating it (when the formation frame's heading is
    // fixed and the next step is a control instant): with steps that fuse
    // control and integration (no trace row), steps that do not (a row),
    // control instants every second step, time-varying offsets, and a
    // leader-yaw frame (where it is not taken ahead), on a traced and an
    // untraced run.
    // (The paper's gains are tuned for a 1 ms control period: at 2 ms the
    // swarm diverges after a few control instants, which both paths must
    // report alike.)
    let cases = [
        ("1 ms control", "", 0.01, true),
        ("2 ms control", "control_period = 0.002\n", 0.01, false),
        ("a row every step", "", 0.001, true),
    ];
    let frames = [
        ("", "inertial"),
        ("[formation]\nframe = \"leader_yaw\"\n", "leader_yaw"),
    ];
    for (what, extra, record, converges) in cases {
        for (frame, fname) in frames {
            let sw = Swarm {
                t_final: 0.12,
                record_every: record,
                sim_extra: extra.into(),
                ..Swarm::default()
            };
            let src = with_offsets(&sw.toml()) + frame;
            assert!(src.contains("formation = { x"), "offsets were added");
            let sc = Scenario::from_toml_str(&src, "swarm")
                .unwrap_or_else(|e| panic!("refused: {e}\n{src}"));
            let label = format!("{what}, {fname} frame");
            let one = run(&sc, Drive::Threads(1));
            assert_eq!(
                one.outcome.failure.is_none(),
                converges,
                "{label}: {:?}",
                one.outcome.failure
            );
            for drive in [Drive::Threads(2), Drive::Chunked(2, 5)] {
                let two = run(&sc, drive);
                assert_eq!(two.threads, 2);
                assert_identical(&one, &two, &format!("{label}, {drive:?}"));
            }
            // Untraced: every step without a row.
            let untraced = |threads: usize| {
                let mut sim = Simulation::new(sc.clone()).expect("builds");
                sim.set_threads(threads).expect("threads");
                let out = sim.run();
                let finals: Vec<Vec<u64>> = sim.states().map(|s| bits(s)).collect();
                let failure = failure_bits(&out.failure);
                (
                    serde_json::to_string(&out.metrics).unwrap(),
                    finals,
                    out.steps,
                    failure,
                )
            };
            assert_eq!(untraced(1), untraced(2), "{label}, untraced");
            assert_eq!(
                untraced(1).1,
                one.finals.iter().map(|s| bits(s)).collect::<Vec<_>>()
            );
        }
    }
}
