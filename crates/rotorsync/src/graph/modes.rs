//! Linear predictions of the consensus modes (PAPER-NOTES, "Linear
//! predictions"), used to check the simulation against theory.
//!
//! A consensus channel linearised as
//! `q̈_i = −a·q̇_i − b·(L q̇)_i − c·(L q)_i` decouples along the eigenvectors
//! of the relevant Laplacian block: each eigenvalue λ gives the mode
//! polynomial `s² + (a + b·λ)·s + c·λ` ([`ModeModel`]). Instances:
//!
//! * x / y, Eq. (26): `a = k_x`, `b = 0`, `c = K_x` ([`ModeModel::translational`]);
//! * altitude, Eq. (29) on `h = −z` with thrust/m: `a = 0`, `b = K_z2/m`,
//!   `c = K_z1/m` ([`ModeModel::altitude`]);
//! * yaw, Eq. (32): `a = 0`, `b = K_ψ2/I_zz`, `c = K_ψ1/I_zz` ([`ModeModel::yaw`]).
//!
//! For the followers' errors relative to a leader use
//! [`super::Digraph::reduced_laplacian_eigenvalues`]; for leaderless
//! consensus use the full spectrum (λ = 0 is the agreement value, not an
//! error mode).

use super::{Complex64, Digraph, GraphError};
use serde::Serialize;

/// The linearised consensus channel `q̈_i = −a·q̇_i − b·(L q̇)_i − c·(L q)_i`
/// behind Eqs. (26), (29) and (32): each Laplacian eigenvalue λ gives the
/// mode polynomial `s² + (a + b·λ)·s + c·λ`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ModeModel {
    /// Absolute velocity damping (`k_x` in Eq. 26).
    pub a: f64,
    /// Relative velocity coupling through `L q̇`.
    pub b: f64,
    /// Relative position coupling through `L q`.
    pub c: f64,
}

/// One predicted consensus mode: the roots of `s² + (a + b·λ)·s + c·λ` for one
/// Laplacian eigenvalue λ and what they imply in time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModePrediction {
    /// The Laplacian eigenvalue λ.
    pub lambda: Complex64,
    /// The two roots, slowest (largest real part) first.
    pub roots: [Complex64; 2],
    /// `−max Re(root)`, in 1/s: the rate at which the mode's envelope decays.
    /// Positive iff the mode is stable.
    pub decay_rate: f64,
    /// `1/decay_rate`, in seconds; infinite when the mode does not decay.
    pub time_constant: f64,
    /// `4/decay_rate`, in seconds: the time for the slowest root's envelope
    /// `e^{−σt}` to fall below e⁻⁴ ≈ 1.8 % (the usual "2 % settling time").
    /// It is an approximation: it ignores the other root, the residues (how
    /// strongly the initial condition excites each root) and the polynomial
    /// factor of a repeated root. Infinite when the mode does not decay.
    pub settling_time_2pct: f64,
    /// True when the roots have a non-negligible imaginary part (relative
    /// 1e-9), i.e. the mode oscillates.
    pub oscillatory: bool,
}

impl ModePrediction {
    /// True when both roots lie in the open left half-plane.
    pub fn is_stable(&self) -> bool {
        self.decay_rate > 0.0
    }
}

impl ModeModel {
    /// x or y channel of Eq. (26): `U = −k·ẋ_i − K·(L x)_i`, so `a = k`,
    /// `b = 0`, `c = K` (Table 7: k_x = 4.0259, K_x = 0.9798).
    pub fn translational(k: f64, big_k: f64) -> Self {
        ModeModel {
            a: k,
            b: 0.0,
            c: big_k,
        }
    }

    /// Altitude channel of Eq. (29) applied to `h = −z` with thrust/m as the
    /// acceleration: `a = 0`, `b = K_z2/m`, `c = K_z1/m`
    /// (Table 7: K_z1 = 14169.9808, K_z2 = 427.2904; Table 2: m = 0.964).
    pub fn altitude(k_z1: f64, k_z2: f64, m: f64) -> Self {
        ModeModel {
            a: 0.0,
            b: k_z2 / m,
            c: k_z1 / m,
        }
    }

    /// Yaw channel of Eq. (32): `a = 0`, `b = K_ψ2/I_zz`, `c = K_ψ1/I_zz`
    /// (Table 7: K_ψ1 = 13.8067, K_ψ2 = 0.5709; Table 2: I_zz = 1.476e-2).
    pub fn yaw(k_psi1: f64, k_psi2: f64, i_zz: f64) -> Self {
        ModeModel {
            a: 0.0,
            b: k_psi2 / i_zz,
            c: k_psi1 / i_zz,
        }
    }

    /// Roots of `s² + (a + b·λ)·s + c·λ`, slowest (largest real part) first,
    /// ties by imaginary part ([`quadratic_roots`]).
    pub fn roots(&self, lambda: Complex64) -> [Complex64; 2] {
        quadratic_roots(
            Complex64::new(self.a, 0.0) + lambda * self.b,
            lambda * self.c,
        )
    }

    /// The uniform-delay characteristic quasi-polynomial of one mode,
    /// `s² + a·s + λ·(b·s + c)·e^{−sτ}`: the whole consensus term delayed, the
    /// agent's own velocity damping `a` not ([`super::delay`]).
    pub fn uniform_delay(&self) -> super::delay::DelayQuasiPolynomial {
        super::delay::DelayQuasiPolynomial {
            p1: self.a,
            p0: 0.0,
            q1: self.b,
            q0: self.c,
        }
    }

    /// Predicted mode for one eigenvalue λ.
    pub fn predict_one(&self, lambda: Complex64) -> ModePrediction {
        let roots = self.roots(lambda);
        let decay_rate = -roots[0].re.max(roots[1].re);
        let (time_constant, settling_time_2pct) = if decay_rate > 0.0 {
            (1.0 / decay_rate, 4.0 / decay_rate)
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        let oscillatory = roots.iter().any(|r| r.im.abs() > 1e-9 * r.norm());
        ModePrediction {
            lambda,
            roots,
            decay_rate,
            time_constant,
            settling_time_2pct,
            oscillatory,
        }
    }

    /// Predicted modes, one per eigenvalue, in the given order.
    pub fn predict(&self, lambdas: &[Complex64]) -> Vec<ModePrediction> {
        lambdas.iter().map(|&l| self.predict_one(l)).collect()
    }

    /// Steady lag of a follower behind a leader ramping at `slope` when its
    /// followers' block has `L_ff·1 = 1` (true for Figure 7): `a·slope/c`.
    /// Zero for the altitude and yaw channels (`a = 0`); [`ramp_lag`] for x/y.
    pub fn ramp_lag(&self, slope: f64) -> f64 {
        self.a * slope / self.c
    }

    /// Steady lags δ_i of every agent behind a leader that moves at constant
    /// `slope` (so `q_i = slope·t − δ_i` once settled; the leader's δ is 0).
    /// Setting `q̈ = 0`, `q̇_i = slope` in the channel equation gives
    /// `L_ff·δ_F = (a·slope/c)·1`, solved here. Formation offsets ρ do not
    /// change δ. Errs if the leader is out of range or some follower does not
    /// hear from it (then `L_ff` is singular).
    pub fn ramp_lags(
        &self,
        graph: &Digraph,
        leader: usize,
        slope: f64,
    ) -> Result<Vec<f64>, GraphError> {
        let l_ff = graph.reduced_laplacian(leader)?;
        let unreachable = graph.unreachable_from(leader);
        if !unreachable.is_empty() {
            return Err(GraphError::NotSpanning {
                root: leader,
                unreachable,
            });
        }
        let n_f = l_ff.nrows();
        let rhs = nalgebra::DVector::from_element(n_f, self.ramp_lag(slope));
        let delta = l_ff.lu().solve(&rhs).ok_or(GraphError::NotSpanning {
            root: leader,
            unreachable: Vec::new(),
        })?;
        let mut out = Vec::with_capacity(graph.len());
        out.extend(delta.iter().take(leader).copied());
        out.push(0.0);
        out.extend(delta.iter().skip(leader).copied());
        Ok(out)
    }
}

/// Steady lag of a follower in the x or y channel (Eq. 26) behind a leader
/// ramping at `slope`, for a followers' block with `L_ff·1 = 1` (Figure 7):
/// `k·slope/K` (≈ 0.041 m for x at slope 0.01 with Table 7's gains).
pub fn ramp_lag(k: f64, big_k: f64, slope: f64) -> f64 {
    k * slope / big_k
}

/// Roots of the complex quadratic `s² + p·s + q`, slowest (largest real
/// part) first, ties by imaginary part. Numerically stable: the coefficients
/// are scaled to unit size, the larger-magnitude root comes from
/// `−(p + sign·√(p² − 4q))/2` without cancellation, and the other from the
/// product of the roots `q`. Both NaN if a coefficient is not finite; a
/// double root at 0 if both are zero.
pub fn quadratic_roots(p: Complex64, q: Complex64) -> [Complex64; 2] {
    let scale = p.norm().max(q.norm().sqrt());
    if scale == 0.0 || !scale.is_finite() {
        // Both coefficients zero (double root at 0), or non-finite input.
        let z = if scale == 0.0 {
            Complex64::new(0.0, 0.0)
        } else {
            Complex64::new(f64::NAN, f64::NAN)
        };
        return [z, z];
    }
    let (ps, qs) = (p / scale, q / scale / scale);
    let mut d = (ps * ps - qs * 4.0).sqrt();
    if (ps.conj() * d).re < 0.0 {
        d = -d;
    }
    let big = -(ps + d) / 2.0;
    // `d` is aligned with `ps`, so |big| ≥ |ps|/2; big = 0 only if ps = qs = 0.
    let small = if big.norm() == 0.0 {
        Complex64::new(0.0, 0.0)
    } else {
        qs / big
    };
    // `+ 0.0` turns a signed zero into +0.
    let tidy = |z: Complex64| Complex64::new(z.re * scale + 0.0, z.im * scale + 0.0);
    let mut r = [tidy(big), tidy(small)];
    if r[1].re > r[0].re || (r[1].re == r[0].re && r[1].im > r[0].im) {
        r.swap(0, 1);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::super::{Complex64, Digraph};
    use super::*;
    use approx::assert_relative_eq;

    use crate::paper::{CONSENSUS_GAINS as TABLE7, VEHICLE as TABLE2};

    const KX: f64 = TABLE7.k_x;
    const BIG_KX: f64 = TABLE7.K_x;
    const KZ1: f64 = TABLE7.K_z1;
    const KZ2: f64 = TABLE7.K_z2;
    const M: f64 = TABLE2.m;
    const KPSI1: f64 = TABLE7.K_psi1;
    const KPSI2: f64 = TABLE7.K_psi2;
    const IZZ: f64 = TABLE2.izz;

    fn re(z: f64) -> Complex64 {
        Complex64::new(z, 0.0)
    }

    /// Residual of the mode polynomial, relative to its coefficient sizes.
    fn residual(m: &ModeModel, lambda: Complex64, s: Complex64) -> f64 {
        let p = Complex64::new(m.a, 0.0) + lambda * m.b;
        let q = lambda * m.c;
        (s * s + p * s + q).norm() / (s.norm().powi(2) + p.norm() * s.norm() + q.norm())
    }

    #[test]
    fn table7_x_modes_on_figure7() {
        let lambdas = Digraph::paper_figure7()
            .reduced_laplacian_eigenvalues(0)
            .unwrap();
        let x = ModeModel::translational(KX, BIG_KX);
        let p = x.predict(&lambdas);
        assert_eq!(p.len(), 2);
        // λ = 1: slow root ≈ −0.26 (about 15 s to settle).
        assert_relative_eq!(p[0].lambda.re, 1.0, epsilon = 1e-12);
        assert_relative_eq!(p[0].roots[0].re, -0.2601, epsilon = 1e-3);
        assert_relative_eq!(p[0].roots[1].re, -3.7658, epsilon = 1e-3);
        assert_relative_eq!(p[0].decay_rate, 0.2601, epsilon = 1e-3);
        assert_relative_eq!(p[0].settling_time_2pct, 4.0 / p[0].decay_rate);
        assert!(p[0].settling_time_2pct > 14.0 && p[0].settling_time_2pct < 16.0);
        // λ = 3: ≈ −0.96 and −3.07 (Table 9's symmetric start: "< 4 s").
        assert_relative_eq!(p[1].roots[0].re, -0.958, epsilon = 2e-3);
        assert_relative_eq!(p[1].roots[1].re, -3.068, epsilon = 2e-3);
        for m in &p {
            assert!(!m.oscillatory && m.is_stable());
            assert_relative_eq!(m.time_constant, 1.0 / m.decay_rate);
            for &s in &m.roots {
                assert!(residual(&x, m.lambda, s) < 1e-14);
            }
            // Vieta: product of the roots = c·λ, sum = −(a + b·λ).
            assert_relative_eq!(
                (m.roots[0] * m.roots[1]).re,
                BIG_KX * m.lambda.re,
                epsilon = 1e-12
            );
            assert_relative_eq!((m.roots[0] + m.roots[1]).re, -KX, epsilon = 1e-12);
        }
    }

    #[test]
    fn table7_altitude_and_yaw_modes() {
        let h = ModeModel::altitude(KZ1, KZ2, M);
        let [r1, r2] = h.roots(re(1.0));
        assert_relative_eq!(r1.re, -36.1, epsilon = 0.2);
        assert_relative_eq!(r2.re, -407.1, epsilon = 0.5);
        let [r1, r2] = h.roots(re(3.0));
        assert_relative_eq!(r1.re, -34.0, epsilon = 0.2);
        assert_relative_eq!(r2.re, -1295.7, epsilon = 1.0);
        for l in [1.0, 3.0] {
            for s in h.roots(re(l)) {
                assert_eq!(s.im, 0.0);
                assert!(residual(&h, re(l), s) < 1e-14);
            }
        }
        // Altitude settles well within the paper's "< 0.5 s".
        assert!(h.predict_one(re(1.0)).settling_time_2pct < 0.5);
        // Yaw: s² + 38.68·λ·s + 935.4·λ, underdamped at λ = 1.
        let psi = ModeModel::yaw(KPSI1, KPSI2, IZZ);
        let m = psi.predict_one(re(1.0));
        assert!(m.oscillatory);
        assert_relative_eq!(m.decay_rate, KPSI2 / IZZ / 2.0, epsilon = 1e-9);
        assert!(m.roots[0].im > 0.0 && m.roots[1] == m.roots[0].conj());
        assert!(m.settling_time_2pct < 0.5);
        for s in m.roots {
            assert!(residual(&psi, m.lambda, s) < 1e-14);
        }
    }

    #[test]
    fn ramp_lag_of_test_4_3() {
        assert_relative_eq!(ramp_lag(KX, BIG_KX, 0.01), 0.041088, epsilon = 1e-5);
        let x = ModeModel::translational(KX, BIG_KX);
        assert_relative_eq!(x.ramp_lag(0.01), ramp_lag(KX, BIG_KX, 0.01));
        let lags = x.ramp_lags(&Digraph::paper_figure7(), 0, 0.01).unwrap();
        assert_eq!(lags.len(), 3);
        assert_eq!(lags[0], 0.0);
        assert_relative_eq!(lags[1], 0.041088, epsilon = 1e-5);
        assert_relative_eq!(lags[2], 0.041088, epsilon = 1e-5);
        assert_eq!(ModeModel::altitude(KZ1, KZ2, M).ramp_lag(0.2), 0.0);
    }

    #[test]
    fn ramp_lags_on_a_chain_accumulate() {
        // Leader 1 → 0 → 2: each follower lags one more step.
        let g = Digraph::from_edges(3, &[(1, 0, 1.0), (0, 2, 1.0)]).unwrap();
        let x = ModeModel::translational(2.0, 1.0);
        let lags = x.ramp_lags(&g, 1, 0.5).unwrap();
        assert_relative_eq!(lags[0], 1.0, epsilon = 1e-12);
        assert_eq!(lags[1], 0.0);
        assert_relative_eq!(lags[2], 2.0, epsilon = 1e-12);
        let cut = Digraph::from_edges(3, &[(1, 0, 1.0)]).unwrap();
        assert_eq!(
            x.ramp_lags(&cut, 1, 0.5).unwrap_err(),
            GraphError::NotSpanning {
                root: 1,
                unreachable: vec![2]
            }
        );
    }

    #[test]
    fn complex_eigenvalues_of_a_nonsymmetric_digraph() {
        // Leader 0 → 1; followers in a directed ring 1 → 2 → 3 → 1.
        let g =
            Digraph::from_edges(4, &[(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1.0), (3, 1, 1.0)]).unwrap();
        let lambdas = g.reduced_laplacian_eigenvalues(0).unwrap();
        assert!(lambdas.iter().any(|l| l.im.abs() > 0.1));
        for model in [
            ModeModel::translational(KX, BIG_KX),
            ModeModel::altitude(KZ1, KZ2, M),
            ModeModel::yaw(KPSI1, KPSI2, IZZ),
        ] {
            for m in model.predict(&lambdas) {
                for s in m.roots {
                    assert!(residual(&model, m.lambda, s) < 1e-13, "{model:?} {m:?}");
                }
                assert!(m.roots[0].re >= m.roots[1].re);
                if m.lambda.im != 0.0 {
                    assert!(m.oscillatory);
                }
                assert!(m.is_stable(), "{model:?} {m:?}");
            }
        }
    }

    #[test]
    fn degenerate_roots() {
        let x = ModeModel::translational(KX, BIG_KX);
        // λ = 0: the agreement mode, one root at 0 (not decaying).
        let m = x.predict_one(re(0.0));
        assert_eq!(m.roots[0], re(0.0));
        assert_relative_eq!(m.roots[1].re, -KX, epsilon = 1e-12);
        assert!(!m.is_stable());
        assert_eq!(m.time_constant, f64::INFINITY);
        // a = b = c = 0: double root at 0.
        let zero = ModeModel {
            a: 0.0,
            b: 0.0,
            c: 0.0,
        };
        assert_eq!(zero.roots(re(1.0)), [re(0.0), re(0.0)]);
        // Huge coefficients do not overflow.
        let big = ModeModel {
            a: 0.0,
            b: 1e200,
            c: 1e300,
        };
        let r = big.roots(re(1.0));
        assert!(r.iter().all(|z| z.re.is_finite() && z.re < 0.0));
        assert_relative_eq!(r[0].re, -1e100, max_relative = 1e-12);
        assert_relative_eq!(r[1].re, -1e200, max_relative = 1e-12);
    }
}
