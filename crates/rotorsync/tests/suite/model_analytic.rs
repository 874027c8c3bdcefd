//! The plant of Eq. (1) against closed-form solutions, through the public
//! path a user takes: a TOML scenario → `Scenario` → `Simulation` → trace.
//!
//! Most cases are chosen so that the exact solution is a polynomial of degree
//! ≤ 2 in t (constant acceleration from rest, with every coupling term of
//! Eq. (1) exactly zero). RK4 (order 4) and DOPRI5 (order 5) integrate such
//! solutions without truncation error, so what is left is floating-point
//! rounding: about (number of steps) × ε × |value| ≈ 5000 × 2.2e-16 × 100
//! ≈ 1e-10 at worst. The tolerances below are set just above that rounding
//! floor, so any modelling error (a wrong sign, a missing 1/m, a swapped
//! inertia) fails loudly.

use crate::common;

use common::col;
use rotorsync::paper::VEHICLE as TABLE2;
use rotorsync::{Outcome, Trace};

/// Table 2 of the paper.
const M: f64 = TABLE2.m;
const G: f64 = TABLE2.g;
const IXX: f64 = TABLE2.ixx;
const IZZ: f64 = TABLE2.izz;
const B: f64 = TABLE2.b;
const D: f64 = TABLE2.d;
const L: f64 = TABLE2.l;

fn run(src: &str) -> (Outcome, Trace) {
    let (out, trace, _) = common::run_traced(&common::scenario(src, "model_analytic"));
    assert!(
        out.failure.is_none(),
        "unexpected failure: {:?}",
        out.failure
    );
    (out, trace)
}

/// Hover thrust m·g written with every digit, so the file holds the same f64.
fn hover_thrust() -> f64 {
    M * G
}

/// Largest |a − b| over two equally long series.
fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

#[test]
fn free_fall_is_half_g_t_squared_with_rk4_and_dopri5() {
    for integ in ["rk4", "dopri5"] {
        let src = format!(
            r#"
[sim]
dt = 0.001
t_final = 2.0
integrator = "{integ}"
record_every = 0.01

[[agents]]
id = "Q"
initial = {{ altitude = 100.0 }}
"#
        );
        let (out, tr) = run(&src);
        assert_eq!(out.steps, 2000);
        let t = col(&tr, "t");
        let z = col(&tr, "Q.z");
        let w = col(&tr, "Q.w");
        let exact_z: Vec<f64> = t.iter().map(|t| -100.0 + 0.5 * G * t * t).collect();
        let exact_w: Vec<f64> = t.iter().map(|t| G * t).collect();
        // ż = w, ẇ = g: a quadratic, integrated exactly by both methods;
        // rounding is ≤ 2000 steps × ε × 100 m ≈ 5e-11.
        assert!(
            max_abs_diff(&z, &exact_z) < 1e-9,
            "{integ}: z error {}",
            max_abs_diff(&z, &exact_z)
        );
        assert!(max_abs_diff(&w, &exact_w) < 1e-10, "{integ}: w");
        assert!((t.last().unwrap() - 2.0).abs() < 1e-12);
        assert!((z.last().unwrap() - (-100.0 + 2.0 * G)).abs() < 1e-9);
        // Altitude column is −z.
        let h = col(&tr, "Q.altitude");
        assert!(max_abs_diff(&h, &z.iter().map(|z| -z).collect::<Vec<_>>()) == 0.0);
        // Nothing else moves: every other coupling term is exactly zero.
        for s in [
            "x", "y", "phi", "theta", "psi", "u", "v", "p", "q", "r", "ft",
        ] {
            assert_eq!(max_abs(&col(&tr, &format!("Q.{s}"))), 0.0, "{integ}: {s}");
        }
    }
}

#[test]
fn hover_at_mg_stays_put_for_5_s() {
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 5.0

[[agents]]
id = "Q"
initial = {{ altitude = 1.0, x = 2.0, y = -3.0, psi = 0.7 }}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft:?}, 0.0, 0.0, 0.0]]
"#,
        ft = hover_thrust()
    );
    let (out, tr) = run(&src);
    assert_eq!(out.steps, 5000);
    let z = col(&tr, "Q.z");
    // ẇ = g − f_t/m = g − (m·g)·(1/m): zero up to one rounding (≈ 2e-15 m/s²),
    // so |z + 1| ≤ ½·2e-15·25 ≈ 3e-14 ≪ 1e-9.
    assert!(z.iter().all(|z| (z + 1.0).abs() < 1e-9), "z drifted");
    assert!(max_abs_diff(&col(&tr, "Q.x"), &vec![2.0; z.len()]) < 1e-12);
    assert!(max_abs_diff(&col(&tr, "Q.y"), &vec![-3.0; z.len()]) < 1e-12);
    assert!(max_abs_diff(&col(&tr, "Q.psi"), &vec![0.7; z.len()]) < 1e-12);
    for s in ["phi", "theta", "u", "v", "w", "p", "q", "r"] {
        assert!(max_abs(&col(&tr, &format!("Q.{s}"))) < 1e-12, "{s} moved");
    }
    // The recorded thrust is the schedule's.
    assert!(
        col(&tr, "Q.ft")
            .iter()
            .all(|f| (f - hover_thrust()).abs() < 1e-12)
    );
}

#[test]
fn constant_yaw_torque_gives_half_alpha_t_squared() {
    let tau = 1e-3;
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 2.0

[[agents]]
id = "Q"
initial = {{ altitude = 5.0 }}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft:?}, 0.0, 0.0, {tau:?}]]
"#,
        ft = hover_thrust()
    );
    let (_, tr) = run(&src);
    let t = col(&tr, "t");
    let psi = col(&tr, "Q.psi");
    let r = col(&tr, "Q.r");
    let alpha = tau / IZZ;
    // ṙ = τ_z/I_zz (p = q = 0 keep the (I_xx − I_yy) p q term at zero),
    // ψ̇ = cos φ r / cos θ = r: a quadratic, exact in RK4 up to rounding.
    let exact: Vec<f64> = t.iter().map(|t| 0.5 * alpha * t * t).collect();
    assert!(max_abs_diff(&psi, &exact) < 1e-12, "psi");
    let exact_r: Vec<f64> = t.iter().map(|t| alpha * t).collect();
    assert!(max_abs_diff(&r, &exact_r) < 1e-12, "r");
    // ψ(2 s) ≈ 0.1355 rad: the agent really turned.
    assert!((psi.last().unwrap() - 2.0 * alpha).abs() < 1e-12);
    assert!(*psi.last().unwrap() > 0.13);
    // Pure yaw at hover thrust: nothing else moves.
    for s in ["x", "y", "phi", "theta", "u", "v", "w", "p", "q"] {
        assert!(max_abs(&col(&tr, &format!("Q.{s}"))) < 1e-12, "{s} moved");
    }
    assert!(col(&tr, "Q.z").iter().all(|z| (z + 5.0).abs() < 1e-12));
}

#[test]
fn constant_roll_torque_rolls_exactly_and_drifts_to_positive_y() {
    let tau = 1e-3;
    let t_f: f64 = 0.5;
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = {t_f:?}

[[agents]]
id = "Q"
initial = {{ altitude = 5.0 }}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft:?}, {tau:?}, 0.0, 0.0]]
"#,
        ft = hover_thrust()
    );
    let (_, tr) = run(&src);
    let t = col(&tr, "t");
    let phi = col(&tr, "Q.phi");
    let alpha = tau / IXX;
    // ṗ = τ_x/I_xx + (I_yy − I_zz)/I_xx · r q with q = r = 0 for all t
    // (q̇ = (I_zz − I_xx)/I_yy p r = 0, ṙ = (I_xx − I_yy)/I_zz p q = 0), and
    // φ̇ = p + tan θ (…) = p: φ = ½ α t² exactly (rounding only).
    let exact: Vec<f64> = t.iter().map(|t| 0.5 * alpha * t * t).collect();
    assert!(max_abs_diff(&phi, &exact) < 1e-13, "phi");
    for s in ["theta", "psi", "q", "r", "x", "u"] {
        assert!(max_abs(&col(&tr, &format!("Q.{s}"))) < 1e-13, "{s} moved");
    }
    // Eq. (1): v̇ = g sin φ cos θ + p w − r u > 0 → v > 0, ẏ = cos φ v − sin φ w > 0.
    let v = col(&tr, "Q.v");
    let y = col(&tr, "Q.y");
    for k in 1..t.len() {
        assert!(
            v[k] > 0.0 && y[k] > 0.0,
            "k = {k}: v = {}, y = {}",
            v[k],
            y[k]
        );
        assert!(y[k] > y[k - 1], "y must grow monotonically");
    }
    // Small angle: ÿ ≈ g φ = g α t²/2 → y ≈ g α t⁴/24. The neglected terms are
    // O(φ²) relative (φ ≤ ½·0.117·0.25 ≈ 0.015 → φ² ≈ 2e-4), so 1e-3 relative.
    let y_end = *y.last().unwrap();
    let y_small = G * alpha * t_f.powi(4) / 24.0;
    assert!(
        ((y_end - y_small) / y_small).abs() < 1e-3,
        "y = {y_end}, small-angle {y_small}"
    );
    // The tilted thrust no longer balances gravity: the agent sinks (z grows),
    // by O(φ²) — much less than the sideways motion.
    let z_end = *col(&tr, "Q.z").last().unwrap();
    assert!(z_end > -5.0, "z = {z_end}");
    assert!(z_end + 5.0 < 0.1 * y_end);
}

#[test]
fn constant_wind_force_accelerates_a_hovering_agent() {
    let f = 0.5;
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 2.0

[[agents]]
id = "Q"
initial = {{ altitude = 3.0 }}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft:?}, 0.0, 0.0, 0.0]]

[[disturbances]]
agent = "Q"
quantity = "f_wx"
shape = "step"
start = 0.0
amplitude = {f:?}
"#,
        ft = hover_thrust()
    );
    let (_, tr) = run(&src);
    let t = col(&tr, "t");
    // u̇ = f_wx/m with the attitude level and thrust = weight: quadratic x.
    let exact: Vec<f64> = t.iter().map(|t| 0.5 * f / M * t * t).collect();
    assert!(max_abs_diff(&col(&tr, "Q.x"), &exact) < 1e-11);
    let exact_u: Vec<f64> = t.iter().map(|t| f / M * t).collect();
    assert!(max_abs_diff(&col(&tr, "Q.u"), &exact_u) < 1e-12);
    // x(2 s) = 2 f/m ≈ 1.037 m.
    assert!((col(&tr, "Q.x").last().unwrap() - 2.0 * f / M).abs() < 1e-11);
    for s in ["y", "phi", "theta", "psi", "v", "w", "p", "q", "r"] {
        assert!(max_abs(&col(&tr, &format!("Q.{s}"))) < 1e-12, "{s} moved");
    }
}

/// ft = m·g, τ_z = `tau_z` from the rotors, cancelled by a wind yaw torque
/// so that r stays 0 while the rotors spin unevenly (Ω_r ≠ 0); initial q = q0.
fn gyro_scenario(jp: Option<f64>, q0: f64, tau_z: f64) -> String {
    let vehicle = match jp {
        Some(j) => format!("vehicle = {{ Jp = {j:?} }}"),
        None => String::new(),
    };
    format!(
        r#"
[sim]
dt = 0.001
t_final = 1.0

[[agents]]
id = "Q"
initial = {{ altitude = 5.0, q = {q0:?} }}
{vehicle}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft:?}, 0.0, 0.0, {tau_z:?}]]

[[disturbances]]
agent = "Q"
quantity = "tau_wz"
shape = "step"
start = 0.0
amplitude = {neg:?}
"#,
        ft = hover_thrust(),
        neg = -tau_z
    )
}

#[test]
fn gyroscopic_moments_are_off_by_default_and_rotate_p_q_when_on() {
    let (q0, tau_z) = (0.1, 0.02);
    // Rotor speeds of the inverse mixer (A14): Ω1 = Ω3 = √(a − c), Ω2 = Ω4 = √(a + c).
    let a = M * G / (4.0 * B);
    let c = tau_z / (4.0 * D);
    let omega_r = 2.0 * ((a - c).sqrt() - (a + c).sqrt());
    assert!(omega_r < -10.0 && omega_r > -10.3, "Ω_r = {omega_r}");

    // Off by default, and Jp = 0 given explicitly is the same: p stays 0.
    for jp in [None, Some(0.0)] {
        let (_, tr) = run(&gyro_scenario(jp, q0, tau_z));
        assert_eq!(max_abs(&col(&tr, "Q.p")), 0.0, "Jp = {jp:?}: p moved");
        assert!(
            col(&tr, "Q.q").iter().all(|q| (q - q0).abs() < 1e-15),
            "Jp = {jp:?}: q changed"
        );
        assert!(max_abs(&col(&tr, "Q.r")) < 1e-15);
    }

    // On: with I_xx = I_yy and r ≡ 0, Eq. (A12) m_g = J_p (q, −p, 0) Ω_r gives
    // ṗ = −ω_g q, q̇ = ω_g p with ω_g = J_p Ω_r / I_xx:
    // p = −q0 sin ω_g t, q = q0 cos ω_g t.
    let jp = 1e-3;
    let (_, tr) = run(&gyro_scenario(Some(jp), q0, tau_z));
    // The rotor speeds in the trace give the same Ω_r.
    let o: Vec<f64> = (1..=4)
        .map(|k| col(&tr, &format!("Q.omega{k}"))[5])
        .collect();
    let net = o[0] - o[1] + o[2] - o[3];
    assert!(
        (net - omega_r).abs() < 1e-9,
        "trace Ω_r = {net}, closed form {omega_r}"
    );
    let wg = jp * omega_r / IXX;
    let t = col(&tr, "t");
    let p = col(&tr, "Q.p");
    let q = col(&tr, "Q.q");
    let p_exact: Vec<f64> = t.iter().map(|t| -q0 * (wg * t).sin()).collect();
    let q_exact: Vec<f64> = t.iter().map(|t| q0 * (wg * t).cos()).collect();
    // RK4 on a rotation at |ω_g| ≈ 1.2 rad/s with h = 1e-3: global error
    // ≈ (ω_g h)⁴/120 · ω_g t · q0 ≈ 1e-15, so 1e-12 leaves room for rounding.
    assert!(max_abs_diff(&p, &p_exact) < 1e-12, "p");
    assert!(max_abs_diff(&q, &q_exact) < 1e-12, "q");
    // Sign per (A12): ṗ(0) = −J_p q0 Ω_r / I_xx > 0 here (Ω_r < 0, q0 > 0).
    assert!(p[1] > 0.0, "p(0.01) = {}", p[1]);
    assert!((p[1] / 0.01 - (-jp * q0 * omega_r / IXX)).abs() < 1e-3 * p[1] / 0.01);
    // A sizeable effect: after 1 s the rate vector has turned by ω_g·1 s ≈ −1.2 rad.
    assert!(p.last().unwrap().abs() > 0.09);
}

#[test]
fn rotor_schedule_at_hover_speed_holds_altitude() {
    let omega_h = (M * G / (4.0 * B)).sqrt();
    assert!((omega_h - 175.7).abs() < 0.05, "Ω_h = {omega_h}");
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 5.0

[[agents]]
id = "Q"
initial = {{ altitude = 1.0 }}

[agents.controller]
kind = "open_loop"
rotor_schedule = [[0.0, {o:?}, {o:?}, {o:?}, {o:?}]]
"#,
        o = omega_h
    );
    let (_, tr) = run(&src);
    // f_t = b Σ Ω² = m g up to a few ε: same rounding budget as the hover test.
    assert!(col(&tr, "Q.z").iter().all(|z| (z + 1.0).abs() < 1e-9));
    assert!(col(&tr, "Q.ft").iter().all(|f| (f - M * G).abs() < 1e-12));
    for s in ["tau_x", "tau_y", "tau_z", "phi", "theta", "psi", "x", "y"] {
        assert!(max_abs(&col(&tr, &format!("Q.{s}"))) < 1e-12, "{s}");
    }
    for k in 1..=4 {
        assert!(
            col(&tr, &format!("Q.omega{k}"))
                .iter()
                .all(|o| (o - omega_h).abs() < 1e-12)
        );
    }

    // The same hover by wrench goes through the inverse mixer to the same speeds.
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 0.1

[[agents]]
id = "Q"

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft:?}, 0.0, 0.0, 0.0]]
"#,
        ft = hover_thrust()
    );
    let (_, tr) = run(&src);
    for k in 1..=4 {
        let o = col(&tr, &format!("Q.omega{k}"));
        assert!(
            o.iter().all(|o| (o - omega_h).abs() < 1e-9),
            "omega{k}: {}",
            o[0]
        );
    }
}

#[test]
fn rotor_mixing_round_trip_with_uneven_speeds() {
    // Rotor speeds → wrench must follow Eq. (A14) exactly.
    let om = [170.0, 181.3, 176.5, 168.2];
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 0.02

[[agents]]
id = "Q"
initial = {{ altitude = 5.0 }}

[agents.controller]
kind = "open_loop"
rotor_schedule = [[0.0, {:?}, {:?}, {:?}, {:?}]]
"#,
        om[0], om[1], om[2], om[3]
    );
    let (_, tr) = run(&src);
    let sq: Vec<f64> = om.iter().map(|o| o * o).collect();
    let ft = B * sq.iter().sum::<f64>();
    let tx = B * L * (sq[2] - sq[0]);
    let ty = B * L * (sq[3] - sq[1]);
    let tz = D * (sq[1] + sq[3] - sq[0] - sq[2]);
    let last = |c: &str| *col(&tr, c).last().unwrap();
    assert!((last("Q.ft") - ft).abs() < 1e-12);
    assert!((last("Q.tau_x") - tx).abs() < 1e-14);
    assert!((last("Q.tau_y") - ty).abs() < 1e-14);
    assert!((last("Q.tau_z") - tz).abs() < 1e-15);

    // Wrench → rotor model (limits on) → wrench: the applied wrench equals the demand.
    let demand = [10.2, 0.01, -0.02, 0.003];
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 0.02

[vehicle]
omega_min = 0.0
omega_max = 1000.0

[[agents]]
id = "Q"
initial = {{ altitude = 5.0 }}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {:?}, {:?}, {:?}, {:?}]]
"#,
        demand[0], demand[1], demand[2], demand[3]
    );
    let (_, tr) = run(&src);
    let last = |c: &str| *col(&tr, c).last().unwrap();
    for (name, want) in ["ft", "tau_x", "tau_y", "tau_z"].iter().zip(demand) {
        let got = last(&format!("Q.{name}"));
        assert!((got - want).abs() < 1e-12, "{name}: {got} vs {want}");
    }
    // And the recorded speeds reproduce it through (A14).
    let o: Vec<f64> = (1..=4).map(|k| last(&format!("Q.omega{k}"))).collect();
    let sq: Vec<f64> = o.iter().map(|o| o * o).collect();
    assert!((B * sq.iter().sum::<f64>() - demand[0]).abs() < 1e-12);
    assert!((B * L * (sq[2] - sq[0]) - demand[1]).abs() < 1e-12);
}

#[test]
fn rotor_speed_limit_below_hover_makes_the_agent_fall() {
    let omega_max = 150.0;
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 2.0

[[agents]]
id = "Q"
initial = {{ altitude = 10.0 }}
vehicle = {{ omega_min = 50.0, omega_max = {omega_max:?} }}

[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft:?}, 0.0, 0.0, 0.0]]
"#,
        ft = hover_thrust()
    );
    let (_, tr) = run(&src);
    // Every rotor clamped to Ω_max: f_t = 4 b Ω_max² ≈ 6.894 N < m g.
    let ft = 4.0 * B * omega_max * omega_max;
    for k in 1..=4 {
        assert!(
            col(&tr, &format!("Q.omega{k}"))
                .iter()
                .all(|o| *o == omega_max)
        );
    }
    assert!(col(&tr, "Q.ft").iter().all(|f| (f - ft).abs() < 1e-12));
    // Constant downward acceleration g − f_t/m ≈ 2.66 m/s²: quadratic, exact in RK4.
    let acc = G - ft / M;
    let t = col(&tr, "t");
    let exact: Vec<f64> = t.iter().map(|t| -10.0 + 0.5 * acc * t * t).collect();
    assert!(max_abs_diff(&col(&tr, "Q.z"), &exact) < 1e-10);
    assert!(col(&tr, "Q.altitude").last().unwrap() < &(10.0 - 5.0));

    // The lower limit clamps too: zero thrust demanded, rotors held at Ω_min.
    let src = r#"
[sim]
dt = 0.001
t_final = 0.1

[[agents]]
id = "Q"
initial = { altitude = 10.0 }
vehicle = { omega_min = 50.0, omega_max = 150.0 }

[agents.controller]
kind = "open_loop"
schedule = [[0.0, 0.0, 0.0, 0.0, 0.0]]
"#;
    let (_, tr) = run(src);
    assert!(
        col(&tr, "Q.ft")
            .iter()
            .all(|f| (f - 4.0 * B * 2500.0).abs() < 1e-12)
    );
}

#[test]
fn motor_lag_is_first_order_and_reaches_63_percent_at_tau() {
    let tau = 0.05;
    let omega_c = (M * G / (4.0 * B)).sqrt();
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 0.5
record_every = 0.001

[[agents]]
id = "Q"
initial = {{ altitude = 10.0 }}
vehicle = {{ motor_tau = {tau:?} }}

[agents.controller]
kind = "open_loop"
rotor_schedule = [[0.0, {omega_c:?}, {omega_c:?}, {omega_c:?}, {omega_c:?}]]
"#
    );
    let (_, tr) = run(&src);
    let t = col(&tr, "t");
    // Rotors start at rest: Ω(t) = Ω_c (1 − e^{−t/τ}). RK4 with h/τ = 0.02 has a
    // local error ≈ (h/τ)⁵/120 ≈ 3e-11 relative, so 1e-8 relative is safe.
    for k in 1..=4 {
        let o = col(&tr, &format!("Q.omega{k}"));
        assert_eq!(o[0], 0.0);
        for (ti, oi) in t.iter().zip(&o) {
            let exact = omega_c * (1.0 - (-ti / tau).exp());
            assert!(
                (oi - exact).abs() < 1e-8 * omega_c,
                "t = {ti}: {oi} vs {exact}"
            );
        }
        let at_tau = t.iter().position(|x| (x - tau).abs() < 1e-9).unwrap();
        let frac = o[at_tau] / omega_c;
        assert!((frac - (1.0 - (-1f64).exp())).abs() < 1e-8, "{frac}");
        assert!((frac - 0.632).abs() < 1e-3);
    }
    // The body feels the lagged thrust: with b·4Ω_c² = m g,
    // ẇ = g (1 − (1 − e^{−t/τ})²) → w = g [2τ(1 − e^{−t/τ}) − τ/2 (1 − e^{−2t/τ})].
    let w = col(&tr, "Q.w");
    let tf = *t.last().unwrap();
    let exact_w =
        G * (2.0 * tau * (1.0 - (-tf / tau).exp()) - 0.5 * tau * (1.0 - (-2.0 * tf / tau).exp()));
    assert!(
        (w.last().unwrap() - exact_w).abs() < 1e-8,
        "w = {}, exact {exact_w}",
        w.last().unwrap()
    );
}
