//! The paper's experiments (Section 4) as shipped in `scenarios/paper/`:
//! every file there parses and runs to its end without divergence, and the
//! key claims hold (PAPER-NOTES, "Experiments" and "Performance index").
//!
//! Each file is simulated once per test binary: the runs are cached and
//! shared between the tests (whichever test asks first computes, the others
//! wait). Only the switching case records a trace.

use crate::common;

use rotorsync::Channel;
use rotorsync::paper;
use rotorsync::{Outcome, Scenario, Simulation, Trace};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

struct PaperRun {
    scenario: Scenario,
    outcome: Outcome,
    /// Final 12 states of each agent.
    finals: Vec<[f64; 12]>,
    trace: Option<Trace>,
}

fn paper_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper")
}

/// A tuning file (a `[tune]` or `[optimizer]` table), not a scenario.
fn is_tuning_file(src: &str) -> bool {
    match rotorsync::scenario::parse_toml(src) {
        Ok(t) => t.contains_key("tune") || t.contains_key("optimizer"),
        Err(_) => false,
    }
}

/// `(stem, text)` of every scenario file in `scenarios/paper/`, sorted.
fn paper_files() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(paper_dir()).expect("scenarios/paper exists") {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        let src = std::fs::read_to_string(&path).unwrap();
        if is_tuning_file(&src) {
            continue;
        }
        out.push((stem, src));
    }
    out.sort();
    out
}

/// The cached run of `scenarios/paper/<stem>.toml`.
fn paper_run(stem: &str) -> &'static PaperRun {
    static CACHE: Mutex<BTreeMap<String, &'static OnceLock<PaperRun>>> =
        Mutex::new(BTreeMap::new());
    let cell: &'static OnceLock<PaperRun> = CACHE
        .lock()
        .unwrap()
        .entry(stem.to_string())
        .or_insert_with(|| Box::leak(Box::new(OnceLock::new())));
    cell.get_or_init(|| {
        let path = paper_dir().join(format!("{stem}.toml"));
        let src = std::fs::read_to_string(&path).expect("paper scenario file");
        let scenario = Scenario::from_toml_str(&src, stem)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let record = stem == "switching";
        let started = std::time::Instant::now();
        let (outcome, finals, trace) = {
            let trace = record.then(Trace::new);
            let mut sim =
                Simulation::with_sink(scenario.clone(), trace).expect("simulation builds");
            let outcome = sim.run();
            let finals = common::rigid_states(&sim, scenario.agents.len());
            (outcome, finals, sim.into_sink())
        };
        eprintln!(
            "{stem}: {} steps in {:.2?}",
            outcome.steps,
            started.elapsed()
        );
        PaperRun {
            scenario,
            outcome,
            finals,
            trace,
        }
    })
}

fn agent(run: &PaperRun, id: &str) -> usize {
    run.scenario
        .agents
        .iter()
        .position(|a| a.id == id)
        .unwrap_or_else(|| panic!("no agent {id}"))
}

#[test]
fn every_paper_scenario_parses_and_runs_to_the_end() {
    let files = paper_files();
    let stems: Vec<&str> = files.iter().map(|(s, _)| s.as_str()).collect();
    for expected in [
        "consensus",
        "tuning",
        "triangle",
        "ramp",
        "helix",
        "switching",
        "disturbances",
    ] {
        assert!(
            stems.contains(&expected),
            "scenarios/paper/{expected}.toml missing"
        );
    }
    std::thread::scope(|s| {
        for stem in &stems {
            s.spawn(move || {
                let run = paper_run(stem);
                let o = &run.outcome;
                assert!(
                    o.failure.is_none(),
                    "{stem}: {}",
                    o.failure.as_ref().unwrap()
                );
                assert_eq!(o.steps, run.scenario.sim.steps, "{stem}: stopped early");
                assert!((o.t_end - run.scenario.sim.t_final).abs() < 1e-6);
                for (i, f) in run.finals.iter().enumerate() {
                    assert!(
                        f.iter().all(|v| v.is_finite()),
                        "{stem}: agent {i} not finite"
                    );
                }
                if let Some(opi) = o.metrics.opi {
                    assert!(opi.is_finite(), "{stem}: OPI {opi}");
                }
            });
        }
    });
}

#[test]
fn consensus_4_1_times() {
    let run = paper_run("consensus");
    let c = run.outcome.metrics.consensus.expect("a team");
    let time = |ch: &str| {
        let m = &c[Channel::from_name(ch).unwrap()];
        eprintln!(
            "4.1 {ch}: consensus time {:?} (tolerance {:.4}, spread {:.4} -> {:.2e})",
            m.time, m.tolerance, m.initial_spread, m.final_spread
        );
        m.time
            .unwrap_or_else(|| panic!("{ch}: no consensus within t_f"))
    };
    for ch in ["x", "y"] {
        let t = time(ch);
        assert!(
            t < paper::CONSENSUS_TIME_XY,
            "{ch} consensus at {t} s, claim < 4 s"
        );
    }
    for ch in ["altitude", "psi"] {
        let t = time(ch);
        assert!(
            t < paper::CONSENSUS_TIME_ALTITUDE_PSI,
            "{ch} consensus at {t} s, claim < 0.5 s"
        );
    }
}

#[test]
fn tuning_case_opi_and_iae_near_table_8() {
    let run = paper_run("tuning");
    let m = &run.outcome.metrics;
    let opi = m.opi.expect("OPI");
    assert!(opi.is_finite() && opi > 0.0, "OPI {opi}");
    // Table 8, pairs L−F1, L−F2, F1−F2.
    let table_x = paper::TUNING_CASE_IAE[Channel::X];
    let table_y = paper::TUNING_CASE_IAE[Channel::Y];
    let iae = m.iae_table();
    assert_eq!(iae.len(), 3);
    eprintln!("tuning: OPI {opi:.6} (Table 8: {})", paper::TUNING_CASE_OPI);
    for j in 0..3 {
        eprintln!(
            "tuning pair {:?}: x IAE {:.6} (Table 8 {}), y IAE {:.6} (Table 8 {}), h {:.6}, ψ {:.6}",
            m.pairs[j].pair, iae[j][0], table_x[j], iae[j][1], table_y[j], iae[j][2], iae[j][3]
        );
        for (c, table) in [(0, table_x[j]), (1, table_y[j])] {
            let ratio = iae[j][c] / table;
            assert!(
                (0.5..=2.0).contains(&ratio),
                "pair {j} channel {c}: IAE {} vs Table 8 {table}",
                iae[j][c]
            );
        }
    }
}

#[test]
fn ramp_4_3_followers_lag_by_k_v_over_big_k() {
    let run = paper_run("ramp");
    let g = rotorsync::control::ConsensusGains::paper();
    let slope = paper::RAMP_SLOPE;
    let expected = [g.k_x * slope / g.K_x, g.k_y * slope / g.K_y];
    assert!((expected[0] - 0.0411).abs() < 1e-4, "{}", expected[0]);
    let t = run.scenario.sim.t_final;
    let l = agent(run, "L");
    let rho_l = run.scenario.agents[l].offsets.eval(t, 0.0);
    for id in ["F1", "F2"] {
        let i = agent(run, id);
        let rho = run.scenario.agents[i].offsets.eval(t, 0.0);
        for c in 0..2 {
            let target = run.finals[l][c] - rho_l[c] + rho[c];
            let lag = target - run.finals[i][c];
            eprintln!(
                "ramp: {id} channel {c}: lag {lag:.5} m (predicted {:.5})",
                expected[c]
            );
            assert!(
                (lag - expected[c]).abs() < 0.1 * expected[c],
                "{id} channel {c}: lag {lag} vs k·v/K = {}",
                expected[c]
            );
        }
    }
}

#[test]
fn helix_4_4_formation_error_after_settling() {
    let run = paper_run("helix");
    let f = run.outcome.metrics.formation.expect("formation metric");
    eprintln!(
        "helix: after t = {} s max formation error {:.4} m, RMS {:.4} m",
        f.settle_time, f.max_error, f.rms_error
    );
    assert!(f.settle_time <= 0.25 * run.scenario.sim.t_final);
    assert!(f.max_error < 0.15, "max formation error {}", f.max_error);
}

#[test]
fn switching_4_5_formation_reached_in_every_interval() {
    let run = paper_run("switching");
    let tr = run.trace.as_ref().expect("switching is traced");
    let t = tr.column("t").unwrap();
    let l = agent(run, "L");
    // Just before each switch of Table 13 and at the end of the last interval.
    let ends = paper::SWITCHING_INSTANTS
        .into_iter()
        .chain([paper::SWITCHING_T_FINAL]);
    for t_check in ends.map(|t| t - 0.1) {
        let k = t
            .iter()
            .position(|&tk| (tk - t_check).abs() < 1e-6)
            .unwrap_or_else(|| panic!("no trace row at t = {t_check}"));
        let row = tr.row(k);
        let at = |id: &str, c: &str| row[tr.index(&format!("{id}.{c}")).unwrap()];
        let rho_l = run.scenario.agents[l].offsets.eval(t_check, 0.0);
        for id in ["F1", "F2"] {
            let i = agent(run, id);
            let rho = run.scenario.agents[i].offsets.eval(t_check, 0.0);
            let mut d2 = 0.0;
            for (c, name) in ["x", "y", "altitude"].iter().enumerate() {
                let target = at("L", name) - rho_l[c] + rho[c];
                d2 += (at(id, name) - target).powi(2);
            }
            let d = d2.sqrt();
            eprintln!("switching t = {t_check}: {id} {d:.4} m from leader + ρ(t)");
            assert!(d < 0.05, "t = {t_check}: {id} is {d} m from its place");
        }
    }
}
