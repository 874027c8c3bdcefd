//! The parallel path of the stepping loop: the per-agent work of a step —
//! the snapshot of each agent, its controller update and rotor model, its
//! integration, its share of the metrics — in chunks of agents on a
//! [`Crew`], with the same numbers as the sequential loop bit for bit.
//!
//! Why the results cannot depend on the number of threads:
//!
//! * every controller reads the same snapshot (`team`, filled in a phase
//!   before any controller runs, or in the integration of the step before
//!   into a buffer of its own) and writes only its own agent;
//! * each agent's arithmetic is the sequential loop's own code
//!   (`sample_agent`, `control_agent`, `integrate_agent`, the metrics'
//!   kernels `kappa_minus_rho`, `pair_errors`, `record_demand`,
//!   `formation_d2`), run once per agent whatever the chunk or thread it
//!   falls on;
//! * what is combined across agents is combined exactly: extremes (max and
//!   min, the same in any order), the lowest failing index (a min), and the
//!   one sum, the formation error, is taken afterwards on the calling
//!   thread in team order from per-agent terms;
//! * a divergence: the sequential loop stops at the first failing agent,
//!   leaving it at its state at t and later agents not integrated. Here every
//!   agent is integrated (each failing one put back to its state at t by
//!   `integrate_agent`), the lowest failing index k is found, and the agents
//!   after k are put back from the state saved before the step: the same
//!   states, the same failure, the same trace row.
//!
//! A control step is two phases (two jobs of the crew): the snapshot with
//! each agent's κ − ρ and the team's extremes (after the leader's sample,
//! for the formation heading); then each agent's update and, unless the
//! step writes a trace row, its integration right after (a controller reads
//! the snapshot, never another agent's state), with its demand and
//! formation terms; in the same phase each member integrates its share of
//! the metric pairs, and the member that claims it first runs the
//! separation check (the others take its chunks meanwhile). A step with a
//! trace row integrates in a third phase after the row; a step without
//! control is one phase.
//!
//! The snapshot phase usually does not run: where the formation frame's
//! heading does not depend on the leader's state (inertial, the paper's
//! experiments, or no leader) and the next step is a control instant, the
//! phase that integrates an agent samples it for the next instant right
//! after ([`PresampleAt`]), into buffers of its own that the next control
//! instant swaps in. A control step is then one phase: one hand-over
//! between the members fewer, one pass over the agents' states fewer, and
//! the stores of the snapshot, whose lines the other members have read at
//! the last instant and must give up, overlap with the next agent's
//! arithmetic instead of following each other in a short loop (measured,
//! `docs/performance.md`, "Swarms at scale").
//!
//! The loops prefetch, a few agents ahead, what they read at random or
//! sparsely (`crate::prefetch`): the in-neighbours' samples, the
//! controller's state, the disturbances, the snapshot's lines to be
//! written (with the intent to write), the agent's demand slot and the
//! slot its state before the step is saved in (with the intent to write);
//! the phase that updates and integrates each agent, which touches an
//! agent once a step, also the agent itself and what its snapshot taken
//! ahead reads; a chunk prefetches its first agents before it starts.
//!
//! Nothing is allocated per step: the slots and partials are sized when the
//! path is set up, a job is a closure on the stack.

use super::crew::{Crew, Disjoint, Padded};
use super::{
    AgentRt, CONTROL_AHEAD, Demand, Failure, SNAPSHOT_AHEAD, control_agent, integrate_agent,
    prefetch_control, prefetch_snapshot, sample_one,
};
use crate::control::{ChannelSample, TeamView};
use crate::formation::FormationLaw;
use crate::graph::Digraph;
use crate::metrics::{Extremes, MetricsAccumulator, Split};
use crate::model::AgentState;
use crate::prefetch::prefetch_write;
use crate::scenario::{AgentSpec, Scenario};
use std::ops::Range;
use std::sync::Mutex;

/// Below this many agents a step is too little work to share: the
/// sequential loop runs whatever the thread count (measured, see
/// `docs/performance.md`, "Multi-core stepping").
pub const PARALLEL_MIN_AGENTS: usize = 64;

/// Fewest agents in a chunk (a chunk is one claim of a member).
const MIN_CHUNK: usize = 16;

/// Most agents in a chunk.
const MAX_CHUNK: usize = 1024;

/// Metric pairs in a side task.
const PAIR_CHUNK: usize = 1024;

/// Chunks per member: enough that a member slowed down by other work on its
/// core leaves a share of its block to the others.
const CHUNKS_PER_THREAD: usize = 32;

/// Per-agent scratch of the parallel path.
#[derive(Clone, Copy, Debug, Default)]
struct Slot {
    /// State before the step being integrated.
    prev: AgentState,
    /// Dormand–Prince step size before the step.
    prev_h: f64,
}

/// What every controller reads at a control instant.
#[derive(Clone, Copy)]
pub(super) struct TeamInputs<'a> {
    /// The snapshot.
    pub team: &'a [ChannelSample],
    /// The graph in force.
    pub graph: Option<&'a Digraph>,
    /// The leader.
    pub leader: Option<usize>,
    /// How offsets enter the consensus sums.
    pub law: FormationLaw,
    /// The agents' specifications (their disturbances, prefetched).
    pub specs: &'a [AgentSpec],
}

impl TeamInputs<'_> {
    #[inline(always)]
    fn view(&self, i: usize) -> TeamView<'_> {
        TeamView::new(i, self.team, self.graph, self.leader, self.law)
    }
}

/// What one member found in a phase.
#[derive(Clone, Debug, Default)]
struct Partial {
    extremes: Extremes,
    /// The extremes of the snapshot taken ahead ([`PresampleAt`]).
    next_extremes: Extremes,
    failure: Option<(usize, Failure)>,
}

/// When to take the snapshot of the next control instant in the phase that
/// integrates up to it: each agent sampled right after its integration
/// (its state is at hand, and the stores of its sample go out while the
/// next agent is computed), so that the next control instant has no
/// snapshot phase of its own. The same numbers as that phase: the same
/// `sample_one` and κ − ρ of the same states, at the same time `t`, in a
/// formation frame whose heading does not depend on the leader's state
/// (`heading`: its sin and cos), into buffers of their own (the pair
/// integrals of this instant still read the current κ − ρ, and the
/// current snapshot stays the one [`Simulation::set_controller`] resets
/// from).
///
/// [`Simulation::set_controller`]: super::Simulation::set_controller
#[derive(Clone, Copy, Debug)]
pub(super) struct PresampleAt {
    /// The step of the next control instant.
    pub step: usize,
    /// Its time.
    pub t: f64,
    /// The formation frame's heading, sin and cos.
    pub heading: (f64, f64),
}

/// The crew and the per-agent slots of the parallel path.
pub(super) struct Parallel {
    crew: Crew,
    n: usize,
    chunk: usize,
    slots: Vec<Slot>,
    /// Per agent: the formation term of the last split sample
    /// (`formation_d2`), summed in team order on the calling thread.
    form_d2: Vec<f64>,
    /// One per member, each written by its member only (uncontended locks),
    /// each on lines of its own: a member updates its extremes at every
    /// agent, and partials side by side would pass a line between the
    /// cores at each update.
    partials: Vec<Padded<Mutex<Partial>>>,
    /// The snapshot taken ahead ([`PresampleAt`]), its κ − ρ and extremes, and
    /// the step it is for (`None`: none taken, or no longer valid).
    next: Vec<ChannelSample>,
    next_cur: Vec<[f64; 4]>,
    next_extremes: Extremes,
    next_step: Option<usize>,
}

/// The lower-index failure of two.
fn first_failure(
    a: Option<(usize, Failure)>,
    b: Option<(usize, Failure)>,
) -> Option<(usize, Failure)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if x.0 <= y.0 { x } else { y }),
        (x, None) => x,
        (None, y) => y,
    }
}

/// One unit of work of a phase.
enum Task {
    /// The phase's side task `j` (`0..side`).
    Side(usize),
    /// A chunk of agents.
    Agents(Range<usize>),
}

/// A phase's work on one task, with the member's partial.
type PhaseFn<'a> = dyn Fn(Task, &mut Partial) + Sync + 'a;

/// Runs one phase on `crew`: `f` on each of `side` side tasks and each
/// chunk of `chunk` agents of `0..n`, each once, on whichever member
/// claims it; returns the members' partials, merged (failure: the lowest
/// index).
fn phase(
    crew: &mut Crew,
    partials: &[Padded<Mutex<Partial>>],
    (n, chunk, side): (usize, usize, usize),
    f: &PhaseFn<'_>,
) -> Partial {
    let take = |p: &Padded<Mutex<Partial>>| {
        std::mem::take(&mut *p.0.lock().unwrap_or_else(|e| e.into_inner()))
    };
    for p in partials {
        take(p);
    }
    crew.run(side + n.div_ceil(chunk), &|m| {
        let mut mine = partials[m.index()]
            .0
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        while let Some(c) = m.claim() {
            let task = match c.checked_sub(side) {
                None => Task::Side(c),
                Some(c) => Task::Agents(c * chunk..((c + 1) * chunk).min(n)),
            };
            f(task, &mut mine);
        }
    });
    let mut all = Partial::default();
    for p in partials {
        let p = take(p);
        all.extremes.merge(&p.extremes);
        all.next_extremes.merge(&p.next_extremes);
        all.failure = first_failure(all.failure, p.failure);
    }
    all
}

impl Parallel {
    /// The parallel path for `n` agents on `crew`.
    pub(super) fn new(crew: Crew, n: usize) -> Self {
        let threads = crew.threads();
        let chunk = (n / (threads * CHUNKS_PER_THREAD)).clamp(MIN_CHUNK, MAX_CHUNK);
        Parallel {
            partials: (0..threads).map(|_| Padded::default()).collect(),
            crew,
            n,
            chunk,
            slots: vec![Slot::default(); n],
            form_d2: vec![0.0; n],
            next: Vec::new(),
            next_cur: Vec::new(),
            next_extremes: Extremes::default(),
            next_step: None,
        }
    }

    /// The snapshot taken ahead for `step`, if there is one: exchanged into
    /// `team` and the metrics' κ − ρ, its extremes returned.
    pub(super) fn take_presample(
        &mut self,
        step: usize,
        team: &mut Vec<ChannelSample>,
        metrics: &mut MetricsAccumulator,
    ) -> Option<Extremes> {
        if self.next_step.take() != Some(step) {
            return None;
        }
        std::mem::swap(team, &mut self.next);
        metrics.swap_cur(&mut self.next_cur);
        Some(std::mem::take(&mut self.next_extremes))
    }

    /// Sizes the buffers of a snapshot taken ahead (once).
    fn presample_buffers(&mut self) {
        if self.next.len() != self.n {
            self.next = vec![ChannelSample::default(); self.n];
            self.next_cur = vec![[0.0; 4]; self.n];
        }
    }

    /// After a phase that took the snapshot ahead for `pre` (and found
    /// `failure`): keeps it, or drops it after a divergence.
    fn keep_presample(&mut self, pre: Option<PresampleAt>, failure: bool, extremes: Extremes) {
        self.next_step = pre.filter(|_| !failure).map(|p| p.step);
        self.next_extremes = extremes;
    }

    /// Threads of the crew.
    pub(super) fn threads(&self) -> usize {
        self.crew.threads()
    }

    /// Fills `team` with every agent's channels and formation offsets at
    /// time t (`heading`: the formation frame's sin and cos, from the leader); with
    /// `metrics` (where they split), each agent's κ − ρ into it and the team
    /// agents' extremes, returned.
    pub(super) fn snapshot(
        &mut self,
        agents: &mut [AgentRt],
        team: &mut [ChannelSample],
        metrics: Option<(&mut [[f64; 4]], &[bool])>,
        sc: &Scenario,
        heading: (f64, f64),
        t: f64,
    ) -> Extremes {
        let (agents, team) = (Disjoint::new(agents), Disjoint::new(team));
        let (cur, in_team) = match metrics {
            Some((cur, in_team)) => (Some(Disjoint::new(cur)), in_team),
            None => (None, &[][..]),
        };
        let shape = (self.n, self.chunk, 0);
        phase(&mut self.crew, &self.partials, shape, &|task, part| {
            let Task::Agents(r) = task else { return };
            // SAFETY: `r` is a chunk this member claimed, used once per slice.
            let (a, s) = unsafe { (agents.get(r.clone()), team.get(r.clone())) };
            // SAFETY: as above.
            let mut cur = cur.as_ref().map(|c| unsafe { c.get(r.clone()) });
            let specs = &sc.agents[r.clone()];
            for k in 0..SNAPSHOT_AHEAD {
                prefetch_sample(k, a, specs, s, cur.as_deref_mut());
            }
            for k in 0..a.len() {
                let i = r.start + k;
                prefetch_sample(k + SNAPSHOT_AHEAD, a, specs, s, cur.as_deref_mut());
                let m = cur
                    .as_mut()
                    .map(|c| (&mut c[k], in_team, &mut part.extremes));
                snapshot_one(&mut a[k], &sc.agents[i], i, (t, heading), &mut s[k], m);
            }
        })
        .extremes
    }

    /// Every agent's control update and rotor model at time t from the
    /// snapshot, its demand (and, with `metrics`, the rest of the sample's
    /// per-agent and per-pair parts) into the metrics; with `integrate`,
    /// each agent integrated right after its update (as
    /// [`Parallel::integrate`]) and the failure of the lowest-index failing
    /// agent returned.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn control(
        &mut self,
        agents: &mut [AgentRt],
        inputs: TeamInputs<'_>,
        metrics: &mut MetricsAccumulator,
        split: bool,
        integrate: Option<(&Scenario, &[String])>,
        pre: Option<PresampleAt>,
        t: f64,
    ) -> Option<Failure> {
        let pre = pre.filter(|_| integrate.is_some());
        if pre.is_some() {
            self.presample_buffers();
        }
        let agents_d = Disjoint::new(agents);
        let slots = Disjoint::new(&mut self.slots);
        let form_d2 = Disjoint::new(&mut self.form_d2);
        let (next_d, next_cur_d) = (
            Disjoint::new(&mut self.next),
            Disjoint::new(&mut self.next_cur),
        );
        let Split {
            cur,
            pairs,
            ints,
            prev,
            demand,
            infeasible,
            separation,
            time,
            formation,
            in_team,
            ..
        } = metrics.split(t);
        let (demand, infeasible) = (Disjoint::new(demand), Disjoint::new(infeasible));
        // The pair integrals (member k: the k-th share) and the separation
        // check (the last member), besides the agents.
        let pair_parts = split.then(|| {
            (
                pairs,
                Disjoint::new(ints),
                Disjoint::new(prev),
                &*cur,
                Mutex::new(separation),
                time,
            )
        });
        let form = if split { formation } else { None };
        let team = inputs.team;
        // Side tasks: the separation check (first: the longest), then the
        // pair integrals in chunks of PAIR_CHUNK pairs.
        let side = pair_parts
            .as_ref()
            .map_or(0, |p| 1 + p.0.len().div_ceil(PAIR_CHUNK));
        let shape = (self.n, self.chunk, side);
        let result = phase(&mut self.crew, &self.partials, shape, &|task, part| {
            let r = match task {
                Task::Agents(r) => r,
                Task::Side(j) => {
                    let Some((pairs, ints, prev, cur, sep, time)) = &pair_parts else {
                        return;
                    };
                    if j == 0 {
                        let mut sep = sep.lock().unwrap_or_else(|e| e.into_inner());
                        sep.check(time.t, |i| [team[i].q[0], team[i].q[1], team[i].q[2]]);
                        return;
                    }
                    let own = (j - 1) * PAIR_CHUNK..(j * PAIR_CHUNK).min(pairs.len());
                    // SAFETY: each pair chunk is one task, claimed once.
                    let (ints, prev) = unsafe { (ints.get(own.clone()), prev.get(own.clone())) };
                    crate::metrics::pairs_errors(&pairs[own], ints, prev, cur, *time);
                    return;
                }
            };
            // SAFETY: `r` is a chunk this member claimed, used once per slice.
            let (a, sl, dm, inf, fd) = unsafe {
                (
                    agents_d.get(r.clone()),
                    slots.get(r.clone()),
                    demand.get(r.clone()),
                    infeasible.get(r.clone()),
                    form_d2.get(r.clone()),
                )
            };
            // SAFETY: as above.
            let mut next =
                pre.map(|_| unsafe { (next_d.get(r.clone()), next_cur_d.get(r.clone())) });
            let specs = &inputs.specs[r.clone()];
            let fused = integrate.is_some();
            for k in 0..SNAPSHOT_AHEAD {
                prefetch_fused(k, a, specs, next.as_mut(), fused);
                prefetch_slots(k, sl, dm, fused);
            }
            for k in 0..CONTROL_AHEAD {
                prefetch_update(k, r.start, a, &inputs);
            }
            for k in 0..a.len() {
                let i = r.start + k;
                prefetch_fused(k + SNAPSHOT_AHEAD, a, specs, next.as_mut(), fused);
                prefetch_slots(k + SNAPSHOT_AHEAD, sl, dm, fused);
                prefetch_update(k + CONTROL_AHEAD, r.start, a, &inputs);
                let (a, slot, dm, inf, fd) =
                    (&mut a[k], &mut sl[k], &mut dm[k], &mut inf[k], &mut fd[k]);
                let d: Demand = control_agent(a, &inputs.view(i), t);
                crate::metrics::record_demand(dm, inf, &d.demand, &d.omega_sq, d.feasible);
                if let Some(rf) = form {
                    *fd = crate::metrics::formation_d2(&team[i], &team[rf]);
                }
                if let Some((sc, _)) = integrate {
                    let f = integrate_one(a, slot, i, sc, t);
                    if f.is_none()
                        && let (Some(at), Some((ns, nc))) = (&pre, next.as_mut())
                    {
                        let m = Some((&mut nc[k], in_team, &mut part.next_extremes));
                        snapshot_one(a, &sc.agents[i], i, (at.t, at.heading), &mut ns[k], m);
                    }
                    part.failure = first_failure(part.failure.take(), f);
                }
            }
        });
        let failure = match integrate {
            Some((_, ids)) => self.after_failure(agents, ids, result.failure),
            None => None,
        };
        self.keep_presample(pre, failure.is_some(), result.next_extremes);
        failure
    }

    /// The formation term of agent `i` at the last split sample.
    pub(super) fn form_d2(&self, i: usize) -> f64 {
        self.form_d2[i]
    }

    /// Integrates every agent over one step from time t; on a divergence,
    /// the states the sequential loop leaves (see the module documentation)
    /// and the failure of the lowest-index failing agent.
    pub(super) fn integrate(
        &mut self,
        agents: &mut [AgentRt],
        sc: &Scenario,
        ids: &[String],
        pre: Option<(PresampleAt, &[bool])>,
        t: f64,
    ) -> Option<Failure> {
        if pre.is_some() {
            self.presample_buffers();
        }
        let agents_d = Disjoint::new(agents);
        let slots = Disjoint::new(&mut self.slots);
        let (next_d, next_cur_d) = (
            Disjoint::new(&mut self.next),
            Disjoint::new(&mut self.next_cur),
        );
        let shape = (self.n, self.chunk, 0);
        let result = phase(&mut self.crew, &self.partials, shape, &|task, part| {
            let Task::Agents(r) = task else { return };
            // SAFETY: `r` is a chunk this member claimed, used once per slice.
            let (a, sl) = unsafe { (agents_d.get(r.clone()), slots.get(r.clone())) };
            // SAFETY: as above.
            let mut next =
                pre.map(|_| unsafe { (next_d.get(r.clone()), next_cur_d.get(r.clone())) });
            for (k, (a, slot)) in a.iter_mut().zip(sl).enumerate() {
                let i = r.start + k;
                let f = integrate_one(a, slot, i, sc, t);
                if f.is_none()
                    && let (Some((at, in_team)), Some((ns, nc))) = (&pre, next.as_mut())
                {
                    let m = Some((&mut nc[k], *in_team, &mut part.next_extremes));
                    snapshot_one(a, &sc.agents[i], i, (at.t, at.heading), &mut ns[k], m);
                }
                part.failure = first_failure(part.failure.take(), f);
            }
        });
        let failure = self.after_failure(agents, ids, result.failure);
        self.keep_presample(
            pre.map(|(at, _)| at),
            failure.is_some(),
            result.next_extremes,
        );
        failure
    }

    /// Puts every agent back to its state before the step just integrated
    /// (a step that must not have happened: a watched formula failed at
    /// its control instant).
    pub(super) fn undo_step(&mut self, agents: &mut [AgentRt]) {
        self.next_step = None;
        for (a, slot) in agents.iter_mut().zip(&self.slots) {
            a.state = slot.prev;
            a.h_adapt = slot.prev_h;
            a.trig = None;
        }
    }

    /// After a parallel integration whose lowest failing agent is `first`:
    /// the agents after it are put back to their states before the step
    /// (not integrated, as in the sequential loop; their cached
    /// trigonometry is dropped, it is recomputed from the state), and the
    /// failure is named.
    fn after_failure(
        &self,
        agents: &mut [AgentRt],
        ids: &[String],
        first: Option<(usize, Failure)>,
    ) -> Option<Failure> {
        let (k, failure) = first?;
        for (a, slot) in agents.iter_mut().zip(&self.slots).skip(k + 1) {
            a.state = slot.prev;
            a.h_adapt = slot.prev_h;
            a.trig = None;
        }
        Some(Failure {
            agent: ids[k].clone(),
            ..failure
        })
    }
}

/// Agent `a`'s (index `i`, `spec`) part of a snapshot at time t (the
/// formation heading's sin and cos `heading`), in the snapshot phase and
/// taken ahead alike: its sample into `s`; with `metrics`, its κ − ρ into
/// the given slot and, if the metrics' team (`in_team`) has it, into the
/// extremes.
#[inline(always)]
fn snapshot_one(
    a: &mut AgentRt,
    spec: &AgentSpec,
    i: usize,
    (t, heading): (f64, (f64, f64)),
    s: &mut ChannelSample,
    metrics: Option<(&mut [f64; 4], &[bool], &mut Extremes)>,
) {
    *s = sample_one(a, spec, t, heading);
    if let Some((cur, in_team, x)) = metrics {
        *cur = crate::metrics::kappa_minus_rho(s);
        if in_team[i] {
            x.add(cur);
        }
    }
}

/// Prefetches what the control update reads of agent `k` of a chunk `a`
/// that starts at agent `start`, if the chunk has it ([`prefetch_control`]).
#[inline(always)]
fn prefetch_update(k: usize, start: usize, a: &[AgentRt], inputs: &TeamInputs<'_>) {
    if let Some(x) = a.get(k) {
        let i = start + k;
        prefetch_control(x, &inputs.specs[i], i, inputs.team, inputs.graph);
    }
}

/// In a phase that updates and integrates each agent (`fused`): prefetches
/// agent `k` of a chunk (`a`, `specs`), which the phase touches once per
/// step (so its lines have left this core's caches since the last step),
/// and, where the phase also takes the snapshot ahead (`next`: its samples
/// and κ − ρ), what that snapshot reads and writes ([`prefetch_sample`]).
#[inline(always)]
fn prefetch_fused(
    k: usize,
    a: &[AgentRt],
    specs: &[crate::scenario::AgentSpec],
    next: Option<&mut (&mut [ChannelSample], &mut [[f64; 4]])>,
    fused: bool,
) {
    match next {
        Some((s, c)) => prefetch_sample(k, a, specs, s, Some(c)),
        None if fused => {
            if let Some(x) = a.get(k) {
                crate::prefetch::prefetch(x);
            }
        }
        None => {}
    }
}

/// Prefetches, with the intent to write, the per-agent slots that the
/// control phase updates for agent `k` of a chunk: its demand extremes
/// (read and written at each control instant) and, where the phase also
/// integrates (`fused`), the slot its state before the step is saved in.
/// Each is touched once a step in a stream of its own, far apart in time,
/// which the hardware prefetchers do not follow: with 10 000 agents on two
/// threads, 3.6 % of the samples of `perf` sat on the demand's loads and
/// 0.7 % on the saved state's stores, none after (`docs/performance.md`).
#[inline(always)]
fn prefetch_slots(
    k: usize,
    sl: &mut [Slot],
    dm: &mut [crate::metrics::DemandMetrics],
    fused: bool,
) {
    if let Some(d) = dm.get_mut(k) {
        prefetch_write(d);
    }
    if fused && let Some(x) = sl.get_mut(k) {
        prefetch_write(x);
    }
}

/// Prefetches what the snapshot reads and writes of agent `k` of a chunk
/// (`a`, `specs`; its sample `s` and its κ − ρ `cur`), if the chunk has it:
/// the lines it writes are taken with the intent to write, as the other
/// members have read them since the last snapshot.
#[inline(always)]
fn prefetch_sample(
    k: usize,
    a: &[AgentRt],
    specs: &[crate::scenario::AgentSpec],
    s: &mut [ChannelSample],
    cur: Option<&mut [[f64; 4]]>,
) {
    if let Some(x) = a.get(k) {
        prefetch_snapshot(x, &specs[k]);
        prefetch_write(&mut s[k]);
        if let Some(c) = cur {
            prefetch_write(&mut c[k]);
        }
    }
}

/// Integrates agent `a` (index `i`) from time t, saving its state before
/// the step in its slot; its failure, if any.
#[inline(always)]
fn integrate_one(
    a: &mut AgentRt,
    slot: &mut Slot,
    i: usize,
    sc: &Scenario,
    t: f64,
) -> Option<(usize, Failure)> {
    slot.prev = a.state;
    slot.prev_h = a.h_adapt;
    integrate_agent(a, &sc.agents[i].disturbances, &sc.sim, t).map(|f| (i, f))
}
