//! The slowest consensus mode of a large graph without dense matrices, and a
//! bound on the fastest one: O(N + E) memory, O(E) work per iteration.
//!
//! **Leader–follower** ([`Digraph::reduced_laplacian_slowest_mode`]). When
//! every follower hears from the leader, the followers' block `L_g` of the
//! Laplacian (the leader's row and column removed) is a nonsingular
//! M-matrix: `L_g = s·I − P` with `P ≥ 0` for `s ≥ max d_in`. By
//! Perron–Frobenius its eigenvalue of least real part, `λ_min = s − ρ(P)`,
//! is real and positive. It sets the slowest consensus mode of the
//! followers' errors.
//!
//! **Method.** Three steps, each chosen for robustness rather than speed:
//!
//! 1. *Strongly connected components* ([`Digraph::strongly_connected_components`],
//!    Tarjan, O(N + E)). Ordered topologically, `L_g` is block lower
//!    triangular, so `λ_min` is the least of the blocks' `λ_min`. A block of
//!    one agent gives its in-degree exactly; this is also what keeps chains
//!    and trees exact, whose `L_g` is defective (a Jordan block of size N − 1
//!    on a chain, on which any vector iteration converges only like 1/k).
//!    Blocks whose Gershgorin lower bound (the least weight an agent of the
//!    block receives from outside it) is above the best value found so far
//!    are skipped.
//! 2. *A thick-restarted Krylov iteration* on each larger block: generalized
//!    Davidson with the residual as expansion vector (so the search space
//!    is the Krylov space of the block, as in Arnoldi), Rayleigh–Ritz on the
//!    small projected matrix (nalgebra's Schur decomposition, at most
//!    [`SUBSPACE_MAX`]² entries), and a restart that keeps the Ritz vectors
//!    of the [`KEEP`] leftmost Ritz values plus the previous Ritz vector
//!    (GD+1, Stathopoulos 2007). Shifted power iteration on `s·I − L_g`
//!    converges like `(1 − gap/s)^k`; a Krylov space of the same size
//!    converges roughly like `(1 − √(gap/s))^k`, which is what makes a
//!    10 000-agent lattice tractable. Inverse iteration would need a sparse
//!    factorisation (fill-in grows like N² on random graphs) or an inner
//!    iterative solve of increasingly ill-conditioned systems. Unlike an
//!    implicitly restarted Arnoldi, this restart needs no Schur reordering:
//!    the projected matrix is recomputed from the kept vectors exactly.
//!    nalgebra has no sparse eigensolver and faer's Krylov–Schur would add a
//!    large dependency for one function; the iteration here is ~150 lines.
//!    Each block is first balanced by a diagonal similarity (Osborne's
//!    sweeps, O(E log d) each): on graphs where
//!    information drifts one way the Perron vector spans many orders of
//!    magnitude and, unbalanced, the iteration settled on different values
//!    from run to run on a 10 000-agent nearest-neighbour lattice; balanced,
//!    it converges to one, inside a tight certified enclosure.
//! 3. *A certificate.* For any positive vector `x` and a nonnegative `P`,
//!    `min_i (Px)_i/x_i ≤ ρ(P) ≤ max_i (Px)_i/x_i` (Collatz–Wielandt), so
//!    `min_i (L_g x)_i/x_i ≤ λ_min ≤ max_i (L_g x)_i/x_i`. Evaluated at
//!    `|u|` for the converged Ritz vector `u`, this gives an enclosure that
//!    does not depend on the iteration being right ([`SlowestMode::enclosure`]).
//!    An answer above the enclosure's upper end, or a Ritz vector with
//!    entries of both signs (the Perron vector is positive), is refused
//!    ([`SlowestModeError::NotPerron`]).
//!
//! The iteration stops when the residual `‖L_g u − θu‖` (with `‖u‖ = 1`) is
//! below [`SlowestOptions::tolerance`]·θ (or a floor of 10³·ε times the
//! block's largest in-degree, the rounding level of the product), and gives
//! up after [`SlowestOptions::max_iterations`] products on one block
//! ([`SlowestModeError::NoConvergence`]).
//!
//! **Leaderless** ([`Digraph::laplacian_slowest_nonzero_mode`]). With a
//! directed spanning tree, `L` has a simple zero eigenvalue, in the source
//! component of the condensation (the spanning-tree roots); every other
//! block is a nonsingular M-matrix and is handled as above. In the root
//! block the wanted value is its second eigenvalue, which need not be real.
//! It is computed when the root block is a single agent (nothing to
//! compute) or symmetric (undirected links of equal weights both ways): the
//! algebraic connectivity, by the same iteration on `L_R + (σ/m)·1·1ᵀ`,
//! which moves the zero eigenvalue to `σ > 2·max d_in` and leaves the others
//! in place (Brauer); the residual then bounds the distance to an
//! eigenvalue. A directed root block of several agents is refused
//! ([`SlowestModeError::DirectedRoot`]): no certified sparse method is used
//! for the least nonzero real part of a general nonsymmetric singular
//! M-matrix (it can be complex, and Krylov estimates of it have no
//! guaranteed error); the dense path gives it for moderate sizes.
//!
//! The fastest mode is bounded by [`Digraph::gershgorin_bound`].

use super::{Complex64, Digraph, GraphError};
use nalgebra::{DMatrix, DVector};

/// Largest dimension of the search space of the Krylov iteration (its
/// memory is `2·SUBSPACE_MAX` vectors of the block's size).
pub const SUBSPACE_MAX: usize = 40;

/// Ritz vectors kept at a restart (the leftmost Ritz values), besides the
/// previous Ritz vector.
pub const KEEP: usize = 12;

/// Stopping rule of the iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlowestOptions {
    /// Relative residual `‖L u − θu‖ / θ` (with `‖u‖ = 1`) at which the
    /// iteration stops. Default 1e-11.
    pub tolerance: f64,
    /// Matrix–vector products allowed on one strongly connected component
    /// before giving up. Default 20 000.
    pub max_iterations: usize,
}

impl Default for SlowestOptions {
    fn default() -> Self {
        SlowestOptions {
            tolerance: 1e-11,
            max_iterations: 20_000,
        }
    }
}

/// The eigenvalue of least real part of a Laplacian block, found sparsely.
#[derive(Clone, Debug, PartialEq)]
pub struct SlowestMode {
    /// The eigenvalue λ (real): λ_min of the followers' block, or the least
    /// nonzero eigenvalue of a leaderless `L` ([`Digraph::laplacian_slowest_nonzero_mode`]).
    pub lambda: f64,
    /// `[lo, hi]` holding λ. For a nonsingular M-matrix block
    /// (Collatz–Wielandt at `|u|`), and for a single agent (exact), it holds
    /// the block's λ_min for certain; for a symmetric root block of a
    /// leaderless graph it is `θ ± ‖r‖`, which holds *an* eigenvalue.
    /// Over several blocks, it is the least `lo` and the least `hi`.
    pub enclosure: (f64, f64),
    /// Matrix–vector products, summed over the blocks iterated on.
    pub iterations: usize,
    /// `‖L u − λu‖ / λ` of the block that gives λ (0 for a single agent).
    pub relative_residual: f64,
    /// Number of agents in the strongly connected component λ comes from.
    pub component_size: usize,
    /// The lowest-numbered agent of that component.
    pub agent: usize,
}

/// Why the slowest mode was not found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SlowestModeError {
    /// Out-of-range leader, or followers the leader does not reach.
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// No consensus mode to compute: no follower, or a single agent.
    #[error("no consensus mode: the graph has no agent besides the root")]
    NoModes,
    /// A leaderless graph without a directed spanning tree (several zero eigenvalues).
    #[error("the leaderless graph has no directed spanning tree: several eigenvalues are zero")]
    NoSpanningTree,
    /// The iteration hit its limit.
    #[error(
        "the slowest-mode iteration did not converge on a component of {size} agents in \
         {iterations} iterations (relative residual {residual:.1e}, tolerance {tolerance:.0e})"
    )]
    NoConvergence {
        /// Agents in the component.
        size: usize,
        /// Products made on it.
        iterations: usize,
        /// Best relative residual reached.
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
    /// The iteration converged to an eigenvalue above the Collatz–Wielandt
    /// upper bound of λ_min, or to one whose vector changes sign: another
    /// eigenvalue than the Perron one.
    #[error(
        "the slowest-mode iteration converged to {lambda} on a component of {size} agents, \
         which is not its least eigenvalue (certified upper bound {upper}, or an eigenvector \
         that changes sign)"
    )]
    NotPerron {
        /// Agents in the component.
        size: usize,
        /// The value found.
        lambda: f64,
        /// The upper bound it breaks.
        upper: f64,
    },
    /// Leaderless, with a directed root component of several agents.
    #[error(
        "the root component of {size} agents is directed: its least nonzero eigenvalue can be \
         complex and is not computed sparsely"
    )]
    DirectedRoot {
        /// Agents in the root component.
        size: usize,
    },
}

/// A converged eigenpair of one block.
struct Eigenpair {
    theta: f64,
    vector: Vec<f64>,
    iterations: usize,
    residual: f64,
}

/// One strongly connected block of `L` (rows and columns of its members,
/// diagonal = full in-degree), optionally with `shift/m·1·1ᵀ` added.
struct Block<'a> {
    g: &'a Digraph,
    members: &'a [usize],
    comp: &'a [usize],
    id: usize,
    local: &'a [usize],
    rank_one: f64,
    /// Diagonal similarity `S` (local indices): the block iterated on is
    /// `S⁻¹ B S`, entries `b_ij·s_j/s_i`, the same eigenvalues. Empty: `S = I`.
    balance: Vec<f64>,
}

impl Block<'_> {
    fn len(&self) -> usize {
        self.members.len()
    }

    /// `y = B x`, O(edges into the block).
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        for (r, &i) in self.members.iter().enumerate() {
            let mut s = 0.0;
            for (j, w) in self.g.neighbors_in(i) {
                if self.comp[j] == self.id {
                    let c = self.local[j];
                    s += w * x[c] * self.balance.get(c).map_or(1.0, |b| b / self.balance[r]);
                }
            }
            y[r] = self.g.in_degree_of(i) * x[r] - s;
        }
        if self.rank_one != 0.0 {
            let add = self.rank_one * x.iter().sum::<f64>();
            y.iter_mut().for_each(|v| *v += add);
        }
    }

    /// Osborne's balancing (Parlett & Reinsch 1969; Osborne 1960) of the
    /// off-diagonal part: sweeps scale each member so that the weight its
    /// row gives and its column receives are equal. A graph with a drift
    /// (information flowing mostly one way, as in nearest-neighbour graphs
    /// with ties broken by index) has a Perron vector that spans many
    /// orders of magnitude and eigenvalues that are ill-conditioned in the
    /// norm; balancing evens both out, leaves the eigenvalues and the
    /// M-matrix sign pattern unchanged, and costs O(E log d) per sweep.
    fn balance(&mut self) {
        const SWEEPS: usize = 30;
        let n = self.len();
        let mut s = vec![1.0f64; n];
        for _ in 0..SWEEPS {
            let mut changed = false;
            for (r, &i) in self.members.iter().enumerate() {
                let row: f64 = self
                    .g
                    .neighbors_in(i)
                    .filter(|&(j, _)| self.comp[j] == self.id)
                    .map(|(j, w)| w * s[self.local[j]])
                    .sum::<f64>()
                    / s[r];
                let col: f64 = self
                    .g
                    .receivers(i)
                    .iter()
                    .filter(|&&k| self.comp[k] == self.id)
                    .map(|&k| self.g.weight(k, i) / s[self.local[k]])
                    .sum::<f64>()
                    * s[r];
                if row > 0.0 && col > 0.0 {
                    let f = (row / col).sqrt();
                    if !(0.95..=1.05).contains(&f) {
                        changed = true;
                    }
                    s[r] *= f;
                }
            }
            if !changed {
                break;
            }
        }
        // Keep the scale near 1 (the geometric mean), away from overflow.
        let mean = (s.iter().map(|v| v.ln()).sum::<f64>() / n as f64).exp();
        s.iter_mut().for_each(|v| *v /= mean);
        if s.iter().all(|v| v.is_finite() && *v > 0.0) {
            self.balance = s;
        }
    }

    /// Largest in-degree of the members: the scale of the block's entries.
    fn scale(&self) -> f64 {
        self.members
            .iter()
            .map(|&i| self.g.in_degree_of(i))
            .fold(0.0, f64::max)
    }

    /// Gershgorin lower bound on the real parts: the least weight a member
    /// receives from outside the block (no rank-one term).
    fn lower_bound(&self) -> f64 {
        self.members
            .iter()
            .map(|&i| {
                self.g
                    .neighbors_in(i)
                    .filter(|&(j, _)| self.comp[j] != self.id)
                    .map(|(_, w)| w)
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Collatz–Wielandt enclosure of λ_min at `|u|`, and `min d_in`
    /// (λ_min of an M-matrix is at most its least diagonal entry).
    fn enclosure(&self, u: &[f64]) -> (f64, f64) {
        let x: Vec<f64> = u.iter().map(|v| v.abs()).collect();
        let mut bx = vec![0.0; x.len()];
        self.apply(&x, &mut bx);
        let (mut lo, mut hi) = (0.0, f64::INFINITY);
        if x.iter().all(|&v| v > 0.0) {
            lo = f64::INFINITY;
            hi = f64::NEG_INFINITY;
            for (b, v) in bx.iter().zip(&x) {
                let q = b / v;
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        let min_d = self
            .members
            .iter()
            .map(|&i| self.g.in_degree_of(i))
            .fold(f64::INFINITY, f64::min);
        (lo.max(0.0), hi.min(min_d))
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// An eigenvector of the small dense `h` for its eigenvalue `z`, by two
/// steps of inverse iteration with a slightly perturbed shift.
fn small_eigenvector(h: &DMatrix<f64>, z: Complex64) -> DVector<Complex64> {
    let k = h.nrows();
    let hn = h.norm().max(f64::MIN_POSITIVE);
    let hc = h.map(|v| Complex64::new(v, 0.0));
    let mut delta = 1e-13 * hn;
    loop {
        let shift = z + Complex64::new(delta, if z.im == 0.0 { 0.0 } else { delta });
        let m = &hc - DMatrix::<Complex64>::identity(k, k) * shift;
        let lu = m.lu();
        let mut x = DVector::from_fn(k, |i, _| Complex64::new(1.0 + 0.01 * i as f64, 0.0));
        let mut ok = true;
        for _ in 0..2 {
            match lu.solve(&x) {
                Some(y) if y.iter().all(|c| c.re.is_finite() && c.im.is_finite()) => {
                    let n = y.norm();
                    if n == 0.0 {
                        ok = false;
                        break;
                    }
                    x = y / Complex64::new(n, 0.0);
                }
                _ => {
                    ok = false;
                    break;
                }
            }
        }
        if ok || delta > hn {
            return x;
        }
        delta *= 1e3;
    }
}

/// Leftmost real eigenvalue of `block` by the thick-restarted Krylov
/// (generalized Davidson) iteration of the module docs, from `start`.
fn leftmost(
    block: &Block<'_>,
    start: Vec<f64>,
    opts: &SlowestOptions,
) -> Result<Eigenpair, SlowestModeError> {
    let n = block.len();
    let mmax = SUBSPACE_MAX.min(n);
    let floor = 1e3 * f64::EPSILON * block.scale();
    let mut v = vec![0.0; mmax * n];
    let mut w = vec![0.0; mmax * n];
    let mut h = DMatrix::<f64>::zeros(mmax, mmax);
    let mut k = 0;
    let mut t = start;
    let mut prev: Option<DVector<f64>> = None;
    let mut iterations = 0;
    let mut best = f64::INFINITY;
    let mut fresh = 0u64;
    loop {
        // Expand: orthogonalise t against the basis (twice is enough).
        let t0 = norm(&t);
        for _ in 0..2 {
            for c in 0..k {
                let col = &v[c * n..(c + 1) * n];
                let d = dot(col, &t);
                t.iter_mut().zip(col).for_each(|(a, b)| *a -= d * b);
            }
        }
        let nt = norm(&t);
        if nt <= 1e-10 * t0 || !nt.is_finite() || nt.is_nan() {
            // t lies in the basis: take a fresh deterministic direction.
            fresh += 1;
            t = (0..n)
                .map(|r| {
                    let x = (r as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15 ^ fresh);
                    (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .collect();
            continue;
        }
        t.iter_mut().for_each(|a| *a /= nt);
        v[k * n..(k + 1) * n].copy_from_slice(&t);
        let (vk, wk) = (&v[k * n..(k + 1) * n], &mut w[k * n..(k + 1) * n]);
        block.apply(vk, wk);
        iterations += 1;
        for c in 0..=k {
            let vc = &v[c * n..(c + 1) * n];
            let wc = &w[c * n..(c + 1) * n];
            h[(c, k)] = dot(vc, &w[k * n..(k + 1) * n]);
            h[(k, c)] = dot(&v[k * n..(k + 1) * n], wc);
        }
        k += 1;

        // Rayleigh–Ritz on the k-dimensional space.
        let hk = h.view((0, 0), (k, k)).clone_owned();
        let schur = nalgebra::linalg::Schur::try_new(hk.clone(), f64::EPSILON, 1000 * k).ok_or(
            SlowestModeError::NoConvergence {
                size: n,
                iterations,
                residual: best,
                tolerance: opts.tolerance,
            },
        )?;
        let mut ritz: Vec<Complex64> = schur.complex_eigenvalues().iter().copied().collect();
        ritz.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        let wanted = ritz
            .iter()
            .copied()
            .find(|z| z.im == 0.0)
            .unwrap_or(ritz[0]);
        let y: DVector<f64> = {
            let c = small_eigenvector(&hk, wanted);
            let y = c.map(|z| z.re);
            let ny = y.norm();
            if ny > 0.0 {
                y / ny
            } else {
                c.map(|z| z.im).normalize()
            }
        };
        let theta = if wanted.im == 0.0 {
            wanted.re
        } else {
            y.dot(&(&hk * &y))
        };
        // Ritz vector u = V y, its product B u = W y and the residual.
        let mut u = vec![0.0; n];
        let mut r = vec![0.0; n];
        for c in 0..k {
            let (vc, wc) = (&v[c * n..(c + 1) * n], &w[c * n..(c + 1) * n]);
            let yc = y[c];
            for q in 0..n {
                u[q] += yc * vc[q];
                r[q] += yc * wc[q];
            }
        }
        r.iter_mut().zip(&u).for_each(|(a, b)| *a -= theta * b);
        let rn = norm(&r);
        let size = theta.abs().max(floor);
        best = best.min(rn / size);
        if wanted.im == 0.0 && (rn <= opts.tolerance * theta.abs() || rn <= floor || k == n) {
            return Ok(Eigenpair {
                theta,
                vector: u,
                iterations,
                residual: rn / size,
            });
        }
        if iterations >= opts.max_iterations {
            return Err(SlowestModeError::NoConvergence {
                size: n,
                iterations,
                residual: best,
                tolerance: opts.tolerance,
            });
        }
        if k == mmax {
            // Thick restart: the wanted Ritz vector, the previous one, and
            // the Ritz vectors (real and imaginary parts) of the leftmost
            // Ritz values, orthonormalised in the coordinates of the basis.
            let mut cols: Vec<DVector<f64>> = vec![y.clone()];
            if let Some(p) = &prev {
                cols.push(p.clone());
            }
            for z in ritz.iter().filter(|z| z.im >= 0.0 && **z != wanted) {
                if cols.len() >= KEEP + 2 {
                    break;
                }
                let c = small_eigenvector(&hk, *z);
                cols.push(c.map(|q| q.re));
                if z.im != 0.0 {
                    cols.push(c.map(|q| q.im));
                }
            }
            let mut basis: Vec<DVector<f64>> = Vec::new();
            for mut c in cols {
                for _ in 0..2 {
                    for b in &basis {
                        let d = b.dot(&c);
                        c.axpy(-d, b, 1.0);
                    }
                }
                let nc = c.norm();
                if nc > 1e-8 {
                    basis.push(c / nc);
                }
            }
            let p = basis.len();
            let y_mat = DMatrix::from_columns(&basis);
            let mut nv = vec![0.0; p * n];
            let mut nw = vec![0.0; p * n];
            for (q, col) in basis.iter().enumerate() {
                for c in 0..k {
                    let coef = col[c];
                    if coef == 0.0 {
                        continue;
                    }
                    let (vc, wc) = (&v[c * n..(c + 1) * n], &w[c * n..(c + 1) * n]);
                    let (dv, dw) = (&mut nv[q * n..(q + 1) * n], &mut nw[q * n..(q + 1) * n]);
                    for s in 0..n {
                        dv[s] += coef * vc[s];
                        dw[s] += coef * wc[s];
                    }
                }
            }
            v[..p * n].copy_from_slice(&nv);
            w[..p * n].copy_from_slice(&nw);
            let hp = y_mat.transpose() * &hk * &y_mat;
            h.fill(0.0);
            h.view_mut((0, 0), (p, p)).copy_from(&hp);
            k = p;
            // The wanted vector is the first kept one: e_1 in the new basis.
            let mut e1 = DVector::zeros(p + 1);
            e1[0] = 1.0;
            prev = Some(e1);
        } else {
            let mut p = y.clone();
            p = p.insert_row(k, 0.0);
            prev = Some(p);
        }
        t = r;
    }
}

impl Digraph {
    /// Bound on the modulus of every eigenvalue of the Laplacian `L`
    /// (`leader = None`) or of its followers' block, the leader's row and
    /// column removed (`Some(leader)`), by Gershgorin's disks: row `i` has
    /// centre `d_in(i)` and radius `Σ_{j kept} a_ij`, so
    /// `|λ| ≤ max_i (d_in(i) + Σ_{j kept} a_ij) ≤ 2·max_i d_in(i)` (equal to
    /// `2·max d_in` for `L`), and `0 ≤ Re λ` as well. It bounds the fastest
    /// mode: delay margins and first-order step limits (`π/(2λ_max)`) can
    /// use it when the spectrum is too large to compute. O(E).
    pub fn gershgorin_bound(&self, leader: Option<usize>) -> Result<f64, GraphError> {
        if let Some(l) = leader {
            self.check_agent(l)?;
        }
        Ok((0..self.len())
            .filter(|&i| Some(i) != leader)
            .map(|i| {
                let r: f64 = self
                    .neighbors_in(i)
                    .filter(|&(j, _)| Some(j) != leader)
                    .map(|(_, w)| w)
                    .sum();
                self.in_degree_of(i) + r
            })
            .fold(0.0, f64::max))
    }

    /// The eigenvalue of least real part of the followers' block of `L`
    /// (the leader's row and column removed; the least of
    /// [`Digraph::reduced_laplacian_eigenvalues`]), found without dense
    /// matrices (module docs: components, Krylov iteration, Collatz–Wielandt
    /// enclosure). Real and positive. Errs if the leader is out of range,
    /// if it does not reach every other agent ([`GraphError::NotSpanning`]),
    /// without followers, or if the iteration fails.
    pub fn reduced_laplacian_slowest_mode(
        &self,
        leader: usize,
        opts: &SlowestOptions,
    ) -> Result<SlowestMode, SlowestModeError> {
        self.check_agent(leader)?;
        let unreachable = self.unreachable_from(leader);
        if !unreachable.is_empty() {
            return Err(GraphError::NotSpanning {
                root: leader,
                unreachable,
            }
            .into());
        }
        if self.len() < 2 {
            return Err(SlowestModeError::NoModes);
        }
        let mut keep = vec![true; self.len()];
        keep[leader] = false;
        self.slowest_over_components(&keep, None, opts)
    }

    /// The least nonzero eigenvalue of `L` for a leaderless graph with a
    /// directed spanning tree (module docs): the least of the nonsingular
    /// blocks' λ_min and, for a root component of several agents, its
    /// algebraic connectivity when the root component is symmetric. Errs
    /// ([`SlowestModeError::DirectedRoot`]) for a directed root component
    /// of several agents, and without a spanning tree or with one agent.
    pub fn laplacian_slowest_nonzero_mode(
        &self,
        opts: &SlowestOptions,
    ) -> Result<SlowestMode, SlowestModeError> {
        let roots = self.spanning_tree_roots();
        if roots.is_empty() {
            return Err(SlowestModeError::NoSpanningTree);
        }
        if self.len() < 2 {
            return Err(SlowestModeError::NoModes);
        }
        if roots.len() > 1 {
            let symmetric = roots.iter().all(|&i| {
                self.neighbors_in(i).all(|(j, w)| {
                    // Inside the root component every edge has its mirror.
                    roots.binary_search(&j).is_err() || self.weight(j, i) == w
                })
            });
            if !symmetric {
                return Err(SlowestModeError::DirectedRoot { size: roots.len() });
            }
        }
        self.slowest_over_components(&vec![true; self.len()], Some(&roots), opts)
    }

    /// The slowest consensus mode λ_min of a team with `leader` (or none):
    /// [`Digraph::reduced_laplacian_slowest_mode`] with a leader,
    /// [`Digraph::laplacian_slowest_nonzero_mode`] without, the mode that
    /// `check` prints and a study's `predicted.*` columns use.
    pub fn slowest_consensus_mode(
        &self,
        leader: Option<usize>,
        opts: &SlowestOptions,
    ) -> Result<SlowestMode, SlowestModeError> {
        match leader {
            Some(l) => self.reduced_laplacian_slowest_mode(l, opts),
            None => self.laplacian_slowest_nonzero_mode(opts),
        }
    }

    /// λ_min over the strongly connected blocks of `L[S, S]`, S = `keep`;
    /// `root` (leaderless) is the singular source block, whose second
    /// eigenvalue is taken (it must be symmetric when it has several agents).
    fn slowest_over_components(
        &self,
        keep: &[bool],
        root: Option<&[usize]>,
        opts: &SlowestOptions,
    ) -> Result<SlowestMode, SlowestModeError> {
        let (comp, count) = self.components_within(keep);
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); count];
        let mut local = vec![usize::MAX; self.len()];
        for (i, &c) in comp.iter().enumerate() {
            if keep[i] {
                local[i] = members[c].len();
                members[c].push(i);
            }
        }
        let bound = self.gershgorin_bound(None)?;
        let mut best: Option<SlowestMode> = None;
        let mut iterations = 0;
        let (mut lo_min, mut hi_min) = (f64::INFINITY, f64::INFINITY);
        // Components from the smallest lower bound up: the best is found early.
        let mut order: Vec<(f64, usize)> = Vec::with_capacity(count);
        for (id, m) in members.iter().enumerate() {
            let is_root = root.is_some_and(|r| r.first() == m.first());
            let b = Block {
                g: self,
                members: m,
                comp: &comp,
                id,
                local: &local,
                rank_one: 0.0,
                balance: Vec::new(),
            };
            order.push((if is_root { 0.0 } else { b.lower_bound() }, id));
        }
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(lower, id) in &order {
            let m = &members[id];
            if best.as_ref().is_some_and(|b| lower >= b.lambda) {
                continue;
            }
            let is_root = root.is_some_and(|r| r.first() == m.first());
            let found = if m.len() == 1 {
                if is_root {
                    continue; // the zero eigenvalue: the agreement value
                }
                let d = self.in_degree_of(m[0]);
                (d, (d, d), 0.0)
            } else {
                let n = m.len();
                let mut block = Block {
                    g: self,
                    members: m,
                    comp: &comp,
                    id,
                    local: &local,
                    rank_one: if is_root {
                        (2.0 * bound + 1.0) / n as f64
                    } else {
                        0.0
                    },
                    balance: Vec::new(),
                };
                if !is_root {
                    block.balance();
                }
                let start: Vec<f64> = if is_root {
                    // Orthogonal to 1, the eigenvector moved to σ.
                    let s: Vec<f64> = (0..n)
                        .map(|r| ((r * 7919 + 13) % 1009) as f64 / 1009.0)
                        .collect();
                    let mean = s.iter().sum::<f64>() / n as f64;
                    s.iter().map(|x| x - mean).collect()
                } else {
                    vec![1.0; n]
                };
                let pair = leftmost(&block, start, opts)?;
                iterations += pair.iterations;
                let abs_residual = pair.residual * pair.theta.abs();
                let enclosure = if is_root {
                    (pair.theta - abs_residual, pair.theta + abs_residual)
                } else {
                    let e = block.enclosure(&pair.vector);
                    let slack = 1e-9 * pair.theta.abs() + 1e3 * f64::EPSILON * block.scale();
                    // The Perron vector is positive: an order-one entry of
                    // the other sign means another eigenvector was found.
                    let (sum, big) = pair
                        .vector
                        .iter()
                        .fold((0.0, 0.0f64), |(s, m), v| (s + v, m.max(v.abs())));
                    let sign = if sum < 0.0 { -1.0 } else { 1.0 };
                    let wrong_sign = pair.vector.iter().any(|v| sign * v < -1e-4 * big);
                    if pair.theta > e.1 + slack || wrong_sign {
                        return Err(SlowestModeError::NotPerron {
                            size: n,
                            lambda: pair.theta,
                            upper: e.1,
                        });
                    }
                    e
                };
                (pair.theta, enclosure, pair.residual)
            };
            let (lambda, enclosure, relative_residual) = found;
            lo_min = lo_min.min(enclosure.0);
            hi_min = hi_min.min(enclosure.1);
            if best.as_ref().is_none_or(|b| lambda < b.lambda) {
                best = Some(SlowestMode {
                    lambda,
                    enclosure,
                    iterations: 0,
                    relative_residual,
                    component_size: m.len(),
                    agent: m[0],
                });
            }
        }
        let mut best = best.ok_or(SlowestModeError::NoModes)?;
        best.iterations = iterations;
        best.enclosure = (lo_min, hi_min);
        Ok(best)
    }
}

#[cfg(test)]
mod tests {
    use super::super::Digraph;
    use super::*;

    fn dense_min(g: &Digraph, leader: usize) -> f64 {
        g.reduced_laplacian_eigenvalues(leader)
            .unwrap()
            .iter()
            .map(|z| z.re)
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn figure7() {
        let g = Digraph::paper_figure7();
        let m = g
            .reduced_laplacian_slowest_mode(0, &SlowestOptions::default())
            .unwrap();
        assert!((m.lambda - 1.0).abs() < 1e-12, "{m:?}");
        assert!(m.enclosure.0 <= 1.0 + 1e-12 && 1.0 - 1e-12 <= m.enclosure.1);
        assert_eq!(m.component_size, 2);
        assert_eq!(g.gershgorin_bound(None).unwrap(), 4.0);
        assert_eq!(g.gershgorin_bound(Some(0)).unwrap(), 3.0);
        assert!(g.gershgorin_bound(Some(3)).is_err());
    }

    #[test]
    fn directed_cycle_of_followers() {
        // Leader 0 → 1; followers 1 → 2 → 3 → 1: a complex pair and a real λ_min.
        let g =
            Digraph::from_edges(4, &[(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1.0), (3, 1, 1.0)]).unwrap();
        let m = g
            .reduced_laplacian_slowest_mode(0, &SlowestOptions::default())
            .unwrap();
        let want = dense_min(&g, 0);
        assert!((m.lambda - want).abs() < 1e-12 * want, "{m:?} vs {want}");
        assert!(m.enclosure.0 <= want && want <= m.enclosure.1);
    }

    #[test]
    fn leaderless_symmetric_and_directed_roots() {
        // Undirected path 0 – 1 – 2: eigenvalues 0, 1, 3.
        let g =
            Digraph::from_edges(3, &[(0, 1, 1.0), (1, 0, 1.0), (1, 2, 1.0), (2, 1, 1.0)]).unwrap();
        let m = g
            .laplacian_slowest_nonzero_mode(&SlowestOptions::default())
            .unwrap();
        assert!((m.lambda - 1.0).abs() < 1e-12, "{m:?}");
        // A directed ring is refused; a star from agent 0 is exact.
        let ring = Digraph::from_edges(3, &[(0, 1, 1.0), (1, 2, 1.0), (2, 0, 1.0)]).unwrap();
        assert_eq!(
            ring.laplacian_slowest_nonzero_mode(&SlowestOptions::default()),
            Err(SlowestModeError::DirectedRoot { size: 3 })
        );
        let star = Digraph::from_edges(3, &[(0, 1, 2.0), (0, 2, 0.5)]).unwrap();
        let m = star
            .laplacian_slowest_nonzero_mode(&SlowestOptions::default())
            .unwrap();
        assert_eq!((m.lambda, m.agent, m.iterations), (0.5, 2, 0));
        let cut = Digraph::from_edges(3, &[(0, 1, 1.0)]).unwrap();
        assert_eq!(
            cut.laplacian_slowest_nonzero_mode(&SlowestOptions::default()),
            Err(SlowestModeError::NoSpanningTree)
        );
    }
}
