//! The tuning problem: files, mapping, path writing, objective, determinism.

use rotorsync::Channel;
use rotorsync::scenario::ControllerSpec;
use rotorsync::tune::optim::{GaConfig, OptimizerConfig, minimize};
use rotorsync::tune::{Parameter, Scale, TuneError, TuningProblem, path};
use rotorsync::{Scenario, Simulation};
use std::path::PathBuf;

fn paper_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper")
}

fn read(name: &str) -> String {
    std::fs::read_to_string(paper_dir().join(name)).unwrap()
}

fn load(src: &str) -> Result<TuningProblem, TuneError> {
    TuningProblem::from_toml_str(src, "test", |p| {
        std::fs::read_to_string(paper_dir().join(p)).map_err(|e| e.to_string())
    })
}

/// Table 7 in the parameter order of tune.toml.
const TABLE7: [f64; 8] = rotorsync::paper::CONSENSUS_GAINS_IN_ORDER;

/// A short three-agent team (2 s) for quick objective evaluations.
const SMALL: &str = r#"
seed = 5
[scenario]
name = "small"
[scenario.sim]
dt = 0.001
t_final = 2.0
[[scenario.agents]]
id = "L"
initial = { x = 0.001, y = 0.001, altitude = 0.001 }
controller = { kind = "leader", references = { altitude = "u(t)" } }
[[scenario.agents]]
id = "F1"
initial = { x = 0.5, y = 0.5, altitude = 0.001 }
controller = { kind = "follower" }
[[scenario.agents]]
id = "F2"
initial = { x = -0.5, y = -0.5, altitude = 0.001 }
controller = { kind = "follower" }
[scenario.graph]
edges = [
  { from = "L", to = "F1" }, { from = "L", to = "F2" },
  { from = "F1", to = "F2" }, { from = "F2", to = "F1" },
]

[[parameters]]
path = "consensus.K_x"
lower = 0.1
upper = 10.0
scale = "log"

[[parameters]]
path = "agents.F1.controller.gains.k_x"
lower = 0.5
upper = 20.0
scale = "log"

[[parameters]]
path = "consensus.K_z2"
lower = 50.0
upper = 800.0
"#;

#[test]
fn paper_gains_give_the_opi_of_the_tuning_case() {
    let problem = load(&read("tune.toml")).unwrap();
    assert_eq!(problem.dim(), 8);
    let sc = Scenario::from_toml_str(&read("tuning.toml"), "tuning").unwrap();
    let direct = Simulation::new(sc.clone()).unwrap().run();
    assert!(direct.failure.is_none());
    let opi = direct.metrics.opi.unwrap();
    assert!((opi - 0.494).abs() < 0.01, "{opi}");
    // The base scenario as it is: bit for bit.
    let base = problem.evaluate_base();
    assert!(base.failed.is_none());
    assert_eq!(base.objective.to_bits(), opi.to_bits());
    // Its own values are Table 7's (the [consensus] defaults).
    let own: Vec<f64> = problem
        .base_values()
        .into_iter()
        .map(Option::unwrap)
        .collect();
    assert_eq!(own, TABLE7);
    // The same gains through the unit cube (exp∘ln round trip: not bitwise).
    let x = problem.unit_point(&TABLE7);
    let e = problem.evaluate(&x);
    assert!(e.failed.is_none());
    for (v, t) in e.values.iter().zip(TABLE7) {
        assert!((v - t).abs() <= 1e-12 * t, "{v} vs {t}");
    }
    assert!(
        (e.objective - opi).abs() < 1e-9 * opi,
        "{} vs {opi}",
        e.objective
    );
    // best.toml: the applied table written as text and read back runs the same.
    let text = toml::to_string(&problem.apply(&x)).unwrap();
    let sc2 = Scenario::from_toml_str(&text, "best").unwrap();
    let again = Simulation::new(sc2).unwrap().run();
    assert_eq!(again.metrics.opi.unwrap().to_bits(), e.objective.to_bits());
}

#[test]
fn limited_file_switches_limits_on_and_penalises_the_paper_gains() {
    let problem = load(&read("tune-limited.toml")).unwrap();
    let sc = problem.base_scenario();
    assert!(
        sc.agents
            .iter()
            .all(|a| a.vehicle.omega_max == Some(351.4) && a.vehicle.omega_min == Some(0.0))
    );
    let base = problem.evaluate_base();
    // Table 7's gains ask for impossible thrust: they fail under the limits
    // or at least pay for being infeasible.
    assert!(base.objective > 10.0, "{base:?}");
    assert!(problem.penalties.infeasible_fraction > 0.0);
}

#[test]
fn linear_and_log_maps_round_trip() {
    let lin = Parameter {
        path: "a".into(),
        lower: -2.0,
        upper: 6.0,
        scale: Scale::Linear,
        initial: None,
    };
    let log = Parameter {
        path: "b".into(),
        lower: 1e2,
        upper: 1e5,
        scale: Scale::Log,
        initial: None,
    };
    assert_eq!(lin.value(0.0), -2.0);
    assert_eq!(lin.value(1.0), 6.0);
    assert_eq!(lin.value(0.25), 0.0);
    assert_eq!(log.value(0.0), 1e2);
    assert_eq!(log.value(1.0), 1e5);
    assert!((log.value(1.0 / 3.0) - 1e3).abs() < 1e-9);
    assert!((log.value(0.5) - (1e2f64 * 1e5).sqrt()).abs() < 1e-8);
    // Out-of-cube coordinates are clamped.
    assert_eq!(log.value(-0.5), 1e2);
    assert_eq!(lin.value(7.0), 6.0);
    let mut prev = f64::NEG_INFINITY;
    for k in 0..=100 {
        let u = k as f64 / 100.0;
        for p in [&lin, &log] {
            let v = p.value(u);
            assert!(v >= p.lower && v <= p.upper);
            assert!((p.unit(v) - u).abs() < 1e-12, "{} {u}", p.path);
        }
        let v = log.value(u);
        assert!(v > prev);
        prev = v;
        let w = lin.lower + u * 8.0;
        assert!((lin.value(lin.unit(w)) - w).abs() < 1e-12);
    }
    assert_eq!(log.unit(1.0), 0.0);
    assert_eq!(log.unit(1e9), 1.0);
}

#[test]
fn paths_write_into_tables_and_agents_by_id() {
    let problem = load(SMALL).unwrap();
    // K_x = 2, F1's k_x = 7, K_z2 = 100.
    let values = [2.0, 7.0, 100.0];
    let table = problem.apply_values(&values);
    assert_eq!(path::get_number(&table, "consensus.K_x"), Some(2.0));
    assert_eq!(
        path::get_number(&table, "agents.F1.controller.gains.k_x"),
        Some(7.0)
    );
    assert_eq!(
        path::get_number(&table, "agents.F2.controller.gains.k_x"),
        None
    );
    let sc = Scenario::from_table(table, "t").unwrap();
    let gains = |id: &str| match &sc.agents.iter().find(|a| a.id == id).unwrap().controller {
        ControllerSpec::Follower(f) => f.gains,
        _ => panic!("not a follower"),
    };
    // The shared gain reaches both followers; F1's own k_x only F1.
    assert_eq!(gains("F1").K_x, 2.0);
    assert_eq!(gains("F2").K_x, 2.0);
    assert_eq!(gains("F1").k_x, 7.0);
    assert_eq!(gains("F2").k_x, 4.0259);
    assert_eq!(gains("F2").K_z2, 100.0);

    // Leader parameters, and arrays by index.
    let mut t = problem.base_table().clone();
    path::set_number(&mut t, "agents.L.controller.altitude.omega0", 12.5).unwrap();
    path::set_number(&mut t, "agents.1.initial.x", 0.25).unwrap();
    path::set_number(&mut t, "sim.t_final", 1.0).unwrap();
    let sc = Scenario::from_table(t.clone(), "t").unwrap();
    let ControllerSpec::Leader(l) = &sc.agents[0].controller else {
        panic!("not the leader")
    };
    assert_eq!(l.altitude.omega0, 12.5);
    assert_eq!(sc.agents[1].initial[0], 0.25);
    assert_eq!(sc.sim.t_final, 1.0);
    assert_eq!(
        problem.base_value("agents.F2.controller.gains.K_z1"),
        Some(14169.9808)
    );
    assert_eq!(problem.base_value("consensus.K_psi2"), Some(0.5709));

    // Refused writes.
    for (p, why) in [
        ("agents.F9.initial.x", "no entry `F9`"),
        ("sim.dt.x", "not a table"),
        ("name", "holds a string, not a number"),
        ("agents.F1", "not a number"),
        ("graph.edges.9.weight", "no entry `9`"),
        ("a..b", "empty segment"),
    ] {
        let mut t = problem.base_table().clone();
        let e = path::set_number(&mut t, p, 1.0).unwrap_err();
        assert!(e.contains(why), "{p}: {e}");
    }
}

#[test]
fn metric_paths_read_the_summary() {
    let problem = load(SMALL).unwrap();
    let e = problem.evaluate(&[0.5, 0.5, 0.5]);
    let m = e.metrics.unwrap();
    let json = serde_json::to_value(&m).unwrap();
    assert_eq!(path::json_number(&json, "opi").unwrap(), m.opi);
    assert_eq!(
        path::json_number(&json, "pairs.0.x.iae").unwrap(),
        Some(m.pairs[0].x.iae)
    );
    assert_eq!(
        path::json_number(&json, "pairs.F1-F2.altitude.ise").unwrap(),
        Some(m.pairs[2].altitude.ise)
    );
    assert_eq!(
        path::json_number(&json, "demands.F1.max_rotor_speed").unwrap(),
        Some(m.demands["F1"].max_rotor_speed)
    );
    assert_eq!(
        path::json_number(&json, "demands.L.max_torque.2").unwrap(),
        Some(m.demands["L"].max_torque[2])
    );
    assert_eq!(
        path::json_number(&json, "formation.max_error").unwrap(),
        m.formation.map(|f| f.max_error)
    );
    assert_eq!(
        path::json_number(&json, "consensus.x.time").unwrap(),
        m.consensus.unwrap()[Channel::X].time
    );
    for bad in [
        "pairs.7.x.iae",
        "consensus.z.time",
        "demands.F1",
        "pairs.0.x.iae.1",
    ] {
        assert!(path::json_number(&json, bad).is_err(), "{bad}");
    }
}

#[test]
fn weighted_metric_objective_and_penalties() {
    let src = SMALL.to_string()
        + r#"
[objective]
kind = "metrics"
terms = [
  { metric = "pairs.0.x.iae", weight = 2.0 },
  { metric = "formation.max_error", weight = 0.5 },
  { metric = "consensus.x.time", weight = 1.0, missing = 7.0 },
]
[penalties]
infeasible_fraction = 3.0
infeasible_agents = ["F1", "F2"]
"#;
    let problem = load(&src).unwrap();
    let e = problem.evaluate(&[0.3, 0.6, 0.2]);
    assert!(e.failed.is_none(), "{:?}", e.failed);
    let m = e.metrics.unwrap();
    let expected = 2.0 * m.pairs[0].x.iae
        + 0.5 * m.formation.unwrap().max_error
        + m.consensus.unwrap()[Channel::X].time.unwrap_or(7.0)
        + 3.0 * (m.demands["F1"].infeasible_fraction + m.demands["F2"].infeasible_fraction);
    assert!(
        (e.objective - expected).abs() <= 1e-12 * expected,
        "{} {expected}",
        e.objective
    );

    // A null metric without `missing` fails the candidate with the penalty.
    let src = SMALL.to_string()
        + r#"
[objective]
kind = "metrics"
terms = [{ metric = "consensus.x.time" }]
"#;
    let problem = load(&src).unwrap();
    // In 2 s the x spread cannot shrink to 5 %: consensus.x.time is null.
    let e = problem.evaluate(&[0.0, 0.0, 0.5]);
    assert_eq!(
        e.failed.as_deref(),
        Some("metric `consensus.x.time` is null")
    );
    assert_eq!(e.objective, 1000.0 + 100.0 * 2.0);
}

#[test]
fn divergence_and_invalid_candidates_are_penalties() {
    // K_z2 up to 1e6 N·s/m: far beyond what a 1 ms explicit loop can take.
    let src = SMALL.replace("upper = 800.0", "upper = 1e6\nscale = \"log\"")
        + r#"
[[parameters]]
path = "metrics.consensus_fraction"
lower = -1.0
upper = 3.0
"#;
    let problem = load(&src).unwrap();
    let e = problem.evaluate(&[0.5, 0.5, 1.0, 0.5]);
    let why = e.failed.clone().unwrap();
    assert!(why.contains("diverged"), "{why}");
    assert!(e.t_end < 2.0);
    let expected = 1000.0 + 100.0 * (2.0 - e.t_end);
    assert!(
        (e.objective - expected).abs() < 1e-9,
        "{} {expected}",
        e.objective
    );
    // consensus_fraction = -1: the scenario is invalid, the worst penalty.
    let e = problem.evaluate(&[0.5, 0.5, 0.1, 0.0]);
    assert!(
        e.failed
            .unwrap()
            .starts_with("invalid scenario: field `metrics.consensus_fraction`")
    );
    assert_eq!(e.objective, 1000.0 + 100.0 * 2.0);
    assert!(e.metrics.is_none());
}

fn error_of(src: &str) -> String {
    let e = load(src).unwrap_err();
    let s = e.to_string();
    assert!(!s.contains('\n'), "not one line: {s}");
    s
}

#[test]
fn bad_tuning_files_are_refused_with_field_and_reason() {
    let cases: Vec<(String, &str)> = vec![
        (
            SMALL.replace("seed = 5", "seed = 5\nsed = 3"),
            "unknown field `sed`",
        ),
        (
            SMALL.replacen("lower = 0.1", "lower = 0.1\nlowr = 1.0", 1),
            "parameters[0]",
        ),
        (
            SMALL.replacen("upper = 10.0", "upper = 0.1", 1),
            "field `parameters[0].upper`: must be finite and greater than lower",
        ),
        (
            SMALL.replacen("lower = 0.1", "lower = 0.0", 1),
            "field `parameters[0].lower`: scale = \"log\" needs lower > 0",
        ),
        (
            SMALL.replacen("consensus.K_x", "consensus.K_q", 1),
            "field `parameters[0].path`: `consensus.K_q` = 1.0000000000000004 is not accepted by the scenario: field `consensus.K_q`: unknown field `K_q`",
        ),
        (
            SMALL.replacen("agents.F1.", "agents.F7.", 1),
            "field `parameters[1].path`: `agents` has no entry `F7` (ids L, F1, F2)",
        ),
        (
            SMALL.replacen("consensus.K_z2", "consensus.K_x", 1),
            "field `parameters[2].path`: `consensus.K_x` is already tuned by parameters[0]",
        ),
        (
            SMALL.replacen("upper = 10.0", "upper = 10.0\ninitial = 20.0", 1),
            "field `parameters[0].initial`",
        ),
        (
            SMALL.to_string() + "[optimizer]\nkind = \"pso\"\n",
            "field `optimizer.kind`: unknown optimizer `pso`",
        ),
        (
            SMALL.to_string() + "[optimizer]\npopulation = 1\n",
            "field `optimizer`",
        ),
        (
            SMALL.to_string() + "[optimizer]\nkind = \"cmaes\"\nelite_count = 2\n",
            "optimizer",
        ),
        (
            SMALL.to_string()
                + "[objective]\nkind = \"metrics\"\nterms = [{ metric = \"consensus.z.time\" }]\n",
            "field `objective.terms[0].metric`: no `z` in `consensus`",
        ),
        (
            SMALL.to_string() + "[objective]\nweights = { channel = [1.0, 1.0, 1.0, -1.0] }\n",
            "field `objective.weights`",
        ),
        (
            SMALL.to_string() + "[penalties]\ninfeasible_agents = [\"F3\"]\n",
            "field `penalties.infeasible_agents[0]`: no agent with id `F3`",
        ),
        (
            SMALL.replace("t_final = 2.0", "t_final = -2.0"),
            "field `scenario.sim.t_final`",
        ),
        (
            SMALL.to_string() + "[overrides.vehicle]\nm = -1.0\n",
            "field `overrides`: the base scenario with these overrides is invalid",
        ),
        (
            "[[parameters]]\npath = \"consensus.K_x\"\nlower = 1\nupper = 2\n".into(),
            "field `scenario`: missing",
        ),
        (
            "seed = 1\nparameters = []\nscenario = \"tuning.toml\"\n".into(),
            "field `parameters`: nothing to tune",
        ),
        ("x = [1,".into(), "line 1"),
    ];
    for (src, expected) in cases {
        let e = error_of(&src);
        assert!(e.contains(expected), "expected `{expected}` in: {e}");
    }
    // Errors of a base scenario file name it.
    let e = load("scenario = \"nope.toml\"\n[[parameters]]\npath = \"consensus.K_x\"\nlower = 1\nupper = 2\n")
        .unwrap_err();
    assert!(
        matches!(&e, TuneError::Load { path, .. } if path == "nope.toml"),
        "{e}"
    );
}

#[test]
fn tiny_ga_run_is_deterministic_and_improves() {
    let problem = load(SMALL).unwrap();
    let cfg = OptimizerConfig::Ga(GaConfig {
        population: 8,
        generations: 3,
        ..GaConfig::default()
    });
    let run = || {
        let mut opt = problem.build_optimizer(&cfg, problem.seed).unwrap();
        let mut seen = Vec::new();
        let best = minimize(opt.as_mut(), |c| {
            let f: Vec<f64> = c.iter().map(|x| problem.evaluate(x).objective).collect();
            seen.extend(f.iter().map(|v| v.to_bits()));
            f
        })
        .unwrap()
        .unwrap();
        (
            best.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            best.1.to_bits(),
            seen,
            opt.evaluations(),
        )
    };
    let a = run();
    let b = run();
    assert_eq!(a, b);
    assert_eq!(a.3, 8 + 2 * 7);
    let first_gen_best = a.2[..8]
        .iter()
        .map(|b| f64::from_bits(*b))
        .fold(f64::INFINITY, f64::min);
    assert!(f64::from_bits(a.1) <= first_gen_best);
    // A different seed explores differently.
    let mut other = problem.build_optimizer(&cfg, 6).unwrap();
    let mut mine = problem.build_optimizer(&cfg, 5).unwrap();
    assert_ne!(other.ask(), mine.ask());
}

#[test]
fn initial_values_seed_the_first_generation() {
    let src = SMALL.replacen("upper = 10.0", "upper = 10.0\ninitial = 2.0", 1);
    let problem = load(&src).unwrap();
    let x0 = problem.initial_point().unwrap();
    // K_x from `initial`, F1's k_x from the base (Table 7, 4.0259), K_z2 from Table 7.
    let v = problem.values(&x0);
    assert!((v[0] - 2.0).abs() < 1e-12);
    assert!((v[1] - 4.0259).abs() < 1e-12);
    assert!((v[2] - 427.2904).abs() < 1e-9);
    let mut opt = problem
        .build_optimizer(&OptimizerConfig::default(), 1)
        .unwrap();
    assert_eq!(opt.ask()[0], x0);
    assert!(load(SMALL).unwrap().initial_point().is_none());
}

/// The checkpoints of format 1 that the release before the library executor
/// wrote (`crates/rotorsync-cli/tests/fixtures/checkpoint-v1`, see its
/// README) resume through the library to that release's uninterrupted result,
/// bit for bit; their settings identity is the one the library computes.
#[test]
fn checkpoints_of_the_previous_release_resume_to_its_results() {
    use rotorsync::tune::optim::hex_bits;
    use rotorsync::tune::{Checkpoint, Executor, RunState, Stop, settings_id};
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../rotorsync-cli/tests/fixtures/checkpoint-v1");
    let text = std::fs::read_to_string(dir.join("small.toml")).unwrap();
    let problem = TuningProblem::from_toml_str(&text, "small", |_| Err("inline".into())).unwrap();
    for kind in ["ga", "cmaes", "de"] {
        let ck = std::fs::read_to_string(dir.join(format!("{kind}.checkpoint.json"))).unwrap();
        let expected: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("{kind}.expected.json"))).unwrap(),
        )
        .unwrap();
        let ck = Checkpoint::from_json(&ck).unwrap();
        assert_eq!(ck.generation, 2, "{kind}");
        assert_eq!(
            settings_id(&ck.optimizer_config, ck.seed),
            ck.settings,
            "{kind}"
        );
        let mut run = RunState::resume(ck, problem.fingerprint(), Some(1), None).unwrap();
        assert_eq!(run.config().kind(), kind);
        let out = Executor::new()
            .threads(2)
            .run(&mut run, |x| problem.objective(x), &mut ())
            .unwrap();
        assert!(matches!(out.stop, Stop::Finished(_)), "{kind}");
        let (x, f) = run.best().unwrap();
        assert_eq!(hex_bits(f), expected["objective_hex"], "{kind}");
        let unit: Vec<String> = x.iter().map(|v| hex_bits(*v)).collect();
        assert_eq!(serde_json::json!(unit), expected["unit_hex"], "{kind}");
        let mut history = vec!["generation,best,mean,worst,evaluations".to_string()];
        history.extend(run.history().iter().map(|r| {
            format!(
                "{},{},{},{},{}",
                r.generation, r.best, r.mean, r.worst, r.evaluations
            )
        }));
        assert_eq!(serde_json::json!(history), expected["history"], "{kind}");
        assert_eq!(
            run.evaluations() as u64,
            expected["evaluations"].as_u64().unwrap()
        );
    }
}
