//! The stepping loop: N agents, each with the full model of Eq. (1), their
//! controllers sampled every control period with the input held, the
//! communication graph (possibly switching), formation offsets, online
//! metrics, an optional trace and divergence detection.
//!
//! Per step nothing is allocated: the team snapshot, metric accumulators and
//! the trace buffer are sized at construction.

pub mod trace;

pub use trace::{AGENT_COLUMNS, Trace};

use crate::control::{ChannelSample, Follower, Leader};
use crate::formation::HeadingTracker;
use crate::integrate::{IntegratorKind, dopri5_integrate, rk4_step, rk4_step_from_k1};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::model::rotor::{mix, net_speed, speeds_from_squares, unmix};
use crate::model::wind::wind_at;
use crate::model::{
    AgentState, EulerTrig, PlantConstants, STATE_NAMES, Wrench, euler_rates,
    inertial_velocity_trig, rigid_body_derivatives, rigid_body_derivatives_trig,
};
use crate::scenario::{ControllerSpec, Role, Scenario};
use serde::Serialize;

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
    /// `None` if the run reached `t_final`.
    pub failure: Option<Failure>,
    /// Metrics up to `t_end`.
    pub metrics: Metrics,
}

enum Ctrl {
    None,
    OpenLoop {
        rows: Vec<[f64; 5]>,
        rotor: bool,
        next: usize,
    },
    Leader(Box<Leader>),
    Follower(Box<Follower>),
}

struct AgentRt {
    vehicle: crate::model::Vehicle,
    plant: PlantConstants,
    state: AgentState,
    applied: Wrench,
    omega_cmd: [f64; 4],
    ctrl: Ctrl,
    role: Role,
    h_adapt: f64,
    /// Trigonometry of the current `state` (computed by the snapshot, reused
    /// by the first RK4 stage); `None` once the state has moved on.
    trig: Option<EulerTrig>,
    /// The formation offsets are identically zero (ρ = 0 without evaluating them).
    zero_offsets: bool,
}

/// A simulation built from a validated scenario.
pub struct Simulation<'s> {
    sc: &'s Scenario,
    agents: Vec<AgentRt>,
    ids: Vec<String>,
    team: Vec<ChannelSample>,
    graph_idx: usize,
    heading: HeadingTracker,
    metrics: MetricsAccumulator,
    control_samples: usize,
    step: usize,
    trace: Option<Trace>,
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

impl<'s> Simulation<'s> {
    /// Builds the runtime; `record` switches the trace on.
    pub fn new(sc: &'s Scenario, record: bool) -> Result<Self, String> {
        let dtc = sc.sim.dt * sc.sim.control_every as f64;
        let mut agents = Vec::with_capacity(sc.agents.len());
        for a in &sc.agents {
            let mut state = [0.0; 16];
            state[..12].copy_from_slice(&a.initial);
            let ctrl = match &a.controller {
                ControllerSpec::None => Ctrl::None,
                ControllerSpec::OpenLoop { rows, rotor } => Ctrl::OpenLoop {
                    rows: rows.clone(),
                    rotor: *rotor,
                    next: 0,
                },
                ControllerSpec::Leader(cfg) => Ctrl::Leader(Box::new(
                    Leader::new(cfg, dtc, a.vehicle.g)
                        .map_err(|e| format!("agent `{}`: {e}", a.id))?,
                )),
                ControllerSpec::Follower(cfg) => Ctrl::Follower(Box::new(
                    Follower::new(cfg, dtc, a.vehicle.m, a.vehicle.g)
                        .map_err(|e| format!("agent `{}`: {e}", a.id))?,
                )),
            };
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
        let rows = sc.sim.steps / sc.sim.record_every + 2;
        let mut sim = Simulation {
            sc,
            agents,
            team: vec![ChannelSample::default(); n],
            graph_idx: 0,
            heading: HeadingTracker::new(sc.formation_frame),
            metrics: MetricsAccumulator::new(sc.metrics.clone(), team_idx, reference, n),
            control_samples: 0,
            step: 0,
            trace: record.then(|| Trace::new(&ids, rows)),
            ids,
        };
        sim.reset_controllers();
        Ok(sim)
    }

    fn reset_controllers(&mut self) {
        self.snapshot(0.0);
        for (i, a) in self.agents.iter_mut().enumerate() {
            let att = [a.state[3], a.state[4], a.state[5]];
            let rates = euler_rates(&a.state);
            match &mut a.ctrl {
                Ctrl::Leader(l) => l.reset(0.0, &self.team[i], att, rates),
                Ctrl::Follower(f) => f.reset(att, rates),
                _ => {}
            }
        }
    }

    /// Agent ids in order.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }

    /// Current state of agent `i`.
    pub fn state(&self, i: usize) -> &AgentState {
        &self.agents[i].state
    }

    /// Fills the team snapshot at time t: channels and formation offsets.
    fn snapshot(&mut self, t: f64) {
        for (i, a) in self.agents.iter_mut().enumerate() {
            let trig = *a.trig.get_or_insert_with(|| EulerTrig::of(&a.state));
            self.team[i] = channel_sample(&a.state, &trig);
        }
        let heading = match self.sc.leader {
            Some(l) => {
                let s = &self.team[l];
                self.heading
                    .update(s.q[0], s.q[1], s.qd[0], s.qd[1], s.q[3])
            }
            None => 0.0,
        };
        for (i, a) in self.sc.agents.iter().enumerate() {
            self.team[i].rho = if self.agents[i].zero_offsets {
                [0.0; 4]
            } else {
                a.offsets.eval(t, heading)
            };
        }
    }

    /// Control at a sampling instant: snapshot, controllers, rotor model.
    fn control(&mut self, t: f64) {
        self.snapshot(t);
        let graphs = &self.sc.graphs;
        while self.graph_idx + 1 < graphs.len() && t >= graphs[self.graph_idx + 1].0 {
            self.graph_idx += 1;
        }
        let law = self.sc.formation_law;
        let leader = self.sc.leader;
        for i in 0..self.agents.len() {
            let a = &mut self.agents[i];
            let att = [a.state[3], a.state[4], a.state[5]];
            // (sin ψ, cos ψ) from the snapshot just taken.
            let psi_sc = a
                .trig
                .map_or_else(|| crate::math::sin_cos(a.state[5]), |tr| tr.psi_sin_cos());
            let mut rotor_cmd: Option<[f64; 4]> = None;
            let demand = match &mut a.ctrl {
                Ctrl::None => Wrench::default(),
                Ctrl::OpenLoop { rows, rotor, next } => {
                    while *next < rows.len() && rows[*next][0] <= t + 1e-12 {
                        *next += 1;
                    }
                    if *next == 0 {
                        Wrench::default()
                    } else {
                        let r = rows[*next - 1];
                        if *rotor {
                            rotor_cmd = Some([r[1], r[2], r[3], r[4]]);
                            let sq = [r[1] * r[1], r[2] * r[2], r[3] * r[3], r[4] * r[4]];
                            mix(&a.vehicle, &sq)
                        } else {
                            Wrench {
                                ft: r[1],
                                tau: [r[2], r[3], r[4]],
                            }
                        }
                    }
                }
                Ctrl::Leader(l) => l.update_sc(t, &self.team[i], att, psi_sc),
                Ctrl::Follower(f) => {
                    let g = &graphs[self.graph_idx].1;
                    let w = f.update_sc(g, i, &self.team, law, att, psi_sc);
                    if let Some(l) = leader {
                        let (me, lt) = (&self.team[i], &self.team[l]);
                        let target: [f64; 4] =
                            std::array::from_fn(|c| lt.q[c] - lt.rho[c] + me.rho[c]);
                        f.set_target(target);
                    }
                    w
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
            self.metrics.demand(i, &demand, &sq, feasible);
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
        }
        self.control_samples += 1;
        self.metrics.sample(t, &self.team);
    }

    fn record(&mut self, t: f64) {
        let Some(trace) = &mut self.trace else { return };
        trace.data.push(t);
        for (i, a) in self.agents.iter().enumerate() {
            trace.data.extend_from_slice(&a.state[..12]);
            trace.data.push(a.applied.ft);
            trace.data.extend_from_slice(&a.applied.tau);
            trace.data.extend_from_slice(&a.state[12..16]);
            trace.data.push(-a.state[2]);
            let r = match &a.ctrl {
                Ctrl::Leader(l) => l.references(),
                Ctrl::Follower(f) => f.target(),
                _ => [f64::NAN; 4],
            };
            let _ = i;
            trace.data.extend_from_slice(&r);
        }
    }

    fn check(&self, i: usize, t: f64, prev: &AgentState) -> Option<Failure> {
        let s = &self.agents[i].state;
        let b = &self.sc.sim.bounds;
        let fail = |k: usize, reason: String| {
            Some(Failure {
                t,
                agent: self.ids[i].clone(),
                state: STATE_NAMES[k].to_string(),
                value: s[k],
                reason,
            })
        };
        let _ = prev;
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

    /// Integrates all agents over one step from time t.
    fn integrate(&mut self, t: f64) -> Option<Failure> {
        let dt = self.sc.sim.dt;
        let kind = self.sc.sim.integrator;
        let dopri = self.sc.sim.dopri;
        for i in 0..self.agents.len() {
            let ds = &self.sc.agents[i].disturbances;
            let a = &mut self.agents[i];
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
                let next = rk4_step_from_k1(&mut f, t, &body, dt, &k1);
                a.state[..12].copy_from_slice(&next);
                if !within_bounds(&a.state, &self.sc.sim.bounds)
                    && let Some(fail) = self.check(i, t + dt, &self.agents[i].state)
                {
                    self.agents[i].state[..12].copy_from_slice(&body);
                    return Some(Failure { t, ..fail });
                }
                for x in &mut self.agents[i].state[12..16] {
                    *x += 0.0; // as RK4 of a zero derivative does to −0.0
                }
                continue;
            }
            let prev = a.state;
            let plant = a.plant;
            let applied = a.applied;
            let cmd = a.omega_cmd;
            let vehicle = &a.vehicle;
            let lag = vehicle.motor_tau;
            a.trig = None;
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
                let d = rigid_body_derivatives(&plant, &body, &w, &wind, net_speed(&omega));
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
                    match dopri5_integrate(&mut f, t, t + dt, &a.state, &mut a.h_adapt, &dopri) {
                        Ok(s) => a.state = s,
                        Err(e) => {
                            return Some(Failure {
                                t,
                                agent: self.ids[i].clone(),
                                state: "integrator".into(),
                                value: e.h,
                                reason: e.to_string(),
                            });
                        }
                    }
                }
            }
            if let Some(fail) = self.check(i, t + dt, &prev) {
                self.agents[i].state = prev;
                return Some(Failure { t, ..fail });
            }
            let _ = prev;
        }
        None
    }

    /// Runs to `t_final` (or the first divergence).
    pub fn run(&mut self) -> Outcome {
        let s = &self.sc.sim;
        let (dt, steps, ce, re) = (s.dt, s.steps, s.control_every, s.record_every);
        let mut failure = None;
        // (The integer divisions of the two modulos cost more than a branch.)
        let recording = self.trace.is_some();
        while self.step < steps {
            let t = self.step as f64 * dt;
            if ce == 1 || self.step.is_multiple_of(ce) {
                self.control(t);
            }
            if recording && self.step.is_multiple_of(re) {
                self.record(t);
            }
            if let Some(f) = self.integrate(t) {
                // Keep the last good state in the trace (once).
                if !self.step.is_multiple_of(re) {
                    self.record(t);
                }
                failure = Some(f);
                break;
            }
            self.step += 1;
        }
        let t_end = self.step as f64 * dt;
        if failure.is_none() {
            self.snapshot(t_end);
            self.metrics.sample(t_end, &self.team);
            // The final state is always the last row, also when t_final is
            // not a multiple of record_every.
            self.record(t_end);
        }
        Outcome {
            steps: self.step,
            t_end,
            failure,
            metrics: self.metrics.finish(&self.ids, self.control_samples),
        }
    }

    /// The trace (if recording), taken out of the simulation.
    pub fn take_trace(&mut self) -> Option<Trace> {
        self.trace.take()
    }
}
