//! `scene.json`: what a replay (`rotorsync view`) needs besides the trace,
//! written by `run` beside it: the agents' ids and roles, the leader, the
//! communication graphs with their switching times, and the team's spread
//! per channel at every trace row. O(N + E + rows); nothing per row and
//! agent (the positions are the trace's).

use super::swarm_plot::{spread_team, team_spread};
use crate::error::{CliError, CliResult};
use rotorsync::scenario::Role;
use rotorsync::sim::TraceSink;
use rotorsync::{Scenario, Simulation};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the `scene.json` layout.
pub const SCENE_FORMAT: u32 = 1;

/// The contents of `scene.json` (docs/viewer.md).
#[derive(Debug, Serialize, Deserialize)]
pub struct SceneFile {
    /// Layout version ([`SCENE_FORMAT`]).
    pub format: u32,
    /// Scenario name.
    pub scenario: String,
    /// Agent ids, in scenario order.
    pub agents: Vec<String>,
    /// Role of each agent: `leader`, `follower` or `solo`.
    pub roles: Vec<Role>,
    /// Index of the leader.
    pub leader: Option<usize>,
    /// Communication graphs, in switching order.
    pub graphs: Vec<SceneGraph>,
    /// The spread per channel at each trace row (absent without a trace).
    pub spread: Option<SceneSpread>,
}

/// One communication graph.
#[derive(Debug, Serialize, Deserialize)]
pub struct SceneGraph {
    /// Time it takes over [s].
    pub t: f64,
    /// Edges `[j, i]`: agent i receives from agent j.
    pub edges: Vec<[usize; 2]>,
}

/// The team's spread per channel, max − min over the team of q − ρ (as
/// `plots/spread.csv`), sampled at the trace's rows.
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct SceneSpread {
    /// Times [s] (as the trace prints them).
    pub t: Vec<f64>,
    /// x [m] (`null`: not finite).
    pub x: Vec<Option<f64>>,
    /// y [m].
    pub y: Vec<Option<f64>>,
    /// Altitude h [m].
    pub h: Vec<Option<f64>>,
    /// Heading ψ [rad].
    pub psi: Vec<Option<f64>>,
}

impl SceneFile {
    /// The scene of `sc`, with no spread yet.
    pub fn of(sc: &Scenario) -> Self {
        SceneFile {
            format: SCENE_FORMAT,
            scenario: sc.name.clone(),
            agents: sc.agents.iter().map(|a| a.id.clone()).collect(),
            roles: sc.agents.iter().map(|a| a.role).collect(),
            leader: sc.leader,
            graphs: sc
                .graphs
                .iter()
                .map(|(t, g)| SceneGraph {
                    t: *t,
                    edges: g.edges().map(|(j, i, _)| [j, i]).collect(),
                })
                .collect(),
            spread: None,
        }
    }

    /// Writes compact JSON to `path` (streamed).
    pub fn write(&self, path: &Path) -> CliResult {
        use std::io::Write as _;
        let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
        let f = std::fs::File::create(path).map_err(io)?;
        let mut w = std::io::BufWriter::new(f);
        serde_json::to_writer(&mut w, self)
            .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
        writeln!(w).map_err(io)?;
        w.flush().map_err(io)
    }

    /// Reads `path`; errors name it and say why.
    pub fn read(path: &Path) -> CliResult<Self> {
        let text = super::super::commands::read_text(path)?;
        let scene: SceneFile = serde_json::from_str(&text)
            .map_err(|e| CliError::Input(format!("{}: not a scene file: {e}", path.display())))?;
        if scene.format != SCENE_FORMAT {
            return Err(CliError::Input(format!(
                "{}: format: {} is not a layout this version reads (expected {SCENE_FORMAT})",
                path.display(),
                scene.format
            )));
        }
        let n = scene.agents.len();
        if scene.roles.len() != n {
            return Err(CliError::Input(format!(
                "{}: roles: {} roles for {n} agents",
                path.display(),
                scene.roles.len()
            )));
        }
        if let Some(l) = scene.leader.filter(|&l| l >= n) {
            return Err(CliError::Input(format!(
                "{}: leader: index {l} is not an agent (0 to {})",
                path.display(),
                n.saturating_sub(1)
            )));
        }
        for g in &scene.graphs {
            if let Some(e) = g.edges.iter().find(|e| e[0] >= n || e[1] >= n) {
                return Err(CliError::Input(format!(
                    "{}: graphs: edge [{}, {}] names no agent (0 to {})",
                    path.display(),
                    e[0],
                    e[1],
                    n.saturating_sub(1)
                )));
            }
        }
        if let Some(s) = &scene.spread {
            let m = s.t.len();
            if [s.x.len(), s.y.len(), s.h.len(), s.psi.len()] != [m; 4] {
                return Err(CliError::Input(format!(
                    "{}: spread: the series differ in length",
                    path.display()
                )));
            }
        }
        Ok(scene)
    }
}

/// Samples the team's spread at the trace's rows during a run.
pub struct SceneRecorder {
    /// Steps between two trace rows kept (record_every × trace_every).
    every: usize,
    total: usize,
    in_team: Vec<bool>,
    spread: SceneSpread,
    last: Option<usize>,
}

impl SceneRecorder {
    /// A recorder for `sc` keeping one trace row in `trace_every`.
    pub fn new(sc: &Scenario, trace_every: usize) -> Self {
        SceneRecorder {
            every: sc.sim.record_every.max(1) * trace_every.max(1),
            total: sc.sim.steps,
            in_team: spread_team(sc),
            spread: SceneSpread::default(),
            last: None,
        }
    }

    /// The next step after `done` at which the recorder samples.
    pub fn next_step(&self, done: usize) -> usize {
        ((done / self.every + 1) * self.every).min(self.total)
    }

    /// Samples the spread if `sim` is at a trace row (or done). O(N).
    pub fn observe<S: TraceSink>(&mut self, sim: &Simulation<S>) {
        let k = sim.steps_done();
        if (sim.is_done() || k.is_multiple_of(self.every)) && self.last != Some(k) {
            let v = team_spread(sim, &self.in_team);
            let s = &mut self.spread;
            s.t.push(super::trace_time(sim.time()));
            let f = |v: f64| v.is_finite().then_some(v);
            s.x.push(f(v[0]));
            s.y.push(f(v[1]));
            s.h.push(f(v[2]));
            s.psi.push(f(v[3]));
            self.last = Some(k);
        }
    }

    /// Writes `scene.json` of `sc` with the spread sampled.
    pub fn write(self, path: &Path, sc: &Scenario) -> CliResult {
        let mut scene = SceneFile::of(sc);
        scene.spread = Some(self.spread);
        scene.write(path)
    }
}
