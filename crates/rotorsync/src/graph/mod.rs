//! The communication graph of the swarm: a weighted digraph, its adjacency,
//! in-degree and Laplacian matrices (paper Section 2.2, Eqs. 3–8), its
//! reachability structure, its spectrum, and the linear predictions of the
//! consensus modes built on that spectrum.
//!
//! Convention (Eq. 5): agents are indexed `0..n`; a directed edge
//! `(from j, to i, weight w)` means agent `i` **receives** agent `j`'s state,
//! and sets `a_ij = w`. Row `i` of every matrix lists what agent `i` receives.
//! The in-degree `d_in(i) = Σ_j a_ij` (Eqs. 6–7) and `L = Δ − A` (Eq. 8), so
//! every row of `L` sums to zero.
//!
//! * [`Digraph`] stores the in-neighbour lists once (CSR layout), so
//!   [`Digraph::neighbors_in`] and [`Digraph::laplacian_row_apply`] are
//!   allocation-free and fit the per-step consensus laws.
//! * [`reach`] adds reachability along the information flow
//!   ([`Digraph::unreachable_from`], [`Digraph::spanning_tree_roots`]).
//! * [`spectrum`] gives the Laplacian eigenvalues, computed block by block over
//!   the strongly connected components.
//! * [`modes`] turns eigenvalues into predicted consensus modes
//!   ([`ModeModel`], [`ModePrediction`]) and ramp-tracking lags.
//! * [`slowest`] finds the slowest mode of a large graph without dense
//!   matrices ([`Digraph::reduced_laplacian_slowest_mode`]) and bounds the
//!   fastest ([`Digraph::gershgorin_bound`]).
//! * [`delay`] gives the delay margins of the consensus channels: uniform
//!   delay (per eigenvalue, continuous and sampled), neighbours' delay
//!   (frequency sweep), bounds for large graphs.
//!
//! Scenario files give a graph as an edge list over agent ids or as an
//! adjacency matrix ([`crate::scenario::schema::GraphSection`]).

pub mod delay;
pub mod generate;
pub mod modes;
pub mod reach;
pub mod slowest;
pub mod spectrum;

pub use modes::{ModeModel, ModePrediction, ramp_lag};
pub use slowest::{SlowestMode, SlowestModeError, SlowestOptions};

use nalgebra::DMatrix;

/// Complex numbers as used for eigenvalues and mode roots: nalgebra's
/// re-export of `num_complex::Complex<f64>` (num-complex 0.4).
pub type Complex64 = nalgebra::Complex<f64>;

/// Why a graph could not be built or analysed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GraphError {
    /// An edge names an agent outside `0..agents`.
    #[error("edge ({from} -> {to}) names an agent outside 0..{agents}")]
    EdgeOutOfRange {
        /// Sending agent j.
        from: usize,
        /// Receiving agent i.
        to: usize,
        /// Number of agents.
        agents: usize,
    },
    /// An edge from an agent to itself.
    #[error("edge ({agent} -> {agent}) is a self loop; agents do not receive from themselves")]
    SelfLoop {
        /// The agent.
        agent: usize,
    },
    /// A weight that is negative, infinite or NaN.
    #[error("edge ({from} -> {to}) has weight {weight}; weights must be finite and non-negative")]
    InvalidWeight {
        /// Sending agent j.
        from: usize,
        /// Receiving agent i.
        to: usize,
        /// The offending weight.
        weight: f64,
    },
    /// The same ordered pair given twice.
    #[error("edge ({from} -> {to}) is given more than once")]
    DuplicateEdge {
        /// Sending agent j.
        from: usize,
        /// Receiving agent i.
        to: usize,
    },
    /// A matrix row whose length differs from the number of rows.
    #[error("matrix row {row} has {len} entries; a square matrix of {rows} rows needs {rows}")]
    NotSquare {
        /// Row index.
        row: usize,
        /// Its length.
        len: usize,
        /// Number of rows.
        rows: usize,
    },
    /// A nonzero diagonal entry of an adjacency matrix.
    #[error("adjacency row {row} has {value} on the diagonal; it must be 0 (no self loops)")]
    NonZeroDiagonal {
        /// Row index.
        row: usize,
        /// The diagonal entry.
        value: f64,
    },
    /// An adjacency entry (or negated off-diagonal Laplacian entry) that is
    /// negative, infinite or NaN.
    #[error(
        "matrix entry ({row}, {col}) = {value} gives edge ({col} -> {row}) a weight that is \
         negative or not finite"
    )]
    InvalidEntry {
        /// Row index (receiving agent).
        row: usize,
        /// Column index (sending agent).
        col: usize,
        /// The entry as written.
        value: f64,
    },
    /// A Laplacian row whose diagonal is not the in-degree (row sum not zero).
    #[error(
        "Laplacian row {row} has diagonal {diagonal} but its off-diagonal entries give \
         in-degree {in_degree}; rows of L must sum to zero"
    )]
    RowSumNonZero {
        /// Row index.
        row: usize,
        /// The diagonal entry as written.
        diagonal: f64,
        /// Minus the sum of the off-diagonal entries.
        in_degree: f64,
    },
    /// An agent index (leader, root) outside `0..agents`.
    #[error("agent {agent} is outside 0..{agents}")]
    AgentOutOfRange {
        /// The index given.
        agent: usize,
        /// Number of agents.
        agents: usize,
    },
    /// Some agents cannot receive, even indirectly, from the given root.
    #[error("agents {unreachable:?} receive no information, even indirectly, from agent {root}")]
    NotSpanning {
        /// The root (leader).
        root: usize,
        /// The agents it cannot reach.
        unreachable: Vec<usize>,
    },
    /// The Schur iteration for the eigenvalues did not converge.
    #[error("eigenvalue iteration did not converge on a {size}×{size} Laplacian block")]
    EigenNoConvergence {
        /// Size of the block.
        size: usize,
    },
}

/// A weighted digraph 𝒟 on agents `0..n` (Section 2.2), stored as
/// in-neighbour lists: agent `i`'s list holds `(j, a_ij)` for every edge
/// `j → i` with positive weight, sorted by `j`.
#[derive(Clone, Debug, PartialEq)]
pub struct Digraph {
    /// `offsets[i]..offsets[i + 1]` indexes agent i's in-neighbours in `inn`.
    offsets: Vec<usize>,
    /// Flat in-neighbour list: `(j, a_ij)`.
    inn: Vec<(usize, f64)>,
    /// Weighted in-degrees d_in(i), Eq. (7).
    degree: Vec<f64>,
    /// Out-neighbour lists (who receives from j), same CSR layout; used by
    /// the reachability searches.
    out_offsets: Vec<usize>,
    /// Flat out-neighbour list: receivers `i` of each sender `j`.
    out: Vec<usize>,
}

impl Digraph {
    /// A graph of `n` agents and no edges.
    pub fn new(n: usize) -> Self {
        Self::build(n, Vec::new())
    }

    /// Builds a graph from `(from j, to i, weight a_ij)` edges: agent `i`
    /// receives from agent `j` with weight `a_ij` (Eq. 5).
    ///
    /// Rejects agents outside `0..n`, self loops, negative or non-finite
    /// weights and a pair given twice. A zero weight is accepted and means
    /// "no edge" (so an edge can be switched off in a scenario file).
    ///
    /// O(n + E): the edges are ordered by two counting sorts, not a comparison sort.
    pub fn from_edges(n: usize, edges: &[(usize, usize, f64)]) -> Result<Self, GraphError> {
        for &(from, to, weight) in edges {
            if from >= n || to >= n {
                return Err(GraphError::EdgeOutOfRange {
                    from,
                    to,
                    agents: n,
                });
            }
            if from == to {
                return Err(GraphError::SelfLoop { agent: from });
            }
            if !weight.is_finite() || weight < 0.0 {
                return Err(GraphError::InvalidWeight { from, to, weight });
            }
        }
        let mut kept = sorted_by_receiver(n, edges);
        if let Some(w) = kept
            .windows(2)
            .find(|w| w[0].0 == w[1].0 && w[0].1 == w[1].1)
        {
            return Err(GraphError::DuplicateEdge {
                from: w[0].1,
                to: w[0].0,
            });
        }
        kept.retain(|&(_, _, w)| w > 0.0);
        Ok(Self::build(n, kept))
    }

    /// Builds a graph from its adjacency matrix, row `i` = what agent `i`
    /// receives (`rows[i][j] = a_ij`, Eq. 5). The matrix must be square with
    /// a zero diagonal and finite non-negative entries; zeros mean no edge.
    pub fn from_adjacency<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self, GraphError> {
        Self::from_square(rows, |i, row, kept| {
            for (j, &value) in row.iter().enumerate() {
                if i == j {
                    if value != 0.0 {
                        return Err(GraphError::NonZeroDiagonal { row: i, value });
                    }
                } else if !value.is_finite() || value < 0.0 {
                    return Err(GraphError::InvalidEntry {
                        row: i,
                        col: j,
                        value,
                    });
                } else if value > 0.0 {
                    kept.push((i, j, value));
                }
            }
            Ok(())
        })
    }

    /// Builds a graph from its Laplacian `L = Δ − A` (Eq. 8), as the paper
    /// prints it: off-diagonal entries `−a_ij ≤ 0`, and each diagonal entry
    /// equal to the row's in-degree (rows sum to zero, checked to a relative
    /// tolerance of 1e-9).
    pub fn from_laplacian<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self, GraphError> {
        Self::from_square(rows, |i, row, kept| {
            let mut in_degree = 0.0;
            for (j, &value) in row.iter().enumerate() {
                if i == j {
                    continue;
                }
                let weight = -value;
                if !weight.is_finite() || weight < 0.0 {
                    return Err(GraphError::InvalidEntry {
                        row: i,
                        col: j,
                        value,
                    });
                }
                if weight > 0.0 {
                    kept.push((i, j, weight));
                    in_degree += weight;
                }
            }
            let diagonal = row[i];
            if !diagonal.is_finite() || (diagonal - in_degree).abs() > 1e-9 * in_degree.max(1.0) {
                return Err(GraphError::RowSumNonZero {
                    row: i,
                    diagonal,
                    in_degree,
                });
            }
            Ok(())
        })
    }

    /// A graph from an n×n matrix read row by row: `row(i, row, kept)`
    /// checks row i and pushes its `(i, j, a_ij)` edges, in column order.
    fn from_square<R: AsRef<[f64]>>(
        rows: &[R],
        mut row: impl FnMut(usize, &[f64], &mut Vec<(usize, usize, f64)>) -> Result<(), GraphError>,
    ) -> Result<Self, GraphError> {
        let n = rows.len();
        let mut kept = Vec::new();
        for (i, r) in rows.iter().enumerate() {
            let r = r.as_ref();
            if r.len() != n {
                return Err(GraphError::NotSquare {
                    row: i,
                    len: r.len(),
                    rows: n,
                });
            }
            row(i, r, &mut kept)?;
        }
        Ok(Self::build(n, kept))
    }

    /// The leader–follower graph of Figure 7: leader 0 sends to followers 1
    /// and 2, which exchange both ways, all weights 1. Its Laplacian is the
    /// paper's `[[0,0,0],[−1,2,−1],[−1,−1,2]]`.
    pub fn paper_figure7() -> Self {
        Self::build(3, vec![(1, 0, 1.0), (1, 2, 1.0), (2, 0, 1.0), (2, 1, 1.0)])
    }

    /// Builds the CSR lists from `(to, from, weight)` triples that are already
    /// validated, sorted by `(to, from)`, unique and with positive weights.
    fn build(n: usize, kept: Vec<(usize, usize, f64)>) -> Self {
        debug_assert!(
            kept.windows(2).all(|w| (w[0].0, w[0].1) < (w[1].0, w[1].1)),
            "edges not sorted by (to, from) or not unique"
        );
        let mut offsets = vec![0; n + 1];
        let mut out_count = vec![0usize; n + 1];
        for &(to, from, _) in &kept {
            offsets[to + 1] += 1;
            out_count[from + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
            out_count[i + 1] += out_count[i];
        }
        let inn: Vec<(usize, f64)> = kept.iter().map(|&(_, from, w)| (from, w)).collect();
        let degree = (0..n)
            .map(|i| inn[offsets[i]..offsets[i + 1]].iter().map(|e| e.1).sum())
            .collect();
        let out_offsets = out_count.clone();
        let mut fill = out_count;
        let mut out = vec![0; kept.len()];
        // `kept` is sorted by receiver, so each sender's list comes out sorted.
        for &(to, from, _) in &kept {
            out[fill[from]] = to;
            fill[from] += 1;
        }
        Digraph {
            offsets,
            inn,
            degree,
            out_offsets,
            out,
        }
    }

    /// Number of agents n.
    pub fn len(&self) -> usize {
        self.degree.len()
    }

    /// True for a graph of no agents.
    pub fn is_empty(&self) -> bool {
        self.degree.is_empty()
    }

    /// Number of edges (with positive weight).
    pub fn edge_count(&self) -> usize {
        self.inn.len()
    }

    /// All edges as `(from j, to i, a_ij)`, ordered by receiver, then sender.
    pub fn edges(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        (0..self.len()).flat_map(move |i| self.neighbors_in(i).map(move |(j, w)| (j, i, w)))
    }

    /// The adjacency weight `a_ij` (Eq. 5): how strongly agent `i` receives
    /// from agent `j`; 0 when there is no edge `j → i`.
    ///
    /// # Panics
    /// If `i >= len()` (like slice indexing). An out-of-range `j` gives 0.
    pub fn weight(&self, i: usize, j: usize) -> f64 {
        let row = self.in_slice(i);
        match row.binary_search_by_key(&j, |e| e.0) {
            Ok(k) => row[k].1,
            Err(_) => 0.0,
        }
    }

    /// Agent `i`'s in-neighbours `(j, a_ij)`, sorted by `j`. Hot path:
    /// allocation-free, reads the lists built once at construction.
    ///
    /// # Panics
    /// If `i >= len()` (like slice indexing).
    #[inline]
    pub fn neighbors_in(&self, i: usize) -> std::iter::Copied<std::slice::Iter<'_, (usize, f64)>> {
        self.in_slice(i).iter().copied()
    }

    /// Agent `i`'s in-neighbours `(j, a_ij)` as a slice, sorted by `j`.
    ///
    /// # Panics
    /// If `i >= len()`.
    #[inline]
    pub fn in_slice(&self, i: usize) -> &[(usize, f64)] {
        &self.inn[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Position in the CSR edge list of agent `i`'s first in-edge: its
    /// in-neighbours are the edges `in_start(i)..in_start(i) +
    /// in_slice(i).len()`, in [`Digraph::edges`] order (per-edge data of a
    /// graph, such as the network's received samples, is indexed so).
    ///
    /// # Panics
    /// If `i >= len()`.
    #[inline]
    pub fn in_start(&self, i: usize) -> usize {
        self.offsets[i]
    }

    /// The agents that receive directly from `j` (edges `j → i`), sorted.
    ///
    /// # Panics
    /// If `j >= len()`.
    pub fn receivers(&self, j: usize) -> &[usize] {
        &self.out[self.out_offsets[j]..self.out_offsets[j + 1]]
    }

    /// Weighted in-degree `d_in(i) = Σ_j a_ij` (Eq. 7), which is also the
    /// Laplacian diagonal `ℓ_ii`.
    ///
    /// # Panics
    /// If `i >= len()`.
    #[inline]
    pub fn in_degree_of(&self, i: usize) -> f64 {
        self.degree[i]
    }

    /// `(L x)_i = Σ_j a_ij (x_i − x_j)` (Eq. 8 applied to one agent). The
    /// consensus laws use `−(L x)_i`. Hot path: allocation-free.
    ///
    /// # Panics
    /// If `i >= len()` or `x` is shorter than `len()`.
    #[inline]
    pub fn laplacian_row_apply(&self, i: usize, x: &[f64]) -> f64 {
        let xi = x[i];
        self.neighbors_in(i).map(|(j, w)| w * (xi - x[j])).sum()
    }

    /// The adjacency matrix A(𝒟) of Eq. (5): `[A]_ij = a_ij`.
    pub fn adjacency(&self) -> DMatrix<f64> {
        let n = self.len();
        let mut a = DMatrix::zeros(n, n);
        for (j, i, w) in self.edges() {
            a[(i, j)] = w;
        }
        a
    }

    /// The in-degree matrix Δ(𝒟) of Eq. (6): diagonal, `Δ_ii = d_in(i)`.
    pub fn in_degree(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&self.degree))
    }

    /// The Laplacian `L = Δ − A` of Eq. (8).
    pub fn laplacian(&self) -> DMatrix<f64> {
        let mut l = self.in_degree();
        for (j, i, w) in self.edges() {
            l[(i, j)] -= w;
        }
        l
    }

    /// The followers' block of the Laplacian: `L` with the leader's row and
    /// column removed (rows and columns keep the order of the remaining
    /// agents). For Figure 7 this is `[[2, −1], [−1, 2]]`.
    pub fn reduced_laplacian(&self, leader: usize) -> Result<DMatrix<f64>, GraphError> {
        self.check_agent(leader)?;
        Ok(self.laplacian().remove_row(leader).remove_column(leader))
    }

    /// `Ok` if `agent` names an agent of this graph.
    fn check_agent(&self, agent: usize) -> Result<(), GraphError> {
        if agent < self.len() {
            Ok(())
        } else {
            Err(GraphError::AgentOutOfRange {
                agent,
                agents: self.len(),
            })
        }
    }
}

/// Validated edges `(from, to, weight)` as `(to, from, weight)` sorted by
/// `(to, from)`, equal pairs in input order: a stable counting sort by sender,
/// then one by receiver (LSD radix), O(n + E). `from` and `to` must be `< n`.
fn sorted_by_receiver(n: usize, edges: &[(usize, usize, f64)]) -> Vec<(usize, usize, f64)> {
    let flipped: Vec<_> = edges.iter().map(|&(from, to, w)| (to, from, w)).collect();
    let by_sender = counting_sort(n, &flipped, |e| e.1);
    counting_sort(n, &by_sender, |e| e.0)
}

/// Stable counting sort of `items` by `key`, which must be `< n`.
fn counting_sort(
    n: usize,
    items: &[(usize, usize, f64)],
    key: impl Fn(&(usize, usize, f64)) -> usize,
) -> Vec<(usize, usize, f64)> {
    let mut next = vec![0usize; n + 1];
    for e in items {
        next[key(e) + 1] += 1;
    }
    for k in 0..n {
        next[k + 1] += next[k];
    }
    let mut out = vec![(0, 0, 0.0); items.len()];
    for e in items {
        let k = key(e);
        out[next[k]] = *e;
        next[k] += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::dmatrix;

    #[test]
    fn figure7_matrices() {
        let g =
            Digraph::from_edges(3, &[(0, 1, 1.0), (0, 2, 1.0), (1, 2, 1.0), (2, 1, 1.0)]).unwrap();
        assert_eq!(g, Digraph::paper_figure7());
        assert_eq!(
            g.laplacian(),
            dmatrix![0.0, 0.0, 0.0; -1.0, 2.0, -1.0; -1.0, -1.0, 2.0]
        );
        assert_eq!(
            g.adjacency(),
            dmatrix![0.0, 0.0, 0.0; 1.0, 0.0, 1.0; 1.0, 1.0, 0.0]
        );
        assert_eq!(
            g.in_degree(),
            DMatrix::from_diagonal(&nalgebra::dvector![0.0, 2.0, 2.0])
        );
        assert_eq!(
            g.reduced_laplacian(0).unwrap(),
            dmatrix![2.0, -1.0; -1.0, 2.0]
        );
        assert_eq!(g.weight(1, 0), 1.0);
        assert_eq!(g.weight(0, 1), 0.0);
        assert_eq!(
            g.neighbors_in(2).collect::<Vec<_>>(),
            vec![(0, 1.0), (1, 1.0)]
        );
        assert_eq!(g.neighbors_in(0).count(), 0);
        assert_eq!(g.receivers(0), &[1, 2]);
        assert_eq!(g.edge_count(), 4);
        assert_eq!(g.in_degree_of(1), 2.0);
    }

    #[test]
    fn three_constructors_agree_and_laplacian_round_trips() {
        let edges = [
            (0, 1, 0.5),
            (2, 1, 2.0),
            (1, 3, 1.5),
            (3, 2, 1.0),
            (0, 3, 0.25),
        ];
        let g = Digraph::from_edges(4, &edges).unwrap();
        let a = g.adjacency();
        let rows: Vec<Vec<f64>> = a.row_iter().map(|r| r.iter().copied().collect()).collect();
        assert_eq!(Digraph::from_adjacency(&rows).unwrap(), g);
        let l = g.laplacian();
        let lrows: Vec<Vec<f64>> = l.row_iter().map(|r| r.iter().copied().collect()).collect();
        assert_eq!(Digraph::from_laplacian(&lrows).unwrap(), g);
        // Rows of L sum to zero; L = Δ − A.
        for r in l.row_iter() {
            assert!(r.sum().abs() < 1e-15);
        }
        assert_eq!(l, g.in_degree() - a);
        let mut e: Vec<_> = g.edges().collect();
        e.sort_by_key(|&(j, i, _)| (j, i));
        let mut want = edges.to_vec();
        want.sort_by_key(|&(j, i, _)| (j, i));
        assert_eq!(e, want);
    }

    #[test]
    fn laplacian_row_apply_matches_matrix_product() {
        let g =
            Digraph::from_edges(4, &[(0, 1, 0.5), (2, 1, 2.0), (1, 3, 1.5), (3, 2, 1.0)]).unwrap();
        let x = [0.3, -1.2, 2.5, 0.7];
        let lx = g.laplacian() * nalgebra::DVector::from_column_slice(&x);
        for i in 0..4 {
            assert!((g.laplacian_row_apply(i, &x) - lx[i]).abs() < 1e-14);
        }
    }

    #[test]
    fn edge_order_does_not_matter() {
        // The counting sorts give the same graph, and find the same duplicate,
        // whatever order the edges come in.
        let mut edges = vec![
            (3, 0, 1.0),
            (0, 1, 0.5),
            (2, 1, 2.0),
            (1, 3, 1.5),
            (3, 2, 1.0),
            (0, 3, 0.25),
            (1, 2, 0.0),
        ];
        let g = Digraph::from_edges(4, &edges).unwrap();
        edges.reverse();
        assert_eq!(Digraph::from_edges(4, &edges).unwrap(), g);
        edges.rotate_left(3);
        assert_eq!(Digraph::from_edges(4, &edges).unwrap(), g);
        assert_eq!(
            g.edges().collect::<Vec<_>>(),
            vec![
                (3, 0, 1.0),
                (0, 1, 0.5),
                (2, 1, 2.0),
                (3, 2, 1.0),
                (0, 3, 0.25),
                (1, 3, 1.5)
            ]
        );
        edges.push((2, 1, 1.0));
        assert_eq!(
            Digraph::from_edges(4, &edges).unwrap_err(),
            GraphError::DuplicateEdge { from: 2, to: 1 }
        );
    }

    #[test]
    fn zero_weight_means_no_edge() {
        let g = Digraph::from_edges(3, &[(0, 1, 0.0), (0, 2, 1.0)]).unwrap();
        assert_eq!(g.edge_count(), 1);
        assert_eq!(g.receivers(0), &[2]);
    }

    #[test]
    fn edge_errors() {
        use GraphError::*;
        let e = |edges: &[(usize, usize, f64)]| Digraph::from_edges(3, edges).unwrap_err();
        assert_eq!(
            e(&[(0, 3, 1.0)]),
            EdgeOutOfRange {
                from: 0,
                to: 3,
                agents: 3
            }
        );
        assert_eq!(e(&[(1, 1, 1.0)]), SelfLoop { agent: 1 });
        assert!(matches!(
            e(&[(0, 1, -1.0)]),
            InvalidWeight { from: 0, to: 1, .. }
        ));
        assert!(matches!(e(&[(0, 1, f64::NAN)]), InvalidWeight { .. }));
        assert!(matches!(e(&[(0, 1, f64::INFINITY)]), InvalidWeight { .. }));
        assert_eq!(
            e(&[(0, 1, 1.0), (2, 1, 1.0), (0, 1, 0.5)]),
            DuplicateEdge { from: 0, to: 1 }
        );
        let msg = e(&[(0, 1, 1.0), (0, 1, 1.0)]).to_string();
        assert_eq!(msg, "edge (0 -> 1) is given more than once");
        assert!(!msg.contains('\n'));
    }

    #[test]
    fn matrix_errors() {
        use GraphError::*;
        assert_eq!(
            Digraph::from_adjacency(&[vec![0.0, 1.0], vec![0.0]]).unwrap_err(),
            NotSquare {
                row: 1,
                len: 1,
                rows: 2
            }
        );
        assert_eq!(
            Digraph::from_adjacency(&[[1.0, 1.0], [0.0, 0.0]]).unwrap_err(),
            NonZeroDiagonal { row: 0, value: 1.0 }
        );
        assert!(matches!(
            Digraph::from_adjacency(&[[0.0, -1.0], [0.0, 0.0]]).unwrap_err(),
            InvalidEntry { row: 0, col: 1, .. }
        ));
        assert!(matches!(
            Digraph::from_adjacency(&[[0.0, f64::NAN], [0.0, 0.0]]).unwrap_err(),
            InvalidEntry { .. }
        ));
        // Positive off-diagonal Laplacian entry = negative weight.
        assert!(matches!(
            Digraph::from_laplacian(&[[0.0, 0.0], [1.0, -1.0]]).unwrap_err(),
            InvalidEntry { row: 1, col: 0, .. }
        ));
        assert!(matches!(
            Digraph::from_laplacian(&[[0.0, 0.0], [-1.0, 2.0]]).unwrap_err(),
            RowSumNonZero { row: 1, .. }
        ));
        assert_eq!(
            Digraph::paper_figure7().reduced_laplacian(3).unwrap_err(),
            AgentOutOfRange {
                agent: 3,
                agents: 3
            }
        );
    }

    #[test]
    fn empty_graph() {
        let g = Digraph::new(0);
        assert!(g.is_empty());
        assert_eq!(g.laplacian().nrows(), 0);
        let g = Digraph::new(2);
        assert_eq!(g.len(), 2);
        assert_eq!(g.laplacian(), DMatrix::zeros(2, 2));
    }
}
