//! Metrics of a run, accumulated online at every control instant (no trace
//! needed, so tuning runs record nothing):
//!
//! * per channel (x, y, altitude h, ψ) and per pair of team agents, the
//!   integrals of the pairwise error e = (κ_a − ρ_a) − (κ_b − ρ_b): IAE
//!   ∫|e|dt (the paper's "ITAE", Eq. 33), true ITAE ∫t|e|dt and ISE ∫e²dt,
//!   by the trapezoid rule; the pairs are all pairs of the team, the
//!   communication graph's edges or each agent with the leader
//!   ([`PairMode`]);
//! * the OPI of Eq. (33) from the IAE table ([`opi`]);
//! * consensus time per channel: the earliest t after which every pairwise
//!   error stays below a tolerance (a fraction of the initial spread, with
//!   an absolute floor); the spread, the largest pairwise |e| over the whole
//!   team, is max − min of κ − ρ (O(N), bit-identical to the pairwise maximum);
//! * the minimum separation between two agents and the close approaches
//!   ([`separation`]);
//! * formation error: largest and RMS distance between each follower's
//!   position relative to the reference agent and the desired one, after a
//!   settle time;
//! * the largest thrust, torques and rotor speeds demanded.

pub mod key;
pub mod opi;
pub mod separation;

pub use key::MetricKey;
pub use separation::SeparationMetric;

use crate::channel::{Channel, PerChannel};
use serde::{Deserialize, Serialize};

/// Which pairs of team agents the pair integrals (and the OPI) are taken
/// over (`[metrics] pairs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PairMode {
    /// Every pair of the team, `(0,1), (0,2), …, (1,2), …` (Table 8, Eq. 33):
    /// N(N−1)/2 pairs.
    All,
    /// The communication graph's edges between team agents, each unordered
    /// pair once, in the order of [`PairMode::All`]; with a switching schedule,
    /// the edges of every graph of it.
    Edges,
    /// Each team agent with the first (the leader; leaderless: the reference
    /// agent): N − 1 pairs, the first N − 1 of [`PairMode::All`].
    Leader,
}

impl PairMode {
    /// Without `[metrics] pairs`, "all" up to this many team agents, "leader" beyond.
    pub const DEFAULT_ALL_MAX: usize = 32;
    /// An explicit "all" is refused beyond this many team agents (≈ 2·10⁶ pairs).
    pub const ALL_MAX: usize = 2000;

    /// The mode for a team of `team` agents: `requested`, or the default;
    /// an explicit "all" beyond [`PairMode::ALL_MAX`] is refused.
    pub fn resolve(requested: Option<PairMode>, team: usize) -> Result<PairMode, String> {
        match requested {
            None if team <= Self::DEFAULT_ALL_MAX => Ok(PairMode::All),
            None => Ok(PairMode::Leader),
            Some(PairMode::All) if team > Self::ALL_MAX => Err(format!(
                "\"all\" is {} pairs for {team} team agents, more than the {} agents \"all\" allows (use \"edges\" or \"leader\")",
                team * (team - 1) / 2,
                Self::ALL_MAX
            )),
            Some(m) => Ok(m),
        }
    }
}

/// The agents whose pairs are measured: the leader first, then the
/// followers in file order; with fewer than two, all agents.
pub fn team_of(leader: Option<usize>, roles: &[crate::scenario::Role]) -> Vec<usize> {
    let mut team: Vec<usize> = leader.into_iter().collect();
    team.extend((0..roles.len()).filter(|&i| roles[i] == crate::scenario::Role::Follower));
    if team.len() < 2 {
        team = (0..roles.len()).collect();
    }
    team
}

/// The pairs `(a, b)` (agent indices, `a` before `b` in `team`) of `mode`
/// for `team` among `n_agents`; `edges` are `(from, to)` graph edges, used
/// by [`PairMode::Edges`].
pub fn team_pairs(
    mode: PairMode,
    team: &[usize],
    n_agents: usize,
    edges: &[(usize, usize)],
) -> Vec<(usize, usize)> {
    match mode {
        PairMode::All => (0..team.len())
            .flat_map(|a| (a + 1..team.len()).map(move |b| (team[a], team[b])))
            .collect(),
        PairMode::Leader => team.iter().skip(1).map(|&b| (team[0], b)).collect(),
        PairMode::Edges => {
            let mut at = vec![usize::MAX; n_agents];
            for (k, &a) in team.iter().enumerate() {
                at[a] = k;
            }
            let mut p: Vec<(usize, usize)> = edges
                .iter()
                .map(|&(j, i)| (at[j], at[i]))
                .filter(|&(a, b)| a != usize::MAX && b != usize::MAX && a != b)
                .map(|(a, b)| (a.min(b), a.max(b)))
                .collect();
            p.sort_unstable();
            p.dedup();
            p.into_iter().map(|(a, b)| (team[a], team[b])).collect()
        }
    }
}

/// The number of pairs of `mode` (as [`team_pairs`] lists them).
pub fn pair_count(
    mode: PairMode,
    team: &[usize],
    n_agents: usize,
    edges: &[(usize, usize)],
) -> usize {
    let t = team.len();
    match mode {
        PairMode::All => t * t.saturating_sub(1) / 2,
        PairMode::Leader => t.saturating_sub(1),
        PairMode::Edges => team_pairs(mode, team, n_agents, edges).len(),
    }
}

/// Settings of the metrics (`[metrics]`).
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsSettings {
    /// Consensus tolerance as a fraction of the initial spread.
    pub consensus_fraction: f64,
    /// Absolute floor of the consensus tolerance.
    pub consensus_floor: f64,
    /// Start of the formation-error window [s].
    pub settle_time: f64,
    /// OPI weights (Eq. 33).
    pub opi: opi::OpiWeights,
    /// Pairs of the pair integrals and the OPI (resolved: never a default).
    pub pairs: PairMode,
    /// Graph edges `(from, to)` of every graph of the schedule, for
    /// [`PairMode::Edges`] (empty otherwise).
    pub edges: Vec<(usize, usize)>,
    /// Close-approach radius [m] of the separation metric (`None`: not counted).
    pub separation_radius: Option<f64>,
}

/// Integrals of one pairwise error signal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ErrorIntegrals {
    /// ∫|e| dt (the paper's "ITAE").
    pub iae: f64,
    /// ∫ t|e| dt.
    pub itae: f64,
    /// ∫ e² dt.
    pub ise: f64,
}

/// Metrics of one pair of agents.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairMetrics {
    /// Agent ids `[a, b]`; the error is a − b.
    pub pair: [String; 2],
    /// Per channel x, y, altitude, ψ.
    pub x: ErrorIntegrals,
    /// y channel.
    pub y: ErrorIntegrals,
    /// Altitude channel.
    pub altitude: ErrorIntegrals,
    /// ψ channel.
    pub psi: ErrorIntegrals,
}

impl PairMetrics {
    /// The integrals of channel `c`.
    pub fn channel(&self, c: Channel) -> &ErrorIntegrals {
        match c {
            Channel::X => &self.x,
            Channel::Y => &self.y,
            Channel::Altitude => &self.altitude,
            Channel::Psi => &self.psi,
        }
    }
}

/// Consensus result of one channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ConsensusMetric {
    /// Largest |e| over pairs at t = 0.
    pub initial_spread: f64,
    /// Tolerance used.
    pub tolerance: f64,
    /// Earliest time after which all errors stay within tolerance (null if never).
    pub time: Option<f64>,
    /// Largest |e| over pairs at the end.
    pub final_spread: f64,
}

/// Largest demands on the actuators.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DemandMetrics {
    /// Largest thrust commanded [N].
    pub max_thrust: f64,
    /// Smallest thrust commanded [N] (negative = physically impossible).
    pub min_thrust: f64,
    /// Largest |τ_x|, |τ_y|, |τ_z| commanded [N·m].
    pub max_torque: [f64; 3],
    /// Largest rotor speed the inverse mixer asked for [rad/s].
    pub max_rotor_speed: f64,
    /// Smallest Ωᵢ² asked for [rad²/s²]; negative means no real rotor speed gives the command.
    pub min_rotor_speed_sq: f64,
    /// Fraction of control instants whose command was not realisable (Ωᵢ² < 0 or beyond limits).
    pub infeasible_fraction: f64,
}

/// Formation keeping after the settle time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FormationMetric {
    /// Start of the window [s].
    pub settle_time: f64,
    /// Largest distance from the desired relative position [m].
    pub max_error: f64,
    /// RMS distance [m].
    pub rms_error: f64,
}

/// All metrics of a run (written under `metrics` in `summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Pairwise error integrals.
    pub pairs: Vec<PairMetrics>,
    /// OPI of Eq. (33) from the IAE values (null without pairs).
    pub opi: Option<f64>,
    /// Consensus time per channel (`None` without pairs; written as `{}`).
    #[serde(serialize_with = "empty_map_if_none")]
    pub consensus: Option<PerChannel<ConsensusMetric>>,
    /// Formation error (null without a reference agent and followers).
    pub formation: Option<FormationMetric>,
    /// Per-agent actuator demands, by id.
    pub demands: std::collections::BTreeMap<String, DemandMetrics>,
    /// Minimum separation and close approaches (null with fewer than two agents).
    pub separation: Option<SeparationMetric>,
    /// Messages and the age of information (only with a `[network]`; left
    /// out of `summary.json` without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub network: Option<crate::network::NetworkMetrics>,
}

fn empty_map_if_none<S: serde::Serializer>(
    v: &Option<PerChannel<ConsensusMetric>>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match v {
        Some(p) => p.serialize(s),
        None => s.collect_map(std::iter::empty::<(&str, ConsensusMetric)>()),
    }
}

impl Metrics {
    /// The IAE table, one row per pair, columns x, y, altitude, ψ (Table 8 layout, transposed).
    pub fn iae_table(&self) -> Vec<[f64; 4]> {
        self.pairs
            .iter()
            .map(|p| Channel::ALL.map(|c| p.channel(c).iae))
            .collect()
    }

    /// The consensus result of channel `c` (`None` without pairs).
    pub fn consensus_of(&self, c: Channel) -> Option<&ConsensusMetric> {
        self.consensus.as_ref().map(|p| &p[c])
    }
}

/// Online accumulator; all storage allocated at construction.
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    settings: MetricsSettings,
    team: Vec<usize>,
    /// Pairs (agent indices).
    pairs: Vec<(usize, usize)>,
    ints: Vec<[ErrorIntegrals; 4]>,
    /// Pair errors at the previous sample.
    prev: Vec<[f64; 4]>,
    /// κ − ρ per agent at this sample (not kept in `PairMode::All`).
    cur: Vec<[f64; 4]>,
    /// Per agent: a member of `team`.
    in_team: Vec<bool>,
    separation: separation::Separation,
    prev_t: f64,
    started: bool,
    tol: [f64; 4],
    spread0: [f64; 4],
    last_violation: [f64; 4],
    final_spread: [f64; 4],
    reference: Option<usize>,
    form_sq: f64,
    /// Largest squared formation distance (its root is the largest
    /// distance: the root is monotonic, so the largest root is the root of
    /// the largest, bit for bit).
    form_max_sq: f64,
    form_n: usize,
    demand: Vec<DemandMetrics>,
    infeasible: Vec<usize>,
    samples: usize,
}

impl MetricsAccumulator {
    /// `team` lists the agents whose pairs are measured (leader first);
    /// `reference` is the agent formation errors are measured against.
    /// Storage is O(N + pairs of the mode).
    pub fn new(
        settings: MetricsSettings,
        team: Vec<usize>,
        reference: Option<usize>,
        n_agents: usize,
    ) -> Self {
        let pairs = team_pairs(settings.pairs, &team, n_agents, &settings.edges);
        let np = pairs.len();
        // "all" takes the spread from its pair loop; the others need κ − ρ per agent.
        let nc = if settings.pairs == PairMode::All {
            0
        } else {
            n_agents
        };
        let separation = separation::Separation::new(n_agents, settings.separation_radius);
        let mut in_team = vec![false; n_agents];
        for &a in &team {
            in_team[a] = true;
        }
        MetricsAccumulator {
            settings,
            in_team,
            team,
            pairs,
            ints: vec![[ErrorIntegrals::default(); 4]; np],
            prev: vec![[0.0; 4]; np],
            cur: vec![[0.0; 4]; nc],
            separation,
            prev_t: 0.0,
            started: false,
            tol: [0.0; 4],
            spread0: [0.0; 4],
            last_violation: [f64::NEG_INFINITY; 4],
            final_spread: [0.0; 4],
            reference,
            form_sq: 0.0,
            form_max_sq: 0.0,
            form_n: 0,
            demand: vec![
                DemandMetrics {
                    max_thrust: f64::NEG_INFINITY,
                    min_thrust: f64::INFINITY,
                    max_torque: [0.0; 3],
                    max_rotor_speed: 0.0,
                    min_rotor_speed_sq: f64::INFINITY,
                    infeasible_fraction: 0.0,
                };
                n_agents
            ],
            infeasible: vec![0; n_agents],
            samples: 0,
        }
    }

    /// Adds the sample at time `t` from the team snapshot (hot path).
    #[inline]
    #[allow(clippy::needless_range_loop)] // per-channel arrays indexed in parallel
    pub fn sample(&mut self, t: f64, team: &[crate::control::ChannelSample]) {
        let time = self.pair_time(t);
        let spread = if self.settings.pairs == PairMode::All {
            let pairs = self
                .pairs
                .iter()
                .zip(self.ints.iter_mut())
                .zip(self.prev.iter_mut());
            // The pair loop visits every pair: the largest |e| is the spread
            // (equal, bit for bit, to the extremes' `team_spread`).
            let mut spread = [0.0_f64; 4];
            for ((&(a, b), ints), prev) in pairs {
                let (sa, sb) = (&team[a], &team[b]);
                for c in 0..4 {
                    let e = (sa.q[c] - sa.rho[c]) - (sb.q[c] - sb.rho[c]);
                    spread[c] = spread[c].max(e.abs());
                    if time.started {
                        pair_step(&mut ints[c], prev[c], e, time);
                    }
                    prev[c] = e;
                }
            }
            spread
        } else {
            for &a in &self.team {
                self.cur[a] = kappa_minus_rho(&team[a]);
            }
            pairs_errors(&self.pairs, &mut self.ints, &mut self.prev, &self.cur, time);
            team_spread(self.team.iter().map(|&a| &self.cur[a]))
        };
        self.separation
            .check(t, |i| [team[i].q[0], team[i].q[1], team[i].q[2]]);
        let form = self
            .reference
            .map(|r| move |f: usize| formation_d2(&team[f], &team[r]));
        self.finish_sample(t, spread, form);
    }

    /// The time step of the pair integrals for a sample at `t`.
    fn pair_time(&self, t: f64) -> PairTime {
        PairTime {
            started: self.started,
            dt: t - self.prev_t,
            prev_t: self.prev_t,
            t,
        }
    }

    /// Whether [`MetricsAccumulator::split`] applies: pairs other than
    /// `"all"` (whose pair loop gives the spread, on one thread).
    pub(crate) fn splits(&self) -> bool {
        self.settings.pairs != PairMode::All
    }

    /// The parts of a sample at `t` that can be computed agent by agent and
    /// pair by pair, on several threads ([`Split`]); then
    /// [`MetricsAccumulator::finish_sample`] on one. Only where
    /// [`MetricsAccumulator::splits`].
    pub(crate) fn split(&mut self, t: f64) -> Split<'_> {
        let time = self.pair_time(t);
        let formation = self.reference.filter(|_| t >= self.settings.settle_time);
        Split {
            cur: &mut self.cur,
            pairs: &self.pairs,
            ints: &mut self.ints,
            prev: &mut self.prev,
            demand: &mut self.demand,
            infeasible: &mut self.infeasible,
            separation: &mut self.separation,
            time,
            formation,
            in_team: &self.in_team,
        }
    }

    /// Where a split sample's κ − ρ per agent goes, and which agents are
    /// team members (their extremes give the spread).
    pub(crate) fn cur_parts(&mut self) -> (&mut [[f64; 4]], &[bool]) {
        (&mut self.cur, &self.in_team)
    }

    /// Exchanges the per-agent κ − ρ with `other` (of the same length): the
    /// parallel path fills the next sample's while the pair integrals still
    /// read this one's.
    pub(crate) fn swap_cur(&mut self, other: &mut Vec<[f64; 4]>) {
        debug_assert_eq!(self.cur.len(), other.len());
        std::mem::swap(&mut self.cur, other);
    }

    /// Per agent, whether it is one of the team the metrics follow.
    pub(crate) fn in_team(&self) -> &[bool] {
        &self.in_team
    }

    /// The rest of a sample at `t` once the per-agent and per-pair parts
    /// are done: the spread per channel, the consensus bookkeeping and the
    /// formation error (`form(f)`: agent f's squared distance to its slot
    /// relative to the reference, [`formation_d2`]; summed here in team
    /// order, so the sum does not depend on who computed the terms).
    #[allow(clippy::needless_range_loop)] // per-channel arrays indexed in parallel
    pub(crate) fn finish_sample(
        &mut self,
        t: f64,
        spread: [f64; 4],
        form: Option<impl Fn(usize) -> f64>,
    ) {
        if !self.started {
            self.spread0 = spread;
            for c in 0..4 {
                self.tol[c] = (self.settings.consensus_fraction * spread[c])
                    .max(self.settings.consensus_floor);
            }
            self.started = true;
        }
        for c in 0..4 {
            if spread[c] > self.tol[c] {
                self.last_violation[c] = t;
            }
        }
        self.final_spread = spread;
        if let (Some(r), Some(form)) = (self.reference, form)
            && t >= self.settings.settle_time
        {
            for &f in &self.team {
                if f == r {
                    continue;
                }
                let d2 = form(f);
                self.form_sq += d2;
                self.form_max_sq = self.form_max_sq.max(d2);
                self.form_n += 1;
            }
        }
        self.prev_t = t;
        self.samples += 1;
    }

    /// Records agent `i`'s commanded wrench and the squared rotor speeds the
    /// inverse mixer asked for; `feasible` says whether the rotors can give it.
    #[inline]
    pub fn demand(
        &mut self,
        i: usize,
        w: &crate::model::Wrench,
        omega_sq: &[f64; 4],
        feasible: bool,
    ) {
        record_demand(
            &mut self.demand[i],
            &mut self.infeasible[i],
            w,
            omega_sq,
            feasible,
        );
    }

    #[allow(clippy::needless_range_loop)] // per-channel arrays indexed in parallel
    /// The metrics so far; `ids` names the agents, `last_t` is the time reached.
    pub fn finish(&self, ids: &[String], control_samples: usize) -> Metrics {
        let pairs: Vec<PairMetrics> = self
            .pairs
            .iter()
            .zip(&self.ints)
            .map(|(&(a, b), i)| PairMetrics {
                pair: [ids[a].clone(), ids[b].clone()],
                x: i[0],
                y: i[1],
                altitude: i[2],
                psi: i[3],
            })
            .collect();
        let consensus = (self.team.len() >= 2).then(|| {
            PerChannel::from_fn(|ch| {
                let c = ch.index();
                let time = if self.final_spread[c] > self.tol[c] {
                    None
                } else if self.last_violation[c] == f64::NEG_INFINITY {
                    Some(0.0)
                } else {
                    Some(self.last_violation[c])
                };
                ConsensusMetric {
                    initial_spread: self.spread0[c],
                    tolerance: self.tol[c],
                    time,
                    final_spread: self.final_spread[c],
                }
            })
        });
        let iae: Vec<[f64; 4]> = self
            .ints
            .iter()
            .map(|i| [i[0].iae, i[1].iae, i[2].iae, i[3].iae])
            .collect();
        let opi = if iae.is_empty() {
            None
        } else {
            opi::opi(&iae, &self.settings.opi).ok()
        };
        let formation = (self.form_n > 0).then(|| FormationMetric {
            settle_time: self.settings.settle_time,
            max_error: self.form_max_sq.sqrt(),
            rms_error: (self.form_sq / self.form_n as f64).sqrt(),
        });
        let demands = ids
            .iter()
            .zip(&self.demand)
            .zip(&self.infeasible)
            .map(|((id, d), n)| {
                let mut d = *d;
                d.infeasible_fraction = if control_samples > 0 {
                    *n as f64 / control_samples as f64
                } else {
                    0.0
                };
                (id.clone(), d)
            })
            .collect();
        Metrics {
            pairs,
            opi,
            consensus,
            formation,
            demands,
            separation: self.separation.finish(ids),
            network: None,
        }
    }
}

/// The spread per channel of a team whose κ − ρ values are `d`: the
/// largest pairwise |d_a − d_b|, in O(N) from the extremes. For two agents
/// |fl(d_a − d_b)| = fl(max − min) of the two (rounding is symmetric), and
/// rounding is monotone, so fl(hi − lo) is the largest pairwise value, bit
/// for bit. As the pairwise maximum (from +0, `f64::max` skipping NaN) this
/// skips NaN agents and gives +0 without a positive difference (fewer than
/// two agents, all equal, ∞ − ∞).
pub fn team_spread<'a>(d: impl Iterator<Item = &'a [f64; 4]>) -> [f64; 4] {
    let mut x = Extremes::default();
    for v in d {
        x.add(v);
    }
    x.spread()
}

/// The time step of a sample's pair integrals: whether a previous sample
/// exists, its time `prev_t`, this one's `t`, `dt = t − prev_t`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairTime {
    pub started: bool,
    pub dt: f64,
    pub prev_t: f64,
    pub t: f64,
}

/// One pair channel's trapezoid step of |e|, t·|e| and e² from the previous
/// error `ep` to `e`.
#[inline(always)]
fn pair_step(ints: &mut ErrorIntegrals, ep: f64, e: f64, time: PairTime) {
    let PairTime { dt, prev_t, t, .. } = time;
    ints.iae += 0.5 * dt * (ep.abs() + e.abs());
    ints.itae += 0.5 * dt * (prev_t * ep.abs() + t * e.abs());
    ints.ise += 0.5 * dt * (ep * ep + e * e);
}

/// The pair `(a, b)`'s errors `(κ_a − ρ_a) − (κ_b − ρ_b)` per channel from
/// `cur` (κ − ρ per agent) into its integrals and previous errors.
#[inline(always)]
pub(crate) fn pair_errors(
    (a, b): (usize, usize),
    ints: &mut [ErrorIntegrals; 4],
    prev: &mut [f64; 4],
    cur: &[[f64; 4]],
    time: PairTime,
) {
    let (da, db) = (&cur[a], &cur[b]);
    for c in 0..4 {
        let e = da[c] - db[c];
        if time.started {
            pair_step(&mut ints[c], prev[c], e, time);
        }
        prev[c] = e;
    }
}

/// Pairs ahead of the one being summed whose terms [`pairs_errors`]
/// prefetches.
const PAIRS_AHEAD: usize = 8;

/// [`pair_errors`] of every pair of `pairs` (with their integrals `ints`
/// and previous errors `prev`, one per pair), in order; the per-agent terms
/// of the pairs [`PAIRS_AHEAD`] further on prefetched (`cur` is indexed at
/// random by a large team's edges).
#[inline]
pub(crate) fn pairs_errors(
    pairs: &[(usize, usize)],
    ints: &mut [[ErrorIntegrals; 4]],
    prev: &mut [[f64; 4]],
    cur: &[[f64; 4]],
    time: PairTime,
) {
    for (k, ((&ab, ints), prev)) in pairs.iter().zip(ints).zip(prev).enumerate() {
        if let Some(&(a, b)) = pairs.get(k + PAIRS_AHEAD) {
            crate::prefetch::prefetch(&cur[a]);
            crate::prefetch::prefetch(&cur[b]);
        }
        pair_errors(ab, ints, prev, cur, time);
    }
}

/// κ − ρ of one agent's sample, per channel.
#[inline(always)]
pub(crate) fn kappa_minus_rho(s: &crate::control::ChannelSample) -> [f64; 4] {
    std::array::from_fn(|c| s.q[c] - s.rho[c])
}

/// Follower `f`'s squared 3-D distance from its slot relative to the
/// reference `r`: |(q_f − q_r) − (ρ_f − ρ_r)|² over x, y, h.
#[inline(always)]
pub(crate) fn formation_d2(
    sf: &crate::control::ChannelSample,
    sr: &crate::control::ChannelSample,
) -> f64 {
    let mut d2 = 0.0;
    for c in 0..3 {
        let e = (sf.q[c] - sr.q[c]) - (sf.rho[c] - sr.rho[c]);
        d2 += e * e;
    }
    d2
}

/// The running extremes of κ − ρ per channel over part of a team, to be
/// merged (max and min: exact in any order) into [`Extremes::spread`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Extremes {
    hi: [f64; 4],
    lo: [f64; 4],
}

impl Default for Extremes {
    fn default() -> Self {
        Extremes {
            hi: [f64::NEG_INFINITY; 4],
            lo: [f64::INFINITY; 4],
        }
    }
}

impl Extremes {
    /// Takes in one agent's κ − ρ.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // per-channel arrays indexed in parallel
    pub fn add(&mut self, v: &[f64; 4]) {
        for c in 0..4 {
            self.hi[c] = self.hi[c].max(v[c]);
            self.lo[c] = self.lo[c].min(v[c]);
        }
    }

    /// Takes in another part's extremes.
    #[allow(clippy::needless_range_loop)] // per-channel arrays indexed in parallel
    pub fn merge(&mut self, o: &Extremes) {
        for c in 0..4 {
            self.hi[c] = self.hi[c].max(o.hi[c]);
            self.lo[c] = self.lo[c].min(o.lo[c]);
        }
    }

    /// max − min per channel (0 for an empty or agreeing team).
    pub fn spread(&self) -> [f64; 4] {
        std::array::from_fn(|c| {
            let s = self.hi[c] - self.lo[c];
            if s > 0.0 { s } else { 0.0 }
        })
    }
}

/// The parts of one sample that are computed agent by agent and pair by
/// pair ([`MetricsAccumulator::split`]), each through the same expression
/// as [`MetricsAccumulator::sample`]: κ − ρ into `cur` (team agents' into
/// [`Extremes`]), each pair's step by [`pair_errors`], each agent's
/// demand by [`record_demand`], the separation check, each follower's
/// [`formation_d2`] against `formation` (the reference, when the formation
/// error is being accumulated).
pub(crate) struct Split<'a> {
    pub cur: &'a mut [[f64; 4]],
    pub pairs: &'a [(usize, usize)],
    pub ints: &'a mut [[ErrorIntegrals; 4]],
    pub prev: &'a mut [[f64; 4]],
    pub demand: &'a mut [DemandMetrics],
    pub infeasible: &'a mut [usize],
    pub separation: &'a mut separation::Separation,
    pub time: PairTime,
    pub formation: Option<usize>,
    /// Per agent, whether it is one of the team (its κ − ρ in the extremes).
    pub in_team: &'a [bool],
}

/// One control instant's demand of an agent into its slot (see
/// [`MetricsAccumulator::demand`]).
#[inline(always)]
pub fn record_demand(
    d: &mut DemandMetrics,
    infeasible: &mut usize,
    w: &crate::model::Wrench,
    omega_sq: &[f64; 4],
    feasible: bool,
) {
    d.max_thrust = d.max_thrust.max(w.ft);
    d.min_thrust = d.min_thrust.min(w.ft);
    for k in 0..3 {
        d.max_torque[k] = d.max_torque[k].max(w.tau[k].abs());
    }
    for s in omega_sq {
        d.min_rotor_speed_sq = d.min_rotor_speed_sq.min(*s);
        d.max_rotor_speed = d.max_rotor_speed.max(s.max(0.0).sqrt());
    }
    if !feasible {
        *infeasible += 1;
    }
}

/// The spread as the paper's all-pairs loop takes it: the largest |e| over
/// the pairs (the reference [`team_spread`] equals).
pub fn pairwise_spread(d: &[[f64; 4]]) -> [f64; 4] {
    let mut spread = [0.0_f64; 4];
    for a in 0..d.len() {
        for b in a + 1..d.len() {
            for c in 0..4 {
                spread[c] = spread[c].max((d[a][c] - d[b][c]).abs());
            }
        }
    }
    spread
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ChannelSample;
    use rand::{RngExt, SeedableRng};

    fn settings(pairs: PairMode, edges: Vec<(usize, usize)>) -> MetricsSettings {
        MetricsSettings {
            consensus_fraction: 0.05,
            consensus_floor: 1e-3,
            settle_time: 0.0,
            opi: opi::OpiWeights::default(),
            pairs,
            edges,
            separation_radius: Some(0.3),
        }
    }

    /// κ − ρ values that stress the extremes: ties, ±0, tiny and huge
    /// magnitudes, ∞ and NaN.
    fn value(rng: &mut rand::rngs::ChaCha8Rng) -> f64 {
        match rng.random_range(0..12) {
            0 => 0.0,
            1 => -0.0,
            2 => f64::from(rng.random_range(-2..=2_i32)),
            3 => rng.random_range(-1.0..1.0) * 1e-300,
            4 => rng.random_range(-1.0..1.0) * 1e300,
            5 => f64::NAN,
            6 => [f64::INFINITY, f64::NEG_INFINITY][rng.random_range(0..2)],
            _ => rng.random_range(-10.0..10.0),
        }
    }

    #[test]
    fn extremes_spread_is_bit_identical_to_the_all_pairs_maximum() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
        for case in 0..20_000 {
            let n = case % 9;
            let d: Vec<[f64; 4]> = (0..n)
                .map(|_| std::array::from_fn(|_| value(&mut rng)))
                .collect();
            let (want, got) = (pairwise_spread(&d), team_spread(d.iter()));
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{d:?}");
        }
    }

    fn snapshots(rng: &mut rand::rngs::ChaCha8Rng, n: usize, k: usize) -> Vec<Vec<ChannelSample>> {
        (0..k)
            .map(|step| {
                let shrink = 1.0 / (1.0 + step as f64);
                (0..n)
                    .map(|_| ChannelSample {
                        q: std::array::from_fn(|_| rng.random_range(-1.0..1.0) * shrink),
                        qd: [0.0; 4],
                        rho: std::array::from_fn(|_| f64::from(rng.random_range(-1..=1_i32))),
                    })
                    .collect()
            })
            .collect()
    }

    fn run(acc: &mut MetricsAccumulator, snaps: &[Vec<ChannelSample>]) -> Metrics {
        for (k, s) in snaps.iter().enumerate() {
            acc.sample(0.01 * k as f64, s);
        }
        let ids: Vec<String> = (0..snaps[0].len()).map(|i| format!("A{i}")).collect();
        acc.finish(&ids, snaps.len())
    }

    #[test]
    fn pair_modes_give_the_same_consensus_and_their_own_pairs() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(9);
        for case in 0..60 {
            let n = 2 + case % 9;
            let team: Vec<usize> = (0..n).rev().collect(); // reference = agent n − 1
            let snaps = snapshots(&mut rng, n, 3 + case % 20);
            let edges: Vec<(usize, usize)> = (1..n)
                .map(|i| (rng.random_range(0..i), i))
                .chain([(0, n - 1), (n - 1, 0)])
                .collect();
            let by_mode = |mode, edges: Vec<(usize, usize)>| {
                let mut acc =
                    MetricsAccumulator::new(settings(mode, edges), team.clone(), Some(n - 1), n);
                run(&mut acc, &snaps)
            };
            let all = by_mode(PairMode::All, vec![]);
            let leader = by_mode(PairMode::Leader, vec![]);
            let by_edges = by_mode(PairMode::Edges, edges.clone());
            // The O(N) spread and consensus time equal the all-pairs ones, bit for bit.
            for m in [&leader, &by_edges] {
                assert_eq!(m.consensus, all.consensus, "case {case}");
                assert_eq!(m.formation, all.formation);
                assert_eq!(m.separation, all.separation);
            }
            // "all": n(n−1)/2 pairs in team order; "leader": the first n − 1 of them.
            assert_eq!(all.pairs.len(), n * (n - 1) / 2);
            assert_eq!(leader.pairs, all.pairs[..n - 1]);
            assert!(
                leader
                    .pairs
                    .iter()
                    .all(|p| p.pair[0] == format!("A{}", n - 1))
            );
            // "edges": each graph edge once, as the "all" entry of the same pair.
            let mut want: Vec<&PairMetrics> = all
                .pairs
                .iter()
                .filter(|p| {
                    edges.iter().any(|&(j, i)| {
                        let (a, b) = (format!("A{j}"), format!("A{i}"));
                        (p.pair[0] == a && p.pair[1] == b) || (p.pair[0] == b && p.pair[1] == a)
                    })
                })
                .collect();
            want.dedup();
            assert_eq!(
                by_edges.pairs.iter().collect::<Vec<_>>(),
                want,
                "case {case}"
            );
            assert_eq!(by_edges.opi.is_some(), !want.is_empty());
        }
    }

    #[test]
    fn edge_pairs_leave_out_agents_outside_the_team_and_repeat_no_pair() {
        // Team 2, 0, 3 (agent 1 is solo); edges both ways and through agent 1.
        let team = [2, 0, 3];
        let edges = [(2, 0), (0, 2), (1, 3), (3, 0), (0, 3), (2, 3)];
        assert_eq!(
            team_pairs(PairMode::Edges, &team, 4, &edges),
            [(2, 0), (2, 3), (0, 3)]
        );
        assert_eq!(pair_count(PairMode::Edges, &team, 4, &edges), 3);
        assert_eq!(
            team_pairs(PairMode::Leader, &team, 4, &[]),
            [(2, 0), (2, 3)]
        );
        assert_eq!(
            team_pairs(PairMode::All, &team, 4, &[]),
            [(2, 0), (2, 3), (0, 3)]
        );
        assert_eq!(pair_count(PairMode::All, &[0], 4, &[]), 0);
    }

    #[test]
    fn pair_mode_defaults_and_the_refusal_of_all_pairs_for_large_teams() {
        assert_eq!(PairMode::resolve(None, 3), Ok(PairMode::All));
        assert_eq!(
            PairMode::resolve(None, PairMode::DEFAULT_ALL_MAX),
            Ok(PairMode::All)
        );
        assert_eq!(
            PairMode::resolve(None, PairMode::DEFAULT_ALL_MAX + 1),
            Ok(PairMode::Leader)
        );
        assert_eq!(
            PairMode::resolve(Some(PairMode::All), 2000),
            Ok(PairMode::All)
        );
        assert_eq!(
            PairMode::resolve(Some(PairMode::Edges), 10_000),
            Ok(PairMode::Edges)
        );
        assert_eq!(
            PairMode::resolve(Some(PairMode::All), 2001).unwrap_err(),
            "\"all\" is 2001000 pairs for 2001 team agents, more than the 2000 agents \"all\" allows (use \"edges\" or \"leader\")"
        );
    }
}
