//! The summary of a run (what `rotorsync run` writes as `summary.json` and
//! the Python package returns as `RunResult.summary`), serialisable with
//! serde straight from the outcome, without copying the metrics.

use super::{Failure, Outcome};
use crate::metrics::Metrics;
use crate::scenario::Scenario;
use serde::Serialize;

/// The summary of a finished (or diverged) run. Top-level keys in
/// alphabetical order, as `summary.json` has them.
#[derive(Serialize)]
pub struct RunSummary<'a> {
    /// Agent-steps per second of wall time.
    pub agent_steps_per_s: f64,
    /// The agents' ids in scenario order.
    pub agents: Ids<'a>,
    /// The scenario's description.
    pub description: &'a str,
    /// Integration step [s].
    pub dt: f64,
    /// The divergence that stopped the run, if any.
    pub failure: &'a Option<Failure>,
    /// `rk4` or `dopri5`.
    pub integrator: String,
    /// The metrics up to `t_end`.
    pub metrics: &'a Metrics,
    /// The scenario's name.
    pub scenario: &'a str,
    /// `ok`, or the divergence in one line.
    pub status: String,
    /// Steps completed.
    pub steps: usize,
    /// Time reached [s].
    pub t_end: f64,
    /// The scenario's final time [s].
    pub t_final: f64,
    /// Wall time of the stepping loop [s].
    pub wall_time_s: f64,
}

/// The agents' ids, serialized as a list without collecting them.
pub struct Ids<'a>(&'a Scenario);

impl Serialize for Ids<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.agents.iter().map(|a| a.id.as_str()))
    }
}

/// `ok`, or the failure in one line.
pub fn status(outcome: &Outcome) -> String {
    match &outcome.failure {
        None => "ok".to_string(),
        Some(f) => f.to_string(),
    }
}

impl<'a> RunSummary<'a> {
    /// The summary of `outcome`, a run of `sc` whose stepping took
    /// `wall_time_s` seconds.
    pub fn new(sc: &'a Scenario, outcome: &'a Outcome, wall_time_s: f64) -> Self {
        RunSummary {
            scenario: &sc.name,
            description: &sc.description,
            dt: sc.sim.dt,
            t_final: sc.sim.t_final,
            t_end: outcome.t_end,
            steps: outcome.steps,
            agents: Ids(sc),
            integrator: format!("{:?}", sc.sim.integrator).to_lowercase(),
            wall_time_s,
            agent_steps_per_s: agent_steps_per_s(outcome.steps, sc.agents.len(), wall_time_s),
            status: status(outcome),
            failure: &outcome.failure,
            metrics: &outcome.metrics,
        }
    }
}

/// Agent-steps per second of wall time.
pub fn agent_steps_per_s(steps: usize, agents: usize, wall_time_s: f64) -> f64 {
    (steps * agents) as f64 / wall_time_s.max(1e-12)
}
