//! `[network]` in a scenario file: the schema as a user writes it
//! ([`NetworkSection`]) and its validation into a [`NetworkSpec`], with
//! every error naming its field (`network.latency.sd`,
//! `network.links[1].to`, …).

use super::dist::{Latency, Loss};
use crate::graph::Digraph;
use crate::scenario::{AgentSpec, ScenarioError, SimSettings, from_value};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// How the delays enter the consensus terms (`[network] delay_model`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DelayModel {
    /// Each agent's own state is current; its in-neighbours' states are the
    /// messages it holds: Σⱼ aᵢⱼ[(qⱼ(t − τᵢⱼ) − ρⱼ) − (qᵢ(t) − ρᵢ)].
    #[default]
    Neighbours,
    /// The whole consensus term is delayed: the own state in it is what the
    /// agent itself broadcast, received back over a loopback link with the
    /// network's latency (no loss, no range, no failures):
    /// Σⱼ aᵢⱼ[(qⱼ(t − τᵢⱼ) − ρⱼ) − (qᵢ(t − τᵢᵢ) − ρᵢ)]. With a constant
    /// latency τ (a multiple of the control period) and a broadcast every
    /// control period that is exactly the classical x_i(t − τ) − x_j(t − τ).
    Uniform,
}

/// `[network]`: the links between agents. Every key optional; without the
/// table the network is the paper's ideal one (exact, instantaneous).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSection {
    /// `"neighbours"` (default) or `"uniform"`.
    pub delay_model: Option<DelayModel>,
    /// Broadcast period of every agent [s], a whole multiple of the control
    /// period (default: the control period).
    pub broadcast_period: Option<f64>,
    /// Phase of every agent's broadcasts [s] (a multiple of the control
    /// period below `broadcast_period`), or `"random"` (default 0).
    pub phase: Option<toml::Value>,
    /// Largest extra delay of each broadcast [s], uniform in [0, jitter]
    /// (default 0).
    pub jitter: Option<f64>,
    /// Latency of every link: a number [s] or a distribution table
    /// (default 0).
    pub latency: Option<toml::Value>,
    /// Loss of every link: a probability or a model table (default 0).
    pub loss: Option<toml::Value>,
    /// No delivery beyond this distance at send time [m] (default: none).
    pub range: Option<f64>,
    /// Receivers extrapolate what they hold with its velocity, q + q̇·age
    /// (default false).
    pub extrapolate: Option<bool>,
    /// A held message older than this [s] is not used: its edge counts
    /// with weight 0 until a newer one arrives (default: held forever).
    pub max_age: Option<f64>,
    /// Event-triggered broadcasting (default: periodic).
    pub trigger: Option<TriggerSection>,
    /// Per-link overrides.
    #[serde(default)]
    pub links: Vec<LinkSection>,
    /// Per-agent overrides of the broadcasting.
    #[serde(default)]
    pub agents: Vec<AgentNetSection>,
    /// Scheduled link failures.
    #[serde(default)]
    pub failures: Vec<FailureSection>,
}

impl NetworkSection {
    /// Default `phase` [s].
    pub const DEFAULT_PHASE: f64 = 0.0;
    /// Default `jitter` [s].
    pub const DEFAULT_JITTER: f64 = 0.0;
    /// Default `latency` [s] (constant).
    pub const DEFAULT_LATENCY: f64 = 0.0;
    /// Default `loss` (Bernoulli probability).
    pub const DEFAULT_LOSS: f64 = 0.0;
    /// Default `extrapolate`.
    pub const DEFAULT_EXTRAPOLATE: bool = false;
}

/// `trigger = { … }`: event-triggered broadcasting.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriggerSection {
    /// A number (every channel, m or rad) or `{ x, y, altitude, psi }`.
    pub threshold: toml::Value,
    /// Least time between two broadcasts of an agent [s] (default
    /// [`Self::DEFAULT_MIN_INTERVAL`]).
    pub min_interval: Option<f64>,
    /// Most time between two broadcasts [s]: a heartbeat (default: none).
    pub max_interval: Option<f64>,
}

impl TriggerSection {
    /// Default `min_interval` [s].
    pub const DEFAULT_MIN_INTERVAL: f64 = 0.0;
}

/// `threshold = { … }` per channel.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdTable {
    x: Option<f64>,
    y: Option<f64>,
    altitude: Option<f64>,
    psi: Option<f64>,
}

/// `[[network.links]]`: one link's own latency, loss or range.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSection {
    /// Sending agent id.
    pub from: String,
    /// Receiving agent id.
    pub to: String,
    /// Latency of this link (as `[network] latency`).
    pub latency: Option<toml::Value>,
    /// Loss of this link (as `[network] loss`).
    pub loss: Option<toml::Value>,
    /// Range of this link [m].
    pub range: Option<f64>,
}

/// `[[network.agents]]`: one agent's own broadcasting.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentNetSection {
    /// Agent id.
    pub id: String,
    /// Its broadcast period [s].
    pub broadcast_period: Option<f64>,
    /// Its phase [s] or `"random"`.
    pub phase: Option<toml::Value>,
    /// Its jitter [s].
    pub jitter: Option<f64>,
    /// Its trigger table, or `false` for periodic broadcasting.
    pub trigger: Option<toml::Value>,
}

/// `[[network.failures]]`: links down over a time window.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureSection {
    /// Sending agent id (absent: every link into `to`).
    pub from: Option<String>,
    /// Receiving agent id (absent: every link from `from`).
    pub to: Option<String>,
    /// Start of the failure [s].
    pub t_start: f64,
    /// End of the failure [s] (default: the end of the run).
    pub t_end: Option<f64>,
}

/// Tables of the latency distributions (`dist = "…"`).
#[derive(Deserialize)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
enum LatencyTable {
    Constant {
        value: f64,
    },
    Uniform {
        min: f64,
        max: f64,
    },
    Normal {
        mean: f64,
        sd: f64,
        min: Option<f64>,
        max: f64,
    },
    Exponential {
        shift: Option<f64>,
        mean: f64,
        max: f64,
    },
}

/// Tables of the loss models (`model = "…"`).
#[derive(Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
enum LossTable {
    Bernoulli {
        p: f64,
    },
    GilbertElliott {
        p_gb: f64,
        p_bg: f64,
        loss_good: Option<f64>,
        loss_bad: Option<f64>,
    },
}

/// When an agent broadcasts within its period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// At control instants k with k ≡ phase (mod period).
    Fixed(u64),
    /// A phase drawn per agent from its own stream.
    Random,
}

/// Event-triggered broadcasting, validated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trigger {
    /// Per channel x, y, altitude, ψ: a broadcast instant sends when
    /// |qc − qc,sent| exceeds it in some channel (∞: never by this channel).
    pub threshold: [f64; 4],
    /// Least control periods between two broadcasts.
    pub min_interval: u64,
    /// Most control periods between two broadcasts (heartbeat).
    pub max_interval: Option<u64>,
}

/// One agent's broadcasting, validated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentNet {
    /// Broadcast period in control periods (≥ 1).
    pub period: u64,
    /// Phase in control periods.
    pub phase: Phase,
    /// Largest extra delay of a broadcast [s].
    pub jitter: f64,
    /// Event trigger (`None`: periodic).
    pub trigger: Option<Trigger>,
}

/// One directed link j → i of some graph of the schedule, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSpec {
    /// Sender j.
    pub from: usize,
    /// Receiver i.
    pub to: usize,
    /// Latency.
    pub latency: Latency,
    /// Loss model.
    pub loss: Loss,
    /// Range [m] (`None`: unlimited).
    pub range: Option<f64>,
    /// Failure windows `[start, end)` in steps: messages sent in them are
    /// not delivered.
    pub failures: Vec<(u64, u64)>,
}

/// A validated `[network]`.
#[derive(Clone, Debug, PartialEq)]
pub struct NetworkSpec {
    /// Delay model.
    pub delay_model: DelayModel,
    /// Extrapolation with the received velocity.
    pub extrapolate: bool,
    /// Largest usable age of a held message, in steps (`None`: no limit).
    pub max_age: Option<u64>,
    /// Per agent, in scenario order.
    pub agents: Vec<AgentNet>,
    /// Every edge of every graph of the schedule once, sorted by receiver,
    /// then sender (the graphs' CSR order).
    pub links: Vec<LinkSpec>,
    /// Latency of the loopback links of the `uniform` model (the file-level
    /// `latency`).
    pub self_latency: Latency,
}

impl NetworkSpec {
    /// The index of link `from → to` in [`NetworkSpec::links`].
    pub fn link(&self, from: usize, to: usize) -> Option<usize> {
        self.links
            .binary_search_by(|l| (l.to, l.from).cmp(&(to, from)))
            .ok()
    }
}

fn field_err(field: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::field(field, reason)
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// A finite value ≥ 0.
fn non_negative(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(field_err(
            field,
            format!("must be >= 0 and finite, got {v}"),
        ))
    }
}

/// A finite value > 0.
fn positive(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(field_err(
            field,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

/// A probability.
fn probability(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(field_err(
            field,
            format!("must be a probability in [0, 1], got {v}"),
        ))
    }
}

/// `value` [s] as a whole number of periods `dtc` (within 10⁻⁹ of one).
fn periods(field: &str, value: f64, dtc: f64, what: &str) -> Result<u64, ScenarioError> {
    let n = (value / dtc).round();
    if !(value.is_finite() && n >= 0.0 && (n * dtc - value).abs() <= 1e-9 * value.max(1.0)) {
        return Err(field_err(
            field,
            format!("{what} must be a whole multiple of the control period ({dtc} s), got {value}"),
        ));
    }
    Ok(n as u64)
}

/// A latency: a number [s] or a `dist` table.
fn latency(v: &toml::Value, field: &str) -> Result<Latency, ScenarioError> {
    if let Some(x) = number(v) {
        return Ok(Latency::Constant {
            value: non_negative(field, x)?,
        });
    }
    if !v.is_table() {
        return Err(field_err(
            field,
            "must be a latency in seconds or a table { dist = \"uniform\" | \"normal\" | \"exponential\" | \"constant\", … }",
        ));
    }
    let f = |k: &str| format!("{field}.{k}");
    Ok(match from_value::<LatencyTable>(v.clone(), field)? {
        LatencyTable::Constant { value } => Latency::Constant {
            value: non_negative(&f("value"), value)?,
        },
        LatencyTable::Uniform { min, max } => {
            let min = non_negative(&f("min"), min)?;
            let max = non_negative(&f("max"), max)?;
            if max < min {
                return Err(field_err(
                    &f("max"),
                    format!("must be >= min ({min}), got {max}"),
                ));
            }
            Latency::Uniform { min, max }
        }
        LatencyTable::Normal { mean, sd, min, max } => {
            if !mean.is_finite() {
                return Err(field_err(&f("mean"), format!("must be finite, got {mean}")));
            }
            let sd = positive(&f("sd"), sd)?;
            let min = non_negative(&f("min"), min.unwrap_or(0.0))?;
            let max = non_negative(&f("max"), max)?;
            if max <= min {
                return Err(field_err(
                    &f("max"),
                    format!("must be above min ({min}), got {max}"),
                ));
            }
            let l = Latency::Normal { mean, sd, min, max };
            let kept = l.kept_mass();
            if kept.is_nan() || kept < 1e-6 {
                return Err(field_err(
                    field,
                    format!(
                        "the window [min, max] = [{min}, {max}] keeps {kept:e} of the normal's mass: move it towards the mean"
                    ),
                ));
            }
            l
        }
        LatencyTable::Exponential { shift, mean, max } => {
            let shift = non_negative(&f("shift"), shift.unwrap_or(0.0))?;
            let mean = positive(&f("mean"), mean)?;
            let max = non_negative(&f("max"), max)?;
            if max <= shift {
                return Err(field_err(
                    &f("max"),
                    format!("must be above shift ({shift}), got {max}"),
                ));
            }
            Latency::Exponential { shift, mean, max }
        }
    })
}

/// A loss: a probability or a `model` table.
fn loss(v: &toml::Value, field: &str) -> Result<Loss, ScenarioError> {
    if let Some(p) = number(v) {
        let p = probability(field, p)?;
        return Ok(if p == 0.0 {
            Loss::None
        } else {
            Loss::Bernoulli { p }
        });
    }
    if !v.is_table() {
        return Err(field_err(
            field,
            "must be a probability or a table { model = \"bernoulli\" | \"gilbert_elliott\", … }",
        ));
    }
    let f = |k: &str| format!("{field}.{k}");
    Ok(match from_value::<LossTable>(v.clone(), field)? {
        LossTable::Bernoulli { p } => {
            let p = probability(&f("p"), p)?;
            if p == 0.0 {
                Loss::None
            } else {
                Loss::Bernoulli { p }
            }
        }
        LossTable::GilbertElliott {
            p_gb,
            p_bg,
            loss_good,
            loss_bad,
        } => Loss::GilbertElliott {
            p_gb: probability(&f("p_gb"), p_gb)?,
            p_bg: probability(&f("p_bg"), p_bg)?,
            loss_good: probability(&f("loss_good"), loss_good.unwrap_or(0.0))?,
            loss_bad: probability(&f("loss_bad"), loss_bad.unwrap_or(1.0))?,
        },
    })
}

/// A range [m].
fn range(v: Option<f64>, field: &str) -> Result<Option<f64>, ScenarioError> {
    v.map(|r| positive(field, r)).transpose()
}

/// A phase: seconds (a multiple of `dtc` below the period) or `"random"`.
fn phase(v: &toml::Value, field: &str, period: u64, dtc: f64) -> Result<Phase, ScenarioError> {
    if v.as_str() == Some("random") {
        return Ok(Phase::Random);
    }
    let Some(x) = number(v) else {
        return Err(field_err(field, "must be a time in seconds or \"random\""));
    };
    let k = periods(field, non_negative(field, x)?, dtc, "the phase")?;
    if k >= period {
        return Err(field_err(
            field,
            format!(
                "must be below the broadcast period ({} s), got {x}",
                period as f64 * dtc
            ),
        ));
    }
    Ok(Phase::Fixed(k))
}

/// A trigger table.
fn trigger(t: &TriggerSection, field: &str, dtc: f64) -> Result<Trigger, ScenarioError> {
    let tf = format!("{field}.threshold");
    let mut threshold = [f64::INFINITY; 4];
    if let Some(x) = number(&t.threshold) {
        threshold = [positive(&tf, x)?; 4];
    } else if t.threshold.is_table() {
        let tt: ThresholdTable = from_value(t.threshold.clone(), &tf)?;
        let given = [
            ("x", tt.x),
            ("y", tt.y),
            ("altitude", tt.altitude),
            ("psi", tt.psi),
        ];
        if given.iter().all(|(_, v)| v.is_none()) {
            return Err(field_err(&tf, "give at least one of x, y, altitude, psi"));
        }
        for (c, (name, v)) in given.into_iter().enumerate() {
            if let Some(v) = v {
                threshold[c] = positive(&format!("{tf}.{name}"), v)?;
            }
        }
    } else {
        return Err(field_err(
            &tf,
            "must be a number (every channel) or a table { x, y, altitude, psi }",
        ));
    }
    let interval = |key: &str, v: f64| -> Result<u64, ScenarioError> {
        let f = format!("{field}.{key}");
        let v = non_negative(&f, v)?;
        // Rounded up to whole control periods.
        Ok(((v / dtc) - 1e-9).ceil().max(0.0) as u64)
    };
    let min_interval = interval(
        "min_interval",
        t.min_interval
            .unwrap_or(TriggerSection::DEFAULT_MIN_INTERVAL),
    )?;
    let max_interval = match t.max_interval {
        Some(v) => {
            let m = interval(
                "max_interval",
                positive(&format!("{field}.max_interval"), v)?,
            )?;
            if m < min_interval {
                return Err(field_err(
                    &format!("{field}.max_interval"),
                    format!("must be >= min_interval, got {v}"),
                ));
            }
            Some(m.max(1))
        }
        None => None,
    };
    Ok(Trigger {
        threshold,
        min_interval,
        max_interval,
    })
}

/// Agent ids → positions, for the overrides.
fn id_index(agents: &[AgentSpec]) -> HashMap<&str, usize> {
    agents
        .iter()
        .enumerate()
        .map(|(i, a)| (a.id.as_str(), i))
        .collect()
}

/// Validates `[network]` against the time base, the agents and the graphs.
///
/// # Errors
/// The first bad field, with its path and the reason.
pub fn validate(
    s: &NetworkSection,
    sim: &SimSettings,
    agents: &[AgentSpec],
    graphs: &[(f64, Digraph)],
) -> Result<NetworkSpec, ScenarioError> {
    let dtc = sim.dt * sim.control_every as f64;
    let period = match s.broadcast_period {
        Some(p) => {
            let f = "network.broadcast_period";
            let k = periods(f, positive(f, p)?, dtc, "the broadcast period")?;
            if k == 0 {
                return Err(field_err(
                    f,
                    format!("must be at least the control period ({dtc} s), got {p}"),
                ));
            }
            k
        }
        None => 1,
    };
    let base = AgentNet {
        period,
        phase: phase(
            s.phase
                .as_ref()
                .unwrap_or(&toml::Value::Float(NetworkSection::DEFAULT_PHASE)),
            "network.phase",
            period,
            dtc,
        )?,
        jitter: non_negative(
            "network.jitter",
            s.jitter.unwrap_or(NetworkSection::DEFAULT_JITTER),
        )?,
        trigger: s
            .trigger
            .as_ref()
            .map(|t| trigger(t, "network.trigger", dtc))
            .transpose()?,
    };
    let default_latency = latency(
        s.latency
            .as_ref()
            .unwrap_or(&toml::Value::Float(NetworkSection::DEFAULT_LATENCY)),
        "network.latency",
    )?;
    let default_loss = loss(
        s.loss
            .as_ref()
            .unwrap_or(&toml::Value::Float(NetworkSection::DEFAULT_LOSS)),
        "network.loss",
    )?;
    let default_range = range(s.range, "network.range")?;

    let ids = id_index(agents);
    let find = |id: &str, f: String| {
        ids.get(id)
            .copied()
            .ok_or_else(|| field_err(&f, format!("unknown agent `{id}`")))
    };

    // Per agent.
    let mut per_agent = vec![base; agents.len()];
    let mut seen = vec![false; agents.len()];
    for (k, a) in s.agents.iter().enumerate() {
        let p = format!("network.agents[{k}]");
        let i = find(&a.id, format!("{p}.id"))?;
        if std::mem::replace(&mut seen[i], true) {
            return Err(field_err(
                &format!("{p}.id"),
                format!("agent `{}` is given twice", a.id),
            ));
        }
        let mut net = base;
        if let Some(bp) = a.broadcast_period {
            let f = format!("{p}.broadcast_period");
            net.period = periods(&f, positive(&f, bp)?, dtc, "the broadcast period")?;
            if net.period == 0 {
                return Err(field_err(
                    &f,
                    format!("must be at least the control period ({dtc} s), got {bp}"),
                ));
            }
            if a.phase.is_none()
                && let Phase::Fixed(ph) = net.phase
                && ph >= net.period
            {
                return Err(field_err(
                    &f,
                    format!(
                        "is not above the file's phase ({} s): give this agent its own `phase`",
                        ph as f64 * dtc
                    ),
                ));
            }
        }
        if let Some(v) = &a.phase {
            net.phase = phase(v, &format!("{p}.phase"), net.period, dtc)?;
        }
        if let Some(j) = a.jitter {
            net.jitter = non_negative(&format!("{p}.jitter"), j)?;
        }
        match &a.trigger {
            None => {}
            Some(toml::Value::Boolean(false)) => net.trigger = None,
            Some(v @ toml::Value::Table(_)) => {
                let f = format!("{p}.trigger");
                let t: TriggerSection = from_value(v.clone(), &f)?;
                net.trigger = Some(trigger(&t, &f, dtc)?);
            }
            Some(_) => {
                return Err(field_err(
                    &format!("{p}.trigger"),
                    "must be a trigger table or false (periodic)",
                ));
            }
        }
        per_agent[i] = net;
    }

    // The links: every edge of every graph once, in CSR order.
    let mut pairs: Vec<(usize, usize)> = graphs
        .iter()
        .flat_map(|(_, g)| g.edges().map(|(j, i, _)| (i, j)))
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    let mut links: Vec<LinkSpec> = pairs
        .into_iter()
        .map(|(to, from)| LinkSpec {
            from,
            to,
            latency: default_latency,
            loss: default_loss,
            range: default_range,
            failures: Vec::new(),
        })
        .collect();
    let link_of = |links: &[LinkSpec], from: usize, to: usize| {
        links
            .binary_search_by(|l| (l.to, l.from).cmp(&(to, from)))
            .ok()
    };
    let mut overridden = vec![false; links.len()];
    for (k, l) in s.links.iter().enumerate() {
        let p = format!("network.links[{k}]");
        let from = find(&l.from, format!("{p}.from"))?;
        let to = find(&l.to, format!("{p}.to"))?;
        let Some(e) = link_of(&links, from, to) else {
            return Err(field_err(
                &p,
                format!("`{} -> {}` is not an edge of any graph", l.from, l.to),
            ));
        };
        if std::mem::replace(&mut overridden[e], true) {
            return Err(field_err(
                &p,
                format!("link `{} -> {}` is given twice", l.from, l.to),
            ));
        }
        let spec = &mut links[e];
        if let Some(v) = &l.latency {
            spec.latency = latency(v, &format!("{p}.latency"))?;
        }
        if let Some(v) = &l.loss {
            spec.loss = loss(v, &format!("{p}.loss"))?;
        }
        if l.range.is_some() {
            spec.range = range(l.range, &format!("{p}.range"))?;
        }
    }

    // Failures, in steps [start, end).
    let step_of = |t: f64| ((t / sim.dt) - 1e-9).ceil().max(0.0) as u64;
    for (k, fl) in s.failures.iter().enumerate() {
        let p = format!("network.failures[{k}]");
        let t0 = non_negative(&format!("{p}.t_start"), fl.t_start)?;
        let end = match fl.t_end {
            Some(t1) => {
                if t1.is_nan() || t1 <= t0 {
                    return Err(field_err(
                        &format!("{p}.t_end"),
                        format!("must be after t_start ({t0}), got {t1}"),
                    ));
                }
                if t1.is_infinite() {
                    u64::MAX
                } else {
                    step_of(t1)
                }
            }
            None => u64::MAX,
        };
        let window = (step_of(t0), end);
        let from = fl
            .from
            .as_deref()
            .map(|id| find(id, format!("{p}.from")))
            .transpose()?;
        let to = fl
            .to
            .as_deref()
            .map(|id| find(id, format!("{p}.to")))
            .transpose()?;
        let hit: Vec<usize> = match (from, to) {
            (None, None) => {
                return Err(field_err(&p, "needs `from`, `to` or both"));
            }
            (Some(j), Some(i)) => match link_of(&links, j, i) {
                Some(e) => vec![e],
                None => {
                    return Err(field_err(
                        &p,
                        format!(
                            "`{} -> {}` is not an edge of any graph",
                            agents[j].id, agents[i].id
                        ),
                    ));
                }
            },
            (Some(j), None) => (0..links.len()).filter(|&e| links[e].from == j).collect(),
            (None, Some(i)) => (0..links.len()).filter(|&e| links[e].to == i).collect(),
        };
        if hit.is_empty() {
            return Err(field_err(&p, "names no link of any graph"));
        }
        for e in hit {
            links[e].failures.push(window);
        }
    }

    let spec = NetworkSpec {
        delay_model: s.delay_model.unwrap_or_default(),
        extrapolate: s.extrapolate.unwrap_or(NetworkSection::DEFAULT_EXTRAPOLATE),
        max_age: s
            .max_age
            .map(|a| positive("network.max_age", a).map(|a| ((a / sim.dt) + 1e-9).floor() as u64))
            .transpose()?,
        agents: per_agent,
        links,
        self_latency: default_latency,
    };
    let slots = buffer_slots(&spec, dtc);
    if slots.is_nan() || slots > MAX_BUFFER_SLOTS {
        return Err(field_err(
            "network.latency",
            format!(
                "the message buffers would hold {slots:.3e} messages (each link's largest latency and jitter over its broadcast period), more than {MAX_BUFFER_SLOTS:.0e}: lower the latency's `max` or lengthen `broadcast_period`"
            ),
        ));
    }
    Ok(spec)
}

/// The most messages the buffers of a network may hold (about 100 bytes
/// each): a budget checked at load, before anything is allocated.
pub const MAX_BUFFER_SLOTS: f64 = 1e7;

/// The messages the buffers of `spec` hold (as `Network::new` sizes them,
/// counted in floating point so that no input overflows): per sender
/// ⌈(delay + jitter)/period⌉ + 2, per link (and per loopback under the
/// uniform model) ⌈(latency max + jitter)/period⌉ + 1; `dtc` the control
/// period.
fn buffer_slots(spec: &NetworkSpec, dtc: f64) -> f64 {
    let period = |a: &AgentNet| a.period as f64 * dtc;
    let uniform = spec.delay_model == DelayModel::Uniform;
    let self_max = spec.self_latency.max();
    let mut total = 0.0;
    for a in &spec.agents {
        total += ((self_max.max(0.0) + a.jitter) / period(a)).ceil() + 2.0;
    }
    for l in &spec.links {
        let a = &spec.agents[l.from];
        let w = ((l.latency.max() + a.jitter) / period(a)).ceil() + 1.0;
        total += 2.0 * w; // its own buffer and its share of the sender's ring
    }
    if uniform {
        for a in &spec.agents {
            total += ((self_max + a.jitter) / period(a)).ceil() + 1.0;
        }
    }
    total
}
