//! `[metrics] pairs` and `separation_radius` through the scenario file: the
//! defaults keep the paper's pairs, the modes give their pairs, an explicit
//! "all" is refused for a large team with one line naming the field, the OPI
//! pair weights are counted against the mode's pairs.

use rotorsync::{Scenario, Simulation};

const CONSENSUS: &str = include_str!("../../../../scenarios/paper/consensus.toml");

fn with_metrics(extra: &str) -> String {
    CONSENSUS.replace("t_final = 10.0", "t_final = 0.3") + "\n[metrics]\n" + extra + "\n"
}

fn metrics(src: &str) -> rotorsync::metrics::Metrics {
    let sc = Scenario::from_toml_str(src, "m").unwrap_or_else(|e| panic!("{e}"));
    Simulation::new(sc).unwrap().run().metrics
}

fn pair_names(m: &rotorsync::metrics::Metrics) -> Vec<String> {
    m.pairs.iter().map(|p| p.pair.join("-")).collect()
}

#[test]
fn modes_give_their_pairs_and_the_default_is_table_8() {
    let default = metrics(&with_metrics(""));
    assert_eq!(pair_names(&default), ["L-F1", "L-F2", "F1-F2"]);
    let all = metrics(&with_metrics("pairs = \"all\""));
    assert_eq!(all, default);
    // Figure 7 links every pair: "edges" is "all" here.
    assert_eq!(metrics(&with_metrics("pairs = \"edges\"")), default);
    let leader = metrics(&with_metrics("pairs = \"leader\""));
    assert_eq!(pair_names(&leader), ["L-F1", "L-F2"]);
    assert_eq!(leader.pairs[..], default.pairs[..2]);
    assert_eq!(leader.consensus, default.consensus);
    assert_ne!(leader.opi, default.opi);
    // A chain L → F1 → F2: "edges" has its two links.
    let chain = with_metrics("pairs = \"edges\"").replace(
        "{ from = \"F1\", to = \"F2\" }, { from = \"F2\", to = \"F1\" },",
        "",
    );
    let chain = chain.replace(
        "{ from = \"L\", to = \"F2\" },",
        "{ from = \"F1\", to = \"F2\" },",
    );
    assert_eq!(pair_names(&metrics(&chain)), ["L-F1", "F1-F2"]);
}

#[test]
fn opi_pair_weights_are_counted_against_the_mode() {
    let w2 = "opi = { pair = [0.5, 0.5] }";
    assert!(
        metrics(&with_metrics(&format!("pairs = \"leader\"\n{w2}")))
            .opi
            .is_some()
    );
    let e = Scenario::from_toml_str(&with_metrics(w2), "m")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("metrics.opi") && e.contains("2 pair weights given for 3 agent pairs"),
        "{e}"
    );
}

#[test]
fn separation_radius_default_off_and_bad() {
    let m = metrics(&with_metrics(""));
    let s = m.separation.as_ref().unwrap();
    // 2·l of Table 2's vehicle.
    assert_eq!(s.radius, Some(0.44));
    assert!(s.min_distance.unwrap() > 0.0 && s.pair.is_some());
    let off = metrics(&with_metrics("separation_radius = 0"));
    let so = off.separation.unwrap();
    assert_eq!((so.radius, so.close_approaches), (None, 0));
    assert_eq!(so.min_distance, s.min_distance);
    let e = Scenario::from_toml_str(&with_metrics("separation_radius = -1"), "m").unwrap_err();
    assert!(e.to_string().contains("metrics.separation_radius"), "{e}");
    let key = rotorsync::metrics::MetricKey::resolve("separation.min_distance", &m).unwrap();
    assert_eq!(key.get(&m).unwrap(), s.min_distance);
}

/// A leader and `n − 1` followers in a chain, 2 m apart.
fn chain_team(n: usize, metrics: &str) -> String {
    let mut s = String::from("[sim]\ndt = 0.001\nt_final = 0.002\n\n");
    s +=
        "[[agents]]\nid = \"L\"\ninitial = { x = 0.0 }\n[agents.controller]\nkind = \"leader\"\n\n";
    for i in 1..n {
        s += &format!(
            "[[agents]]\nid = \"F{i}\"\ninitial = {{ x = {} }}\n[agents.controller]\nkind = \"follower\"\n\n",
            2 * i
        );
    }
    s += "[graph]\nedges = [\n";
    for i in 1..n {
        let from = if i == 1 {
            "L".to_string()
        } else {
            format!("F{}", i - 1)
        };
        s += &format!("  {{ from = \"{from}\", to = \"F{i}\" }},\n");
    }
    s + "]\n\n[metrics]\n" + metrics + "\n"
}

#[test]
fn explicit_all_is_refused_for_a_large_team_and_the_default_is_leader() {
    let e = Scenario::from_toml_str(&chain_team(2001, "pairs = \"all\""), "big")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "field `metrics.pairs`: \"all\" is 2001000 pairs for 2001 team agents, more than the 2000 agents \"all\" allows (use \"edges\" or \"leader\")"
    );
    assert!(!e.contains('\n'));
    // 40 agents: "leader" by default (39 pairs), the grid finds the 2 m spacing.
    let m = metrics(&chain_team(40, ""));
    assert_eq!(m.pairs.len(), 39);
    assert!(m.pairs.iter().all(|p| p.pair[0] == "L"));
    let s = m.separation.unwrap();
    assert_eq!((s.min_distance, s.time), (Some(2.0), Some(0.0)));
    assert_eq!(s.pair.unwrap(), ["L".to_string(), "F1".to_string()]);
    assert_eq!(
        metrics(&chain_team(40, "pairs = \"edges\"")).pairs.len(),
        39
    );
    assert_eq!(metrics(&chain_team(40, "pairs = \"all\"")).pairs.len(), 780);
}
