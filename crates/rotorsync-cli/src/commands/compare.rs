//! The tuning section of `rotorsync reproduce`: the paper's Table 7 gains
//! against the gains found by rotorsync's GA and by CMA-ES on the tuning
//! case (OPI, Table 8 layout, evaluations), and tuning under rotor-speed
//! limits (beyond the paper).

use super::tune::{GenerationRow, TuneOptions, TuningRun, run_tuning, write_outputs};
use crate::error::{CliError, CliResult};
use crate::output::plot::{self, Series};
use crate::output::report::{Report, Tally, Verdict, verdict};
use rotorsync::Channel;
use rotorsync::metrics::Metrics;
use rotorsync::scenario::Role;
use rotorsync::tune::Evaluation;
use std::path::Path;

/// The tuning inputs, embedded so that `reproduce` works from any folder.
const INPUTS: [(&str, &str); 3] = [
    (
        "tuning.toml",
        include_str!("../../../../scenarios/paper/tuning.toml"),
    ),
    (
        "tune.toml",
        include_str!("../../../../scenarios/paper/tune.toml"),
    ),
    (
        "tune-limited.toml",
        include_str!("../../../../scenarios/paper/tune-limited.toml"),
    ),
];

fn iae12(m: &Metrics) -> Vec<String> {
    let t = m.iae_table();
    (0..4)
        .flat_map(|c| (0..3).map(move |p| (c, p)))
        .map(|(c, p)| t.get(p).map_or("—".into(), |r| format!("{:.6}", r[c])))
        .collect()
}

fn opi_of(e: &Evaluation) -> String {
    match (&e.failed, &e.metrics) {
        (Some(f), _) => format!("fails: {f}"),
        (None, Some(m)) => m.opi.map_or("—".into(), |o| format!("{o:.6}")),
        (None, None) => "—".into(),
    }
}

/// The largest share of infeasible control instants among `followers`.
fn infeasible(e: &Evaluation, followers: &[&str]) -> String {
    e.metrics.as_ref().map_or("—".into(), |m| {
        let worst = m
            .demands
            .iter()
            .filter(|(id, _)| followers.contains(&id.as_str()))
            .map(|(_, d)| d.infeasible_fraction)
            .fold(0.0, f64::max);
        format!("{:.2} %", 100.0 * worst)
    })
}

fn consensus_times(e: &Evaluation) -> String {
    e.metrics.as_ref().map_or("—".into(), |m| {
        Channel::ALL
            .iter()
            .map(|&c| {
                format!(
                    "{c} {}",
                    m.consensus_of(c)
                        .and_then(|v| v.time)
                        .map_or("never".into(), |t| format!("{t:.2} s"))
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    })
}

/// Cumulative evaluations and best-so-far objective per generation.
fn curve(h: &[GenerationRow]) -> (Vec<f64>, Vec<f64>) {
    let mut best = f64::INFINITY;
    h.iter()
        .map(|r| {
            best = best.min(r.best);
            (r.evaluations as f64, best)
        })
        .unzip()
}

/// Runs the tunings and appends the section; returns the verdicts of its
/// claims, counted.
pub fn tuning_section(report: &mut Report, out: &Path) -> CliResult<Tally> {
    let inputs = out.join("tuning-inputs");
    std::fs::create_dir_all(&inputs)?;
    for (name, text) in INPUTS {
        std::fs::write(inputs.join(name), text)?;
    }
    let runs: [(&str, &str, TuneOptions); 3] = [
        (
            "tune-ga",
            "tune.toml",
            TuneOptions {
                seed: Some(1),
                ..TuneOptions::default()
            },
        ),
        (
            "tune-cmaes",
            "tune.toml",
            TuneOptions {
                seed: Some(1),
                optimizer: Some("cmaes".into()),
                ..TuneOptions::default()
            },
        ),
        (
            "tune-limited",
            "tune-limited.toml",
            TuneOptions {
                seed: Some(1),
                ..TuneOptions::default()
            },
        ),
    ];
    let mut done: Vec<TuningRun> = Vec::new();
    for (k, (dir, file, opts)) in runs.iter().enumerate() {
        let run = run_tuning(&inputs.join(file), opts)
            .map_err(|e| CliError::Other(format!("tuning {file}: {e}")))?;
        write_outputs(&out.join(dir), &run)?;
        eprintln!(
            "[tune {}/{}] {dir:<13} {} evaluations, {:.1} s wall, {:.1} evaluations/s, best objective {:.6}",
            k + 1,
            runs.len(),
            run.evaluations,
            run.wall_time_s,
            run.evaluations_per_s,
            run.best_objective
        );
        done.push(run);
    }
    let (ga, cma, lim) = (&done[0], &done[1], &done[2]);

    report.heading(
        2,
        "Tuning the consensus gains (Section 4, Table 7; issue: GA vs CMA-ES)",
    );
    report.paragraph(
        "The eight gains of Table 7 tuned on the tuning case to minimise the OPI of Eq. (33), as the paper did with MATLAB's ga. \
         rotorsync's GA (population 50, 30 generations, seed 1) and CMA-ES with the same budget, on log-scaled bounds \
         (scenarios/paper/tune.toml). Lower OPI is better.",
    );
    let paper_opi = ga
        .base
        .metrics
        .as_ref()
        .and_then(|m| m.opi)
        .unwrap_or(f64::NAN);
    let mut rows = vec![vec![
        "paper, Table 7".to_string(),
        opi_of(&ga.base),
        "—".into(),
        "—".into(),
        "—".into(),
    ]];
    for (name, r) in [("rotorsync GA", ga), ("CMA-ES", cma)] {
        rows.push(vec![
            name.into(),
            opi_of(&r.best),
            r.evaluations.to_string(),
            format!("{:.1}", r.wall_time_s),
            format!("{:.1}", r.evaluations_per_s),
        ]);
    }
    report.table(
        vec![
            "gains".into(),
            "OPI (rotorsync)".into(),
            "evaluations".into(),
            "wall [s]".into(),
            "evaluations/s".into(),
        ],
        rows,
    );
    let beats = |r: &TuningRun| {
        r.best
            .metrics
            .as_ref()
            .and_then(|m| m.opi)
            .is_some_and(|o| o < paper_opi)
    };
    let mut tally = Tally::default();
    let claims = [
        (
            "the GA's gains beat the paper's Table 7 gains in rotorsync",
            ga,
        ),
        (
            "CMA-ES's gains beat the paper's Table 7 gains in rotorsync",
            cma,
        ),
    ];
    report.table(
        vec!["claim".into(), "measured".into(), "verdict".into()],
        claims
            .iter()
            .map(|(claim, run)| {
                let holds = beats(run);
                tally.add(&Verdict::of(holds));
                vec![
                    claim.to_string(),
                    format!("{} vs {paper_opi:.6}", opi_of(&run.best)),
                    verdict(holds),
                ]
            })
            .collect(),
    );
    // Gains side by side.
    let names: Vec<String> = ga
        .problem
        .parameters
        .iter()
        .map(|p| p.path.trim_start_matches("consensus.").to_string())
        .collect();
    let mut header = vec!["gains".to_string()];
    header.extend(names.iter().cloned());
    let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>();
    let mut rows = Vec::new();
    let mut paper = vec!["paper, Table 7".to_string()];
    paper.extend(ga.base.values.iter().map(|x| format!("{x:.4}")));
    rows.push(paper);
    for (name, r) in [("rotorsync GA", ga), ("CMA-ES", cma)] {
        let mut row = vec![name.to_string()];
        row.extend(fmt(&r.best.values));
        rows.push(row);
    }
    report.table(header, rows);
    // Table 8 layout for the three gain sets.
    let cells = [
        "x L−F1",
        "x L−F2",
        "x F1−F2",
        "y L−F1",
        "y L−F2",
        "y F1−F2",
        "h L−F1",
        "h L−F2",
        "h F1−F2",
        "ψ L−F1",
        "ψ L−F2",
        "ψ F1−F2",
    ];
    let sets: Vec<(&str, Vec<String>)> = [
        ("paper's gains", &ga.base),
        ("GA", &ga.best),
        ("CMA-ES", &cma.best),
    ]
    .iter()
    .map(|(n, e)| (*n, e.metrics.as_ref().map_or(vec!["—".into(); 12], iae12)))
    .collect();
    let mut rows = Vec::new();
    for (k, cell) in cells.iter().enumerate() {
        let mut row = vec![cell.to_string()];
        for (_, v) in &sets {
            row.push(v[k].clone());
        }
        rows.push(row);
    }
    report.heading(
        3,
        "Table 8 layout (IAE of each pairwise error) for the three gain sets",
    );
    report.table(
        vec![
            "IAE".into(),
            "paper's gains".into(),
            "GA".into(),
            "CMA-ES".into(),
        ],
        rows,
    );
    let (gx, gy) = curve(&ga.history);
    let (cx, cy) = curve(&cma.history);
    let px = [
        0.0,
        gx.last()
            .copied()
            .unwrap_or(1.0)
            .max(cx.last().copied().unwrap_or(1.0)),
    ];
    let py = [paper_opi, paper_opi];
    plot::line_plot(
        &out.join("tuning_convergence"),
        "Best OPI so far against evaluations (tuning case)",
        "evaluations",
        "OPI",
        &[
            Series::new("rotorsync GA", &gx, &gy).agent(0),
            Series::new("CMA-ES", &cx, &cy).agent(1),
            Series::new("paper's Table 7 gains", &px, &py)
                .agent(2)
                .dashed(),
        ],
        true,
    )?;
    report.image(
        "tuning_convergence.png",
        "Best OPI so far against the number of evaluations; dashed: the paper's gains in rotorsync",
    );
    report.paragraph("Outputs of each run (best.toml ready for rotorsync run, history.csv, summary.json, convergence.png): tune-ga/, tune-cmaes/.");

    report.heading(3, "Tuning under rotor-speed limits (beyond the paper)");
    report.paragraph(
        "Every rotor limited to [0, 351.4] rad/s (twice the hover speed, a thrust-to-weight ratio of 4), \
         scenarios/paper/tune-limited.toml: the GA minimises the OPI plus a penalty on the followers' share of \
         control instants whose command the rotors cannot give. The followers keep the paper's altitude law \
         (no gravity feed-forward), so a feasible K_z1 leaves a steady altitude offset m·g/K_z1.",
    );
    let followers: Vec<&str> = lim
        .problem
        .base_scenario()
        .agents
        .iter()
        .filter(|a| a.role == Role::Follower)
        .map(|a| a.id.as_str())
        .collect();
    report.table(
        vec![
            "gains, with rotor limits".into(),
            "OPI".into(),
            "followers' infeasible share".into(),
            "consensus times".into(),
        ],
        vec![
            vec![
                "paper, Table 7".into(),
                opi_of(&lim.base),
                infeasible(&lim.base, &followers),
                consensus_times(&lim.base),
            ],
            vec![
                "rotorsync GA (limited)".into(),
                opi_of(&lim.best),
                infeasible(&lim.best, &followers),
                consensus_times(&lim.best),
            ],
        ],
    );
    let mut header = vec!["gains".to_string()];
    header.extend(
        lim.problem
            .parameters
            .iter()
            .map(|p| p.path.trim_start_matches("consensus.").to_string()),
    );
    let mut row = vec!["rotorsync GA (limited)".to_string()];
    row.extend(fmt(&lim.best.values));
    report.table(header, vec![row]);
    report.paragraph("Outputs: tune-limited/.");
    Ok(tally)
}
