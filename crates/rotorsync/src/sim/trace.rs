//! The recorded trace: one row every `record_every` steps, stored in one
//! preallocated row-major buffer.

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
