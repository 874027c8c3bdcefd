//! The integrators on the FULL model of Eq. (1), the trace layout, agent
//! independence and divergence detection.

use crate::common;
use rotorsync::sim::AGENT_COLUMNS;

use rotorsync::{Outcome, Scenario, Trace};

fn build(src: &str) -> Scenario {
    common::scenario(src, "integrators")
}

/// Runs and returns the outcome, the trace and the final 12 states of each agent.
fn run(src: &str) -> (Outcome, Trace, Vec<[f64; 12]>) {
    common::run_traced(&build(src))
}

/// A smooth manoeuvre: constant thrust and non-zero constant torques from a
/// tilted, moving, rotating start; every coupling term of Eq. (1) is active.
/// The schedule has one row (at t = 0), so the input is constant and the
/// solution is smooth for every dt: no switching inside a step.
fn manoeuvre(dt: f64, t_final: f64, integrator: &str, extra: &str) -> String {
    format!(
        r#"
[sim]
dt = {dt:?}
t_final = {t_final:?}
integrator = "{integrator}"
record_every = {t_final:?}
{extra}

[[agents]]
id = "Q"
initial = {{ altitude = 10.0, x = 1.0, phi = 0.2, theta = -0.15, psi = 0.4, u = 1.0, v = -0.5, w = 0.3, p = 4.5, q = -3.0, r = 2.4 }}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, 10.0, 0.004, -0.003, 0.002]]
"#
    )
}

fn max_err(a: &[f64; 12], b: &[f64; 12]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_is_fourth_order_on_the_full_model() {
    let t_final = 2.0;
    // Reference: DOPRI5 with rtol = 1e-12 (atol 1e-14); its error is far
    // below the smallest RK4 error measured (checked below).
    let reference = |dt: f64| {
        run(&manoeuvre(
            dt,
            t_final,
            "dopri5",
            "rtol = 1e-12\natol = 1e-14",
        ))
        .2[0]
    };
    let r = reference(0.001);
    // Two references with different step partitions agree to ~1e-12: that is
    // the accuracy floor of the comparison.
    let r2 = reference(0.004);
    let ref_err = max_err(&r, &r2);
    eprintln!("DOPRI5 reference, dt 0.001 vs 0.004 partitions: {ref_err:e}");
    assert!(ref_err < 1e-10, "reference not converged: {ref_err}");

    let dts = [0.004, 0.002, 0.001];
    let errs: Vec<f64> = dts
        .iter()
        .map(|&dt| {
            let (out, _, f) = run(&manoeuvre(dt, t_final, "rk4", ""));
            assert!(out.failure.is_none());
            assert!((out.t_end - t_final).abs() < 1e-12);
            max_err(&f[0], &r)
        })
        .collect();
    // The smallest RK4 error must stand well above the reference's floor.
    assert!(errs[2] > 100.0 * ref_err, "errors {errs:?}, ref {ref_err}");
    for k in 0..2 {
        let order = (errs[k] / errs[k + 1]).log2();
        eprintln!(
            "dt {} -> {}: errors {:e} -> {:e}, observed order {order:.3}",
            dts[k],
            dts[k + 1],
            errs[k],
            errs[k + 1]
        );
        assert!(
            (3.7..=4.3).contains(&order),
            "observed order {order} (errors {errs:?})"
        );
    }
}

#[test]
fn rk4_fine_and_dopri5_tight_agree_to_1e_9() {
    let t_final = 2.0;
    let (o1, _, rk) = run(&manoeuvre(1e-4, t_final, "rk4", ""));
    let (o2, _, dp) = run(&manoeuvre(
        0.001,
        t_final,
        "dopri5",
        "rtol = 1e-12\natol = 1e-14",
    ));
    assert!(o1.failure.is_none() && o2.failure.is_none());
    let (rk, dp) = (rk[0], dp[0]);
    // The manoeuvre really moves: attitude and position change by O(1).
    assert!(
        (rk[0] - 1.0).abs() > 0.5 && (rk[5] - 0.4).abs() > 0.5,
        "{rk:?}"
    );
    let e = max_err(&rk, &dp);
    eprintln!("RK4(dt = 1e-4) vs DOPRI5(rtol = 1e-12): max state difference {e:e}");
    assert!(e < 1e-9, "RK4(1e-4) vs DOPRI5(1e-12): {e:e}");
}

#[test]
fn trace_rows_and_header() {
    let src = r#"
[sim]
dt = 0.001
t_final = 1.0
record_every = 0.02

[[agents]]
id = "alpha"
initial = { altitude = 1.0 }

[agents.controller]
kind = "open_loop"
schedule = [[0.0, 9.0, 0.0, 0.0, 0.0]]

[[agents]]
id = "b2"
"#;
    let (out, tr, _) = run(src);
    assert_eq!(out.steps, 1000);
    assert!((out.t_end - 1.0).abs() < 1e-12);
    let mut want = vec!["t".to_string()];
    for id in ["alpha", "b2"] {
        for s in [
            "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
        ] {
            want.push(format!("{id}.{s}"));
        }
        for s in ["ft", "tau_x", "tau_y", "tau_z"] {
            want.push(format!("{id}.{s}"));
        }
        for k in 1..=4 {
            want.push(format!("{id}.omega{k}"));
        }
        for s in ["altitude", "x_ref", "y_ref", "altitude_ref", "psi_ref"] {
            want.push(format!("{id}.{s}"));
        }
    }
    assert_eq!(tr.columns, want);
    assert_eq!(AGENT_COLUMNS.len(), 25);
    assert_eq!(tr.width(), 1 + 2 * 25);
    // One row every 20 steps: t = 0, 0.02, …, 1.0 → 51 rows.
    assert_eq!(tr.rows(), 51);
    let t = tr.column("t").unwrap();
    for (k, tk) in t.iter().enumerate() {
        assert!((tk - 0.02 * k as f64).abs() < 1e-12, "row {k}: t = {tk}");
    }
    assert_eq!(t[0], 0.0);
    assert!((t.last().unwrap() - 1.0).abs() < 1e-12);
    // Open-loop agents have no references: NaN.
    assert!(tr.column("alpha.x_ref").unwrap().iter().all(|v| v.is_nan()));
    // The first row is the initial state.
    assert_eq!(tr.row(0)[tr.index("alpha.z").unwrap()], -1.0);
    assert_eq!(tr.row(0)[tr.index("alpha.ft").unwrap()], 9.0);
}

#[test]
fn five_agents_are_independent() {
    let agents = [
        ("A", "altitude = 1.0", "[[0.0, 9.0, 0.001, 0.0, 0.0]]"),
        (
            "B",
            "x = 3.0, phi = 0.1, r = 0.5",
            "[[0.0, 10.0, 0.0, -0.002, 0.0]]",
        ),
        (
            "C",
            "altitude = 2.0, u = 1.0, q = 0.3",
            "[[0.0, 9.5, 0.0, 0.0, 0.003]]",
        ),
        (
            "D",
            "y = -2.0, theta = 0.2",
            "[[0.0, 0.0, 0.0, 0.0, 0.0], [0.5, 9.4, 0.001, 0.001, 0.0]]",
        ),
        (
            "E",
            "psi = 1.0, w = -0.4, p = 0.7",
            "[[0.0, 11.0, -0.001, 0.002, -0.001]]",
        ),
    ];
    let sim = |integ: &str| format!("[sim]\ndt = 0.001\nt_final = 1.5\nintegrator = \"{integ}\"\n");
    let agent = |(id, init, sched): &(&str, &str, &str)| {
        format!(
            "[[agents]]\nid = \"{id}\"\ninitial = {{ {init} }}\n\
             [agents.controller]\nkind = \"open_loop\"\nschedule = {sched}\n\
             [[disturbances]]\nagent = \"{id}\"\nquantity = \"f_wy\"\nshape = \"pulse\"\n\
             start = 0.3\nwidth = 0.2\namplitude = 0.3\n"
        )
    };
    for integ in ["rk4", "dopri5"] {
        let mut all = sim(integ);
        for a in &agents {
            all.push_str(&agent(a));
        }
        let (out, tr, finals) = run(&all);
        assert!(out.failure.is_none());
        assert_eq!(tr.width(), 1 + 5 * 25);
        for (i, a) in agents.iter().enumerate() {
            let (o1, alone, f1) = run(&(sim(integ) + &agent(a)));
            assert!(o1.failure.is_none());
            assert_eq!(finals[i], f1[0], "{integ}: agent {}", a.0);
            for c in AGENT_COLUMNS {
                let name = format!("{}.{c}", a.0);
                let x = tr.column(&name).unwrap();
                let y = alone.column(&name).unwrap();
                assert_eq!(x.len(), y.len());
                for (k, (p, q)) in x.iter().zip(&y).enumerate() {
                    // Bitwise equal (NaN references compare equal by bits).
                    assert_eq!(p.to_bits(), q.to_bits(), "{integ}: {name} row {k}");
                }
            }
        }
    }
}

/// A pitch torque of 1 N·m: q̇ = τ/I_yy ≈ 116.9 rad/s², θ = ½ (τ/I_yy) t²
/// exactly (p = r = 0), so θ crosses the 89° bound at t* = √(2·89°·I_yy/τ) ≈ 0.16301 s.
fn flip(record_every: f64) -> String {
    format!(
        r#"
[sim]
dt = 0.001
t_final = 2.0
record_every = {record_every:?}

[[agents]]
id = "calm"
initial = {{ altitude = 3.0 }}
[agents.controller]
kind = "open_loop"
schedule = [[0.0, 9.45684, 0.0, 0.0, 0.0]]

[[agents]]
id = "Flipper"
initial = {{ altitude = 10.0 }}
[agents.controller]
kind = "open_loop"
schedule = [[0.0, 9.45684, 0.0, 1.0, 0.0]]
"#
    )
}

#[test]
fn divergence_past_the_tilt_bound_is_detected() {
    let (out, tr, finals) = run(&flip(0.01));
    let f = out.failure.as_ref().expect("the flip must be detected");
    let iyy = rotorsync::paper::VEHICLE.iyy;
    let bound = 89f64.to_radians();
    let t_star = (2.0 * bound * iyy / 1.0).sqrt();
    assert_eq!(f.agent, "Flipper");
    assert_eq!(f.state, "theta");
    assert!(f.value > bound && f.value < bound + 0.05, "θ = {}", f.value);
    // `t` is the time of the last good state: the crossing is in (t, t + dt].
    assert!(
        f.t < t_star && f.t + 0.001 >= t_star,
        "t = {}, t* = {t_star}",
        f.t
    );
    assert!(f.reason.contains("89"), "{}", f.reason);
    assert_eq!(out.steps, (f.t / 0.001).round() as usize);
    assert!((out.t_end - f.t).abs() < 1e-12);
    // The state is kept at the last good step, inside the bound, on θ = ½ α t².
    assert!(finals[1][4] < bound);
    assert!((finals[1][4] - 0.5 / iyy * f.t * f.t).abs() < 1e-9);
    // The trace is kept up to there: regular rows, then the last good state.
    let t = tr.column("t").unwrap();
    assert!(
        (t.last().unwrap() - f.t).abs() < 1e-12,
        "last row t = {:?}",
        t.last()
    );
    assert_eq!(t.len(), (f.t / 0.01).floor() as usize + 2);
    let theta = tr.column("Flipper.theta").unwrap();
    assert!((theta.last().unwrap() - finals[1][4]).abs() == 0.0);
    // The other agent was fine.
    assert!(
        tr.column("calm.z")
            .unwrap()
            .iter()
            .all(|z| (z + 3.0).abs() < 1e-9)
    );
}

#[test]
fn divergence_trace_has_no_duplicate_row() {
    let (out, tr, _) = run(&flip(0.001));
    let f = out.failure.expect("diverges");
    let t = tr.column("t").unwrap();
    assert!((t.last().unwrap() - f.t).abs() < 1e-12);
    for k in 1..t.len() {
        assert!(t[k] > t[k - 1], "row {k}: t = {} repeats", t[k]);
    }
}
