//! Unit tests of the network: the samplers' statistics against their
//! configuration, the loss models' rates and bursts, the hold's ordering,
//! broadcasting (periods, phases, triggers), range limits, failures,
//! bounded buffers, and the checks of `[network]`.

use super::*;
use crate::scenario::Scenario;

/// Mean, variance and fourth central moment of `xs`.
fn moments(xs: &[f64]) -> (f64, f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let m4 = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n;
    (mean, var, m4)
}

#[test]
fn latency_samples_have_the_configured_mean_and_variance() {
    let cases = [
        Latency::Uniform {
            min: 0.001,
            max: 0.009,
        },
        // Truncated on both sides, and one far in the upper tail.
        Latency::Normal {
            mean: 0.005,
            sd: 0.003,
            min: 0.0,
            max: 0.012,
        },
        Latency::Normal {
            mean: 0.0,
            sd: 0.001,
            min: 0.003,
            max: 0.02,
        },
        Latency::Exponential {
            shift: 0.002,
            mean: 0.004,
            max: 0.03,
        },
    ];
    let n = 200_000;
    for (k, l) in cases.iter().enumerate() {
        let mut rng = Stream::keyed(11, "network.latency", &format!("case{k}"));
        // The sampler a link keeps.
        let sampler = LatencySampler::new(*l);
        let xs: Vec<f64> = (0..n).map(|_| sampler.sample(Some(&mut rng))).collect();
        let (lo, hi) = match *l {
            Latency::Uniform { min, max } | Latency::Normal { min, max, .. } => (min, max),
            Latency::Exponential { shift, max, .. } => (shift, max),
            Latency::Constant { value } => (value, value),
        };
        assert!(
            xs.iter().all(|&x| (lo..=hi).contains(&x)),
            "{l:?}: outside the window"
        );
        let (mean, var, m4) = moments(&xs);
        // Standard errors of the sample mean and of the sample variance.
        let se_mean = (l.variance() / n as f64).sqrt();
        let se_var = ((m4 - var * var) / n as f64).sqrt();
        assert!(
            (mean - l.mean()).abs() < 4.0 * se_mean,
            "{l:?}: mean {mean} vs {} (se {se_mean})",
            l.mean()
        );
        assert!(
            (var - l.variance()).abs() < 4.0 * se_var,
            "{l:?}: variance {var} vs {} (se {se_var})",
            l.variance()
        );
        // And the tests are not vacuous: the untruncated moments differ.
        if let Latency::Normal { mean, sd, .. } = *l {
            assert!((l.mean() - mean).abs() > 10.0 * se_mean, "{l:?}");
            assert!((l.variance() - sd * sd).abs() > 10.0 * se_var, "{l:?}");
        }
    }
    // A constant draws nothing and is itself.
    let c = Latency::Constant { value: 0.004 };
    assert_eq!(c.sample(None), 0.004);
}

/// Run lengths of consecutive losses.
fn bursts(lost: &[bool]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut run = 0;
    for &l in lost {
        if l {
            run += 1;
        } else if run > 0 {
            out.push(run);
            run = 0;
        }
    }
    out
}

#[test]
fn loss_models_lose_at_their_rates_with_their_bursts() {
    let n = 400_000;
    let draw = |model: Loss, key: &str| -> Vec<bool> {
        let mut rng = Stream::keyed(5, "network.loss", key);
        let mut p = LossProcess::new(model);
        (0..n).map(|_| p.lost(Some(&mut rng))).collect()
    };
    // Bernoulli: rate p within 4 standard errors, bursts geometric 1/(1 − p).
    let p = 0.1;
    let b = Loss::Bernoulli { p };
    let lost = draw(b, "bernoulli");
    let rate = lost.iter().filter(|&&l| l).count() as f64 / n as f64;
    assert!(
        (rate - p).abs() < 4.0 * (p * (1.0 - p) / n as f64).sqrt(),
        "{rate}"
    );
    let runs = bursts(&lost);
    let mean_burst = runs.iter().sum::<usize>() as f64 / runs.len() as f64;
    assert!((mean_burst - b.mean_burst()).abs() < 0.01, "{mean_burst}");

    // Gilbert–Elliott, losses only in the bad state: stationary rate
    // p_gb/(p_gb + p_bg) = 0.2, mean burst 1/p_bg = 4 messages.
    let ge = Loss::GilbertElliott {
        p_gb: 0.0625,
        p_bg: 0.25,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    assert_eq!(ge.stationary_rate(), 0.2);
    let lost = draw(ge, "ge");
    let rate = lost.iter().filter(|&&l| l).count() as f64 / n as f64;
    // Bursty losses are correlated: the standard error of the rate is
    // larger than Bernoulli's by √((1 + ρ)/(1 − ρ)), ρ = 1 − p_gb − p_bg.
    let rho = 1.0 - 0.0625 - 0.25;
    let se = (0.2 * 0.8 / n as f64 * (1.0 + rho) / (1.0 - rho)).sqrt();
    assert!((rate - 0.2).abs() < 4.0 * se, "rate {rate} (se {se})");
    let runs = bursts(&lost);
    let mean_burst = runs.iter().sum::<usize>() as f64 / runs.len() as f64;
    let se_burst = (0.75f64.sqrt() / 0.25) / (runs.len() as f64).sqrt();
    assert!(
        (mean_burst - 4.0).abs() < 4.0 * se_burst,
        "mean burst {mean_burst} (se {se_burst})"
    );
    // A Bernoulli channel of the same rate has bursts of 1.25: the test
    // tells the two apart.
    assert!(mean_burst > 3.0);

    // Lossy in both states: rate 0.8·0.01 + 0.2·0.5.
    let ge2 = Loss::GilbertElliott {
        p_gb: 0.0625,
        p_bg: 0.25,
        loss_good: 0.01,
        loss_bad: 0.5,
    };
    let lost = draw(ge2, "ge2");
    let rate = lost.iter().filter(|&&l| l).count() as f64 / n as f64;
    assert!((ge2.stationary_rate() - 0.108).abs() < 1e-15);
    assert!((rate - 0.108).abs() < 0.004, "{rate}");
}

/// A scenario of a leader `L`, followers `F1`, `F2` (L → F1, L → F2,
/// F1 → F2) and the given `[network]` lines.
fn three(network: &str) -> Scenario {
    let src = format!(
        r#"
[sim]
dt = 0.001
t_final = 1.0

[[agents]]
id = "L"
initial = {{ altitude = 1.0 }}
controller = {{ kind = "leader" }}

[[agents]]
id = "F1"
initial = {{ x = 1.0, altitude = 1.0 }}
controller = {{ kind = "follower" }}

[[agents]]
id = "F2"
initial = {{ x = -1.0, altitude = 1.0 }}
controller = {{ kind = "follower" }}

[graph]
edges = [{{ from = "L", to = "F1" }}, {{ from = "L", to = "F2" }}, {{ from = "F1", to = "F2" }}]

[network]
{network}
"#
    );
    Scenario::from_toml_str(&src, "three").unwrap_or_else(|e| panic!("{e}\n{src}"))
}

/// A synthetic team at step n: agent i at x = `x(i, n)`, the other
/// channels 0.
fn team_at(n_agents: usize, n: usize, x: impl Fn(usize, usize) -> f64) -> Vec<ChannelSample> {
    (0..n_agents)
        .map(|i| ChannelSample {
            q: [x(i, n), 0.0, 0.0, 0.0],
            ..ChannelSample::default()
        })
        .collect()
}

fn origin(_: usize) -> [f64; 3] {
    [0.0; 3]
}

#[test]
fn an_old_message_arriving_late_does_not_replace_a_newer_one() {
    // Link L → F1 (CSR position 0). Message 1 (stamp step 0) takes 5
    // steps, message 2 (stamp step 1) 1 step: message 2 arrives at step 2,
    // message 1 at step 5 and must be dropped as stale. (A latency of up
    // to 5 ms sizes the buffers; the messages are posted by hand.)
    let sc = three("latency = 0.005");
    let mut net = Network::new(&sc).unwrap();
    let e = sc.network.as_ref().unwrap().link(0, 1).unwrap();
    let team = team_at(3, 0, |i, _| i as f64);
    net.start(&team, 0, 0);
    let (ring_off, cap) = (net.senders[0].ring_off, net.senders[0].ring_cap as u64);
    for (seq, stamp, latency_steps) in [(1u64, 0u64, 5.0), (2, 1, 1.0)] {
        net.ring[ring_off + (seq % cap) as usize] = Payload {
            held: Held {
                sample: ChannelSample {
                    q: [100.0 + stamp as f64, 0.0, 0.0, 0.0],
                    ..ChannelSample::default()
                },
                step: stamp,
            },
            seq,
        };
        let mut overflow = 0;
        post(
            &mut net.links[e],
            &mut net.bag,
            seq,
            stamp as f64 + latency_steps,
            &mut overflow,
        );
        assert_eq!(overflow, 0);
    }
    let mut seen = Vec::new();
    for n in 0..8u64 {
        let now = n as f64 + DUE_EPS;
        let Network {
            links,
            holds,
            bag,
            ring,
            senders,
            overflow,
            ..
        } = &mut net;
        if links[e].next_due <= now {
            deliver(
                &mut links[e],
                &mut holds[e],
                bag,
                ring,
                &senders[0],
                now,
                overflow,
            );
        }
        seen.push(holds[e].sample.q[0]);
    }
    // Held: the exact initial state (agent 0 at x = 0) until step 2, then
    // message 2 (x = 101) for good; message 1 (x = 100) never shows.
    assert_eq!(seen, [0.0, 0.0, 101.0, 101.0, 101.0, 101.0, 101.0, 101.0]);
    let c = &net.links[e].counts;
    assert_eq!((c.delivered, c.stale), (2, 1));
}

#[test]
fn the_hold_is_the_newest_message_delivered_so_far() {
    // Random latencies up to 12 steps, a broadcast every step: messages
    // overtake each other all the time. An independent model of the link
    // (the same keyed stream, one draw per message, usable at the first
    // step at or after its arrival) gives the stamp that must be held.
    let sc = three("latency = { dist = \"uniform\", min = 0.0, max = 0.012 }");
    let mut net = Network::new(&sc).unwrap();
    let l = Latency::Uniform {
        min: 0.0,
        max: 0.012,
    };
    let mut rng = Stream::keyed(0, "network.latency", "L->F1");
    let mut arrivals: Vec<(u64, u64)> = Vec::new(); // (arrival step, stamp)
    let mut stale = 0;
    let mut held = 0;
    for n in 0..3000usize {
        let team = team_at(3, n, |i, n| if i == 0 { n as f64 } else { -1.0 });
        let x = l.sample(Some(&mut rng));
        arrivals.push(((n as f64 + x / 0.001 - DUE_EPS).ceil() as u64, n as u64));
        net.exchange(n, &team, 0, origin);
        // The model: the newest stamp among the arrivals by now; of the
        // messages arriving now, all but the newest are stale, and that one
        // too if it is older than what was held.
        let now: Vec<u64> = arrivals
            .iter()
            .filter(|(a, _)| *a == n as u64)
            .map(|&(_, s)| s)
            .collect();
        if let Some(&newest) = now.iter().max() {
            stale += now.len() as u64 - 1;
            if newest >= held {
                held = newest;
            } else {
                stale += 1;
            }
        }
        // CSR position 0 is L → F1.
        assert_eq!(net.received()[0].q[0], held as f64, "step {n}");
    }
    let c = &net.links[sc.network.as_ref().unwrap().link(0, 1).unwrap()].counts;
    assert!(
        stale > 300,
        "only {stale} overtakings: the test would not see a bad hold"
    );
    assert_eq!(c.stale, stale);
    assert_eq!(net.overflow(), 0);
}

#[test]
fn broadcasts_follow_period_phase_and_trigger() {
    // Period 4 control periods, phase 1: instants 1, 5, 9, …
    let sc = three("broadcast_period = 0.004\nphase = 0.001");
    let mut net = Network::new(&sc).unwrap();
    let mut stamps = Vec::new();
    for n in 0..20 {
        net.exchange(n, &team_at(3, n, |_, n| n as f64), 0, origin);
        stamps.push(net.received()[0].q[0]);
    }
    let want: Vec<f64> = (0..20)
        .map(|n| {
            if n < 1 {
                0.0
            } else {
                (1 + 4 * ((n - 1) / 4)) as f64
            }
        })
        .collect();
    assert_eq!(stamps, want);
    assert_eq!(net.senders[0].broadcasts, 5);

    // Event-triggered: L moves 0.25 per step; it sends when it has moved
    // more than 1.0 from what it sent (every 5 steps), at least 0.007 s
    // apart (7 steps), and at the latest after 0.009 s (a heartbeat that
    // does not fire here).
    let sc =
        three("trigger = { threshold = { x = 1.0 }, min_interval = 0.007, max_interval = 0.009 }");
    let mut net = Network::new(&sc).unwrap();
    let mut sent_at = Vec::new();
    for n in 0..40 {
        let before = net.senders[0].broadcasts;
        net.exchange(
            n,
            &team_at(3, n, |i, n| if i == 0 { 0.25 * n as f64 } else { 0.0 }),
            0,
            origin,
        );
        if net.senders[0].broadcasts > before {
            sent_at.push(n);
        }
    }
    // Moved > 1 after 5 steps, but the minimum interval holds it to 7.
    assert_eq!(sent_at, [7, 14, 21, 28, 35]);

    // Without the minimum interval: every 5 steps; a still agent sends only
    // its heartbeat.
    let sc = three("trigger = { threshold = 1.0, max_interval = 0.009 }");
    let mut net = Network::new(&sc).unwrap();
    let (mut moving, mut still) = (Vec::new(), Vec::new());
    for n in 0..40 {
        let b = [net.senders[0].broadcasts, net.senders[1].broadcasts];
        net.exchange(
            n,
            &team_at(3, n, |i, n| if i == 0 { 0.25 * n as f64 } else { 0.0 }),
            0,
            origin,
        );
        if net.senders[0].broadcasts > b[0] {
            moving.push(n);
        }
        if net.senders[1].broadcasts > b[1] {
            still.push(n);
        }
    }
    assert_eq!(moving, [5, 10, 15, 20, 25, 30, 35]);
    assert_eq!(still, [9, 18, 27, 36]);
}

#[test]
fn range_and_failures_drop_what_they_should() {
    // F1 is 30 m from L from step 100 on; L → F1 down over [0.2, 0.25) s;
    // every link into F2 down from 0.5 s to the end.
    let sc = three(
        "range = 20.0\n\
         [[network.failures]]\nfrom = \"L\"\nto = \"F1\"\nt_start = 0.2\nt_end = 0.25\n\
         [[network.failures]]\nto = \"F2\"\nt_start = 0.5\n",
    );
    let spec = sc.network.as_ref().unwrap();
    let (l_f1, l_f2, f1_f2) = (
        spec.link(0, 1).unwrap(),
        spec.link(0, 2).unwrap(),
        spec.link(1, 2).unwrap(),
    );
    let mut net = Network::new(&sc).unwrap();
    for n in 0..1000 {
        let pos = |i: usize| {
            if i == 1 && n >= 100 {
                [30.0, 0.0, 0.0]
            } else {
                [0.0; 3]
            }
        };
        net.exchange(n, &team_at(3, n, |_, n| n as f64), 0, pos);
    }
    let c = |e: usize| net.links[e].counts;
    // L → F1: out of range from step 100; the failure window lies inside
    // it and drops first (steps 200..250).
    assert_eq!(c(l_f1).lost_link_down, 50);
    assert_eq!(c(l_f1).lost_range, 900 - 50);
    assert_eq!(c(l_f1).delivered, 100);
    // Into F2: down from step 500; F1 → F2 also out of range before.
    assert_eq!(c(l_f2).lost_link_down, 500);
    assert_eq!(c(l_f2).delivered, 500);
    assert_eq!(c(f1_f2).lost_range, 400);
    assert_eq!(c(f1_f2).lost_link_down, 500);
    // What F1 holds of L: the last message before it left the range.
    assert_eq!(net.received()[0].q[0], 99.0);
    let m = net.metrics(&["L".into(), "F1".into(), "F2".into()]);
    assert_eq!(m.sent, m.delivered + m.lost + m.in_flight);
    assert_eq!(m.lost, m.lost_range + m.lost_link_down);
}

#[test]
fn buffers_are_sized_by_the_latency_window_not_the_run() {
    // Latencies pressed against their maximum (a narrow window at the top)
    // and jitter: the buffers must never overflow, and their size does not
    // depend on the run's length.
    for lines in [
        "latency = { dist = \"uniform\", min = 0.0099, max = 0.01 }\njitter = 0.003",
        "latency = { dist = \"exponential\", shift = 0.0, mean = 0.05, max = 0.007 }\nbroadcast_period = 0.002",
        "latency = 0.0105\nbroadcast_period = 0.003\nphase = \"random\"\ndelay_model = \"uniform\"",
    ] {
        let sc = three(lines);
        let mut net = Network::new(&sc).unwrap();
        let cap = net.capacity();
        let mut most = 0;
        for n in 0..5000 {
            net.exchange(n, &team_at(3, n, |_, n| n as f64), 0, origin);
            most = most.max(net.links.iter().map(|l| l.bag_len).max().unwrap());
        }
        assert_eq!(net.overflow(), 0, "{lines}");
        assert_eq!(net.capacity(), cap);
        // The bound is reached (it is not loose by more than a slot).
        let bound = net.links[0].bag_cap;
        assert!(
            most + 1 >= bound,
            "{lines}: at most {most} in flight of {bound}"
        );
        let sc_long = {
            let mut sc = sc.clone();
            sc.sim.t_final *= 100.0;
            sc.sim.steps *= 100;
            sc
        };
        assert_eq!(Network::new(&sc_long).unwrap().capacity(), cap);
    }
}

#[test]
fn uniform_model_delays_own_state_by_the_latency() {
    // Constant latency of 3 control periods: what each agent holds of L and
    // of itself is exactly 3 steps old (the initial state before).
    let sc = three("delay_model = \"uniform\"\nlatency = 0.003");
    let mut net = Network::new(&sc).unwrap();
    for n in 0..50 {
        net.exchange(n, &team_at(3, n, |i, n| (10 * i + n) as f64), 0, origin);
        let old = n.saturating_sub(3);
        let exact = [ChannelSample::default(); 3];
        let view = net.view(TeamView::new(
            1,
            &exact,
            Some(&sc.graphs[0].1),
            Some(0),
            Default::default(),
        ));
        assert_eq!(view.consensus_own().q[0], (10 + old) as f64, "step {n}");
        let got: Vec<f64> = view.in_neighbours().map(|(s, _)| s.q[0]).collect();
        assert_eq!(got, [old as f64]);
    }
}

/// The one-line error of a scenario with these `[network]` lines.
fn refused(lines: &str) -> String {
    let text = format!(
        "[sim]\ndt = 0.001\nt_final = 1.0\ncontrol_period = 0.002\n\
         [[agents]]\nid = \"L\"\ncontroller = {{ kind = \"leader\" }}\n\
         [[agents]]\nid = \"F1\"\ncontroller = {{ kind = \"follower\" }}\n\
         [[agents]]\nid = \"F2\"\ncontroller = {{ kind = \"follower\" }}\n\
         [graph]\nedges = [{{ from = \"L\", to = \"F1\" }}, {{ from = \"L\", to = \"F2\" }}]\n\
         [network]\n{lines}\n"
    );
    Scenario::from_toml_str(&text, "bad")
        .err()
        .unwrap_or_else(|| panic!("accepted: {lines}"))
        .to_string()
}

#[test]
fn bad_network_parameters_are_refused_with_their_field() {
    let cases: &[(&str, &str)] = &[
        (
            "loss = 1.5",
            "field `network.loss`: must be a probability in [0, 1], got 1.5",
        ),
        ("loss = -0.1", "field `network.loss`: must be a probability"),
        (
            "loss = { model = \"gilbert_elliott\", p_gb = 0.1, p_bg = 2.0 }",
            "field `network.loss.p_bg`: must be a probability in [0, 1], got 2",
        ),
        (
            "loss = { model = \"burst\", p = 0.1 }",
            "field `network.loss.model`: unknown variant `burst`, expected `bernoulli` or `gilbert_elliott`",
        ),
        (
            "latency = -0.001",
            "field `network.latency`: must be >= 0 and finite, got -0.001",
        ),
        (
            "latency = { dist = \"normal\", mean = 0.01, sd = -0.002, max = 0.05 }",
            "field `network.latency.sd`: must be positive and finite, got -0.002",
        ),
        (
            "latency = { dist = \"normal\", mean = 0.01, sd = 0.002 }",
            "field `network.latency`: missing field `max`",
        ),
        (
            "latency = { dist = \"exponential\", mean = 0.01 }",
            "field `network.latency`: missing field `max`",
        ),
        (
            "latency = { dist = \"gamma\", mean = 0.01 }",
            "field `network.latency.dist`: unknown variant `gamma`, expected one of `constant`, `uniform`, `normal`, `exponential`",
        ),
        (
            "latency = { dist = \"uniform\", min = 0.004, max = 0.002 }",
            "field `network.latency.max`: must be >= min (0.004), got 0.002",
        ),
        (
            "latency = { dist = \"normal\", mean = 0.0, sd = 0.001, min = 0.05, max = 0.06 }",
            "field `network.latency`: the window [min, max] = [0.05, 0.06] keeps",
        ),
        (
            "broadcast_period = 0.003",
            "field `network.broadcast_period`: the broadcast period must be a whole multiple of the control period (0.002 s), got 0.003",
        ),
        (
            "broadcast_period = 0.001",
            "field `network.broadcast_period`: the broadcast period must be a whole multiple",
        ),
        (
            "broadcast_period = -0.002",
            "field `network.broadcast_period`: must be positive",
        ),
        (
            "phase = 0.004\nbroadcast_period = 0.004",
            "field `network.phase`: must be below the broadcast period",
        ),
        (
            "phase = \"late\"",
            "field `network.phase`: must be a time in seconds or \"random\"",
        ),
        ("jitter = -1.0", "field `network.jitter`: must be >= 0"),
        (
            "range = 0.0",
            "field `network.range`: must be positive and finite, got 0",
        ),
        (
            "trigger = { threshold = 0.0 }",
            "field `network.trigger.threshold`: must be positive and finite, got 0",
        ),
        (
            "trigger = { threshold = { x = 0.1, altitude = -0.2 } }",
            "field `network.trigger.threshold.altitude`: must be positive",
        ),
        (
            "trigger = { threshold = {} }",
            "field `network.trigger.threshold`: give at least one of x, y, altitude, psi",
        ),
        (
            "trigger = { threshold = { z = 0.1 } }",
            "field `network.trigger.threshold.z`: unknown field `z`, expected one of `x`, `y`, `altitude`, `psi`",
        ),
        (
            "trigger = { threshold = 0.1, min_interval = 0.01, max_interval = 0.004 }",
            "field `network.trigger.max_interval`: must be >= min_interval",
        ),
        (
            "delay_model = \"all\"",
            "field `network.delay_model`: unknown variant `all`, expected `neighbours` or `uniform`",
        ),
        ("speed = 3", "field `network.speed`: unknown field `speed`"),
        (
            "[[network.links]]\nfrom = \"L\"\nto = \"Q\"\nloss = 0.1",
            "field `network.links[0].to`: unknown agent `Q`",
        ),
        (
            "[[network.links]]\nfrom = \"F1\"\nto = \"F2\"\nloss = 0.1",
            "field `network.links[0]`: `F1 -> F2` is not an edge of any graph",
        ),
        (
            "[[network.links]]\nfrom = \"L\"\nto = \"F1\"\nloss = 2",
            "field `network.links[0].loss`: must be a probability in [0, 1], got 2",
        ),
        (
            "[[network.links]]\nfrom = \"L\"\nto = \"F1\"\n[[network.links]]\nfrom = \"L\"\nto = \"F1\"",
            "field `network.links[1]`: link `L -> F1` is given twice",
        ),
        (
            "[[network.agents]]\nid = \"F3\"\njitter = 0.001",
            "field `network.agents[0].id`: unknown agent `F3`",
        ),
        (
            "[[network.agents]]\nid = \"F1\"\nbroadcast_period = 0.005",
            "field `network.agents[0].broadcast_period`: the broadcast period must be a whole multiple",
        ),
        (
            "[[network.agents]]\nid = \"F1\"\ntrigger = 3",
            "field `network.agents[0].trigger`: must be a trigger table or false",
        ),
        (
            "[[network.failures]]\nfrom = \"F1\"\nto = \"L\"\nt_start = 1.0",
            "field `network.failures[0]`: `F1 -> L` is not an edge of any graph",
        ),
        (
            "[[network.failures]]\nfrom = \"L\"\nt_start = 1.0\nt_end = 0.5",
            "field `network.failures[0].t_end`: must be after t_start (1), got 0.5",
        ),
        (
            "[[network.failures]]\nt_start = 1.0",
            "field `network.failures[0]`: needs `from`, `to` or both",
        ),
        (
            "[[network.failures]]\nfrom = \"F2\"\nt_start = 1.0",
            "field `network.failures[0]`: names no link of any graph",
        ),
    ];
    for (lines, want) in cases {
        let e = refused(lines);
        assert!(e.contains(want), "{lines}:\n  got  {e}\n  want {want}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

#[test]
fn good_network_parameters_are_kept() {
    let sc = three(
        "delay_model = \"uniform\"\nbroadcast_period = 0.002\nphase = \"random\"\njitter = 0.0005\n\
         latency = { dist = \"normal\", mean = 0.003, sd = 0.001, max = 0.008 }\n\
         loss = { model = \"gilbert_elliott\", p_gb = 0.01, p_bg = 0.3 }\nrange = 50\nextrapolate = true\n\
         [[network.links]]\nfrom = \"F1\"\nto = \"F2\"\nlatency = 0.001\nloss = 0\nrange = 5.0\n\
         [[network.agents]]\nid = \"F1\"\nbroadcast_period = 0.005\nphase = 0.003\ntrigger = { threshold = { x = 0.1, psi = 0.02 }, min_interval = 0.0015 }\n\
         [[network.agents]]\nid = \"F2\"\ntrigger = false\n",
    );
    let s = sc.network.unwrap();
    assert_eq!(s.delay_model, DelayModel::Uniform);
    assert!(s.extrapolate);
    assert_eq!(s.agents[0].period, 2);
    assert_eq!(s.agents[0].phase, Phase::Random);
    assert_eq!(s.agents[1].period, 5);
    assert_eq!(s.agents[1].phase, Phase::Fixed(3));
    let tr = s.agents[1].trigger.unwrap();
    assert_eq!(tr.threshold, [0.1, f64::INFINITY, f64::INFINITY, 0.02]);
    assert_eq!((tr.min_interval, tr.max_interval), (2, None));
    assert!(s.agents[2].trigger.is_none());
    let f1f2 = &s.links[s.link(1, 2).unwrap()];
    assert_eq!(f1f2.latency, Latency::Constant { value: 0.001 });
    assert_eq!((f1f2.loss, f1f2.range), (Loss::None, Some(5.0)));
    let lf1 = &s.links[s.link(0, 1).unwrap()];
    assert_eq!(lf1.range, Some(50.0));
    assert_eq!(
        lf1.loss,
        Loss::GilbertElliott {
            p_gb: 0.01,
            p_bg: 0.3,
            loss_good: 0.0,
            loss_bad: 1.0
        }
    );
    assert_eq!(s.self_latency, lf1.latency);
}

/// Every key of the `[network]` tables is documented in docs/scenario.md:
/// the keys are read from the schema's own "expected one of" list.
#[test]
fn every_network_key_is_documented() {
    const DOC: &str = include_str!("../../../../docs/scenario.md");
    for (table, probe) in [
        ("network", "nope = 1"),
        ("network.links", "[[network.links]]\nnope = 1"),
        ("network.agents", "[[network.agents]]\nnope = 1"),
        ("network.failures", "[[network.failures]]\nnope = 1"),
        ("network.trigger", "trigger = { nope = 1 }"),
    ] {
        let e = refused(probe);
        let list = e
            .split("expected one of ")
            .nth(1)
            .unwrap_or_else(|| panic!("{table}: {e}"));
        let keys: Vec<&str> = list.split(", ").map(|k| k.trim_matches('`')).collect();
        assert!(keys.len() >= 3, "{table}: {keys:?}");
        for k in keys {
            assert!(
                DOC.contains(&format!("| `{k}` |")),
                "docs/scenario.md documents no key `{k}` of {table}"
            );
        }
    }
}

/// `(key, default)` rows of the first table after the line starting with
/// `marker` in docs/scenario.md (the column headed `Default`).
fn documented_defaults(marker: &str) -> Vec<(String, String)> {
    const DOC: &str = include_str!("../../../../docs/scenario.md");
    let cells = |l: &str| -> Vec<String> {
        l.trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().trim_matches('`').to_string())
            .collect()
    };
    let mut rows = DOC
        .lines()
        .skip_while(|l| !l.starts_with(marker))
        .skip(1)
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'));
    let header = cells(rows.next().expect("a table"));
    let col = header
        .iter()
        .position(|h| h == "Default")
        .expect("a Default column");
    rows.skip(1)
        .map(|l| {
            let c = cells(l);
            (c[0].clone(), c[col].clone())
        })
        .collect()
}

#[test]
fn documented_network_defaults_are_the_codes() {
    use config::{NetworkSection as N, TriggerSection as T};
    let num = |x: f64| format!("{x}");
    let want: Vec<(&str, String)> = vec![
        (
            "delay_model",
            format!(
                "\"{}\"",
                toml::Value::try_from(DelayModel::default())
                    .unwrap()
                    .as_str()
                    .unwrap()
            ),
        ),
        ("broadcast_period", "the control period".into()),
        ("phase", num(N::DEFAULT_PHASE)),
        ("jitter", num(N::DEFAULT_JITTER)),
        ("latency", num(N::DEFAULT_LATENCY)),
        ("loss", num(N::DEFAULT_LOSS)),
        ("range", "none".into()),
        ("max_age", "none (held forever)".into()),
        ("extrapolate", N::DEFAULT_EXTRAPOLATE.to_string()),
        ("trigger", "none (periodic)".into()),
        ("links", "none".into()),
        ("agents", "none".into()),
        ("failures", "none".into()),
    ];
    let doc = documented_defaults("## `[network]`");
    let got: Vec<(&str, String)> = doc.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    assert_eq!(got, want);
    let doc = documented_defaults("### Event-triggered broadcasting");
    assert_eq!(
        doc[1],
        ("min_interval".to_string(), num(T::DEFAULT_MIN_INTERVAL))
    );
    // And the defaults are what an empty table gives.
    let sc = three("");
    let s = sc.network.as_ref().unwrap();
    assert_eq!(s.delay_model, DelayModel::default());
    assert!(!s.extrapolate && s.max_age.is_none());
    for a in &s.agents {
        assert_eq!(
            *a,
            AgentNet {
                period: 1,
                phase: Phase::Fixed(0),
                jitter: 0.0,
                trigger: None
            }
        );
    }
    for l in &s.links {
        assert_eq!(
            (l.latency, l.loss, l.range),
            (Latency::Constant { value: 0.0 }, Loss::None, None)
        );
        assert!(l.failures.is_empty());
    }
}

/// The example at the top of the `[network]` section of docs/scenario.md
/// is a valid `[network]` for a leader and two followers, and it runs.
#[test]
fn the_documented_example_loads_and_runs() {
    const DOC: &str = include_str!("../../../../docs/scenario.md");
    let block: String = DOC
        .lines()
        .skip_while(|l| !l.starts_with("## `[network]`"))
        .skip_while(|l| !l.starts_with("```toml"))
        .skip(1)
        .take_while(|l| !l.starts_with("```"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(block.starts_with("[network]\n"), "{block}");
    let src = format!(
        "[sim]\ndt = 0.001\nt_final = 2.0\n\
         [[agents]]\nid = \"L\"\ninitial = {{ altitude = 1.0 }}\ncontroller = {{ kind = \"leader\" }}\n\
         [[agents]]\nid = \"F1\"\ninitial = {{ x = 1.0, altitude = 1.0 }}\ncontroller = {{ kind = \"follower\" }}\n\
         [[agents]]\nid = \"F2\"\ninitial = {{ x = -1.0, altitude = 1.0 }}\ncontroller = {{ kind = \"follower\" }}\n\
         [graph]\nedges = [{{ from = \"L\", to = \"F1\" }}, {{ from = \"L\", to = \"F2\" }}, {{ from = \"F1\", to = \"F2\" }}]\n\
         {block}"
    );
    let sc = Scenario::from_toml_str(&src, "doc").unwrap_or_else(|e| panic!("{e}\n{src}"));
    let s = sc.network.as_ref().unwrap();
    assert_eq!(s.agents[0].period, 2);
    assert!(s.agents[0].trigger.is_none() && s.agents[1].trigger.is_some());
    let mut sim = crate::Simulation::new(sc).unwrap();
    let out = sim.run();
    assert!(out.failure.is_none(), "{:?}", out.failure);
    let n = out.metrics.network.unwrap();
    assert!(n.lost_link_down > 0 && n.lost_channel > 0, "{n:?}");
}
