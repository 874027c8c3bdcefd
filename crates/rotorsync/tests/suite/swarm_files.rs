//! Swarms in a few lines: `[[groups]]` of agents from one template and
//! generated graphs give exactly the scenario written out by hand, and bad
//! generator parameters are refused with the field and the reason.

use crate::common;

use common::scenario;
use rotorsync::{Scenario, Simulation};

/// The leader, shared by both forms.
const LEADER: &str = include_str!("../fixtures/swarm_leader.toml");

/// Four followers from a group and a generated graph.
const GROUP: &str = include_str!("../fixtures/swarm_group.toml");

/// The same, written out by hand.
const HAND_WRITTEN: &str = include_str!("../fixtures/swarm_by_hand.toml");

/// The group form and the hand-written form, each after the leader.
fn generated() -> String {
    format!("{LEADER}{GROUP}")
}

fn by_hand() -> String {
    format!("{LEADER}{HAND_WRITTEN}")
}

#[test]
fn a_group_and_a_generated_graph_equal_the_file_written_by_hand() {
    let generated = scenario(&generated(), "s");
    let by_hand = scenario(&by_hand(), "s");
    assert_eq!(generated.agents.len(), 5);
    assert_eq!(generated, by_hand);
    let a = Simulation::new(generated).unwrap().run();
    let b = Simulation::new(by_hand).unwrap().run();
    assert!(a.failure.is_none());
    assert_eq!(
        serde_json::to_string(&a.metrics).unwrap(),
        serde_json::to_string(&b.metrics).unwrap()
    );
}

#[test]
fn nearest_and_random_graphs_load_and_keep_the_leader_root() {
    let src = generated().replace(
        r#"generate = { kind = "chain" }"#,
        r#"generate = { kind = "nearest", k = 2, by = "formation" }"#,
    );
    let sc = scenario(&src, "s");
    let g = &sc.graphs[0].1;
    // The written edge L → F3 coincides with a generated one and sets its
    // weight.
    let src2 = src.replace(
        r#"{ from = "L", to = "F3" }"#,
        r#"{ from = "L", to = "F3", weight = 2.5 }"#,
    );
    let g2 = scenario(&src2, "s").graphs[0].1.clone();
    assert_eq!(g2.weight(3, 0), 2.5);
    assert_eq!(g.weight(3, 0), 1.0);
    assert_eq!(g2.edges().count(), g.edges().count());
    // By formation offsets, F1 at (−1, 1): L and F3 at √2 (a tie, both
    // kept), F2 at 2, F4 at √10.
    let mut f1: Vec<usize> = g.neighbors_in(1).map(|(j, _)| j).collect();
    f1.sort_unstable();
    assert_eq!(f1, [0, 3]);
    let src = generated().replace(
        r#"generate = { kind = "chain" }"#,
        r#"generate = { kind = "random_in", k = 2, seed = 9 }"#,
    );
    let sc = scenario(&src, "s");
    let g = &sc.graphs[0].1;
    assert_eq!(g.neighbors_in(0).count(), 0, "the leader receives nothing");
    assert!(g.unreachable_from(0).is_empty());
}

fn refusal(src: &str) -> String {
    Scenario::from_toml_str(src, "s")
        .expect_err("must be refused")
        .to_string()
}

#[test]
fn bad_group_and_generator_parameters_are_refused_with_the_field() {
    for (from, to, says) in [
        (
            "count = 4",
            "count = 0",
            "field `groups[0].count`: must be in 1..=1000000, got 0",
        ),
        (
            r#"id = "F{i}""#,
            r#"id = "F""#,
            "field `groups[0].id`: `F` needs `{i}`",
        ),
        (
            r#"id = "F{i}""#,
            r#"id = "F {i}""#,
            "field `groups[0].id`: \"F 4\" has the character ' '; an id is 1 to 64 ASCII letters",
        ),
        (
            "spacing = 1.0",
            "spacing = 0.0",
            "field `groups[0].initial`: `spacing` must be a positive number, got 0",
        ),
        (
            "[-2.0, -2.0, 0.0]]",
            "]",
            "field `groups[0].formation`: 3 points given for 4 agents",
        ),
        (
            "psi = 0.25",
            "psi = nan",
            "field `groups[0].psi`: must be finite",
        ),
        (
            r#"generate = { kind = "chain" }"#,
            r#"generate = { kind = "nearest", k = 5 }"#,
            "field `graph.generate`: k = 5 must be at least 1 and less than the number of agents (5)",
        ),
        (
            r#"generate = { kind = "chain" }"#,
            r#"generate = { kind = "grid", columns = 0 }"#,
            "field `graph.generate`: a grid needs at least 1 column",
        ),
        (
            r#"generate = { kind = "chain" }"#,
            r#"generate = { kind = "spiral" }"#,
            "field `graph.generate.kind`: unknown variant `spiral`",
        ),
        (
            r#"edges = [{ from = "L", to = "F3" }]"#,
            r#"edges = [{ from = "L", to = "F3" }, { from = "L", to = "F3" }]"#,
            "is given more than once",
        ),
    ] {
        let src = generated().replacen(from, to, 1);
        assert_ne!(src, generated(), "{from}");
        let e = refusal(&src);
        assert!(e.contains(says), "{to}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // A member's id that a hand-written agent already has.
    let src = generated().replace("[[groups]]", "[[agents]]\nid = \"F2\"\n\n[[groups]]");
    assert!(refusal(&src).contains("agent id `F2` is used twice"));
}
