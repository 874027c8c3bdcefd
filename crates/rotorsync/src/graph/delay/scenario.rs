//! Delay margins of a scenario, per graph of its schedule and per channel,
//! for the gains and vehicle of its first follower (as `check`'s mode
//! prediction): the uniform model (continuous and sampled at the control
//! period) and the neighbours model.
//!
//! [`Analysis::Dense`] uses the whole spectrum (exact figures, O(N³)) and
//! the neighbours sweep up to [`SWEEP_MAX_FOLLOWERS`] followers (the
//! small-gain test above); [`Analysis::Sparse`] gives lower bounds over the
//! [`EigenvalueRegion`], the margins of the slowest mode and the small-gain
//! test, O(N + E) memory.
//!
//! ```no_run
//! # use rotorsync::Scenario;
//! use rotorsync::graph::delay::{Analysis, scenario_delay_margins};
//! # let sc: Scenario = unimplemented!();
//! let margins = scenario_delay_margins(&sc, Analysis::Dense).unwrap();
//! let first = &margins[0];
//! let binding = first.binding();
//! let tau = first.channels[binding].uniform.tau(); // the binding channel's τ* [s]
//! ```

use super::neighbours::{
    FollowerBlock, SWEEP_MAX_FOLLOWERS, neighbours_margin, neighbours_sampled_margin,
    neighbours_small_gain,
};
use super::{
    DelayMargin, EigenvalueRegion, SampledMargin, region_sampled_margin, region_uniform_margin,
    spectrum_sampled_margin, spectrum_uniform_margin, uniform_margin, uniform_sampled_margin,
};
use crate::control::ControllerSpec;
use crate::graph::{Complex64, GraphError, ModeModel, SlowestModeError, SlowestOptions};
use crate::scenario::{Role, Scenario};
use crate::{Channel, PerChannel};
use serde::Serialize;

/// The linearised channels ([`ModeModel`]) of the first follower, with its
/// index: x and y from Eq. (26), altitude from Eq. (29) over its mass, yaw
/// from Eq. (32) over its `I_zz`. `None` without a follower.
pub fn follower_channel_models(sc: &Scenario) -> Option<(usize, PerChannel<ModeModel>)> {
    let (i, f) = sc
        .agents
        .iter()
        .enumerate()
        .find(|(_, a)| a.role == Role::Follower)?;
    let ControllerSpec::Follower(cfg) = &f.controller else {
        return None;
    };
    let k = &cfg.gains;
    Some((
        i,
        PerChannel([
            ModeModel::translational(k.k_x, k.K_x),
            ModeModel::translational(k.k_y, k.K_y),
            ModeModel::altitude(k.K_z1, k.K_z2, f.vehicle.m),
            ModeModel::yaw(k.K_psi1, k.K_psi2, f.vehicle.izz),
        ]),
    ))
}

/// A complex number as `[re, im]`.
fn re_im<S: serde::Serializer>(z: &Complex64, s: S) -> Result<S::Ok, S::Error> {
    [z.re, z.im].serialize(s)
}

/// How the margins of a graph are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Analysis {
    /// From the whole spectrum (dense eigenvalues): exact.
    Dense,
    /// Without dense matrices: bounds over the eigenvalue region and the
    /// slowest mode's margins.
    Sparse,
}

/// How the neighbours model's figures were obtained.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", content = "reason", rename_all = "snake_case")]
pub enum NeighboursMethod {
    /// The frequency sweep (N4)–(N5): the margins.
    Sweep,
    /// The small-gain test (N6): `Some(Unbounded)` where it proves
    /// stability for every delay, `None` where it does not decide.
    SmallGain,
    /// Not computed, and why.
    NotComputed(String),
}

/// The neighbours model's margins of one channel.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NeighboursMargins {
    /// Continuous time; `None` when not computed or not decided.
    pub continuous: Option<DelayMargin>,
    /// Sampled at the control period; `None` when not computed or not decided.
    pub sampled: Option<SampledMargin>,
    /// How.
    pub method: NeighboursMethod,
}

/// The margins of one channel on one graph.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelDelayMargins {
    /// Uniform model, continuous time: the least τ*(λ) over the spectrum
    /// ([`Analysis::Dense`]) or a lower bound over the eigenvalue region
    /// ([`Analysis::Sparse`]).
    pub uniform: DelayMargin,
    /// The λ that binds: an eigenvalue, or a point of the region's boundary.
    #[serde(serialize_with = "re_im")]
    pub uniform_lambda: Complex64,
    /// Uniform model sampled at the control period (D6): exact, or a lower
    /// bound over the region.
    pub sampled: SampledMargin,
    /// The λ that binds the sampled figure.
    #[serde(serialize_with = "re_im")]
    pub sampled_lambda: Complex64,
    /// [`Analysis::Sparse`]: the uniform margins at λ_min, a mode that
    /// exists, so upper bounds on the channel's (continuous, sampled).
    pub at_slowest: Option<(DelayMargin, SampledMargin)>,
    /// The neighbours model.
    pub neighbours: NeighboursMargins,
}

/// The margins of one graph of the schedule.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GraphDelayMargins {
    /// The time the graph takes over [s].
    pub from: f64,
    /// Index of the follower whose gains and vehicle are used.
    pub follower: usize,
    /// The control period T = dt·control_every [s].
    pub period: f64,
    /// How they were computed.
    pub analysis: Analysis,
    /// [`Analysis::Sparse`]: λ_min and the region that holds every eigenvalue.
    pub region: Option<(f64, EigenvalueRegion)>,
    /// Per channel.
    pub channels: PerChannel<ChannelDelayMargins>,
}

impl GraphDelayMargins {
    /// The channel with the least uniform margin τ* (the first of equals):
    /// the one a uniform delay destabilises first.
    pub fn binding(&self) -> Channel {
        self.least(|c| c.uniform.tau())
    }

    /// The channel with the least sampled margin (whole periods).
    pub fn binding_sampled(&self) -> Channel {
        self.least(|c| c.sampled.key())
    }

    fn least(&self, key: impl Fn(&ChannelDelayMargins) -> f64) -> Channel {
        Channel::ALL
            .into_iter()
            .min_by(|&a, &b| key(&self.channels[a]).total_cmp(&key(&self.channels[b])))
            .expect("four channels")
    }
}

/// Why a graph's margins were not computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DelayMarginError {
    /// The scenario has no follower (no consensus channel).
    #[error("no follower: the scenario has no consensus channel")]
    NoFollower,
    /// The graph index is outside the schedule.
    #[error("graph {index} is outside the schedule of {graphs}")]
    NoGraph {
        /// Index asked for.
        index: usize,
        /// Graphs in the schedule.
        graphs: usize,
    },
    /// No mode: no agent besides the leader, or a leaderless graph whose
    /// eigenvalues are all zero.
    #[error("no consensus mode")]
    NoModes,
    /// Sparse analysis of a leaderless graph.
    #[error(
        "not computed for a leaderless graph at this size (no certified region for its nonzero \
         eigenvalues without the spectrum)"
    )]
    LeaderlessSparse,
    /// The spectrum failed.
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// The slowest mode failed.
    #[error(transparent)]
    Slowest(#[from] SlowestModeError),
}

/// The margins of every graph of the schedule ([`graph_delay_margins`]).
pub fn scenario_delay_margins(
    sc: &Scenario,
    analysis: Analysis,
) -> Result<Vec<GraphDelayMargins>, DelayMarginError> {
    (0..sc.graphs.len())
        .map(|k| graph_delay_margins(sc, k, analysis))
        .collect()
}

/// The margins of graph `index` of the schedule, per channel, for the
/// first follower's gains and vehicle ([`follower_channel_models`]) and
/// the control period `dt·control_every`.
pub fn graph_delay_margins(
    sc: &Scenario,
    index: usize,
    analysis: Analysis,
) -> Result<GraphDelayMargins, DelayMarginError> {
    let (follower, models) = follower_channel_models(sc).ok_or(DelayMarginError::NoFollower)?;
    let &(from, ref g) = sc.graphs.get(index).ok_or(DelayMarginError::NoGraph {
        index,
        graphs: sc.graphs.len(),
    })?;
    let period = sc.sim.dt * sc.sim.control_every as f64;
    let not = |why: &str| NeighboursMargins {
        continuous: None,
        sampled: None,
        method: NeighboursMethod::NotComputed(why.to_string()),
    };
    let small_gain = |m: &ModeModel, leader: usize, stable: (bool, bool)| -> NeighboursMargins {
        match neighbours_small_gain(m, g, leader, period) {
            Ok(p) => NeighboursMargins {
                continuous: (p.continuous && stable.0).then_some(DelayMargin::Unbounded),
                sampled: (p.sampled && stable.1).then_some(SampledMargin::Unbounded),
                method: NeighboursMethod::SmallGain,
            },
            Err(e) => not(&e.to_string()),
        }
    };
    let stable = |u: &DelayMargin, s: &SampledMargin| {
        (
            *u != DelayMargin::UnstableWithoutDelay,
            *s != SampledMargin::UnstableWithoutDelay,
        )
    };
    let mut region_found = None;
    let channels = match analysis {
        Analysis::Dense => {
            let lambdas = match sc.leader {
                Some(l) => g.reduced_laplacian_eigenvalues(l)?,
                None => g
                    .laplacian_eigenvalues()?
                    .into_iter()
                    .filter(|z| z.norm() > 1e-9)
                    .collect(),
            };
            if lambdas.is_empty() {
                return Err(DelayMarginError::NoModes);
            }
            let block = match sc.leader {
                Some(l) if lambdas.len() <= SWEEP_MAX_FOLLOWERS => Some(FollowerBlock::new(g, l)?),
                _ => None,
            };
            let mut out = Vec::with_capacity(4);
            for m in models.0 {
                let (uniform, uniform_lambda) =
                    spectrum_uniform_margin(&m, &lambdas).expect("modes");
                let (sampled, sampled_lambda) =
                    spectrum_sampled_margin(&m, &lambdas, period).expect("modes");
                let neighbours = match (sc.leader, &block) {
                    (None, _) => not(
                        "leaderless: the agreement mode sits at s = 0 for every delay and the sweep \
                         cannot separate it",
                    ),
                    (Some(_), Some(b)) => {
                        let c = neighbours_margin(&m, b);
                        let s = neighbours_sampled_margin(&m, b, period);
                        match (c, s) {
                            (Ok(c), Ok(s)) => NeighboursMargins {
                                continuous: Some(c),
                                sampled: Some(s),
                                method: NeighboursMethod::Sweep,
                            },
                            (Err(e), _) | (_, Err(e)) => not(&e.to_string()),
                        }
                    }
                    (Some(l), None) => small_gain(&m, l, stable(&uniform, &sampled)),
                };
                out.push(ChannelDelayMargins {
                    uniform,
                    uniform_lambda,
                    sampled,
                    sampled_lambda,
                    at_slowest: None,
                    neighbours,
                });
            }
            out
        }
        Analysis::Sparse => {
            let Some(l) = sc.leader else {
                return Err(DelayMarginError::LeaderlessSparse);
            };
            let slowest = g.reduced_laplacian_slowest_mode(l, &SlowestOptions::default())?;
            let region = EigenvalueRegion::followers(g, l, slowest.enclosure.0)?;
            let at = Complex64::new(slowest.lambda, 0.0);
            region_found = Some((slowest.lambda, region));
            let mut out = Vec::with_capacity(4);
            for m in models.0 {
                let (uniform, uniform_lambda) = region_uniform_margin(&m, &region);
                let (sampled, sampled_lambda) = region_sampled_margin(&m, &region, period);
                let neighbours = small_gain(&m, l, stable(&uniform, &sampled));
                out.push(ChannelDelayMargins {
                    uniform,
                    uniform_lambda,
                    sampled,
                    sampled_lambda,
                    at_slowest: Some((
                        uniform_margin(&m, at),
                        uniform_sampled_margin(&m, at, period),
                    )),
                    neighbours,
                });
            }
            out
        }
    };
    let channels: [ChannelDelayMargins; 4] = channels.try_into().expect("four channels");
    Ok(GraphDelayMargins {
        from,
        follower,
        period,
        analysis,
        region: region_found,
        channels: PerChannel(channels),
    })
}
