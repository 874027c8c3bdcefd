//! Issue 11, item 2: what an agent's controller sees of itself, and what it
//! broadcasts, is what its sensors measured: samples of the true state at
//! their own instants, held in between, with the configured noise; a
//! neighbour receives the same measurement; the metrics stay those of the
//! true states; sensors that measure exactly leave every run bit-identical;
//! and the noise is the same on one thread and two.

use rotorsync::control::{Command, Controller, OwnView, TeamView};
use rotorsync::model::Wrench;
use rotorsync::model::sensors::{SensorSpec, SensorsSpec};
use rotorsync::{Scenario, Simulation, Trace};
use std::sync::{Arc, Mutex};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn load(src: &str) -> Scenario {
    Scenario::from_toml_str(src, "t").unwrap_or_else(|e| panic!("refused: {e}\n{src}"))
}

/// What a controller saw at each of its updates: t, its own channels q,
/// its attitude, and the channels of its in-neighbours.
type Seen = Arc<Mutex<Vec<(f64, [f64; 4], [f64; 3], Vec<[f64; 4]>)>>>;

/// Records what it sees; asks for nothing (free fall).
#[derive(Debug)]
struct Recorder(Seen);

impl Controller for Recorder {
    fn reset(&mut self, _: &TeamView<'_>, _: &OwnView<'_>) {}
    fn update(&mut self, team: &TeamView<'_>, own: &OwnView<'_>) -> Command {
        let others = team.in_neighbours().map(|(s, _)| s.q).collect();
        self.0
            .lock()
            .unwrap()
            .push((own.t, team.own().q, own.att, others));
        Command::Wrench(Wrench::default())
    }
}

/// Two free-falling agents A and B (B hears A), A's altitude measured with
/// σ = 0.5 m every 5 steps, B exact; control every 2 steps.
const FALL: &str = "[sim]\ndt = 0.001\nt_final = 2.0\ncontrol_period = 0.002\nseed = 4\n\
    [[agents]]\nid = \"A\"\ninitial = { altitude = 100.0, x = 1.0 }\n\
    sensors = { position = { sigma = [0.0, 0.0, 0.5], period = 0.005 } }\n\
    [[agents]]\nid = \"B\"\ninitial = { altitude = 100.0, x = -1.0 }\n\
    [graph]\nedges = [{ from = \"A\", to = \"B\" }]\n";

#[test]
fn the_controller_and_the_neighbours_see_held_noisy_samples_and_the_metrics_the_truth() {
    let sc = load(FALL);
    let mut sim = Simulation::new(sc).unwrap();
    let seen: [Seen; 2] = Default::default();
    for (i, s) in seen.iter().enumerate() {
        sim.set_controller(i, Box::new(Recorder(Arc::clone(s))));
    }
    // The true altitude at every step.
    let mut truth = vec![-sim.state(0)[2]];
    while sim.step() {
        truth.push(-sim.state(0)[2]);
    }
    let out = sim.outcome();
    assert!(out.failure.is_none());
    let a = seen[0].lock().unwrap();
    let b = seen[1].lock().unwrap();
    assert_eq!(a.len(), 1000);
    let mut errors = Vec::new();
    for (k, (t, q, att, _)) in a.iter().enumerate() {
        let step = 2 * k;
        assert!((t - step as f64 * 0.001).abs() < 1e-12);
        // The latest sample: taken at the last multiple of 5 steps.
        let sampled = step - step % 5;
        let e = q[2] - truth[sampled];
        if step % 5 < 2 {
            // A new sample since the last update (or the first).
            errors.push(e);
        } else {
            assert_eq!(q[2], a[k - 1].1[2], "step {step}: not held");
        }
        assert!(e.abs() < 3.0, "step {step}: {e}");
        // x and y exact (σ = 0 there), the attitude read exactly.
        assert_eq!((q[0], q[1]), (1.0, 0.0));
        assert_eq!(*att, [0.0; 3]);
        // B receives what A measured.
        assert_eq!(b[k].3, vec![*q], "step {step}");
        // B's own view is exact.
        assert_eq!(b[k].1[2], truth[step]);
    }
    let n = errors.len() as f64;
    assert_eq!(errors.len(), 400); // one new sample every 5 steps
    let mean = errors.iter().sum::<f64>() / n;
    let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0);
    assert!(mean.abs() < 5.0 * 0.5 / n.sqrt(), "mean {mean}");
    assert!(
        (var - 0.25).abs() < 5.0 * 0.25 * (2.0 / n).sqrt(),
        "var {var}"
    );
    // The metrics are the true states': A and B fall alike, so the pair's
    // altitude error is exactly zero (the measured one is not).
    let p = &out.metrics.pairs[0];
    assert_eq!(p.altitude.iae, 0.0, "{p:?}");
    let c = out.metrics.consensus.as_ref().unwrap();
    assert_eq!(c[rotorsync::Channel::Altitude].final_spread, 0.0);
}

const CONSENSUS: &str = include_str!("../../../../scenarios/paper/consensus.toml");

fn run(sc: &Scenario, threads: usize) -> (Trace, String) {
    let mut sim = Simulation::with_sink(sc.clone(), Trace::new()).unwrap();
    sim.set_threads(threads).unwrap();
    let out = sim.run();
    assert!(out.failure.is_none(), "{:?}", out.failure);
    (sim.into_sink(), format!("{:?}", out.metrics))
}

#[test]
fn sensors_that_measure_exactly_leave_the_run_bit_identical() {
    let text = CONSENSUS.replace("t_final = 10.0", "t_final = 2.0");
    let base = load(&text);
    let (a, ma) = run(&base, 1);
    // Entries that read the true value at every step are no sensors.
    let exact = load(&format!(
        "{text}\n[sensors]\nposition = \"exact\"\nvelocity = {{ period = 0.001 }}\nattitude = {{ sigma = 0.0 }}\n"
    ));
    assert!(exact.agents.iter().all(|a| a.sensors.is_none()));
    // Every quantity through the sensor path with zero noise and a period
    // of one step: the samples, their hold and the measured view must be
    // the true values at the right step, bit for bit.
    let mut through = base.clone();
    let zero = SensorSpec {
        sigma: [0.0; 3],
        bias_walk: [0.0; 3],
        period: 1,
    };
    for ag in &mut through.agents {
        ag.sensors = Some(SensorsSpec {
            quantities: [Some(zero); 4],
        });
    }
    let (b, mb) = run(&through, 1);
    assert_eq!(a.columns, b.columns);
    assert_eq!(bits(&a.data), bits(&b.data), "the trace changed");
    assert_eq!(ma, mb);
    // A sample every two steps is not the same run (the test can tell).
    for ag in &mut through.agents {
        ag.sensors = Some(SensorsSpec {
            quantities: [None, None, Some(SensorSpec { period: 2, ..zero }), None],
        });
    }
    let (c, _) = run(&through, 1);
    assert_ne!(bits(&a.data), bits(&c.data));
}

#[test]
fn the_noise_is_the_same_on_one_and_two_threads() {
    use crate::swarm;
    let sw = swarm::Swarm {
        n: 72,
        t_final: 0.2,
        record_every: 0.005,
        ..swarm::Swarm::default()
    };
    let src = format!(
        "{}\n[sensors]\nposition = {{ sigma = 0.002, bias_walk = 0.01 }}\nvelocity = {{ sigma = 0.01 }}\n\
         attitude = \"imu\"\nrates = \"imu\"\n",
        sw.toml()
    );
    let sc = load(&src);
    let (one, m1) = run(&sc, 1);
    let (two, m2) = run(&sc, 2);
    assert_eq!(bits(&one.data), bits(&two.data));
    assert_eq!(m1, m2);
    // Without the sensors it is another run.
    let (none, _) = run(&load(&sw.toml()), 1);
    assert_ne!(bits(&one.data), bits(&none.data));
}
