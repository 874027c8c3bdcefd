//! Issue 11, item 3: the Dryden gusts have the variances and
//! autocorrelations of MIL-F-8785C's low-altitude form (over long
//! sequences, within sampling error; the lag-one correlation at a coarse
//! step that only an exact discretisation gets right), airframe drag turns
//! the air into the expected forces (an agent carried by the wind, a hover
//! tilted into it), zero drag leaves every run bit-identical, and the same
//! seed gives the same trace on one thread and two.

use crate::swarm;

use rotorsync::model::turbulence::{
    Dryden, DrydenParams, FOOT, autocorrelation, low_altitude_scales,
};
use rotorsync::rng::Stream;
use rotorsync::{Scenario, Simulation, Trace};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Mean and standard error of the mean of independent estimates.
fn mean_sem(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// `steps` gusts of one realisation at fixed airspeed `v` and altitude `h`
/// (mean wind along x: the world axes are the mean-wind axes).
fn gusts(key: &str, v: f64, h: f64, dt: f64, steps: usize) -> [Vec<f64>; 3] {
    let params = DrydenParams {
        w20: 10.0,
        airspeed: Some(v),
        min_airspeed: 1.0,
    };
    let mut d = Dryden::new(
        params,
        [v, 0.0, 0.0],
        dt,
        Stream::keyed(5, "turbulence", key),
    );
    let mut out = [
        Vec::with_capacity(steps),
        Vec::with_capacity(steps),
        Vec::with_capacity(steps),
    ];
    for _ in 0..steps {
        let g = d.step(v, h);
        for k in 0..3 {
            out[k].push(g[k]);
        }
    }
    out
}

/// Sample variance and the normalised autocorrelation at `lag` steps.
fn var_and_rho(x: &[f64], lag: usize) -> (f64, f64) {
    let n = x.len();
    let m = x.iter().sum::<f64>() / n as f64;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n as f64;
    let c = (0..n - lag)
        .map(|i| (x[i] - m) * (x[i + lag] - m))
        .sum::<f64>()
        / (n - lag) as f64;
    (var, c / var)
}

/// The T of a measured correlation ρ at lag τ: the longitudinal form
/// inverted in closed form, the transverse one by bisection (ρ falls
/// monotonically from 1 to 0 on 0 ≤ τ/T ≤ 2).
fn correlation_time(axis: usize, tau: f64, rho: f64) -> f64 {
    if axis == 0 {
        return tau / -rho.ln();
    }
    let (mut lo, mut hi) = (0.0, 2.0);
    for _ in 0..100 {
        let a = 0.5 * (lo + hi);
        if autocorrelation(axis, a, 1.0) > rho {
            lo = a;
        } else {
            hi = a;
        }
    }
    tau / (0.5 * (lo + hi))
}

#[test]
fn gusts_have_the_dryden_variances_and_correlation_times() {
    // 10 ft (the form's floor), V = 20 m/s: T_u = T_v = L_u/V ≈ 1.15 s,
    // T_w = L_w/V ≈ 0.152 s; 16 independent realisations of 2000 s.
    let (v, h, dt, steps) = (20.0, 2.0, 0.01, 200_000);
    let sc = low_altitude_scales(10.0, h);
    let t = sc.length.map(|l| l / v);
    let mut var: [Vec<f64>; 3] = Default::default();
    // ρ at τ = T/2, T, 2T and the correlation time from ρ(T), per axis.
    let mut rho: [[Vec<f64>; 3]; 3] = Default::default();
    let mut tcorr: [Vec<f64>; 3] = Default::default();
    let mut cross = Vec::new();
    for r in 0..16 {
        let g = gusts(&format!("R{r}"), v, h, dt, steps);
        for axis in 0..3 {
            let m = (t[axis] / dt).round() as usize;
            for (j, lag) in [m / 2, m, 2 * m].into_iter().enumerate() {
                let (s2, p) = var_and_rho(&g[axis], lag);
                if j == 1 {
                    var[axis].push(s2);
                    tcorr[axis].push(correlation_time(axis, lag as f64 * dt, p));
                }
                rho[axis][j].push(p);
            }
        }
        let n = steps as f64;
        cross.push(g[0].iter().zip(&g[2]).map(|(a, b)| a * b).sum::<f64>() / n);
    }
    for axis in 0..3 {
        let s2 = sc.sigma[axis] * sc.sigma[axis];
        let (m, se) = mean_sem(&var[axis]);
        assert!(
            (m - s2).abs() < 5.0 * se,
            "axis {axis}: variance {m} ± {se}, σ² = {s2}"
        );
        assert!(se < 0.03 * s2, "axis {axis}: too few samples ({se})");
        let (m, se) = mean_sem(&tcorr[axis]);
        assert!(
            (m - t[axis]).abs() < 5.0 * se,
            "axis {axis}: correlation time {m} ± {se}, L/V = {}",
            t[axis]
        );
        assert!(se < 0.05 * t[axis], "axis {axis}: {se}");
        let mm = (t[axis] / dt).round() as usize;
        for (j, lag) in [mm / 2, mm, 2 * mm].into_iter().enumerate() {
            let want = autocorrelation(axis, lag as f64 * dt, t[axis]);
            let (m, se) = mean_sem(&rho[axis][j]);
            assert!(
                (m - want).abs() < 5.0 * se + 2e-3,
                "axis {axis}, lag {lag}: ρ {m} ± {se}, theory {want}"
            );
        }
    }
    // The transverse correlation crosses zero at τ = 2T (ρ(2T) = 0).
    let (m, se) = mean_sem(&rho[2][2]);
    assert!(m.abs() < 5.0 * se + 2e-3, "ρ_w(2T) = {m} ± {se}");
    // u and w are independent.
    let (m, se) = mean_sem(&cross);
    assert!(m.abs() < 5.0 * se, "E[u w] = {m} ± {se}");
}

#[test]
fn the_discretisation_is_exact_at_a_coarse_step() {
    // dt = T_w/2: an exact step gives ρ_w(dt) = e^{-1/2}·3/4 = 0.4549 and
    // ρ_u(dt') = e^{-dt'/T_u}; a forward-Euler step would give 0.5 for the
    // first pole alone and a different transverse shape.
    let (v, h) = (20.0, 2.0);
    let sc = low_altitude_scales(10.0, h);
    let t_w = sc.length[2] / v;
    let dt = t_w / 2.0;
    let t_u = sc.length[0] / v;
    let mut r1 = [Vec::new(), Vec::new()];
    let mut r2 = Vec::new();
    let mut s2 = Vec::new();
    for r in 0..8 {
        let g = gusts(&format!("C{r}"), v, h, dt, 100_000);
        r1[0].push(var_and_rho(&g[2], 1).1);
        r2.push(var_and_rho(&g[2], 2).1);
        r1[1].push(var_and_rho(&g[0], 1).1);
        s2.push(var_and_rho(&g[2], 1).0);
    }
    for (x, want, what) in [
        (&r1[0], autocorrelation(2, dt, t_w), "ρ_w(dt)"),
        (&r2, autocorrelation(2, 2.0 * dt, t_w), "ρ_w(2 dt)"),
        (&r1[1], autocorrelation(0, dt, t_u), "ρ_u(dt)"),
    ] {
        let (m, se) = mean_sem(x);
        assert!(
            (m - want).abs() < 5.0 * se,
            "{what}: {m} ± {se}, theory {want}"
        );
        assert!(se < 0.005, "{what}: {se}");
    }
    let (m, se) = mean_sem(&s2);
    let want = sc.sigma[2] * sc.sigma[2];
    assert!((m - want).abs() < 5.0 * se, "σ_w² {m} ± {se}, {want}");
}

#[test]
fn gusts_are_rotated_from_the_mean_wind_frame() {
    // Mean wind towards +y: the longitudinal gust (larger σ at 10 ft and
    // longer correlation) is along world y, the lateral one along −x.
    let params = DrydenParams {
        w20: 10.0,
        airspeed: Some(10.0),
        min_airspeed: 1.0,
    };
    let mean = [0.0, 5.0, 0.0];
    let (mut a, mut b) = (
        Dryden::new(params, mean, 0.01, Stream::keyed(1, "turbulence", "X")),
        Dryden::new(
            params,
            [5.0, 0.0, 0.0],
            0.01,
            Stream::keyed(1, "turbulence", "X"),
        ),
    );
    for _ in 0..1000 {
        let g = a.step(10.0, 2.0);
        let r = b.step(10.0, 2.0);
        // Same stream, same (u, v, w): rotated by 90°.
        assert!((g[1] - r[0]).abs() < 1e-12 && (g[0] + r[1]).abs() < 1e-12);
        assert_eq!(g[2], r[2]);
    }
    // The filters' airspeed: relative to the mean wind, floored.
    let free = DrydenParams {
        airspeed: None,
        ..params
    };
    let d = Dryden::new(free, mean, 0.01, Stream::keyed(1, "turbulence", "Y"));
    assert_eq!(d.airspeed([0.0, 5.0, 0.0], mean), 1.0);
    assert_eq!(d.airspeed([3.0, 1.0, 0.0], mean), 5.0);
    assert_eq!(FOOT, 0.3048);
}

fn load(src: &str) -> Scenario {
    Scenario::from_toml_str(src, "t").unwrap_or_else(|e| panic!("refused: {e}\n{src}"))
}

fn run_trace(sc: &Scenario, threads: usize) -> (Trace, String) {
    let mut sim = Simulation::with_sink(sc.clone(), Trace::new()).expect("builds");
    sim.set_threads(threads).unwrap();
    let out = sim.run();
    assert!(out.failure.is_none(), "{:?}", out.failure);
    let metrics = format!("{:?}", out.metrics);
    (sim.into_sink(), metrics)
}

fn same_trace(a: &Trace, b: &Trace) -> bool {
    a.columns == b.columns && bits(&a.data) == bits(&b.data)
}

const CONSENSUS: &str = include_str!("../../../../scenarios/paper/consensus.toml");

#[test]
fn turbulence_without_drag_is_bit_identical() {
    // The air without drag exerts no force: every stage of RK4 adds the
    // drag of zero coefficients, which must leave the numbers as they are.
    let calm = load(&CONSENSUS.replace("t_final = 10.0", "t_final = 2.0"));
    let windy = load(&format!(
        "{}\n[wind]\nmean = [3.0, -1.0, 0.5]\nw20 = 15.4\n",
        CONSENSUS.replace("t_final = 10.0", "t_final = 2.0")
    ));
    assert!(windy.agents.iter().all(|a| a.air.is_some()));
    let (a, ma) = run_trace(&calm, 1);
    let (b, mb) = run_trace(&windy, 1);
    assert!(same_trace(&a, &b), "the trace changed");
    assert_eq!(ma, mb);
    // Dormand–Prince and motor lag (the general integration path) too.
    for extra in [
        "[sim]\nintegrator = \"dopri5\"",
        "[vehicle]\nmotor_tau = 0.01",
    ] {
        let (key, line) = extra.split_once('\n').unwrap();
        let with = |s: &str| {
            let text = CONSENSUS.replace("t_final = 10.0", "t_final = 0.3");
            let text = if key == "[sim]" {
                text.replace("[sim]\n", &format!("[sim]\n{line}\n"))
            } else {
                format!("{text}\n{extra}\n")
            };
            load(&format!("{text}{s}"))
        };
        let (a, _) = run_trace(&with(""), 1);
        let (b, _) = run_trace(&with("\n[wind]\nmean = [3.0, 0.0, 0.0]\nw20 = 15.4\n"), 1);
        assert!(same_trace(&a, &b), "{extra}: the trace changed");
    }
    // With drag the same wind does change the run.
    let dragged = load(&format!(
        "{}\n[vehicle]\ndrag_linear = 0.1\n[wind]\nmean = [3.0, -1.0, 0.5]\nw20 = 15.4\n",
        CONSENSUS.replace("t_final = 10.0", "t_final = 2.0")
    ));
    let (c, _) = run_trace(&dragged, 1);
    assert!(!same_trace(&a, &c));
}

/// An agent with constant hover thrust and no torque in a steady wind W
/// with isotropic linear drag D: level flight, and m v̇ = −D (v − W), so
/// v(t) = W (1 − e^{−t D/m}) and x(t) = W (t − τ (1 − e^{−t/τ})), τ = m/D.
#[test]
fn an_agent_without_control_is_carried_by_the_mean_wind() {
    let src = "[sim]\ndt = 0.001\nt_final = 4.0\nrecord_every = 0.5\n\
        [vehicle]\ndrag_linear = 0.482\n\
        [wind]\nmean = [2.0, 1.0, 0.0]\n\
        [[agents]]\nid = \"A\"\ninitial = { altitude = 5.0 }\n\
        controller = { kind = \"open_loop\", schedule = [[0.0, 9.45684, 0.0, 0.0, 0.0]] }\n";
    let sc = load(src);
    let m = sc.agents[0].vehicle.m;
    let tau = m / 0.482; // 2 s
    let mut sim = Simulation::with_sink(sc, Trace::new()).unwrap();
    let out = sim.run();
    assert!(out.failure.is_none());
    let tr = sim.into_sink();
    let col = |n: &str| tr.column(n).unwrap();
    let (t, x, y, h, u, v) = (
        tr.times(),
        col("A.x"),
        col("A.y"),
        col("A.altitude"),
        col("A.u"),
        col("A.v"),
    );
    let (theta, phi) = (col("A.theta"), col("A.phi"));
    for k in 1..t.len() {
        let e = (-t[k] / tau).exp();
        for (w, pos, vel) in [(2.0, x[k], u[k]), (1.0, y[k], v[k])] {
            assert!((vel - w * (1.0 - e)).abs() < 1e-9, "t {}: {vel}", t[k]);
            assert!(
                (pos - w * (t[k] - tau * (1.0 - e))).abs() < 1e-9,
                "t {}: {pos}",
                t[k]
            );
        }
        // Hover thrust m·g holds the altitude; no torque, no tilt.
        assert!((h[k] - 5.0).abs() < 1e-9 && theta[k] == 0.0 && phi[k] == 0.0);
    }
}

/// A leader holding its hover in a steady wind with isotropic linear drag
/// settles tilted into the wind by atan(D·W/(m·g)), displaced downwind
/// (its x and y loops have little integral action).
#[test]
fn a_hover_in_a_steady_wind_tilts_into_it_and_drifts_downwind() {
    let (d, w) = (0.4, 3.0);
    for (mean, axis) in [([w, 0.0, 0.0], 0), ([0.0, w, 0.0], 1)] {
        let src = format!(
            "[sim]\ndt = 0.001\nt_final = 25.0\nrecord_every = 0.1\n\
             [vehicle]\ndrag_linear = {d}\n[wind]\nmean = {mean:?}\n\
             [[agents]]\nid = \"L\"\ninitial = {{ altitude = 3.0 }}\n\
             [agents.controller]\nkind = \"leader\"\n\
             [agents.controller.references]\naltitude = 3.0\n"
        );
        let sc = load(&src);
        let v = sc.agents[0].vehicle.clone();
        let mut sim = Simulation::new(sc).unwrap();
        let out = sim.run();
        assert!(out.failure.is_none());
        let s = sim.state(0);
        let tilt = (d * w / (v.m * v.g)).atan();
        // Wind along +x: pitch up (θ > 0, the thrust leans back into the
        // wind); along +y: roll (φ < 0).
        let (got, want) = if axis == 0 {
            (s[4], tilt)
        } else {
            (s[3], -tilt)
        };
        assert!(
            (got - want).abs() < 2e-3 * tilt,
            "axis {axis}: tilt {got}, {want}"
        );
        assert!(s[axis] > 0.05, "axis {axis}: not downwind: {}", s[axis]);
        assert!(
            s[1 - axis].abs() < 1e-3 && (s[2] + 3.0).abs() < 1e-3,
            "{s:?}"
        );
        // At rest: the drag is D·W, balanced by the tilted thrust.
        assert!(s[6..9].iter().all(|x| x.abs() < 1e-3), "{s:?}");
    }
}

#[test]
fn gusts_are_the_same_on_one_and_two_threads_and_follow_the_seed() {
    let sw = swarm::Swarm {
        n: 80,
        t_final: 0.3,
        record_every: 0.01,
        ..swarm::Swarm::default()
    };
    let text = |seed: u64| {
        format!(
            "{}\n[vehicle]\ndrag_linear = 0.3\ndrag_quadratic = [0.02, 0.02, 0.04]\n\
             [wind]\nmean = [4.0, 1.0, 0.0]\nw20 = 15.4\n\
             [sensors]\nposition = {{ sigma = 0.002 }}\nattitude = \"imu\"\nrates = \"imu\"\n",
            sw.toml()
                .replace("[sim]\n", &format!("[sim]\nseed = {seed}\n"))
        )
    };
    let sc = load(&text(11));
    assert!(sc.agents.len() >= rotorsync::sim::PARALLEL_MIN_AGENTS);
    let (one, m1) = run_trace(&sc, 1);
    let (two, m2) = run_trace(&sc, 2);
    assert!(same_trace(&one, &two), "one thread and two differ");
    assert_eq!(m1, m2);
    let (other, _) = run_trace(&load(&text(12)), 1);
    assert!(!same_trace(&one, &other), "the seed changes nothing");
}

#[test]
fn the_gust_hover_example_rides_the_wind() {
    let src = include_str!("../../../../scenarios/examples/gust_hover.toml");
    let sc = load(src);
    let mut sim = Simulation::with_sink(sc.clone(), Trace::new()).unwrap();
    assert!(sim.run().failure.is_none());
    let tr = sim.into_sink();
    let (t, x, h, theta) = (
        tr.times(),
        tr.column("L.x").unwrap(),
        tr.column("L.altitude").unwrap(),
        tr.column("L.theta").unwrap(),
    );
    // Over the last 5 s: downwind of the reference, tilted into the wind
    // on average (the steady-wind tilt with this drag is about 8°), the
    // altitude held.
    let late: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= 5.0).collect();
    let mean = |v: &[f64]| late.iter().map(|&k| v[k]).sum::<f64>() / late.len() as f64;
    assert!(mean(&x) > 0.1, "x {}", mean(&x));
    let th = mean(&theta).to_degrees();
    assert!(th > 5.0 && th < 15.0, "θ {th}°");
    assert!(late.iter().all(|&k| (h[k] - 3.0).abs() < 0.05));
    // Without the drag coefficients: the calm hover.
    let calm = load(
        &src.replace("drag_linear = 0.25", "")
            .replace("drag_quadratic = [0.02, 0.02, 0.04]", ""),
    );
    let mut sim = Simulation::new(calm).unwrap();
    sim.run();
    let s = sim.state(0);
    assert!(
        s[..12]
            .iter()
            .enumerate()
            .all(|(k, x)| k == 2 || x.abs() < 1e-6),
        "{s:?}"
    );
}
