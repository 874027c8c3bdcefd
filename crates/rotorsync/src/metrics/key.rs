//! A metric named by its dotted path in `summary.json`'s `metrics`
//! (`consensus.x.time`, `pairs.L-F1.altitude.ise`, `demands.F1.max_torque.2`,
//! `formation.max_error`, `separation.min_distance`, `opi`), resolved once against a scenario's metrics
//! into a [`MetricKey`] that reads the number straight from [`Metrics`].

use super::{
    ConsensusMetric, DemandMetrics, ErrorIntegrals, FormationMetric, Metrics, SeparationMetric,
};
use crate::channel::Channel;

/// A resolved metric path.
#[derive(Clone, Debug)]
pub enum MetricKey {
    /// `opi`.
    Opi,
    /// `pairs.<index or A-B>.<channel>.<iae|itae|ise>`.
    Pair {
        /// Index into [`Metrics::pairs`].
        pair: usize,
        /// Channel.
        channel: Channel,
        /// Which integral.
        integral: fn(&ErrorIntegrals) -> f64,
    },
    /// `consensus.<channel>.<field>`.
    Consensus {
        /// Channel.
        channel: Channel,
        /// The field.
        field: fn(&ConsensusMetric) -> Option<f64>,
    },
    /// `formation.<field>`.
    Formation(fn(&FormationMetric) -> f64),
    /// `separation.<field>`.
    Separation(fn(&SeparationMetric) -> Option<f64>),
    /// `demands.<id>.<field>[.<axis>]`.
    Demand {
        /// Agent id.
        agent: String,
        /// The field.
        field: fn(&DemandMetrics) -> f64,
    },
}

type Field<T, V> = (&'static str, fn(&T) -> V);

const INTEGRALS: [Field<ErrorIntegrals, f64>; 3] =
    [("iae", |i| i.iae), ("itae", |i| i.itae), ("ise", |i| i.ise)];

const CONSENSUS: [Field<ConsensusMetric, Option<f64>>; 4] = [
    ("initial_spread", |c| Some(c.initial_spread)),
    ("tolerance", |c| Some(c.tolerance)),
    ("time", |c| c.time),
    ("final_spread", |c| Some(c.final_spread)),
];

const FORMATION: [Field<FormationMetric, f64>; 3] = [
    ("settle_time", |f| f.settle_time),
    ("max_error", |f| f.max_error),
    ("rms_error", |f| f.rms_error),
];

const SEPARATION: [Field<SeparationMetric, Option<f64>>; 5] = [
    ("min_distance", |s| s.min_distance),
    ("time", |s| s.time),
    ("radius", |s| s.radius),
    ("close_approaches", |s| Some(s.close_approaches as f64)),
    ("checks", |s| Some(s.checks as f64)),
];

const DEMANDS: [Field<DemandMetrics, f64>; 8] = [
    ("max_thrust", |d| d.max_thrust),
    ("min_thrust", |d| d.min_thrust),
    ("max_torque.0", |d| d.max_torque[0]),
    ("max_torque.1", |d| d.max_torque[1]),
    ("max_torque.2", |d| d.max_torque[2]),
    ("max_rotor_speed", |d| d.max_rotor_speed),
    ("min_rotor_speed_sq", |d| d.min_rotor_speed_sq),
    ("infeasible_fraction", |d| d.infeasible_fraction),
];

fn field<T, V>(table: &[Field<T, V>], name: &str) -> Option<fn(&T) -> V> {
    table.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

/// JSON writes non-finite numbers as null: so does a key.
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl MetricKey {
    /// Resolves `path` against `like`, the metrics of the scenario the key
    /// will read (e.g. of a zero-length run): the path must lead to a number
    /// (or a null) there. Errors say what the path may contain instead.
    pub fn resolve(path: &str, like: &Metrics) -> Result<MetricKey, String> {
        // The JSON walk gives the messages users know; the typed key is then
        // read off the validated segments.
        let json = serde_json::to_value(like).map_err(|e| e.to_string())?;
        crate::tune::path::json_number(&json, path)?;
        let segs = crate::tune::path::segments(path)?;
        let unsupported = || format!("`{path}` is not a metric rotorsync can read");
        let key = match segs.as_slice() {
            ["opi"] => MetricKey::Opi,
            ["pairs", p, ch, integral] => MetricKey::Pair {
                pair: like
                    .pairs
                    .iter()
                    .position(|m| format!("{}-{}", m.pair[0], m.pair[1]) == *p)
                    .or_else(|| p.parse().ok())
                    .ok_or_else(unsupported)?,
                channel: Channel::from_name(ch).ok_or_else(unsupported)?,
                integral: field(&INTEGRALS, integral).ok_or_else(unsupported)?,
            },
            ["consensus", ch, f] => MetricKey::Consensus {
                channel: Channel::from_name(ch).ok_or_else(unsupported)?,
                field: field(&CONSENSUS, f).ok_or_else(unsupported)?,
            },
            ["formation", f] => MetricKey::Formation(field(&FORMATION, f).ok_or_else(unsupported)?),
            ["separation", f] => {
                MetricKey::Separation(field(&SEPARATION, f).ok_or_else(unsupported)?)
            }
            ["demands", id, rest @ ..] => MetricKey::Demand {
                agent: id.to_string(),
                field: field(&DEMANDS, &rest.join(".")).ok_or_else(unsupported)?,
            },
            _ => return Err(unsupported()),
        };
        Ok(key)
    }

    /// The metric's value in `m` (`None` where `summary.json` has null: a
    /// consensus never reached, a non-finite number).
    ///
    /// # Errors
    /// When the group the key reads is absent from `m` (no formation metric,
    /// no such pair or agent).
    pub fn get(&self, m: &Metrics) -> Result<Option<f64>, String> {
        match self {
            MetricKey::Opi => Ok(m.opi.and_then(finite)),
            MetricKey::Pair {
                pair,
                channel,
                integral,
            } => m
                .pairs
                .get(*pair)
                .map(|p| finite(integral(p.channel(*channel))))
                .ok_or_else(|| format!("`pairs` has no entry `{pair}`")),
            MetricKey::Consensus { channel, field } => m
                .consensus_of(*channel)
                .map(|c| field(c).and_then(finite))
                .ok_or_else(|| format!("`consensus` has no `{channel}`")),
            MetricKey::Formation(f) => m
                .formation
                .as_ref()
                .map(|v| finite(f(v)))
                .ok_or_else(|| "`formation` is not available in this scenario".to_string()),
            MetricKey::Separation(f) => m
                .separation
                .as_ref()
                .map(|v| f(v).and_then(finite))
                .ok_or_else(|| "`separation` is not available (fewer than two agents)".to_string()),
            MetricKey::Demand { agent, field } => m
                .demands
                .get(agent)
                .map(|d| finite(field(d)))
                .ok_or_else(|| format!("`demands` has no `{agent}`")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    /// Every numeric leaf path of a JSON value.
    fn leaves(v: &serde_json::Value, prefix: &str, out: &mut Vec<String>) {
        let join = |k: &str| {
            if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            }
        };
        match v {
            serde_json::Value::Object(m) => m.iter().for_each(|(k, v)| leaves(v, &join(k), out)),
            serde_json::Value::Array(a) => a
                .iter()
                .enumerate()
                .for_each(|(i, v)| leaves(v, &join(&i.to_string()), out)),
            serde_json::Value::Number(_) | serde_json::Value::Null => out.push(prefix.to_string()),
            _ => {}
        }
    }

    #[test]
    fn every_metric_path_reads_what_the_json_walk_reads() {
        let src = include_str!("../../../../scenarios/paper/tuning.toml")
            .replace("t_final = 10.0", "t_final = 0.5");
        let sc = Scenario::from_toml_str(&src, "tuning").unwrap();
        let m = crate::Simulation::new(sc).unwrap().run().metrics;
        let json = serde_json::to_value(&m).unwrap();
        let mut paths = Vec::new();
        leaves(&json, "", &mut paths);
        paths.extend(["pairs.L-F1.x.iae".into(), "pairs.F1-F2.psi.ise".into()]);
        assert!(paths.len() > 50, "{}", paths.len());
        let mut read = 0;
        for p in &paths {
            let key = MetricKey::resolve(p, &m).unwrap_or_else(|e| panic!("{p}: {e}"));
            let want = crate::tune::path::json_number(&json, p).unwrap();
            let got = key.get(&m).unwrap();
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{p}");
            read += 1;
        }
        assert!(read > 50);
        for bad in [
            "pairs.7.x.iae",
            "consensus.z.time",
            "demands.F1",
            "opi.x",
            "",
        ] {
            assert!(MetricKey::resolve(bad, &m).is_err(), "{bad}");
        }
    }
}
