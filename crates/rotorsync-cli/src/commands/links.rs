//! `reproduce`'s section beyond the paper (issue 11): the consensus
//! experiment (4.1) and the ramp (4.3) with the paper's gains under
//! realistic links and sensors. The predicted delay margins per channel
//! (the library's `graph::delay`, what `check` prints), runs below and
//! above the binding margin under the `uniform` delay model, and the
//! paper's own claims re-judged under latency, loss rates of 0, 10 and
//! 30 %, slower broadcasting and GPS-grade sensors. Every figure of the
//! section is measured or computed when the report is written; the words
//! around them are chosen from the results.

use super::check::fmt_duration as duration;
use super::claims::{ClaimDecl, Done};
use crate::error::{CliError, CliResult};
use crate::output;
use crate::output::plot::{self, Series};
use crate::output::report::{Report, Tally, Verdict};
use rotorsync::graph::delay::{
    Analysis, DelayMargin, GraphDelayMargins, NeighboursMargins, SampledMargin, graph_delay_margins,
};
use rotorsync::{Channel, Scenario};
use std::path::Path;

/// The name `reproduce --only` knows the section by.
pub const NAME: &str = "links";
/// Its title in `reproduce --list` and the report.
pub const TITLE: &str = "Beyond the paper: delays, packet loss, broadcast rates and sensor noise";

const CONSENSUS: &str = include_str!("../../../../scenarios/paper/consensus.toml");
const RAMP: &str = include_str!("../../../../scenarios/paper/ramp.toml");

/// The step of the runs below and above the margin [s]: a tenth of the
/// paper's, so that the binding margin is about a dozen control periods.
const FINE_DT: f64 = 1e-4;
/// Their length [s] (the altitude channel settles in about 0.1 s).
const FINE_T_FINAL: f64 = 1.0;

/// A realistic link: a broadcast every 10 ms at a random phase with up to
/// 1 ms of jitter, a truncated normal latency of 5 ± 2 ms (at most 20 ms).
const REALISTIC: &str = "delay_model = \"neighbours\"\nbroadcast_period = 0.01\nphase = \"random\"\n\
    jitter = 0.001\nlatency = { dist = \"normal\", mean = 0.005, sd = 0.002, max = 0.02 }\n";

/// A condition's configured loss rate and broadcast period, and its
/// consensus time per channel (for the figures).
type Point = (Option<f64>, Option<f64>, [Option<f64>; 4]);

/// One condition the two experiments are run under.
struct Condition {
    /// Short label (table rows, file names).
    label: String,
    /// The `[network]` table's lines, if any.
    network: Option<String>,
    /// The `[sensors]` table's lines, if any.
    sensors: Option<String>,
    /// Loss rate configured (for the loss figure).
    loss: Option<f64>,
    /// Broadcast period (for the broadcast figure) [s].
    broadcast: Option<f64>,
    /// A name the report's conclusions refer to the condition by.
    tag: &'static str,
}

fn conditions() -> Vec<Condition> {
    let net = |label: &str, lines: String, loss, broadcast| Condition {
        label: label.to_string(),
        network: Some(lines),
        sensors: None,
        loss,
        broadcast,
        tag: "",
    };
    let mut v = vec![Condition {
        label: "ideal links and sensors (the paper)".into(),
        network: None,
        sensors: None,
        loss: None,
        broadcast: None,
        tag: "ideal",
    }];
    for ms in [30, 100] {
        v.push(net(
            &format!("neighbours model, constant {ms} ms latency, broadcast every 1 ms"),
            format!(
                "delay_model = \"neighbours\"\nlatency = {}\n",
                ms as f64 / 1000.0
            ),
            None,
            None,
        ));
    }
    for pct in [0u32, 10, 30] {
        v.push(net(
            &format!("100 Hz broadcast, latency 5 ± 2 ms, {pct} % loss"),
            format!("{REALISTIC}loss = {}\n", pct as f64 / 100.0),
            Some(pct as f64 / 100.0),
            (pct == 0).then_some(0.01),
        ));
    }
    v.push(net(
        "100 Hz broadcast, latency 5 ± 2 ms, bursty loss (Gilbert–Elliott, 1/6 lost in bursts of 4)",
        format!("{REALISTIC}loss = {{ model = \"gilbert_elliott\", p_gb = 0.05, p_bg = 0.25 }}\n"),
        None,
        None,
    ));
    for hz in [20u32, 10, 5] {
        let period = 1.0 / hz as f64;
        v.push(net(
            &format!("{hz} Hz broadcast, latency 5 ± 2 ms, no loss"),
            REALISTIC.replace(
                "broadcast_period = 0.01",
                &format!("broadcast_period = {period}"),
            ),
            None,
            Some(period),
        ));
    }
    let sensors = |tag, label: &str, lines: &str| Condition {
        label: label.to_string(),
        network: None,
        sensors: Some(lines.to_string()),
        loss: None,
        broadcast: None,
        tag,
    };
    v.push(sensors(
        "gps10",
        "GPS-grade position and velocity (σ 1.5/1.5/3 m and 0.1/0.1/0.2 m/s, 10 Hz), IMU attitude and rates",
        "position = \"gps\"\nvelocity = \"gps\"\nattitude = \"imu\"\nrates = \"imu\"\n",
    ));
    v.push(sensors(
        "gps1k",
        "GPS-grade noise sampled every step (1 kHz), IMU attitude and rates",
        "position = { preset = \"gps\", period = 0.001 }\nvelocity = { preset = \"gps\", period = 0.001 }\n\
         attitude = \"imu\"\nrates = \"imu\"\n",
    ));
    v.push(sensors(
        "rtk10",
        "RTK-grade position and velocity (σ 2/2/3 cm and 2/2/4 cm/s), 10 Hz",
        "position = { preset = \"gps\", sigma = [0.02, 0.02, 0.03], bias_walk = 0.0 }\n\
         velocity = { preset = \"gps\", sigma = [0.02, 0.02, 0.04] }\n",
    ));
    v.push(sensors(
        "rtk1k",
        "RTK-grade position (σ 2/2/3 cm) every step, exact velocity",
        "position = { sigma = [0.02, 0.02, 0.03], bias_walk = 0.0 }\n",
    ));
    v.push(sensors(
        "vel100",
        "exact position, exact velocity sampled at 100 Hz (held 10 ms)",
        "velocity = { period = 0.01 }\n",
    ));
    v.push(sensors(
        "imu",
        "IMU attitude and rates (σ 0.5°, 0.01 rad/s, 200 Hz, bias walks), exact position and velocity",
        "attitude = \"imu\"\nrates = \"imu\"\n",
    ));
    v
}

/// `src` with `[network]` and `[sensors]` tables appended.
fn with_tables(src: &str, network: Option<&str>, sensors: Option<&str>) -> String {
    let mut s = src.to_string();
    if let Some(n) = network {
        s.push_str("\n[network]\n");
        s.push_str(n);
    }
    if let Some(n) = sensors {
        s.push_str("\n[sensors]\n");
        s.push_str(n);
    }
    s
}

/// Replaces the `key = value` line of `[sim]` (the paper files write each
/// once).
fn set_sim(src: &str, key: &str, value: f64) -> CliResult<String> {
    let prefix = format!("{key} = ");
    let mut found = false;
    let out: Vec<String> = src
        .lines()
        .map(|l| {
            if !found && l.starts_with(&prefix) {
                found = true;
                format!("{prefix}{value:e}")
            } else {
                l.to_string()
            }
        })
        .collect();
    if !found {
        return Err(CliError::Other(format!(
            "reproduce {NAME}: no `{key}` line in an embedded paper scenario"
        )));
    }
    Ok(out.join("\n") + "\n")
}

fn load(src: &str, name: &str) -> CliResult<Scenario> {
    Scenario::from_toml_str(src, name)
        .map_err(|e| CliError::Other(format!("reproduce {NAME}: {name}: {e}")))
}

fn run(sc: Scenario, trace: bool) -> CliResult<Done> {
    let mut res = output::simulate(&sc, trace)?;
    let trace = res.trace.take().unwrap_or_default();
    Ok(Done { sc, res, trace })
}

fn uniform_cell(m: &DelayMargin) -> String {
    match *m {
        DelayMargin::Finite { tau, .. } => format!("τ* = {}", duration(tau)),
        DelayMargin::Unbounded => "any delay".into(),
        DelayMargin::UnstableWithoutDelay => "unstable without delay".into(),
    }
}

fn sampled_cell(m: &SampledMargin) -> String {
    match *m {
        SampledMargin::Periods { periods, period } => format!(
            "{periods} period(s) = {} (unstable at {})",
            duration(periods as f64 * period),
            duration((periods + 1) as f64 * period)
        ),
        SampledMargin::Unbounded => "any number of periods".into(),
        SampledMargin::UnstableWithoutDelay => "unstable without delay".into(),
    }
}

fn neighbours_cell(n: &NeighboursMargins) -> String {
    match (&n.continuous, &n.sampled) {
        (Some(c), Some(s)) => format!("{}; sampled {}", uniform_cell(c), sampled_cell(s)),
        (Some(c), None) => format!("{}; sampled: not decided", uniform_cell(c)),
        _ => "not decided".into(),
    }
}

fn margins(sc: &Scenario) -> CliResult<GraphDelayMargins> {
    graph_delay_margins(sc, 0, Analysis::Dense)
        .map_err(|e| CliError::Other(format!("reproduce {NAME}: delay margins: {e}")))
}

/// Whether channel `c` of a run reached consensus and kept shrinking: no
/// divergence, the consensus time reached and the final spread below a
/// thousandth of the initial one.
fn converged(d: &Done, c: Channel) -> bool {
    let m = &d.res.outcome.metrics;
    d.res.outcome.failure.is_none()
        && m.consensus_of(c)
            .is_some_and(|s| s.time.is_some() && s.final_spread < 1e-3 * s.initial_spread)
}

/// The spread max − min over the team of κ − ρ of channel `c` at each
/// trace row, in log₁₀ (gaps where it is zero or not finite).
fn log_spread(d: &Done, c: Channel) -> Vec<f64> {
    let dev: Vec<Vec<f64>> =
        d.sc.agents
            .iter()
            .enumerate()
            .map(|(i, a)| {
                d.trace
                    .slot_deviation(&a.id, c, Some(i) == d.sc.leader)
                    .unwrap_or_default()
            })
            .collect();
    (0..d.trace.rows())
        .map(|k| {
            let (lo, hi) = dev
                .iter()
                .filter_map(|v| v.get(k))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                });
            let s = hi - lo;
            if s > 0.0 && s.is_finite() {
                s.log10()
            } else {
                f64::NAN
            }
        })
        .collect()
}

fn outcome_cell(d: &Done, c: Channel) -> String {
    match &d.res.outcome.failure {
        Some(f) => f.to_string(),
        None => match d.res.outcome.metrics.consensus_of(c) {
            Some(s) => format!(
                "{} consensus {}; spread {:.3e} m at t_f (from {:.3} m)",
                c.name(),
                s.time
                    .map_or("not reached".into(), |t| format!("at {t:.4} s")),
                s.final_spread,
                s.initial_spread
            ),
            None => "no consensus metric".into(),
        },
    }
}

/// What the sensor rows say, in words chosen from their results (`None`
/// when a row is missing).
fn sensor_findings(
    conds: &[Condition],
    held: &[(usize, usize, Option<String>)],
    spreads: &[[f64; 4]],
) -> Option<String> {
    let at = |tag: &str| conds.iter().position(|c| c.tag == tag);
    let (gps10, gps1k, rtk10, rtk1k, vel100) = (
        at("gps10")?,
        at("gps1k")?,
        at("rtk10")?,
        at("rtk1k")?,
        at("vel100")?,
    );
    let fate = |k: usize| match &held[k] {
        (_, _, Some(t)) => format!("diverges at {t}"),
        (0, n, None) => format!("meets all {n} claims"),
        (f, n, None) => format!(
            "does not diverge but fails {f} of {n} claims (final spread x {:.3} m, y {:.3} m, altitude {:.3} m)",
            spreads[k][0], spreads[k][1], spreads[k][2]
        ),
    };
    let mut s = format!(
        "with exact positions, holding the velocity measurement for 10 ms (100 Hz) {}; GPS-grade sensors at 10 Hz {}; RTK-grade accuracy at the same 10 Hz {}; GPS-grade noise sampled every step {}; RTK-grade position noise sampled every step {}.",
        fate(vel100),
        fate(gps10),
        fate(rtk10),
        fate(gps1k),
        fate(rtk1k)
    );
    if held[vel100].2.is_some() && held[rtk10].2.is_some() {
        s.push_str(
            " The sample rate, not the accuracy, is what the paper's gains cannot take: the altitude and yaw laws \
             feed back the measured rates at gains that need them at the control rate (the altitude poles are near \
             −1296 rad/s), so a velocity held for a GPS period leaves the loop open for hundreds of its time \
             constants. Flying these gains on GPS needs a state estimator (GPS fused with the IMU at the control \
             rate) or softer altitude gains; rotorsync does not model an estimator.",
        );
    }
    Some(s)
}

/// The section. Returns the verdicts of its own claims (counted apart from
/// the paper's).
pub fn section(
    report: &mut Report,
    out: &Path,
    consensus_claims: &[ClaimDecl],
    ramp_claims: &[ClaimDecl],
) -> CliResult<Tally> {
    let dir = out.join(NAME);
    std::fs::create_dir_all(&dir)?;
    let mut tally = Tally::default();
    report.heading(2, TITLE);
    report.paragraph(
        "The paper's network is ideal: every follower reads its neighbours' exact states at every step. Here the \
         consensus experiment (4.1) and the ramp (4.3) run with the paper's gains (Table 7) under delayed, lossy and \
         slower links and with noisy sensors ([network], [sensors]; docs/scenario.md). Two delay models: `neighbours` \
         (each follower's own state current, its neighbours' as received, the default) and `uniform` (the whole \
         consensus term delayed, the model of the classical analysis). The predictions are those `rotorsync check` \
         prints (docs/delay-margins.md). The verdicts of this section are counted apart from the paper's.",
    );

    // 1. The predicted margins.
    let paper_sc = load(CONSENSUS, "consensus")?;
    let fine_src = set_sim(
        &set_sim(&set_sim(CONSENSUS, "dt", FINE_DT)?, "t_final", FINE_T_FINAL)?,
        "record_every",
        FINE_DT * 10.0,
    )?;
    let fine_sc = load(&fine_src, "consensus_fine")?;
    let (m1, m2) = (margins(&paper_sc)?, margins(&fine_sc)?);
    let ramp_sc = load(RAMP, "ramp")?;
    let mr = margins(&ramp_sc)?;
    report.heading(
        3,
        "Predicted delay margins of the paper's gains (Figure 7 graph)",
    );
    let rows = Channel::ALL
        .into_iter()
        .map(|c| {
            vec![
                c.name().to_string(),
                format!(
                    "{} at λ = {:.4}",
                    uniform_cell(&m1.channels[c].uniform),
                    m1.channels[c].uniform_lambda
                ),
                sampled_cell(&m1.channels[c].sampled),
                sampled_cell(&m2.channels[c].sampled),
                neighbours_cell(&m1.channels[c].neighbours),
            ]
        })
        .collect();
    report.table(
        vec![
            "channel".into(),
            "uniform, continuous".into(),
            format!(
                "uniform, sampled at T = {} ms (the paper's step)",
                m1.period * 1e3
            ),
            format!("uniform, sampled at T = {} ms", m2.period * 1e3),
            "neighbours".into(),
        ],
        rows,
    );
    let b = m1.binding();
    let tau_b = m1.channels[b].uniform.tau();
    let per = |m: &GraphDelayMargins, c: Channel| m.channels[c].sampled;
    let same_ramp = Channel::ALL
        .into_iter()
        .all(|c| mr.channels[c].uniform == m1.channels[c].uniform);
    let slowest = Channel::ALL
        .into_iter()
        .max_by(|&a, &c| {
            m1.channels[a]
                .uniform
                .tau()
                .total_cmp(&m1.channels[c].uniform.tau())
        })
        .expect("four channels");
    let one_period = match per(&m1, b) {
        SampledMargin::Periods { periods: 0, .. } => {
            " At the paper's step the sampled loop does not tolerate a single control period (1 ms) of delay.".to_string()
        }
        SampledMargin::Periods { periods, .. } => format!(
            " At the paper's step the sampled loop tolerates {periods} control period(s)."
        ),
        _ => String::new(),
    };
    report.paragraph(format!(
        "Plainly: under the uniform model the paper's gains tolerate only {} of delay in {} (the binding \
         channel), against {} in {}.{one_period} The cause is the altitude law's stiffness: Table 7's gains put its \
         closed-loop poles near −407 and −1296 rad/s. Under the neighbours model, where each follower's own state \
         is current, the small-gain test proves every channel stable for any delay. {}",
        duration(tau_b),
        b.name(),
        duration(m1.channels[slowest].uniform.tau()),
        slowest.name(),
        if same_ramp {
            "The ramp experiment (4.3) has the same graph and gains, hence the same margins."
        } else {
            "The ramp experiment's margins differ (its graph or gains are not those of 4.1)."
        }
    ));

    // 2. Below and above the binding margin, uniform model.
    report.heading(
        3,
        "Below and above the binding margin (uniform model, consensus experiment)",
    );
    let fb = m2.binding();
    let tau = m2.channels[fb].uniform.tau();
    let t2 = m2.period;
    let SampledMargin::Periods { periods, .. } = per(&m2, fb) else {
        return Err(CliError::Other(format!(
            "reproduce {NAME}: the binding channel's sampled margin is not finite"
        )));
    };
    let mut cases: Vec<(String, f64, f64, String)> = vec![
        (
            "0.8 τ*".into(),
            FINE_DT,
            (0.8 * tau / t2).floor() * t2,
            fine_src.clone(),
        ),
        (
            "the last tolerated period".into(),
            FINE_DT,
            periods as f64 * t2,
            fine_src.clone(),
        ),
        (
            "the first unstable period".into(),
            FINE_DT,
            (periods + 1) as f64 * t2,
            fine_src.clone(),
        ),
        (
            "1.25 τ*".into(),
            FINE_DT,
            (1.25 * tau / t2).ceil() * t2,
            fine_src.clone(),
        ),
    ];
    let paper_short = set_sim(
        &set_sim(CONSENSUS, "t_final", FINE_T_FINAL)?,
        "record_every",
        0.001,
    )?;
    cases.push((
        "one period at the paper's step".into(),
        m1.period,
        m1.period,
        paper_short,
    ));
    let mut rows = Vec::new();
    let mut curves: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for (what, dt, latency, src) in &cases {
        let text = with_tables(
            src,
            Some(&format!(
                "delay_model = \"uniform\"\nlatency = {latency:e}\n"
            )),
            None,
        );
        let sc = load(&text, "consensus_uniform")?;
        let m = margins(&sc)?;
        let p = (latency / dt).round() as u64;
        let predicted = Channel::ALL
            .into_iter()
            .all(|c| m.channels[c].sampled.key() >= p as f64);
        let d = run(sc, true)?;
        let ok = Channel::ALL.into_iter().all(|c| match c {
            // x and y need seconds to agree; within FINE_T_FINAL they are
            // only required not to diverge.
            Channel::X | Channel::Y => d.res.outcome.failure.is_none(),
            _ => converged(&d, c),
        });
        let v = Verdict::of(predicted == ok);
        tally.add(&v);
        rows.push(vec![
            format!(
                "{what}: latency {} ({p} period(s) of {})",
                duration(*latency),
                duration(*dt)
            ),
            if predicted {
                "converges".into()
            } else {
                "does not converge".into()
            },
            outcome_cell(&d, fb),
            v.cell(),
        ]);
        let t: Vec<f64> = d.trace.times();
        let keep = t.iter().take_while(|&&x| x <= 0.3).count();
        let y = log_spread(&d, fb);
        curves.push((
            format!("{} ({})", duration(*latency), what),
            t[..keep].to_vec(),
            y[..keep.min(y.len())].to_vec(),
        ));
    }
    report.table(
        vec![
            "run".into(),
            "predicted (sampled margin of every channel)".into(),
            "measured".into(),
            "verdict".into(),
        ],
        rows,
    );
    let series: Vec<Series> = curves
        .iter()
        .enumerate()
        .map(|(i, (l, t, y))| Series::new(l.clone(), t, y).agent(i))
        .collect();
    plot::line_plot(
        &dir.join("uniform_margin"),
        &format!(
            "uniform delay model: {} spread around the margin",
            fb.name()
        ),
        "t [s]",
        &format!("log₁₀ spread of {} [m]", fb.name()),
        &series,
        false,
    )?;
    report.image(
        format!("{NAME}/uniform_margin.png"),
        format!(
            "log₁₀ of the {} spread (max − min over the team of κ − ρ) under the uniform model, below and above \
             the predicted margin; a curve ends where its run diverged",
            fb.name()
        ),
    );

    // 3. The paper's claims under realistic links and sensors.
    let conds = conditions();
    for (exp, src, claims, short) in [
        ("consensus", CONSENSUS, consensus_claims, "4.1 Consensus"),
        ("ramp", RAMP, ramp_claims, "4.3 Ramp"),
    ] {
        report.heading(
            3,
            format!("{short}: the paper's claims under imperfect links and sensors"),
        );
        let mut header = vec!["condition".to_string()];
        header.extend(claims.iter().map(|c| c.words()));
        header.push("network: achieved loss, age of information mean / max".into());
        let mut rows = Vec::new();
        let mut points: Vec<Point> = Vec::new();
        // Per condition: claims failed, claims, the divergence if any.
        let mut held: Vec<(usize, usize, Option<String>)> = Vec::new();
        // Per condition: the final spread per channel [m, rad].
        let mut spreads: Vec<[f64; 4]> = Vec::new();
        for (k, cond) in conds.iter().enumerate() {
            let text = with_tables(src, cond.network.as_deref(), cond.sensors.as_deref());
            let sc = load(&text, exp)?;
            let d = run(sc, true)?;
            let sub = dir.join(format!("{exp}-{k:02}"));
            std::fs::create_dir_all(&sub)?;
            output::write_json(
                &sub.join("summary.json"),
                &output::summary_json(&d.sc, &d.res),
            )?;
            std::fs::write(sub.join("scenario.toml"), &text)?;
            let mut row = vec![cond.label.clone()];
            let mut fails = 0;
            for decl in claims {
                let c = decl.check(&d);
                tally.add(&c.verdict);
                fails += usize::from(c.verdict == Verdict::Fails);
                let cell = if d.res.outcome.failure.is_some() {
                    format!("{}\n(diverged)", c.verdict.cell())
                } else {
                    format!("{}\n{}", c.measured, c.verdict.cell())
                };
                row.push(cell);
            }
            held.push((
                fails,
                claims.len(),
                d.res
                    .outcome
                    .failure
                    .as_ref()
                    .map(|f| format!("t = {:.3} s", f.t)),
            ));
            spreads.push(Channel::ALL.map(|c| {
                d.res
                    .outcome
                    .metrics
                    .consensus_of(c)
                    .map_or(f64::NAN, |s| s.final_spread)
            }));
            let m = &d.res.outcome.metrics;
            row.push(match (&m.network, &d.res.outcome.failure) {
                (_, Some(f)) => f.to_string(),
                (Some(n), None) => format!(
                    "{}; {} / {}",
                    n.loss_rate
                        .map_or("–".into(), |r| format!("{:.1} %", 100.0 * r)),
                    n.age.mean.map_or("–".into(), duration),
                    n.age.max.map_or("–".into(), duration)
                ),
                (None, None) => "no network".into(),
            });
            rows.push(row);
            let ct = Channel::ALL.map(|c| {
                if d.res.outcome.failure.is_some() {
                    None
                } else {
                    m.consensus_of(c).and_then(|s| s.time)
                }
            });
            points.push((cond.loss, cond.broadcast, ct));
            eprintln!(
                "  {NAME}: {exp} under {}: {}",
                cond.label,
                match &d.res.outcome.failure {
                    Some(f) => format!("diverged: {f}"),
                    None => "ok".into(),
                }
            );
        }
        report.table(header, rows);
        let all: Vec<&str> = conds
            .iter()
            .zip(&held)
            .filter(|(_, h)| h.0 == 0)
            .map(|(c, _)| c.label.as_str())
            .collect();
        let some: Vec<String> = conds
            .iter()
            .zip(&held)
            .filter(|(_, h)| h.0 > 0)
            .map(|(c, (f, n, div))| match div {
                Some(t) => format!("{} (diverged at {t})", c.label),
                None => format!("{} ({f} of {n} fail)", c.label),
            })
            .collect();
        report.paragraph(format!(
            "Verdict for {short}: every claim of the paper holds under {}. {}",
            if all.is_empty() {
                "none of the conditions".to_string()
            } else {
                all.join("; ")
            },
            if some.is_empty() {
                String::new()
            } else {
                format!("Claims fail under: {}.", some.join("; "))
            }
        ));
        if let Some(text) = sensor_findings(&conds, &held, &spreads) {
            report.paragraph(format!("{short}, sensors: {text}"));
        }
        report.paragraph(format!(
            "Each condition's scenario and summary: {NAME}/{exp}-NN/ (NN the row, from 00)."
        ));
        if exp == "consensus" {
            for (key, fig, xlabel, scale) in [
                (0usize, "loss", "configured loss rate [%]", 100.0),
                (1, "broadcast", "broadcast period [ms]", 1e3),
            ] {
                let pts: Vec<(f64, [Option<f64>; 4])> = points
                    .iter()
                    .filter_map(|(l, bp, ct)| {
                        let x = if key == 0 { *l } else { *bp };
                        x.map(|x| (x * scale, *ct))
                    })
                    .collect();
                let xs: Vec<f64> = pts.iter().map(|p| p.0).collect();
                let ys: Vec<Vec<f64>> = Channel::ALL
                    .into_iter()
                    .map(|c| {
                        pts.iter()
                            .map(|p| p.1[c.index()].unwrap_or(f64::NAN))
                            .collect()
                    })
                    .collect();
                let series: Vec<Series> = Channel::ALL
                    .into_iter()
                    .map(|c| Series::new(c.name(), &xs, &ys[c.index()]).agent(c.index()))
                    .collect();
                plot::line_plot(
                    &dir.join(fig),
                    &format!(
                        "4.1 consensus time per channel against the {}",
                        if key == 0 {
                            "loss rate"
                        } else {
                            "broadcast period"
                        }
                    ),
                    xlabel,
                    "consensus time [s]",
                    &series,
                    true,
                )?;
                report.image(
                    format!("{NAME}/{fig}.png"),
                    format!(
                        "Consensus time per channel (log scale) against the {} (latency 5 ± 2 ms, neighbours model); \
                         a missing point: consensus not reached or the run diverged",
                        if key == 0 { "configured loss rate, 100 Hz broadcast" } else { "broadcast period, no loss" }
                    ),
                );
            }
        }
    }
    report.paragraph(format!("This section's verdicts: {tally}."));
    Ok(tally)
}
