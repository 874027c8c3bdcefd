//! Bounded consensus commands (`saturation` in a follower controller): a
//! swarm starting tens of metres apart diverges under the paper's linear
//! laws and gathers with the bounds; a follower far from its slot flies at
//! the bounded speed and climbs at the bounded rate; bounds that are never
//! reached leave results bit-identical to the paper's laws.

use crate::common;

use common::{col, run_traced, scenario};
use rotorsync::{Outcome, Simulation};

/// The bounds of the gathering runs.
const SATURATION: &str = "saturation = { max_accel = 3.0, max_speed = 3.0, max_climb_rate = 1.0 }";

/// A leader and 29 followers scattered over a 30 m × 30 m box at altitudes
/// 4–16 m (up to about 40 m apart), gathering into a 10 × 3 grid on the
/// 2-nearest graph by formation offset, the leader reaching four of the
/// front row; `controller_extra` is added to the followers' controller.
fn swarm(controller_extra: &str) -> String {
    format!(
        r#"name = "gather30"
[sim]
dt = 0.001
t_final = 40.0
record_every = 1.0

[[agents]]
id = "L"
initial = {{ altitude = 10.0 }}
controller = {{ kind = "leader", references = {{ altitude = "10.0" }} }}

[[groups]]
count = 29
id = "F{{i}}"
initial = {{ layout = "random_box", min = [-15.0, -15.0, 4.0], max = [15.0, 15.0, 16.0], seed = 3 }}
formation = {{ layout = "grid", spacing = 2.5, columns = 10, center = [0.0, 5.0, 0.0] }}
controller = {{ kind = "follower", limits = {{ thrust = [0.0, 19.0] }}{controller_extra} }}

[graph]
generate = {{ kind = "nearest", k = 2, by = "formation" }}
edges = [{{ from = "L", to = "F1" }}, {{ from = "L", to = "F4" }}, {{ from = "L", to = "F7" }}, {{ from = "L", to = "F10" }}]

[metrics]
settle_time = 35.0
"#
    )
}

fn run(src: &str) -> Outcome {
    Simulation::new(scenario(src, "gather30")).unwrap().run()
}

#[test]
fn a_scattered_swarm_diverges_with_the_papers_laws_and_gathers_with_bounds() {
    // The paper's laws: tens of m/s² of virtual acceleration tilt the
    // followers past 89° within half a second.
    let free = run(&swarm(""));
    let f = free.failure.expect("the unbounded swarm diverges");
    assert!(f.t < 1.0, "diverged only at {f}");

    // Tilt and thrust limits alone keep the attitude but not the altitudes:
    // they fly apart.
    let limited = run(
        &swarm(", limits = { max_tilt_deg = 20.0, thrust = [0.0, 19.0] }")
            .replace("limits = { thrust = [0.0, 19.0] }, limits", "limits"),
    );
    assert!(limited.failure.is_none());
    let c = limited.metrics.consensus.as_ref().unwrap();
    assert!(
        c.0[2].time.is_none() && c.0[2].final_spread > 10.0,
        "altitude with limits only: {:?}",
        c.0[2]
    );

    // Bounded: every channel reaches consensus, and the formation is held.
    let bounded = run(&swarm(&format!(", {SATURATION}")));
    assert!(bounded.failure.is_none(), "{:?}", bounded.failure);
    let c = bounded.metrics.consensus.as_ref().unwrap();
    for (ch, m) in c.iter() {
        let t = m
            .time
            .unwrap_or_else(|| panic!("{ch:?}: no consensus: {m:?}"));
        assert!(t < 30.0, "{ch:?}: consensus only at {t} s");
    }
    assert!(c.0[0].initial_spread > 30.0 && c.0[1].initial_spread > 30.0);
    let fm = bounded.metrics.formation.as_ref().unwrap();
    assert!(fm.max_error < 1.0, "formation error after 35 s: {fm:?}");
}

/// A leader hovering at `leader` and one follower starting at `follower`
/// (`[x, y, altitude]`) with `controller` (the follower's controller keys).
fn pair(leader: [f64; 3], follower: [f64; 3], controller: &str, t_final: f64) -> String {
    let [lx, ly, lh] = leader;
    let [fx, fy, fh] = follower;
    format!(
        r#"[sim]
dt = 0.001
t_final = {t_final}
record_every = 0.1

[[agents]]
id = "L"
initial = {{ x = {lx}, y = {ly}, altitude = {lh} }}
controller = {{ kind = "leader", references = {{ x = "{lx}", y = "{ly}", altitude = "{lh}" }} }}

[[agents]]
id = "F"
initial = {{ x = {fx}, y = {fy}, altitude = {fh} }}
controller = {{ kind = "follower", {controller} }}

[graph]
edges = [{{ from = "L", to = "F" }}]
"#
    )
}

/// Mean rate of a trace column between the rows at `t0` and `t1`.
fn slope(t: &[f64], v: &[f64], t0: f64, t1: f64) -> f64 {
    let i0 = t.iter().position(|&x| x >= t0 - 1e-9).unwrap();
    let i1 = t.iter().position(|&x| x >= t1 - 1e-9).unwrap();
    (v[i1] - v[i0]) / (t[i1] - t[i0])
}

#[test]
fn a_follower_far_below_climbs_at_the_bounded_rate() {
    // With the gravity feed-forward the thrust balances where the rate term
    // cancels the bounded position term: ḣ_F − ḣ_L = max_climb_rate exactly.
    let src = pair(
        [0.0, 0.0, 30.0],
        [0.0, 0.0, 0.0],
        "gains = { gravity_feedforward = true }, saturation = { max_climb_rate = 1.5 }",
        6.0,
    );
    let (out, tr, _) = run_traced(&scenario(&src, "climb"));
    assert!(out.failure.is_none());
    let t = col(&tr, "t");
    let rel: Vec<f64> = col(&tr, "F.altitude")
        .iter()
        .zip(col(&tr, "L.altitude"))
        .map(|(f, l)| f - l)
        .collect();
    let v = slope(&t, &rel, 1.0, 5.0);
    assert!((v - 1.5).abs() < 1e-6, "relative climb rate {v}");
    // Without the bound the same start asks for 4·10⁵ N at once.
    let free = pair(
        [0.0, 0.0, 30.0],
        [0.0, 0.0, 0.0],
        "gains = { gravity_feedforward = true }",
        0.5,
    );
    let (out, _, _) = run_traced(&scenario(&free, "climb"));
    let d = out.metrics.demands["F"].max_thrust;
    assert!(d > 1e5, "largest thrust {d}");
}

#[test]
fn a_follower_far_off_flies_at_the_bounded_speed_towards_its_slot() {
    // 60 m off along (3, 4)/5 from the leader at the origin: the commanded
    // velocity is −(K_x/k_x·Δx, K_y/k_y·Δy) scaled to max_speed, and the
    // ground velocity settles on it (the tilt returns to zero at constant
    // speed).
    let g = rotorsync::control::ConsensusGains::paper();
    let src = pair(
        [0.0, 0.0, 10.0],
        [36.0, 48.0, 10.0],
        "saturation = { max_accel = 4.0, max_speed = 2.0 }",
        8.0,
    );
    let (out, tr, _) = run_traced(&scenario(&src, "fly"));
    assert!(out.failure.is_none());
    let t = col(&tr, "t");
    let vx = slope(&t, &col(&tr, "F.x"), 6.0, 8.0);
    let vy = slope(&t, &col(&tr, "F.y"), 6.0, 8.0);
    let speed = vx.hypot(vy);
    assert!((speed - 2.0).abs() < 1e-3, "ground speed {speed}");
    // The commanded direction at the middle of the interval.
    let i = t.iter().position(|&x| x >= 7.0 - 1e-9).unwrap();
    let (dx, dy) = (col(&tr, "F.x")[i], col(&tr, "F.y")[i]);
    let (cx, cy) = (-g.K_x / g.k_x * dx, -g.K_y / g.k_y * dy);
    let turn = (cx * vy - cy * vx).atan2(cx * vx + cy * vy);
    assert!(
        turn.abs() < 1e-3,
        "velocity ({vx}, {vy}) off the commanded direction by {turn} rad"
    );
}

#[test]
fn bounds_never_reached_leave_a_paper_run_bit_identical() {
    let paper = include_str!("../../../../scenarios/paper/consensus.toml");
    let loose = paper.replace(
        "kind = \"follower\"",
        "kind = \"follower\"\nsaturation = { max_accel = 1e9, max_speed = 1e9, max_climb_rate = 1e9 }",
    );
    let tight = paper.replace(
        "kind = \"follower\"",
        "kind = \"follower\"\nsaturation = { max_climb_rate = 0.05 }",
    );
    assert_ne!(loose, paper);
    let runs: Vec<_> = [paper, &loose, &tight]
        .iter()
        .map(|src| {
            let (out, tr, finals) = run_traced(&scenario(src, "consensus"));
            assert!(out.failure.is_none());
            (serde_json::to_string(&out.metrics).unwrap(), tr, finals)
        })
        .collect();
    assert_eq!(runs[0].0, runs[1].0, "metrics");
    let bits = |v: &mut dyn Iterator<Item = &f64>| -> Vec<u64> { v.map(|x| x.to_bits()).collect() };
    assert_eq!(runs[0].1.columns, runs[1].1.columns);
    assert_eq!(
        bits(&mut runs[0].1.data.iter()),
        bits(&mut runs[1].1.data.iter()),
        "trace"
    );
    assert_eq!(
        bits(&mut runs[0].2.iter().flatten()),
        bits(&mut runs[1].2.iter().flatten()),
        "final states"
    );
    // A bound that is reached changes the run (the comparison above can fail).
    assert_ne!(runs[0].0, runs[2].0);
}
