//! `[wind]` and `[sensors]`: the file's tables and each agent's (or
//! group's) own, each checked where it is written (errors name
//! `wind.w20` or `agents[2].wind.w20`), then merged per agent: `wind` key
//! by key over the file's, `sensors` quantity by quantity.

use super::ScenarioError;
use super::schema::{Axes, SensorEntry, SensorsSection, WindSection};
use super::validate::steps_of;
use crate::model::sensors::{Quantity, SensorParams, SensorSpec, SensorsSpec};
use crate::model::turbulence::{AirSpec, DrydenParams};

/// The file's `[wind]` and `[sensors]`, checked.
pub(super) struct Environment {
    wind: WindSection,
    sensors: [Option<SensorSpec>; 4],
    dt: f64,
}

impl Environment {
    /// The file's tables, checked, for steps of `dt`.
    pub(super) fn new(
        wind: Option<&WindSection>,
        sensors: Option<&SensorsSection>,
        dt: f64,
    ) -> Result<Self, ScenarioError> {
        let wind = wind.cloned().unwrap_or_default();
        check_wind(&wind, "wind")?;
        let mut specs = [None; 4];
        if let Some(s) = sensors {
            for (k, q) in Quantity::ALL.into_iter().enumerate() {
                if let Some(e) = s.entries()[k] {
                    specs[k] = sensor(e, q, &format!("sensors.{}", q.key()), dt)?;
                }
            }
        }
        Ok(Environment {
            wind,
            sensors: specs,
            dt,
        })
    }

    /// The air and the sensors of an agent (or a group's members) at path
    /// `p` with its own `wind` and `sensors` tables.
    pub(super) fn agent(
        &self,
        wind: Option<&WindSection>,
        sensors: Option<&SensorsSection>,
        p: &str,
    ) -> Result<(Option<AirSpec>, Option<SensorsSpec>), ScenarioError> {
        let merged = match wind {
            Some(w) => {
                check_wind(w, &format!("{p}.wind"))?;
                w.over(&self.wind)
            }
            None => self.wind.clone(),
        };
        let mut spec = SensorsSpec {
            quantities: self.sensors,
        };
        if let Some(s) = sensors {
            for (k, q) in Quantity::ALL.into_iter().enumerate() {
                if let Some(e) = s.entries()[k] {
                    spec.quantities[k] =
                        sensor(e, q, &format!("{p}.sensors.{}", q.key()), self.dt)?;
                }
            }
        }
        Ok((air(&merged), (!spec.is_exact()).then_some(spec)))
    }
}

fn field(f: &str, key: &str, reason: String) -> ScenarioError {
    ScenarioError::field(format!("{f}.{key}"), reason)
}

/// Each key of a `wind` table at `prefix` makes sense on its own.
fn check_wind(w: &WindSection, prefix: &str) -> Result<(), ScenarioError> {
    if let Some(m) = w.mean
        && let Some(x) = m.iter().find(|x| !x.is_finite())
    {
        return Err(field(prefix, "mean", format!("must be finite, got {x}")));
    }
    if let Some(x) = w.w20
        && !(x.is_finite() && x >= 0.0)
    {
        return Err(field(
            prefix,
            "w20",
            format!("must be >= 0 (0: no turbulence), got {x}"),
        ));
    }
    for (key, v) in [("airspeed", w.airspeed), ("min_airspeed", w.min_airspeed)] {
        if let Some(x) = v
            && !(x.is_finite() && x > 0.0)
        {
            return Err(field(
                prefix,
                key,
                format!("must be a positive number, got {x}"),
            ));
        }
    }
    Ok(())
}

/// The air of a merged `wind` table: `None` without mean wind and
/// without turbulence.
fn air(w: &WindSection) -> Option<AirSpec> {
    let mean = w.mean.unwrap_or([0.0; 3]);
    let w20 = w.w20.unwrap_or(0.0);
    if mean == [0.0; 3] && w20 == 0.0 {
        return None;
    }
    Some(AirSpec {
        mean,
        dryden: (w20 > 0.0).then(|| DrydenParams {
            w20,
            airspeed: w.airspeed,
            min_airspeed: w.min_airspeed.unwrap_or(WindSection::DEFAULT_MIN_AIRSPEED),
        }),
    })
}

/// Per-axis values that must be finite and `>= 0`.
fn non_negative(a: Axes, prefix: &str, key: &str) -> Result<[f64; 3], ScenarioError> {
    match a.0.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
        Some(x) => Err(field(prefix, key, format!("must be >= 0, got {x}"))),
        None => Ok(a.0),
    }
}

/// One sensor entry at path `prefix` for quantity `q`; `None` if it reads
/// the true value at every step.
fn sensor(
    e: &SensorEntry,
    q: Quantity,
    prefix: &str,
    dt: f64,
) -> Result<Option<SensorSpec>, ScenarioError> {
    let (preset, table, preset_field) = match e {
        SensorEntry::Preset(p) => (Some(*p), Default::default(), prefix.to_string()),
        SensorEntry::Table(t) => (t.preset, t.clone(), format!("{prefix}.preset")),
    };
    let base = match preset {
        Some(p) => p
            .params(q)
            .map_err(|r| ScenarioError::field(&preset_field, format!("{r}, not {}", q.key())))?,
        None => SensorParams::EXACT,
    };
    let sigma = match table.sigma {
        Some(a) => non_negative(a, prefix, "sigma")?,
        None => base.sigma,
    };
    let bias_walk = match table.bias_walk {
        Some(a) => non_negative(a, prefix, "bias_walk")?,
        None => base.bias_walk,
    };
    let period = match (table.period, base.period) {
        (Some(p), _) => {
            let f = format!("{prefix}.period");
            if !(p.is_finite() && p > 0.0) {
                return Err(ScenarioError::field(
                    f,
                    format!("must be a positive number, got {p}"),
                ));
            }
            steps_of(&f, p, dt)?
        }
        (None, Some(p)) => steps_of(&format!("{prefix}.period"), p, dt).map_err(|e| match e {
            ScenarioError::Field { field, reason } => ScenarioError::Field {
                field,
                reason: format!("{reason} (the preset's period: set `period`)"),
            },
            e => e,
        })?,
        (None, None) => 1,
    };
    let spec = SensorSpec {
        sigma,
        bias_walk,
        period,
    };
    Ok((!spec.is_exact()).then_some(spec))
}

#[cfg(test)]
mod tests {
    use crate::scenario::Scenario;

    const HEAD: &str = "[sim]\ndt = 0.001\nt_final = 0.01\n";
    const AGENTS: &str = "[[agents]]\nid = \"L\"\ncontroller = { kind = \"leader\" }\n\
                          [[agents]]\nid = \"S\"\n";

    fn load(extra: &str) -> Result<Scenario, String> {
        let src = format!("{HEAD}{extra}\n{AGENTS}");
        Scenario::from_toml_str(&src, "s").map_err(|e| e.to_string())
    }

    /// Each bad value, with the message `check` prints after `FILE: `;
    /// every message is also in docs/scenario.md's list.
    #[test]
    fn bad_wind_sensor_and_drag_values_are_refused_naming_the_field() {
        let doc = include_str!("../../../../docs/scenario.md");
        let cases = [
            (
                "[vehicle]\ndrag_linear = [0.2, -0.1, 0.2]",
                "field `vehicle.drag_linear`: must be >= 0, got -0.1",
            ),
            (
                "[vehicle]\ndrag_quadratic = nan",
                "field `vehicle.drag_quadratic`: must be >= 0, got NaN",
            ),
            (
                "[vehicle]\ndrag_linear = [1.0, 2.0]",
                "field `vehicle.drag_linear`: invalid length 2, expected a number or an array of 3 numbers",
            ),
            (
                "[wind]\nw20 = -1.0",
                "field `wind.w20`: must be >= 0 (0: no turbulence), got -1",
            ),
            (
                "[wind]\nmodel = \"von_karman\"",
                "field `wind.model`: unknown variant `von_karman`, expected `dryden`",
            ),
            (
                "[wind]\nmean = [1.0, inf, 0.0]",
                "field `wind.mean`: must be finite, got inf",
            ),
            (
                "[wind]\nairspeed = -2.0",
                "field `wind.airspeed`: must be a positive number, got -2",
            ),
            (
                "[wind]\ngust = 1.0",
                "field `wind.gust`: unknown field `gust`, expected one of `mean`, `w20`, `model`, `airspeed`, `min_airspeed`",
            ),
            (
                "[sensors]\nposition = { sigma = -1.5 }",
                "field `sensors.position.sigma`: must be >= 0, got -1.5",
            ),
            (
                "[sensors]\nvelocity = { bias_walk = [0.0, -1.0, 0.0] }",
                "field `sensors.velocity.bias_walk`: must be >= 0, got -1",
            ),
            (
                "[sensors]\nattitude = \"ahrs\"",
                "field `sensors.attitude`: unknown variant `ahrs`, expected one of `gps`, `imu`, `exact`",
            ),
            (
                "[sensors]\nattitude = { preset = \"ahrs\" }",
                "field `sensors.attitude.preset`: unknown variant `ahrs`, expected one of `gps`, `imu`, `exact`",
            ),
            (
                "[sensors]\nattitude = \"gps\"",
                "field `sensors.attitude`: the gps preset measures position and velocity, not attitude",
            ),
            (
                "[sensors]\nposition = { preset = \"imu\" }",
                "field `sensors.position.preset`: the imu preset measures attitude and rates, not position",
            ),
            (
                "[sensors]\nrates = { sigma = 0.01, period = 0.0015 }",
                "field `sensors.rates.period`: must be a whole multiple of dt = 0.001, got 0.0015",
            ),
            (
                "[sensors]\nrates = { sigma = 0.01, period = 0.0 }",
                "field `sensors.rates.period`: must be a positive number, got 0",
            ),
            (
                "[sensors]\nacceleration = \"imu\"",
                "field `sensors.acceleration`: unknown field `acceleration`, expected one of `position`, `velocity`, `attitude`, `rates`",
            ),
            (
                "[sensors]\nposition = 3",
                "field `sensors.position`: invalid type: integer `3`, expected a preset (\"gps\", \"imu\", \"exact\") or a table",
            ),
        ];
        for (extra, want) in cases {
            assert_eq!(load(extra).unwrap_err(), want, "{extra}");
        }
        // A preset whose period is not a multiple of dt.
        let src =
            format!("[sim]\ndt = 0.003\nt_final = 0.01\n[sensors]\nposition = \"gps\"\n{AGENTS}");
        let got = Scenario::from_toml_str(&src, "s").unwrap_err().to_string();
        assert_eq!(
            got,
            "field `sensors.position.period`: must be a whole multiple of dt = 0.003, got 0.1 (the preset's period: set `period`)"
        );
        // Per agent: named by the agent's path.
        let src = format!(
            "{HEAD}[[agents]]\nid = \"L\"\n[[agents]]\nid = \"S\"\nwind = {{ min_airspeed = 0.0 }}\n"
        );
        let got = Scenario::from_toml_str(&src, "s").unwrap_err().to_string();
        assert_eq!(
            got,
            "field `agents[1].wind.min_airspeed`: must be a positive number, got 0"
        );
        let src = format!(
            "{HEAD}[[groups]]\ncount = 2\nid = \"G{{i}}\"\ninitial = {{ layout = \"line\", spacing = 1.0 }}\nsensors = {{ rates = {{ sigma = -1.0 }} }}\n"
        );
        let got = Scenario::from_toml_str(&src, "s").unwrap_err().to_string();
        assert_eq!(
            got,
            "field `groups[0].sensors.rates.sigma`: must be >= 0, got -1"
        );
        // The documented messages are these.
        for line in doc.lines().filter(|l| {
            l.starts_with("error: s.toml: field `")
                && ["drag_", "wind", "sensors"].iter().any(|k| l.contains(k))
        }) {
            let msg = line.trim_start_matches("error: s.toml: ");
            let known = cases.iter().any(|(_, m)| *m == msg)
                || msg.starts_with(
                    "field `sensors.position.period`: must be a whole multiple of dt = 0.003",
                )
                || msg.starts_with("field `agents[1].wind.min_airspeed`");
            assert!(known, "documented but not tested: {msg}");
        }
    }

    #[test]
    fn file_tables_and_per_agent_overrides_merge() {
        let sc = load(
            "[wind]\nmean = [3.0, 0.0, 0.0]\nw20 = 5.0\n\
             [sensors]\nposition = \"gps\"\nrates = { preset = \"imu\", sigma = 0.02 }",
        )
        .unwrap();
        for a in &sc.agents {
            let air = a.air.unwrap();
            assert_eq!(air.mean, [3.0, 0.0, 0.0]);
            let d = air.dryden.unwrap();
            assert_eq!((d.w20, d.airspeed, d.min_airspeed), (5.0, None, 1.0));
            let s = a.sensors.unwrap().quantities;
            let gps = s[0].unwrap();
            assert_eq!(gps.sigma, [1.5, 1.5, 3.0]);
            assert_eq!(gps.period, 100);
            assert!(s[1].is_none() && s[2].is_none());
            let r = s[3].unwrap();
            assert_eq!(
                (r.sigma, r.bias_walk, r.period),
                ([0.02; 3], [0.0001; 3], 5)
            );
        }
        // An agent's own tables: wind key by key, sensors by quantity.
        let src = format!(
            "{HEAD}[wind]\nmean = [3.0, 0.0, 0.0]\nw20 = 5.0\n[sensors]\nposition = \"gps\"\n\
             [[agents]]\nid = \"A\"\nwind = {{ w20 = 0.0 }}\nsensors = {{ position = \"exact\", velocity = \"gps\" }}\n\
             [[agents]]\nid = \"B\"\nwind = {{ mean = [0.0, 0.0, 0.0], w20 = 0.0 }}\n"
        );
        let sc = Scenario::from_toml_str(&src, "s").unwrap();
        let a = &sc.agents[0];
        assert_eq!(a.air.unwrap().dryden, None);
        assert_eq!(a.air.unwrap().mean, [3.0, 0.0, 0.0]);
        let q = a.sensors.unwrap().quantities;
        assert!(q[0].is_none() && q[1].is_some());
        // Still air and no sensors: nothing at all.
        let b = &sc.agents[1];
        assert!(b.air.is_none());
        assert_eq!(
            b.sensors.unwrap().quantities[0].unwrap().sigma,
            [1.5, 1.5, 3.0]
        );
        // Exact entries are no sensors.
        let sc = load("[sensors]\nposition = \"exact\"\nrates = { period = 0.001 }").unwrap();
        assert!(sc.agents.iter().all(|a| a.sensors.is_none()));
        // Drag: a number is every axis.
        let sc = load("[vehicle]\ndrag_linear = 0.3\ndrag_quadratic = [0.1, 0.2, 0.3]").unwrap();
        assert_eq!(sc.agents[0].vehicle.drag_linear, [0.3; 3]);
        assert_eq!(sc.agents[1].vehicle.drag_quadratic, [0.1, 0.2, 0.3]);
    }
}
