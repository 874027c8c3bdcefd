//! The recorded trace: one row every `record_every` steps, stored in one
//! preallocated row-major buffer.

use crate::channel::Channel;

/// Per-agent column suffixes, in trace order.
pub const AGENT_COLUMNS: [&str; 25] = [
    "x",
    "y",
    "z",
    "phi",
    "theta",
    "psi",
    "u",
    "v",
    "w",
    "p",
    "q",
    "r",
    "ft",
    "tau_x",
    "tau_y",
    "tau_z",
    "omega1",
    "omega2",
    "omega3",
    "omega4",
    "altitude",
    "x_ref",
    "y_ref",
    "altitude_ref",
    "psi_ref",
];

/// Number of trace columns per agent.
pub const AGENT_WIDTH: usize = AGENT_COLUMNS.len();

/// One record of every agent: [`AGENT_COLUMNS`] values per agent, in
/// scenario order (the simulation's buffer, sized to the team once).
#[derive(Clone, Copy, Debug)]
pub struct TraceRow<'a> {
    /// Time [s].
    pub t: f64,
    /// Per agent, the values of [`AGENT_COLUMNS`].
    pub agents: &'a [[f64; AGENT_WIDTH]],
    /// The last row of the run (the final state, or the last good state
    /// before a divergence).
    pub last: bool,
}

/// Why a trace sink could not take a row (a full disk, a closed pipe).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("trace: {0}")]
pub struct TraceError(pub String);

/// An observer of the stepping loop that receives the trace as it is
/// produced, one row every `record_every` steps and the last row. The
/// simulation holds nothing of the trace beyond one row.
pub trait TraceSink {
    /// Whether the sink wants rows at all (the simulation skips recording
    /// otherwise).
    fn enabled(&self) -> bool {
        true
    }
    /// Called once, before the first row, with the agents' ids.
    fn begin(&mut self, ids: &[String]) -> Result<(), TraceError>;
    /// One row.
    fn row(&mut self, row: &TraceRow<'_>) -> Result<(), TraceError>;
    /// Called once after the last row.
    fn finish(&mut self) -> Result<(), TraceError> {
        Ok(())
    }
}

/// No trace (the default of [`crate::sim::Simulation`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoTrace;

impl TraceSink for NoTrace {
    fn enabled(&self) -> bool {
        false
    }
    fn begin(&mut self, _: &[String]) -> Result<(), TraceError> {
        Ok(())
    }
    fn row(&mut self, _: &TraceRow<'_>) -> Result<(), TraceError> {
        Ok(())
    }
}

impl<S: TraceSink + ?Sized> TraceSink for Box<S> {
    fn enabled(&self) -> bool {
        (**self).enabled()
    }
    fn begin(&mut self, ids: &[String]) -> Result<(), TraceError> {
        (**self).begin(ids)
    }
    fn row(&mut self, row: &TraceRow<'_>) -> Result<(), TraceError> {
        (**self).row(row)
    }
    fn finish(&mut self) -> Result<(), TraceError> {
        (**self).finish()
    }
}

/// `None` records nothing.
impl<S: TraceSink> TraceSink for Option<S> {
    fn enabled(&self) -> bool {
        self.as_ref().is_some_and(S::enabled)
    }
    fn begin(&mut self, ids: &[String]) -> Result<(), TraceError> {
        self.as_mut().map_or(Ok(()), |s| s.begin(ids))
    }
    fn row(&mut self, row: &TraceRow<'_>) -> Result<(), TraceError> {
        self.as_mut().map_or(Ok(()), |s| s.row(row))
    }
    fn finish(&mut self) -> Result<(), TraceError> {
        self.as_mut().map_or(Ok(()), |s| s.finish())
    }
}

/// Which part of the trace a sink keeps: agents, per-agent columns, and a
/// record period in rows (every `every`-th row the simulation produces, and
/// always the last row).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TraceSelection {
    /// Agent indices, in the order to write them (`None`: all).
    pub agents: Option<Vec<usize>>,
    /// Indices into [`AGENT_COLUMNS`] (`None`: all).
    pub columns: Option<Vec<usize>>,
    /// Keep one row in `every` (≥ 1).
    pub every: usize,
}

impl Default for TraceSelection {
    fn default() -> Self {
        TraceSelection {
            agents: None,
            columns: None,
            every: 1,
        }
    }
}

/// A selection that names something that does not exist.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SelectionError {
    /// An agent id not in the scenario.
    #[error("no agent `{0}` in the scenario")]
    UnknownAgent(String),
    /// A column name not in the trace.
    #[error("no trace column `{0}`; expected some of {columns}", columns = AGENT_COLUMNS.join(", "))]
    UnknownColumn(String),
    /// A record period of zero rows.
    #[error("the record period must be at least one row")]
    ZeroPeriod,
}

impl TraceSelection {
    /// A selection by agent ids and column names (`None`: all), keeping one
    /// row in `every`.
    pub fn by_name(
        ids: &[String],
        agents: Option<&[&str]>,
        columns: Option<&[&str]>,
        every: usize,
    ) -> Result<Self, SelectionError> {
        if every == 0 {
            return Err(SelectionError::ZeroPeriod);
        }
        let agents = match agents {
            None => None,
            Some(names) => {
                let index: std::collections::HashMap<&str, usize> = ids
                    .iter()
                    .enumerate()
                    .map(|(i, id)| (id.as_str(), i))
                    .collect();
                Some(
                    names
                        .iter()
                        .map(|n| {
                            index
                                .get(n)
                                .copied()
                                .ok_or_else(|| SelectionError::UnknownAgent(n.to_string()))
                        })
                        .collect::<Result<Vec<_>, _>>()?,
                )
            }
        };
        let columns = match columns {
            None => None,
            Some(names) => Some(
                names
                    .iter()
                    .map(|n| {
                        AGENT_COLUMNS
                            .iter()
                            .position(|c| c == n)
                            .ok_or_else(|| SelectionError::UnknownColumn(n.to_string()))
                    })
                    .collect::<Result<Vec<_>, _>>()?,
            ),
        };
        Ok(TraceSelection {
            agents,
            columns,
            every,
        })
    }

    /// The column names `t`, `<id>.<column>`… of the selection.
    pub fn header(&self, ids: &[String]) -> Vec<String> {
        let mut out = vec!["t".to_string()];
        self.for_each_cell(ids.len(), |a, c| {
            out.push(format!("{}.{}", ids[a], AGENT_COLUMNS[c]))
        });
        out
    }

    /// Calls `f(agent, column)` for each selected cell, in row order.
    pub fn for_each_cell(&self, n_agents: usize, mut f: impl FnMut(usize, usize)) {
        let cols: &[usize] = self.columns.as_deref().unwrap_or(&ALL_COLUMNS);
        match &self.agents {
            Some(a) => a.iter().for_each(|&i| cols.iter().for_each(|&c| f(i, c))),
            None => (0..n_agents).for_each(|i| cols.iter().for_each(|&c| f(i, c))),
        }
    }

    /// Calls `f` with each selected value of `row` (after `t`), in header
    /// order; allocation-free.
    #[inline]
    pub fn for_each_value(&self, row: &TraceRow<'_>, mut f: impl FnMut(f64)) {
        match (&self.agents, &self.columns) {
            (None, None) => row.agents.iter().flatten().for_each(|&v| f(v)),
            _ => self.for_each_cell(row.agents.len(), |a, c| f(row.agents[a][c])),
        }
    }
}

/// `0, 1, …, AGENT_WIDTH − 1`.
const ALL_COLUMNS: [usize; AGENT_WIDTH] = {
    let mut a = [0; AGENT_WIDTH];
    let mut i = 0;
    while i < AGENT_WIDTH {
        a[i] = i;
        i += 1;
    }
    a
};

/// Counts rows for a selection's record period.
#[derive(Clone, Copy, Debug, Default)]
pub struct RowCounter(usize);

impl RowCounter {
    /// Whether the sink keeps this row (one in `every`, and the last row).
    #[inline]
    pub fn keep(&mut self, every: usize, last: bool) -> bool {
        let k = self.0;
        self.0 += 1;
        last || k.is_multiple_of(every)
    }
}

/// A trace held in memory: `t` then the selected columns for each selected
/// agent, row-major. For analysis and plots of small teams; it grows with
/// the rows kept (choose a selection for long runs of large teams).
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Column names (`t`, `<id>.x`, …).
    pub columns: Vec<String>,
    /// Row-major values.
    pub data: Vec<f64>,
    selection: TraceSelection,
    counter: RowCounter,
}

/// Two traces are equal when their columns and values are.
impl PartialEq for Trace {
    fn eq(&self, other: &Self) -> bool {
        self.columns == other.columns && self.data == other.data
    }
}

impl Trace {
    /// An empty in-memory trace of the whole team.
    pub fn new() -> Self {
        Trace::default()
    }

    /// An empty in-memory trace of a selection.
    pub fn with_selection(selection: TraceSelection) -> Self {
        Trace {
            selection,
            ..Trace::default()
        }
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.columns.len()
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.data.len() / self.width().max(1)
    }

    /// One row.
    pub fn row(&self, k: usize) -> &[f64] {
        let w = self.width();
        &self.data[k * w..(k + 1) * w]
    }

    /// Index of a column by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// A column's values by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.index(name)?;
        Some(
            self.data
                .iter()
                .skip(i)
                .step_by(self.width())
                .copied()
                .collect(),
        )
    }
}

impl TraceSink for Trace {
    fn begin(&mut self, ids: &[String]) -> Result<(), TraceError> {
        self.columns = self.selection.header(ids);
        self.data.clear();
        Ok(())
    }

    fn row(&mut self, row: &TraceRow<'_>) -> Result<(), TraceError> {
        if self.counter.keep(self.selection.every, row.last) {
            self.data.push(row.t);
            let data = &mut self.data;
            self.selection.for_each_value(row, |v| data.push(v));
        }
        Ok(())
    }
}

impl Trace {
    /// Sample times.
    pub fn times(&self) -> Vec<f64> {
        self.column("t").unwrap_or_default()
    }

    /// Deviation of an agent from its formation slot, per sample, for channel
    /// `c`: `q − target` for a follower, 0 for the
    /// leader (the slot is defined relative to it). Pairwise errors minus the
    /// formation offsets are differences of these: for agents a, b,
    /// `(q_a − ρ_a) − (q_b − ρ_b) = d_a − d_b`.
    pub fn slot_deviation(&self, id: &str, c: Channel, is_leader: bool) -> Option<Vec<f64>> {
        let (q, target) = (c.name(), c.reference_column());
        let qv = self.column(&format!("{id}.{q}"))?;
        if is_leader {
            return Some(vec![0.0; qv.len()]);
        }
        let tv = self.column(&format!("{id}.{target}"))?;
        Some(
            qv.iter()
                .zip(&tv)
                .map(|(a, b)| if b.is_nan() { *a } else { a - b })
                .collect(),
        )
    }

    /// Largest distance of any follower from its formation slot (x, y,
    /// altitude), per sample.
    pub fn formation_error(&self, followers: &[&str]) -> Vec<f64> {
        let n = self.rows();
        let mut out = vec![0.0_f64; n];
        for f in followers {
            let d: Vec<Vec<f64>> = [Channel::X, Channel::Y, Channel::Altitude]
                .into_iter()
                .filter_map(|c| self.slot_deviation(f, c, false))
                .collect();
            if d.len() < 3 {
                continue;
            }
            for k in 0..n {
                let e = (d[0][k].powi(2) + d[1][k].powi(2) + d[2][k].powi(2)).sqrt();
                out[k] = out[k].max(e);
            }
        }
        out
    }
}

/// A trace row's time as the trace files (and the Python package's trace)
/// hold it: k·dt rounded to 1 ns, without the binary rounding noise of the
/// product (0.3, not 0.30000000000000004).
pub fn trace_time(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

/// Earliest sample time after which `values` stay at or below `tol` (None if
/// the last value is above it).
pub fn settled_after(times: &[f64], values: &[f64], tol: f64) -> Option<f64> {
    match values.iter().rposition(|v| *v > tol || v.is_nan()) {
        None => times.first().copied(),
        Some(k) if k + 1 < times.len() => Some(times[k + 1]),
        Some(_) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_columns_come_from_the_channel_table() {
        for c in Channel::ALL {
            assert!(AGENT_COLUMNS.contains(&c.name()), "{c}");
            assert!(AGENT_COLUMNS.contains(&c.reference_column()), "{c}");
        }
    }
}
