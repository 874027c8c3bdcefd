//! Issue 11, item 8: under the `uniform` delay model the nonlinear
//! simulation converges at 0.8× the predicted delay margin of the binding
//! channel and does not converge at 1.25×.
//!
//! The paper's consensus experiment (4.1: Table 9's starts, Table 7's gains,
//! the Figure 7 graph) at dt = 0.1 ms, so that the binding channel's margin
//! (altitude, τ* = 1.16 ms) is about a dozen control periods long. The
//! prediction is the library's (`graph::delay`, the one `check` prints): the
//! sampled loop's margin in whole control periods; the simulation's
//! latencies are whole control periods too (a message is usable at the
//! first control instant at or after its arrival). Nothing of the
//! prediction is typed in here: the test fails if the margin the library
//! computes stops describing what the simulation does.

use rotorsync::graph::delay::{Analysis, DelayMargin, SampledMargin, graph_delay_margins};
use rotorsync::{Channel, Outcome, Scenario, Simulation};

const CONSENSUS: &str = include_str!("../../../../scenarios/paper/consensus.toml");

/// The consensus experiment at dt = 0.1 ms for 1 s, with a `[network]` of
/// the uniform model and a constant latency (none: no `[network]`).
fn scenario(latency: Option<f64>) -> Scenario {
    let mut src = CONSENSUS
        .replace("dt = 0.001", "dt = 0.0001")
        .replace("t_final = 10.0", "t_final = 1.0");
    assert!(src.contains("dt = 0.0001") && src.contains("t_final = 1.0"));
    if let Some(tau) = latency {
        src.push_str(&format!(
            "\n[network]\ndelay_model = \"uniform\"\nlatency = {tau:e}\n"
        ));
    }
    Scenario::from_toml_str(&src, "consensus_fine").expect("valid")
}

fn run(sc: Scenario) -> Outcome {
    Simulation::new(sc).expect("builds").run()
}

/// Whether the run ended without divergence with the channel's spread
/// (max − min over the team of κ − ρ) below a thousandth of where it
/// started, and the channel's consensus reached.
fn converged(out: &Outcome, c: Channel) -> bool {
    let s = &out
        .metrics
        .consensus
        .as_ref()
        .expect("a leader: consensus metrics")[c];
    out.failure.is_none() && s.time.is_some() && s.final_spread < 1e-3 * s.initial_spread
}

#[test]
fn uniform_delay_converges_below_the_binding_margin_and_not_above() {
    let base = scenario(None);
    let m = graph_delay_margins(&base, 0, Analysis::Dense).expect("margins");
    let period = m.period;
    assert_eq!(period, 1e-4);
    let binding = m.binding();
    // The binding channel of the paper's gains is altitude (poles near −407
    // and −1296 rad/s); x and y tolerate seconds.
    assert_eq!(binding, Channel::Altitude);
    let ch = &m.channels[binding];
    let DelayMargin::Finite { tau, .. } = ch.uniform else {
        panic!("finite margin expected, got {:?}", ch.uniform)
    };
    let SampledMargin::Periods { periods, .. } = ch.sampled else {
        panic!("a margin in periods expected, got {:?}", ch.sampled)
    };
    // The margin is several steps long, and the sampled figure brackets the
    // continuous one within the hold's T/2 or so.
    assert!(periods >= 5, "{periods} periods");
    assert!(
        (periods as f64 * period - tau).abs() < 2.0 * period,
        "{periods} vs {tau}"
    );

    // Without a network it converges (the reference run).
    let ideal = run(base);
    assert!(converged(&ideal, binding), "{:?}", ideal.failure);

    // Whole control periods at and below 0.8 τ* (rounded down) and at and
    // above 1.25 τ* (rounded up): the simulation's latencies.
    let below = (0.8 * tau / period).floor() * period;
    let above = (1.25 * tau / period).ceil() * period;
    assert!(below < periods as f64 * period && above > (periods + 1) as f64 * period);

    let slow = run(scenario(Some(below)));
    assert!(
        converged(&slow, binding),
        "latency {below} s (0.8 τ* = {} s): {:?}, {:?}",
        0.8 * tau,
        slow.failure,
        slow.metrics.consensus.as_ref().map(|m| m[binding])
    );
    // The channels with longer margins converge too (x and y need longer
    // than this run: they are only required not to diverge).
    assert!(converged(&slow, Channel::Psi));

    let fast = run(scenario(Some(above)));
    assert!(
        !converged(&fast, binding),
        "latency {above} s (1.25 τ* = {} s) converged",
        1.25 * tau
    );
    // It goes unstable, not merely slow: the run diverges.
    let f = fast.failure.as_ref().expect("diverges above the margin");
    assert!(f.t < 1.0, "{f}");

    // The margin is sharp on the sampled figure: the last tolerated number
    // of periods converges, the first unstable one does not.
    let at = run(scenario(Some(periods as f64 * period)));
    assert!(
        converged(&at, binding),
        "{periods} periods: {:?}",
        at.failure
    );
    let past = run(scenario(Some((periods + 1) as f64 * period)));
    assert!(
        !converged(&past, binding),
        "{} periods converged",
        periods + 1
    );
}
