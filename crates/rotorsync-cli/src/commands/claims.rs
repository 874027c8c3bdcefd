//! The claims `rotorsync reproduce` checks, as data: each experiment declares
//! a list of [`ClaimDecl`] — the words of the claim, the [`Quantity`]
//! measured, the [`Agents`] it is measured on (by role in the scenario, never
//! by id) and what the paper says about it ([`Expect`]: a bound, or a printed
//! value with the documented reason why it may not be matched). One function
//! per quantity kind measures it ([`measure`]); one function turns the
//! measurement into a [`Verdict`] ([`judge`]).

use crate::output::RunResult;
use crate::output::report::Verdict;
use rotorsync::control::ConsensusGains;
use rotorsync::graph::{ModeModel, ramp_lag};
use rotorsync::scenario::{ControllerSpec, Role};
use rotorsync::sim::trace::{Trace, settled_after};
use rotorsync::{Channel, Scenario};

/// The agents a claim is measured on, by their role in the scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Agents {
    /// Leader and followers, as the team metrics (consensus, OPI) see them.
    Team,
    /// The leader.
    Leader,
    /// Every follower.
    Followers,
    /// One follower, by its position among the followers in the scenario's
    /// order (0 is the paper's "follower 1").
    Follower(usize),
}

/// What a claim measures. Each kind is measured by one function of
/// [`measure`]; the numbers it yields are what [`Expect`] judges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Quantity {
    /// The run reaches t_f without diverging (Remark 1). Value: 0, or NaN
    /// when it diverged.
    Completes,
    /// The consensus time of a channel over the team [s] (∞ if never).
    ConsensusTime(Channel),
    /// A translational channel's consensus time divided by the time the
    /// slowest mode of the linear analysis (smallest λ of the followers'
    /// Laplacian block, Eq. 26) needs to shrink the initial spread to the
    /// consensus tolerance: below 1, that mode is not what the run shows.
    SlowestModeRatio(Channel),
    /// Earliest time from which the agents' formation error stays at or
    /// below `tol` [m] (value in s, ∞ if never).
    FormationSettled {
        /// Tolerance [m].
        tol: f64,
    },
    /// As [`Quantity::FormationSettled`], with the tolerance the predicted
    /// steady lag behind a ramp of `slope` in x and y (k·v/K, linear
    /// analysis) plus `margin` [m].
    FormationSettledBehindRamp {
        /// Ramp slope [m/s].
        slope: f64,
        /// Margin above the predicted lag [m].
        margin: f64,
    },
    /// The agents' formation error at time `t` [m].
    FormationErrorAt(f64),
    /// The agents' formation error at t_f [m].
    FinalFormationError,
    /// The largest formation error after time `t` [m].
    FormationPeakAfter(f64),
    /// The largest formation error after `after` less the predicted steady
    /// lag behind a ramp of `slope` [m].
    FormationPeakAboveRampLag {
        /// Start of the window [s].
        after: f64,
        /// Ramp slope [m/s].
        slope: f64,
    },
    /// The largest |deviation| of the agents from their targets in a
    /// channel over the whole run [m].
    LargestDeviation(Channel),
    /// The largest steady lag at t_f of the agents behind a ramp of `slope`
    /// in a translational channel, as a relative error against the linear
    /// prediction k·v/K.
    RampLagError {
        /// x or y.
        channel: Channel,
        /// Ramp slope [m/s].
        slope: f64,
    },
    /// Time after `at` [s] until the agent's channel is back within `tol` of
    /// its reference for good (∞ if never).
    Recovery {
        /// The channel.
        channel: Channel,
        /// Instant of the disturbance [s].
        at: f64,
        /// Tolerance [m or rad].
        tol: f64,
    },
    /// The largest angle [°] after `after` between the agent's offset from
    /// the leader and `offset` rotated by the leader's polar angle θ_L.
    SlotBearing {
        /// The formation offset `[ρ_x, ρ_y]` before rotation.
        offset: [f64; 2],
        /// Start of the window [s].
        after: f64,
    },
    /// The OPI of Eq. (33).
    Opi,
    /// The IAE of a channel for each pair (L−F1, L−F2, F1−F2).
    Iae(Channel),
}

/// What the paper says about a quantity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Expect {
    /// Holds when every value is below the bound.
    Below(f64),
    /// Holds when every value is at most the bound.
    AtMost(f64),
    /// Holds when every value is finite (reached before t_f).
    Reached,
    /// The paper prints these values: the claim holds when every measured
    /// value is within `rel` (relative) of its printed one, and otherwise
    /// differs, for the documented reason `why`. A value that is not finite
    /// fails.
    Printed {
        /// The printed values, one per measured value.
        values: &'static [f64],
        /// Relative tolerance of a match.
        rel: f64,
        /// Why the printed values are not matched (documented).
        why: &'static str,
    },
}

/// One claim of one experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClaimDecl {
    /// The claim in words; `{paper}` is replaced by the bound or the printed
    /// values of `expect`.
    pub text: &'static str,
    /// What is measured.
    pub quantity: Quantity,
    /// On which agents.
    pub agents: Agents,
    /// What the paper says.
    pub expect: Expect,
}

/// A claim declaration (a `const fn`, for the experiments' tables).
pub const fn claim(
    text: &'static str,
    quantity: Quantity,
    agents: Agents,
    expect: Expect,
) -> ClaimDecl {
    ClaimDecl {
        text,
        quantity,
        agents,
        expect,
    }
}

/// Every experiment's first claim: the run completes on the nonlinear model.
pub const COMPLETES: ClaimDecl = claim(
    "runs on the full nonlinear model (Remark 1)",
    Quantity::Completes,
    Agents::Team,
    Expect::Reached,
);

/// A finished experiment.
pub struct Done {
    /// The scenario.
    pub sc: Scenario,
    /// Outcome and metrics.
    pub res: RunResult,
    /// The trace.
    pub trace: Trace,
}

/// A measurement: the numbers judged and the text shown.
struct Measured {
    values: Vec<f64>,
    text: String,
}

fn measured(values: Vec<f64>, text: String) -> Measured {
    Measured { values, text }
}

/// One row of a claims table.
pub struct Claim {
    /// The claim in words.
    pub claim: String,
    /// What rotorsync measured.
    pub measured: String,
    /// The verdict.
    pub verdict: Verdict,
}

impl ClaimDecl {
    /// The claim's words with `{paper}` filled in.
    pub fn words(&self) -> String {
        let paper = match self.expect {
            Expect::Below(b) | Expect::AtMost(b) => format!("{b}"),
            Expect::Reached => String::new(),
            Expect::Printed { values, .. } => values
                .iter()
                .map(|v| format!("{v}"))
                .collect::<Vec<_>>()
                .join(" / "),
        };
        self.text.replace("{paper}", &paper)
    }

    /// Measures and judges the claim on a finished run.
    pub fn check(&self, d: &Done) -> Claim {
        let m = measure(self.quantity, self.agents, d);
        let mut verdict = judge(self.expect, &m.values);
        let mut text = m.text;
        if let Expect::Printed { values, .. } = self.expect
            && values.len() == m.values.len()
        {
            let ratios: Vec<f64> = m.values.iter().zip(values).map(|(a, b)| a / b).collect();
            let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            text = if values.len() == 1 {
                format!("{text}; {} × the printed value", ratio(lo))
            } else {
                format!("{text}; {}–{} × the printed values", ratio(lo), ratio(hi))
            };
        }
        // A claim about a run that diverged does not hold, whatever the
        // truncated trace shows.
        if let Some(f) = &d.res.outcome.failure
            && self.quantity != Quantity::Completes
        {
            verdict = Verdict::Fails;
            text = format!("{text} (the run diverged: {f})");
        }
        Claim {
            claim: self.words(),
            measured: text,
            verdict,
        }
    }
}

/// The verdict of `expect` on measured `values`.
pub fn judge(expect: Expect, values: &[f64]) -> Verdict {
    let all = |f: &dyn Fn(f64) -> bool| !values.is_empty() && values.iter().all(|&v| f(v));
    match expect {
        Expect::Below(b) => Verdict::of(all(&|v| v < b)),
        Expect::AtMost(b) => Verdict::of(all(&|v| v <= b)),
        Expect::Reached => Verdict::of(all(&f64::is_finite)),
        Expect::Printed {
            values: printed,
            rel,
            why,
        } => {
            if values.len() != printed.len() || !all(&f64::is_finite) {
                Verdict::Fails
            } else if values
                .iter()
                .zip(printed)
                .all(|(m, p)| (m - p).abs() <= rel * p.abs())
            {
                Verdict::Holds
            } else {
                Verdict::Differs(why.to_string())
            }
        }
    }
}

// ---------------------------------------------------------------- helpers

/// A ratio with two significant digits down to 0.001.
fn ratio(r: f64) -> String {
    if r >= 0.095 {
        format!("{r:.2}")
    } else {
        format!("{r:.3}")
    }
}

fn fmt_time(t: Option<f64>) -> String {
    t.map_or("never".to_string(), |t| format!("{t:.3} s"))
}

/// Index of the first sample at or after `t` (the last one if none).
pub fn index_at(times: &[f64], t: f64) -> usize {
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

/// Indices of the agents selected by role.
fn select(sc: &Scenario, agents: Agents) -> Vec<usize> {
    let with = |r: Role| -> Vec<usize> {
        sc.agents
            .iter()
            .enumerate()
            .filter(|(_, a)| a.role == r)
            .map(|(i, _)| i)
            .collect()
    };
    match agents {
        Agents::Team => sc
            .agents
            .iter()
            .enumerate()
            .filter(|(_, a)| a.role != Role::Solo)
            .map(|(i, _)| i)
            .collect(),
        Agents::Leader => with(Role::Leader),
        Agents::Followers => with(Role::Follower),
        Agents::Follower(k) => with(Role::Follower)
            .into_iter()
            .nth(k)
            .into_iter()
            .collect(),
    }
}

fn ids(sc: &Scenario, agents: Agents) -> Vec<&str> {
    select(sc, agents)
        .into_iter()
        .map(|i| sc.agents[i].id.as_str())
        .collect()
}

fn leader_id(sc: &Scenario) -> Option<&str> {
    ids(sc, Agents::Leader).first().copied()
}

/// The consensus gains of the first follower among `agents` (or of any
/// follower), Table 7 when there is none.
fn gains_of(sc: &Scenario, agents: Agents) -> ConsensusGains {
    select(sc, agents)
        .into_iter()
        .chain(select(sc, Agents::Followers))
        .find_map(|i| match &sc.agents[i].controller {
            ControllerSpec::Follower(f) => Some(f.gains),
            _ => None,
        })
        .unwrap_or_default()
}

/// The predicted steady lag (x, y) behind a ramp of `slope`.
fn ramp_lags(g: &ConsensusGains, slope: f64) -> (f64, f64) {
    (ramp_lag(g.k_x, g.K_x, slope), ramp_lag(g.k_y, g.K_y, slope))
}

/// `q − target` per sample for an agent (the leader's target is its
/// reference, a follower's its consensus target).
fn target_deviation(tr: &Trace, id: &str, c: Channel) -> Vec<f64> {
    let q = tr.column(&format!("{id}.{}", c.name())).unwrap_or_default();
    let r = tr
        .column(&format!("{id}.{}", c.reference_column()))
        .unwrap_or_default();
    q.iter()
        .zip(&r)
        .map(|(a, b)| if b.is_nan() { *a } else { a - b })
        .collect()
}

fn inf_if_none(t: Option<f64>) -> f64 {
    t.unwrap_or(f64::INFINITY)
}

// -------------------------------------------------------------- measuring

/// Measures `q` on `agents` of a finished run: one function per kind.
fn measure(q: Quantity, agents: Agents, d: &Done) -> Measured {
    match q {
        Quantity::Completes => completes(d),
        Quantity::ConsensusTime(c) => consensus_time(d, c),
        Quantity::SlowestModeRatio(c) => slowest_mode_ratio(d, agents, c),
        Quantity::FormationSettled { tol } => formation_settled(d, agents, tol, None),
        Quantity::FormationSettledBehindRamp { slope, margin } => {
            let (lx, ly) = ramp_lags(&gains_of(&d.sc, agents), slope);
            let lag = lx.hypot(ly);
            formation_settled(d, agents, lag + margin, Some((lag, margin)))
        }
        Quantity::FormationErrorAt(t) => formation_error_at(d, agents, t),
        Quantity::FinalFormationError => final_formation_error(d, agents),
        Quantity::FormationPeakAfter(t) => formation_peak(d, agents, t, None),
        Quantity::FormationPeakAboveRampLag { after, slope } => {
            let (lx, ly) = ramp_lags(&gains_of(&d.sc, agents), slope);
            formation_peak(d, agents, after, Some(lx.hypot(ly)))
        }
        Quantity::LargestDeviation(c) => largest_deviation(d, agents, c),
        Quantity::RampLagError { channel, slope } => ramp_lag_error(d, agents, channel, slope),
        Quantity::Recovery { channel, at, tol } => recovery(d, agents, channel, at, tol),
        Quantity::SlotBearing { offset, after } => slot_bearing(d, agents, offset, after),
        Quantity::Opi => opi(d),
        Quantity::Iae(c) => iae(d, c),
    }
}

fn completes(d: &Done) -> Measured {
    match &d.res.outcome.failure {
        None => measured(vec![0.0], format!("reached t_f = {} s", d.sc.sim.t_final)),
        Some(f) => measured(vec![f64::NAN], f.to_string()),
    }
}

fn consensus_time(d: &Done, c: Channel) -> Measured {
    let m = d.res.outcome.metrics.consensus_of(c);
    let t = m.and_then(|m| m.time);
    let how = if matches!(c, Channel::X | Channel::Y) {
        " (5 % of initial spread)"
    } else {
        ""
    };
    measured(
        vec![inf_if_none(t)],
        format!("consensus time {}{how}", fmt_time(t)),
    )
}

fn slowest_mode_ratio(d: &Done, agents: Agents, c: Channel) -> Measured {
    let g = gains_of(&d.sc, agents);
    let (k, big_k) = match c {
        Channel::Y => (g.k_y, g.K_y),
        _ => (g.k_x, g.K_x),
    };
    let Some(m) = d.res.outcome.metrics.consensus_of(c) else {
        return measured(vec![f64::NAN], "no team metrics".into());
    };
    let lams =
        d.sc.leader
            .zip(d.sc.graphs.first())
            .and_then(|(l, (_, g))| g.reduced_laplacian_eigenvalues(l).ok())
            .unwrap_or_default();
    let pred = ModeModel::translational(k, big_k).predict(&lams);
    // Time for e^{−σt} to shrink the initial spread to the tolerance.
    let shrink = (m.initial_spread / m.tolerance).ln().max(0.0);
    let modes: Vec<String> = pred
        .iter()
        .map(|p| {
            format!(
                "λ = {:.0} alone ≈ {:.1} s (root {})",
                p.lambda.re,
                shrink / p.decay_rate,
                format!("{:.2}", p.roots[0].re).replace('-', "−")
            )
        })
        .collect();
    let slowest = pred
        .iter()
        .map(|p| shrink / p.decay_rate)
        .fold(f64::NAN, f64::max);
    let t = inf_if_none(m.time);
    measured(
        vec![t / slowest],
        format!(
            "{c} consensus at {}; linear analysis, time to the same tolerance: {}",
            fmt_time(m.time),
            modes.join("; ")
        ),
    )
}

fn formation_error(d: &Done, agents: Agents) -> Vec<f64> {
    d.trace.formation_error(&ids(&d.sc, agents))
}

fn formation_settled(d: &Done, agents: Agents, tol: f64, lag: Option<(f64, f64)>) -> Measured {
    let t = d.trace.times();
    // Within the tolerance at the last sample only is not "formed and kept".
    let formed = settled_after(&t, &formation_error(d, agents), tol)
        .filter(|s| t.len() < 2 || Some(s) != t.last());
    let what = match lag {
        None => format!("{tol} m"),
        Some((lag, margin)) => format!(
            "{tol:.4} m (the predicted ramp lag {lag:.4} m + {} cm)",
            margin * 100.0
        ),
    };
    measured(
        vec![inf_if_none(formed)],
        format!("formation error ≤ {what} from t = {} on", fmt_time(formed)),
    )
}

fn formation_error_at(d: &Done, agents: Agents, at: f64) -> Measured {
    let t = d.trace.times();
    let e = formation_error(d, agents)
        .get(index_at(&t, at))
        .copied()
        .unwrap_or(f64::NAN);
    measured(
        vec![e],
        format!("formation error at t = {at:.1} s: {e:.4} m"),
    )
}

fn final_formation_error(d: &Done, agents: Agents) -> Measured {
    let e = formation_error(d, agents)
        .last()
        .copied()
        .unwrap_or(f64::NAN);
    measured(vec![e], format!("formation error at t_f: {e:.4} m"))
}

fn formation_peak(d: &Done, agents: Agents, after: f64, lag: Option<f64>) -> Measured {
    let t = d.trace.times();
    let e = formation_error(d, agents);
    let peak = max_after(&t, &e, after);
    match lag {
        None => measured(
            vec![peak],
            format!("largest formation error after t = {after} s: {peak:.4} m"),
        ),
        Some(lag) => measured(
            vec![peak - lag],
            format!(
                "largest formation error after t = {after} s: {peak:.4} m, {:.4} m above the predicted ramp lag {lag:.4} m",
                peak - lag
            ),
        ),
    }
}

fn largest_deviation(d: &Done, agents: Agents, c: Channel) -> Measured {
    let (mut worst, mut last) = (0.0_f64, 0.0_f64);
    for id in ids(&d.sc, agents) {
        let dev = target_deviation(&d.trace, id, c);
        worst = dev.iter().fold(worst, |w, v| w.max(v.abs()));
        last = last.max(dev.last().copied().unwrap_or(f64::NAN).abs());
    }
    let mm = if c == Channel::Psi { 1.0 } else { 1e3 };
    let unit = if c == Channel::Psi { "rad" } else { "mm" };
    let note = if c == Channel::Altitude {
        " (thrust without gravity feed-forward sags by m·g/(K_z1·ℓᵢᵢ))"
    } else {
        ""
    };
    measured(
        vec![worst],
        format!(
            "largest {c} error over the run {:.2} {unit}, at t_f {:.2} {unit}{note}",
            worst * mm,
            last * mm
        ),
    )
}

fn ramp_lag_error(d: &Done, agents: Agents, c: Channel, slope: f64) -> Measured {
    let (lx, ly) = ramp_lags(&gains_of(&d.sc, agents), slope);
    let pred = if c == Channel::Y { ly } else { lx };
    let lag = ids(&d.sc, agents)
        .into_iter()
        .map(|id| {
            -target_deviation(&d.trace, id, c)
                .last()
                .copied()
                .unwrap_or(f64::NAN)
        })
        .fold(0.0, f64::max);
    let k = if c == Channel::Y {
        "k_y·v/K_y"
    } else {
        "k_x·v/K_x"
    };
    measured(
        vec![(lag - pred).abs() / pred],
        format!("{c} lag at t_f: {lag:.4} m; prediction {k} = {pred:.4} m"),
    )
}

fn recovery(d: &Done, agents: Agents, c: Channel, at: f64, tol: f64) -> Measured {
    let t = d.trace.times();
    let k = index_at(&t, at);
    let (mut peak, mut back) = (0.0_f64, Some(at));
    let who = ids(&d.sc, agents);
    for id in &who {
        let dev: Vec<f64> = target_deviation(&d.trace, id, c)
            .iter()
            .map(|v| v.abs())
            .collect();
        if dev.len() < t.len() {
            back = None;
            continue;
        }
        peak = peak.max(max_after(&t[k..], &dev[k..], at));
        back = back
            .zip(settled_after(&t[k..], &dev[k..], tol))
            .map(|(a, b)| a.max(b));
    }
    let whose = match agents {
        Agents::Leader => "the leader's".to_string(),
        Agents::Followers => "the followers'".to_string(),
        Agents::Follower(k) => format!("follower {}'s", k + 1),
        Agents::Team => "the team's".to_string(),
    };
    let unit = if c == Channel::Psi { "rad" } else { "m" };
    measured(
        vec![back.map_or(f64::INFINITY, |b| b - at)],
        format!(
            "after t = {at} s {whose} {c} leaves its reference by at most {peak:.3} {unit} and is back within {tol} {unit} for good {}",
            back.map_or("never".into(), |b| format!("{:.2} s later", b - at))
        ),
    )
}

fn slot_bearing(d: &Done, agents: Agents, offset: [f64; 2], after: f64) -> Measured {
    let (Some(l), Some(f)) = (leader_id(&d.sc), ids(&d.sc, agents).first().copied()) else {
        return measured(vec![f64::NAN], "no leader or no such follower".into());
    };
    let tr = &d.trace;
    let t = tr.times();
    let col = |id: &str, q: &str| tr.column(&format!("{id}.{q}")).unwrap_or_default();
    let (lx, ly, fx, fy) = (col(l, "x"), col(l, "y"), col(f, "x"), col(f, "y"));
    let mut worst: f64 = 0.0;
    for k in index_at(&t, after)..t.len().min(lx.len()).min(fx.len()) {
        let th = ly[k].atan2(lx[k]);
        let want = offset[1].atan2(offset[0]) + th;
        let got = (fy[k] - ly[k]).atan2(fx[k] - lx[k]);
        let mut dth = (got - want).rem_euclid(std::f64::consts::TAU);
        if dth > std::f64::consts::PI {
            dth -= std::f64::consts::TAU;
        }
        worst = worst.max(dth.abs());
    }
    let who = match agents {
        Agents::Follower(k) => format!("follower {}", k + 1),
        _ => f.to_string(),
    };
    measured(
        vec![worst.to_degrees()],
        format!(
            "largest heading error of {who}'s slot after t = {after} s: {:.2}°",
            worst.to_degrees()
        ),
    )
}

fn opi(d: &Done) -> Measured {
    let opi = d.res.outcome.metrics.opi.unwrap_or(f64::NAN);
    measured(
        vec![opi],
        format!("OPI = {opi:.6} with the same gains (lower is better)"),
    )
}

fn iae(d: &Done, c: Channel) -> Measured {
    let v: Vec<f64> = d
        .res
        .outcome
        .metrics
        .iae_table()
        .iter()
        .map(|r| r[c.index()])
        .collect();
    let cells: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
    measured(v, format!("IAE L−F1 / L−F2 / F1−F2: {}", cells.join(" / ")))
}

#[cfg(test)]
mod tests {
    use super::*;

    const PRINTED: Expect = Expect::Printed {
        values: &[1.0, 2.0],
        rel: 0.05,
        why: "documented",
    };

    #[test]
    fn bounds_and_printed_values_are_judged() {
        assert_eq!(judge(Expect::Below(4.0), &[3.9]), Verdict::Holds);
        assert_eq!(judge(Expect::Below(4.0), &[4.0]), Verdict::Fails);
        assert_eq!(judge(Expect::AtMost(4.0), &[4.0]), Verdict::Holds);
        assert_eq!(judge(Expect::Below(4.0), &[f64::NAN]), Verdict::Fails);
        assert_eq!(judge(Expect::Below(4.0), &[]), Verdict::Fails);
        assert_eq!(judge(Expect::Reached, &[12.0]), Verdict::Holds);
        assert_eq!(judge(Expect::Reached, &[f64::INFINITY]), Verdict::Fails);
        assert_eq!(judge(PRINTED, &[1.04, 1.95]), Verdict::Holds);
        assert_eq!(
            judge(PRINTED, &[0.5, 2.0]),
            Verdict::Differs("documented".into())
        );
        assert_eq!(judge(PRINTED, &[1.0, f64::NAN]), Verdict::Fails);
        assert_eq!(judge(PRINTED, &[1.0]), Verdict::Fails);
    }

    #[test]
    fn words_quote_the_paper() {
        let c = ClaimDecl {
            text: "x in less than {paper} s",
            quantity: Quantity::ConsensusTime(Channel::X),
            agents: Agents::Team,
            expect: Expect::Below(4.0),
        };
        assert_eq!(c.words(), "x in less than 4 s");
        let c = ClaimDecl {
            text: "IAE {paper}",
            expect: PRINTED,
            ..c
        };
        assert_eq!(c.words(), "IAE 1 / 2");
    }
}
