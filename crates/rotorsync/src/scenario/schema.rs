//! The scenario file schema (TOML), exactly as a user writes it.
//!
//! Every table rejects unknown keys. Values are checked for meaning in
//! `scenario::validate`; here only shapes and types are fixed. The defaults
//! of the file-level keys are the `DEFAULT_*` constants next to their tables
//! (the paper's parameters default to the structs' own `Default`s); see
//! `docs/scenario.md` for every key with units and defaults, which a test
//! checks against these.

#[cfg(doc)]
use crate::integrate::Dopri5Settings;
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
    /// Groups of agents from one template, after `agents`, in order.
    #[serde(default)]
    pub groups: Vec<GroupSection>,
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
    /// The air every agent flies in: mean wind, turbulence.
    pub wind: Option<WindSection>,
    /// What every agent measures of itself.
    pub sensors: Option<SensorsSection>,
    /// The network between agents (none: exact, instantaneous links).
    pub network: Option<crate::network::NetworkSection>,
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
    /// Trace sampling period [s] (default [`Self::DEFAULT_RECORD_EVERY`], at least `dt`).
    pub record_every: Option<f64>,
    /// Control period [s], a multiple of `dt` (default `dt`).
    pub control_period: Option<f64>,
    /// Dormand–Prince relative tolerance (default: [`Dopri5Settings::default`]).
    pub rtol: Option<f64>,
    /// Dormand–Prince absolute tolerance (default: [`Dopri5Settings::default`]).
    pub atol: Option<f64>,
    /// Divergence bounds.
    #[serde(default)]
    pub bounds: BoundsSection,
    /// Seed of the run's random streams (network, sensors, turbulence;
    /// default [`Self::DEFAULT_SEED`]). Generated layouts and graphs keep their own `seed`.
    pub seed: Option<u64>,
}

impl SimSection {
    /// Default trace period `record_every` [s].
    pub const DEFAULT_RECORD_EVERY: f64 = 0.01;
    /// Default `seed` of the run's random streams.
    pub const DEFAULT_SEED: u64 = 0;
}

/// `[sim.bounds]`: beyond these a run is declared diverged.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundsSection {
    /// Largest |x|, |y|, |z| [m] (default [`Self::DEFAULT_MAX_POSITION`]).
    pub max_position: Option<f64>,
    /// Largest |u|, |v|, |w| [m/s] (default [`Self::DEFAULT_MAX_SPEED`]).
    pub max_speed: Option<f64>,
    /// Largest |p|, |q|, |r| [rad/s] (default [`Self::DEFAULT_MAX_RATE`]).
    pub max_rate: Option<f64>,
    /// Largest |θ| [deg] before the Euler kinematics are declared singular
    /// (default [`Self::DEFAULT_MAX_TILT_DEG`]).
    pub max_tilt_deg: Option<f64>,
}

impl BoundsSection {
    /// Default `max_position` [m].
    pub const DEFAULT_MAX_POSITION: f64 = 1e5;
    /// Default `max_speed` [m/s].
    pub const DEFAULT_MAX_SPEED: f64 = 1e3;
    /// Default `max_rate` [rad/s].
    pub const DEFAULT_MAX_RATE: f64 = 1e4;
    /// Default `max_tilt_deg` [deg].
    pub const DEFAULT_MAX_TILT_DEG: f64 = 89.0;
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
    /// Linear drag per body axis [N·s/m].
    pub drag_linear: Option<Axes>,
    /// Quadratic drag per body axis [N·s²/m²].
    pub drag_quadratic: Option<Axes>,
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
    /// This agent's air, key by key over the file's `[wind]`.
    pub wind: Option<WindSection>,
    /// This agent's sensors, quantity by quantity over the file's `[sensors]`.
    pub sensors: Option<SensorsSection>,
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
    /// Weight ϖ (default [`Self::DEFAULT_WEIGHT`]).
    pub weight: Option<f64>,
}

impl EdgeSection {
    /// Default edge `weight`.
    pub const DEFAULT_WEIGHT: f64 = 1.0;
}

/// `[[groups]]`: `count` agents from one template.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupSection {
    /// Number of agents (1 ..= [`Self::MAX_COUNT`]).
    pub count: usize,
    /// Id pattern: `{i}` is replaced by the member's number.
    pub id: String,
    /// Number of the first member (default [`Self::DEFAULT_FIRST`]).
    pub first: Option<usize>,
    /// Role of every member (default: from the controller kind).
    pub role: Option<Role>,
    /// Vehicle parameters over the file's `[vehicle]`.
    #[serde(default)]
    pub vehicle: VehicleOverrides,
    /// Controller of every member (`kind` and parameters).
    pub controller: Option<toml::Table>,
    /// Initial positions `[x, y, altitude]`.
    pub initial: crate::formation::layout::Layout,
    /// Initial yaw ψ of every member [rad] (default 0).
    pub psi: Option<f64>,
    /// Formation offsets ρ_x, ρ_y, ρ_h (ρ_ψ = 0); none: all zero.
    pub formation: Option<crate::formation::layout::Layout>,
    /// Every member's air, key by key over the file's `[wind]`.
    pub wind: Option<WindSection>,
    /// Every member's sensors, quantity by quantity over the file's `[sensors]`.
    pub sensors: Option<SensorsSection>,
}

impl GroupSection {
    /// Default `first`.
    pub const DEFAULT_FIRST: usize = 1;
    /// Largest `count`.
    pub const MAX_COUNT: usize = 1_000_000;
}

/// `[graph]`: edges (written and/or generated) or an adjacency matrix,
/// optionally switching in time.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSection {
    /// Edge list.
    pub edges: Option<Vec<EdgeSection>>,
    /// Generated edges (one generator or several), combined with `edges`.
    pub generate: Option<crate::graph::generate::Generators>,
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
    /// Generated edges (one generator or several), combined with `edges`.
    pub generate: Option<crate::graph::generate::Generators>,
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
    /// Consensus tolerance as a fraction of the initial spread (default
    /// [`Self::DEFAULT_CONSENSUS_FRACTION`]).
    pub consensus_fraction: Option<f64>,
    /// Absolute floor of the consensus tolerance [m or rad] (default
    /// [`Self::DEFAULT_CONSENSUS_FLOOR`]).
    pub consensus_floor: Option<f64>,
    /// Time after which the formation error is measured [s] (default
    /// [`Self::DEFAULT_SETTLE_FRACTION`] × `t_final`).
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

impl MetricsSection {
    /// Default `consensus_fraction`.
    pub const DEFAULT_CONSENSUS_FRACTION: f64 = 0.05;
    /// Default `consensus_floor` [m or rad].
    pub const DEFAULT_CONSENSUS_FLOOR: f64 = 1e-3;
    /// Default `settle_time` as a fraction of `t_final`.
    pub const DEFAULT_SETTLE_FRACTION: f64 = 0.2;
}

/// Three per-axis values, written as one number (the same on every axis)
/// or an array of three.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axes(pub [f64; 3]);

impl<'de> Deserialize<'de> for Axes {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Axes;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an array of 3 numbers")
            }
            fn visit_f64<E: serde::de::Error>(self, x: f64) -> Result<Axes, E> {
                Ok(Axes([x; 3]))
            }
            fn visit_i64<E: serde::de::Error>(self, x: i64) -> Result<Axes, E> {
                Ok(Axes([x as f64; 3]))
            }
            fn visit_u64<E: serde::de::Error>(self, x: u64) -> Result<Axes, E> {
                Ok(Axes([x as f64; 3]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Axes, A::Error> {
                let mut out = [0.0; 3];
                for (k, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(k, &self))?;
                }
                if seq.next_element::<f64>()?.is_some() {
                    return Err(serde::de::Error::invalid_length(4, &self));
                }
                Ok(Axes(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[wind]`, or an agent's / a group's `wind = { … }` (key by key over the
/// file's): the mean wind and Dryden turbulence (`model::turbulence`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSection {
    /// Mean wind `[x, y, z]`, inertial frame (z down) [m/s] (default 0).
    pub mean: Option<[f64; 3]>,
    /// Wind speed at 20 ft, W20 [m/s]: σ_w = 0.1·W20 (default 0: no turbulence).
    pub w20: Option<f64>,
    /// The gust model (default and only: `"dryden"`).
    pub model: Option<crate::model::turbulence::GustModel>,
    /// Fixed airspeed of the forming filters [m/s] (default: the agent's
    /// speed relative to the mean wind).
    pub airspeed: Option<f64>,
    /// Least airspeed of the forming filters [m/s] (default
    /// [`Self::DEFAULT_MIN_AIRSPEED`]).
    pub min_airspeed: Option<f64>,
}

impl WindSection {
    /// Default `min_airspeed` [m/s].
    pub const DEFAULT_MIN_AIRSPEED: f64 = 1.0;

    /// `self`'s keys over `base`'s.
    pub fn over(&self, base: &WindSection) -> WindSection {
        WindSection {
            mean: self.mean.or(base.mean),
            w20: self.w20.or(base.w20),
            model: self.model.or(base.model),
            airspeed: self.airspeed.or(base.airspeed),
            min_airspeed: self.min_airspeed.or(base.min_airspeed),
        }
    }
}

/// `[sensors]`, or an agent's / a group's `sensors = { … }` (quantity by
/// quantity over the file's): one entry per measured quantity
/// (`model::sensors`); a quantity without one is read exactly.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsSection {
    /// Inertial position `[x y z]`.
    pub position: Option<SensorEntry>,
    /// Inertial velocity `[ẋ ẏ ż]`.
    pub velocity: Option<SensorEntry>,
    /// Euler angles `[φ θ ψ]`.
    pub attitude: Option<SensorEntry>,
    /// Body rates `[p q r]`.
    pub rates: Option<SensorEntry>,
}

impl SensorsSection {
    /// The entries in the order of `model::sensors::Quantity::ALL`.
    pub fn entries(&self) -> [&Option<SensorEntry>; 4] {
        [&self.position, &self.velocity, &self.attitude, &self.rates]
    }
}

/// One sensor: a preset's name, or a table.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorEntry {
    /// `position = "gps"`.
    Preset(crate::model::sensors::Preset),
    /// `position = { preset = "gps", sigma = 0.5 }`.
    Table(SensorTable),
}

impl<'de> Deserialize<'de> for SensorEntry {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::IntoDeserializer;
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = SensorEntry;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a preset (\"gps\", \"imu\", \"exact\") or a table")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SensorEntry, E> {
                let d: serde::de::value::StrDeserializer<'_, E> = v.into_deserializer();
                crate::model::sensors::Preset::deserialize(d).map(SensorEntry::Preset)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<SensorEntry, A::Error> {
                SensorTable::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(SensorEntry::Table)
            }
        }
        d.deserialize_any(V)
    }
}

/// A sensor's table: a preset's values (none: σ = 0, σ_b = 0, every
/// step), then the keys given.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorTable {
    /// The preset the other keys change.
    pub preset: Option<crate::model::sensors::Preset>,
    /// White-noise standard deviation per axis.
    pub sigma: Option<Axes>,
    /// Bias random walk per axis [unit/√s].
    pub bias_walk: Option<Axes>,
    /// Sample period [s], a whole multiple of dt.
    pub period: Option<f64>,
}
