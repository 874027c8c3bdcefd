//! `rotorsync reproduce`: reruns every experiment of the paper's Section 4
//! (the scenario files are embedded in the binary, so it works from any
//! folder), writes traces, summaries and plots, and a report (Markdown and
//! HTML) that sets each claim of the paper beside what rotorsync measured.

use super::claims::Agents::{Follower, Followers, Leader, Team};
use super::claims::Expect::{AtMost, Below, Printed, Reached};
use super::claims::Quantity::{
    self, ConsensusTime, FinalFormationError, FormationPeakAboveRampLag, FormationPeakAfter,
    FormationSettled, FormationSettledBehindRamp, LargestDeviation, Opi, RampLagError, Recovery,
    SlotBearing, SlowestModeRatio,
};
use super::claims::{COMPLETES, ClaimDecl, Done, claim, index_at};
use super::links;
use crate::error::{CliError, CliResult};
use crate::output;
use crate::output::plot::{self, Panel, Series, Trajectory};
use crate::output::report::{Block, Report, Tally};
use rotorsync::Channel;
use rotorsync::Scenario;
use rotorsync::paper;
use std::path::Path;
use std::time::Instant;

/// One experiment of Section 4.
struct Experiment {
    name: &'static str,
    title: &'static str,
    /// Short title for figures.
    short: &'static str,
    source: &'static str,
    /// Times [s] at which the 3-D view draws the formation.
    instants: &'static [f64],
    /// The claims checked on the run, in report order.
    claims: &'static [ClaimDecl],
    /// Whether the report adds the Table 8 comparison.
    table8: bool,
}

/// Formation tolerance of the claims [m] (rotorsync's reading of "formed").
const FORMATION_TOL: f64 = 0.05;

/// How long before a switch of Table 13 the formation is checked [s].
const BEFORE_SWITCH: f64 = 0.1;

/// Relative tolerance within which a measured value matches a printed one.
const PRINTED_REL: f64 = 0.05;

/// Why the tuning case's printed OPI cannot be matched.
const OPI_WHY: &str = "Table 8's altitude IAE (0.839) contradicts the linear analysis of the same gains, which gives \
    a few hundredths (PAPER-NOTES; docs/paper-deviations.md, 25), so the printed OPI, the mean of Table 8's twelve IAE \
    values, cannot be matched; x and y also come out below the printed values (rows below)";

/// Why the tuning case's x and y IAE differ from Table 8.
const XY_IAE_WHY: &str = "the tuning case's altitude step and t_f are not printed (1 m and 10 s assumed, \
    docs/paper-deviations.md, 17), nor the thrust of the outer loop's tilt mapping (m·g, 9), which alone moves the x IAE \
    by about a third (PAPER-NOTES); PAPER-NOTES expects agreement within a factor of about two only";

/// Why the tuning case's altitude IAE differs from Table 8.
const ALTITUDE_IAE_WHY: &str = "Table 8's altitude values contradict the linear analysis of the same gains, which gives \
    a few hundredths (PAPER-NOTES; docs/paper-deviations.md, 25): not expected to match";

/// Why the tuning case's ψ IAE differs from Table 8.
const PSI_IAE_WHY: &str = "every agent starts at ψ = 0 with a zero reference, so the ψ errors come only from the \
    coupling with the other channels' transients: two to three orders of magnitude below x and y in the paper and in \
    rotorsync, but set by details the paper does not give (PAPER-NOTES expected a factor of about two)";

/// The claim that Table 8's row of channel `c` is reproduced.
const fn table8_row(text: &'static str, c: Channel, why: &'static str) -> ClaimDecl {
    let values = &paper::TUNING_CASE_IAE.0[c.index()];
    let expect = Printed {
        values,
        rel: PRINTED_REL,
        why,
    };
    claim(text, Quantity::Iae(c), Team, expect)
}

/// The claim that a shape of Table 13 is reached just before time `t`.
const fn shape_reached(text: &'static str, t: f64) -> ClaimDecl {
    let at = Quantity::FormationErrorAt(t - BEFORE_SWITCH);
    claim(text, at, Followers, AtMost(FORMATION_TOL))
}

// The claims of each experiment: the words, the quantity measured, on which
// agents, and what the paper says. One claim per two lines, as a table.

/// The fixed formation tracking a ramp (4.3, and again in 4.6).
#[rustfmt::skip]
const RAMP_FORMED: ClaimDecl = claim("the followers form the shape and track the leader",
    FormationSettledBehindRamp { slope: paper::RAMP_SLOPE, margin: 0.01 }, Followers, Reached);
#[rustfmt::skip]
const RAMP_LAG: ClaimDecl = claim("(linear analysis) steady lag behind a ramp of slope v is k·v/K",
    RampLagError { channel: Channel::X, slope: paper::RAMP_SLOPE }, Followers, AtMost(0.1));

#[rustfmt::skip]
const TUNING_CLAIMS: &[ClaimDecl] = &[
    COMPLETES,
    claim("the Table 7 gains give OPI = {paper} (Table 8)", Opi, Team,
        Printed { values: &[paper::TUNING_CASE_OPI], rel: PRINTED_REL, why: OPI_WHY }),
    table8_row("Table 8: x IAE (L−F1 / L−F2 / F1−F2) = {paper}", Channel::X, XY_IAE_WHY),
    table8_row("Table 8: y IAE (L−F1 / L−F2 / F1−F2) = {paper}", Channel::Y, XY_IAE_WHY),
    table8_row("Table 8: z (altitude) IAE (L−F1 / L−F2 / F1−F2) = {paper}", Channel::Altitude,
        ALTITUDE_IAE_WHY),
    table8_row("Table 8: ψ IAE (L−F1 / L−F2 / F1−F2) = {paper}", Channel::Psi, PSI_IAE_WHY),
];

#[rustfmt::skip]
pub(super) const CONSENSUS_CLAIMS: &[ClaimDecl] = &[
    COMPLETES,
    claim("x consensus in less than {paper} s",
        ConsensusTime(Channel::X), Team, Below(paper::CONSENSUS_TIME_XY)),
    claim("y consensus in less than {paper} s",
        ConsensusTime(Channel::Y), Team, Below(paper::CONSENSUS_TIME_XY)),
    claim("altitude consensus in less than {paper} s",
        ConsensusTime(Channel::Altitude), Team, Below(paper::CONSENSUS_TIME_ALTITUDE_PSI)),
    claim("ψ consensus in less than {paper} s",
        ConsensusTime(Channel::Psi), Team, Below(paper::CONSENSUS_TIME_ALTITUDE_PSI)),
    claim("(linear analysis, PAPER-NOTES) the symmetric start of Table 9 excites only λ = 3: \
           x reaches consensus before the slow λ = 1 mode could",
        SlowestModeRatio(Channel::X), Followers, Below(1.0)),
];

#[rustfmt::skip]
const TRIANGLE_CLAIMS: &[ClaimDecl] = &[
    COMPLETES,
    claim("the triangle is formed after a few seconds and kept",
        FormationSettled { tol: FORMATION_TOL }, Followers, AtMost(15.0)),
    claim("the shape is kept fixed while the leader climbs",
        FinalFormationError, Followers, AtMost(0.01)),
    claim("the followers' altitude matches the leader's path",
        LargestDeviation(Channel::Altitude), Followers, Below(0.01)),
];

pub(super) const RAMP_CLAIMS: &[ClaimDecl] = &[COMPLETES, RAMP_FORMED, RAMP_LAG];

#[rustfmt::skip]
const HELIX_CLAIMS: &[ClaimDecl] = &[
    COMPLETES,
    claim("the triangle is kept while rotating with the leader",
        FormationPeakAfter(40.0), Followers, AtMost(0.1)),
    claim("the formation's orientation follows the leader's polar angle θ_L",
        SlotBearing { offset: paper::HELIX_OFFSETS[0], after: 40.0 }, Follower(0), Below(5.0)),
];

#[rustfmt::skip]
const SWITCHING_CLAIMS: &[ClaimDecl] = &[
    COMPLETES,
    shape_reached("interval 1 of Table 13: a line along y is reached", paper::SWITCHING_INSTANTS[0]),
    shape_reached("interval 2: a triangle headed by the leader is reached", paper::SWITCHING_INSTANTS[1]),
    shape_reached("interval 3: a line along x is reached", paper::SWITCHING_INSTANTS[2]),
    shape_reached("interval 4: a triangle headed by follower 2 is reached", paper::SWITCHING_T_FINAL),
];

#[rustfmt::skip]
const DISTURBANCE_CLAIMS: &[ClaimDecl] = &[
    COMPLETES,
    RAMP_FORMED,
    RAMP_LAG,
    claim("the formation survives the disturbances with small peaks",
        FormationPeakAboveRampLag { after: paper::DISTURBANCE_FWZ_AT, slope: paper::RAMP_SLOPE },
        Followers, AtMost(0.05)),
    claim("the leader rejects the 100 N f_wz step (IADRC)",
        Recovery { channel: Channel::Altitude, at: paper::DISTURBANCE_FWZ_AT, tol: 0.01 },
        Leader, Below(5.0)),
];

const EXPERIMENTS: &[Experiment] = &[
    Experiment {
        name: "tuning",
        short: "Tuning case",
        title: "Tuning case (Section 4, Tables 7-8)",
        source: include_str!("../../../../scenarios/paper/tuning.toml"),
        instants: &[0.0, 2.0, 10.0],
        claims: TUNING_CLAIMS,
        table8: true,
    },
    Experiment {
        name: "consensus",
        short: "4.1 Consensus",
        title: "4.1 Achieving consensus (Table 9, Figures 8-11)",
        source: include_str!("../../../../scenarios/paper/consensus.toml"),
        instants: &[0.0, 1.0, 4.0, 10.0],
        claims: CONSENSUS_CLAIMS,
        table8: false,
    },
    Experiment {
        name: "triangle",
        short: "4.2 Triangle",
        title: "4.2 Fixed triangle formation (Figures 12-13)",
        source: include_str!("../../../../scenarios/paper/triangle.toml"),
        instants: &[0.0, 5.0, 15.0, 30.0],
        claims: TRIANGLE_CLAIMS,
        table8: false,
    },
    Experiment {
        name: "ramp",
        short: "4.3 Ramp",
        title: "4.3 Fixed formation tracking a ramp (Figures 14-15)",
        source: include_str!("../../../../scenarios/paper/ramp.toml"),
        instants: &[0.0, 100.0, 250.0, 500.0],
        claims: RAMP_CLAIMS,
        table8: false,
    },
    Experiment {
        name: "helix",
        short: "4.4 Helix",
        title: "4.4 Leader-oriented formation on a helix (Tables 10-11, Figures 16-17)",
        source: include_str!("../../../../scenarios/paper/helix.toml"),
        instants: &[50.0, 100.0, 150.0, 200.0],
        claims: HELIX_CLAIMS,
        table8: false,
    },
    Experiment {
        name: "switching",
        short: "4.5 Switching",
        title: "4.5 Switching formations (Tables 12-13, Figures 18-19)",
        source: include_str!("../../../../scenarios/paper/switching.toml"),
        instants: &[24.9, 49.9, 74.9, 99.9],
        claims: SWITCHING_CLAIMS,
        table8: false,
    },
    Experiment {
        name: "disturbances",
        short: "4.6 Disturbances",
        title: "4.6 Formation tracking with exogenous disturbances (Figures 20-21)",
        source: include_str!("../../../../scenarios/paper/disturbances.toml"),
        instants: &[0.0, 100.0, 200.0, 300.0, 500.0],
        claims: DISTURBANCE_CLAIMS,
        table8: false,
    },
];

fn plots(dir: &Path, e: &Experiment, d: &Done) -> CliResult<Vec<(String, String)>> {
    let tr = &d.trace;
    let t = tr.times();
    let ids: Vec<String> = d.sc.agents.iter().map(|a| a.id.clone()).collect();
    let leader = d.sc.leader;
    let cols: Vec<Vec<f64>> = tr
        .columns
        .iter()
        .map(|c| tr.column(c).unwrap_or_default())
        .collect();
    let col = |name: &str| -> &[f64] { tr.index(name).map_or(&[][..], |i| &cols[i][..]) };
    let mut out = Vec::new();
    let channels = Channel::ALL.map(|c| (c.name(), c.reference_column(), c.label()));
    // Time responses with references (dashed): leader reference, followers' consensus targets.
    let mut ps = Vec::new();
    for (q, r, label) in channels {
        let mut series = Vec::new();
        for (i, id) in ids.iter().enumerate() {
            series.push(Series::new(id.clone(), &t, col(&format!("{id}.{q}"))).agent(i));
            let is_leader = Some(i) == leader;
            let lbl = if is_leader {
                format!("{id} reference")
            } else {
                format!("{id} target")
            };
            series.push(
                Series::new(lbl, &t, col(&format!("{id}.{r}")))
                    .agent(i)
                    .dashed(),
            );
        }
        ps.push(Panel {
            title: q.to_string(),
            y_label: label.to_string(),
            series,
        });
    }
    let stem = dir.join("responses");
    plot::panels(
        &stem,
        &format!("{} — time responses", e.short),
        "t [s]",
        &ps,
        2,
    )?;
    out.push(("responses.png".to_string(), "Time responses of x, y, altitude and ψ per agent; dashed: the leader's reference and each follower's consensus target (leader + offset)".to_string()));

    // Pairwise errors minus formation offsets.
    let dev: Vec<Vec<Vec<f64>>> = Channel::ALL
        .into_iter()
        .map(|c| {
            ids.iter()
                .enumerate()
                .map(|(i, id)| {
                    tr.slot_deviation(id, c, Some(i) == leader)
                        .unwrap_or_default()
                })
                .collect()
        })
        .collect();
    let mut pair_idx = Vec::new();
    for a in 0..ids.len() {
        for b in a + 1..ids.len() {
            pair_idx.push((a, b));
        }
    }
    let errs: Vec<Vec<Vec<f64>>> = (0..4)
        .map(|c| {
            pair_idx
                .iter()
                .map(|&(a, b)| {
                    dev[c][a]
                        .iter()
                        .zip(&dev[c][b])
                        .map(|(x, y)| x - y)
                        .collect()
                })
                .collect()
        })
        .collect();
    let mut ps = Vec::new();
    for (c, (q, _, label)) in channels.iter().enumerate() {
        let series = pair_idx
            .iter()
            .enumerate()
            .map(|(k, &(a, b))| {
                Series::new(format!("{} − {}", ids[a], ids[b]), &t, &errs[c][k][..]).agent(k)
            })
            .collect();
        ps.push(Panel {
            title: format!("pairwise error, {q}"),
            y_label: label.to_string(),
            series,
        });
    }
    plot::panels(
        &dir.join("errors"),
        &format!("{} — pairwise errors (offsets removed)", e.short),
        "t [s]",
        &ps,
        2,
    )?;
    out.push((
        "errors.png".to_string(),
        "Pairwise errors (κ_a − ρ_a) − (κ_b − ρ_b) per channel (Figures 8b-11b)".to_string(),
    ));

    // 3-D trajectories with the formation at a few instants.
    let paths: Vec<Trajectory> = ids
        .iter()
        .map(|id| Trajectory {
            label: id.clone(),
            x: col(&format!("{id}.x")),
            y: col(&format!("{id}.y")),
            z: col(&format!("{id}.altitude")),
        })
        .collect();
    let instants: Vec<usize> = e.instants.iter().map(|&ti| index_at(&t, ti)).collect();
    let when: Vec<String> = e.instants.iter().map(|x| format!("{x}")).collect();
    plot::trajectories_3d(
        &dir.join("trajectories"),
        &format!(
            "{} — 3-D paths, formation at t = {} s",
            e.short,
            when.join(", ")
        ),
        &paths,
        &instants,
    )?;
    out.push((
        "trajectories.png".to_string(),
        format!(
            "3-D paths with the formation drawn at t = {} s",
            when.join(", ")
        ),
    ));
    Ok(out)
}

fn table8(report: &mut Report, d: &Done) {
    let m = &d.res.outcome.metrics;
    let iae = m.iae_table();
    let names = ["x", "y", "z (altitude)", "ψ"];
    let mut rows = Vec::new();
    for (c, name) in names.iter().enumerate() {
        let mut row = vec![name.to_string()];
        for (p, paper) in paper::TUNING_CASE_IAE.0[c].iter().enumerate() {
            let ours = iae.get(p).map_or(f64::NAN, |r| r[c]);
            row.push(format!("{paper:.6} / {ours:.6}"));
        }
        rows.push(row);
    }
    rows.push(vec![
        "OPI".into(),
        format!(
            "{:.6} / {:.6}",
            paper::TUNING_CASE_OPI,
            m.opi.unwrap_or(f64::NAN)
        ),
        String::new(),
        String::new(),
    ]);
    report.table(
        vec![
            "IAE (paper / rotorsync)".into(),
            "L − F1".into(),
            "L − F2".into(),
            "F1 − F2".into(),
        ],
        rows,
    );
    report.paragraph(
        "The paper calls ∫|e|dt the ITAE; it is the IAE. PAPER-NOTES: Table 8's altitude values (0.839) contradict the linear \
         analysis of the same gains (a few hundredths), so they are not expected to match; PAPER-NOTES expected x, y and ψ within a \
         factor of about two: the verdicts above give each row's ratio to the printed values.",
    );
}

/// Runs the experiments and writes the report.
pub fn reproduce(out: &Path, only: Option<&str>, list: bool, no_tune: bool) -> CliResult {
    if list {
        for e in EXPERIMENTS {
            println!("{:<13} {}", e.name, e.title);
        }
        println!("{:<13} {}", links::NAME, links::TITLE);
        return Ok(());
    }
    let chosen: Vec<&Experiment> = match only {
        None => EXPERIMENTS.iter().collect(),
        Some(n) => {
            let v: Vec<&Experiment> = EXPERIMENTS.iter().filter(|e| e.name == n).collect();
            if v.is_empty() && n != links::NAME {
                let mut names: Vec<&str> = EXPERIMENTS.iter().map(|e| e.name).collect();
                names.push(links::NAME);
                return Err(CliError::Input(format!(
                    "--only {n}: no such experiment (one of {})",
                    names.join(", ")
                )));
            }
            v
        }
    };
    super::check_out_dir(out, "--out")?;
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", out.display())))?;
    let t_all = Instant::now();
    let mut report = Report::new("rotorsync: reproduction of the paper's Section 4");
    report.paragraph(
        "Genetic Optimization-Based Consensus Control of Multi-Agent 6-DoF UAV System (Sensors 2020, 20(12), 3576), rerun by \
         rotorsync reproduce on the full nonlinear model of Eq. (1) for every agent, with the resolutions of \
         docs/paper-deviations.md. Each table sets the paper's claim beside the figure rotorsync measured.",
    );
    report.paragraph(format!(
        "Verdicts: \"holds\" — the measurement meets the paper's bound or matches its printed number (within {} %); \
         \"differs\" — the measured number differs from the printed one (the qualitative claim may still be met) or \
         cannot be matched for the documented reason given; \"fails\" — the claim does not hold. Claims marked \
         \"linear analysis\" test rotorsync against the predictions of PAPER-NOTES rather than the paper's text.",
        PRINTED_REL * 100.0
    ));
    // The summary line goes here once every claim is checked.
    let summary_at = report.blocks.len();
    report.paragraph("Produced by:");
    report.code(format!(
        "cargo run --release -- reproduce --out {}{}",
        out.display(),
        match only {
            Some(n) => format!(" --only {n}"),
            None => String::new(),
        }
    ));
    let mut speed_rows = Vec::new();
    let mut tally = Tally::default();
    let n = chosen.len();
    for (k, e) in chosen.iter().enumerate() {
        let sc = Scenario::from_toml_str(e.source, e.name).map_err(|err| {
            CliError::Input(format!("scenarios/paper/{}.toml (embedded): {err}", e.name))
        })?;
        let res = output::simulate(&sc, true)?;
        let dir = out.join(e.name);
        std::fs::create_dir_all(&dir)?;
        let mut res = res;
        let trace = res.trace.take().unwrap_or_default();
        output::write_trace(&dir.join("trace.csv"), &trace)?;
        super::view::write_experiment(&dir, &sc, &trace)?;
        let d = Done { sc, res, trace };
        output::write_json(
            &dir.join("summary.json"),
            &output::summary_json(&d.sc, &d.res),
        )?;
        let images = plots(&dir, e, &d)?;
        let rate = d.res.agent_steps_per_s(d.sc.agents.len());
        eprintln!(
            "[{}/{}] {:<13} {:>7} s simulated, {} agents, {:.2e} agent-steps/s, {:.2} s wall{}",
            k + 1,
            n,
            e.name,
            d.sc.sim.t_final,
            d.sc.agents.len(),
            rate,
            d.res.wall_time_s,
            d.res
                .outcome
                .failure
                .as_ref()
                .map_or(String::new(), |f| format!("  {f}"))
        );
        speed_rows.push(vec![
            e.name.to_string(),
            format!("{}", d.sc.sim.t_final),
            format!("{}", d.res.outcome.steps * d.sc.agents.len()),
            format!("{:.3}", d.res.wall_time_s),
            format!("{rate:.3e}"),
        ]);
        report.heading(2, e.title);
        if !d.sc.description.is_empty() {
            report.paragraph(d.sc.description.clone());
        }
        let rows: Vec<Vec<String>> = e
            .claims
            .iter()
            .map(|decl| {
                let c = decl.check(&d);
                tally.add(&c.verdict);
                vec![c.claim, c.measured, c.verdict.cell()]
            })
            .collect();
        report.table(
            vec![
                "paper's claim".into(),
                "rotorsync measured".into(),
                "verdict".into(),
            ],
            rows,
        );
        if e.table8 {
            report.heading(3, "Table 8 layout: the paper's Table 7 gains");
            table8(&mut report, &d);
        }
        for (img, caption) in images {
            report.image(format!("{}/{img}", e.name), caption);
        }
        report.link(
            format!("{}/replay.html", e.name),
            "3-D replay (rotorsync view)",
        );
    }
    if !no_tune && only.is_none_or(|n| n == "tuning") {
        tally.merge(super::compare::tuning_section(&mut report, out)?);
    }
    let beyond = if only.is_none_or(|n| n == links::NAME) {
        let t = Instant::now();
        let b = links::section(&mut report, out, CONSENSUS_CLAIMS, RAMP_CLAIMS)?;
        eprintln!("{}: {b} ({:.1} s)", links::NAME, t.elapsed().as_secs_f64());
        Some(b)
    } else {
        None
    };
    report
        .blocks
        .insert(summary_at, summary_block(&tally, beyond));
    report.heading(2, "Speed");
    report.table(
        vec![
            "experiment".into(),
            "t_f [s]".into(),
            "agent-steps".into(),
            "wall [s]".into(),
            "agent-steps/s".into(),
        ],
        speed_rows,
    );
    report.paragraph(format!(
        "Whole command: {:.1} s wall time (release build).",
        t_all.elapsed().as_secs_f64()
    ));
    std::fs::write(out.join("report.md"), report.to_markdown())?;
    std::fs::write(out.join("report.html"), report.to_html())?;
    eprintln!(
        "report: {} and {} ({:.1} s); {tally}{}",
        out.join("report.md").display(),
        out.join("report.html").display(),
        t_all.elapsed().as_secs_f64(),
        if tally.fails == 0 {
            ""
        } else {
            "; some claims fail, see the report"
        }
    );
    Ok(())
}

/// The report's summary line: the verdicts counted (the paper's claims, then
/// those of the section beyond the paper).
fn summary_block(tally: &Tally, beyond: Option<Tally>) -> Block {
    Block::Paragraph(match beyond {
        None => format!("Summary: {tally}."),
        Some(b) => format!(
            "Summary: the paper's {tally}. Beyond the paper (imperfect links and sensors, last section): {}.",
            b.to_string()
                .replace(", 0 differ from the paper's printed figures", "")
        ),
    })
}
