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

/// A recorded trace: `t` then [`AGENT_COLUMNS`] for each agent.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Column names (`t`, `<id>.x`, …).
    pub columns: Vec<String>,
    /// Row-major values.
    pub data: Vec<f64>,
}

impl Trace {
    /// An empty trace for these agent ids with room for `rows` rows.
    pub fn new(ids: &[String], rows: usize) -> Self {
        let mut columns = vec!["t".to_string()];
        for id in ids {
            for c in AGENT_COLUMNS {
                columns.push(format!("{id}.{c}"));
            }
        }
        let data = Vec::with_capacity(rows * columns.len());
        Trace { columns, data }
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

/// Earliest sample time after which `values` stay at or below `tol` (None if
/// the last value is above it).
pub fn settled_after(times: &[f64], values: &[f64], tol: f64) -> Option<f64> {
    match values.iter().rposition(|v| *v > tol || v.is_nan()) {
        None => times.first().copied(),
        Some(k) if k + 1 < times.len() => Some(times[k + 1]),
        Some(_) => None,
    }
}
