//! Figures of `rotorsync run --plots`, made to stay readable from three
//! agents to 10 000 and more, written under `DIR/plots/`:
//!
//! * `top_view`: x–y scatter of every agent at a few instants (start, middle
//!   and end unless `--plot-times` says otherwise), the leader marked and
//!   labelled, each follower's slot `q_r − ρ_r + ρ_i` as a ghost (a ring, a faint disc
//!   in large teams), the
//!   graph's edges as thin lines with `--plot-edges`;
//! * `snapshot_3d`: the same at the end in 3-D (altitude up);
//! * `spread` (+ `spread.csv`): per channel x, y, h, ψ, the spread
//!   max − min over the team of q − ρ, at every record instant, log scale;
//! * `formation_error` (+ `formation_error.csv`): a histogram of the final
//!   formation errors, one per follower, the 3-D distance
//!   ‖(q_i − q_r) − (ρ_i − ρ_r)‖ over (x, y, altitude) from its slot (the
//!   quantity of the `formation` metric, at the last instant).
//!
//! The reference r is the leader, else the first follower (as for the
//! `formation` metric). Positions come from [`Simulation::states`] and the
//! offsets from [`Simulation::formation_offsets`], so the figures cover every
//! agent whatever the trace selection (also with `--no-trace`).
//!
//! Memory: the spread is O(samples) (four numbers per record instant, never
//! samples × agents); a snapshot is six numbers per agent, kept for the few
//! instants shown. Points shrink and turn translucent as the team grows;
//! beyond [`SVG_MAX_AGENTS`] agents the two scatter figures are written as
//! PNG only (an SVG of 10 000 circles per panel is megabytes that no viewer
//! draws quickly); the spread and the histogram always get both.

use super::plot::{self, FONT, GRID, agent_colour};
use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rotorsync::graph::Digraph;
use rotorsync::scenario::Role;
use rotorsync::sim::TraceSink;
use rotorsync::{Scenario, Simulation};
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Teams above this size get PNG-only scatter figures (see the module doc).
pub const SVG_MAX_AGENTS: usize = 2000;
/// Most instants a top view shows.
pub const MAX_INSTANTS: usize = 9;
/// Side of one top-view panel, in pixels.
const PANEL: u32 = 720;
/// Height of the legend strip under a scatter figure, in pixels.
const LEGEND_H: u32 = 44;
/// Height of a figure's title row, in pixels.
const TITLE_H: u32 = 56;
/// Size of the 3-D snapshot, in pixels.
const VIEW_3D_SIZE: (u32, u32) = (1200, 1000);
/// Size of the histogram, in pixels.
const HISTOGRAM_SIZE: (u32, u32) = (1200, 800);
/// The leader's colour (palette slot 0, as in `reproduce`'s figures).
const LEADER: RGBColor = plot::PALETTE[0];
/// The followers' colour.
const FOLLOWER: RGBColor = plot::PALETTE[1];
/// Agents outside the team (`solo`).
const SOLO: RGBColor = RGBColor(110, 110, 110);
/// Slot rings.
const SLOT: RGBColor = RGBColor(90, 90, 90);

/// What `--plots` asked for.
#[derive(Clone, Debug, Default)]
pub struct PlotOptions {
    /// Instants of the top view [s] (`None`: start, middle and end).
    pub times: Option<Vec<f64>>,
    /// Draw the communication graph's edges.
    pub edges: bool,
}

/// The team's positions and offsets at one instant: per agent `[x, y, h]`
/// (h = altitude, up) and `[ρ_x, ρ_y, ρ_h]`.
#[derive(Clone, Debug)]
struct Snapshot {
    step: usize,
    t: f64,
    pos: Vec<[f64; 3]>,
    rho: Vec<[f64; 3]>,
}

/// What the stepping loop hands over for the plots: call
/// [`SwarmRecorder::observe`] before the first step and whenever the
/// simulation has reached [`SwarmRecorder::next_step`] (or ended).
pub struct SwarmRecorder {
    /// Record period, in steps.
    every: usize,
    /// Steps of the run.
    total: usize,
    /// Agents counted in the spread: leader and followers (all agents when
    /// fewer than two; as the team of the metrics).
    in_team: Vec<bool>,
    times: Vec<f64>,
    spread: Vec<[f64; 4]>,
    last_sample: Option<usize>,
    /// Steps of the top-view instants before the end, sorted.
    plan: Vec<usize>,
    /// Whether the top view shows the final state.
    show_final: bool,
    snapshots: Vec<Snapshot>,
    /// Index into `snapshots` of the final state.
    final_snap: Option<usize>,
}

impl SwarmRecorder {
    /// A recorder for `sc`.
    ///
    /// # Errors
    /// A one-line message naming `--plot-times` for an instant outside
    /// `[0, t_final]` or too many instants.
    pub fn new(sc: &Scenario, opts: &PlotOptions) -> std::result::Result<Self, String> {
        let s = &sc.sim;
        let total = s.steps;
        let (plan, show_final) = match &opts.times {
            None => (vec![0, total / 2], true),
            Some(ts) => {
                if ts.is_empty() || ts.len() > MAX_INSTANTS {
                    return Err(format!(
                        "--plot-times: give 1 to {MAX_INSTANTS} instants, got {}",
                        ts.len()
                    ));
                }
                let mut plan = Vec::new();
                let mut show_final = false;
                for &t in ts {
                    if !(t.is_finite() && t >= 0.0 && t <= s.t_final * (1.0 + 1e-9)) {
                        return Err(format!(
                            "--plot-times: {t} s is outside the run, [0, t_final = {} s]",
                            s.t_final
                        ));
                    }
                    let k = ((t / s.dt).round() as usize).min(total);
                    if k == total {
                        show_final = true;
                    } else {
                        plan.push(k);
                    }
                }
                (plan, show_final)
            }
        };
        let mut plan = plan;
        plan.sort_unstable();
        plan.dedup();
        plan.retain(|&k| k < total);
        let in_team = spread_team(sc);
        Ok(SwarmRecorder {
            every: s.record_every.max(1),
            total,
            in_team,
            times: Vec::new(),
            spread: Vec::new(),
            last_sample: None,
            plan,
            show_final,
            snapshots: Vec::new(),
            final_snap: None,
        })
    }

    /// The next step after `done` at which the recorder wants to look: the
    /// next record instant or top-view instant.
    pub fn next_step(&self, done: usize) -> usize {
        let record = (done / self.every + 1) * self.every;
        let instant = self.plan.iter().copied().find(|&k| k > done);
        instant.map_or(record, |k| k.min(record)).min(self.total)
    }

    /// Samples the spread (at a record instant or the end) and takes a
    /// snapshot (at a top-view instant or the end). O(N), nothing kept per
    /// agent except in snapshots.
    pub fn observe<S: TraceSink>(&mut self, sim: &Simulation<S>) {
        let k = sim.steps_done();
        let done = sim.is_done();
        if (done || k.is_multiple_of(self.every)) && self.last_sample != Some(k) {
            self.sample_spread(sim);
            self.last_sample = Some(k);
        }
        let taken = self.snapshots.last().is_some_and(|s| s.step == k);
        if !taken && (done || self.plan.binary_search(&k).is_ok()) {
            self.snapshots.push(snapshot(sim));
        }
        if done {
            self.final_snap = Some(self.snapshots.len() - 1);
        }
    }

    fn sample_spread<S: TraceSink>(&mut self, sim: &Simulation<S>) {
        self.times.push(sim.time());
        self.spread.push(team_spread(sim, &self.in_team));
    }
}

/// The agents counted in the spread: leader and followers (all agents when
/// fewer than two; as the team of the metrics).
pub fn spread_team(sc: &Scenario) -> Vec<bool> {
    let mut in_team: Vec<bool> = sc.agents.iter().map(|a| a.role != Role::Solo).collect();
    if in_team.iter().filter(|&&b| b).count() < 2 {
        in_team.fill(true);
    }
    in_team
}

/// The spread per channel x, y, h, ψ at the simulation's current time:
/// max − min of q − ρ over the agents of `in_team` (NaN for a channel with a
/// non-finite value). O(N), nothing allocated.
pub fn team_spread<S: TraceSink>(sim: &Simulation<S>, in_team: &[bool]) -> [f64; 4] {
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    let mut finite = [true; 4];
    let agents = sim.states().zip(sim.formation_offsets()).zip(in_team);
    for ((s, rho), _) in agents.filter(|(_, t)| **t) {
        let q = [s[0], s[1], -s[2], s[5]];
        for c in 0..4 {
            let v = q[c] - rho[c];
            finite[c] &= v.is_finite();
            lo[c] = lo[c].min(v);
            hi[c] = hi[c].max(v);
        }
    }
    std::array::from_fn(|c| if finite[c] { hi[c] - lo[c] } else { f64::NAN })
}

fn snapshot<S: TraceSink>(sim: &Simulation<S>) -> Snapshot {
    Snapshot {
        step: sim.steps_done(),
        t: sim.time(),
        pos: sim.states().map(|s| [s[0], s[1], -s[2]]).collect(),
        rho: sim
            .formation_offsets()
            .map(|r| [r[0], r[1], r[2]])
            .collect(),
    }
}

/// Time printed as in `trace.csv` (k·dt without the binary rounding noise).
fn time_text(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

/// "1 agent", "25 agents".
fn agents_text(n: usize) -> String {
    format!("{n} agent{}", if n == 1 { "" } else { "s" })
}

/// The formation's reference agent: the leader, else the first follower.
fn reference(sc: &Scenario) -> Option<usize> {
    sc.leader
        .or_else(|| sc.agents.iter().position(|a| a.role == Role::Follower))
}

/// Followers measured against the reference (every follower but it).
fn followers(sc: &Scenario, r: usize) -> impl Iterator<Item = usize> + '_ {
    (0..sc.agents.len()).filter(move |&i| i != r && sc.agents[i].role == Role::Follower)
}

/// Slot of agent i in a snapshot: q_r − ρ_r + ρ_i.
fn slot(s: &Snapshot, r: usize, i: usize) -> [f64; 3] {
    std::array::from_fn(|c| s.pos[r][c] - s.rho[r][c] + s.rho[i][c])
}

/// Distance of agent i from its slot.
fn slot_error(s: &Snapshot, r: usize, i: usize) -> f64 {
    let g = slot(s, r, i);
    let d: [f64; 3] = std::array::from_fn(|c| s.pos[i][c] - g[c]);
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Bins of the formation-error histogram.
#[derive(Clone, Debug, PartialEq)]
struct Histogram {
    /// Bin edges [m], `counts.len() + 1` of them, from 0.
    edges: Vec<f64>,
    counts: Vec<usize>,
    /// Errors that are not finite (not in any bin).
    non_finite: usize,
}

impl Histogram {
    /// √n bins (5 to 60) over [0, largest error].
    fn of(errors: &[f64]) -> Self {
        let finite: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
        let bins = ((finite.len() as f64).sqrt().ceil() as usize).clamp(5, 60);
        let max = finite.iter().copied().fold(0.0, f64::max);
        let hi = if max > 0.0 { max } else { 1.0 };
        let width = hi / bins as f64;
        let mut counts = vec![0; bins];
        for e in &finite {
            counts[((e / width) as usize).min(bins - 1)] += 1;
        }
        Histogram {
            edges: (0..=bins)
                .map(|k| if k == bins { hi } else { k as f64 * width })
                .collect(),
            counts,
            non_finite: errors.len() - finite.len(),
        }
    }
}

/// Quantile `p` of sorted values (nearest rank).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// Writes every figure and CSV of `rec` under `dir`; returns the files
/// written.
///
/// # Errors
/// A drawing or file error, naming the file.
pub fn write_all(
    dir: &Path,
    sc: &Scenario,
    rec: &SwarmRecorder,
    opts: &PlotOptions,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut files = Vec::new();
    let svg_scatter = sc.agents.len() <= SVG_MAX_AGENTS;
    let both = |stem: &Path, svg: bool| {
        let mut v = vec![plot::with_ext(stem, "png")];
        if svg {
            v.push(plot::with_ext(stem, "svg"));
        }
        v
    };

    // Spread (none in a team of one).
    if sc.agents.len() > 1 {
        let csv = dir.join("spread.csv");
        write_text(&csv, &spread_csv(rec))?;
        files.push(csv);
        let stem = dir.join("spread");
        spread_plot(&stem, sc, rec)?;
        files.extend(both(&stem, true));
    }

    let Some(last) = rec.final_snap.map(|k| &rec.snapshots[k]) else {
        return Err(anyhow!("the run was not observed to its end"));
    };
    let ended_early = last.step < rec.total;

    // Top view: the planned instants reached, then the end.
    let mut shown: Vec<(&Snapshot, String)> = rec
        .snapshots
        .iter()
        .filter(|s| rec.plan.binary_search(&s.step).is_ok())
        .map(|s| (s, format!("t = {} s", time_text(s.t))))
        .collect();
    if rec.show_final || ended_early {
        shown.retain(|(s, _)| s.step != last.step);
        let note = if ended_early {
            "end of run, diverged"
        } else {
            "end"
        };
        shown.push((last, format!("t = {} s ({note})", time_text(last.t))));
    }
    let stem = dir.join("top_view");
    top_view(&stem, sc, &shown, opts.edges, svg_scatter)?;
    files.extend(both(&stem, svg_scatter));

    let stem = dir.join("snapshot_3d");
    view_3d(&stem, sc, last, opts.edges, svg_scatter)?;
    files.extend(both(&stem, svg_scatter));

    // Formation errors, when there is a formation to be in.
    if let Some(r) = reference(sc) {
        let errors: Vec<f64> = followers(sc, r).map(|i| slot_error(last, r, i)).collect();
        if !errors.is_empty() {
            let h = Histogram::of(&errors);
            let csv = dir.join("formation_error.csv");
            write_text(&csv, &histogram_csv(&h))?;
            files.push(csv);
            let stem = dir.join("formation_error");
            histogram_plot(&stem, sc, r, last, &errors, &h)?;
            files.extend(both(&stem, true));
        }
    }
    Ok(files)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}: cannot write", path.display()))
}

fn spread_csv(rec: &SwarmRecorder) -> String {
    let mut s = String::from("t,x,y,altitude,psi\n");
    for (t, v) in rec.times.iter().zip(&rec.spread) {
        let _ = writeln!(s, "{},{},{},{},{}", time_text(*t), v[0], v[1], v[2], v[3]);
    }
    s
}

fn histogram_csv(h: &Histogram) -> String {
    let mut s = String::from("bin_start_m,bin_end_m,count\n");
    for (k, c) in h.counts.iter().enumerate() {
        let _ = writeln!(s, "{},{},{c}", h.edges[k], h.edges[k + 1]);
    }
    if h.non_finite > 0 {
        let _ = writeln!(s, "NaN,NaN,{}", h.non_finite);
    }
    s
}

fn spread_plot(stem: &Path, sc: &Scenario, rec: &SwarmRecorder) -> Result<()> {
    let cols: [Vec<f64>; 4] = std::array::from_fn(|c| rec.spread.iter().map(|v| v[c]).collect());
    let names = ["x [m]", "y [m]", "altitude h [m]", "yaw ψ [rad]"];
    let series: Vec<plot::Series> = (0..4)
        .map(|c| plot::Series::new(names[c], &rec.times, &cols[c]).agent(c))
        .collect();
    let team = rec.in_team.iter().filter(|&&b| b).count();
    plot::line_plot(
        stem,
        &format!(
            "{}: team spread per channel, max − min of q − ρ over {team} agents",
            sc.name
        ),
        "time [s]",
        "spread [m; rad for ψ]",
        &series,
        true,
    )
}

// ---------------------------------------------------------------------------
// Scatter styling

/// Marker radius [px] and opacity of the agents of a team of `n`.
fn marker(n: usize) -> (u32, f64) {
    match n {
        0..=50 => (5, 1.0),
        51..=400 => (3, 0.9),
        401..=3000 => (2, 0.7),
        _ => (1, 0.55),
    }
}

/// Slot marker of a team of `n`: radius [px] and style. Hollow rings up to
/// 400 agents; beyond, faint filled discs (thousands of rings would hide
/// the agents under a grey mesh).
fn slot_marker(n: usize) -> (u32, ShapeStyle) {
    let (radius, _) = marker(n);
    match n {
        0..=50 => (radius + 2, SLOT.mix(0.7).stroke_width(1)),
        51..=400 => (radius + 2, SLOT.mix(0.5).stroke_width(1)),
        401..=3000 => (radius + 1, SLOT.mix(0.22).filled()),
        _ => (radius + 1, SLOT.mix(0.14).filled()),
    }
}

/// The graph in force at time t (the last one switched on by then).
fn graph_at(sc: &Scenario, t: f64) -> Option<&Digraph> {
    sc.graphs
        .iter()
        .rev()
        .find(|(ts, _)| *ts <= t + 1e-12)
        .or(sc.graphs.first())
        .map(|(_, g)| g)
}

/// Line style of a graph of `edges` edges: fainter as they multiply.
fn edge_style(edges: usize) -> ShapeStyle {
    let alpha = (150.0 / edges.max(1) as f64).clamp(0.02, 0.45);
    BLACK.mix(alpha).stroke_width(1)
}

/// Range of the finite values, padded by 6 % (plot's rule for constants).
fn range_of(values: impl Iterator<Item = f64>) -> Range<f64> {
    plot::padded_range(values, 0.06, false)
}

/// `r` widened about its centre to at least `span`.
fn min_span(r: Range<f64>, span: f64) -> Range<f64> {
    if r.end - r.start >= span {
        return r;
    }
    let c = 0.5 * (r.start + r.end);
    c - 0.5 * span..c + 0.5 * span
}

/// Widens the shorter of two ranges so that one metre is as long on both
/// axes of a `w`×`h` pixel plot area.
fn equal_aspect(x: Range<f64>, y: Range<f64>, (w, h): (u32, u32)) -> (Range<f64>, Range<f64>) {
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    let per_px = ((x.end - x.start) / w).max((y.end - y.start) / h);
    let (cx, cy) = (0.5 * (x.start + x.end), 0.5 * (y.start + y.end));
    let (hx, hy) = (0.5 * per_px * w, 0.5 * per_px * h);
    (cx - hx..cx + hx, cy - hy..cy + hy)
}

/// A backend-independent drawing: one method generic over the backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Writes `<stem>.png` (and `<stem>.svg` with `svg`) of `fig`.
fn write_figure(stem: &Path, size: (u32, u32), svg: bool, fig: &impl Figure) -> Result<()> {
    plot::ensure_fonts()?;
    let png_path = plot::with_ext(stem, "png");
    {
        let png = BitMapBackend::new(&png_path, size).into_drawing_area();
        fig.draw(&png)?;
        png.present()
            .map_err(plot::plot_err)
            .with_context(|| format!("cannot write {}", png_path.display()))?;
    }
    let svg_path = plot::with_ext(stem, "svg");
    if !svg {
        // Not one left over from an earlier, smaller run into the same folder.
        match std::fs::remove_file(&svg_path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("cannot remove {}", svg_path.display()));
            }
            _ => {}
        }
    } else {
        let svg = SVGBackend::new(&svg_path, size).into_drawing_area();
        fig.draw(&svg)?;
        svg.present()
            .map_err(plot::plot_err)
            .with_context(|| format!("cannot write {}", svg_path.display()))?;
    }
    Ok(())
}

/// One legend entry of a scatter figure's legend strip.
enum Key {
    Dot(RGBColor, f64),
    Slot(ShapeStyle),
    Leader,
    Line,
}

/// Draws `entries` left to right, centred in `area`.
fn legend_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Key, String)],
) -> Result<()> {
    let font = (FONT, 18).into_font().color(&BLACK);
    let left = font.pos(Pos::new(HPos::Left, VPos::Center));
    let widths: Vec<i32> = entries
        .iter()
        .map(|(_, s)| 40 + 10 * s.chars().count() as i32 + 30)
        .collect();
    let (w, h) = area.dim_in_pixel();
    let mut x = (w as i32 - widths.iter().sum::<i32>()).max(0) / 2;
    let y = h as i32 / 2;
    for ((key, text), width) in entries.iter().zip(widths) {
        let c = (x + 14, y);
        match key {
            Key::Dot(colour, alpha) => area.draw(&Circle::new(c, 5, colour.mix(*alpha).filled())),
            Key::Slot(style) => area.draw(&Circle::new(c, 6, *style)),
            Key::Leader => area
                .draw(&Circle::new(c, 9, LEADER.filled()))
                .and_then(|_| area.draw(&Circle::new(c, 9, BLACK.stroke_width(2)))),
            Key::Line => area.draw(&PathElement::new(
                vec![(x, y), (x + 28, y)],
                BLACK.mix(0.5).stroke_width(1),
            )),
        }
        .map_err(plot::plot_err)?;
        area.draw(&Text::new(text.clone(), (x + 36, y), left.clone()))
            .map_err(plot::plot_err)?;
        x += width;
    }
    Ok(())
}

/// The legend of both scatter figures.
fn legend_entries(sc: &Scenario, r: Option<usize>, edges: bool) -> Vec<(Key, String)> {
    let n = sc.agents.len();
    let count = |role: Role| sc.agents.iter().filter(|a| a.role == role).count();
    let (_, alpha) = marker(n);
    let mut v = Vec::new();
    if let Some(l) = sc.leader {
        v.push((Key::Leader, format!("leader {}", sc.agents[l].id)));
    }
    let f = count(Role::Follower);
    if f > 0 {
        v.push((Key::Dot(FOLLOWER, alpha), format!("followers ({f})")));
    }
    let s = count(Role::Solo);
    if s > 0 {
        v.push((Key::Dot(SOLO, alpha), format!("solo ({s})")));
    }
    if let Some(r) = r.filter(|_| f > 0) {
        let name = &sc.agents[r].id;
        let (_, style) = slot_marker(n);
        let style = if style.filled {
            SLOT.mix(0.45).filled()
        } else {
            style
        };
        v.push((Key::Slot(style), format!("slots q_{name} − ρ_{name} + ρ_i")));
    }
    if edges && !sc.graphs.is_empty() {
        v.push((Key::Line, "graph edges".into()));
    }
    v
}

fn agent_colour_of(sc: &Scenario, i: usize) -> RGBColor {
    match sc.agents[i].role {
        Role::Leader => LEADER,
        Role::Follower => FOLLOWER,
        Role::Solo => SOLO,
    }
}

// ---------------------------------------------------------------------------
// Top view

struct TopView<'a> {
    sc: &'a Scenario,
    title: String,
    panels: &'a [(&'a Snapshot, String)],
    columns: usize,
    edges: bool,
}

fn top_view(
    stem: &Path,
    sc: &Scenario,
    panels: &[(&Snapshot, String)],
    edges: bool,
    svg: bool,
) -> Result<()> {
    let columns = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(columns).max(1) as u32;
    let size = (PANEL * columns as u32, TITLE_H + PANEL * rows + LEGEND_H);
    let fig = TopView {
        sc,
        title: format!("{}: top view, {}", sc.name, agents_text(sc.agents.len())),
        panels,
        columns,
        edges,
    };
    write_figure(stem, size, svg, &fig)
}

impl Figure for TopView<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        plot::fill_white(root)?;
        let (_, h) = root.dim_in_pixel();
        let (top, legend) = root.split_vertically(h - LEGEND_H);
        let body = top
            .margin(10, 0, 0, 0)
            .titled(&self.title, plot::title_font())
            .map_err(plot::plot_err)?;
        let rows = self.panels.len().div_ceil(self.columns).max(1);
        let r = reference(self.sc);
        for (area, (snap, caption)) in body
            .split_evenly((rows, self.columns))
            .iter()
            .zip(self.panels)
        {
            self.panel(area, snap, caption, r)?;
        }
        legend_strip(&legend, &legend_entries(self.sc, r, self.edges))
    }
}

impl TopView<'_> {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        snap: &Snapshot,
        caption: &str,
        r: Option<usize>,
    ) -> Result<()> {
        let sc = self.sc;
        let slots: Vec<[f64; 3]> = match r {
            Some(r) => followers(sc, r).map(|i| slot(snap, r, i)).collect(),
            None => Vec::new(),
        };
        let pts = || snap.pos.iter().chain(&slots);
        let xr = range_of(pts().map(|p| p[0]));
        let yr = range_of(pts().map(|p| p[1]));
        let (margin, x_area, y_area) = (14u32, 58u32, 84u32);
        let area = area.titled(caption, (FONT, 22)).map_err(plot::plot_err)?;
        let (w, h) = area.dim_in_pixel();
        let plot_px = (
            w.saturating_sub(2 * margin + y_area),
            h.saturating_sub(2 * margin + x_area),
        );
        let (xr, yr) = equal_aspect(xr, yr, plot_px);
        let mut chart = ChartBuilder::on(&area)
            .margin(margin)
            .x_label_area_size(x_area)
            .y_label_area_size(y_area)
            .build_cartesian_2d::<RangedCoordf64, RangedCoordf64>(
                xr.clone().into(),
                yr.clone().into(),
            )
            .map_err(plot::plot_err)?;
        let (fx, fy) = (
            plot::tick_formatter(&xr, false),
            plot::tick_formatter(&yr, false),
        );
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .x_labels(7)
            .y_labels(7)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 19))
            .bold_line_style(GRID)
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK.mix(0.8))
            .draw()
            .map_err(plot::plot_err)?;

        let xy = |p: &[f64; 3]| (p[0], p[1]);
        let ok = |p: &[f64; 3]| p[0].is_finite() && p[1].is_finite();
        draw_team(&mut chart, sc, snap, &slots, self.edges, xy, ok)?;
        Ok(())
    }
}

/// The team on a chart, 2-D or 3-D (`at` maps a position `[x, y, h]` to
/// the chart's coordinates; agents where `ok` is false are left out):
/// graph edges (with `edges`), formation slots, followers, the leader
/// marked and labelled.
fn draw_team<DB, CT, C>(
    chart: &mut ChartContext<'_, DB, CT>,
    sc: &Scenario,
    snap: &Snapshot,
    slots: &[[f64; 3]],
    edges: bool,
    at: impl Fn(&[f64; 3]) -> C,
    ok: impl Fn(&[f64; 3]) -> bool,
) -> Result<()>
where
    DB: DrawingBackend,
    CT: CoordTranslate<From = C>,
    C: Clone + 'static,
{
    let n = sc.agents.len();
    if edges && let Some(g) = graph_at(sc, snap.t) {
        let style = edge_style(g.edge_count());
        chart
            .draw_series(
                g.edges()
                    .filter(|&(j, i, _)| ok(&snap.pos[j]) && ok(&snap.pos[i]))
                    .map(|(j, i, _)| {
                        PathElement::new(vec![at(&snap.pos[j]), at(&snap.pos[i])], style)
                    }),
            )
            .map_err(plot::plot_err)?;
    }
    let (radius, alpha) = marker(n);
    let (slot_r, ring) = slot_marker(n);
    chart
        .draw_series(
            slots
                .iter()
                .filter(|p| ok(p))
                .map(|p| Circle::new(at(p), slot_r, ring)),
        )
        .map_err(plot::plot_err)?;
    chart
        .draw_series(
            (0..n)
                .filter(|&i| Some(i) != sc.leader && ok(&snap.pos[i]))
                .map(|i| {
                    let c = agent_colour_of(sc, i).mix(alpha).filled();
                    Circle::new(at(&snap.pos[i]), radius, c)
                }),
        )
        .map_err(plot::plot_err)?;
    if let Some(l) = sc.leader.filter(|&l| ok(&snap.pos[l])) {
        let label = (FONT, 18).into_font().color(&BLACK);
        chart
            .draw_series(std::iter::once(
                EmptyElement::at(at(&snap.pos[l]))
                    + Circle::new((0, 0), 9, LEADER.filled())
                    + Circle::new((0, 0), 9, BLACK.stroke_width(2))
                    + Text::new(sc.agents[l].id.clone(), (11, -24), label),
            ))
            .map_err(plot::plot_err)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// 3-D snapshot

struct View3d<'a> {
    sc: &'a Scenario,
    snap: &'a Snapshot,
    edges: bool,
}

fn view_3d(stem: &Path, sc: &Scenario, snap: &Snapshot, edges: bool, svg: bool) -> Result<()> {
    write_figure(stem, VIEW_3D_SIZE, svg, &View3d { sc, snap, edges })
}

impl Figure for View3d<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (sc, snap) = (self.sc, self.snap);
        let n = sc.agents.len();
        plot::fill_white(root)?;
        let (_, h) = root.dim_in_pixel();
        let (main, legend) = root.split_vertically(h - LEGEND_H);
        let r = reference(sc);
        let slots: Vec<[f64; 3]> = match r {
            Some(r) => followers(sc, r).map(|i| slot(snap, r, i)).collect(),
            None => Vec::new(),
        };
        let finite = |p: &[f64; 3]| p.iter().all(|v| v.is_finite());
        // plotters' axes (x, altitude, −y): see `plot::trajectories_3d`.
        let p3 = |p: &[f64; 3]| (p[0], p[2], -p[1]);
        let pts = || snap.pos.iter().chain(&slots).filter(|p| finite(p));
        let xr = range_of(pts().map(|p| p[0]));
        let nr = range_of(pts().map(|p| -p[1]));
        let half = 0.5 * (xr.end - xr.start).max(nr.end - nr.start);
        let (cx, cn) = (0.5 * (xr.start + xr.end), 0.5 * (nr.start + nr.end));
        let (xr, nr) = (cx - half..cx + half, cn - half..cn + half);
        // At least a fifth of the horizontal span (and 1 m) in altitude: a
        // flat team is drawn flat, not its millimetre ripples blown up.
        let ar = min_span(range_of(pts().map(|p| p[2])), (0.2 * 2.0 * half).max(1.0));
        let title = format!(
            "{}: {} at t = {} s",
            sc.name,
            agents_text(n),
            time_text(snap.t)
        );
        let mut chart = plot::chart_3d(&main, &title, xr.clone(), ar.clone(), nr.clone())?;
        draw_team(&mut chart, sc, snap, &slots, self.edges, p3, finite)?;
        plot::draw_axis_titles(&main, &chart, (&xr, &ar, &nr))?;
        legend_strip(&legend, &legend_entries(sc, r, self.edges))
    }
}

// ---------------------------------------------------------------------------
// Histogram

struct HistogramFigure<'a> {
    title: String,
    h: &'a Histogram,
    notes: Vec<String>,
}

fn histogram_plot(
    stem: &Path,
    sc: &Scenario,
    r: usize,
    snap: &Snapshot,
    errors: &[f64],
    h: &Histogram,
) -> Result<()> {
    let mut sorted: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let fmt = |v: f64| {
        if v == 0.0 || !v.is_finite() || !(1e-3..1e4).contains(&v.abs()) {
            format!("{v:.3e}").replace("e-", "e−")
        } else {
            let decimals = (3 - v.abs().log10().floor() as i32).max(0) as usize;
            format!("{v:.decimals$}")
        }
    };
    let mut notes = vec![
        format!("{} followers", errors.len()),
        format!("median {} m", fmt(quantile(&sorted, 0.5))),
        format!("95 % {} m", fmt(quantile(&sorted, 0.95))),
        format!("max {} m", fmt(quantile(&sorted, 1.0))),
    ];
    if h.non_finite > 0 {
        notes.push(format!("{} not finite", h.non_finite));
    }
    let id = &sc.agents[r].id;
    let fig = HistogramFigure {
        title: format!(
            "{}: formation error at t = {} s, ‖(q_i − q_{id}) − (ρ_i − ρ_{id})‖ in (x, y, h)",
            sc.name,
            time_text(snap.t)
        ),
        h,
        notes,
    };
    write_figure(stem, HISTOGRAM_SIZE, true, &fig)
}

impl Figure for HistogramFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        plot::fill_white(root)?;
        let h = self.h;
        let hi = *h.edges.last().unwrap_or(&1.0);
        let most = h.counts.iter().copied().max().unwrap_or(0).max(1);
        let xr = 0.0..hi * 1.02;
        let yr = 0.0..most as f64 * 1.08;
        let body = root
            .margin(8, 0, 0, 0)
            .titled(&self.title, (FONT, 24))
            .map_err(plot::plot_err)?;
        let body = body
            .titled(
                &self.notes.join("    "),
                (FONT, 18).into_font().color(&BLACK.mix(0.75)),
            )
            .map_err(plot::plot_err)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .margin_right(28)
            .x_label_area_size(62)
            .y_label_area_size(92)
            .build_cartesian_2d::<RangedCoordf64, RangedCoordf64>(
                xr.clone().into(),
                yr.clone().into(),
            )
            .map_err(plot::plot_err)?;
        let fx = plot::tick_formatter(&xr, false);
        let fy = |v: &f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{}", v.round())
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .x_desc("distance from the slot [m]")
            .y_desc("followers")
            .x_labels(9)
            .y_labels((most + 1).min(8))
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, 17))
            .axis_desc_style((FONT, 20))
            .bold_line_style(GRID)
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK.mix(0.8))
            .draw()
            .map_err(plot::plot_err)?;
        let bars = h.counts.iter().enumerate().filter(|(_, c)| **c > 0);
        chart
            .draw_series(bars.clone().map(|(k, &c)| {
                Rectangle::new(
                    [(h.edges[k], 0.0), (h.edges[k + 1], c as f64)],
                    agent_colour(1).mix(0.75).filled(),
                )
            }))
            .map_err(plot::plot_err)?;
        chart
            .draw_series(bars.map(|(k, &c)| {
                Rectangle::new(
                    [(h.edges[k], 0.0), (h.edges[k + 1], c as f64)],
                    BLACK.mix(0.6).stroke_width(1),
                )
            }))
            .map_err(plot::plot_err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_counts_every_finite_error_once() {
        let e = [0.0, 0.5, 1.0, 1.0, 0.25, f64::NAN, 0.75];
        let h = Histogram::of(&e);
        assert_eq!(h.counts.len(), 5);
        assert_eq!(h.edges.len(), 6);
        assert_eq!(h.counts.iter().sum::<usize>(), 6);
        assert_eq!(h.non_finite, 1);
        assert_eq!(h.edges[0], 0.0);
        assert_eq!(*h.edges.last().unwrap(), 1.0);
        // The largest value falls in the last bin, 0 in the first.
        assert_eq!(h.counts[4], 2);
        assert_eq!(h.counts[0], 1);
        let h = Histogram::of(&[0.0; 10_000]);
        assert_eq!(h.counts.len(), 60);
        assert_eq!(h.counts[0], 10_000);
    }

    #[test]
    fn equal_aspect_gives_one_scale() {
        let (x, y) = equal_aspect(0.0..10.0, 0.0..1.0, (500, 250));
        let (sx, sy) = ((x.end - x.start) / 500.0, (y.end - y.start) / 250.0);
        assert!((sx - sy).abs() < 1e-12 && (x.end - x.start - 10.0).abs() < 1e-12);
        assert!((0.5 * (y.start + y.end) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn quantiles_by_nearest_rank() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 2.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
