//! `rotorsync check`: validate, describe, analyse the graph and predict the
//! consensus modes from the linearised laws.
//!
//! Up to [`SUMMARY_ABOVE`] agents (and with `--full` up to [`FULL_MAX`]) it
//! prints everything: every agent and edge, the dense Laplacian, every
//! eigenvalue and the predicted mode of each. Above, it prints a summary
//! computed without dense matrices ([`summarize`]): counts, in-degree range,
//! reachability, the slowest mode λ_min
//! ([`rotorsync::graph::Digraph::reduced_laplacian_slowest_mode`]) and the
//! Gershgorin bound on the fastest, with the predicted modes of both.

use super::load_scenario;
use crate::error::{CliError, CliResult};
use rotorsync::Channel;
use rotorsync::graph::delay::{
    Analysis, DelayMargin, DelayMarginError, GraphDelayMargins, NeighboursMargins,
    NeighboursMethod, SampledMargin, follower_channel_models, graph_delay_margins,
    neighbours::SWEEP_MAX_FOLLOWERS,
};
use rotorsync::graph::{Complex64, Digraph, ModeModel, ModePrediction, SlowestOptions};
use rotorsync::scenario::{AgentSpec, Role, Scenario};
use std::fmt::Write;
use std::path::Path;

/// Above this many agents, `check` prints a summary instead of every agent,
/// edge, Laplacian row and eigenvalue: 60 rows of 60 columns are about the
/// widest Laplacian a terminal shows, and the dense Schur decomposition is
/// still instantaneous. Every shipped scenario is below it.
pub const SUMMARY_ABOVE: usize = 60;

/// Largest scenario `check --full` accepts: the dense analysis holds N×N
/// matrices (200 MB at 5 000 agents) and its Schur decomposition is O(N³)
/// (minutes at this size).
pub const FULL_MAX: usize = 5000;

/// Agents listed one per line in a summary (the first ones in file order).
const AGENTS_SHOWN: usize = 5;

/// Ids listed in a summary line (roots, unreachable agents).
const IDS_SHOWN: usize = 10;

/// Prints what would run: everything up to [`SUMMARY_ABOVE`] agents or with
/// `full`, a summary above. `full` beyond [`FULL_MAX`] agents is an input
/// error.
pub fn check(path: &Path, full: bool) -> CliResult {
    let sc = load_scenario(path)?;
    let n = sc.agents.len();
    if full && n > FULL_MAX {
        return Err(CliError::Input(format!(
            "{}: check --full: {n} agents is beyond the limit of {FULL_MAX} for the dense analysis \
             (N×N Laplacian, Schur decomposition); without --full, check prints the summary",
            path.display()
        )));
    }
    if full || n <= SUMMARY_ABOVE {
        print!("{}", describe(&sc));
    } else {
        print!("{}", summarize(&sc));
    }
    Ok(())
}

fn fmt_complex(z: &Complex64) -> String {
    if z.im.abs() < 1e-12 {
        format!("{:.4}", z.re)
    } else {
        format!("{:.4}{:+.4}i", z.re, z.im)
    }
}

/// The first lines of both forms: validity, description, time base.
fn header(s_: &mut String, sc: &Scenario) {
    let _ = writeln!(s_, "scenario `{}` is valid", sc.name);
    if !sc.description.is_empty() {
        let _ = writeln!(s_, "  {}", sc.description);
    }
    let _ = writeln!(
        s_,
        "time: dt = {} s, t_final = {} s, {} steps, control every {} step(s), trace every {} step(s), integrator {:?}",
        sc.sim.dt,
        sc.sim.t_final,
        sc.sim.steps,
        sc.sim.control_every,
        sc.sim.record_every,
        sc.sim.integrator
    );
}

fn role_name(r: Role) -> String {
    format!("{r:?}").to_lowercase()
}

/// One agent's line of the `agents:` list.
fn agent_line(s_: &mut String, a: &AgentSpec) {
    let nonzero: Vec<String> = rotorsync::model::STATE_NAMES
        .iter()
        .zip(a.initial)
        .filter(|(_, v)| *v != 0.0)
        .map(|(n, v)| format!("{n}={v}"))
        .collect();
    let _ = writeln!(
        s_,
        "  {:<8} {:<9} {:<32} m={} initial [{}]{}",
        a.id,
        role_name(a.role),
        a.controller.kind(),
        a.vehicle.m,
        nonzero.join(", "),
        if a.disturbances.is_empty() {
            String::new()
        } else {
            format!(", {} disturbance(s)", a.disturbances.len())
        }
    );
}

/// A consensus channel: its name, linear model and mode polynomial.
type ChannelModel = (&'static str, ModeModel, &'static str);

/// The linearised consensus channels for the first follower's gains and
/// vehicle ([`follower_channel_models`]). `None` without a follower.
fn mode_models(sc: &Scenario) -> Option<(&AgentSpec, [ChannelModel; 4])> {
    let (i, m) = follower_channel_models(sc)?;
    let poly = |c: Channel| match c {
        Channel::X => "s² + k_x s + K_x λ",
        Channel::Y => "s² + k_y s + K_y λ",
        Channel::Altitude => "s² + (K_z2 λ/m) s + K_z1 λ/m",
        Channel::Psi => "s² + (K_ψ2 λ/I_zz) s + K_ψ1 λ/I_zz",
    };
    Some((
        &sc.agents[i],
        Channel::ALL.map(|c| (c.name(), m[c], poly(c))),
    ))
}

/// One predicted mode: λ (as given), its roots, decay and settling time.
fn mode_line(s_: &mut String, lambda: &str, p: &ModePrediction, extra: &str) {
    let _ = writeln!(
        s_,
        "      λ = {:<10} roots {:<22} {:<22} decay {:.3}/s, 2% settling ≈ {:.2} s{}{extra}",
        lambda,
        fmt_complex(&p.roots[0]),
        fmt_complex(&p.roots[1]),
        p.decay_rate,
        p.settling_time_2pct,
        if p.is_stable() { "" } else { "  UNSTABLE" }
    );
}

fn ramp_lag_line(s_: &mut String, k_x: f64, big_k_x: f64) {
    let _ = writeln!(
        s_,
        "    ramp lag for slope v (x): k_x·v/K_x = {:.4}·v",
        rotorsync::graph::ramp_lag(k_x, big_k_x, 1.0)
    );
}

/// A human-readable description of a validated scenario: every agent, every
/// edge, the dense Laplacian, every eigenvalue and its predicted modes.
pub fn describe(sc: &Scenario) -> String {
    let mut s = String::new();
    let s_ = &mut s;
    header(s_, sc);
    let _ = writeln!(s_, "agents:");
    for a in &sc.agents {
        agent_line(s_, a);
    }
    for (k, (t, g)) in sc.graphs.iter().enumerate() {
        let _ = writeln!(s_, "graph from t = {t} s: {} edge(s)", g.edge_count());
        for (from, to, w) in g.edges() {
            let _ = writeln!(
                s_,
                "  {} -> {} (weight {w})",
                sc.agents[from].id, sc.agents[to].id
            );
        }
        let l = g.laplacian();
        let _ = writeln!(
            s_,
            "  Laplacian L = Δ − A (Eq. 8), rows = what each agent receives:"
        );
        for i in 0..l.nrows() {
            let row: Vec<String> = (0..l.ncols())
                .map(|j| format!("{:6.2}", l[(i, j)]))
                .collect();
            let _ = writeln!(s_, "    {:<8} [{}]", sc.agents[i].id, row.join(" "));
        }
        match g.laplacian_eigenvalues() {
            Ok(ev) => {
                let _ = writeln!(
                    s_,
                    "  eig(L) = {{{}}}",
                    ev.iter().map(fmt_complex).collect::<Vec<_>>().join(", ")
                );
            }
            Err(e) => {
                let _ = writeln!(s_, "  eig(L): {e}");
            }
        }
        let lambdas = match sc.leader {
            Some(l) => {
                let _ = writeln!(
                    s_,
                    "  every follower is reachable from the leader `{}` (directed spanning tree)",
                    sc.agents[l].id
                );
                g.reduced_laplacian_eigenvalues(l)
            }
            None => {
                let roots: Vec<&str> = g
                    .spanning_tree_roots()
                    .iter()
                    .map(|&i| sc.agents[i].id.as_str())
                    .collect();
                let _ = writeln!(
                    s_,
                    "  leaderless; spanning-tree roots: {}",
                    roots.join(", ")
                );
                g.laplacian_eigenvalues()
                    .map(|v| v.into_iter().filter(|z| z.norm() > 1e-9).collect())
            }
        };
        let Ok(lambdas) = lambdas else { continue };
        let _ = writeln!(
            s_,
            "  followers' eigenvalues λ = {{{}}}",
            lambdas
                .iter()
                .map(fmt_complex)
                .collect::<Vec<_>>()
                .join(", ")
        );
        // Linear prediction for the first follower's gains and vehicle.
        if let Some((f, models)) = mode_models(sc) {
            let _ = writeln!(
                s_,
                "  linear prediction of the consensus modes (gains of `{}`):",
                f.id
            );
            for (name, m, poly) in models {
                let _ = writeln!(s_, "    {name:<8} roots of {poly}:");
                for p in m.predict(&lambdas) {
                    mode_line(s_, &fmt_complex(&p.lambda), &p, "");
                }
            }
            ramp_lag_line(s_, models[0].1.a, models[0].1.c);
            margin_lines(s_, sc, k, Analysis::Dense);
        }
    }
    s
}

/// A real number for a summary: 4 decimals, or 4 significant digits in
/// scientific notation when it is very small or large.
fn fmt_real(x: f64) -> String {
    if x != 0.0 && (x.abs() < 1e-2 || x.abs() >= 1e5) {
        format!("{x:.4e}")
    } else {
        format!("{x:.4}")
    }
}

/// The first [`IDS_SHOWN`] ids, then how many more.
fn some_ids(sc: &Scenario, agents: &[usize]) -> String {
    let shown: Vec<&str> = agents
        .iter()
        .take(IDS_SHOWN)
        .map(|&i| sc.agents[i].id.as_str())
        .collect();
    let more = agents.len().saturating_sub(IDS_SHOWN);
    let mut out = shown.join(", ");
    if more > 0 {
        let _ = write!(out, " and {more} more");
    }
    out
}

/// Counts by first appearance: `name × count` joined by commas.
fn counts(items: impl Iterator<Item = String>) -> String {
    let mut seen: Vec<(String, usize)> = Vec::new();
    for it in items {
        match seen.iter_mut().find(|(k, _)| *k == it) {
            Some((_, c)) => *c += 1,
            None => seen.push((it, 1)),
        }
    }
    seen.iter()
        .map(|(k, c)| format!("{k} × {c}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The summary of a large scenario, computed in O(N + E) memory without
/// dense matrices: counts by role and controller, the first agents, and per
/// graph of the schedule the edge count, in-degree range, roots,
/// reachability, components, the slowest mode λ_min and the Gershgorin
/// bound on the fastest, with their predicted modes per channel.
pub fn summarize(sc: &Scenario) -> String {
    let mut s = String::new();
    let s_ = &mut s;
    header(s_, sc);
    let n = sc.agents.len();
    let disturbed = sc.agents.iter().filter(|a| !a.disturbances.is_empty());
    let (d_agents, d_total) = disturbed.fold((0, 0), |(a, t), x| (a + 1, t + x.disturbances.len()));
    let _ = writeln!(
        s_,
        "agents: {n}; roles: {}; controllers: {}{}",
        counts(sc.agents.iter().map(|a| role_name(a.role))),
        counts(sc.agents.iter().map(|a| a.controller.kind().to_string())),
        if d_total > 0 {
            format!("; {d_total} disturbance(s) on {d_agents} agent(s)")
        } else {
            String::new()
        }
    );
    for a in sc.agents.iter().take(AGENTS_SHOWN) {
        agent_line(s_, a);
    }
    if n > AGENTS_SHOWN {
        let _ = writeln!(
            s_,
            "  … and {} more (summary above {SUMMARY_ABOVE} agents; `check --full` lists every agent)",
            n - AGENTS_SHOWN
        );
    }
    let followers: Vec<usize> = (0..n)
        .filter(|&i| sc.agents[i].role == Role::Follower)
        .collect();
    for (k, (t, g)) in sc.graphs.iter().enumerate() {
        let _ = writeln!(
            s_,
            "graph from t = {t} s: {} edge(s) (`check --full` lists them, the Laplacian and every eigenvalue)",
            g.edge_count()
        );
        graph_summary(s_, sc, k, g, &followers);
    }
    s
}

/// One graph of the schedule, summarised.
fn graph_summary(s_: &mut String, sc: &Scenario, k: usize, g: &Digraph, followers: &[usize]) {
    let over: Vec<usize> = if followers.is_empty() {
        (0..g.len()).collect()
    } else {
        followers.to_vec()
    };
    let (mut c_lo, mut c_hi, mut w_lo, mut w_hi) = (usize::MAX, 0, f64::INFINITY, 0.0f64);
    for &i in &over {
        let c = g.in_slice(i).len();
        let w = g.in_degree_of(i);
        (c_lo, c_hi, w_lo, w_hi) = (c_lo.min(c), c_hi.max(c), w_lo.min(w), w_hi.max(w));
    }
    if !over.is_empty() {
        let _ = writeln!(
            s_,
            "  in-degree of the {}: {c_lo} to {c_hi} edge(s), weighted {} to {}",
            if followers.is_empty() {
                "agents"
            } else {
                "followers"
            },
            fmt_real(w_lo),
            fmt_real(w_hi)
        );
    }
    let (comp, count) = g.strongly_connected_components();
    let mut sizes = vec![0usize; count];
    comp.iter().for_each(|&c| sizes[c] += 1);
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let _ = writeln!(
        s_,
        "  strongly connected components: {count} (largest {largest} agent(s))"
    );
    let opts = SlowestOptions::default();
    let block = match sc.leader {
        Some(l) => {
            let missing: Vec<usize> = g
                .unreachable_from(l)
                .into_iter()
                .filter(|&i| sc.agents[i].role == Role::Follower)
                .collect();
            if missing.is_empty() {
                let _ = writeln!(
                    s_,
                    "  root: the leader `{}`; every follower is reachable from it (directed spanning tree)",
                    sc.agents[l].id
                );
            } else {
                let _ = writeln!(
                    s_,
                    "  root: the leader `{}`; follower(s) {} do not hear from it",
                    sc.agents[l].id,
                    some_ids(sc, &missing)
                );
            }
            "least eigenvalue of the followers' block of L"
        }
        None => {
            let roots = g.spanning_tree_roots();
            let _ = writeln!(
                s_,
                "  leaderless; spanning-tree roots: {}",
                if roots.is_empty() {
                    "none".to_string()
                } else {
                    some_ids(sc, &roots)
                }
            );
            "least nonzero eigenvalue of L"
        }
    };
    let slowest = g.slowest_consensus_mode(sc.leader, &opts);
    let bound = g.gershgorin_bound(sc.leader).unwrap_or(f64::NAN);
    let mode = match slowest {
        Ok(m) => {
            let _ = writeln!(
                s_,
                "  slowest mode λ_min = {} ({block}; in [{}, {}], {} iteration(s), relative residual {:.1e}, from a component of {} agent(s))",
                fmt_real(m.lambda),
                fmt_real(m.enclosure.0),
                fmt_real(m.enclosure.1),
                m.iterations,
                m.relative_residual,
                m.component_size
            );
            Some(m.lambda)
        }
        Err(e) => {
            let _ = writeln!(
                s_,
                "  slowest mode: not computed at this size: {e} (`check --full` gives every eigenvalue up to {FULL_MAX} agents)"
            );
            None
        }
    };
    let _ = writeln!(
        s_,
        "  fastest mode: |λ| ≤ {} (Gershgorin bound of {})",
        fmt_real(bound),
        if sc.leader.is_some() {
            "the followers' block"
        } else {
            "L"
        }
    );
    let Some((f, models)) = mode_models(sc) else {
        return;
    };
    let _ = writeln!(
        s_,
        "  linear prediction of the slowest and fastest modes (gains of `{}`; λ_min has the least real \
         part, though a complex λ of a directed graph can give a slower x/y mode):",
        f.id
    );
    for (name, m, poly) in models {
        let _ = writeln!(s_, "    {name:<8} roots of {poly}:");
        if let Some(l) = mode {
            let p = m.predict_one(Complex64::new(l, 0.0));
            mode_line(s_, &fmt_real(l), &p, "  (λ_min)");
        }
        if bound.is_finite() && bound > 0.0 {
            // s² + p s + q with p = a + bλ, q = cλ: damping ratio p/(2√q).
            let zeta = (m.a + m.b * bound) / (2.0 * (m.c * bound).sqrt());
            let p = m.predict_one(Complex64::new(bound, 0.0));
            mode_line(
                s_,
                &fmt_real(bound),
                &p,
                &format!("  (at the bound, as a real λ: damping ratio {zeta:.3})"),
            );
        }
    }
    ramp_lag_line(s_, models[0].1.a, models[0].1.c);
    margin_lines(s_, sc, k, Analysis::Sparse);
}

/// A duration in s or ms, 5 significant digits.
pub(super) fn fmt_duration(t: f64) -> String {
    if !t.is_finite() {
        "∞".to_string()
    } else if t >= 1.0 || t == 0.0 {
        format!("{t:.4} s")
    } else {
        format!("{:.4} ms", t * 1e3)
    }
}

/// A uniform (continuous-time) margin: `τ* = …` with the crossing, or why none.
fn fmt_margin(m: &DelayMargin, sign: &str) -> String {
    match *m {
        DelayMargin::UnstableWithoutDelay => "τ* = 0 (not stable even without delay)".to_string(),
        DelayMargin::Finite { tau, omega } => {
            format!("τ* {sign} {} (ω = {omega:.4} rad/s)", fmt_duration(tau))
        }
        DelayMargin::Unbounded => "any delay".to_string(),
    }
}

/// A sampled margin: whole periods tolerated and the first that is not.
fn fmt_sampled(m: &SampledMargin, sign: &str) -> String {
    match *m {
        SampledMargin::UnstableWithoutDelay => "not stable even without delay".to_string(),
        SampledMargin::Periods { periods: 0, period } => {
            format!("{sign}0 periods (unstable at 1 = {})", fmt_duration(period))
        }
        SampledMargin::Periods { periods, period } => format!(
            "{sign}{periods} period(s) = {} (unstable at {} = {})",
            fmt_duration(periods as f64 * period),
            periods + 1,
            fmt_duration((periods + 1) as f64 * period)
        ),
        SampledMargin::Unbounded => "any number of periods".to_string(),
    }
}

/// The neighbours model's figures.
fn fmt_neighbours(n: &NeighboursMargins) -> String {
    let or_undecided = |v: Option<String>| v.unwrap_or_else(|| "not decided".to_string());
    let both = format!(
        "{}, sampled {}",
        or_undecided(n.continuous.as_ref().map(|m| fmt_margin(m, "="))),
        or_undecided(n.sampled.as_ref().map(|m| fmt_sampled(m, "")))
    );
    match &n.method {
        NeighboursMethod::NotComputed(why) => format!("not computed ({why})"),
        NeighboursMethod::Sweep => both,
        NeighboursMethod::SmallGain => format!(
            "{both} (small-gain test; the sweep runs up to {SWEEP_MAX_FOLLOWERS} followers)"
        ),
    }
}

/// The delay margins of graph `k` of the schedule, per channel, and the
/// binding channel ([`graph_delay_margins`]).
fn margin_lines(s_: &mut String, sc: &Scenario, k: usize, analysis: Analysis) {
    let m: GraphDelayMargins = match graph_delay_margins(sc, k, analysis) {
        Ok(m) => m,
        Err(DelayMarginError::NoFollower) => return,
        Err(e) => {
            let _ = writeln!(s_, "  delay margins: not computed: {e}");
            return;
        }
    };
    let region = m.region.as_ref().map_or(String::new(), |(lambda_min, r)| {
        format!(
            "; every eigenvalue lies in |λ − {}| ≤ {}, |λ| ≤ {}: margins over it are lower bounds, \
             those at λ_min = {} (a mode) upper bounds",
            fmt_real(r.centre),
            fmt_real(r.radius),
            fmt_real(r.modulus),
            fmt_real(*lambda_min)
        )
    });
    let _ = writeln!(
        s_,
        "  delay margins (gains of `{}`; uniform: the whole consensus term delayed by τ, own damping not; \
         neighbours: own state current, neighbours' delayed; sampled: the control held over T = {} s, \
         delays of whole periods; the hold alone acts as about T/2 of delay{region}):",
        sc.agents[m.follower].id, m.period
    );
    let bound = m.region.is_some();
    for (c, ch) in m.channels.iter() {
        let line = if bound {
            let (u, s) = ch
                .at_slowest
                .expect("sparse margins have the slowest mode's");
            let unstable = |l: &Complex64| {
                format!(
                    "no bound (λ = {} of the region is not stable even without delay)",
                    fmt_complex(l)
                )
            };
            let uniform = match ch.uniform {
                DelayMargin::UnstableWithoutDelay => unstable(&ch.uniform_lambda),
                ref m => format!(
                    "{} over the region (at λ = {})",
                    fmt_margin(m, "≥"),
                    fmt_complex(&ch.uniform_lambda)
                ),
            };
            let sampled = match ch.sampled {
                SampledMargin::UnstableWithoutDelay => unstable(&ch.sampled_lambda),
                ref m => format!(
                    "{} over the region (at λ = {})",
                    fmt_sampled(m, "≥ "),
                    fmt_complex(&ch.sampled_lambda)
                ),
            };
            format!(
                "uniform {uniform}, {} at λ_min; sampled {sampled}, {} at λ_min",
                fmt_margin(&u, "="),
                fmt_sampled(&s, "")
            )
        } else {
            format!(
                "uniform {} at λ = {}, sampled {}",
                fmt_margin(&ch.uniform, "="),
                fmt_complex(&ch.uniform_lambda),
                fmt_sampled(&ch.sampled, "")
            )
        };
        let _ = writeln!(
            s_,
            "    {:<8} {line}; neighbours {}",
            c.name(),
            fmt_neighbours(&ch.neighbours)
        );
    }
    let (b, bs) = (m.binding(), m.binding_sampled());
    let tau = match m.channels[b].uniform {
        DelayMargin::Finite { tau, .. } => {
            format!("τ* {} {}", if bound { "≥" } else { "=" }, fmt_duration(tau))
        }
        ref other => fmt_margin(other, ""),
    };
    let also = if bs == b {
        String::new()
    } else {
        format!("; least sampled margin: {bs}")
    };
    let unbounded: Vec<&str> = m
        .channels
        .iter()
        .filter(|(_, c)| c.uniform == DelayMargin::UnstableWithoutDelay)
        .map(|(c, _)| c.name())
        .collect();
    if bound && !unbounded.is_empty() {
        // A region that reaches unstable λ bounds nothing: say which.
        let _ = writeln!(
            s_,
            "    binding channel: not decided by the bounds ({} without a bound; `check --full` gives the \
             exact margins up to {FULL_MAX} agents)",
            unbounded.join(", ")
        );
        return;
    }
    let _ = writeln!(
        s_,
        "    binding channel{}: {b} (uniform {tau}; sampled {}){also}",
        if bound { " (by the bounds)" } else { "" },
        fmt_sampled(&m.channels[b].sampled, if bound { "≥ " } else { "" }),
    );
    if sc.network.is_some() {
        network_lines(s_, sc, &m);
    }
}

/// The file's `[network]` set beside the margins: the ages of information
/// its links can give, against the sampled margin of the delay model in
/// force.
fn network_lines(s_: &mut String, sc: &Scenario, m: &GraphDelayMargins) {
    let Some(net) = &sc.network else { return };
    let t = m.period;
    let whole = |x: f64| (x / t - 1e-9).ceil().max(0.0) as u64;
    // Over the links of this graph's receivers (and the loopback links of
    // the uniform model): the least and the largest age of what is used,
    // in control periods: latency rounded up to control instants, plus up
    // to a broadcast period less one and the jitter for the largest.
    let (mut lo, mut hi) = (u64::MAX, 0u64);
    let mut loss = 0.0f64;
    let mut edges = 0usize;
    let mut widen = |from: usize, lat: &rotorsync::network::Latency| {
        let a = &net.agents[from];
        lo = lo.min(whole(lat.min()));
        hi = hi.max(whole(lat.max() + a.jitter) + a.period - 1);
    };
    let g = sc
        .graphs
        .iter()
        .find(|(from, _)| *from == m.from)
        .map(|(_, g)| g);
    for l in &net.links {
        if g.is_some_and(|g| g.weight(l.to, l.from) != 0.0) {
            widen(l.from, &l.latency);
            loss = loss.max(l.loss.stationary_rate());
            edges += 1;
        }
    }
    let uniform = net.delay_model == rotorsync::network::DelayModel::Uniform;
    if uniform {
        for i in 0..sc.agents.len() {
            widen(i, &net.self_latency);
        }
    }
    if edges == 0 {
        return;
    }
    let name = if uniform { "uniform" } else { "neighbours" };
    let _ = writeln!(
        s_,
        "  network: delay model `{name}`; the information used is {} to {} control period(s) old ({} to {}; \
         latency rounded up to control instants, plus the broadcast period and jitter); loss up to {:.1} % per link",
        lo,
        hi,
        fmt_duration(lo as f64 * t),
        fmt_duration(hi as f64 * t),
        100.0 * loss
    );
    // The binding channel of the model in force, sampled.
    let tolerated = |c: &rotorsync::graph::delay::ChannelDelayMargins| -> Option<f64> {
        if uniform {
            Some(c.sampled.key())
        } else {
            c.neighbours.sampled.map(|s| s.key())
        }
    };
    let least = Channel::ALL
        .into_iter()
        .filter_map(|c| tolerated(&m.channels[c]).map(|k| (c, k)))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let verdict = match least {
        None => "not predicted (the margins of this model are not decided here)".to_string(),
        Some((_, k)) if k.is_infinite() => {
            "within the margin: every channel tolerates any number of periods of constant delay"
                .to_string()
        }
        Some((c, k)) if (hi as f64) <= k => format!(
            "within the margin: {c} tolerates {k} period(s) of constant delay, the oldest information is {hi}"
        ),
        Some((c, k)) if (lo as f64) > k => format!(
            "beyond the margin: {c} tolerates {k} period(s) of constant delay, the newest information is already \
             {lo} (expect divergence)"
        ),
        Some((c, k)) => format!(
            "straddles the margin: {c} tolerates {k} period(s) of constant delay, the information is {lo} to {hi} \
             old (a varying delay: the constant-delay margin does not decide)"
        ),
    };
    let triggered = net.agents.iter().any(|a| a.trigger.is_some());
    let caveat = match (loss > 0.0, triggered) {
        (false, false) => "",
        (true, false) => " (ages without losses: each lost message leaves an older one held)",
        (false, true) => {
            " (ages of periodic broadcasting: a trigger that withholds broadcasts leaves older ones held)"
        }
        (true, true) => {
            " (ages without losses and of periodic broadcasting: both leave older messages held)"
        }
    };
    let _ = writeln!(s_, "    predicted under `{name}`: {verdict}{caveat}");
}
