//! From the file schema to a validated, ready-to-run [`Scenario`].

use super::schema::{
    self, BoundsSection, EdgeSection, MetricsSection, Role, ScenarioFile, SimSection,
};
use super::{ScenarioError, from_value, with_defaults};
use crate::control::registry::check_gains;
use crate::control::{ConsensusGains, ParseContext};
use crate::formation::{FormationFrame, FormationLaw, Offsets};
use crate::graph::Digraph;
use crate::graph::generate::{Generator, Generators, NearBy};
use crate::integrate::{Dopri5Settings, IntegratorKind};
use crate::limits::{Limit, Limits, excerpt, num};
use crate::metrics::MetricsSettings;
use crate::model::sensors::SensorsSpec;
use crate::model::turbulence::AirSpec;
use crate::model::wind::{Disturbance, WindShape};
use crate::model::{STATE_NAMES, Vehicle};
use crate::signal::Formula;
use std::collections::HashMap;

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
    /// Seed of the run's random streams (`[sim] seed`, default 0): every
    /// random quantity of a run is drawn from [`crate::rng::Stream::keyed`]
    /// on this seed.
    pub seed: u64,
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
    /// The air it flies in (`[wind]`; `None`: still air).
    pub air: Option<AirSpec>,
    /// What it measures of itself (`[sensors]`; `None`: the true state).
    pub sensors: Option<SensorsSpec>,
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
    /// The network between agents (`None`: exact, instantaneous links).
    pub network: Option<crate::network::NetworkSpec>,
}

fn positive(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ScenarioError::field(
            field,
            format!("must be a positive number, got {}", num(v)),
        ))
    }
}

/// A budget of `limits` checked for the field `field`.
fn budget(
    limits: &Limits,
    limit: Limit,
    asked: f64,
    field: &str,
    what: &str,
    change: &str,
) -> Result<(), ScenarioError> {
    limits
        .check(limit, asked, what, change)
        .map_err(|r| ScenarioError::field(field, r))
}

pub(super) fn steps_of(field: &str, period: f64, dt: f64) -> Result<usize, ScenarioError> {
    let n = (period / dt).round();
    if n < 1.0 || ((n * dt - period).abs() > 1e-9 * period.max(1.0)) {
        return Err(ScenarioError::field(
            field,
            format!(
                "must be a whole multiple of dt = {}, got {}",
                num(dt),
                num(period)
            ),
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
    if let Some(a) = o.drag_linear {
        v.drag_linear = a.0;
    }
    if let Some(a) = o.drag_quadratic {
        v.drag_quadratic = a.0;
    }
}

/// Agent ids → position in file order, filled once while the agents are
/// read (which is also where a duplicate is found); graph edges, the graph
/// schedule and disturbances look ids up here in O(1).
struct AgentIds(HashMap<String, usize>);

impl AgentIds {
    /// Adds `id` at position `i`; false if it is already there.
    fn insert(&mut self, id: &str, i: usize) -> bool {
        match self.0.entry(id.to_string()) {
            std::collections::hash_map::Entry::Occupied(_) => false,
            std::collections::hash_map::Entry::Vacant(slot) => {
                slot.insert(i);
                true
            }
        }
    }

    /// Position of `id`.
    fn get(&self, id: &str) -> Option<usize> {
        self.0.get(id).copied()
    }

    /// Number of agents.
    fn len(&self) -> usize {
        self.0.len()
    }
}

/// What every agent's validation takes from the rest of the file.
struct AgentContext {
    /// The file's `[vehicle]` over Table 2.
    vehicle: Vehicle,
    /// The file's `[consensus]` over Table 7.
    gains: ConsensusGains,
    /// Divergence bound on |θ| [rad] (initial pitch is checked against it).
    max_tilt: f64,
    /// Control period [s].
    dtc: f64,
    /// The file's `[wind]` and `[sensors]`.
    env: super::environment::Environment,
}

impl Scenario {
    /// Parses and validates TOML text; `default_name` names a scenario without `name`.
    /// A file the scenario refers to (a `layout = "csv"`) is refused: use
    /// [`Scenario::from_toml_str_with`].
    pub fn from_toml_str(src: &str, default_name: &str) -> Result<Scenario, ScenarioError> {
        Self::from_toml_str_with(src, default_name, &mut |_| {
            Err("no files can be read here: give the rows inline (layout = \"points\")".into())
        })
    }

    /// As [`Scenario::from_toml_str`], with `read` returning the text of a
    /// file the scenario names (see [`super::files`]; resolve the path
    /// relative to the scenario file) or why it cannot.
    pub fn from_toml_str_with(
        src: &str,
        default_name: &str,
        read: &mut dyn FnMut(&str) -> Result<String, String>,
    ) -> Result<Scenario, ScenarioError> {
        Self::from_toml_str_limited(src, default_name, read, &Limits::default())
    }

    /// As [`Scenario::from_toml_str_with`], with the budgets `limits`
    /// (agents, edges, steps, agent-steps, pairs) checked before anything
    /// they count is built.
    pub fn from_toml_str_limited(
        src: &str,
        default_name: &str,
        read: &mut dyn FnMut(&str) -> Result<String, String>,
        limits: &Limits,
    ) -> Result<Scenario, ScenarioError> {
        let mut table = super::parse_toml(src)?;
        super::files::inline_csv_layouts(&mut table, read)?;
        Self::from_table_limited(table, default_name, limits)
    }

    /// Validates a parsed table (used by the tuner after rewriting values).
    pub fn from_table(table: toml::Table, default_name: &str) -> Result<Scenario, ScenarioError> {
        Self::from_table_limited(table, default_name, &Limits::default())
    }

    /// As [`Scenario::from_table`], with the budgets `limits`.
    pub fn from_table_limited(
        table: toml::Table,
        default_name: &str,
        limits: &Limits,
    ) -> Result<Scenario, ScenarioError> {
        if table.is_empty() {
            return Err(ScenarioError::field(
                "",
                "the file is empty: it needs [sim] and at least one [[agents]]",
            ));
        }
        let file: ScenarioFile = from_value(toml::Value::Table(table), "")?;
        Self::from_file(file, default_name, limits)
    }

    fn from_file(
        f: ScenarioFile,
        default_name: &str,
        limits: &Limits,
    ) -> Result<Scenario, ScenarioError> {
        let sim = sim_settings(&f.sim, limits)?;
        let (mut agents, ids, leader) = agents(&f, &sim, limits)?;
        disturbances(&f.disturbances, &ids, &mut agents)?;
        let graphs = graphs(f.graph.as_ref(), &ids, &agents, leader, limits)?;
        let (formation_frame, formation_law) = formation(f.formation.as_ref());
        let metrics = metrics(
            f.metrics.as_ref(),
            &agents,
            leader,
            &graphs,
            sim.t_final,
            limits,
        )?;
        let network = f
            .network
            .as_ref()
            .map(|n| crate::network::validate(n, &sim, &agents, &graphs))
            .transpose()?;
        Ok(Scenario {
            name: f.name.unwrap_or_else(|| default_name.to_string()),
            description: f.description.unwrap_or_default(),
            sim,
            agents,
            graphs,
            leader,
            formation_frame,
            formation_law,
            metrics,
            network,
        })
    }
}

/// `[sim]`: time base, control and trace periods, integrator, bounds.
fn sim_settings(s: &schema::SimSection, limits: &Limits) -> Result<SimSettings, ScenarioError> {
    let dt = positive("sim.dt", s.dt)?;
    if !(s.t_final.is_finite() && s.t_final >= dt) {
        return Err(ScenarioError::field(
            "sim.t_final",
            format!("must be at least dt = {}, got {}", num(dt), num(s.t_final)),
        ));
    }
    let steps = ((s.t_final / dt) - 1e-9).ceil();
    budget(
        limits,
        Limit::Steps,
        steps,
        "sim.t_final",
        &format!("t_final / dt = {} / {}", num(s.t_final), num(dt)),
        "sim.t_final or sim.dt",
    )?;
    let steps = steps as usize;
    let control_every = match s.control_period {
        Some(p) => steps_of("sim.control_period", positive("sim.control_period", p)?, dt)?,
        None => 1,
    };
    let record_every = match s.record_every {
        Some(p) => ((positive("sim.record_every", p)? / dt).round() as usize).max(1),
        None => ((SimSection::DEFAULT_RECORD_EVERY / dt).round() as usize).max(1),
    };
    Ok(SimSettings {
        dt,
        t_final: s.t_final,
        steps,
        control_every,
        record_every,
        integrator: s.integrator,
        dopri: dopri_settings(s)?,
        bounds: bounds(&s.bounds)?,
        seed: s.seed.unwrap_or(SimSection::DEFAULT_SEED),
    })
}

/// `sim.rtol`, `sim.atol` over the Dormand–Prince defaults.
fn dopri_settings(s: &schema::SimSection) -> Result<Dopri5Settings, ScenarioError> {
    let mut dopri = Dopri5Settings::default();
    if let Some(r) = s.rtol {
        dopri.rtol = positive("sim.rtol", r)?;
    }
    if let Some(a) = s.atol {
        dopri.atol = positive("sim.atol", a)?;
    }
    Ok(dopri)
}

/// `[sim.bounds]`.
fn bounds(b: &schema::BoundsSection) -> Result<Bounds, ScenarioError> {
    let max_tilt_deg = b
        .max_tilt_deg
        .unwrap_or(BoundsSection::DEFAULT_MAX_TILT_DEG);
    if !(max_tilt_deg > 0.0 && max_tilt_deg < 90.0) {
        return Err(ScenarioError::field(
            "sim.bounds.max_tilt_deg",
            format!("must be in (0, 90), got {max_tilt_deg}"),
        ));
    }
    Ok(Bounds {
        max_position: positive(
            "sim.bounds.max_position",
            b.max_position
                .unwrap_or(BoundsSection::DEFAULT_MAX_POSITION),
        )?,
        max_speed: positive(
            "sim.bounds.max_speed",
            b.max_speed.unwrap_or(BoundsSection::DEFAULT_MAX_SPEED),
        )?,
        max_rate: positive(
            "sim.bounds.max_rate",
            b.max_rate.unwrap_or(BoundsSection::DEFAULT_MAX_RATE),
        )?,
        max_tilt: max_tilt_deg.to_radians(),
    })
}

/// `base` with the overrides of a `vehicle` table at `prefix`, checked.
fn vehicle(
    base: &Vehicle,
    o: &schema::VehicleOverrides,
    prefix: &str,
) -> Result<Vehicle, ScenarioError> {
    let mut v = base.clone();
    apply_vehicle(&mut v, o);
    v.validate()
        .map_err(|e| ScenarioError::field(format!("{prefix}.{}", e.field()), e.to_string()))?;
    Ok(v)
}

/// `[consensus]` over Table 7, checked.
fn consensus_gains(table: Option<&toml::Table>) -> Result<ConsensusGains, ScenarioError> {
    let gains: ConsensusGains = with_defaults(&ConsensusGains::paper(), table, "consensus")?;
    check_gains(&gains, "consensus")?;
    Ok(gains)
}

/// `[[agents]]` in file order, then the members of each `[[groups]]`, with
/// the id index and the leader's position. The file's `[vehicle]` and
/// `[consensus]` are read here, after the check that there is an agent at
/// all.
fn agents(
    f: &ScenarioFile,
    sim: &SimSettings,
    limits: &Limits,
) -> Result<(Vec<AgentSpec>, AgentIds, Option<usize>), ScenarioError> {
    let (list, groups) = (&f.agents, &f.groups);
    if list.is_empty() && groups.is_empty() {
        return Err(ScenarioError::field(
            "agents",
            "no agents: add at least one [[agents]] table",
        ));
    }
    // The team's size and the run's work, before any agent is built.
    let total = list.len() as f64 + groups.iter().map(|g| g.count as f64).sum::<f64>();
    let field = if groups.is_empty() {
        "agents".to_string()
    } else {
        format!("groups[{}].count", groups.len() - 1)
    };
    let change = if groups.is_empty() {
        "the [[agents]] tables"
    } else {
        "the groups' count"
    };
    budget(limits, Limit::Agents, total, &field, "the team", change)?;
    budget(
        limits,
        Limit::AgentSteps,
        total * sim.steps as f64,
        &field,
        &format!("{} agents × {} steps", num(total), sim.steps),
        "sim.t_final, sim.dt or the number of agents",
    )?;
    let ctx = AgentContext {
        vehicle: vehicle(&Vehicle::paper(), &f.vehicle, "vehicle")?,
        gains: consensus_gains(f.consensus.as_ref())?,
        max_tilt: sim.bounds.max_tilt,
        dtc: sim.dt * sim.control_every as f64,
        env: super::environment::Environment::new(f.wind.as_ref(), f.sensors.as_ref(), sim.dt)?,
    };
    let mut ids = AgentIds(HashMap::with_capacity(list.len()));
    let mut agents: Vec<AgentSpec> = Vec::with_capacity(list.len());
    let mut leader: Option<usize> = None;
    let mut push = |spec: AgentSpec, p: &str, agents: &mut Vec<AgentSpec>| {
        if spec.role == Role::Leader {
            if let Some(l) = leader {
                return Err(ScenarioError::field(
                    format!("{p}.role"),
                    format!("a second leader: `{}` is already the leader", agents[l].id),
                ));
            }
            leader = Some(agents.len());
        }
        agents.push(spec);
        Ok(())
    };
    for (i, a) in list.iter().enumerate() {
        let p = format!("agents[{i}]");
        // The id is checked before the rest of the agent.
        agent_id_form(&a.id, &p)?;
        agent_id(&a.id, i, &p, &mut ids)?;
        let spec = agent(a, &p, &ctx)?;
        push(spec, &p, &mut agents)?;
    }
    for (k, g) in groups.iter().enumerate() {
        let p = format!("groups[{k}]");
        for spec in group(g, &p, &ctx)? {
            agent_id(&spec.id, agents.len(), &p, &mut ids)?;
            push(spec, &p, &mut agents)?;
        }
    }
    Ok((agents, ids, leader))
}

/// The members of one `[[groups]]` table at path `p`.
fn group(
    g: &schema::GroupSection,
    p: &str,
    ctx: &AgentContext,
) -> Result<Vec<AgentSpec>, ScenarioError> {
    use schema::GroupSection as G;
    if !(1..=G::MAX_COUNT).contains(&g.count) {
        return Err(ScenarioError::field(
            format!("{p}.count"),
            format!("must be in 1..={}, got {}", G::MAX_COUNT, g.count),
        ));
    }
    if g.count > 1 && !g.id.contains("{i}") {
        return Err(ScenarioError::field(
            format!("{p}.id"),
            format!(
                "`{}` needs `{{i}}` (the member's number) for {} agents",
                g.id, g.count
            ),
        ));
    }
    let first = g.first.unwrap_or(G::DEFAULT_FIRST);
    let last = first
        .checked_add(g.count - 1)
        .ok_or_else(|| ScenarioError::field(format!("{p}.first"), "first + count overflows"))?;
    agent_id_form(&g.id.replace("{i}", &last.to_string()), p)?;
    let psi = g.psi.unwrap_or(0.0);
    if !psi.is_finite() {
        return Err(ScenarioError::field(format!("{p}.psi"), "must be finite"));
    }
    let layout = |l: &crate::formation::layout::Layout, key: &str| {
        l.points(g.count)
            .map_err(|e| ScenarioError::field(format!("{p}.{key}"), e.to_string()))
    };
    let starts = layout(&g.initial, "initial")?;
    let shape = g
        .formation
        .as_ref()
        .map(|l| layout(l, "formation"))
        .transpose()?;
    let vehicle = vehicle(&ctx.vehicle, &g.vehicle, &format!("{p}.vehicle"))?;
    let controller = controller_spec(&g.controller, &format!("{p}.controller"), ctx)?;
    let role = role(g.role, &controller, p)?;
    let (air, sensors) = ctx.env.agent(g.wind.as_ref(), g.sensors.as_ref(), p)?;
    let mut out = Vec::with_capacity(g.count);
    for (m, s) in starts.iter().enumerate() {
        let mut initial = [0.0; 12];
        (initial[0], initial[1], initial[2], initial[5]) = (s[0], s[1], -s[2], psi);
        let offsets = match &shape {
            Some(rho) => Offsets {
                x: Formula::constant(rho[m][0]),
                y: Formula::constant(rho[m][1]),
                altitude: Formula::constant(rho[m][2]),
                psi: Formula::constant(0.0),
            },
            None => Offsets::default(),
        };
        out.push(AgentSpec {
            id: g.id.replace("{i}", &(first + m).to_string()),
            role,
            vehicle: vehicle.clone(),
            initial,
            controller: controller.clone(),
            offsets,
            disturbances: Vec::new(),
            air,
            sensors,
        });
    }
    Ok(out)
}

/// Longest agent id [characters].
pub const MAX_ID_LEN: usize = 64;

/// An id usable in trace columns, metric paths, edges and file names: 1 to
/// [`MAX_ID_LEN`] ASCII letters, digits, `_` and `-`.
fn agent_id_form(id: &str, p: &str) -> Result<(), ScenarioError> {
    let bad = id
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'));
    let reason = if id.is_empty() {
        "is empty".to_string()
    } else if let Some(c) = bad {
        format!("has the character {c:?}")
    } else if id.len() > MAX_ID_LEN {
        format!("is {} characters long", id.len())
    } else {
        return Ok(());
    };
    Err(ScenarioError::field(
        format!("{p}.id"),
        format!(
            "{:?} {reason}; an id is 1 to {MAX_ID_LEN} ASCII letters, digits, '_' or '-'",
            excerpt(id, 40)
        ),
    ))
}

/// An agent's `id`, not used before.
fn agent_id(id: &str, i: usize, p: &str, ids: &mut AgentIds) -> Result<(), ScenarioError> {
    if !ids.insert(id, i) {
        return Err(ScenarioError::field(
            format!("{p}.id"),
            format!("agent id `{id}` is used twice"),
        ));
    }
    Ok(())
}

/// One `[[agents]]` table at path `p` (its id already checked).
fn agent(
    a: &schema::AgentSection,
    p: &str,
    ctx: &AgentContext,
) -> Result<AgentSpec, ScenarioError> {
    let vehicle = vehicle(&ctx.vehicle, &a.vehicle, &format!("{p}.vehicle"))?;
    let initial = initial_state(&a.initial, p, ctx.max_tilt)?;
    let controller = controller_spec(&a.controller, &format!("{p}.controller"), ctx)?;
    let role = role(a.role, &controller, p)?;
    let (air, sensors) = ctx.env.agent(a.wind.as_ref(), a.sensors.as_ref(), p)?;
    Ok(AgentSpec {
        id: a.id.clone(),
        role,
        vehicle,
        initial,
        controller,
        offsets: offsets(a.formation.as_ref()),
        disturbances: Vec::new(),
        air,
        sensors,
    })
}

/// An agent's `initial` table: the 12 states, `altitude` setting z = −altitude.
fn initial_state(
    initial: &std::collections::BTreeMap<String, f64>,
    p: &str,
    max_tilt: f64,
) -> Result<[f64; 12], ScenarioError> {
    let mut state = [0.0; 12];
    for (k, v) in initial {
        let f = format!("{p}.initial.{k}");
        if !v.is_finite() {
            return Err(ScenarioError::field(f, "must be finite"));
        }
        if k == "altitude" {
            if initial.contains_key("z") {
                return Err(ScenarioError::field(
                    f,
                    "give either `z` or `altitude`, not both",
                ));
            }
            state[2] = -v;
        } else if let Some(idx) = STATE_NAMES.iter().position(|n| n == k) {
            state[idx] = *v;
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
    if state[4].abs() >= max_tilt {
        return Err(ScenarioError::field(
            format!("{p}.initial.theta"),
            "pitch at or beyond the gimbal-lock bound",
        ));
    }
    Ok(state)
}

/// The agent's controller from its `controller` table (`cp` is the table's
/// path), parsed by the controller registry.
fn controller_spec(
    table: &Option<toml::Table>,
    cp: &str,
    ctx: &AgentContext,
) -> Result<ControllerSpec, ScenarioError> {
    Ok(match table {
        None => ControllerSpec::None,
        Some(t) => ControllerSpec::from_table(
            t.clone(),
            &ParseContext {
                field: cp,
                dt: ctx.dtc,
                consensus: &ctx.gains,
            },
        )?,
    })
}

/// An agent's role: as given (checked against the controller) or the
/// controller's default. A controller that reads the team (default role
/// follower) and the follower role go together.
fn role(given: Option<Role>, controller: &ControllerSpec, p: &str) -> Result<Role, ScenarioError> {
    let default_role = controller.default_role();
    Ok(match given {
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
    })
}

/// An agent's `formation` offsets; absent ones are 0.
fn offsets(o: Option<&schema::OffsetSection>) -> Offsets {
    let mut offsets = Offsets::default();
    if let Some(o) = o {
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
    offsets
}

/// `[[disturbances]]`, each added to its agent.
fn disturbances(
    list: &[schema::DisturbanceSection],
    ids: &AgentIds,
    agents: &mut [AgentSpec],
) -> Result<(), ScenarioError> {
    for (k, d) in list.iter().enumerate() {
        let p = format!("disturbances[{k}]");
        let Some(i) = ids.get(&d.agent) else {
            return Err(ScenarioError::field(
                format!("{p}.agent"),
                format!("no agent with id {}", quoted(&d.agent)),
            ));
        };
        agents[i].disturbances.push(disturbance(d, &p)?);
    }
    Ok(())
}

/// One disturbance at path `p` (its agent already found).
fn disturbance(d: &schema::DisturbanceSection, p: &str) -> Result<Disturbance, ScenarioError> {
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
    Ok(Disturbance {
        quantity: d.quantity,
        shape: d.shape,
        start: d.start,
        width,
        amplitude: d.amplitude,
    })
}

/// `[graph]` and `[[graph.schedule]]`: the graphs with the time each takes
/// over, required and checked for a spanning tree when there are followers.
fn graphs(
    g: Option<&schema::GraphSection>,
    ids: &AgentIds,
    agents: &[AgentSpec],
    leader: Option<usize>,
    limits: &Limits,
) -> Result<Vec<(f64, Digraph)>, ScenarioError> {
    let has_followers = agents.iter().any(|a| a.role == Role::Follower);
    let graphs = match g {
        Some(g) => graph_schedule(
            g,
            &GraphContext {
                ids,
                agents,
                leader,
                limits,
                edges: std::cell::Cell::new(0.0),
            },
        )?,
        None if has_followers => {
            return Err(ScenarioError::field(
                "graph",
                "followers need a communication graph: add [graph] with edges",
            ));
        }
        None => Vec::new(),
    };
    if has_followers {
        for (k, (t, g)) in graphs.iter().enumerate() {
            let field = if k == 0 {
                "graph".to_string()
            } else {
                format!("graph.schedule[{}]", k - 1)
            };
            spanning_tree(g, *t, &field, agents, leader)?;
        }
    }
    Ok(graphs)
}

/// The graph from t = 0 and each scheduled one, switch times increasing.
fn graph_schedule(
    g: &schema::GraphSection,
    cx: &GraphContext,
) -> Result<Vec<(f64, Digraph)>, ScenarioError> {
    let mut graphs = Vec::with_capacity(1 + g.schedule.len());
    graphs.push((
        0.0,
        build_graph(&g.edges, &g.adjacency, &g.generate, cx, "graph")?,
    ));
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
        graphs.push((
            s.t,
            build_graph(&s.edges, &s.adjacency, &s.generate, cx, &p)?,
        ));
    }
    Ok(graphs)
}

/// What building a graph needs from the agents.
struct GraphContext<'a> {
    ids: &'a AgentIds,
    agents: &'a [AgentSpec],
    leader: Option<usize>,
    limits: &'a Limits,
    /// Edges of the graphs built so far (the budget counts every graph).
    edges: std::cell::Cell<f64>,
}

impl GraphContext<'_> {
    /// Adds `more` edges to the count, checked against the edge budget.
    fn add_edges(&self, more: f64, field: &str, what: &str) -> Result<(), ScenarioError> {
        let total = self.edges.get() + more;
        self.edges.set(total);
        budget(
            self.limits,
            Limit::Edges,
            total,
            field,
            what,
            "the graph (fewer or sparser generators)",
        )
    }

    /// `agent `id`` of agent `i`, for messages.
    fn name(&self, i: usize) -> String {
        self.agents
            .get(i)
            .map_or_else(|| format!("agent {i}"), |a| format!("`{}`", a.id))
    }

    /// A graph error with agents named by id.
    fn graph_error(&self, e: crate::graph::GraphError) -> String {
        use crate::graph::GraphError as E;
        match e {
            E::SelfLoop { agent } => format!(
                "edge {} -> {} is a self loop; agents do not receive from themselves",
                self.name(agent),
                self.name(agent)
            ),
            E::InvalidWeight { from, to, weight } => format!(
                "edge {} -> {} has weight {}; weights must be finite and non-negative",
                self.name(from),
                self.name(to),
                num(weight)
            ),
            E::DuplicateEdge { from, to } => format!(
                "edge {} -> {} is given more than once",
                self.name(from),
                self.name(to)
            ),
            E::NonZeroDiagonal { row, value } => format!(
                "adjacency row {row} (agent {}) has {} on the diagonal; it must be 0 (no self loops)",
                self.name(row),
                num(value)
            ),
            E::InvalidEntry { row, col, value } => format!(
                "matrix entry ({row}, {col}) = {} gives edge {} -> {} a weight that is negative or not finite",
                num(value),
                self.name(col),
                self.name(row)
            ),
            other => other.to_string(),
        }
    }
}

/// An id (or any user string) quoted for a message: escaped onto one line
/// and shortened.
fn quoted(s: &str) -> String {
    format!("`{}`", excerpt(&s.escape_debug().to_string(), 40))
}

/// One graph at path `field`: `edges` and/or `generate`, or `adjacency`.
fn build_graph(
    edges: &Option<Vec<schema::EdgeSection>>,
    adjacency: &Option<Vec<Vec<f64>>>,
    generate: &Option<Generators>,
    cx: &GraphContext,
    field: &str,
) -> Result<Digraph, ScenarioError> {
    let n = cx.ids.len();
    match (edges, adjacency, generate) {
        (Some(_), Some(_), _) => Err(ScenarioError::field(
            field,
            "give either `edges` or `adjacency`, not both",
        )),
        (None, Some(_), Some(_)) => Err(ScenarioError::field(
            field,
            "`generate` combines with `edges`, not with `adjacency`",
        )),
        (None, None, None) => Err(ScenarioError::field(field, "needs `edges` or `adjacency`")),
        (None, Some(rows), None) => {
            if rows.len() != n {
                return Err(ScenarioError::field(
                    format!("{field}.adjacency"),
                    format!("must be {n}×{n} for {n} agents, got {} rows", rows.len()),
                ));
            }
            let g = Digraph::from_adjacency(rows).map_err(|e| {
                ScenarioError::field(format!("{field}.adjacency"), cx.graph_error(e))
            })?;
            cx.add_edges(
                g.edge_count() as f64,
                &format!("{field}.adjacency"),
                "the graphs",
            )?;
            Ok(g)
        }
        (list, None, generator) => {
            let find = |id: &str, f: String| {
                cx.ids
                    .get(id)
                    .ok_or_else(|| ScenarioError::field(f, format!("unknown agent {}", quoted(id))))
            };
            // The edges asked for, before any is made.
            let written = list.as_ref().map_or(0, Vec::len) as f64;
            let generated: f64 = generator
                .iter()
                .flat_map(|g| &g.0)
                .map(|g| g.max_edges(n))
                .sum();
            cx.add_edges(
                written + generated,
                &format!(
                    "{field}.{}",
                    if generated > 0.0 { "generate" } else { "edges" }
                ),
                &format!("the graphs ({} agents)", n),
            )?;
            // Generated edges first; a written edge between the same two
            // agents then sets that edge's weight.
            let mut triples = Vec::new();
            let mut seen = std::collections::HashSet::new();
            let many = generator.as_ref().is_some_and(|g| g.0.len() > 1);
            for (k, generator) in generator.iter().flat_map(|g| &g.0).enumerate() {
                let positions: Option<Vec<[f64; 3]>> = match generator {
                    Generator::Nearest { by, .. } => Some(
                        cx.agents
                            .iter()
                            .map(|a| match by {
                                NearBy::Initial => [a.initial[0], a.initial[1], -a.initial[2]],
                                NearBy::Formation => {
                                    let r = a.offsets.eval(0.0, 0.0);
                                    [r[0], r[1], r[2]]
                                }
                            })
                            .collect(),
                    ),
                    _ => None,
                };
                let made = generator
                    .edges(n, cx.leader, positions.as_deref())
                    .map_err(|e| {
                        let f = if many {
                            format!("{field}.generate[{k}]")
                        } else {
                            format!("{field}.generate")
                        };
                        ScenarioError::field(f, e.to_string())
                    })?;
                // An edge an earlier generator made is kept once.
                triples.extend(
                    made.into_iter()
                        .filter(|&(from, to, _)| seen.insert((from, to))),
                );
            }
            let generated: HashMap<(usize, usize), usize> = triples
                .iter()
                .enumerate()
                .map(|(k, &(from, to, _))| ((from, to), k))
                .collect();
            for (k, e) in list.as_deref().unwrap_or_default().iter().enumerate() {
                let from = find(&e.from, format!("{field}.edges[{k}].from"))?;
                let to = find(&e.to, format!("{field}.edges[{k}].to"))?;
                let w = e.weight.unwrap_or(EdgeSection::DEFAULT_WEIGHT);
                match generated.get(&(from, to)) {
                    Some(&g) => triples[g].2 = w,
                    None => triples.push((from, to, w)),
                }
            }
            Digraph::from_edges(n, &triples)
                .map_err(|e| ScenarioError::field(format!("{field}.edges"), cx.graph_error(e)))
        }
    }
}

/// The graph active from `t` (at path `field`) lets consensus form: every
/// follower hears from the leader, or, without one, some agent reaches all.
fn spanning_tree(
    g: &Digraph,
    t: f64,
    field: &str,
    agents: &[AgentSpec],
    leader: Option<usize>,
) -> Result<(), ScenarioError> {
    match leader {
        Some(l) => {
            let missing: Vec<&str> = g
                .unreachable_from(l)
                .into_iter()
                .filter(|&i| agents[i].role == Role::Follower)
                .map(|i| agents[i].id.as_str())
                .collect();
            if !missing.is_empty() {
                const SHOWN: usize = 10;
                let more = missing.len().saturating_sub(SHOWN);
                let mut missing = missing[..missing.len().min(SHOWN)].join(", ");
                if more > 0 {
                    missing += &format!(" and {more} more");
                }
                return Err(ScenarioError::field(
                    field,
                    format!(
                        "no directed spanning tree from the leader `{}` at t = {t}: follower(s) {} receive nothing from it",
                        agents[l].id, missing
                    ),
                ));
            }
        }
        None => {
            if g.spanning_tree_roots().is_empty() {
                return Err(ScenarioError::field(
                    field,
                    format!(
                        "leaderless graph at t = {t} has no directed spanning tree: consensus is impossible: {}",
                        disagreeing(g, agents)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The agents that cannot agree in a leaderless graph without a spanning
/// tree: the source components of its condensation (groups that hear from
/// no one outside themselves), each named by up to a few ids.
fn disagreeing(g: &Digraph, agents: &[AgentSpec]) -> String {
    const GROUPS: usize = 4;
    const IDS: usize = 5;
    let (comp, count) = g.strongly_connected_components();
    let mut has_input = vec![false; count];
    for (j, i, _) in g.edges() {
        if comp[i] != comp[j] {
            has_input[comp[i]] = true;
        }
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); count];
    for (i, &c) in comp.iter().enumerate() {
        if !has_input[c] {
            members[c].push(i);
        }
    }
    // In file order of their first agents.
    let mut sources: Vec<&Vec<usize>> = members.iter().filter(|m| !m.is_empty()).collect();
    sources.sort_by_key(|m| m[0]);
    let shown: Vec<String> = sources
        .iter()
        .take(GROUPS)
        .map(|m| {
            let mut s = m
                .iter()
                .take(IDS)
                .map(|&i| agents[i].id.as_str())
                .collect::<Vec<_>>()
                .join(", ");
            if m.len() > IDS {
                s += &format!(" and {} more", m.len() - IDS);
            }
            format!("{{{s}}}")
        })
        .collect();
    let more = sources.len().saturating_sub(GROUPS);
    format!(
        "{} groups hear from no one outside themselves and cannot agree: {}{} (add an edge from one to the others)",
        sources.len(),
        shown.join(", "),
        if more > 0 {
            format!(" and {more} more groups")
        } else {
            String::new()
        }
    )
}

/// `[formation]`: frame and law of the offsets.
fn formation(f: Option<&schema::FormationSection>) -> (FormationFrame, FormationLaw) {
    let f = f.cloned().unwrap_or_default();
    (f.frame.unwrap_or_default(), f.law.unwrap_or_default())
}

/// `[metrics]`: OPI weights for the team's pairs, settle time, consensus tolerance.
fn metrics(
    ms: Option<&schema::MetricsSection>,
    agents: &[AgentSpec],
    leader: Option<usize>,
    graphs: &[(f64, Digraph)],
    t_final: f64,
    limits: &Limits,
) -> Result<MetricsSettings, ScenarioError> {
    use crate::metrics::PairMode;
    let ms = ms.cloned().unwrap_or_default();
    let roles: Vec<Role> = agents.iter().map(|a| a.role).collect();
    let team = crate::metrics::team_of(leader, &roles);
    let pairs = PairMode::resolve(ms.pairs, team.len())
        .map_err(|e| ScenarioError::field("metrics.pairs", e))?;
    let edges: Vec<(usize, usize)> = match pairs {
        PairMode::Edges => graphs
            .iter()
            .flat_map(|(_, g)| g.edges().map(|(j, i, _)| (j, i)))
            .collect(),
        _ => Vec::new(),
    };
    let pair_count = crate::metrics::pair_count(pairs, &team, agents.len(), &edges);
    budget(
        limits,
        Limit::Pairs,
        pair_count as f64,
        "metrics.pairs",
        "the pair metrics",
        "metrics.pairs (\"leader\" or \"edges\")",
    )?;
    if let Some(w) = &ms.opi {
        w.validate(pair_count)
            .map_err(|e| ScenarioError::field("metrics.opi", e.to_string()))?;
    }
    let separation_radius = match ms.separation_radius {
        None => {
            Some(2.0 * agents.iter().map(|a| a.vehicle.l).fold(0.0, f64::max)).filter(|r| *r > 0.0)
        }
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
    Ok(MetricsSettings {
        consensus_fraction: positive(
            "metrics.consensus_fraction",
            ms.consensus_fraction
                .unwrap_or(MetricsSection::DEFAULT_CONSENSUS_FRACTION),
        )?,
        consensus_floor: positive(
            "metrics.consensus_floor",
            ms.consensus_floor
                .unwrap_or(MetricsSection::DEFAULT_CONSENSUS_FLOOR),
        )?,
        settle_time: ms
            .settle_time
            .unwrap_or(MetricsSection::DEFAULT_SETTLE_FRACTION * t_final),
        opi: ms.opi.unwrap_or_default(),
        pairs,
        edges,
        separation_radius,
    })
}
