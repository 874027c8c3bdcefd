//! From the file schema to a validated, ready-to-run [`Scenario`].

use super::schema::{self, Role, ScenarioFile};
use super::{ScenarioError, from_value, with_defaults};
use crate::control::ConsensusGains;
use crate::control::ParseContext;
use crate::control::registry::check_gains;
use crate::formation::{FormationFrame, FormationLaw, Offsets};
use crate::graph::Digraph;
use crate::integrate::{Dopri5Settings, IntegratorKind};
use crate::metrics::MetricsSettings;
use crate::model::wind::{Disturbance, WindShape};
use crate::model::{STATE_NAMES, Vehicle};
use crate::signal::Formula;

/// Time base, integrator and divergence bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// Integration step [s].
    pub dt: f64,
    /// Final time [s].
    pub t_final: f64,
    /// Number of steps.
    pub steps: usize,
    /// Control period in steps.
    pub control_every: usize,
    /// Trace period in steps.
    pub record_every: usize,
    /// Integrator.
    pub integrator: IntegratorKind,
    /// Dormand–Prince settings.
    pub dopri: Dopri5Settings,
    /// Divergence bounds.
    pub bounds: Bounds,
}

/// Divergence bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Largest |x|, |y|, |z| [m].
    pub max_position: f64,
    /// Largest |u|, |v|, |w| [m/s].
    pub max_speed: f64,
    /// Largest |p|, |q|, |r| [rad/s].
    pub max_rate: f64,
    /// Largest |θ| [rad].
    pub max_tilt: f64,
}

pub use crate::control::ControllerSpec;

/// One validated agent.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentSpec {
    /// Unique id.
    pub id: String,
    /// Role.
    pub role: Role,
    /// Vehicle parameters.
    pub vehicle: Vehicle,
    /// Initial 12 states.
    pub initial: [f64; 12],
    /// Controller.
    pub controller: ControllerSpec,
    /// Formation offsets.
    pub offsets: Offsets,
    /// Disturbances acting on this agent.
    pub disturbances: Vec<Disturbance>,
}

/// A validated scenario, ready for [`crate::sim::Simulation`].
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Time base.
    pub sim: SimSettings,
    /// Agents in file order.
    pub agents: Vec<AgentSpec>,
    /// Communication graphs with the time each takes over (first at t = 0).
    pub graphs: Vec<(f64, Digraph)>,
    /// Index of the leader, if any.
    pub leader: Option<usize>,
    /// Frame of the formation offsets.
    pub formation_frame: FormationFrame,
    /// How offsets enter the consensus sums.
    pub formation_law: FormationLaw,
    /// Metric settings.
    pub metrics: MetricsSettings,
}

fn positive(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ScenarioError::field(
            field,
            format!("must be a positive number, got {v}"),
        ))
    }
}

fn steps_of(field: &str, period: f64, dt: f64) -> Result<usize, ScenarioError> {
    let n = (period / dt).round();
    if n < 1.0 || ((n * dt - period).abs() > 1e-9 * period.max(1.0)) {
        return Err(ScenarioError::field(
            field,
            format!("must be a whole multiple of dt = {dt}, got {period}"),
        ));
    }
    Ok(n as usize)
}

fn apply_vehicle(v: &mut Vehicle, o: &schema::VehicleOverrides) {
    let set = |slot: &mut f64, val: Option<f64>| {
        if let Some(x) = val {
            *slot = x;
        }
    };
    set(&mut v.m, o.m);
    set(&mut v.g, o.g);
    set(&mut v.ixx, o.Ixx);
    set(&mut v.iyy, o.Iyy);
    set(&mut v.izz, o.Izz);
    set(&mut v.b, o.b);
    set(&mut v.d, o.d);
    set(&mut v.l, o.l);
    set(&mut v.jp, o.Jp);
    if o.omega_min.is_some() {
        v.omega_min = o.omega_min;
    }
    if o.omega_max.is_some() {
        v.omega_max = o.omega_max;
    }
    if o.motor_tau.is_some() {
        v.motor_tau = o.motor_tau;
    }
}

fn build_graph(
    edges: &Option<Vec<schema::EdgeSection>>,
    adjacency: &Option<Vec<Vec<f64>>>,
    ids: &[String],
    field: &str,
) -> Result<Digraph, ScenarioError> {
    match (edges, adjacency) {
        (Some(_), Some(_)) => Err(ScenarioError::field(
            field,
            "give either `edges` or `adjacency`, not both",
        )),
        (None, None) => Err(ScenarioError::field(field, "needs `edges` or `adjacency`")),
        (None, Some(rows)) => {
            if rows.len() != ids.len() {
                return Err(ScenarioError::field(
                    format!("{field}.adjacency"),
                    format!(
                        "must be {n}×{n} for {n} agents, got {} rows",
                        rows.len(),
                        n = ids.len()
                    ),
                ));
            }
            Digraph::from_adjacency(rows)
                .map_err(|e| ScenarioError::field(format!("{field}.adjacency"), e.to_string()))
        }
        (Some(list), None) => {
            let find = |id: &str, f: String| {
                ids.iter()
                    .position(|x| x == id)
                    .ok_or_else(|| ScenarioError::field(f, format!("unknown agent `{id}`")))
            };
            let mut triples = Vec::with_capacity(list.len());
            for (k, e) in list.iter().enumerate() {
                let from = find(&e.from, format!("{field}.edges[{k}].from"))?;
                let to = find(&e.to, format!("{field}.edges[{k}].to"))?;
                triples.push((from, to, e.weight.unwrap_or(1.0)));
            }
            Digraph::from_edges(ids.len(), &triples)
                .map_err(|e| ScenarioError::field(format!("{field}.edges"), e.to_string()))
        }
    }
}

impl Scenario {
    /// Parses and validates TOML text; `default_name` names a scenario without `name`.
    pub fn from_toml_str(src: &str, default_name: &str) -> Result<Scenario, ScenarioError> {
        let table = super::parse_toml(src)?;
        Self::from_table(table, default_name)
    }

    /// Validates a parsed table (used by the tuner after rewriting values).
    pub fn from_table(table: toml::Table, default_name: &str) -> Result<Scenario, ScenarioError> {
        if table.is_empty() {
            return Err(ScenarioError::field(
                "",
                "the file is empty: it needs [sim] and at least one [[agents]]",
            ));
        }
        let file: ScenarioFile = from_value(toml::Value::Table(table), "")?;
        Self::from_file(file, default_name)
    }

    fn from_file(f: ScenarioFile, default_name: &str) -> Result<Scenario, ScenarioError> {
        // [sim]
        let dt = positive("sim.dt", f.sim.dt)?;
        if !(f.sim.t_final.is_finite() && f.sim.t_final >= dt) {
            return Err(ScenarioError::field(
                "sim.t_final",
                format!("must be at least dt = {dt}, got {}", f.sim.t_final),
            ));
        }
        let steps = ((f.sim.t_final / dt) - 1e-9).ceil() as usize;
        let control_every = match f.sim.control_period {
            Some(p) => steps_of("sim.control_period", positive("sim.control_period", p)?, dt)?,
            None => 1,
        };
        let record_every = match f.sim.record_every {
            Some(p) => ((positive("sim.record_every", p)? / dt).round() as usize).max(1),
            None => ((0.01 / dt).round() as usize).max(1),
        };
        let mut dopri = Dopri5Settings::default();
        if let Some(r) = f.sim.rtol {
            dopri.rtol = positive("sim.rtol", r)?;
        }
        if let Some(a) = f.sim.atol {
            dopri.atol = positive("sim.atol", a)?;
        }
        let b = &f.sim.bounds;
        let max_tilt_deg = b.max_tilt_deg.unwrap_or(89.0);
        if !(max_tilt_deg > 0.0 && max_tilt_deg < 90.0) {
            return Err(ScenarioError::field(
                "sim.bounds.max_tilt_deg",
                format!("must be in (0, 90), got {max_tilt_deg}"),
            ));
        }
        let bounds = Bounds {
            max_position: positive("sim.bounds.max_position", b.max_position.unwrap_or(1e5))?,
            max_speed: positive("sim.bounds.max_speed", b.max_speed.unwrap_or(1e3))?,
            max_rate: positive("sim.bounds.max_rate", b.max_rate.unwrap_or(1e4))?,
            max_tilt: max_tilt_deg.to_radians(),
        };
        let sim = SimSettings {
            dt,
            t_final: f.sim.t_final,
            steps,
            control_every,
            record_every,
            integrator: f.sim.integrator,
            dopri,
            bounds,
        };

        // Agents.
        if f.agents.is_empty() {
            return Err(ScenarioError::field(
                "agents",
                "no agents: add at least one [[agents]] table",
            ));
        }
        let mut base_vehicle = Vehicle::paper();
        apply_vehicle(&mut base_vehicle, &f.vehicle);
        base_vehicle
            .validate()
            .map_err(|(k, r)| ScenarioError::field(format!("vehicle.{k}"), r))?;

        let shared_gains: ConsensusGains =
            with_defaults(&ConsensusGains::paper(), f.consensus.as_ref(), "consensus")?;
        check_gains(&shared_gains, "consensus")?;
        let dtc = dt * control_every as f64;

        let mut ids: Vec<String> = Vec::new();
        let mut agents = Vec::with_capacity(f.agents.len());
        let mut leader = None;
        for (i, a) in f.agents.iter().enumerate() {
            let p = format!("agents[{i}]");
            if a.id.is_empty() || a.id.contains(['.', ',', ' ', '"']) {
                return Err(ScenarioError::field(
                    format!("{p}.id"),
                    format!(
                        "`{}` is not a usable id (non-empty, no '.', ',', spaces or quotes)",
                        a.id
                    ),
                ));
            }
            if ids.contains(&a.id) {
                return Err(ScenarioError::field(
                    format!("{p}.id"),
                    format!("agent id `{}` is used twice", a.id),
                ));
            }
            ids.push(a.id.clone());
            let mut vehicle = base_vehicle.clone();
            apply_vehicle(&mut vehicle, &a.vehicle);
            vehicle
                .validate()
                .map_err(|(k, r)| ScenarioError::field(format!("{p}.vehicle.{k}"), r))?;

            let mut initial = [0.0; 12];
            for (k, v) in &a.initial {
                let f = format!("{p}.initial.{k}");
                if !v.is_finite() {
                    return Err(ScenarioError::field(f, "must be finite"));
                }
                if k == "altitude" {
                    if a.initial.contains_key("z") {
                        return Err(ScenarioError::field(
                            f,
                            "give either `z` or `altitude`, not both",
                        ));
                    }
                    initial[2] = -v;
                } else if let Some(idx) = STATE_NAMES.iter().position(|n| n == k) {
                    initial[idx] = *v;
                } else {
                    return Err(ScenarioError::field(
                        f,
                        format!(
                            "unknown state `{k}`, expected one of altitude, {}",
                            STATE_NAMES.join(", ")
                        ),
                    ));
                }
            }
            if initial[4].abs() >= bounds.max_tilt {
                return Err(ScenarioError::field(
                    format!("{p}.initial.theta"),
                    "pitch at or beyond the gimbal-lock bound",
                ));
            }

            let cp = format!("{p}.controller");
            let controller = match &a.controller {
                None => ControllerSpec::None,
                Some(t) => ControllerSpec::from_table(
                    t.clone(),
                    &ParseContext {
                        field: &cp,
                        dt: dtc,
                        consensus: &shared_gains,
                    },
                )?,
            };
            // A controller that reads the team (default role follower)
            // and the follower role go together.
            let default_role = controller.default_role();
            let role = match a.role {
                Some(Role::Follower) if default_role != Role::Follower => {
                    return Err(ScenarioError::field(
                        format!("{p}.role"),
                        "a follower needs controller kind = \"follower\"",
                    ));
                }
                Some(Role::Leader | Role::Solo) if default_role == Role::Follower => {
                    return Err(ScenarioError::field(
                        format!("{p}.role"),
                        "controller kind = \"follower\" needs role = \"follower\"",
                    ));
                }
                Some(r) => r,
                None => default_role,
            };
            if role == Role::Leader {
                if let Some(l) = leader {
                    return Err(ScenarioError::field(
                        format!("{p}.role"),
                        format!("a second leader: `{}` is already the leader", ids[l]),
                    ));
                }
                leader = Some(i);
            }
            let mut offsets = Offsets::default();
            if let Some(o) = &a.formation {
                let set = |slot: &mut Formula, v: &Option<Formula>| {
                    if let Some(v) = v {
                        *slot = v.clone();
                    }
                };
                set(&mut offsets.x, &o.x);
                set(&mut offsets.y, &o.y);
                set(&mut offsets.altitude, &o.altitude);
                set(&mut offsets.psi, &o.psi);
            }
            agents.push(AgentSpec {
                id: a.id.clone(),
                role,
                vehicle,
                initial,
                controller,
                offsets,
                disturbances: Vec::new(),
            });
        }

        // Disturbances.
        for (k, d) in f.disturbances.iter().enumerate() {
            let p = format!("disturbances[{k}]");
            let Some(i) = ids.iter().position(|x| *x == d.agent) else {
                return Err(ScenarioError::field(
                    format!("{p}.agent"),
                    format!("no agent with id `{}`", d.agent),
                ));
            };
            if !d.start.is_finite() {
                return Err(ScenarioError::field(format!("{p}.start"), "must be finite"));
            }
            if !d.amplitude.is_finite() {
                return Err(ScenarioError::field(
                    format!("{p}.amplitude"),
                    "must be finite",
                ));
            }
            let width = match (d.shape, d.width) {
                (WindShape::Pulse, None) => {
                    return Err(ScenarioError::field(
                        format!("{p}.width"),
                        "a pulse needs a width",
                    ));
                }
                (WindShape::Pulse, Some(w)) => positive(&format!("{p}.width"), w)?,
                (WindShape::Step, Some(_)) => {
                    return Err(ScenarioError::field(
                        format!("{p}.width"),
                        "a step has no width",
                    ));
                }
                (WindShape::Step, None) => 0.0,
            };
            agents[i].disturbances.push(Disturbance {
                quantity: d.quantity,
                shape: d.shape,
                start: d.start,
                width,
                amplitude: d.amplitude,
            });
        }

        // Graph.
        let has_followers = agents.iter().any(|a| a.role == Role::Follower);
        let mut graphs = Vec::new();
        if let Some(g) = &f.graph {
            graphs.push((0.0, build_graph(&g.edges, &g.adjacency, &ids, "graph")?));
            let mut last_t = 0.0;
            for (k, s) in g.schedule.iter().enumerate() {
                let p = format!("graph.schedule[{k}]");
                if !(s.t.is_finite() && s.t > last_t) {
                    return Err(ScenarioError::field(
                        format!("{p}.t"),
                        format!(
                            "switch times must increase from 0, got {} after {last_t}",
                            s.t
                        ),
                    ));
                }
                last_t = s.t;
                graphs.push((s.t, build_graph(&s.edges, &s.adjacency, &ids, &p)?));
            }
        } else if has_followers {
            return Err(ScenarioError::field(
                "graph",
                "followers need a communication graph: add [graph] with edges",
            ));
        }
        if has_followers {
            for (k, (t, g)) in graphs.iter().enumerate() {
                let field = if k == 0 {
                    "graph".to_string()
                } else {
                    format!("graph.schedule[{}]", k - 1)
                };
                match leader {
                    Some(l) => {
                        let missing = g.unreachable_from(l);
                        let missing: Vec<&str> = missing
                            .iter()
                            .filter(|&&i| agents[i].role == Role::Follower)
                            .map(|&i| ids[i].as_str())
                            .collect();
                        if !missing.is_empty() {
                            return Err(ScenarioError::field(
                                field,
                                format!(
                                    "no directed spanning tree from the leader `{}` at t = {t}: follower(s) {} receive nothing from it",
                                    ids[l],
                                    missing.join(", ")
                                ),
                            ));
                        }
                    }
                    None => {
                        if g.spanning_tree_roots().is_empty() {
                            return Err(ScenarioError::field(
                                field,
                                format!(
                                    "leaderless graph at t = {t} has no directed spanning tree: consensus is impossible"
                                ),
                            ));
                        }
                    }
                }
            }
        }

        let form = f.formation.clone().unwrap_or_default();
        let ms = f.metrics.clone().unwrap_or_default();
        let roles: Vec<Role> = agents.iter().map(|a| a.role).collect();
        let team = crate::metrics::team_of(leader, &roles);
        let pairs = crate::metrics::PairMode::resolve(ms.pairs, team.len())
            .map_err(|e| ScenarioError::field("metrics.pairs", e))?;
        let edges: Vec<(usize, usize)> = match pairs {
            crate::metrics::PairMode::Edges => graphs
                .iter()
                .flat_map(|(_, g)| g.edges().map(|(j, i, _)| (j, i)))
                .collect(),
            _ => Vec::new(),
        };
        if let Some(w) = &ms.opi {
            w.validate(crate::metrics::pair_count(
                pairs,
                &team,
                agents.len(),
                &edges,
            ))
            .map_err(|e| ScenarioError::field("metrics.opi", e.to_string()))?;
        }
        let separation_radius = match ms.separation_radius {
            None => Some(2.0 * agents.iter().map(|a| a.vehicle.l).fold(0.0, f64::max))
                .filter(|r| *r > 0.0),
            Some(r) if r.is_finite() && r > 0.0 => Some(r),
            Some(0.0) => None,
            Some(r) => {
                return Err(ScenarioError::field(
                    "metrics.separation_radius",
                    format!("must be >= 0 (0: off), got {r}"),
                ));
            }
        };
        if let Some(s) = ms.settle_time
            && !(s.is_finite() && s >= 0.0)
        {
            return Err(ScenarioError::field(
                "metrics.settle_time",
                format!("must be >= 0, got {s}"),
            ));
        }
        let metrics = MetricsSettings {
            consensus_fraction: positive(
                "metrics.consensus_fraction",
                ms.consensus_fraction.unwrap_or(0.05),
            )?,
            consensus_floor: positive(
                "metrics.consensus_floor",
                ms.consensus_floor.unwrap_or(1e-3),
            )?,
            settle_time: ms.settle_time.unwrap_or(0.2 * sim.t_final),
            opi: ms.opi.unwrap_or_default(),
            pairs,
            edges,
            separation_radius,
        };
        Ok(Scenario {
            name: f.name.unwrap_or_else(|| default_name.to_string()),
            description: f.description.unwrap_or_default(),
            sim,
            agents,
            graphs,
            leader,
            formation_frame: form.frame.unwrap_or_default(),
            formation_law: form.law.unwrap_or_default(),
            metrics,
        })
    }
}
