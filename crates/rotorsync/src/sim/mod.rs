//! The stepping loop: N agents, each with the full model of Eq. (1), their
//! controllers sampled every control period with the input held, the
//! communication graph (possibly switching), formation offsets, online
//! metrics, a streamed trace and divergence detection.
//!
//! A [`Simulation`] owns its scenario (`Arc`) and can be stepped
//! ([`Simulation::step`]), advanced to a time ([`Simulation::advance_to`]) or
//! run to the end ([`Simulation::run`]); metrics and states are available at
//! any point. Trace rows go to a [`TraceSink`] as they are produced.
//!
//! Per step nothing is allocated: the team snapshot, the trace row and the
//! metric accumulators are sized to the team at construction.
//!
//! From [`PARALLEL_MIN_AGENTS`] agents on, [`Simulation::set_threads`]
//! steps the agents of each step in parallel on a [`crew::Crew`] of the
//! simulation's own, bit-identical to one thread (see `par.rs`); the
//! default is one thread.

pub mod crew;
mod par;
pub mod summary;
pub mod trace;
mod watch;

pub use par::PARALLEL_MIN_AGENTS;

pub use summary::RunSummary;
pub use trace::{
    AGENT_COLUMNS, NoTrace, SelectionError, Trace, TraceError, TraceRow, TraceSelection, TraceSink,
    trace_time,
};

use crate::control::{
    AgentController, BuildContext, ChannelSample, Command, ControlError, Controller, OwnView,
    TeamView,
};
use crate::formation::{FormationFrame, HeadingTracker};
use crate::graph::Digraph;
use crate::integrate::{IntegratorKind, dopri5_integrate, rk4_step, rk4_step_from_k1};
use crate::metrics::Extremes;
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::model::drag::Aero;
use crate::model::rotor::{mix, net_speed, speeds_from_squares, unmix};
use crate::model::sensors::{Measured, Sensors};
use crate::model::wind::Disturbance;
use crate::model::wind::wind_at;
use crate::model::{
    AgentState, EulerTrig, PlantConstants, STATE_NAMES, Wrench, inertial_velocity_trig,
    rigid_body_derivatives, rigid_body_derivatives_trig,
};
use crate::scenario::{AgentSpec, Bounds, Role, Scenario, SimSettings};
use crate::signal::Formula;
use serde::Serialize;
use std::sync::Arc;
use trace::AGENT_WIDTH;

/// Why a simulation cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// An agent's controller refused its parameters.
    #[error("agent `{agent}`: {source}")]
    Controller {
        /// Agent id.
        agent: String,
        /// What is wrong.
        #[source]
        source: ControlError,
    },
    /// The thread count was refused, or its threads could not be started.
    #[error("{threads} threads: {reason}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// Why not.
        reason: String,
    },
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    /// Time of the last good state [s].
    pub t: f64,
    /// Agent id.
    pub agent: String,
    /// State name (or `integrator`).
    pub state: String,
    /// Offending value.
    pub value: f64,
    /// What went wrong.
    pub reason: String,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "diverged at t = {:.6} s: agent `{}`, state {} = {:e}: {}",
            self.t, self.agent, self.state, self.value, self.reason
        )
    }
}

/// Result of a run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Steps completed.
    pub steps: usize,
    /// Time reached [s].
    pub t_end: f64,
    /// `None` if the run reached `t_final` (or has not diverged so far).
    pub failure: Option<Failure>,
    /// Metrics up to `t_end`.
    pub metrics: Metrics,
    /// The trace sink's error, if it failed (the run stopped there).
    pub trace_error: Option<TraceError>,
}

struct AgentRt {
    vehicle: crate::model::Vehicle,
    plant: PlantConstants,
    state: AgentState,
    applied: Wrench,
    omega_cmd: [f64; 4],
    ctrl: AgentController,
    role: Role,
    h_adapt: f64,
    /// Trigonometry of the current `state` (computed by the snapshot, reused
    /// by the first RK4 stage); `None` once the state has moved on.
    trig: Option<EulerTrig>,
    /// The formation offsets are identically zero (ρ = 0 without evaluating them).
    zero_offsets: bool,
    /// Drag and the air it flies in (`None`: neither, Eq. (1) as printed).
    aero: Option<Box<Aero>>,
    /// Its sensors (`None`: its controller and its broadcast read the true state).
    sensors: Option<Box<Sensors>>,
}

/// Where a simulation is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// Not started: the trace sink has not been told the layout.
    New,
    /// Stepping.
    Running,
    /// Reached `t_final`, diverged, or the trace sink failed.
    Done,
}

/// A simulation built from a validated scenario, streaming its trace to the
/// sink `S` ([`NoTrace`] by default).
pub struct Simulation<S: TraceSink = NoTrace> {
    sc: Arc<Scenario>,
    agents: Vec<AgentRt>,
    ids: Vec<String>,
    team: Vec<ChannelSample>,
    graph_idx: usize,
    heading: HeadingTracker,
    metrics: MetricsAccumulator,
    control_samples: usize,
    step: usize,
    phase: Phase,
    failure: Option<Failure>,
    trace_error: Option<TraceError>,
    sink: S,
    recording: bool,
    /// One trace row of every agent, reused.
    row: Vec<[f64; AGENT_WIDTH]>,
    /// The parallel path (`None`: one thread, the sequential loop).
    par: Option<par::Parallel>,
    /// The failure of a parallel integration done with the control update.
    fused_failure: Option<Failure>,
    /// With sensors, the true channels of every agent at the last snapshot
    /// (which holds what each agent measured): what the metrics read.
    /// Empty without sensors (the metrics read the snapshot).
    truth: Vec<ChannelSample>,
    /// Formulas of t watched for non-finite values.
    watch: watch::FormulaWatch,
    /// A watched formula that was not finite at the last control instant.
    formula_failure: Option<Failure>,
    /// The network between agents (`None`: the exact snapshot).
    network: Option<crate::network::Network>,
}

/// Whether a state passes every check of `Simulation::check` (the usual
/// outcome, tested in one pass without branches; the detailed checks then
/// only run on a failure).
#[inline]
fn within_bounds(s: &AgentState, b: &crate::scenario::Bounds) -> bool {
    let mut ok = s[4].abs() <= b.max_tilt;
    for x in &s[..12] {
        ok &= x.is_finite();
    }
    for k in 0..3 {
        ok &= (s[k].abs() <= b.max_position)
            & (s[6 + k].abs() <= b.max_speed)
            & (s[9 + k].abs() <= b.max_rate);
    }
    ok
}

#[inline]
fn channel_sample(s: &AgentState, trig: &EulerTrig) -> ChannelSample {
    let v = inertial_velocity_trig(s, trig);
    ChannelSample {
        q: [s[0], s[1], -s[2], s[5]],
        qd: [v[0], v[1], -v[2], s[11]],
        rho: [0.0; 4],
    }
}

/// What agent `i`'s controller asked for at a control instant, for the
/// demand metrics: the wrench, the squared rotor speeds it needs and whether
/// they are within the rotor limits.
#[derive(Clone, Copy, Debug, Default)]
struct Demand {
    demand: Wrench,
    omega_sq: [f64; 4],
    feasible: bool,
}

/// The channels of what an agent measured of itself.
#[inline]
fn measured_sample(m: &Measured) -> ChannelSample {
    let (s, v) = (&m.state, m.velocity);
    ChannelSample {
        q: [s[0], s[1], -s[2], s[5]],
        qd: [v[0], v[1], -v[2], s[11]],
        rho: [0.0; 4],
    }
}

/// Channel sample of agent `a` (its trigonometry cached for the first RK4
/// stage): what its controller reads of itself and what it broadcasts, the
/// true state or, with sensors, what it measured; formation offsets are
/// filled in by the caller.
#[inline(always)]
fn sample_agent(a: &mut AgentRt) -> ChannelSample {
    let trig = *a.trig.get_or_insert_with(|| EulerTrig::of(&a.state));
    match a.sensors.as_deref_mut() {
        None => channel_sample(&a.state, &trig),
        Some(s) => measured_sample(s.read(&a.state, &trig)),
    }
}

/// What an agent's controller sees of itself at time t: its true `state`,
/// or with `sensors` what it measured at the last snapshot; `psi_sin_cos`
/// gives (sin ψ, cos ψ) of the true ψ.
#[inline(always)]
fn own_view<'a>(
    state: &'a AgentState,
    sensors: Option<&'a Sensors>,
    t: f64,
    psi_sin_cos: impl FnOnce() -> (f64, f64),
) -> OwnView<'a> {
    match sensors {
        None => OwnView {
            t,
            state,
            att: [state[3], state[4], state[5]],
            psi_sin_cos: psi_sin_cos(),
        },
        Some(s) => {
            let m = s.measured();
            OwnView {
                t,
                state: &m.state,
                att: [m.state[3], m.state[4], m.state[5]],
                psi_sin_cos: m.psi_sin_cos,
            }
        }
    }
}

/// Agent `a`'s (`spec`'s) sample for the snapshot at time t: its channels
/// ([`sample_agent`]) and its formation offsets (the formation frame's
/// heading given as its `(sin, cos)`).
#[inline(always)]
fn sample_one(a: &mut AgentRt, spec: &AgentSpec, t: f64, heading: (f64, f64)) -> ChannelSample {
    let mut s = sample_agent(a);
    if !a.zero_offsets {
        s.rho = spec.offsets.eval_rotated(t, heading);
    }
    s
}

/// When the parallel path takes, in the integration of step `step`, the
/// snapshot of the next step (`par::PresampleAt`): when the next step is a
/// control instant of the run and the formation frame's heading does not
/// depend on the leader's state (inertial, or no leader: heading 0). The
/// caller checks that the metrics split (no sensors, no network).
fn presample_at(sc: &Scenario, step: usize) -> Option<par::PresampleAt> {
    let s = &sc.sim;
    let next = step + 1;
    let fixed = sc.formation_frame == FormationFrame::Inertial || sc.leader.is_none();
    (fixed && next < s.steps && next.is_multiple_of(s.control_every)).then(|| par::PresampleAt {
        step: next,
        t: next as f64 * s.dt,
        heading: 0.0_f64.sin_cos(),
    })
}

/// Agents ahead of the one being sampled that the snapshot loops prefetch
/// ([`prefetch_snapshot`]).
const SNAPSHOT_AHEAD: usize = 4;

/// Agents ahead of the one being updated whose scattered inputs the control
/// loops prefetch ([`prefetch_control`]).
const CONTROL_AHEAD: usize = 2;

/// Prefetches what the snapshot reads of agent `a` (`spec`): its state and
/// its formation offsets (a hint, no effect on the numbers; see
/// `crate::prefetch`). The agents are in one array and their
/// specifications in another, but a large team's are far more than the
/// caches hold, and the loop's reads (a few lines of each agent, a few
/// hundred bytes apart) are too sparse for the hardware's prefetchers.
#[inline(always)]
fn prefetch_snapshot(a: &AgentRt, spec: &AgentSpec) {
    crate::prefetch::prefetch(a);
    crate::prefetch::prefetch(&spec.offsets);
}

/// Prefetches what the next control update and integration of agent `i`
/// (`a`, `spec`) read from far away in a large team: its controller's
/// state, its list of disturbances and, where it reads the snapshot `team`
/// through `graph`, its in-neighbours' samples (a hint, no effect on the
/// numbers; see `crate::prefetch`). Not its own state: the snapshot has
/// just read it, and asking for it again measured slower.
#[inline(always)]
fn prefetch_control(
    a: &AgentRt,
    spec: &AgentSpec,
    i: usize,
    team: &[ChannelSample],
    graph: Option<&Digraph>,
) {
    a.ctrl.prefetch_state();
    crate::prefetch::prefetch(&spec.disturbances);
    if let Some(g) = graph {
        for &(j, _) in g.in_slice(i) {
            crate::prefetch::prefetch(&team[j]);
        }
    }
}

/// One control update of agent `a` at time t through its view of the
/// snapshot, and the rotor model: sets the applied wrench and the rotor
/// commands; returns the demand for the metrics.
#[inline(always)]
fn control_agent(a: &mut AgentRt, view: &TeamView<'_>, t: f64) -> Demand {
    // (sin ψ, cos ψ) from the snapshot just taken.
    let (trig, psi) = (a.trig, a.state[5]);
    let own = own_view(&a.state, a.sensors.as_deref(), t, || {
        trig.map_or_else(|| crate::math::sin_cos(psi), |tr| tr.psi_sin_cos())
    });
    let (demand, rotor_cmd) = match a.ctrl.update(view, &own) {
        Command::Wrench(w) => (w, None),
        Command::RotorSpeeds(o) => {
            let sq = [o[0] * o[0], o[1] * o[1], o[2] * o[2], o[3] * o[3]];
            (mix(&a.vehicle, &sq), Some(o))
        }
    };
    let v = &a.vehicle;
    let sq = match rotor_cmd {
        Some(o) => [o[0] * o[0], o[1] * o[1], o[2] * o[2], o[3] * o[3]],
        None => unmix(v, &demand),
    };
    let lo = v.omega_min.unwrap_or(0.0);
    let hi = v.omega_max.unwrap_or(f64::INFINITY);
    let feasible = sq.iter().all(|&s| s >= lo * lo && s <= hi * hi);
    a.omega_cmd = speeds_from_squares(&sq, lo, hi);
    a.applied = if v.uses_rotor_model() || rotor_cmd.is_some() {
        let o = a.omega_cmd;
        mix(v, &[o[0] * o[0], o[1] * o[1], o[2] * o[2], o[3] * o[3]])
    } else {
        demand
    };
    if v.motor_tau.is_none() {
        a.state[12..16].copy_from_slice(&a.omega_cmd);
    }
    Demand {
        demand,
        omega_sq: sq,
        feasible,
    }
}

/// The failure of state `s` at time t, if it fails a check (the first in
/// the order: not finite, position, speed, rate, tilt); the caller names the
/// agent.
fn check_state(s: &AgentState, b: &Bounds, t: f64) -> Option<Failure> {
    let fail = |k: usize, reason: String| {
        Some(Failure {
            t,
            agent: String::new(),
            state: STATE_NAMES[k].to_string(),
            value: s[k],
            reason,
        })
    };
    if within_bounds(s, b) {
        return None;
    }
    if let Some(k) = s[..12].iter().position(|x| !x.is_finite()) {
        return fail(k, "not finite (NaN or Inf)".into());
    }
    for k in 0..3 {
        if s[k].abs() > b.max_position {
            return fail(k, format!("position beyond ±{} m", b.max_position));
        }
        if s[6 + k].abs() > b.max_speed {
            return fail(6 + k, format!("speed beyond ±{} m/s", b.max_speed));
        }
        if s[9 + k].abs() > b.max_rate {
            return fail(9 + k, format!("angular rate beyond ±{} rad/s", b.max_rate));
        }
    }
    if s[4].abs() > b.max_tilt {
        return fail(
            4,
            format!(
                "|theta| beyond {:.1}°: Euler kinematics near gimbal lock (tan θ, 1/cos θ)",
                b.max_tilt.to_degrees()
            ),
        );
    }
    None
}

/// Integrates agent `a` (disturbances `ds`) over one step from time t. On a
/// divergence its state is put back to the one at t and the failure (at
/// time t, `agent` left empty for the caller) is returned.
#[inline(always)]
fn integrate_agent(
    a: &mut AgentRt,
    ds: &[Disturbance],
    sim: &SimSettings,
    t: f64,
) -> Option<Failure> {
    let dt = sim.dt;
    let kind = sim.integrator;
    if kind == IntegratorKind::Rk4 && a.vehicle.motor_tau.is_none() {
        // Fast path, same numbers as the general closure below: the
        // rotor states have zero derivative (held at the command), so
        // only the 12 rigid-body states are integrated, and the first
        // stage reuses the snapshot's trigonometry.
        let trig = a.trig.take().unwrap_or_else(|| EulerTrig::of(&a.state));
        let (plant, applied) = (&a.plant, &a.applied);
        let omega_r = net_speed(&a.omega_cmd);
        let mut body = [0.0; 12];
        body.copy_from_slice(&a.state[..12]);
        let next = match a.aero.as_deref_mut() {
            None => {
                let k1 = rigid_body_derivatives_trig(
                    plant,
                    &body,
                    &trig,
                    applied,
                    &wind_at(ds, t),
                    omega_r,
                );
                let mut f = |tt: f64, y: &[f64; 12]| -> [f64; 12] {
                    rigid_body_derivatives(plant, y, applied, &wind_at(ds, tt), omega_r)
                };
                rk4_step_from_k1(&mut f, t, &body, dt, &k1)
            }
            Some(aero) => {
                // The air held over the step; the drag at every stage.
                let air = aero
                    .air
                    .velocity_for_step(inertial_velocity_trig(&body, &trig), -body[2]);
                let drag = &aero.drag;
                let wind = drag.add_to(wind_at(ds, t), &trig, &body, &air);
                let k1 = rigid_body_derivatives_trig(plant, &body, &trig, applied, &wind, omega_r);
                let mut f = |tt: f64, y: &[f64; 12]| -> [f64; 12] {
                    let tr = EulerTrig::of(y);
                    let wind = drag.add_to(wind_at(ds, tt), &tr, y, &air);
                    rigid_body_derivatives_trig(plant, y, &tr, applied, &wind, omega_r)
                };
                rk4_step_from_k1(&mut f, t, &body, dt, &k1)
            }
        };
        a.state[..12].copy_from_slice(&next);
        if !within_bounds(&a.state, &sim.bounds)
            && let Some(fail) = check_state(&a.state, &sim.bounds, t + dt)
        {
            a.state[..12].copy_from_slice(&body);
            return Some(Failure { t, ..fail });
        }
        for x in &mut a.state[12..16] {
            *x += 0.0; // as RK4 of a zero derivative does to −0.0
        }
        if let Some(s) = a.sensors.as_deref_mut() {
            s.tick(&a.state, &mut a.trig);
        }
        return None;
    }
    let prev = a.state;
    let plant = a.plant;
    let applied = a.applied;
    let cmd = a.omega_cmd;
    let vehicle = &a.vehicle;
    let lag = vehicle.motor_tau;
    a.trig = None;
    // The air held over the step, with the drag coefficients.
    let air = a.aero.as_deref_mut().map(|ae| {
        let tr = EulerTrig::of(&prev);
        let v = inertial_velocity_trig(&prev, &tr);
        (ae.drag, ae.air.velocity_for_step(v, -prev[2]))
    });
    let mut f = |tt: f64, y: &AgentState| -> AgentState {
        let wind = wind_at(ds, tt);
        let mut body = [0.0; 12];
        body.copy_from_slice(&y[..12]);
        let (w, omega) = match lag {
            Some(_) => {
                let o = [y[12], y[13], y[14], y[15]];
                (
                    mix(
                        vehicle,
                        &[o[0] * o[0], o[1] * o[1], o[2] * o[2], o[3] * o[3]],
                    ),
                    o,
                )
            }
            None => (applied, cmd),
        };
        let d = match &air {
            None => rigid_body_derivatives(&plant, &body, &w, &wind, net_speed(&omega)),
            Some((drag, av)) => {
                let tr = EulerTrig::of(&body);
                let wind = drag.add_to(wind, &tr, &body, av);
                rigid_body_derivatives_trig(&plant, &body, &tr, &w, &wind, net_speed(&omega))
            }
        };
        let mut out = [0.0; 16];
        out[..12].copy_from_slice(&d);
        if let Some(tau) = lag {
            for k in 0..4 {
                out[12 + k] = (cmd[k] - y[12 + k]) / tau;
            }
        }
        out
    };
    match kind {
        IntegratorKind::Rk4 => a.state = rk4_step(&mut f, t, &a.state, dt),
        IntegratorKind::Dopri5 => {
            match dopri5_integrate(&mut f, t, t + dt, &a.state, &mut a.h_adapt, &sim.dopri) {
                Ok(s) => a.state = s,
                Err(e) => {
                    return Some(Failure {
                        t,
                        agent: String::new(),
                        state: "integrator".into(),
                        value: e.h,
                        reason: e.to_string(),
                    });
                }
            }
        }
    }
    if let Some(fail) = check_state(&a.state, &sim.bounds, t + dt) {
        a.state = prev;
        return Some(Failure { t, ..fail });
    }
    if let Some(s) = a.sensors.as_deref_mut() {
        s.tick(&a.state, &mut a.trig);
    }
    None
}

impl Simulation<NoTrace> {
    /// Builds the runtime without a trace.
    ///
    /// # Errors
    /// [`SimError`] if a controller refuses its parameters.
    pub fn new(sc: impl Into<Arc<Scenario>>) -> Result<Self, SimError> {
        Simulation::with_sink(sc, NoTrace)
    }
}

impl<S: TraceSink> Simulation<S> {
    /// Builds the runtime with a trace sink that receives one row every
    /// `record_every` steps and the last row.
    ///
    /// # Errors
    /// [`SimError`] if a controller refuses its parameters.
    pub fn with_sink(sc: impl Into<Arc<Scenario>>, sink: S) -> Result<Self, SimError> {
        let sc: Arc<Scenario> = sc.into();
        let dtc = sc.sim.dt * sc.sim.control_every as f64;
        let mut agents = Vec::with_capacity(sc.agents.len());
        for a in &sc.agents {
            let mut state = [0.0; 16];
            state[..12].copy_from_slice(&a.initial);
            let ctrl = a
                .controller
                .build(&BuildContext {
                    dt: dtc,
                    vehicle: &a.vehicle,
                })
                .map_err(|source| SimError::Controller {
                    agent: a.id.clone(),
                    source,
                })?;
            agents.push(AgentRt {
                plant: PlantConstants::new(&a.vehicle),
                vehicle: a.vehicle.clone(),
                state,
                applied: Wrench::default(),
                omega_cmd: [0.0; 4],
                ctrl,
                role: a.role,
                h_adapt: sc.sim.dt,
                trig: None,
                zero_offsets: a.offsets.is_zero(),
                aero: Aero::new(&a.vehicle, a.air.as_ref(), sc.sim.dt, sc.sim.seed, &a.id)
                    .map(Box::new),
                sensors: a
                    .sensors
                    .as_ref()
                    .map(|s| Box::new(Sensors::new(s, sc.sim.dt, sc.sim.seed, &a.id, &state))),
            });
        }
        let ids: Vec<String> = sc.agents.iter().map(|a| a.id.clone()).collect();
        let mut team_idx: Vec<usize> = Vec::new();
        if let Some(l) = sc.leader {
            team_idx.push(l);
        }
        team_idx.extend((0..agents.len()).filter(|&i| agents[i].role == Role::Follower));
        if team_idx.len() < 2 {
            team_idx = (0..agents.len()).collect();
        }
        let reference = sc
            .leader
            .or(if agents.iter().any(|a| a.role == Role::Follower) {
                team_idx.first().copied()
            } else {
                None
            });
        let n = agents.len();
        let recording = sink.enabled();
        let truth = if agents.iter().any(|a| a.sensors.is_some()) {
            vec![ChannelSample::default(); n]
        } else {
            Vec::new()
        };
        let network = crate::network::Network::new(&sc);
        let mut sim = Simulation {
            team: vec![ChannelSample::default(); n],
            graph_idx: 0,
            heading: HeadingTracker::new(sc.formation_frame),
            metrics: MetricsAccumulator::new(sc.metrics.clone(), team_idx, reference, n),
            control_samples: 0,
            step: 0,
            phase: Phase::New,
            failure: None,
            trace_error: None,
            sink,
            recording,
            row: if recording {
                vec![[0.0; AGENT_WIDTH]; n]
            } else {
                Vec::new()
            },
            agents,
            ids,
            sc,
            par: None,
            fused_failure: None,
            truth,
            watch: watch::FormulaWatch::default(),
            formula_failure: None,
            network,
        };
        sim.watch = watch::FormulaWatch::new(&sim.sc);
        sim.reset_controllers();
        Ok(sim)
    }

    fn reset_controllers(&mut self) {
        self.snapshot(0.0, false);
        for i in 0..self.agents.len() {
            self.reset_controller(i, 0.0);
        }
    }

    /// Resets agent `i`'s controller at time t from the last team snapshot.
    fn reset_controller(&mut self, i: usize, t: f64) {
        let graph = self.sc.graphs.get(self.graph_idx).map(|g| &g.1);
        let a = &mut self.agents[i];
        let view = TeamView::new(i, &self.team, graph, self.sc.leader, self.sc.formation_law);
        let psi = a.state[5];
        let own = own_view(&a.state, a.sensors.as_deref(), t, || {
            crate::math::sin_cos(psi)
        });
        a.ctrl.reset(&view, &own);
    }

    /// Replaces agent `i`'s controller (a controller from outside the
    /// scenario file, e.g. a user's own through the [`Controller`] seam) and
    /// resets it: its team view is the last control instant's snapshot.
    pub fn set_controller(&mut self, i: usize, ctrl: Box<dyn Controller>) {
        self.agents[i].ctrl = AgentController::Custom(ctrl);
        self.watch.forget_controller(i);
        self.reset_controller(i, self.time());
    }

    /// Replaces the leader's references from the next control instant on:
    /// `refs` are `[x, y, h, ψ]` (h up-positive), `None` keeping the current
    /// one. For a front end that drives a run and moves the leader between
    /// steps (the Python package's `Simulation.set_references`). A formula
    /// of t is watched as the file's are (a non-finite value stops the run
    /// as a divergence naming `set_references.<target>`).
    ///
    /// # Errors
    /// Without a leader, or when its controller is not `kind = "leader"`, or
    /// when a formula's derivative cannot be formed; nothing is changed then.
    pub fn set_leader_references(&mut self, refs: [Option<Formula>; 4]) -> Result<(), String> {
        const KEYS: [&str; 4] = [
            "set_references.x",
            "set_references.y",
            "set_references.altitude",
            "set_references.psi",
        ];
        let l = self
            .sc
            .leader
            .ok_or_else(|| "the scenario has no leader".to_string())?;
        let AgentController::Leader(leader) = &mut self.agents[l].ctrl else {
            return Err(format!(
                "the leader `{}` is not flown by a `kind = \"leader\"` controller",
                self.ids[l]
            ));
        };
        // All or nothing: every derivative formed before anything changes.
        let mut next = (**leader).clone();
        for (k, f) in refs.iter().enumerate() {
            if let Some(f) = f {
                next.set_reference(k, f.clone())
                    .map_err(|e| format!("{}: {e}", KEYS[k]))?;
            }
        }
        **leader = next;
        for (k, f) in refs.iter().enumerate() {
            if let Some(f) = f {
                self.watch.set_reference(l, k, KEYS[k], f);
            }
        }
        Ok(())
    }

    /// Steps the agents of each step on `n` threads: the calling thread and
    /// `n − 1` threads of the simulation's own [`crew::Crew`] (started here,
    /// stopped when the simulation is dropped; between steps they wait
    /// awake for [`crew::SPIN_TIME`], then sleep), or on the calling thread
    /// alone for `n = 1` (the default). Results are bit-identical whatever
    /// `n`. Teams of fewer than [`PARALLEL_MIN_AGENTS`] agents stay on the
    /// sequential loop (too little work per step to share);
    /// [`Simulation::threads`] tells which path runs. Simulations stepped
    /// side by side (a tuner's candidates) should keep one thread each: the
    /// crews do not share cores.
    ///
    /// # Errors
    /// [`SimError::Threads`] for `n = 0` or if the threads cannot be started.
    pub fn set_threads(&mut self, n: usize) -> Result<(), SimError> {
        let refuse = |reason: String| SimError::Threads { threads: n, reason };
        if n == 0 {
            return Err(refuse("at least one thread is needed".into()));
        }
        self.par = None;
        if n == 1 || self.agents.len() < PARALLEL_MIN_AGENTS {
            return Ok(());
        }
        let crew = crew::Crew::new(n).map_err(|e| refuse(e.to_string()))?;
        self.par = Some(par::Parallel::new(crew, self.agents.len()));
        Ok(())
    }

    /// Threads the agents are stepped on: 1 on the sequential loop.
    pub fn threads(&self) -> usize {
        self.par.as_ref().map_or(1, par::Parallel::threads)
    }

    /// The scenario.
    pub fn scenario(&self) -> &Arc<Scenario> {
        &self.sc
    }

    /// The trace sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// The trace sink, taken out of the simulation.
    pub fn into_sink(self) -> S {
        self.sink
    }

    /// Agent ids in order.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }

    /// Current state of agent `i`: the 12 rigid-body states of Eq. (1)
    /// `[x y z φ θ ψ u v w p q r]` and the 4 rotor speeds.
    pub fn state(&self, i: usize) -> &AgentState {
        &self.agents[i].state
    }

    /// Current states of all agents, in scenario order.
    pub fn states(&self) -> impl ExactSizeIterator<Item = &AgentState> {
        self.agents.iter().map(|a| &a.state)
    }

    /// The formation offsets ρ = `[x, y, h, ψ]` of every agent, in scenario
    /// order, at the current time and states: each agent's
    /// [`Offsets`](crate::formation::Offsets) at [`Simulation::time`], the
    /// x–y part rotated by the heading θ_L the leader's current state gives
    /// in the scenario's formation frame (the values the next team snapshot
    /// would take). Computed on each call (O(N), nothing allocated);
    /// reading them changes nothing in the run. For plots and analysis, e.g.
    /// a follower's slot `q_L − ρ_L + ρ_i`.
    pub fn formation_offsets(&self) -> impl ExactSizeIterator<Item = [f64; 4]> + '_ {
        let t = self.time();
        let heading = match self.sc.leader {
            Some(l) => {
                let s = &self.agents[l].state;
                let c = channel_sample(s, &EulerTrig::of(s));
                // A copy: the run's own tracker (and what it holds) is untouched.
                let mut tracker = self.heading;
                tracker.update(c.q[0], c.q[1], c.qd[0], c.qd[1], c.q[3])
            }
            None => 0.0,
        };
        self.sc
            .agents
            .iter()
            .zip(&self.agents)
            .map(move |(spec, a)| {
                if a.zero_offsets {
                    [0.0; 4]
                } else {
                    spec.offsets.eval(t, heading)
                }
            })
    }

    /// The wrench applied to agent `i` over the current control period.
    pub fn applied(&self, i: usize) -> &Wrench {
        &self.agents[i].applied
    }

    /// Number of agents.
    pub fn len(&self) -> usize {
        self.agents.len()
    }

    /// Whether the scenario has no agents (never, for a validated one).
    pub fn is_empty(&self) -> bool {
        self.agents.is_empty()
    }

    /// Steps completed.
    pub fn steps_done(&self) -> usize {
        self.step
    }

    /// Current time [s] (steps completed × dt).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.sc.sim.dt
    }

    /// Whether the run is over: `t_final` reached, diverged, or the trace
    /// sink failed.
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// The divergence that stopped the run, if any.
    pub fn failure(&self) -> Option<&Failure> {
        self.failure.as_ref()
    }

    /// The metrics so far.
    pub fn metrics(&self) -> Metrics {
        let mut m = self.metrics.finish(&self.ids, self.control_samples);
        m.network = self.network.as_ref().map(|n| n.metrics(&self.ids));
        m
    }

    /// The network between the agents (`None` without `[network]`).
    pub fn network(&self) -> Option<&crate::network::Network> {
        self.network.as_ref()
    }

    /// The outcome so far (final once [`Simulation::is_done`]).
    pub fn outcome(&self) -> Outcome {
        Outcome {
            steps: self.step,
            t_end: self.time(),
            failure: self.failure.clone(),
            metrics: self.metrics(),
            trace_error: self.trace_error.clone(),
        }
    }

    /// Fills the team snapshot at time t: channels and formation offsets;
    /// on the parallel path with `split`, also each agent's κ − ρ of the
    /// metrics, and the team's extremes (returned; `None` otherwise).
    fn snapshot(&mut self, t: f64, split: bool) -> Option<Extremes> {
        // The formation frame's heading, from the leader's sample (taken
        // again, the same, in the loops below).
        let heading = match self.sc.leader {
            Some(l) => {
                let s = sample_agent(&mut self.agents[l]);
                self.heading
                    .update(s.q[0], s.q[1], s.qd[0], s.qd[1], s.q[3])
            }
            None => 0.0,
        }
        .sin_cos();
        if let Some(par) = &mut self.par {
            if split
                && let Some(x) = par.take_presample(self.step, &mut self.team, &mut self.metrics)
            {
                return Some(x);
            }
            let metrics = split.then(|| self.metrics.cur_parts());
            let x = par.snapshot(
                &mut self.agents,
                &mut self.team,
                metrics,
                &self.sc,
                heading,
                t,
            );
            self.fill_truth();
            return split.then_some(x);
        }
        let specs = &self.sc.agents;
        for i in 0..self.agents.len() {
            if let Some(ahead) = self.agents.get(i + SNAPSHOT_AHEAD) {
                prefetch_snapshot(ahead, &specs[i + SNAPSHOT_AHEAD]);
                crate::prefetch::prefetch_write(&mut self.team[i + SNAPSHOT_AHEAD]);
            }
            self.team[i] = sample_one(&mut self.agents[i], &specs[i], t, heading);
        }
        self.fill_truth();
        None
    }

    /// With sensors, the true channels of every agent beside the snapshot
    /// just taken (same offsets), for the metrics: the consensus errors,
    /// the OPI and the separation are those of the true states.
    fn fill_truth(&mut self) {
        if self.truth.is_empty() {
            return;
        }
        for ((tr, a), m) in self.truth.iter_mut().zip(&self.agents).zip(&self.team) {
            let trig = a.trig.unwrap_or_else(|| EulerTrig::of(&a.state));
            *tr = ChannelSample {
                rho: m.rho,
                ..channel_sample(&a.state, &trig)
            };
        }
    }

    /// Control at a sampling instant: snapshot, controllers, rotor model,
    /// metrics.
    ///
    /// With `and_integrate` (a step without a trace row), the parallel path
    /// also integrates each agent right after its own update (a controller
    /// reads the snapshot, never another agent's state), leaves the
    /// integration's failure in `self.fused_failure` and returns true;
    /// false: not integrated.
    fn control(&mut self, t: f64, and_integrate: bool) -> bool {
        // With sensors the metrics read the true states (`truth`), not the
        // measured snapshot: they are then taken whole on the calling thread.
        // With a network the controllers run on the calling thread, and so
        // do the metrics.
        let split = self.par.is_some()
            && self.metrics.splits()
            && self.truth.is_empty()
            && self.network.is_none();
        let extremes = self.snapshot(t, split);
        let graphs = &self.sc.graphs;
        while self.graph_idx + 1 < graphs.len() && t >= graphs[self.graph_idx + 1].0 {
            self.graph_idx += 1;
        }
        let graph = graphs.get(self.graph_idx).map(|g| &g.1);
        let (law, leader) = (self.sc.formation_law, self.sc.leader);
        self.control_samples += 1;
        if let Some(net) = &mut self.network {
            let agents = &self.agents;
            net.exchange(self.step, &self.team, self.graph_idx, |i| {
                let s = &agents[i].state;
                [s[0], s[1], -s[2]]
            });
        }
        let net = self.network.as_ref();
        // With a network the controllers run on this thread (their views
        // read the network's holds); the integration stays parallel.
        let Some(par) = self.par.as_mut().filter(|_| net.is_none()) else {
            // (By index: the loop also reads agent i + CONTROL_AHEAD.)
            #[allow(clippy::needless_range_loop)]
            for i in 0..self.agents.len() {
                if let Some(a) = self.agents.get(i + CONTROL_AHEAD) {
                    let g = graph.filter(|_| net.is_none());
                    let spec = &self.sc.agents[i + CONTROL_AHEAD];
                    prefetch_control(a, spec, i + CONTROL_AHEAD, &self.team, g);
                }
                let mut view = TeamView::new(i, &self.team, graph, leader, law);
                if let Some(net) = net {
                    view = net.view(view);
                }
                let d = control_agent(&mut self.agents[i], &view, t);
                self.metrics.demand(i, &d.demand, &d.omega_sq, d.feasible);
            }
            let truth = if self.truth.is_empty() {
                &self.team
            } else {
                &self.truth
            };
            self.metrics.sample(t, truth);
            self.watch_formulas(t);
            return false;
        };
        let inputs = par::TeamInputs {
            team: &self.team,
            graph,
            leader,
            law,
            specs: &self.sc.agents,
        };
        let integrate = and_integrate.then_some((&*self.sc, &self.ids[..]));
        let pre = split.then(|| presample_at(&self.sc, self.step)).flatten();
        self.fused_failure = par.control(
            &mut self.agents,
            inputs,
            &mut self.metrics,
            split,
            integrate,
            pre,
            t,
        );
        match extremes {
            Some(x) => {
                let par = &*par;
                self.metrics
                    .finish_sample(t, x.spread(), Some(|f| par.form_d2(f)));
            }
            None => {
                let truth = if self.truth.is_empty() {
                    &self.team
                } else {
                    &self.truth
                };
                self.metrics.sample(t, truth);
            }
        }
        self.watch_formulas(t);
        and_integrate
    }

    /// The watched formulas at control instant t: the first non-finite one
    /// (if any) into `formula_failure`.
    fn watch_formulas(&mut self, t: f64) {
        if !self.watch.is_empty() {
            let agents = &self.agents;
            self.formula_failure = self
                .watch
                .check(&self.sc, t, &self.team, |i| agents[i].ctrl.targets())
                .map(|(i, f)| Failure {
                    agent: self.ids[i].clone(),
                    ..f
                });
        }
    }

    /// Hands one row at time t to the trace sink; stops the run if it fails.
    fn record(&mut self, t: f64, last: bool) {
        if !self.recording || self.trace_error.is_some() {
            return;
        }
        for (a, row) in self.agents.iter().zip(&mut self.row) {
            row[..12].copy_from_slice(&a.state[..12]);
            row[12] = a.applied.ft;
            row[13..16].copy_from_slice(&a.applied.tau);
            row[16..20].copy_from_slice(&a.state[12..16]);
            row[20] = -a.state[2];
            row[21..25].copy_from_slice(&a.ctrl.targets());
        }
        let row = TraceRow {
            t,
            agents: &self.row,
            last,
        };
        if let Err(e) = self.sink.row(&row) {
            self.trace_error = Some(e);
            self.phase = Phase::Done;
        }
    }

    /// Integrates all agents over one step from time t; on a divergence,
    /// the failing agent keeps its state at t and later agents are not moved
    /// (the parallel path reproduces this, see `par`).
    fn integrate(&mut self, t: f64) -> Option<Failure> {
        let (sc, ids) = (&*self.sc, &self.ids);
        if let Some(par) = &mut self.par {
            let pre = presample_at(sc, self.step)
                .filter(|_| {
                    self.metrics.splits() && self.truth.is_empty() && self.network.is_none()
                })
                .map(|at| (at, self.metrics.in_team()));
            return par.integrate(&mut self.agents, sc, ids, pre, t);
        }
        for (i, a) in self.agents.iter_mut().enumerate() {
            // The specifications are far apart (about 1 kB each): their
            // lists of disturbances a few agents ahead (a hint).
            if let Some(ahead) = sc.agents.get(i + SNAPSHOT_AHEAD) {
                crate::prefetch::prefetch(&ahead.disturbances);
            }
            if let Some(f) = integrate_agent(a, &sc.agents[i].disturbances, &sc.sim, t) {
                return Some(Failure {
                    agent: ids[i].clone(),
                    ..f
                });
            }
        }
        None
    }

    /// Tells the sink the layout before the first step.
    fn start(&mut self) {
        if self.phase != Phase::New {
            return;
        }
        self.phase = Phase::Running;
        if self.recording
            && let Err(e) = self.sink.begin(&self.ids)
        {
            self.trace_error = Some(e);
            self.phase = Phase::Done;
        }
    }

    /// Ends the run: the final sample and row, and the sink's finish.
    fn end(&mut self) {
        let t_end = self.time();
        if self.failure.is_none() && self.trace_error.is_none() {
            self.snapshot(t_end, false);
            let truth = if self.truth.is_empty() {
                &self.team
            } else {
                &self.truth
            };
            self.metrics.sample(t_end, truth);
            // The final state is always the last row, also when t_final is
            // not a multiple of record_every.
            self.record(t_end, true);
        }
        if self.recording
            && self.trace_error.is_none()
            && let Err(e) = self.sink.finish()
        {
            self.trace_error = Some(e);
        }
        self.phase = Phase::Done;
    }

    /// Advances one integration step (control and trace where due); returns
    /// whether the run goes on. At `t_final` the final sample and row are
    /// taken; after a divergence the last good state is the last row.
    pub fn step(&mut self) -> bool {
        self.start();
        if self.phase == Phase::Done {
            return false;
        }
        let s = &self.sc.sim;
        let (dt, steps, ce, re) = (s.dt, s.steps, s.control_every, s.record_every);
        if self.step < steps {
            let t = self.step as f64 * dt;
            // (The integer divisions of the two modulos cost more than a branch.)
            let recorded = self.recording && self.step.is_multiple_of(re);
            let mut integrated = false;
            if ce == 1 || self.step.is_multiple_of(ce) {
                integrated = self.control(t, !recorded);
            }
            if let Some(f) = self.formula_failure.take() {
                // A watched formula failed at t: the run stops before the
                // step (a fused integration is undone; the states, and so
                // the last trace row, are those at t).
                if integrated && let Some(par) = &mut self.par {
                    par.undo_step(&mut self.agents);
                }
                self.record(t, true);
                self.failure = Some(f);
                self.end();
                return false;
            }
            if recorded {
                self.record(t, false);
                if self.phase == Phase::Done {
                    // The sink failed: stop before this step.
                    return false;
                }
            }
            let failure = if integrated {
                self.fused_failure.take()
            } else {
                self.integrate(t)
            };
            if let Some(f) = failure {
                // Keep the last good state in the trace (once).
                if !recorded {
                    self.record(t, true);
                }
                self.failure = Some(f);
                self.end();
                return false;
            }
            self.step += 1;
        }
        if self.step >= steps {
            self.end();
            return false;
        }
        self.phase == Phase::Running
    }

    /// Steps until the time reaches `t` (or the run ends); returns whether
    /// the run goes on.
    pub fn advance_to(&mut self, t: f64) -> bool {
        let dt = self.sc.sim.dt;
        // Steps whose start lies before t (a tolerance for k·dt rounding).
        let target = ((t / dt) - 1e-9).ceil().max(0.0);
        while (self.step as f64) < target {
            if !self.step() {
                return false;
            }
        }
        !self.is_done()
    }

    /// Runs to `t_final` (or the first divergence).
    pub fn run(&mut self) -> Outcome {
        while self.step() {}
        self.outcome()
    }
}
