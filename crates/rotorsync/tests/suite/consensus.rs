//! Issue 4: the followers' consensus laws (Eqs. 26, 29, 32, Table 7) on the
//! full model — the graph of Figure 7, the formation law with offsets, the
//! linear mode predictions against simulated decay, directed and switching
//! graphs, leaderless agreement, the OPI arithmetic and the gravity
//! feed-forward option.

use crate::common;
use rotorsync::Channel;
use rotorsync::graph::{Complex64, ModeModel};
use rotorsync::metrics::opi::{OpiWeights, opi};
use rotorsync::model::Vehicle;
use rotorsync::paper;

use common::col;
use rotorsync::{Outcome, Scenario, Trace};

const FIGURE7: &str = r#"
[graph]
edges = [
  { from = "L", to = "F1" }, { from = "L", to = "F2" },
  { from = "F1", to = "F2" }, { from = "F2", to = "F1" },
]
"#;

fn parse(src: &str) -> Scenario {
    common::scenario(src, "consensus_test")
}

/// Runs with a trace; returns the outcome, the trace and the final states.
fn run(src: &str) -> (Outcome, Trace, Vec<[f64; 12]>) {
    let (out, trace, finals) = common::run_traced(&parse(src));
    assert!(
        out.failure.is_none(),
        "run diverged: {}",
        out.failure.as_ref().unwrap()
    );
    (out, trace, finals)
}

fn sim_header(t_final: f64, record_every: f64) -> String {
    format!("[sim]\ndt = 0.001\nt_final = {t_final}\nrecord_every = {record_every}\n")
}

/// The leader hovering at `h` (reference h), at the origin.
fn hover_leader(h: f64) -> String {
    format!(
        "[[agents]]\nid = \"L\"\ninitial = {{ altitude = {h} }}\n[agents.controller]\n\
         kind = \"leader\"\n[agents.controller.references]\naltitude = \"{h}\"\n"
    )
}

/// A follower with initial states and optional offsets (inline-table bodies).
fn follower(id: &str, init: &str, rho: &str) -> String {
    let mut s = format!("[[agents]]\nid = \"{id}\"\ninitial = {{ {init} }}\n");
    if !rho.is_empty() {
        s += &format!("formation = {{ {rho} }}\n");
    }
    s += "[agents.controller]\nkind = \"follower\"\n";
    s
}

/// A deterministic linear congruential generator, uniform in [lo, hi).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Least-squares slope of ln|e| against t over [t0, t1]: minus the decay rate.
fn log_slope(t: &[f64], e: &[f64], t0: f64, t1: f64) -> f64 {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(e)
        .filter(|(tk, _)| **tk >= t0 && **tk <= t1)
        .map(|(tk, ek)| (*tk, ek.abs().ln()))
        .collect();
    let n = pts.len() as f64;
    assert!(n >= 10.0, "too few points in the fit window");
    let (mt, my) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (x, y) in &pts {
        sxy += (x - mt) * (y - my);
        sxx += (x - mt) * (x - mt);
    }
    sxy / sxx
}

// ------------------------------------------------------------------ graph

#[test]
fn figure7_laplacian_from_the_consensus_scenario() {
    let src = include_str!("../../../../scenarios/paper/consensus.toml");
    let sc = parse(src);
    let l = sc.graphs[0].1.laplacian();
    let expected = [[0.0, 0.0, 0.0], [-1.0, 2.0, -1.0], [-1.0, -1.0, 2.0]];
    assert_eq!((l.nrows(), l.ncols()), (3, 3));
    for i in 0..3 {
        for j in 0..3 {
            assert_eq!(l[(i, j)], expected[i][j], "L[{i}][{j}]");
        }
    }
    // Followers' block eigenvalues 1 and 3 (PAPER-NOTES).
    let ev = sc.graphs[0].1.reduced_laplacian_eigenvalues(0).unwrap();
    let mut re: Vec<f64> = ev.iter().map(|z| z.re).collect();
    re.sort_by(f64::total_cmp);
    assert!(
        (re[0] - 1.0).abs() < 1e-12 && (re[1] - 3.0).abs() < 1e-12,
        "{ev:?}"
    );
}

#[test]
fn graph_without_spanning_tree_is_refused_naming_the_follower() {
    // F2 only sends to F1 and receives from nobody: not reachable from L.
    let src = format!(
        "{}{}{}{}\n[graph]\nedges = [ {{ from = \"L\", to = \"F1\" }}, {{ from = \"F2\", to = \"F1\" }} ]\n",
        sim_header(1.0, 0.01),
        hover_leader(0.0),
        follower("F1", "", ""),
        follower("F2", "", "")
    );
    let err = Scenario::from_toml_str(&src, "t").expect_err("must be refused");
    let msg = err.to_string();
    eprintln!("refusal: {msg}");
    assert!(msg.contains("F2"), "error does not name F2: {msg}");
    assert!(
        !msg.contains("F1,") && !msg.contains("F1 "),
        "names F1 too: {msg}"
    );
    assert!(
        msg.contains("graph"),
        "error does not name the field: {msg}"
    );

    // The same in a switching schedule: refused at the switch.
    let src = format!(
        "{}{}{}{}{FIGURE7}\n[[graph.schedule]]\nt = 5.0\nedges = [ {{ from = \"L\", to = \"F1\" }}, {{ from = \"F2\", to = \"F1\" }} ]\n",
        sim_header(10.0, 0.01),
        hover_leader(0.0),
        follower("F1", "", ""),
        follower("F2", "", "")
    );
    let msg = Scenario::from_toml_str(&src, "t")
        .expect_err("switch to a graph without spanning tree")
        .to_string();
    eprintln!("refusal: {msg}");
    assert!(msg.contains("F2") && msg.contains("schedule"), "{msg}");
}

// --------------------------------------------------------------- formation

/// Leader hovering at 1 m, followers with x, y and altitude offsets.
fn triangle_src(law: &str) -> String {
    format!(
        "{}{}{}{}{FIGURE7}\n[formation]\nlaw = \"{law}\"\n",
        sim_header(45.0, 0.05),
        hover_leader(1.0),
        follower(
            "F1",
            "x = 0.5, y = 0.5, altitude = 1.0",
            "x = 1.0, y = 1.0, altitude = 0.5"
        ),
        follower(
            "F2",
            "x = -0.5, y = -0.5, altitude = 1.0",
            "x = -1.0, y = 1.0, altitude = -0.3"
        ),
    )
}

#[test]
fn formation_law_with_offsets_reaches_leader_plus_rho() {
    let (_, _, s) = run(&triangle_src("intended"));
    let rho = [[0.0, 0.0, 0.0], [1.0, 1.0, 0.5], [-1.0, 1.0, -0.3]];
    let pos = |i: usize| [s[i][0], s[i][1], -s[i][2]];
    let l = pos(0);
    for (i, r) in rho.iter().enumerate().skip(1) {
        let p = pos(i);
        for c in 0..3 {
            let err = p[c] - (l[c] + r[c]);
            eprintln!("intended law: F{i} channel {c}: error {err:.2e}");
            assert!(err.abs() < 0.01, "F{i} channel {c}: {err}");
        }
    }
}

#[test]
fn printed_formation_law_ignores_the_offsets() {
    let (_, _, s) = run(&triangle_src("printed"));
    let pos = |i: usize| [s[i][0], s[i][1], -s[i][2]];
    let l = pos(0);
    let rho = [[0.0, 0.0, 0.0], [1.0, 1.0, 0.5], [-1.0, 1.0, -0.3]];
    for (i, r) in rho.iter().enumerate().skip(1) {
        let p = pos(i);
        let to_leader = (0..3).map(|c| (p[c] - l[c]).powi(2)).sum::<f64>().sqrt();
        let to_target = (0..3)
            .map(|c| (p[c] - l[c] - r[c]).powi(2))
            .sum::<f64>()
            .sqrt();
        eprintln!(
            "printed law: F{i} {to_leader:.2e} m from the leader, {to_target:.3} m from leader + ρ"
        );
        assert!(to_leader < 0.01, "F{i} not on the leader: {to_leader}");
        assert!(to_target > 0.5, "F{i} near its offset: {to_target}");
    }
}

// -------------------------------------------------------- linear predictions

#[test]
fn x_decay_rate_matches_the_linear_prediction_for_lambda_1() {
    // Leader hovering at the origin; followers offset by a small x only and
    // not antisymmetrically, so the slow λ = 1 mode is excited.
    let src = format!(
        "{}{}{}{}{FIGURE7}",
        sim_header(25.0, 0.01),
        hover_leader(1.0),
        follower("F1", "x = 0.1, altitude = 1.0", ""),
        follower("F2", "x = 0.05, altitude = 1.0", ""),
    );
    let (_, tr, _) = run(&src);
    let t = col(&tr, "t");
    let xl = col(&tr, "L.x");
    let (x1, x2) = (col(&tr, "F1.x"), col(&tr, "F2.x"));
    // Envelope: the largest pairwise error.
    let e: Vec<f64> = (0..t.len())
        .map(|k| {
            [xl[k] - x1[k], xl[k] - x2[k], x1[k] - x2[k]]
                .iter()
                .map(|v| v.abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let rate = -log_slope(&t, &e, 8.0, 20.0);
    let g = rotorsync::control::ConsensusGains::paper();
    let pred = ModeModel::translational(g.k_x, g.K_x).predict(&[Complex64::new(1.0, 0.0)]);
    let expected = pred[0].decay_rate;
    eprintln!("x decay: simulated {rate:.4} 1/s, predicted (λ = 1) {expected:.4} 1/s");
    assert!((expected - 0.2596).abs() < 1e-3, "prediction {expected}");
    assert!(
        (rate - expected).abs() < 0.1 * expected,
        "simulated {rate} vs predicted {expected}"
    );
}

#[test]
fn altitude_decay_rate_matches_the_linear_prediction() {
    // The altitude modes decay at ≈ 34–36 1/s, as fast as the leader's own
    // start-up transient, so the reference agent here is an open-loop
    // vehicle at exact hover thrust (it hovers perfectly); gravity
    // feed-forward removes the followers' static sag so that the errors
    // decay to zero. Two starts: symmetric (only λ = 1) and antisymmetric
    // (only λ = 3) in the followers' altitudes.
    let v = Vehicle::paper();
    let g = rotorsync::control::ConsensusGains::paper();
    let model = ModeModel::altitude(g.K_z1, g.K_z2, v.m);
    for (lambda, h1, h2) in [(1.0, 1.01, 1.01), (3.0, 1.01, 0.99)] {
        let src = format!(
            "{}[[agents]]\nid = \"L\"\nrole = \"solo\"\ninitial = {{ altitude = 1.0 }}\n\
             [agents.controller]\nkind = \"open_loop\"\nschedule = [[0.0, {}, 0.0, 0.0, 0.0]]\n\
             {}{}{FIGURE7}\n[consensus]\ngravity_feedforward = true\n",
            sim_header(0.4, 0.001),
            v.m * v.g,
            follower("F1", &format!("altitude = {h1}"), ""),
            follower("F2", &format!("altitude = {h2}"), ""),
        );
        let (_, tr, _) = run(&src);
        let t = col(&tr, "t");
        let hl = col(&tr, "L.altitude");
        let (h1, h2) = (col(&tr, "F1.altitude"), col(&tr, "F2.altitude"));
        let e: Vec<f64> = (0..t.len())
            .map(|k| (h1[k] - hl[k]).abs().max((h2[k] - hl[k]).abs()))
            .collect();
        let rate = -log_slope(&t, &e, 0.05, 0.25);
        let expected = model.predict(&[Complex64::new(lambda, 0.0)])[0].decay_rate;
        eprintln!(
            "altitude decay, λ = {lambda}: simulated {rate:.3} 1/s, predicted {expected:.3} 1/s"
        );
        assert!(
            (rate - expected).abs() < 0.1 * expected,
            "λ = {lambda}: simulated {rate} vs predicted {expected}"
        );
    }
}

// --------------------------------------------------------- directed graphs

#[test]
fn six_agent_directed_chain_with_back_edge_reaches_consensus_from_random_starts() {
    // L → F1 → F2 → F3 → F4 → F5 plus the back edge F5 → F4: a spanning
    // tree from L, not symmetric. Followers' block eigenvalues: 1 (×3),
    // (3 ± √5)/2; the slowest x mode (λ = 0.382) decays at ≈ 0.095 1/s.
    let mut rng = Lcg(20200612);
    let mut src = sim_header(70.0, 0.1) + &hover_leader(1.0);
    let mut initial = Vec::new();
    for i in 1..=5 {
        let (x, y) = (rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
        let h = rng.uniform(0.5, 1.5);
        let psi = rng.uniform(-0.5, 0.5);
        initial.push([x, y, h, psi]);
        src += &follower(
            &format!("F{i}"),
            &format!("x = {x}, y = {y}, altitude = {h}, psi = {psi}"),
            "",
        );
    }
    src += r#"
[graph]
edges = [
  { from = "L", to = "F1" }, { from = "F1", to = "F2" }, { from = "F2", to = "F3" },
  { from = "F3", to = "F4" }, { from = "F4", to = "F5" }, { from = "F5", to = "F4" },
]
"#;
    let sc = parse(&src);
    let g = &sc.graphs[0].1;
    let l = g.laplacian();
    assert!(l != l.transpose(), "the graph should not be symmetric");
    let ev = g.reduced_laplacian_eigenvalues(0).unwrap();
    assert!(ev.iter().all(|z| z.re > 0.3), "{ev:?}");
    let (out, _, _) = run(&src);
    for (c, m) in out.metrics.consensus.iter().flat_map(|p| p.iter()) {
        eprintln!(
            "6 agents, {c}: initial spread {:.3}, final spread {:.2e}, consensus time {:?}",
            m.initial_spread, m.final_spread, m.time
        );
        assert!(m.initial_spread > 0.2, "{c}: the start is not spread out");
        assert!(
            m.final_spread < 0.01,
            "{c}: final pairwise error {}",
            m.final_spread
        );
    }
}

/// Figure 7 until t = 2 s, then F1 loses the edge from L but still hears
/// from F2 (which hears from L), when `switch` is on. Followers' block
/// eigenvalues 1, 3 before and (3 ± √5)/2 after the switch.
fn switching_src(switch: bool) -> String {
    let mut s = format!(
        "{}{}{}{}{FIGURE7}",
        sim_header(60.0, 0.01),
        hover_leader(1.0),
        follower("F1", "x = 0.5, y = 0.5, altitude = 0.8, psi = 0.5", ""),
        follower("F2", "x = -0.5, y = -0.3, altitude = 1.2, psi = -0.3", ""),
    );
    if switch {
        s += r#"
[[graph.schedule]]
t = 2.0
edges = [ { from = "L", to = "F2" }, { from = "F1", to = "F2" }, { from = "F2", to = "F1" } ]
"#;
    }
    s
}

#[test]
fn switching_topology_changes_the_graph_at_the_given_time_and_still_converges() {
    let sc = parse(&switching_src(true));
    assert_eq!(sc.graphs.len(), 2);
    assert_eq!(sc.graphs[1].0, 2.0);
    let (l, f1) = (0, 1);
    assert_eq!(sc.graphs[0].1.weight(f1, l), 1.0);
    assert_eq!(sc.graphs[1].1.weight(f1, l), 0.0);

    let (out, tr, _) = run(&switching_src(true));
    let (_, tr_fixed, _) = run(&switching_src(false));
    let t = col(&tr, "t");
    let (a, b) = (col(&tr, "F1.x"), col(&tr_fixed, "F1.x"));
    // Identical until the switch, different after it.
    let before = (0..t.len())
        .filter(|&k| t[k] < 1.995)
        .map(|k| (a[k] - b[k]).abs())
        .fold(0.0, f64::max);
    let after = (0..t.len())
        .filter(|&k| t[k] > 2.0 && t[k] < 10.0)
        .map(|k| (a[k] - b[k]).abs())
        .fold(0.0, f64::max);
    eprintln!("switching: F1.x difference {before:e} before, {after:.2e} after the switch");
    assert_eq!(before, 0.0, "runs differ before the switch");
    assert!(after > 1e-4, "the switch had no effect: {after}");
    for (c, m) in out.metrics.consensus.iter().flat_map(|p| p.iter()) {
        eprintln!("switching, {c}: final spread {:.2e}", m.final_spread);
        assert!(m.final_spread < 0.01, "{c}: {}", m.final_spread);
    }
}

/// Four followers on a directed ring, no leader (a balanced graph), from
/// random starts; with `level`, all start at altitude 1 m and ψ = 0 (spread
/// in x, y only).
fn ring_src(feedforward: bool, level: bool, t_final: f64) -> (String, Vec<[f64; 4]>) {
    let mut rng = Lcg(4);
    let mut src = sim_header(t_final, 0.01);
    let mut init = Vec::new();
    for i in 1..=4 {
        let mut s = [
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(0.5, 1.5),
            rng.uniform(-0.5, 0.5),
        ];
        if level {
            s[2] = 1.0;
            s[3] = 0.0;
        }
        src += &follower(
            &format!("F{i}"),
            &format!(
                "x = {}, y = {}, altitude = {}, psi = {}",
                s[0], s[1], s[2], s[3]
            ),
            "",
        );
        init.push(s);
    }
    src += r#"
[graph]
edges = [
  { from = "F1", to = "F2" }, { from = "F2", to = "F3" },
  { from = "F3", to = "F4" }, { from = "F4", to = "F1" },
]
"#;
    src += &format!("[consensus]\ngravity_feedforward = {feedforward}\n");
    (src, init)
}

/// Runs the ring; per channel (x, y, h, ψ): final spread and
/// |final mean − initial average|.
fn ring_agreement(level: bool) -> [(f64, f64); 4] {
    let (src, init) = ring_src(true, level, 60.0);
    let (out, _, s) = run(&src);
    let finals = |i: usize| [s[i][0], s[i][1], -s[i][2], s[i][5]];
    let mut res = [(0.0, 0.0); 4];
    for (c, name) in ["x", "y", "altitude", "psi"].iter().enumerate() {
        let avg = init.iter().map(|v| v[c]).sum::<f64>() / 4.0;
        let mean_end = (0..4).map(|i| finals(i)[c]).sum::<f64>() / 4.0;
        let spread = out.metrics.consensus.unwrap()[Channel::from_index(c)].final_spread;
        assert_eq!(Channel::from_index(c).name(), *name);
        eprintln!(
            "ring (level start: {level}) {name}: final spread {spread:.2e}, \
             final mean {mean_end:.5}, initial average {avg:.5}"
        );
        res[c] = (spread, (mean_end - avg).abs());
    }
    res
}

#[test]
fn leaderless_ring_agrees_on_the_average() {
    // A directed ring is balanced (1ᵀL = 0), so with zero initial rates the
    // linearised laws keep Σx, Σy, Σh, Σψ constant: the agreement value is
    // the average of the starts. Altitude needs the gravity feed-forward
    // here: without a leader nothing else carries the weight (next test).
    //
    // Spread in x, y only: the linear invariant holds closely.
    let r = ring_agreement(true);
    for (c, (spread, off)) in r.iter().enumerate() {
        assert!(*spread < 0.01, "channel {c}: no agreement {spread}");
        assert!(
            *off < 1e-3,
            "channel {c}: agreed {off} away from the average"
        );
    }
    // Spread in all four channels: the altitude transient (thrust far from
    // m·g for ~0.1 s, while the tilt commands assume m·g) and the yaw
    // transient bend the horizontal accelerations differently per agent,
    // so x, y agree on a value about 1 cm from the average: "average-like".
    let r = ring_agreement(false);
    for (c, (spread, off)) in r.iter().enumerate() {
        assert!(*spread < 0.01, "channel {c}: no agreement {spread}");
        assert!(
            *off < 0.03,
            "channel {c}: agreed {off} away from the average"
        );
    }
}

#[test]
fn leaderless_ring_without_gravity_feedforward_falls_together() {
    // Σᵢ f_t,i = 0 on a balanced graph: the team agrees while in free fall.
    let (src, init) = ring_src(false, false, 1.0);
    let (_, _, s) = run(&src);
    let h0 = init.iter().map(|v| v[2]).sum::<f64>() / 4.0;
    let h1 = (0..4).map(|i| -s[i][2]).sum::<f64>() / 4.0;
    let g = Vehicle::paper().g;
    eprintln!("ring without feed-forward: mean altitude {h0:.4} -> {h1:.4} in 1 s");
    assert!(
        ((h0 - h1) - 0.5 * g).abs() < 0.05 * 0.5 * g,
        "mean altitude fell {} m in 1 s",
        h0 - h1
    );
}

// ------------------------------------------------------------------- OPI

#[test]
fn opi_of_table_8() {
    // Rows: pairs (L−F1, L−F2, F1−F2); columns x, y, z (h), ψ.
    let table8 = paper::tuning_case_iae_by_pair();
    let v = opi(&table8, &OpiWeights::paper()).unwrap();
    let sum: f64 = table8.iter().flatten().sum();
    assert!((sum - 10.143896).abs() < 1e-9, "sum {sum}");
    assert!((v - paper::TUNING_CASE_OPI).abs() < 5e-7, "OPI {v}");
}

// ---------------------------------------------------------- feed-forward

#[test]
fn gravity_feedforward_removes_the_altitude_sag() {
    let v = Vehicle::paper();
    let g = rotorsync::control::ConsensusGains::paper();
    let sag = |ff: bool| {
        let src = format!(
            "{}{}{}{}{FIGURE7}\n[consensus]\ngravity_feedforward = {ff}\n",
            sim_header(3.0, 0.01),
            hover_leader(1.0),
            follower("F1", "altitude = 1.0", ""),
            follower("F2", "altitude = 1.0", ""),
        );
        let (_, _, s) = run(&src);
        let hl = -s[0][2];
        [hl - -s[1][2], hl - -s[2][2]]
    };
    let off = sag(false);
    let on = sag(true);
    // Linear prediction: L_ff·δ = (m g / K_z1)·1 with L_ff·1 = 1.
    let predicted = v.m * v.g / g.K_z1;
    eprintln!("altitude sag: without {off:?}, with {on:?} (predicted {predicted:.6} m)");
    for d in off {
        assert!((d - predicted).abs() < 0.1 * predicted, "sag {d}");
    }
    for d in on {
        assert!(d.abs() < 0.05 * predicted, "sag with feed-forward {d}");
    }
}
