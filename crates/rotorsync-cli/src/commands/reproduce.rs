//! `rotorsync reproduce`: reruns every experiment of the paper's Section 4
//! (the scenario files are embedded in the binary, so it works from any
//! folder), writes traces, summaries and plots, and a report (Markdown and
//! HTML) that sets each claim of the paper beside what rotorsync measured.

use crate::error::{CliError, CliResult};
use crate::output::plot::{self, Panel, Series, Trajectory};
use crate::output::report::{Report, verdict};
use crate::output::{self, RunResult};
use rotorsync::Channel;
use rotorsync::Scenario;
use rotorsync::control::ConsensusGains;
use rotorsync::graph::{ModeModel, ramp_lag};
use rotorsync::scenario::Role;
use rotorsync::sim::trace::{Trace, settled_after};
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
}

const EXPERIMENTS: &[Experiment] = &[
    Experiment {
        name: "tuning",
        short: "Tuning case",
        title: "Tuning case (Section 4, Tables 7-8)",
        source: include_str!("../../../../scenarios/paper/tuning.toml"),
        instants: &[0.0, 2.0, 10.0],
    },
    Experiment {
        name: "consensus",
        short: "4.1 Consensus",
        title: "4.1 Achieving consensus (Table 9, Figures 8-11)",
        source: include_str!("../../../../scenarios/paper/consensus.toml"),
        instants: &[0.0, 1.0, 4.0, 10.0],
    },
    Experiment {
        name: "triangle",
        short: "4.2 Triangle",
        title: "4.2 Fixed triangle formation (Figures 12-13)",
        source: include_str!("../../../../scenarios/paper/triangle.toml"),
        instants: &[0.0, 5.0, 15.0, 30.0],
    },
    Experiment {
        name: "ramp",
        short: "4.3 Ramp",
        title: "4.3 Fixed formation tracking a ramp (Figures 14-15)",
        source: include_str!("../../../../scenarios/paper/ramp.toml"),
        instants: &[0.0, 100.0, 250.0, 500.0],
    },
    Experiment {
        name: "helix",
        short: "4.4 Helix",
        title: "4.4 Leader-oriented formation on a helix (Tables 10-11, Figures 16-17)",
        source: include_str!("../../../../scenarios/paper/helix.toml"),
        instants: &[50.0, 100.0, 150.0, 200.0],
    },
    Experiment {
        name: "switching",
        short: "4.5 Switching",
        title: "4.5 Switching formations (Tables 12-13, Figures 18-19)",
        source: include_str!("../../../../scenarios/paper/switching.toml"),
        instants: &[24.9, 49.9, 74.9, 99.9],
    },
    Experiment {
        name: "disturbances",
        short: "4.6 Disturbances",
        title: "4.6 Formation tracking with exogenous disturbances (Figures 20-21)",
        source: include_str!("../../../../scenarios/paper/disturbances.toml"),
        instants: &[0.0, 100.0, 200.0, 300.0, 500.0],
    },
];

/// Table 8 of the paper: rows x, y, z (altitude), ψ; columns L−F1, L−F2, F1−F2.
const TABLE8: [[f64; 3]; 4] = [
    [1.076761, 1.009015, 1.879853],
    [1.203705, 1.177282, 2.106002],
    [0.838854, 0.838702, 0.001418],
    [0.005238, 0.005962, 0.001104],
];
const TABLE8_OPI: f64 = 0.845325;

/// Formation tolerance of the claims [m].
const FORMATION_TOL: f64 = 0.05;

/// One row of a claims table.
struct Claim {
    claim: String,
    measured: String,
    holds: bool,
}

fn claim(claim: impl Into<String>, measured: impl Into<String>, holds: bool) -> Claim {
    Claim {
        claim: claim.into(),
        measured: measured.into(),
        holds,
    }
}

fn fmt_time(t: Option<f64>) -> String {
    t.map_or("never".to_string(), |t| format!("{t:.3} s"))
}

/// A finished experiment.
struct Done {
    sc: Scenario,
    res: RunResult,
    trace: Trace,
}

fn follower_ids(sc: &Scenario) -> Vec<&str> {
    sc.agents
        .iter()
        .filter(|a| a.role == Role::Follower)
        .map(|a| a.id.as_str())
        .collect()
}

fn index_at(times: &[f64], t: f64) -> usize {
    match times.iter().position(|x| *x >= t - 1e-9) {
        Some(k) => k,
        None => times.len().saturating_sub(1),
    }
}

fn max_after(times: &[f64], v: &[f64], t0: f64) -> f64 {
    times
        .iter()
        .zip(v)
        .filter(|(t, _)| **t >= t0)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max)
}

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

fn gains_of(sc: &Scenario) -> ConsensusGains {
    sc.agents
        .iter()
        .find_map(|a| match &a.controller {
            rotorsync::scenario::ControllerSpec::Follower(f) => Some(f.gains),
            _ => None,
        })
        .unwrap_or_default()
}

fn claims(e: &Experiment, d: &Done) -> Vec<Claim> {
    let m = &d.res.outcome.metrics;
    let tr = &d.trace;
    let t = tr.times();
    let followers = follower_ids(&d.sc);
    let ferr = tr.formation_error(&followers);
    let formed = settled_after(&t, &ferr, FORMATION_TOL);
    let ct = |c: &str| {
        Channel::from_name(c)
            .and_then(|c| m.consensus_of(c))
            .and_then(|c| c.time)
    };
    let ok = d.res.outcome.failure.is_none();
    let mut v = vec![claim(
        "runs on the full nonlinear model (Remark 1)",
        match &d.res.outcome.failure {
            None => format!("reached t_f = {} s", d.sc.sim.t_final),
            Some(f) => f.to_string(),
        },
        ok,
    )];
    let gains = gains_of(&d.sc);
    match e.name {
        "consensus" => {
            for c in ["x", "y"] {
                v.push(claim(
                    format!("{c} consensus in less than 4 s"),
                    format!("consensus time {} (5 % of initial spread)", fmt_time(ct(c))),
                    ct(c).is_some_and(|t| t < 4.0),
                ));
            }
            for c in ["altitude", "psi"] {
                v.push(claim(
                    format!("{c} consensus in less than 0.5 s"),
                    format!("consensus time {}", fmt_time(ct(c))),
                    ct(c).is_some_and(|t| t < 0.5),
                ));
            }
            // The linear prediction of the modes excited by the symmetric start.
            if let Some(l) = d.sc.leader {
                let g = &d.sc.graphs[0].1;
                if let Ok(lams) = g.reduced_laplacian_eigenvalues(l) {
                    let pred = ModeModel::translational(gains.k_x, gains.K_x).predict(&lams);
                    let s: Vec<String> = pred
                        .iter()
                        .map(|p| {
                            format!(
                                "λ = {:.0}: 2 % in ≈ {:.1} s",
                                p.lambda.re, p.settling_time_2pct
                            )
                        })
                        .collect();
                    v.push(claim(
                        "(linear analysis, PAPER-NOTES) the symmetric start excites only λ = 3",
                        s.join("; "),
                        true,
                    ));
                }
            }
        }
        "tuning" => {
            let opi = m.opi.unwrap_or(f64::NAN);
            v.push(claim(
                format!("the Table 7 gains give OPI = {TABLE8_OPI} (Table 8)"),
                format!("OPI = {opi:.6} with the same gains (lower is better; see the Table 8 comparison below)"),
                opi.is_finite() && opi <= TABLE8_OPI,
            ));
        }
        "triangle" => {
            v.push(claim(
                "the triangle is formed after a few seconds and kept",
                format!(
                    "formation error ≤ {FORMATION_TOL} m from t = {} on",
                    fmt_time(formed)
                ),
                formed.is_some_and(|t| t <= 15.0),
            ));
            let end = ferr.last().copied().unwrap_or(f64::NAN);
            v.push(claim(
                "the shape is kept fixed while the leader climbs",
                format!("formation error at t_f: {end:.4} m"),
                end <= 0.01,
            ));
            let alt: Vec<f64> = followers
                .iter()
                .filter_map(|f| tr.slot_deviation(f, Channel::Altitude, false))
                .map(|d| d.last().copied().unwrap_or(f64::NAN).abs())
                .collect();
            let worst = alt.iter().copied().fold(0.0, f64::max);
            v.push(claim("the followers' altitude matches the leader's path", format!("final altitude error {:.2} mm (thrust without gravity feed-forward sags by m·g/(K_z1·ℓᵢᵢ))", worst * 1e3), worst < 0.01));
        }
        "ramp" | "disturbances" => {
            // A ramp of slope v leaves every follower k·v/K behind in x and y
            // (linear analysis): that steady offset is part of the design.
            let (lag_x, lag_y) = (
                ramp_lag(gains.k_x, gains.K_x, 0.01),
                ramp_lag(gains.k_y, gains.K_y, 0.01),
            );
            let steady = lag_x.hypot(lag_y);
            let tol = steady + 0.01;
            let formed = settled_after(&t, &ferr, tol);
            v.push(claim(
                "the followers form the shape and track the leader",
                format!("formation error ≤ {tol:.4} m (the predicted ramp lag {steady:.4} m + 1 cm) from t = {} on", fmt_time(formed)),
                formed.is_some(),
            ));
            let k_end = t.len().saturating_sub(1);
            let lags: Vec<f64> = followers
                .iter()
                .filter_map(|f| tr.slot_deviation(f, Channel::X, false))
                .map(|d| -d[k_end])
                .collect();
            let lag = lags.iter().copied().fold(0.0, f64::max);
            v.push(claim(
                "(linear analysis) steady lag behind a ramp of slope v is k·v/K",
                format!("x lag at t_f: {lag:.4} m; prediction k_x·v/K_x = {lag_x:.4} m"),
                (lag - lag_x).abs() <= 0.1 * lag_x,
            ));
            if e.name == "disturbances" {
                let peak = max_after(&t, &ferr, 50.0);
                let end = ferr.last().copied().unwrap_or(f64::NAN);
                v.push(claim(
                    "the formation survives the disturbances with small peaks",
                    format!("largest formation error after t = 50 s: {peak:.4} m ({:.4} m above the ramp lag); at t_f: {end:.4} m", peak - steady),
                    ok && end <= tol && peak - steady <= 0.05,
                ));
                let ldev: Vec<f64> = tr
                    .column("L.altitude")
                    .unwrap_or_default()
                    .iter()
                    .zip(tr.column("L.altitude_ref").unwrap_or_default())
                    .map(|(a, b)| (a - b).abs())
                    .collect();
                let k50 = index_at(&t, 50.0);
                let peak_l = max_after(&t[k50..], &ldev[k50..], 50.0);
                let back = settled_after(&t[k50..], &ldev[k50..], 0.01);
                v.push(claim(
                    "the leader rejects the 100 N f_wz step (IADRC)",
                    format!("leader altitude dips by at most {peak_l:.3} m and is back within 1 cm {} after the step", back.map_or("never".into(), |b| format!("{:.2} s", b - 50.0))),
                    back.is_some_and(|b| b - 50.0 < 5.0),
                ));
            }
        }
        "helix" => {
            let after = max_after(&t, &ferr, 40.0);
            v.push(claim(
                "the triangle is kept while rotating with the leader",
                format!("largest formation error after t = 40 s: {after:.4} m"),
                after <= 0.1,
            ));
            // Orientation: the follower-1 offset direction relative to the leader's polar angle.
            let (lx, ly) = (
                tr.column("L.x").unwrap_or_default(),
                tr.column("L.y").unwrap_or_default(),
            );
            let (fx, fy) = (
                tr.column("F1.x").unwrap_or_default(),
                tr.column("F1.y").unwrap_or_default(),
            );
            let mut worst: f64 = 0.0;
            for k in index_at(&t, 40.0)..t.len() {
                let th = ly[k].atan2(lx[k]);
                let want = (1.0_f64).atan2(-1.0) + th; // offset (−1, +1) rotated by θ_L
                let got = (fy[k] - ly[k]).atan2(fx[k] - lx[k]);
                let mut dth = (got - want).rem_euclid(std::f64::consts::TAU);
                if dth > std::f64::consts::PI {
                    dth -= std::f64::consts::TAU;
                }
                worst = worst.max(dth.abs());
            }
            v.push(claim(
                "the formation's orientation follows the leader's polar angle θ_L",
                format!(
                    "largest heading error of follower 1's slot after t = 40 s: {:.2}°",
                    worst.to_degrees()
                ),
                worst.to_degrees() < 5.0,
            ));
        }
        "switching" => {
            for (k, (t_end, shape)) in [
                (24.9, "line along y"),
                (49.9, "triangle headed by the leader"),
                (74.9, "line along x"),
                (99.9, "triangle headed by follower 2"),
            ]
            .iter()
            .enumerate()
            {
                let i = index_at(&t, *t_end);
                let err = ferr[i];
                v.push(claim(
                    format!("interval {}: {shape} is reached", k + 1),
                    format!("formation error at t = {t_end} s: {err:.4} m"),
                    err <= FORMATION_TOL,
                ));
            }
        }
        _ => {}
    }
    v
}

fn table8(report: &mut Report, d: &Done) {
    let m = &d.res.outcome.metrics;
    let iae = m.iae_table();
    let names = ["x", "y", "z (altitude)", "ψ"];
    let mut rows = Vec::new();
    for (c, name) in names.iter().enumerate() {
        let mut row = vec![name.to_string()];
        for (p, paper) in TABLE8[c].iter().enumerate() {
            let ours = iae.get(p).map_or(f64::NAN, |r| r[c]);
            row.push(format!("{paper:.6} / {ours:.6}"));
        }
        rows.push(row);
    }
    rows.push(vec![
        "OPI".into(),
        format!("{TABLE8_OPI:.6} / {:.6}", m.opi.unwrap_or(f64::NAN)),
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
         analysis of the same gains (a few hundredths), so they are not expected to match; x, y, ψ should be within a factor of about two.",
    );
}

/// Runs the experiments and writes the report.
pub fn reproduce(out: &Path, only: Option<&str>, list: bool, no_tune: bool) -> CliResult {
    if list {
        for e in EXPERIMENTS {
            println!("{:<13} {}", e.name, e.title);
        }
        return Ok(());
    }
    let chosen: Vec<&Experiment> = match only {
        None => EXPERIMENTS.iter().collect(),
        Some(n) => {
            let v: Vec<&Experiment> = EXPERIMENTS.iter().filter(|e| e.name == n).collect();
            if v.is_empty() {
                let names: Vec<&str> = EXPERIMENTS.iter().map(|e| e.name).collect();
                return Err(CliError::Input(format!(
                    "--only {n}: no such experiment (one of {})",
                    names.join(", ")
                )));
            }
            v
        }
    };
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", out.display())))?;
    let t_all = Instant::now();
    let mut report = Report::new("rotorsync: reproduction of the paper's Section 4");
    report.paragraph(
        "Genetic Optimization-Based Consensus Control of Multi-Agent 6-DoF UAV System (Sensors 2020, 20(12), 3576), rerun by \
         rotorsync reproduce on the full nonlinear model of Eq. (1) for every agent, with the resolutions of \
         docs/paper-deviations.md. Each table sets the paper's claim beside the figure rotorsync measured.",
    );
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
    let mut all_hold = true;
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
        let cl = claims(e, &d);
        all_hold &= cl.iter().all(|c| c.holds);
        report.table(
            vec![
                "paper's claim".into(),
                "rotorsync measured".into(),
                "verdict".into(),
            ],
            cl.into_iter()
                .map(|c| vec![c.claim, c.measured, verdict(c.holds)])
                .collect(),
        );
        if e.name == "tuning" {
            report.heading(3, "Table 8 layout: the paper's Table 7 gains");
            table8(&mut report, &d);
        }
        for (img, caption) in images {
            report.image(format!("{}/{img}", e.name), caption);
        }
    }
    if !no_tune && only.is_none_or(|n| n == "tuning") {
        super::compare::tuning_section(&mut report, out)?;
    }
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
        "report: {} and {} ({:.1} s){}",
        out.join("report.md").display(),
        out.join("report.html").display(),
        t_all.elapsed().as_secs_f64(),
        if all_hold {
            ""
        } else {
            "; some claims do not hold, see the report"
        }
    );
    Ok(())
}
