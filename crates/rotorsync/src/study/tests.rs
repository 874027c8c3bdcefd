use super::*;

const BASE: &str = r#"
name = "base"
[sim]
dt = 0.001
t_final = 0.2
[[agents]]
id = "L"
initial = { x = 0.001, y = 0.001, altitude = 0.001 }
controller = { kind = "leader" }
[[agents]]
id = "F1"
initial = { x = 0.5, y = 0.5, altitude = 0.8 }
controller = { kind = "follower" }
[[agents]]
id = "F2"
initial = { x = -0.5, y = -0.5, altitude = 0.4 }
controller = { kind = "follower" }
[graph]
edges = [{ from = "L", to = "F1" }, { from = "L", to = "F2" }, { from = "F1", to = "F2" }]
"#;

fn load(src: &str) -> Result<Study, TuneError> {
    Study::from_toml_str(src, "s", |p| {
        if p == "base.toml" {
            Ok(BASE.to_string())
        } else {
            Err("no such file".into())
        }
    })
}

fn err(src: &str) -> String {
    load(src).unwrap_err().to_string()
}

const GRID: &str = r#"
scenario = "base.toml"
seed = 3
metrics = ["consensus.x.time", "opi", "formation.max_error"]
[design]
kind = "grid"
replicates = 2
[[parameters]]
path = "consensus.k_x"
values = [3.0, 4.0]
[[parameters]]
path = "consensus.K_x"
linspace = { from = 0.5, to = 1.5, count = 3 }
"#;

#[test]
fn a_grid_study_has_its_count_order_and_seeds() {
    let s = load(GRID).unwrap();
    assert_eq!(s.info().points, 6);
    assert_eq!(s.runs(), 12);
    assert_eq!(s.info().parameters[1].axis, Some(vec![0.5, 1.0, 1.5]));
    let (t, v, seed) = s.run_table(5); // point 2 (k_x = 3, K_x = 1.5), replicate 1
    assert_eq!(v, vec![3.0, 1.5]);
    assert_eq!(path::get_number(&t, "consensus.K_x"), Some(1.5));
    assert_eq!(
        t["sim"]["seed"].as_integer(),
        Some(seed as i64),
        "the run's seed is written to [sim] seed"
    );
    assert_eq!(seed, s.run_seed(2, 1));
    assert_ne!(s.run_seed(2, 1), s.run_seed(2, 0));
    assert_ne!(s.run_seed(2, 1), s.run_seed(3, 1));
    // Per-replicate seeds: the same at every point.
    let c = load(&GRID.replace(
        "replicates = 2",
        "replicates = 2\nseeds = \"per-replicate\"",
    ))
    .unwrap();
    assert_eq!(c.run_seed(2, 1), c.run_seed(3, 1));
    assert_ne!(c.run_seed(2, 1), c.run_seed(2, 0));
}

#[test]
fn run_point_is_pure_and_reads_the_metrics() {
    let s = load(GRID).unwrap();
    let a = s.run_point(3);
    assert_eq!(a, s.run_point(3));
    assert_eq!((a.run, a.point, a.replicate), (3, 1, 1));
    assert_eq!(a.status, Status::Ok);
    assert!(a.success);
    assert_eq!(a.metrics.len(), 3);
    assert!(a.metrics[1].is_some(), "opi");
    assert!((a.t_end - 0.2).abs() < 1e-9);
}

#[test]
fn bad_study_files_are_refused_with_the_field() {
    for (src, want) in [
        (
            GRID.replace("consensus.K_x", "consensus.nope"),
            "parameters[1]",
        ),
        (
            GRID.replace("values = [3.0, 4.0]", "values = []"),
            "`parameters[0].values`: empty design",
        ),
        (
            GRID.replace("count = 3", "count = 0"),
            "`parameters[1].linspace.count`: empty design",
        ),
        (
            GRID.replace("kind = \"grid\"", "kind = \"maze\""),
            "`design.kind`",
        ),
        (
            GRID.replace("replicates = 2", "replicates = 0"),
            "`design.replicates`",
        ),
        (GRID.replace("\"opi\"", "\"opi.x\""), "`metrics[1]`"),
        (GRID.replace("seed = 3", "seed = 3\nbogus = 1"), "bogus"),
        (
            r#"scenario = "base.toml"
metrics = ["opi"]
[design]
kind = "lhs"
points = 4
[[parameters]]
path = "consensus.k_x"
lower = 5.0
upper = 1.0
"#
            .to_string(),
            "`parameters[0].upper`: inverted bounds",
        ),
        (
            r#"scenario = "base.toml"
metrics = ["opi"]
[design]
kind = "sobol"
"#
            .to_string(),
            "`design.points`: missing",
        ),
        (
            r#"scenario = "base.toml"
metrics = ["opi"]
[design]
kind = "grid"
"#
            .to_string(),
            "`parameters`: empty design",
        ),
        (
            r#"scenario = "base.toml"
metrics = ["opi"]
[design]
kind = "random"
points = 3
[[parameters]]
path = "consensus.k_x"
distribution = "normal"
mean = 1.0
sd = -1.0
"#
            .to_string(),
            "`parameters[0].sd`",
        ),
        (GRID.replace("base.toml", "other.toml"), "cannot read"),
    ] {
        let e = err(&src);
        assert!(e.contains(want), "want `{want}` in: {e}");
        assert!(!e.contains('\n'), "{e}");
    }
}

#[test]
fn the_number_of_runs_is_budgeted_before_anything_is_sized() {
    let src = r#"scenario = "base.toml"
metrics = ["opi"]
[design]
kind = "lhs"
points = 1000000000000
[[parameters]]
path = "consensus.k_x"
lower = 1.0
upper = 5.0
"#;
    let e = err(src);
    assert!(e.contains("design") && e.contains("evaluations"), "{e}");
}

#[test]
fn shards_partition_the_runs() {
    let s: Shard = "2/4".parse().unwrap();
    assert_eq!((s.index, s.count), (2, 4));
    assert!(
        "5/4"
            .parse::<Shard>()
            .unwrap_err()
            .contains("does not exist")
    );
    assert!("4/4".parse::<Shard>().is_err());
    assert!("1/0".parse::<Shard>().is_err());
    assert!("x".parse::<Shard>().is_err());
    for runs in [0, 1, 7, 12, 13] {
        let mut seen = vec![0; runs];
        for i in 0..4 {
            let sh = Shard { index: i, count: 4 };
            for k in 0..sh.len(runs) {
                seen[sh.run(k)] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "{runs}: {seen:?}");
    }
}

struct Collect(Vec<Row>, Vec<SweepCheckpoint>);
impl SweepObserver for Collect {
    fn on_row(&mut self, row: &Row) -> Result<(), crate::tune::ObserverError> {
        self.0.push(row.clone());
        Ok(())
    }
    fn on_checkpoint(&mut self, c: &SweepCheckpoint) -> Result<(), crate::tune::ObserverError> {
        self.1.push(c.clone());
        Ok(())
    }
}

#[test]
fn the_executor_hands_rows_in_order_whatever_the_threads_and_resumes() {
    let s = load(GRID).unwrap();
    let run = |threads, batch, stop: Option<usize>, done| {
        let mut c = Collect(Vec::new(), Vec::new());
        let o = SweepExecutor::new()
            .threads(threads)
            .batch(batch)
            .stop_after(stop)
            .run(&s, Shard::default(), done, &mut c)
            .unwrap();
        (c, o)
    };
    let (one, o1) = run(1, 5, None, 0);
    assert!(o1.complete());
    assert_eq!(
        one.0.iter().map(|r| r.run).collect::<Vec<_>>(),
        (0..12).collect::<Vec<_>>()
    );
    assert_eq!(
        one.1.iter().map(|c| c.done).collect::<Vec<_>>(),
        vec![5, 10, 12]
    );
    let (two, _) = run(2, 3, None, 0);
    assert_eq!(one.0, two.0);
    // Interrupted after 6, resumed from 6: the same rows.
    let (first, o) = run(2, 3, Some(5), 0);
    assert_eq!((o.done, o.complete()), (6, false));
    let (rest, o) = run(2, 4, None, 6);
    assert!(o.complete());
    let joined: Vec<Row> = first.0.into_iter().chain(rest.0).collect();
    assert_eq!(joined, one.0);
    // A shard's rows are the unsharded rows of its runs.
    let mut c = Collect(Vec::new(), Vec::new());
    SweepExecutor::new()
        .threads(2)
        .run(&s, Shard { index: 1, count: 5 }, 0, &mut c)
        .unwrap();
    assert_eq!(
        c.0.iter().map(|r| r.run).collect::<Vec<_>>(),
        vec![1, 6, 11]
    );
    for r in &c.0 {
        assert_eq!(r, &one.0[r.run]);
    }
    // Chosen runs, in the order given.
    let mut c = Collect(Vec::new(), Vec::new());
    SweepExecutor::new()
        .threads(2)
        .batch(2)
        .run_indices(&s, &[9, 2, 4], 0, &mut c)
        .unwrap();
    assert_eq!(
        c.0,
        vec![one.0[9].clone(), one.0[2].clone(), one.0[4].clone()]
    );
    assert_eq!(c.1.last().map(|c| c.done), Some(3));
}

#[test]
fn summary_counts_runs_and_point_statistics() {
    let s = load(GRID).unwrap();
    let rows: Vec<Row> = (0..s.runs()).map(|i| s.run_point(i)).collect();
    let sum = Summary::of(s.info(), &rows);
    assert_eq!(sum.runs, 12);
    assert_eq!(sum.ok + sum.diverged + sum.invalid, 12);
    assert_eq!(sum.points.len(), 6);
    assert_eq!(sum.points[2].values, vec![3.0, 1.5]);
    assert_eq!(sum.points[2].runs, 2);
    let opi: Vec<Option<f64>> = rows.iter().map(|r| r.metrics[1]).collect();
    assert_eq!(sum.metrics[1].stats, MetricStats::of(opi));
}

/// A swarm whose size is the parameter: `nearest` neighbours by formation
/// and the leader's broadcast, four of whose links are weak, so that λ_min
/// is neither 1 nor the same at both sizes.
const PREDICTED: &str = r#"
metrics = ["predicted.lambda_min", "predicted.x.time", "predicted.altitude.decay_rate", "consensus.x.time", "predicted.psi.time"]
[design]
kind = "grid"
[[parameters]]
path = "groups.0.count"
values = [6, 13]
[scenario]
name = "predicted"
[scenario.sim]
dt = 0.001
t_final = 0.02
[[scenario.agents]]
id = "L"
initial = { altitude = 1.0 }
controller = { kind = "leader" }
[[scenario.groups]]
count = 6
id = "F{i}"
initial = { layout = "grid", spacing = 1.0, columns = 3, center = [0.3, 0.2, 1.1] }
formation = { layout = "grid", spacing = 1.0, columns = 3 }
controller = { kind = "follower" }
[scenario.graph]
generate = [{ kind = "nearest", k = 2, by = "formation" }, { kind = "star" }]
edges = [
  { from = "L", to = "F1", weight = 0.1 }, { from = "L", to = "F2", weight = 0.1 },
  { from = "L", to = "F3", weight = 0.2 }, { from = "L", to = "F4", weight = 0.05 },
]
"#;

#[test]
fn predicted_metrics_are_the_graph_analysis_of_each_runs_scenario() {
    use crate::control::ControllerSpec;
    use crate::graph::{Complex64, ModeModel, SlowestOptions};
    use crate::scenario::Role;
    let s = load(PREDICTED).unwrap();
    let mut lambdas = Vec::new();
    for i in 0..s.runs() {
        let row = s.run_point(i);
        assert_eq!(row.status, Status::Ok, "{row:?}");
        // The same scenario, analysed here by the graph functions directly.
        let sc = Scenario::from_table(s.run_table(i).0, "x").unwrap();
        assert_eq!(sc.agents.len(), [7, 14][i]);
        let (l, g) = (sc.leader.unwrap(), &sc.graphs[0].1);
        let mode = g
            .reduced_laplacian_slowest_mode(l, &SlowestOptions::default())
            .unwrap();
        assert_eq!(row.metrics[0], Some(mode.lambda));
        // The sparse iteration agrees with the dense spectrum.
        let dense = g
            .reduced_laplacian_eigenvalues(l)
            .unwrap()
            .iter()
            .map(|z| z.re)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (mode.lambda - dense).abs() <= 1e-9 * dense,
            "{} vs {dense}",
            mode.lambda
        );
        assert!(mode.lambda > 0.0 && mode.lambda < 0.9, "{}", mode.lambda);
        lambdas.push(mode.lambda);
        // x: the slow root of s² + k_x s + K_x λ (Table 7 gains, overdamped
        // here), 2 % settling 4/σ.
        let f = sc.agents.iter().find(|a| a.role == Role::Follower).unwrap();
        let ControllerSpec::Follower(cfg) = &f.controller else {
            panic!("a follower")
        };
        let (k, big_k) = (cfg.gains.k_x, cfg.gains.K_x);
        let sigma = (k - (k * k - 4.0 * big_k * mode.lambda).sqrt()) / 2.0;
        let x_time = row.metrics[1].unwrap();
        assert!((x_time - 4.0 / sigma).abs() < 1e-9 * x_time, "{x_time}");
        assert_eq!(
            row.metrics[1],
            Some(
                ModeModel::translational(k, big_k)
                    .predict_one(Complex64::new(mode.lambda, 0.0))
                    .settling_time_2pct
            )
        );
        let alt = ModeModel::altitude(cfg.gains.K_z1, cfg.gains.K_z2, f.vehicle.m)
            .predict_one(Complex64::new(mode.lambda, 0.0));
        assert_eq!(row.metrics[2], Some(alt.decay_rate));
        assert!(row.metrics[4].is_some_and(|t| t > 0.0 && t.is_finite()));
        // The run's own metric is still read off the run.
        assert!(row.metrics[3].is_none(), "no x consensus in 20 ms");
    }
    assert!(lambdas[0] != lambdas[1], "{lambdas:?}");
}

#[test]
fn unknown_or_unpredictable_predicted_paths_are_refused() {
    let base = PREDICTED;
    for bad in [
        "predicted.lambda_max",
        "predicted.x.settling",
        "predicted.z.time",
        "predicted",
        "predicted.x.time.0",
    ] {
        let e = err(&base.replace("\"predicted.x.time\"", &format!("\"{bad}\"")));
        assert!(e.contains("metrics[1]"), "{e}");
        assert!(
            e.contains(&format!("`{bad}` is not a predicted metric")),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }
    // A scenario without a follower has nothing to predict.
    let solo = base.replace(
        "controller = { kind = \"follower\" }",
        "role = \"solo\"\ncontroller = { kind = \"leader\" }",
    );
    let e = err(&solo);
    assert!(
        e.contains("metrics[0]") && e.contains("cannot be predicted"),
        "{e}"
    );
}
