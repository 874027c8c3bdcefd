//! The parallel path of the stepping loop: the per-agent work of a step —
//! the snapshot of each agent, its controller update and rotor model, its
//! integration — in chunks of agents on a rayon pool, with the same numbers
//! as the sequential loop bit for bit.
//!
//! Why the results cannot depend on the number of threads:
//!
//! * every controller reads the same snapshot (`team`, filled before any
//!   controller runs) and writes only its own agent;
//! * each agent's arithmetic is the sequential loop's own code
//!   (`sample_agent`, `control_agent`, `integrate_agent`), run once per agent
//!   whatever the chunk it falls in;
//! * the demand metrics go to one slot per agent ([`Parallel::demands`]),
//!   folded into the metrics in agent order by the calling thread; the team
//!   metrics (`MetricsAccumulator::sample`) stay on the calling thread;
//! * a divergence: the sequential loop stops at the first failing agent,
//!   leaving it at its state at t and later agents not integrated. Here every
//!   agent is integrated (each failing one put back to its state at t by
//!   `integrate_agent`), the lowest failing index k is found by a min-reduction
//!   (associative and commutative, so the order chunks finish in does not
//!   matter), and the agents after k are put back from the state saved before
//!   the step: the same states, the same failure, the same trace row.
//!
//! Nothing is allocated per step: the slots are sized when the path is set
//! up, rayon's fork-join keeps its jobs on the stack.

use super::{AgentRt, Demand, Failure, integrate_agent, sample_agent};
use crate::control::{ChannelSample, TeamView};
use crate::formation::FormationLaw;
use crate::graph::Digraph;
use crate::model::AgentState;
use crate::scenario::Scenario;
use rayon::prelude::*;
use std::sync::Arc;

/// Below this many agents a step is too little work to share: the
/// sequential loop runs whatever the thread count (measured, see
/// `docs/performance.md`, "Multi-core stepping").
pub const PARALLEL_MIN_AGENTS: usize = 64;

/// Fewest agents in a chunk (a chunk is one unit of work for a thread).
const MIN_CHUNK: usize = 16;

/// Chunks per thread: more than one, so that a thread slowed down by other
/// work on its core leaves its chunks to the others (work stealing).
const CHUNKS_PER_THREAD: usize = 4;

/// Per-agent scratch of the parallel path.
#[derive(Clone, Copy, Debug, Default)]
struct Slot {
    /// The demand of the last control instant.
    demand: Demand,
    /// State before the step being integrated.
    prev: AgentState,
    /// Dormand–Prince step size before the step.
    prev_h: f64,
}

/// The pool and the per-agent slots of the parallel path.
pub(super) struct Parallel {
    pool: Arc<rayon::ThreadPool>,
    chunk: usize,
    slots: Vec<Slot>,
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

impl Parallel {
    /// The parallel path for `n` agents on `pool`.
    pub(super) fn new(pool: Arc<rayon::ThreadPool>, n: usize) -> Self {
        let threads = pool.current_num_threads().max(1);
        let chunk = n.div_ceil(threads * CHUNKS_PER_THREAD).max(MIN_CHUNK);
        Parallel {
            pool,
            chunk,
            slots: vec![Slot::default(); n],
        }
    }

    /// Threads of the pool.
    pub(super) fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The pool.
    pub(super) fn pool(&self) -> &Arc<rayon::ThreadPool> {
        &self.pool
    }

    /// Fills `team` with every agent's channels and formation offsets at
    /// time t (`heading`: the formation frame's, from the leader).
    pub(super) fn snapshot(
        &mut self,
        agents: &mut [AgentRt],
        team: &mut [ChannelSample],
        sc: &Scenario,
        heading: f64,
        t: f64,
    ) {
        let chunk = self.chunk;
        self.pool.install(|| {
            agents
                .par_chunks_mut(chunk)
                .zip(team.par_chunks_mut(chunk))
                .zip(sc.agents.par_chunks(chunk))
                .for_each(|((agents, team), specs)| {
                    for ((a, s), spec) in agents.iter_mut().zip(team).zip(specs) {
                        *s = sample_agent(a);
                        if !a.zero_offsets {
                            s.rho = spec.offsets.eval(t, heading);
                        }
                    }
                });
        });
    }

    /// Every agent's control update and rotor model at time t from the
    /// snapshot `team`; the demands go to the slots.
    pub(super) fn control(
        &mut self,
        agents: &mut [AgentRt],
        team: &[ChannelSample],
        graph: Option<&Digraph>,
        leader: Option<usize>,
        law: FormationLaw,
        t: f64,
    ) {
        let chunk = self.chunk;
        let slots = &mut self.slots;
        self.pool.install(|| {
            agents
                .par_chunks_mut(chunk)
                .zip(slots.par_chunks_mut(chunk))
                .enumerate()
                .for_each(|(c, (agents, slots))| {
                    for (k, (a, slot)) in agents.iter_mut().zip(slots).enumerate() {
                        let view = TeamView::new(c * chunk + k, team, graph, leader, law);
                        slot.demand = super::control_agent(a, &view, t);
                    }
                });
        });
    }

    /// The demands of the last control instant, in agent order.
    pub(super) fn demands(&self) -> impl Iterator<Item = &Demand> {
        self.slots.iter().map(|s| &s.demand)
    }

    /// Integrates every agent over one step from time t; on a divergence,
    /// the states the sequential loop leaves (see the module documentation)
    /// and the failure of the lowest-index failing agent.
    pub(super) fn integrate(
        &mut self,
        agents: &mut [AgentRt],
        sc: &Scenario,
        ids: &[String],
        t: f64,
    ) -> Option<Failure> {
        let chunk = self.chunk;
        let slots = &mut self.slots;
        let first = self.pool.install(|| {
            agents
                .par_chunks_mut(chunk)
                .zip(slots.par_chunks_mut(chunk))
                .enumerate()
                .map(|(c, (agents, slots))| {
                    let mut first = None;
                    for (k, (a, slot)) in agents.iter_mut().zip(slots).enumerate() {
                        let i = c * chunk + k;
                        slot.prev = a.state;
                        slot.prev_h = a.h_adapt;
                        let ds = &sc.agents[i].disturbances;
                        if let Some(f) = integrate_agent(a, ds, &sc.sim, t)
                            && first.is_none()
                        {
                            first = Some((i, f));
                        }
                    }
                    first
                })
                .reduce(|| None, first_failure)
        });
        let (k, failure) = first?;
        let failure = Failure {
            agent: ids[k].clone(),
            ..failure
        };
        for (a, slot) in agents.iter_mut().zip(&self.slots).skip(k + 1) {
            // Not integrated, as in the sequential loop (the cached
            // trigonometry is dropped: it is recomputed from the state).
            a.state = slot.prev;
            a.h_adapt = slot.prev_h;
            a.trig = None;
        }
        Some(failure)
    }
}
