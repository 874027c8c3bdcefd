//! The owned, steppable simulation and its streamed trace: stepping and
//! advancing give the same numbers as one `run`; selections keep exactly the
//! rows and columns asked for; a failing sink stops the run; a controller
//! from outside the library flies through the `Controller` seam.

use crate::common;

use common::scenario;
use rotorsync::control::{Command, Controller, OwnView, TeamView};
use rotorsync::model::Wrench;
use rotorsync::sim::{TraceError, TraceRow, TraceSelection, TraceSink};
use rotorsync::{Scenario, Simulation, Trace};
use std::sync::Arc;

fn consensus(t_final: f64) -> Arc<Scenario> {
    let src = include_str!("../../../../scenarios/paper/consensus.toml")
        .replace("t_final = 10.0", &format!("t_final = {t_final}"));
    assert!(src.contains(&format!("t_final = {t_final}")));
    Arc::new(scenario(&src, "consensus"))
}

fn bits(m: &rotorsync::metrics::Metrics) -> String {
    // Every float of the metrics, exactly (JSON prints shortest round-trip).
    serde_json::to_string(m).unwrap()
}

#[test]
fn stepping_and_advancing_give_the_numbers_of_one_run() {
    let sc = consensus(1.5);
    let mut whole = Simulation::with_sink(Arc::clone(&sc), Trace::new()).unwrap();
    let out = whole.run();
    assert!(out.failure.is_none());

    let mut parts = Simulation::with_sink(Arc::clone(&sc), Trace::new()).unwrap();
    assert!(parts.advance_to(0.4037));
    assert_eq!(parts.steps_done(), 404, "steps whose start is before t");
    let so_far = parts.outcome();
    assert_eq!(so_far.steps, 404);
    assert!(so_far.failure.is_none() && !parts.is_done());
    for _ in 0..100 {
        assert!(parts.step());
    }
    assert!(parts.advance_to(1.0));
    assert_eq!(parts.time(), 1.0);
    while parts.step() {}
    assert!(parts.is_done());
    assert!(!parts.step(), "a finished run does not step");
    let out2 = parts.outcome();
    assert_eq!(out2.steps, out.steps);
    assert_eq!(bits(&out2.metrics), bits(&out.metrics));
    for (a, b) in whole.states().zip(parts.states()) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    assert_eq!(whole.into_sink(), parts.into_sink());
}

#[test]
fn a_selection_keeps_the_rows_and_columns_asked_for() {
    let sc = consensus(0.5);
    let mut full = Simulation::with_sink(Arc::clone(&sc), Trace::new()).unwrap();
    full.run();
    let full = full.into_sink();

    let ids: Vec<String> = sc.agents.iter().map(|a| a.id.clone()).collect();
    let sel =
        TraceSelection::by_name(&ids, Some(&["F2", "L"]), Some(&["altitude", "x"]), 7).unwrap();
    let mut part = Simulation::with_sink(Arc::clone(&sc), Trace::with_selection(sel)).unwrap();
    part.run();
    let part = part.into_sink();
    assert_eq!(
        part.columns,
        ["t", "F2.altitude", "F2.x", "L.altitude", "L.x"]
    );
    // Every 7th row, and the final one.
    let mut want: Vec<usize> = (0..full.rows()).step_by(7).collect();
    if *want.last().unwrap() != full.rows() - 1 {
        want.push(full.rows() - 1);
    }
    assert_eq!(part.rows(), want.len());
    for (k, &r) in want.iter().enumerate() {
        for name in &part.columns {
            let (a, b) = (full.index(name).unwrap(), part.index(name).unwrap());
            assert_eq!(full.row(r)[a].to_bits(), part.row(k)[b].to_bits(), "{name}");
        }
    }

    for (agents, columns, every) in [
        (Some(&["nobody"][..]), None, 1),
        (None, Some(&["speed"][..]), 1),
        (None, None, 0),
    ] {
        assert!(TraceSelection::by_name(&ids, agents, columns, every).is_err());
    }
}

/// A sink that fails at its n-th row.
struct FailsAt(usize, usize);

impl TraceSink for FailsAt {
    fn begin(&mut self, _: &[String]) -> Result<(), TraceError> {
        Ok(())
    }
    fn row(&mut self, _: &TraceRow<'_>) -> Result<(), TraceError> {
        self.1 += 1;
        if self.1 == self.0 {
            Err(TraceError("disk full".into()))
        } else {
            Ok(())
        }
    }
}

#[test]
fn a_failing_sink_stops_the_run_and_says_why() {
    let sc = consensus(1.0);
    let sc_record_every = sc.sim.record_every;
    let mut sim = Simulation::with_sink(sc, FailsAt(5, 0)).unwrap();
    let out = sim.run();
    assert_eq!(out.trace_error, Some(TraceError("disk full".into())));
    assert!(out.failure.is_none());
    // The 5th row is due at step 4·record_every: the run stops before it.
    assert_eq!(out.steps, 4 * sc_record_every);
    assert!(sim.is_done());
}

/// A user's own controller: hover by a PD law on altitude, outside the library.
#[derive(Debug)]
struct HoverPd {
    target: f64,
    mg: f64,
}

impl Controller for HoverPd {
    fn reset(&mut self, _: &TeamView<'_>, _: &OwnView<'_>) {}
    fn update(&mut self, team: &TeamView<'_>, _: &OwnView<'_>) -> Command {
        let me = team.own();
        let ft = self.mg + 8.0 * (self.target - me.q[2]) - 4.0 * me.qd[2];
        Command::Wrench(Wrench { ft, tau: [0.0; 3] })
    }
    fn targets(&self) -> [f64; 4] {
        [f64::NAN, f64::NAN, self.target, f64::NAN]
    }
}

#[test]
fn a_controller_from_outside_flies_through_the_seam() {
    let sc = scenario(
        include_str!("../../../../scenarios/examples/hover.toml"),
        "hover",
    );
    let v = &sc.agents[0].vehicle;
    let mg = v.m * v.g;
    let mut sim = Simulation::with_sink(sc, Trace::new()).unwrap();
    sim.set_controller(0, Box::new(HoverPd { target: 2.0, mg }));
    let out = sim.run();
    assert!(out.failure.is_none());
    let h = -sim.state(0)[2];
    assert!((h - 2.0).abs() < 0.01, "altitude {h}");
    let tr = sim.into_sink();
    assert_eq!(*tr.column("Q.altitude_ref").unwrap().last().unwrap(), 2.0);
}

#[test]
fn formation_offsets_are_the_files_rotated_into_the_leader_frame() {
    // Inertial frame: the file's offsets as they are, whatever the state.
    let src = include_str!("../../../../scenarios/examples/formation_triangle.toml");
    let mut sim = Simulation::new(scenario(src, "formation_triangle")).unwrap();
    assert!(sim.advance_to(0.5));
    let rho: Vec<[f64; 4]> = sim.formation_offsets().collect();
    assert_eq!(
        rho,
        [[0.0; 4], [-1.0, 1.0, 0.0, 0.0], [-1.0, -1.0, 0.0, 0.0]]
    );

    // Leader-yaw frame: (ρ_x, ρ_y) turned by the leader's current yaw, which
    // has swung by 90° at 8 s; reading them does not move the run.
    let src = include_str!("../../../../scenarios/examples/leader_frame.toml")
        .replace("t_final = 20.0", "t_final = 8.0");
    let sc = Arc::new(scenario(&src, "leader_frame"));
    let mut whole = Simulation::new(Arc::clone(&sc)).unwrap();
    whole.run();
    let mut sim = Simulation::new(Arc::clone(&sc)).unwrap();
    for t in [2.0, 5.0, 8.0] {
        sim.advance_to(t);
        let psi = sim.state(0)[5];
        let (s, c) = psi.sin_cos();
        let rho: Vec<[f64; 4]> = sim.formation_offsets().collect();
        assert_eq!(rho.len(), 3);
        for (i, (a, b)) in [(0.0, 0.0), (-1.0, 1.0), (-1.0, -1.0)].iter().enumerate() {
            let want = [c * a - s * b, s * a + c * b];
            assert!(
                (rho[i][0] - want[0]).abs() < 1e-12 && (rho[i][1] - want[1]).abs() < 1e-12,
                "t = {t}, agent {i}: {:?} vs {want:?} (ψ_L = {psi})",
                rho[i]
            );
        }
        if t == 8.0 {
            assert!(
                (psi - std::f64::consts::FRAC_PI_2).abs() < 0.05,
                "ψ_L = {psi}"
            );
        }
    }
    assert!(sim.is_done());
    for (a, b) in whole.states().zip(sim.states()) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
}
