//! The formulas of t a run evaluates (formation offsets, the leader's
//! references), watched for values that are not finite. Constant formulas
//! are refused at load when they are not finite; one of t can still become
//! NaN or infinite during a run (`"1/(t-1)"` at t = 1, `"ln(t-2)"` before
//! t = 2): the run then stops as a divergence at that control instant,
//! naming the agent and the formula's key.
//!
//! The check reads values the step computes anyway (the snapshot's offsets,
//! the leader's references used by its update): a few comparisons per
//! watched agent and control instant, no allocation. Only when one is not
//! finite are the formulas evaluated again to name the culprit.

use super::Failure;
use crate::control::{ChannelSample, ControllerSpec, LeaderConfig};
use crate::scenario::Scenario;
use crate::signal::Formula;

/// The keys of an agent's offsets, in the order of `ChannelSample::rho`.
const OFFSET_KEYS: [&str; 4] = [
    "formation.x",
    "formation.y",
    "formation.altitude",
    "formation.psi",
];

/// A reference formula: the index of the target it sets, its key, itself.
type Keyed = (usize, &'static str, Formula);

/// What a run watches.
#[derive(Debug, Default)]
pub(super) struct FormulaWatch {
    /// Agents whose offsets depend on t.
    offsets: Vec<usize>,
    /// The leader (with a leader controller whose references depend on t)
    /// and the keyed reference formulas, in the order of its targets.
    leader: Option<(usize, Vec<Keyed>)>,
}

impl FormulaWatch {
    /// The watch list of a scenario.
    pub(super) fn new(sc: &Scenario) -> Self {
        let offsets = sc
            .agents
            .iter()
            .enumerate()
            .filter(|(_, a)| {
                let o = &a.offsets;
                [&o.x, &o.y, &o.altitude, &o.psi]
                    .iter()
                    .any(|f| f.as_constant().is_none())
            })
            .map(|(i, _)| i)
            .collect();
        let leader = sc.leader.and_then(|l| match &sc.agents[l].controller {
            ControllerSpec::Leader(c) => {
                let refs = reference_formulas(c);
                (!refs.is_empty()).then_some((l, refs))
            }
            _ => None,
        });
        FormulaWatch { offsets, leader }
    }

    /// Whether nothing is watched.
    pub(super) fn is_empty(&self) -> bool {
        self.offsets.is_empty() && self.leader.is_none()
    }

    /// Stops watching agent `i`'s controller (replaced from outside).
    pub(super) fn forget_controller(&mut self, i: usize) {
        if self.leader.as_ref().is_some_and(|(l, _)| *l == i) {
            self.leader = None;
        }
    }

    /// Watches `f`, set from outside as target `k` of the leader `l`'s
    /// references under the key `key` (a constant is not watched, and
    /// stops the watch of what it replaces).
    pub(super) fn set_reference(&mut self, l: usize, k: usize, key: &'static str, f: &Formula) {
        let (_, refs) = self.leader.get_or_insert_with(|| (l, Vec::new()));
        refs.retain(|(j, _, _)| *j != k);
        if f.as_constant().is_none() {
            refs.push((k, key, f.clone()));
            refs.sort_by_key(|(j, _, _)| *j);
        }
        if refs.is_empty() {
            self.leader = None;
        }
    }

    /// The failure at control instant `t`, if a watched value is not
    /// finite: `team` is the snapshot, `targets(i)` agent i's references
    /// used at this instant. Returns the agent's index with the failure
    /// (`agent` left empty for the caller).
    pub(super) fn check(
        &self,
        sc: &Scenario,
        t: f64,
        team: &[ChannelSample],
        targets: impl Fn(usize) -> [f64; 4],
    ) -> Option<(usize, Failure)> {
        for &i in &self.offsets {
            if team[i].rho.iter().all(|v| v.is_finite()) {
                continue;
            }
            let o = &sc.agents[i].offsets;
            let formulas = [&o.x, &o.y, &o.altitude, &o.psi];
            let k = (0..4)
                .find(|&k| !formulas[k].eval(t).is_finite())
                .or_else(|| (0..4).find(|&k| !team[i].rho[k].is_finite()))
                .unwrap_or(0);
            return Some((i, failure(t, OFFSET_KEYS[k], team[i].rho[k], formulas[k])));
        }
        if let Some((l, refs)) = &self.leader {
            let r = targets(*l);
            if let Some((k, key, f)) = refs.iter().find(|(k, _, _)| !r[*k].is_finite()) {
                return Some((*l, failure(t, key, r[*k], f)));
            }
        }
        None
    }
}

/// The leader's references that depend on t, keyed, with the index of the
/// target each sets (`[x, y, h, ψ]`).
fn reference_formulas(c: &LeaderConfig) -> Vec<Keyed> {
    let r = &c.references;
    let vertical = match (&r.altitude, &r.z) {
        (Some(h), _) => Some(("controller.references.altitude", h)),
        (None, Some(z)) => Some(("controller.references.z", z)),
        (None, None) => None,
    };
    [
        r.x.as_ref().map(|f| (0, "controller.references.x", f)),
        r.y.as_ref().map(|f| (1, "controller.references.y", f)),
        vertical.map(|(k, f)| (2, k, f)),
        r.psi.as_ref().map(|f| (3, "controller.references.psi", f)),
    ]
    .into_iter()
    .flatten()
    .filter(|(_, _, f)| f.as_constant().is_none())
    .map(|(k, key, f)| (k, key, f.clone()))
    .collect()
}

fn failure(t: f64, key: &str, value: f64, f: &Formula) -> Failure {
    Failure {
        t,
        agent: String::new(),
        state: key.to_string(),
        value,
        reason: format!(
            "the formula {:?} is not finite at this time",
            crate::limits::excerpt(f.source(), crate::signal::FormulaError::QUOTED)
        ),
    }
}
