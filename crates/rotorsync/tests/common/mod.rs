//! Helpers shared by the integration tests: build a scenario from TOML
//! text, run it, read the trace and the final states.
// Each test file uses its own subset of these helpers.
#![allow(dead_code)]

use rotorsync::{Outcome, Scenario, Simulation, Trace};

/// The scenario of `src` (named `name`), or a panic that quotes the error
/// and the text.
pub fn scenario(src: &str, name: &str) -> Scenario {
    Scenario::from_toml_str(src, name).unwrap_or_else(|e| panic!("scenario refused: {e}\n{src}"))
}

/// The 12 rigid-body states of each agent of `sim` (`n` agents).
pub fn rigid_states<S: rotorsync::sim::TraceSink>(sim: &Simulation<S>, n: usize) -> Vec<[f64; 12]> {
    (0..n)
        .map(|i| {
            let mut s = [0.0; 12];
            s.copy_from_slice(&sim.state(i)[..12]);
            s
        })
        .collect()
}

/// Runs `sc` with a trace: the outcome, the trace and the final rigid-body
/// states of every agent. A failure is returned, not asserted.
pub fn run_traced(sc: &Scenario) -> (Outcome, Trace, Vec<[f64; 12]>) {
    let mut sim = Simulation::with_sink(sc.clone(), Trace::new()).expect("simulation builds");
    let out = sim.run();
    let finals = rigid_states(&sim, sc.agents.len());
    (out, sim.into_sink(), finals)
}

/// Trace column `name`, or a panic that lists the columns there are.
pub fn col(tr: &Trace, name: &str) -> Vec<f64> {
    tr.column(name)
        .unwrap_or_else(|| panic!("no column `{name}` in {:?}", tr.columns))
}
