//! Issue 3: the leader's cascade (Figure 4, Tables 3–6) in closed loop on the
//! full nonlinear model of Eq. (1) with the paper's parameters (the defaults)
//! at dt = 1 ms, the observers against the true states in open loop, and the
//! printed variants of the paper that do not work (PAPER-NOTES).
//!
//! Start convention for the x, yaw and wind cases: the leader starts at rest
//! at altitude 1 m with an altitude reference of 1 m ("start hovering"). Its
//! LESO starts with z3 = 0, so it has to learn gravity first: the leader sags
//! about 8 mm during the first ~0.1 s and is back within 0.1 mm by t = 1 s,
//! when the x / yaw steps and the wind step are applied.

use crate::common;
use rotorsync::control::leso::{B0Meaning, Leso, LesoGains};
use rotorsync::model::Vehicle;

use common::col;
use rotorsync::{Outcome, Trace};

const DT: f64 = 1e-3;

/// Parses, runs with a trace, and returns the outcome and the trace.
fn run(src: &str) -> (Outcome, Trace) {
    let (out, trace, _) = common::run_traced(&common::scenario(src, "leader_closed_loop"));
    (out, trace)
}

/// A single leader at dt = 1 ms, traced every step.
/// `init`: inline table body of initial states, `extra`: more controller
/// tables (before the references), `refs`: reference lines.
fn leader_src(refs: &str, init: &str, extra: &str, t_final: f64) -> String {
    format!(
        r#"
[sim]
dt = 0.001
t_final = {t_final}
record_every = 0.001

[[agents]]
id = "L"
initial = {{ {init} }}
[agents.controller]
kind = "leader"
{extra}
[agents.controller.references]
{refs}
"#
    )
}

/// Time after `t_step` at which `y` last was outside `target ± tol`
/// (0 if never outside after the step).
fn settling_time(t: &[f64], y: &[f64], t_step: f64, target: f64, tol: f64) -> f64 {
    let mut last = t_step;
    for (&tk, &yk) in t.iter().zip(y) {
        if tk >= t_step && (yk - target).abs() > tol {
            last = tk;
        }
    }
    last - t_step
}

/// Largest value of `y` at or after `t_from`.
fn max_after(t: &[f64], y: &[f64], t_from: f64) -> f64 {
    t.iter()
        .zip(y)
        .filter(|(tk, _)| **tk >= t_from)
        .map(|(_, v)| *v)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Largest |y − target| at or after `t_from`.
fn max_dev_after(t: &[f64], y: &[f64], t_from: f64, target: f64) -> f64 {
    t.iter()
        .zip(y)
        .filter(|(tk, _)| **tk >= t_from)
        .map(|(_, v)| (v - target).abs())
        .fold(0.0, f64::max)
}

fn assert_completed(out: &Outcome) {
    assert!(
        out.failure.is_none(),
        "run diverged: {}",
        out.failure.as_ref().unwrap()
    );
}

#[test]
fn altitude_step_settles_within_2pct_under_1_5s_with_small_overshoot() {
    let (out, tr) = run(&leader_src(r#"altitude = "u(t)""#, "", "", 5.0));
    assert_completed(&out);
    let t = col(&tr, "t");
    let h = col(&tr, "L.altitude");
    let ts = settling_time(&t, &h, 0.0, 1.0, 0.02);
    let overshoot = max_after(&t, &h, 0.0) - 1.0;
    eprintln!("altitude step: 2 % settling {ts:.3} s, overshoot {overshoot:.5} m");
    assert!(ts < 1.5, "2 % settling time {ts} s >= 1.5 s");
    assert!(overshoot < 0.05, "overshoot {overshoot} m >= 5 %");
    // It does climb: at the end it sits on the reference.
    assert!((h.last().unwrap() - 1.0).abs() < 1e-3);
}

#[test]
fn yaw_step_of_quarter_pi_settles_within_2pct_under_2s() {
    let step = std::f64::consts::FRAC_PI_4;
    let (out, tr) = run(&leader_src(
        "altitude = \"1\"\npsi = \"0.7853981633974483*u(t-1)\"",
        "altitude = 1.0",
        "",
        6.0,
    ));
    assert_completed(&out);
    let t = col(&tr, "t");
    let psi = col(&tr, "L.psi");
    let ts = settling_time(&t, &psi, 1.0, step, 0.02 * step);
    let overshoot = (max_after(&t, &psi, 1.0) - step) / step;
    eprintln!(
        "yaw step: 2 % settling {ts:.3} s, overshoot {:.3} %",
        100.0 * overshoot
    );
    assert!(ts < 2.0, "2 % settling time {ts} s >= 2 s");
    assert!(
        (psi.last().unwrap() - step).abs() < 1e-3,
        "final psi {}",
        psi.last().unwrap()
    );
    // Altitude is not disturbed by the yaw manoeuvre.
    let h = col(&tr, "L.altitude");
    assert!(max_dev_after(&t, &h, 1.0, 1.0) < 0.005);
}

#[test]
fn x_step_settles_within_2pct_under_10s_holding_altitude() {
    // Start hovering at 1 m (reference 1 m), x step of 1 m at t = 1 s.
    let (out, tr) = run(&leader_src(
        "altitude = \"1\"\nx = \"u(t-1)\"",
        "altitude = 1.0",
        "",
        30.0,
    ));
    assert_completed(&out);
    let t = col(&tr, "t");
    let x = col(&tr, "L.x");
    let h = col(&tr, "L.altitude");
    let ts = settling_time(&t, &x, 1.0, 1.0, 0.02);
    let overshoot = max_after(&t, &x, 1.0) - 1.0;
    // The whole run, including the start-up sag while the LESO learns gravity.
    let h_dev_all = max_dev_after(&t, &h, 0.0, 1.0);
    let h_dev_step = max_dev_after(&t, &h, 1.0, 1.0);
    eprintln!(
        "x step: 2 % settling {ts:.3} s, overshoot {overshoot:.6} m, \
         altitude deviation {h_dev_all:.5} m (whole run), {h_dev_step:.6} m (after the step)"
    );
    assert!(ts < 10.0, "2 % settling time {ts} s >= 10 s");
    assert!(overshoot < 0.05, "overshoot {overshoot} m >= 5 %");
    assert!(h_dev_all < 0.02, "altitude left 1 ± 0.02 m: {h_dev_all}");
    assert!(h_dev_step < 0.02, "altitude left 1 ± 0.02 m: {h_dev_step}");
    // No lateral motion in y.
    let y = col(&tr, "L.y");
    assert!(y.iter().all(|v| v.abs() < 1e-3));
}

#[test]
fn downward_wind_force_of_2n_is_rejected_within_3s() {
    let src = format!(
        "{}\n[[disturbances]]\nagent = \"L\"\nquantity = \"f_wz\"\nshape = \"step\"\n\
         start = 1.0\namplitude = 2.0\n",
        leader_src(r#"altitude = "1""#, "altitude = 1.0", "", 6.0)
    );
    let (out, tr) = run(&src);
    assert_completed(&out);
    let t = col(&tr, "t");
    let h = col(&tr, "L.altitude");
    let ft = col(&tr, "L.ft");
    let dip = max_dev_after(&t, &h, 1.0, 1.0);
    let late = max_dev_after(&t, &h, 4.0, 1.0);
    eprintln!("2 N wind: largest dip {dip:.5} m, deviation after 3 s {late:.2e} m");
    assert!(
        late < 0.01,
        "altitude not back within 1 cm 3 s after the step: {late}"
    );
    // The disturbance did act and was compensated by the thrust: m·g + 2 N.
    let v = Vehicle::paper();
    let ft_end = *ft.last().unwrap();
    assert!(
        (ft_end - (v.m * v.g + 2.0)).abs() < 0.01,
        "final thrust {ft_end}, expected m·g + 2 = {}",
        v.m * v.g + 2.0
    );
    assert!(dip > 1e-4, "the step had no visible effect (dip {dip})");
}

#[test]
fn thrust_limited_leader_still_reaches_a_1m_step() {
    let (out, tr) = run(&leader_src(
        r#"altitude = "u(t)""#,
        "",
        "[agents.controller.limits]\nthrust = [0.0, 19.0]",
        5.0,
    ));
    assert_completed(&out);
    let t = col(&tr, "t");
    let h = col(&tr, "L.altitude");
    let ft = col(&tr, "L.ft");
    let ts = settling_time(&t, &h, 0.0, 1.0, 0.02);
    let ft_max = ft.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let ft_min = ft.iter().cloned().fold(f64::INFINITY, f64::min);
    eprintln!("thrust-limited: 2 % settling {ts:.3} s, thrust in [{ft_min:.3}, {ft_max:.3}] N");
    assert!(
        ft_max <= 19.0 + 1e-12 && ft_min >= 0.0,
        "limits not applied"
    );
    assert!(ft_max > 18.9, "the limit never bit, the test shows nothing");
    assert!(ts < 3.0, "2 % settling {ts} s");
    assert!((h.last().unwrap() - 1.0).abs() < 1e-3);
}

// ---------------------------------------------------------------- observers

/// Open-loop samples from the full model: agent `R` gets roll-torque pulses
/// at hover thrust, agent `H` a constant thrust above hover (pure vertical
/// motion). Traced every step; row k holds the state at t_k and the wrench
/// held over [t_k, t_k+1].
fn open_loop_trace() -> Trace {
    let v = Vehicle::paper();
    let mg = v.m * v.g;
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 0.6
record_every = 0.001

[[agents]]
id = "R"
initial = {{ altitude = 1.0 }}
[agents.controller]
kind = "open_loop"
schedule = [
  [0.0,  {mg}, 1.0e-3, 0.0, 0.0],
  [0.1,  {mg}, -2.0e-3, 0.0, 0.0],
  [0.25, {mg}, 1.5e-3, 0.0, 0.0],
  [0.4,  {mg}, 0.0, 0.0, 0.0],
]

[[agents]]
id = "H"
initial = {{ altitude = 1.0 }}
[agents.controller]
kind = "open_loop"
schedule = [[0.0, {ft}, 0.0, 0.0, 0.0]]
"#,
        ft = mg + 0.3
    );
    let (out, tr) = run(&src);
    assert_completed(&out);
    tr
}

/// Feeds a LESO with the sampled output `y` and held input `u`, starting
/// from a wrong state, and returns the estimates after each advance
/// (index k: the estimate at t_k, k ≥ 1).
fn observe(mut leso: Leso, y: &[f64], u: &[f64]) -> Vec<[f64; 3]> {
    leso.reset([y[0] + 0.05, -0.5, 3.0]);
    let mut out = vec![leso.z()];
    for k in 1..y.len() {
        leso.advance(y[k - 1], y[k], u[k - 1]);
        out.push(leso.z());
    }
    out
}

#[test]
fn roll_leso_converges_to_the_true_roll_angle_and_rate() {
    let tr = open_loop_trace();
    let t = col(&tr, "t");
    let phi = col(&tr, "R.phi");
    let p = col(&tr, "R.p");
    let tau = col(&tr, "R.tau_x");
    let v = Vehicle::paper();
    let omega0 = 861.36; // Table 3, roll
    // The roll channel really is exercised.
    let phi_max = phi.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let p_max = p.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(phi_max > 1e-3 && p_max > 1e-2, "phi {phi_max}, p {p_max}");

    // (a) Exact input gain b̂ = 1/Ixx: with q = r = 0, φ̇ = p and
    // ṗ = τx/Ixx exactly, so the lumped disturbance is zero. Compared from
    // 30 ms after every torque step (z3 jumps with each step and recovers
    // at ω0 ≈ 861 rad/s).
    let settled = |tk: f64| {
        [(0.03, 0.1), (0.13, 0.25), (0.28, 0.4), (0.43, 0.6)]
            .iter()
            .any(|&(a, b)| tk >= a && tk < b)
    };
    let leso = Leso::new(omega0, 1.0 / v.ixx, LesoGains::Bandwidth, DT).unwrap();
    let z = observe(leso, &phi, &tau);
    let (mut e1, mut e2, mut e3) = (0.0_f64, 0.0_f64, 0.0_f64);
    for k in 0..t.len() - 1 {
        if !settled(t[k]) {
            continue;
        }
        e1 = e1.max((z[k][0] - phi[k]).abs());
        e2 = e2.max((z[k][1] - p[k]).abs());
        e3 = e3.max(z[k][2].abs());
    }
    let acc = 2.0e-3 / v.ixx; // largest |φ̈|
    eprintln!(
        "roll LESO, b̂ = 1/Ixx: |z1-φ| {e1:.2e} rad, |z2-φ̇| {e2:.2e} rad/s, |z3| {e3:.2e} rad/s² \
         (|φ| ≤ {phi_max:.2e}, |φ̇| ≤ {p_max:.2e}, |φ̈| ≤ {acc:.3})"
    );
    assert!(e1 < 1e-7, "z1 - phi = {e1}");
    assert!(e2 < 1e-4, "z2 - phi_dot = {e2}");
    assert!(e3 < 0.01 * acc, "z3 = {e3} vs |φ̈| up to {acc}");

    // (b) The paper's b0 = 0.0041 read as an inertia (b̂ = 1/b0): z3 then
    // tracks the lumped term τx·(1/Ixx − 1/b0), here on the first pulse.
    let b_hat = B0Meaning::Inertia.observer_gain(0.0041);
    let leso = Leso::new(omega0, b_hat, LesoGains::Bandwidth, DT).unwrap();
    let z = observe(leso, &phi, &tau);
    let (mut e1, mut e2, mut e3) = (0.0_f64, 0.0_f64, 0.0_f64);
    for k in 0..t.len() {
        if !(0.03..0.1).contains(&t[k]) {
            continue;
        }
        let lumped = tau[k] * (1.0 / v.ixx - b_hat);
        e1 = e1.max((z[k][0] - phi[k]).abs());
        e2 = e2.max((z[k][1] - p[k]).abs());
        e3 = e3.max((z[k][2] - lumped).abs());
    }
    let lumped = 1.0e-3 * (1.0 / v.ixx - b_hat);
    eprintln!(
        "roll LESO, b̂ = 1/b0: |z1-φ| {e1:.2e}, |z2-φ̇| {e2:.2e}, |z3-d| {e3:.2e} (d = {lumped:.4})"
    );
    assert!(e1 < 1e-7, "z1 - phi = {e1}");
    assert!(e2 < 1e-4, "z2 - phi_dot = {e2}");
    assert!(e3 < 0.01 * lumped.abs(), "z3 - lumped = {e3}");
}

#[test]
fn altitude_leso_converges_to_altitude_climb_rate_and_gravity() {
    let tr = open_loop_trace();
    let t = col(&tr, "t");
    let h = col(&tr, "H.altitude");
    let w = col(&tr, "H.w"); // level flight: ḣ = −w
    let ft = col(&tr, "H.ft");
    let v = Vehicle::paper();
    let leso = Leso::new(300.0, 1.0 / v.m, LesoGains::Bandwidth, DT).unwrap();
    let z = observe(leso, &h, &ft);
    let (mut e1, mut e2, mut e3) = (0.0_f64, 0.0_f64, 0.0_f64);
    for k in 0..t.len() - 1 {
        if t[k] < 0.1 {
            continue;
        }
        e1 = e1.max((z[k][0] - h[k]).abs());
        e2 = e2.max((z[k][1] + w[k]).abs());
        e3 = e3.max((z[k][2] + v.g).abs());
    }
    eprintln!("altitude LESO: |z1-h| {e1:.2e} m, |z2-ḣ| {e2:.2e} m/s, |z3+g| {e3:.2e} m/s²");
    // The vehicle climbs at ḧ = 0.3/m ≈ 0.31 m/s² and reaches ≈ 0.19 m/s.
    assert!(w.last().unwrap() < &-0.1);
    assert!(e1 < 1e-6, "z1 - h = {e1}");
    assert!(e2 < 1e-3, "z2 - h_dot = {e2}");
    assert!(e3 < 0.01, "z3 + g = {e3}");
}

// ------------------------------------------------------- printed variants

#[test]
fn printed_b0_as_input_gain_on_roll_diverges() {
    // A small initial roll excites the channel; with b̂ = b0 = 0.0041 (about
    // 1/28500 of the true input gain) and U = u0 − z3/b0 it blows up.
    let (out, tr) = run(&leader_src(
        r#"altitude = "1""#,
        "altitude = 1.0, phi = 0.01",
        "[agents.controller.roll]\nb0_meaning = \"input_gain\"",
        2.0,
    ));
    let phi = col(&tr, "L.phi");
    let phi_max = phi.iter().map(|x| x.abs()).fold(0.0, f64::max);
    eprintln!(
        "b0 as input gain: failure {:?}, max |phi| {phi_max}",
        out.failure
    );
    let failed = out.failure.is_some();
    assert!(
        failed || phi_max > 1.0,
        "expected divergence, got max |phi| {phi_max}"
    );
    if let Some(f) = &out.failure {
        assert!(f.t < 0.1, "diverged only at t = {}", f.t);
    }
    // The same start with the default (inertia) reading is harmless.
    let (out, tr) = run(&leader_src(
        r#"altitude = "1""#,
        "altitude = 1.0, phi = 0.01",
        "",
        2.0,
    ));
    assert_completed(&out);
    let phi_max = col(&tr, "L.phi")
        .iter()
        .map(|x| x.abs())
        .fold(0.0, f64::max);
    assert!(
        phi_max <= 0.0101,
        "default roll loop grew the initial roll: {phi_max}"
    );
}

#[test]
fn printed_itd_form_climbs_only_7_6_mm_for_a_1m_step() {
    let (out, tr) = run(&leader_src(
        r#"altitude = "u(t)""#,
        "",
        "[agents.controller.altitude.itd]\nform = \"printed\"",
        5.0,
    ));
    assert_completed(&out);
    let h_end = *col(&tr, "L.altitude").last().unwrap();
    // (1 − α)/β with Table 4: 0.0211/2.7936.
    let dc = (1.0 - 0.9789) / 2.7936;
    eprintln!("printed ITD: final altitude {h_end:.6} m (predicted {dc:.6})");
    assert!(h_end < 0.02, "final altitude {h_end}");
    assert!(
        (h_end - dc).abs() < 0.05 * dc,
        "final {h_end} vs (1-α)/β = {dc}"
    );
}

#[test]
fn printed_leso_gains_first_fall_then_recover_slowly() {
    // What actually happens with β = c·ω0 (c = 3, 3, 1) on the altitude
    // channel: the observer poles are far from −ω0, the estimate of gravity
    // lags, and the leader commanded to climb 1 m first falls almost 3 m
    // ("drifts the wrong way"), bottoming out around t ≈ 2.4 s; it then
    // recovers and creeps onto the reference after ≈ 10–20 s (the default
    // bandwidth gains settle in < 1.5 s). It does not diverge.
    let (out, tr) = run(&leader_src(
        r#"altitude = "u(t)""#,
        "",
        "[agents.controller.altitude]\nleso_gains = { printed = { c = [3, 3, 1] } }",
        40.0,
    ));
    assert_completed(&out);
    let t = col(&tr, "t");
    let h = col(&tr, "L.altitude");
    let (k_min, h_min) =
        h.iter().enumerate().fold(
            (0, f64::INFINITY),
            |a, (k, &v)| if v < a.1 { (k, v) } else { a },
        );
    let ts = settling_time(&t, &h, 0.0, 1.0, 0.02);
    eprintln!(
        "printed LESO gains: lowest altitude {h_min:.3} m at t = {:.2} s, 2 % settling {ts:.2} s, final {:.6}",
        t[k_min],
        h.last().unwrap()
    );
    assert!(h_min < -2.0, "expected a fall of metres, lowest {h_min}");
    assert!(
        (1.0..5.0).contains(&t[k_min]),
        "lowest point at {}",
        t[k_min]
    );
    assert!(ts > 5.0, "settles too fast for the printed gains: {ts}");
    assert!(
        (h.last().unwrap() - 1.0).abs() < 1e-3,
        "no eventual recovery"
    );
}
