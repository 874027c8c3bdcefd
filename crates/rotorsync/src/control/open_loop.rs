//! Open-loop control (`kind = "open_loop"`): a piecewise-constant schedule of
//! thrust and torques, or of rotor speeds, each row held from its time on.

use super::controller::{BuildContext, Command, Controller, OwnView, TeamView};
use super::iadrc::ControlError;
use super::registry::{ControllerConfig, ParseContext};
use crate::model::Wrench;
use crate::scenario::{Role, ScenarioError, from_value};

/// A validated schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenLoopConfig {
    /// Rows `[t, a, b, c, d]` sorted by time, each held from its t:
    /// `(f_t, τ_x, τ_y, τ_z)` or, with `rotor`, rotor speeds `(Ω1..Ω4)`.
    pub rows: Vec<[f64; 5]>,
    /// Rows are rotor speeds.
    pub rotor: bool,
}

fn schedule_rows(v: &toml::Value, field: &str) -> Result<Vec<[f64; 5]>, ScenarioError> {
    let rows: Vec<Vec<f64>> = from_value(v.clone(), field)?;
    if rows.is_empty() {
        return Err(ScenarioError::field(field, "needs at least one row"));
    }
    let mut out = Vec::with_capacity(rows.len());
    for (k, r) in rows.iter().enumerate() {
        let f = format!("{field}[{k}]");
        let row: [f64; 5] = r.as_slice().try_into().map_err(|_| {
            ScenarioError::field(
                &f,
                format!("a row has 5 numbers [t, a, b, c, d], got {}", r.len()),
            )
        })?;
        if !row.iter().all(|x| x.is_finite()) {
            return Err(ScenarioError::field(&f, "values must be finite"));
        }
        if let Some(prev) = out.last().map(|p: &[f64; 5]| p[0])
            && row[0] <= prev
        {
            return Err(ScenarioError::field(
                &f,
                format!(
                    "schedule is not sorted in time: t = {} follows t = {prev}",
                    row[0]
                ),
            ));
        }
        out.push(row);
    }
    Ok(out)
}

impl ControllerConfig for OpenLoopConfig {
    const KIND: &'static str = "open_loop";
    const DEFAULT_ROLE: Role = Role::Solo;

    fn parse(mut t: toml::Table, ctx: &ParseContext<'_>) -> Result<Self, ScenarioError> {
        let cp = ctx.field;
        let sched = t.remove("schedule");
        let rotor = t.remove("rotor_schedule");
        if let Some(k) = t.keys().next() {
            return Err(ScenarioError::field(
                format!("{cp}.{k}"),
                "unknown key for kind = \"open_loop\" (expected schedule or rotor_schedule)",
            ));
        }
        match (sched, rotor) {
            (Some(s), None) => Ok(OpenLoopConfig {
                rows: schedule_rows(&s, &format!("{cp}.schedule"))?,
                rotor: false,
            }),
            (None, Some(r)) => Ok(OpenLoopConfig {
                rows: schedule_rows(&r, &format!("{cp}.rotor_schedule"))?,
                rotor: true,
            }),
            (Some(_), Some(_)) => Err(ScenarioError::field(
                cp,
                "give either `schedule` or `rotor_schedule`, not both",
            )),
            (None, None) => Err(ScenarioError::field(
                cp,
                "open_loop needs `schedule` or `rotor_schedule`",
            )),
        }
    }

    fn describe(&self) -> &'static str {
        if self.rotor {
            "open_loop (rotor schedule)"
        } else {
            "open_loop (wrench schedule)"
        }
    }

    type Runtime = OpenLoop;

    fn build(&self, _: &BuildContext<'_>) -> Result<OpenLoop, ControlError> {
        Ok(OpenLoop {
            rows: self.rows.clone(),
            rotor: self.rotor,
            next: 0,
        })
    }
}

/// Runtime of a schedule: the row in force.
#[derive(Clone, Debug)]
pub struct OpenLoop {
    rows: Vec<[f64; 5]>,
    rotor: bool,
    /// Number of rows whose time has come.
    next: usize,
}

impl Controller for OpenLoop {
    fn reset(&mut self, _: &TeamView<'_>, _: &OwnView<'_>) {
        self.next = 0;
    }

    fn update(&mut self, _: &TeamView<'_>, own: &OwnView<'_>) -> Command {
        while self.next < self.rows.len() && self.rows[self.next][0] <= own.t + 1e-12 {
            self.next += 1;
        }
        if self.next == 0 {
            // Before the first row: nothing.
            return Command::Wrench(Wrench::default());
        }
        let r = self.rows[self.next - 1];
        if self.rotor {
            Command::RotorSpeeds([r[1], r[2], r[3], r[4]])
        } else {
            Command::Wrench(Wrench {
                ft: r[1],
                tau: [r[2], r[3], r[4]],
            })
        }
    }
}
