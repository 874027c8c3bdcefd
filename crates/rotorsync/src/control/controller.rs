//! The controller seam: what every agent controller implements
//! ([`Controller`]), what it sees at a control instant ([`TeamView`] of the
//! team, [`OwnView`] of itself) and what it asks for ([`Command`]).
//!
//! The stepping loop knows nothing of the controllers' kinds: at each control
//! instant it builds the two views and calls [`Controller::update`]. With the
//! ideal network of the paper the team view is the true snapshot of the team;
//! with a `[network]` ([`crate::network`]) it is what each receiver holds of
//! each in-neighbour ([`TeamView::with_received`]), behind the same type and
//! through the same arithmetic.

use super::ChannelSample;
use crate::formation::FormationLaw;
use crate::graph::Digraph;
use crate::model::{AgentState, Wrench};

/// One agent's view of the team at a control instant: its own channel sample
/// and those of its in-neighbours in the current communication graph, each
/// with its adjacency weight `a_ij` (Eq. 5), and the leader's.
///
/// Without a network ([`TeamView::new`]) every sample is the exact snapshot.
/// With one ([`TeamView::with_received`]) the in-neighbours' samples are the
/// messages the agent holds, one per in-edge, and the own sample of the
/// consensus differences ([`TeamView::consensus_own`]) follows the delay
/// model; [`TeamView::own`] and [`TeamView::leader`] stay exact.
#[derive(Clone, Copy, Debug)]
pub struct TeamView<'a> {
    me: usize,
    team: &'a [ChannelSample],
    graph: Option<&'a Digraph>,
    leader: Option<usize>,
    law: FormationLaw,
    /// Where the in-neighbours' samples come from.
    source: Source<'a>,
    /// Per agent: the own sample of the consensus differences (`None`: the
    /// agent's current sample).
    consensus_own: Option<&'a [ChannelSample]>,
}

impl<'a> TeamView<'a> {
    /// The view of agent `me` of the snapshot `team` (one sample per agent,
    /// in scenario order) through `graph` (None: no communication).
    pub fn new(
        me: usize,
        team: &'a [ChannelSample],
        graph: Option<&'a Digraph>,
        leader: Option<usize>,
        law: FormationLaw,
    ) -> Self {
        TeamView {
            me,
            team,
            graph,
            leader,
            law,
            source: Source::Snapshot,
            consensus_own: None,
        }
    }

    /// The view through a network: `received[k]` is the sample held for the
    /// edge at CSR position k of the view's graph (so `received` has at
    /// least `graph.edge_count()` entries); `live[k]`, when given, whether
    /// that edge counts (false: the held message is too old to use, and the
    /// edge has weight 0); `consensus_own[i]`, when given, agent i's own
    /// sample in its consensus differences (the `uniform` delay model: what
    /// it broadcast, as delayed as the rest).
    pub fn with_received(
        self,
        received: &'a [ChannelSample],
        live: Option<&'a [bool]>,
        consensus_own: Option<&'a [ChannelSample]>,
    ) -> Self {
        TeamView {
            source: match live {
                None => Source::Held(received),
                Some(live) => Source::HeldLive(received, live),
            },
            consensus_own,
            ..self
        }
    }

    /// Index of the viewing agent.
    #[inline]
    pub fn me(&self) -> usize {
        self.me
    }

    /// The viewing agent's own channels `[x, y, h, ψ]`, rates and offsets,
    /// as it measures them now (its local feedback, e.g. the damping −k·q̇ᵢ
    /// of Eq. 25).
    #[inline]
    pub fn own(&self) -> &'a ChannelSample {
        &self.team[self.me]
    }

    /// The viewing agent's own sample in its consensus differences
    /// (qᵢ − ρᵢ) − (qⱼ − ρⱼ): [`TeamView::own`], except under the network's
    /// `uniform` delay model, where it is the agent's own broadcast delayed
    /// like its neighbours' (the classical x_i(t − τ) − x_j(t − τ)).
    #[inline]
    pub fn consensus_own(&self) -> &'a ChannelSample {
        match self.consensus_own {
            Some(own) => &own[self.me],
            None => &self.team[self.me],
        }
    }

    /// What the agent receives: `(sample of j, a_ij)` for each in-neighbour
    /// j in the current graph (allocation-free, in the graph's CSR order):
    /// j's exact sample, or with a network the message the agent holds
    /// from j (with weight 0 when it is too old to use).
    #[inline]
    pub fn in_neighbours(&self) -> impl Iterator<Item = (&'a ChannelSample, f64)> + 'a {
        let (team, source) = (self.team, self.source);
        let (row, base) = match self.graph {
            Some(g) => (g.in_slice(self.me), g.in_start(self.me)),
            None => (&[][..], 0),
        };
        row.iter()
            .enumerate()
            .map(move |(k, &(j, a))| match source {
                Source::Snapshot => (&team[j], a),
                Source::Held(r) => (&r[base + k], a),
                Source::HeldLive(r, live) => (&r[base + k], if live[base + k] { a } else { 0.0 }),
            })
    }

    /// The leader's sample, if the team has a leader (exact, also with a
    /// network: the followers use it for the consensus target in traces).
    #[inline]
    pub fn leader(&self) -> Option<&'a ChannelSample> {
        self.leader.map(|l| &self.team[l])
    }

    /// How formation offsets enter the consensus sums.
    #[inline]
    pub fn law(&self) -> FormationLaw {
        self.law
    }
}

/// Where a [`TeamView`]'s in-neighbour samples come from.
#[derive(Clone, Copy, Debug)]
enum Source<'a> {
    /// The exact snapshot, indexed by agent.
    Snapshot,
    /// A network's holds, indexed by CSR edge position.
    Held(&'a [ChannelSample]),
    /// Those, with whether each edge counts.
    HeldLive(&'a [ChannelSample], &'a [bool]),
}

/// What a controller knows of its own vehicle at a control instant.
#[derive(Clone, Copy, Debug)]
pub struct OwnView<'a> {
    /// Time [s].
    pub t: f64,
    /// The agent's state (12 rigid-body states of Eq. 1 and 4 rotor speeds).
    pub state: &'a AgentState,
    /// `[φ, θ, ψ]` [rad].
    pub att: [f64; 3],
    /// `(sin ψ, cos ψ)`.
    pub psi_sin_cos: (f64, f64),
}

impl OwnView<'_> {
    /// The Euler-angle rates `[φ̇, θ̇, ψ̇]` (Eq. 1 d–f), for resets.
    pub fn att_rates(&self) -> [f64; 3] {
        crate::model::euler_rates(self.state)
    }
}

/// What a controller asks of its vehicle for one control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// Thrust and body torques, turned into rotor speeds by the inverse of
    /// (A14) (and applied directly without rotor limits or lag).
    Wrench(Wrench),
    /// Rotor speeds Ω1..Ω4 [rad/s], applied through (A14).
    RotorSpeeds([f64; 4]),
}

/// An agent controller, sampled every control period with its output held.
pub trait Controller: Send + std::fmt::Debug {
    /// Resets the controller's states to the agent's initial state (a
    /// bumpless start) at t = `own.t`.
    fn reset(&mut self, team: &TeamView<'_>, own: &OwnView<'_>);

    /// One control period: the command for the next `control_period`.
    fn update(&mut self, team: &TeamView<'_>, own: &OwnView<'_>) -> Command;

    /// The targets `[x, y, h, ψ]` the controller aimed at in its last update
    /// (a leader's references, a follower's consensus target), for traces;
    /// NaN where it has none.
    fn targets(&self) -> [f64; 4] {
        [f64::NAN; 4]
    }
}

/// No controller: zero thrust and torques.
#[derive(Clone, Copy, Debug, Default)]
pub struct Idle;

impl Controller for Idle {
    fn reset(&mut self, _: &TeamView<'_>, _: &OwnView<'_>) {}

    fn update(&mut self, _: &TeamView<'_>, _: &OwnView<'_>) -> Command {
        Command::Wrench(Wrench::default())
    }
}

/// What building a runtime controller from its configuration needs.
#[derive(Clone, Copy, Debug)]
pub struct BuildContext<'a> {
    /// Control period [s].
    pub dt: f64,
    /// The agent's vehicle.
    pub vehicle: &'a crate::model::Vehicle,
}
