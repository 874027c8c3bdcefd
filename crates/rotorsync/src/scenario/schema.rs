//! The scenario file schema (TOML), exactly as a user writes it.
//!
//! Every table rejects unknown keys. Values are checked for meaning in
//! [`super::validate`]; here only shapes and types are fixed. See
//! `docs/scenario.md` for every key with units and defaults.

use crate::signal::Formula;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The whole file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Optional name (defaults to the file stem).
    pub name: Option<String>,
    /// Free text shown by `check` and the report.
    pub description: Option<String>,
    /// Time base and integrator.
    pub sim: SimSection,
    /// Vehicle defaults for every agent (Table 2 where absent).
    #[serde(default)]
    pub vehicle: VehicleOverrides,
    /// The agents, in order.
    #[serde(default)]
    pub agents: Vec<AgentSection>,
    /// Exogenous disturbances.
    #[serde(default)]
    pub disturbances: Vec<DisturbanceSection>,
    /// Communication graph (needed when there are followers).
    pub graph: Option<GraphSection>,
    /// Consensus gains shared by all followers (Table 7 where absent).
    pub consensus: Option<toml::Table>,
    /// Formation frame.
    pub formation: Option<FormationSection>,
    /// Metric settings.
    pub metrics: Option<MetricsSection>,
}

/// `[sim]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Integration step [s].
    pub dt: f64,
    /// Final time [s].
    pub t_final: f64,
    /// `"rk4"` (default) or `"dopri5"`.
    #[serde(default)]
    pub integrator: crate::integrate::IntegratorKind,
    /// Trace sampling period [s] (default 0.01 s, at least `dt`).
    pub record_every: Option<f64>,
    /// Control period [s], a multiple of `dt` (default `dt`).
    pub control_period: Option<f64>,
    /// Dormand–Prince relative tolerance (default 1e-8).
    pub rtol: Option<f64>,
    /// Dormand–Prince absolute tolerance (default 1e-10).
    pub atol: Option<f64>,
    /// Divergence bounds.
    #[serde(default)]
    pub bounds: BoundsSection,
}

/// `[sim.bounds]`: beyond these a run is declared diverged.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundsSection {
    /// Largest |x|, |y|, |z| [m] (default 1e5).
    pub max_position: Option<f64>,
    /// Largest |u|, |v|, |w| [m/s] (default 1e3).
    pub max_speed: Option<f64>,
    /// Largest |p|, |q|, |r| [rad/s] (default 1e4).
    pub max_rate: Option<f64>,
    /// Largest |θ| [deg] before the Euler kinematics are declared singular (default 89).
    pub max_tilt_deg: Option<f64>,
}

/// `[vehicle]` or an agent's `vehicle = { … }`: every field optional.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct VehicleOverrides {
    /// Mass [kg].
    pub m: Option<f64>,
    /// Gravity [m/s²].
    pub g: Option<f64>,
    /// I_xx [kg·m²].
    pub Ixx: Option<f64>,
    /// I_yy [kg·m²].
    pub Iyy: Option<f64>,
    /// I_zz [kg·m²].
    pub Izz: Option<f64>,
    /// Thrust coefficient [N·s²].
    pub b: Option<f64>,
    /// Drag coefficient [N·m·s²].
    pub d: Option<f64>,
    /// Arm length [m].
    pub l: Option<f64>,
    /// Rotor inertia [kg·m²] (gyroscopic moments when > 0).
    pub Jp: Option<f64>,
    /// Rotor speed lower limit [rad/s].
    pub omega_min: Option<f64>,
    /// Rotor speed upper limit [rad/s].
    pub omega_max: Option<f64>,
    /// Motor time constant [s].
    pub motor_tau: Option<f64>,
}

/// Role of an agent in the team.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The leader (at most one).
    Leader,
    /// A follower driven by the consensus laws.
    Follower,
    /// An agent outside the team (open-loop flight, model checks).
    Solo,
}

/// `[[agents]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSection {
    /// Unique id, used in trace columns and graph edges.
    pub id: String,
    /// Role (default: from the controller kind).
    pub role: Option<Role>,
    /// Initial states by name; the rest are zero. `altitude` sets z = −altitude.
    #[serde(default)]
    pub initial: BTreeMap<String, f64>,
    /// Per-agent vehicle overrides.
    #[serde(default)]
    pub vehicle: VehicleOverrides,
    /// The controller.
    pub controller: Option<toml::Table>,
    /// Formation offsets ρ of this agent.
    pub formation: Option<OffsetSection>,
}

/// An agent's formation offsets ρ (numbers or formulas of t).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetSection {
    /// ρ_x [m].
    pub x: Option<Formula>,
    /// ρ_y [m].
    pub y: Option<Formula>,
    /// ρ of altitude [m] (up-positive).
    pub altitude: Option<Formula>,
    /// ρ_ψ [rad].
    pub psi: Option<Formula>,
}

/// `[[disturbances]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSection {
    /// Agent id.
    pub agent: String,
    /// One of f_wx f_wy f_wz tau_wx tau_wy tau_wz.
    pub quantity: crate::model::wind::WindQuantity,
    /// `"step"` or `"pulse"`.
    pub shape: crate::model::wind::WindShape,
    /// Start time [s].
    pub start: f64,
    /// Pulse width [s] (pulses only).
    pub width: Option<f64>,
    /// Amplitude [N] or [N·m].
    pub amplitude: f64,
}

/// One directed edge: `to` receives from `from`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeSection {
    /// Sending agent id.
    pub from: String,
    /// Receiving agent id.
    pub to: String,
    /// Weight ϖ (default 1).
    pub weight: Option<f64>,
}

/// `[graph]`: edges or an adjacency matrix, optionally switching in time.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSection {
    /// Edge list.
    pub edges: Option<Vec<EdgeSection>>,
    /// Adjacency matrix a_ij (row i lists what agent i receives), agents in file order.
    pub adjacency: Option<Vec<Vec<f64>>>,
    /// Switching topology: graphs that take over at given times.
    #[serde(default)]
    pub schedule: Vec<GraphSwitch>,
}

/// `[[graph.schedule]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSwitch {
    /// Time [s] from which this graph is active.
    pub t: f64,
    /// Edge list.
    pub edges: Option<Vec<EdgeSection>>,
    /// Adjacency matrix.
    pub adjacency: Option<Vec<Vec<f64>>>,
}

/// `[formation]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    /// Frame of the x–y offsets: `"inertial"` (default) or a leader frame.
    pub frame: Option<crate::formation::FormationFrame>,
    /// `"intended"` (default, PAPER-NOTES) or `"printed"` (Eq. 26 literally: ρ vanishes).
    pub law: Option<crate::formation::FormationLaw>,
}

/// `[metrics]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsSection {
    /// Consensus tolerance as a fraction of the initial spread (default 0.05).
    pub consensus_fraction: Option<f64>,
    /// Absolute floor of the consensus tolerance [m or rad] (default 1e-3).
    pub consensus_floor: Option<f64>,
    /// Time after which the formation error is measured [s] (default 20 % of t_final).
    pub settle_time: Option<f64>,
    /// OPI weights of Eq. (33).
    pub opi: Option<crate::metrics::opi::OpiWeights>,
    /// Pairs of the pair integrals and the OPI: "all", "edges" or "leader"
    /// (default "all" up to 32 team agents, "leader" beyond).
    pub pairs: Option<crate::metrics::PairMode>,
    /// Close-approach radius of the separation metric [m] (default 2·l, the
    /// largest arm length of the agents' vehicles; 0 turns the count off).
    pub separation_radius: Option<f64>,
}
