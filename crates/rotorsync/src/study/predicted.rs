//! Predicted metrics of a study, the `predicted.` namespace of metric paths:
//! what the linearised consensus laws predict for a run's scenario, next to
//! what the run measures (docs/studies.md, "Predicted metrics").
//!
//! | path | value |
//! |---|---|
//! | `predicted.lambda_min` | the slowest mode λ_min of the graph in force at t = 0: the least eigenvalue of the followers' block of L with a leader ([`crate::graph::Digraph::reduced_laplacian_slowest_mode`]), the least nonzero one without ([`crate::graph::Digraph::laplacian_slowest_nonzero_mode`]) |
//! | `predicted.<channel>.decay_rate` | `σ`, the decay rate [1/s] of channel `<channel>`'s mode at λ_min (the roots of its mode polynomial for the first follower's gains and vehicle, [`follower_channel_models`]) |
//! | `predicted.<channel>.time` | `4/σ` [s], that mode's 2 % settling time: the figure `rotorsync check` prints at λ_min |
//!
//! Computed per run from that run's scenario (a study that varies the
//! swarm size gets each size's λ_min) without dense matrices: O(N + E)
//! memory, O(E) work per iteration of the slowest-mode iteration. The
//! prediction is of the **linear, unsaturated** dynamics: saturated
//! commands (thrust limits, `saturation`), delays and losses are not in it.

use crate::channel::{Channel, PerChannel};
use crate::graph::delay::follower_channel_models;
use crate::graph::{Complex64, ModePrediction, SlowestOptions};
use crate::scenario::Scenario;

/// First segment of every predicted metric path.
pub const NAMESPACE: &str = "predicted";

/// The fields of a channel's prediction, by name.
pub const CHANNEL_FIELDS: [&str; 2] = ["time", "decay_rate"];

/// A resolved `predicted.*` path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PredictedKey {
    /// `predicted.lambda_min`.
    LambdaMin,
    /// `predicted.<channel>.time`: `4/σ` of the channel's mode at λ_min.
    Time(Channel),
    /// `predicted.<channel>.decay_rate`: `σ` of the channel's mode at λ_min.
    DecayRate(Channel),
}

impl PredictedKey {
    /// `None` when `path` is not in the `predicted.` namespace (a metric of
    /// the run, for [`crate::metrics::MetricKey::resolve`]); otherwise the
    /// key, or why the path names none.
    pub fn resolve(path: &str) -> Option<Result<PredictedKey, String>> {
        let rest = if path == NAMESPACE {
            ""
        } else {
            path.strip_prefix("predicted.")?
        };
        let unknown = || {
            format!(
                "`{}` is not a predicted metric: expected predicted.lambda_min or \
                 predicted.<x|y|altitude|psi>.<time|decay_rate>",
                crate::limits::excerpt(path, 60)
            )
        };
        let segs: Vec<&str> = rest.split('.').collect();
        Some(match segs.as_slice() {
            ["lambda_min"] => Ok(PredictedKey::LambdaMin),
            [ch, f] => match (Channel::from_name(ch), *f) {
                (Some(c), "time") => Ok(PredictedKey::Time(c)),
                (Some(c), "decay_rate") => Ok(PredictedKey::DecayRate(c)),
                _ => Err(unknown()),
            },
            _ => Err(unknown()),
        })
    }

    /// The key's value in `p` (`None` where it is not finite: a mode that
    /// does not decay has no settling time).
    pub fn get(&self, p: &Prediction) -> Option<f64> {
        let v = match *self {
            PredictedKey::LambdaMin => p.lambda_min,
            PredictedKey::Time(c) => p.modes[c].settling_time_2pct,
            PredictedKey::DecayRate(c) => p.modes[c].decay_rate,
        };
        v.is_finite().then_some(v)
    }
}

/// The linear prediction of a scenario's slowest consensus mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// λ_min of the graph in force at t = 0.
    pub lambda_min: f64,
    /// Per channel, the mode at λ_min for the first follower's gains and
    /// vehicle.
    pub modes: PerChannel<ModePrediction>,
}

/// The prediction for `sc` (module docs): the slowest mode of its first
/// graph, found sparsely, and each channel's mode there.
///
/// # Errors
/// Without a consensus follower, or when the slowest mode is not computed
/// (followers the leader does not reach, a leaderless graph without a
/// spanning tree or with a directed root component, no convergence), with
/// the reason in one line.
pub fn predict(sc: &Scenario) -> Result<Prediction, String> {
    let (_, models) = follower_channel_models(sc)
        .ok_or("the scenario has no follower with the consensus controller to predict for")?;
    let (_, g) = sc
        .graphs
        .first()
        .ok_or("the scenario has no communication graph")?;
    let opts = SlowestOptions::default();
    let mode = g
        .slowest_consensus_mode(sc.leader, &opts)
        .map_err(|e| format!("the slowest mode λ_min is not computed: {e}"))?;
    let lambda = Complex64::new(mode.lambda, 0.0);
    Ok(Prediction {
        lambda_min: mode.lambda,
        modes: PerChannel(Channel::ALL.map(|c| models[c].predict_one(lambda))),
    })
}
