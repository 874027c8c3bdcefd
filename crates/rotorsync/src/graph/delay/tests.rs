//! Unit tests of the delay margins: closed forms, the characteristic
//! function at the margin, time-domain simulations of the delayed linear
//! systems on either side of it, the sampled count against the roots of the
//! sampled polynomial, the region bound against the spectrum, and the
//! neighbours sweep against the closed form where it factors.

use super::neighbours::{
    FollowerBlock, neighbours_margin, neighbours_sampled_margin, neighbours_small_gain,
};
use super::*;
use crate::graph::Digraph;
use crate::paper::{CONSENSUS_GAINS as TABLE7, VEHICLE as TABLE2};
use crate::rng::Stream;
use nalgebra::DMatrix;

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

fn paper_models() -> [ModeModel; 3] {
    [
        ModeModel::translational(TABLE7.k_x, TABLE7.K_x),
        ModeModel::altitude(TABLE7.K_z1, TABLE7.K_z2, TABLE2.m),
        ModeModel::yaw(TABLE7.K_psi1, TABLE7.K_psi2, TABLE2.izz),
    ]
}

/// Uniform draws in [lo, hi) from one test stream.
struct Draw(Stream);

impl Draw {
    fn new(key: &str) -> Self {
        Draw(Stream::keyed(11, "delay-tests", key))
    }
    fn in_range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.uniform()
    }
}

#[test]
fn x_channel_margin_has_its_closed_form() {
    // s² + a s + cλ e^{−sτ}: ω⁴ + a²ω² = c²λ², τ = atan(a/ω)/ω.
    let x = ModeModel::translational(TABLE7.k_x, TABLE7.K_x);
    for lambda in [0.37, 1.0, 3.0, 10.0, 250.0] {
        let (a, k) = (x.a, x.c);
        let w2 = (-a * a + (a.powi(4) + 4.0 * k * k * lambda * lambda).sqrt()) / 2.0;
        let w = w2.sqrt();
        let want = (a / w).atan() / w;
        let DelayMargin::Finite { tau, omega } = uniform_margin(&x, c(lambda, 0.0)) else {
            panic!("λ = {lambda}: not finite");
        };
        assert!(
            (omega.abs() - w).abs() <= 1e-12 * w,
            "λ = {lambda}: ω {omega} vs {w}"
        );
        assert!(
            (tau - want).abs() <= 1e-12 * want,
            "λ = {lambda}: τ {tau} vs {want}"
        );
    }
    // The paper's λ = 3 of Figure 7: about 1.94 s.
    let t3 = uniform_margin(&x, c(3.0, 0.0)).tau();
    assert!((1.9..2.0).contains(&t3), "{t3}");
}

#[test]
fn first_order_limit_is_olfati_saber_murray() {
    // A strongly damped x channel behaves like first-order consensus
    // ẋ = −(c/a)λ x(t − τ), whose margin is π/(2·(c/a)λ) (Olfati-Saber and
    // Murray 2004).
    let m = ModeModel::translational(1000.0, 1000.0);
    let tau = uniform_margin(&m, c(2.0, 0.0)).tau();
    let want = std::f64::consts::PI / 4.0;
    assert!((tau - want).abs() < 2e-3 * want, "{tau} vs {want}");
}

#[test]
fn an_undamped_mode_has_margin_zero() {
    // a = b = 0: s² + cλ e^{−sτ}; roots ±j√(cλ) without delay: not
    // asymptotically stable, margin 0, sampled too.
    let m = ModeModel {
        a: 0.0,
        b: 0.0,
        c: 2.0,
    };
    for l in [c(1.0, 0.0), c(3.0, 0.5)] {
        assert_eq!(uniform_margin(&m, l), DelayMargin::UnstableWithoutDelay);
        assert_eq!(uniform_margin(&m, l).tau(), 0.0);
        assert_eq!(
            uniform_sampled_margin(&m, l, 0.01),
            SampledMargin::UnstableWithoutDelay
        );
    }
    // A mode already unstable without delay: a < 0.
    let bad = ModeModel::translational(-1.0, 1.0);
    assert_eq!(
        uniform_margin(&bad, c(1.0, 0.0)),
        DelayMargin::UnstableWithoutDelay
    );
}

#[test]
fn uniform_model_always_crosses_and_the_general_form_need_not() {
    // (U) has one positive root of (D2) for any λ ≠ 0: finite.
    for m in paper_models() {
        for l in [c(0.01, 0.0), c(1.0, 2.0), c(40.0, -3.0)] {
            assert!(uniform_margin(&m, l).tau().is_finite(), "{m:?} {l}");
        }
    }
    // P = s² + 3s + 4, Q = 1 (|μ| = 1): |P(jω)|² = (4 − ω²)² + 9ω² > 1, no
    // crossing: stable for every delay.
    let p = DelayQuasiPolynomial {
        p1: 3.0,
        p0: 4.0,
        q1: 0.0,
        q0: 1.0,
    };
    assert_eq!(p.margin(c(1.0, 0.0)), DelayMargin::Unbounded);
    assert!(p.crossings(c(1.0, 0.0)).is_empty());
    assert_eq!(p.margin(c(1.0, 0.0)).tau(), f64::INFINITY);
}

/// `|P(jω) + μQ(jω)e^{−jωτ}|` relative to its terms.
fn residual(p: &DelayQuasiPolynomial, mu: Complex64, tau: f64, omega: f64) -> f64 {
    let s = c(0.0, omega);
    p.characteristic(mu, tau, s).norm() / (p.undelayed(s).norm() + (mu * p.delayed(s)).norm())
}

#[test]
fn the_characteristic_function_vanishes_at_the_margin() {
    let lambdas = [
        c(1.0, 0.0),
        c(3.0, 0.0),
        c(1.5, 0.866),
        c(1.5, -0.866),
        c(0.2, 2.0),
        c(7.0, 6.5),
    ];
    for m in paper_models().into_iter().chain([ModeModel {
        a: 0.7,
        b: 0.3,
        c: 2.0,
    }]) {
        let p = m.uniform_delay();
        for &l in &lambdas {
            let margin = uniform_margin(&m, l);
            let stable = p.roots_without_delay(l).iter().all(|r| r.re < 0.0);
            assert_eq!(
                stable,
                margin != DelayMargin::UnstableWithoutDelay,
                "{m:?} {l}"
            );
            let DelayMargin::Finite { tau, omega } = margin else {
                continue;
            };
            assert!(tau > 0.0);
            assert!(residual(&p, l, tau, omega) < 1e-12, "{m:?} {l}");
            // Every crossing is a root, and none comes earlier.
            for x in p.crossings(l) {
                assert!(residual(&p, l, x.tau, x.omega) < 1e-12);
                assert!(residual(&p, l, x.tau + x.repeat, x.omega) < 1e-9);
                assert!(x.tau >= tau);
                assert!(x.destabilising, "(U) crosses one way only");
            }
        }
        // A conjugate pair has the same margin, mirrored frequency.
        let (up, down) = (
            uniform_margin(&m, c(1.5, 0.866)),
            uniform_margin(&m, c(1.5, -0.866)),
        );
        let (
            DelayMargin::Finite { tau: t1, omega: w1 },
            DelayMargin::Finite { tau: t2, omega: w2 },
        ) = (up, down)
        else {
            panic!()
        };
        assert!((t1 - t2).abs() <= 1e-12 * t1 && (w1 + w2).abs() <= 1e-9 * w1.abs());
    }
}

/// The root of (D1) near `s0` by Newton's method.
fn newton_root(p: &DelayQuasiPolynomial, mu: Complex64, tau: f64, s0: Complex64) -> Complex64 {
    let mut s = s0;
    for _ in 0..50 {
        let f = p.characteristic(mu, tau, s);
        let e = (-s * tau).exp();
        let df = s * 2.0 + p.p1 + mu * e * (c(p.q1, 0.0) - p.delayed(s) * tau);
        s -= f / df;
    }
    s
}

#[test]
fn the_root_crosses_into_the_right_half_plane_at_the_margin() {
    for m in paper_models() {
        let p = m.uniform_delay();
        for l in [c(3.0, 0.0), c(1.0, 1.5)] {
            let DelayMargin::Finite { tau, omega } = uniform_margin(&m, l) else {
                panic!()
            };
            let before = newton_root(&p, l, tau * 0.999, c(0.0, omega));
            let after = newton_root(&p, l, tau * 1.001, c(0.0, omega));
            assert!(
                before.re < 0.0 && after.re > 0.0,
                "{m:?} {l}: {before} {after}"
            );
            assert!((before.im - omega).abs() < 0.01 * omega.abs());
        }
    }
}

/// Simulates `q̈ = acc(q, q̇, q(t−τ), q̇(t−τ))` (n complex states) from the
/// constant history `q0` (q̇ = 0) by RK4 with `h = τ/per_delay`, the
/// delayed state at half steps from cubic Hermite interpolation; returns
/// the largest |q| over `[0.4, 0.6]·t_end` and over `[0.8, 1]·t_end`.
pub(super) fn simulate_dde(
    q0: &[Complex64],
    tau: f64,
    per_delay: usize,
    t_end: f64,
    acc: impl Fn(&[Complex64], &[Complex64], &[Complex64], &[Complex64], &mut [Complex64]),
) -> (f64, f64) {
    let n = q0.len();
    let h = tau / per_delay as f64;
    let steps = (t_end / h).ceil() as usize;
    // x = (q, v) and its derivative at every grid point.
    let mut xs: Vec<Vec<Complex64>> = Vec::with_capacity(steps + 1);
    let mut dxs: Vec<Vec<Complex64>> = Vec::with_capacity(steps + 1);
    let hist: Vec<Complex64> = q0
        .iter()
        .copied()
        .chain(std::iter::repeat_n(c(0.0, 0.0), n))
        .collect();
    let zero = vec![c(0.0, 0.0); 2 * n];
    let deriv = |x: &[Complex64], xd: &[Complex64], out: &mut Vec<Complex64>| {
        out.clear();
        out.extend_from_slice(&x[n..]);
        let mut a = vec![c(0.0, 0.0); n];
        acc(&x[..n], &x[n..], &xd[..n], &xd[n..], &mut a);
        out.extend(a);
    };
    let delayed = |xs: &Vec<Vec<Complex64>>, k: isize| -> Vec<Complex64> {
        if k < 0 {
            hist.clone()
        } else {
            xs[k as usize].clone()
        }
    };
    let delayed_d = |dxs: &Vec<Vec<Complex64>>, k: isize| -> Vec<Complex64> {
        if k < 0 {
            zero.clone()
        } else {
            dxs[k as usize].clone()
        }
    };
    xs.push(hist.clone());
    let (mut early, mut late) = (0.0f64, 0.0f64);
    let mut k1 = Vec::new();
    let (mut k2, mut k3, mut k4) = (Vec::new(), Vec::new(), Vec::new());
    for step in 0..steps {
        let j = step as isize - per_delay as isize;
        let (d0, d1) = (delayed(&xs, j), delayed(&xs, j + 1));
        let (f0, f1) = (delayed_d(&dxs, j), delayed_d(&dxs, j + 1));
        let mid: Vec<Complex64> = (0..2 * n)
            .map(|i| (d0[i] + d1[i]) / 2.0 + (f0[i] - f1[i]) * (h / 8.0))
            .collect();
        let x = xs[step].clone();
        deriv(&x, &d0, &mut k1);
        let x2: Vec<Complex64> = (0..2 * n).map(|i| x[i] + k1[i] * (h / 2.0)).collect();
        deriv(&x2, &mid, &mut k2);
        let x3: Vec<Complex64> = (0..2 * n).map(|i| x[i] + k2[i] * (h / 2.0)).collect();
        deriv(&x3, &mid, &mut k3);
        let x4: Vec<Complex64> = (0..2 * n).map(|i| x[i] + k3[i] * h).collect();
        deriv(&x4, &d1, &mut k4);
        let next: Vec<Complex64> = (0..2 * n)
            .map(|i| x[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * (h / 6.0))
            .collect();
        dxs.push(k1.clone());
        let t = (step + 1) as f64 * h;
        let size = next[..n].iter().map(|z| z.norm()).fold(0.0, f64::max);
        if (0.4 * t_end..=0.6 * t_end).contains(&t) {
            early = early.max(size);
        }
        if t >= 0.8 * t_end {
            late = late.max(size);
        }
        xs.push(next);
    }
    (early, late)
}

#[test]
fn a_complex_mode_converges_below_its_margin_and_diverges_above() {
    // One mode of a directed graph, λ complex: q̈ = −a q̇ − λ(b q̇ + c q)(t − τ).
    let m = ModeModel {
        a: 1.0,
        b: 0.5,
        c: 2.0,
    };
    let l = c(1.5, 1.2);
    let tau = uniform_margin(&m, l).tau();
    for (factor, stable) in [(0.9, true), (1.1, false)] {
        let (early, late) = simulate_dde(
            &[c(1.0, 0.0)],
            factor * tau,
            100,
            400.0,
            |_, v, qd, vd, a| {
                a[0] = -v[0] * m.a - l * (vd[0] * m.b + qd[0] * m.c);
            },
        );
        if stable {
            assert!(late < 0.1 * early, "{factor}×τ*: {early} → {late}");
        } else {
            assert!(late > 10.0 * early, "{factor}×τ*: {early} → {late}");
        }
    }
}

/// Coefficients (highest power first) of `z^d D_T(z) + μ N_T(z)` (D6).
fn sampled_polynomial(
    p: &DelayQuasiPolynomial,
    mu: Complex64,
    period: f64,
    d: usize,
) -> Vec<Complex64> {
    let ([_, e1, e0], [_, n1, n0]) = p.zero_order_hold(period);
    // D_T = z² + (e1 − 2) z + (1 − e1 + e0), N_T = n1 z + (n0 − n1).
    let mut coef = vec![c(0.0, 0.0); d + 3];
    coef[0] = c(1.0, 0.0);
    coef[1] += e1 - 2.0;
    coef[2] += 1.0 - e1 + e0;
    coef[d + 1] += mu * n1;
    coef[d + 2] += mu * (n0 - n1);
    coef
}

/// Roots of a polynomial (highest power first, monic) as the eigenvalues
/// of its companion matrix.
fn polynomial_roots(coef: &[Complex64]) -> Vec<Complex64> {
    let n = coef.len() - 1;
    let mut m = DMatrix::<Complex64>::zeros(n, n);
    for j in 0..n {
        m[(0, j)] = -coef[j + 1] / coef[0];
    }
    for i in 1..n {
        m[(i, i - 1)] = c(1.0, 0.0);
    }
    nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 10_000)
        .and_then(|s| s.eigenvalues())
        .expect("companion matrix eigenvalues")
        .iter()
        .copied()
        .collect()
}

#[test]
fn the_sampled_count_matches_the_roots_of_the_sampled_polynomial() {
    // N_u(d) of (D7) against the roots of the degree-(d + 2) polynomial for
    // every d up to 60, over random loops (uniform and general, complex μ).
    let mut draw = Draw::new("sampled-count");
    let mut checked = 0;
    let mut unstable_seen = 0;
    for case in 0..80 {
        let p = DelayQuasiPolynomial {
            p1: draw.in_range(0.0, 4.0),
            p0: if case % 3 == 0 {
                draw.in_range(0.0, 3.0)
            } else {
                0.0
            },
            q1: draw.in_range(0.0, 2.0),
            q0: draw.in_range(0.2, 6.0),
        };
        let mu = c(
            draw.in_range(0.1, 4.0),
            if case % 2 == 0 {
                0.0
            } else {
                draw.in_range(-3.0, 3.0)
            },
        );
        let period = [0.02, 0.08, 0.3][case % 3];
        if !p.sampled_stable_without_delay(mu, period) {
            continue;
        }
        let (prog, endpoint) = p.sampled_crossings(mu, period);
        for d in 0..=60usize {
            let roots = polynomial_roots(&sampled_polynomial(&p, mu, period, d));
            let gap = roots
                .iter()
                .map(|z| (z.norm() - 1.0).abs())
                .fold(f64::INFINITY, f64::min);
            if gap < 1e-7 {
                continue; // a root on the circle: ambiguous
            }
            let outside = roots.iter().filter(|z| z.norm() > 1.0).count() as i64;
            let counted = unstable_count(&prog, endpoint, d as u64);
            assert_eq!(
                counted, outside,
                "case {case} d {d}: {p:?} μ {mu} T {period}"
            );
            checked += 1;
            unstable_seen += usize::from(outside > 0);
        }
        // The margin is the first d that is unstable.
        let margin = p.sampled_margin(mu, period);
        if let SampledMargin::Periods { periods, .. } = margin {
            let d = periods as usize;
            if d < 60 {
                let out = |d: usize| {
                    polynomial_roots(&sampled_polynomial(&p, mu, period, d))
                        .iter()
                        .filter(|z| z.norm() > 1.0)
                        .count()
                };
                assert!((0..=d).all(|k| out(k) == 0), "case {case}");
                assert!(out(d + 1) > 0, "case {case}");
            }
        }
    }
    assert!(
        checked > 2000 && unstable_seen > 500,
        "{checked} {unstable_seen}"
    );
}

#[test]
fn the_sampled_margin_tends_to_the_margin_less_half_a_period() {
    // For ωT ≪ 1 the hold acts as T/2 of delay: whole periods tolerated
    // ≈ (τ* − T/2)/T.
    for m in paper_models() {
        for l in [c(1.0, 0.0), c(3.0, 0.0), c(2.0, 1.0)] {
            let DelayMargin::Finite { tau, omega } = uniform_margin(&m, l) else {
                panic!()
            };
            let period = tau / 400.0;
            assert!(omega.abs() * period < 0.01);
            let SampledMargin::Periods { periods, .. } = uniform_sampled_margin(&m, l, period)
            else {
                panic!("{m:?} {l}")
            };
            let tolerated = periods as f64 * period;
            let estimate = tau - period / 2.0;
            // The first unstable delay is the first whole period past the estimate.
            assert!(
                tolerated <= estimate + 0.02 * period
                    && estimate - 0.02 * period < tolerated + period,
                "{m:?} {l}: {periods} periods of {period}, τ* = {tau}"
            );
        }
    }
}

#[test]
fn sampled_margin_edge_cases() {
    let one = c(1.0, 0.0);
    let mut zeros = 0;
    for x in [
        ModeModel::translational(2.0, 1.0),
        ModeModel {
            a: 0.0,
            b: 1.0,
            c: 1.0,
        },
        ModeModel {
            a: 0.5,
            b: 2.0,
            c: 0.5,
        },
    ] {
        let p = x.uniform_delay();
        // Roots on or outside the unit circle (x at T = 1 puts one on it: aT = 2).
        let outside = |period: f64, d: usize| {
            polynomial_roots(&sampled_polynomial(&p, one, period, d))
                .iter()
                .filter(|z| z.norm() > 1.0 - 1e-9)
                .count()
        };
        // Lengthening the period, the whole periods tolerated fall, then
        // the loop is unstable even without delay; each checked on the roots.
        let (mut zero, mut unstable) = (None, None);
        for k in 1..=400 {
            let period = 0.01 * k as f64;
            match uniform_sampled_margin(&x, one, period) {
                SampledMargin::Periods {
                    periods: 0,
                    period: t,
                } => {
                    assert_eq!(t, period);
                    assert!(
                        outside(period, 0) == 0 && outside(period, 1) > 0,
                        "T {period}"
                    );
                    zero.get_or_insert(period);
                }
                SampledMargin::UnstableWithoutDelay => {
                    assert!(outside(period, 0) > 0, "{x:?} T {period}");
                    unstable.get_or_insert(period);
                }
                SampledMargin::Periods { periods, .. } => {
                    let d = periods as usize;
                    assert!(
                        outside(period, d) == 0 && outside(period, d + 1) > 0,
                        "{x:?} T {period}"
                    );
                }
                SampledMargin::Unbounded => panic!("T {period}"),
            }
        }
        let unstable = unstable.unwrap_or_else(|| panic!("{x:?}: the hold never destabilises"));
        assert_eq!(
            uniform_sampled_margin(&x, one, unstable).first_unstable(),
            Some(0.0)
        );
        if let Some(zero) = zero {
            assert!(zero < unstable, "{zero} {unstable}");
            let m = uniform_sampled_margin(&x, one, zero);
            assert_eq!(m.tolerated(), 0.0);
            assert_eq!(m.first_unstable(), Some(zero));
            zeros += 1;
        }
    }
    assert!(zeros > 0);
    // The paper's altitude loop at dt = 1 ms (Figure 7, λ = 3): stable
    // without delay (poles near 0.97 and −0.32, PAPER-NOTES) and unstable
    // with one period.
    let h = ModeModel::altitude(TABLE7.K_z1, TABLE7.K_z2, TABLE2.m);
    let p = h.uniform_delay();
    assert!(p.sampled_stable_without_delay(c(3.0, 0.0), 1e-3));
    let roots = polynomial_roots(&sampled_polynomial(&p, c(3.0, 0.0), 1e-3, 0));
    let mut re: Vec<f64> = roots.iter().map(|z| z.re).collect();
    re.sort_by(f64::total_cmp);
    assert!(
        (re[0] + 0.32).abs() < 5e-3 && (re[1] - 0.97).abs() < 5e-3,
        "{re:?}"
    );
    let s = uniform_sampled_margin(&h, c(3.0, 0.0), 1e-3);
    let first = s.first_unstable().unwrap();
    let outside = |d: usize| {
        polynomial_roots(&sampled_polynomial(&p, c(3.0, 0.0), 1e-3, d))
            .iter()
            .filter(|z| z.norm() > 1.0)
            .count()
    };
    let d = (first / 1e-3).round() as usize;
    assert!(outside(d) > 0 && (0..d).all(|k| outside(k) == 0), "{s:?}");
}

/// A leader (agent 0) and `n` followers.
fn random_graph(n: usize, draw: &mut Draw, directed: bool) -> Digraph {
    let mut edges: Vec<(usize, usize, f64)> = Vec::new();
    let add = |edges: &mut Vec<(usize, usize, f64)>, from: usize, to: usize, w: f64| {
        if from != to && !edges.iter().any(|e| e.0 == from && e.1 == to) {
            edges.push((from, to, w));
        }
    };
    for i in 1..=n {
        // One edge from an earlier agent keeps everyone reachable.
        let j = (draw.in_range(0.0, i as f64) as usize).min(i - 1);
        let w = draw.in_range(0.3, 1.5);
        add(&mut edges, j, i, w);
        if !directed && j != 0 {
            add(&mut edges, i, j, w);
        }
        for _ in 0..2 {
            let k = 1 + (draw.in_range(0.0, n as f64) as usize).min(n - 1);
            let w = draw.in_range(0.3, 1.5);
            add(&mut edges, k, i, w);
            if !directed {
                add(&mut edges, i, k, w);
            }
        }
    }
    Digraph::from_edges(n + 1, &edges).unwrap()
}

#[test]
fn the_region_holds_every_eigenvalue_and_bounds_every_margin() {
    let mut draw = Draw::new("region");
    let models = paper_models();
    for case in 0..12 {
        let g = random_graph(20 + 3 * case, &mut draw, case % 2 == 0);
        let lambdas = g.reduced_laplacian_eigenvalues(0).unwrap();
        let slowest = g
            .reduced_laplacian_slowest_mode(0, &crate::graph::SlowestOptions::default())
            .unwrap();
        let region = EigenvalueRegion::followers(&g, 0, slowest.enclosure.0).unwrap();
        assert_eq!(
            region.real,
            case % 2 == 1,
            "case {case}: symmetric iff undirected"
        );
        assert!(lambdas.iter().all(|&l| region.contains(l)), "case {case}");
        for m in &models {
            let (bound, at) = region_uniform_margin(m, &region);
            let (exact, binding) = spectrum_uniform_margin(m, &lambdas).unwrap();
            assert!(region.contains(at));
            assert!(
                bound.tau() <= exact.tau() * (1.0 + 1e-9),
                "case {case} {m:?}: bound {bound:?} at {at} > {exact:?} at {binding}"
            );
            let slow = uniform_margin(m, c(slowest.lambda, 0.0)).tau();
            assert!(exact.tau() <= slow * (1.0 + 1e-12));
            // Interior points are no worse than the boundary's least.
            for _ in 0..40 {
                let z = c(
                    draw.in_range(region.centre - region.radius, region.centre + region.radius),
                    draw.in_range(0.0, region.radius),
                );
                if region.contains(z) {
                    assert!(
                        uniform_margin(m, z).tau() >= bound.tau() * (1.0 - 1e-9),
                        "{z}"
                    );
                }
            }
            let period = 1e-3;
            let (sb, _) = region_sampled_margin(m, &region, period);
            let (se, _) = spectrum_sampled_margin(m, &lambdas, period).unwrap();
            assert!(sb.key() <= se.key(), "case {case} {m:?}: {sb:?} > {se:?}");
        }
    }
}

#[test]
fn a_chain_has_a_region_of_one_point() {
    // L → F1 → F2 → F3: every eigenvalue is 1 and λ_min's enclosure is exact.
    let g = Digraph::from_edges(4, &[(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1.0)]).unwrap();
    let region = EigenvalueRegion::followers(&g, 0, 1.0).unwrap();
    assert_eq!(region.radius, 0.0);
    let m = ModeModel::translational(2.0, 1.0);
    let (bound, at) = region_uniform_margin(&m, &region);
    assert_eq!(at, c(1.0, 0.0));
    assert_eq!(bound, uniform_margin(&m, c(1.0, 0.0)));
}

/// Leader 0 → every follower with weight `w0`; followers 1..=n in a
/// directed ring of weight `w1` (i − 1 → i), or both ways.
fn circulant(n: usize, w0: f64, w1: f64, both_ways: bool) -> (Digraph, Vec<Complex64>) {
    let mut edges = Vec::new();
    for i in 1..=n {
        edges.push((0, i, w0));
        let prev = if i == 1 { n } else { i - 1 };
        edges.push((prev, i, w1));
        if both_ways {
            let next = if i == n { 1 } else { i + 1 };
            edges.push((next, i, w1));
        }
    }
    // Eigenvalues α of the followers' adjacency.
    let alphas = (0..n)
        .map(|k| {
            let e = Complex64::from_polar(1.0, std::f64::consts::TAU * k as f64 / n as f64);
            if both_ways {
                (e + e.conj()) * w1
            } else {
                e * w1
            }
        })
        .collect();
    (Digraph::from_edges(n + 1, &edges).unwrap(), alphas)
}

#[test]
fn the_neighbours_sweep_agrees_with_the_closed_form_on_circulant_graphs() {
    // Equal in-degrees d and a circulant A: (N1) factors into (D1) with
    // p₁ = a + b d, p₀ = c d, μ = −α for each eigenvalue α of A.
    let models = [
        ModeModel::translational(0.8, 1.0),
        ModeModel {
            a: 0.0,
            b: 0.6,
            c: 2.0,
        },
        ModeModel::yaw(TABLE7.K_psi1, TABLE7.K_psi2, TABLE2.izz),
    ];
    let mut finite = 0;
    for (n, w0, w1, both) in [
        (5, 0.2, 1.0, false),
        (6, 0.3, 0.8, true),
        (4, 0.05, 1.0, false),
    ] {
        let (g, alphas) = circulant(n, w0, w1, both);
        let block = FollowerBlock::new(&g, 0).unwrap();
        let d = block.degree[0];
        for m in &models {
            let own = DelayQuasiPolynomial {
                p1: m.a + m.b * d,
                p0: m.c * d,
                q1: m.b,
                q0: m.c,
            };
            let want = alphas
                .iter()
                .map(|&a| own.margin(-a))
                .min_by(|x, y| x.tau().total_cmp(&y.tau()))
                .unwrap();
            let got = neighbours_margin(m, &block).unwrap();
            match (got, want) {
                (DelayMargin::Finite { tau: t1, .. }, DelayMargin::Finite { tau: t2, .. }) => {
                    assert!((t1 - t2).abs() <= 1e-9 * t2, "{m:?} n {n}: {t1} vs {t2}");
                    finite += 1;
                }
                (a, b) => assert_eq!(a, b, "{m:?} n {n}"),
            }
            for period in [0.01, 0.05] {
                let want = alphas
                    .iter()
                    .map(|&a| own.sampled_margin(-a, period))
                    .min_by(|x, y| x.key().total_cmp(&y.key()))
                    .unwrap();
                let got = neighbours_sampled_margin(m, &block, period).unwrap();
                assert_eq!(got, want, "{m:?} n {n} T {period}");
            }
        }
    }
    assert!(finite >= 5, "{finite}");
}

#[test]
fn followers_that_hear_only_the_leader_tolerate_any_neighbours_delay() {
    // A star: A = 0, nothing delayed is fed back; the uniform model still
    // delays the followers' own terms and has a finite margin.
    let g = Digraph::from_edges(4, &[(0, 1, 1.0), (0, 2, 2.0), (0, 3, 0.5)]).unwrap();
    let block = FollowerBlock::new(&g, 0).unwrap();
    for m in paper_models() {
        assert_eq!(
            neighbours_margin(&m, &block).unwrap(),
            DelayMargin::Unbounded
        );
        assert_eq!(
            neighbours_sampled_margin(&m, &block, 1e-3).unwrap(),
            SampledMargin::Unbounded
        );
        assert!(uniform_margin(&m, c(2.0, 0.0)).tau().is_finite());
        let sg = neighbours_small_gain(&m, &g, 0, 1e-3).unwrap();
        assert!(sg.continuous && sg.sampled);
    }
}

/// Leader 0 → F1 weakly; followers 1..=4 in a directed ring with a chord.
fn weak_leader_graph() -> Digraph {
    Digraph::from_edges(
        5,
        &[
            (0, 1, 0.3),
            (1, 2, 1.0),
            (2, 3, 1.0),
            (3, 4, 1.0),
            (4, 1, 1.0),
            (3, 1, 0.5),
            (1, 3, 0.4),
        ],
    )
    .unwrap()
}

#[test]
fn the_neighbours_model_converges_below_its_margin_and_diverges_above() {
    let g = weak_leader_graph();
    let block = FollowerBlock::new(&g, 0).unwrap();
    let m = ModeModel {
        a: 0.5,
        b: 0.3,
        c: 1.0,
    };
    let DelayMargin::Finite { tau, .. } = neighbours_margin(&m, &block).unwrap() else {
        panic!("not finite")
    };
    // The small-gain test cannot prove what is false.
    assert!(!neighbours_small_gain(&m, &g, 0, 1e-3).unwrap().continuous);
    let n = block.len();
    let q0: Vec<Complex64> = (0..n).map(|i| c(1.0 - 0.4 * i as f64, 0.0)).collect();
    for (factor, stable) in [(0.9, true), (1.1, false)] {
        let (early, late) = simulate_dde(&q0, factor * tau, 60, 1200.0, |q, v, qd, vd, a| {
            for i in 0..n {
                let mut acc = -v[i] * m.a - (v[i] * m.b + q[i] * m.c) * block.degree[i];
                for j in 0..n {
                    acc += (vd[j] * m.b + qd[j] * m.c) * block.adjacency[(i, j)];
                }
                a[i] = acc;
            }
        });
        if stable {
            assert!(
                late < 0.2 * early,
                "{factor}×τ* = {}: {early} → {late}",
                factor * tau
            );
        } else {
            assert!(
                late > 5.0 * early,
                "{factor}×τ* = {}: {early} → {late}",
                factor * tau
            );
        }
    }
}

/// Spectral radius of the sampled neighbours loop (N5) with `d` periods of
/// delay, from its state-transition matrix.
fn sampled_neighbours_radius(m: &ModeModel, block: &FollowerBlock, period: f64, d: usize) -> f64 {
    let n = block.len();
    let dim = 2 * n * (d + 1);
    let mut x = DMatrix::<f64>::zeros(dim, dim);
    let t = period;
    // u = −a v − Δ(b v + c q) + A(b v_{k−d} + c q_{k−d}); state blocks
    // [q_k, v_k, q_{k−1}, v_{k−1}, …, q_{k−d}, v_{k−d}].
    let (q, v) = (
        |k: usize, i: usize| 2 * n * k + i,
        |k: usize, i: usize| 2 * n * k + n + i,
    );
    for i in 0..n {
        // u_i as a row over the state.
        let mut u = vec![0.0; dim];
        u[v(0, i)] += -m.a - block.degree[i] * m.b;
        u[q(0, i)] += -block.degree[i] * m.c;
        for j in 0..n {
            let a = block.adjacency[(i, j)];
            u[v(d, j)] += a * m.b;
            u[q(d, j)] += a * m.c;
        }
        for col in 0..dim {
            x[(q(0, i), col)] = t * t / 2.0 * u[col];
            x[(v(0, i), col)] = t * u[col];
        }
        x[(q(0, i), q(0, i))] += 1.0;
        x[(q(0, i), v(0, i))] += t;
        x[(v(0, i), v(0, i))] += 1.0;
    }
    for k in 1..=d {
        for i in 0..n {
            x[(q(k, i), q(k - 1, i))] = 1.0;
            x[(v(k, i), v(k - 1, i))] = 1.0;
        }
    }
    x.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

#[test]
fn the_sampled_neighbours_margin_agrees_with_the_transition_matrix() {
    let g = weak_leader_graph();
    let block = FollowerBlock::new(&g, 0).unwrap();
    let mut seen = 0;
    for (m, per_margin) in [
        (
            ModeModel {
                a: 0.5,
                b: 0.3,
                c: 1.0,
            },
            5.0,
        ),
        (
            ModeModel {
                a: 0.0,
                b: 0.8,
                c: 3.0,
            },
            3.0,
        ),
        (ModeModel::translational(1.0, 1.0), 8.0),
    ] {
        // A period a few times shorter than the continuous margin, short
        // enough for the hold.
        let tau = neighbours_margin(&m, &block).unwrap().tau();
        assert!(tau.is_finite(), "{m:?}");
        let (period, periods) = (0..20)
            .find_map(|k| {
                let period = tau / (per_margin * 1.5f64.powi(k));
                match neighbours_sampled_margin(&m, &block, period).unwrap() {
                    SampledMargin::Periods { periods, .. } => Some((period, periods)),
                    _ => None,
                }
            })
            .unwrap_or_else(|| panic!("{m:?}: no period gives a finite sampled margin"));
        let d = periods as usize;
        assert!(d <= 40, "{m:?}: {d} periods");
        for k in 0..=d {
            let r = sampled_neighbours_radius(&m, &block, period, k);
            assert!(r < 1.0, "{m:?}: radius {r} at {k} ≤ {d} periods");
        }
        let r = sampled_neighbours_radius(&m, &block, period, d + 1);
        assert!(r > 1.0, "{m:?}: radius {r} at {} periods", d + 1);
        seen += 1;
    }
    assert_eq!(seen, 3);
}

#[test]
fn the_paper_graph_under_the_neighbours_model() {
    // Figure 7: each follower hears the leader (1) and the other follower
    // (1): |Q|·1 < |P + 2Q| at every frequency for Table 7's gains, so the
    // continuous neighbours model tolerates any delay (N6).
    let g = Digraph::paper_figure7();
    let block = FollowerBlock::new(&g, 0).unwrap();
    for m in paper_models() {
        assert_eq!(
            neighbours_margin(&m, &block).unwrap(),
            DelayMargin::Unbounded,
            "{m:?}"
        );
        assert!(neighbours_small_gain(&m, &g, 0, 1e-3).unwrap().continuous);
    }
}
