//! `rotorsync view`: a 3-D replay of a run in one self-contained HTML page
//! (docs/viewer.md).
//!
//! The page embeds three.js (vendored under `assets/viewer/`, see its
//! README) as `data:` modules of an import map, the viewer's own code, and
//! the replay's data as JSON: times (float64), positions x, y, altitude of
//! every traced agent per frame (float32), the attitudes φ, θ, ψ for teams
//! drawn as glyphs, the desired positions (x_ref, y_ref, altitude_ref) as
//! ghosts, the graphs' edges, the spread per channel, all little-endian
//! arrays in base64. Frames are trace rows decimated by a uniform stride
//! that keeps the first and the last row, so that the float32 values stay
//! under [`VALUE_BUDGET`] (and at most [`FRAME_CAP`] frames); the page
//! interpolates between frames.
//!
//! The trace is read in two passes (rows counted, then the rows kept
//! parsed), so memory is the page's data plus one row.

use crate::error::{CliError, CliResult};
use crate::output::plot::PALETTE;
use crate::output::scene::SceneFile;
use base64::Engine as _;
use rotorsync::scenario::Role;
use rotorsync::{Scenario, Trace};
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// three.js version vendored in `assets/viewer/`.
pub const THREE_VERSION: &str = "0.180.0";
const THREE_CORE: &str = include_str!("../../assets/viewer/three.core.min.js");
const THREE_MODULE: &str = include_str!("../../assets/viewer/three.module.min.js");
const ORBIT_CONTROLS: &str = include_str!("../../assets/viewer/OrbitControls.js");
const VIEWER_JS: &str = include_str!("../../assets/viewer/viewer.js");
const VIEWER_HTML: &str = include_str!("../../assets/viewer/viewer.html");
/// What `three.module.min.js` imports three.core from (rewritten to the
/// import map's `three/core`).
const CORE_IMPORT: &str = "\"./three.core.min.js\"";

/// Float32 values of all frames together at most (12 MB, 16 MB in base64).
pub const VALUE_BUDGET: usize = 3_000_000;
/// Frames at most (what the eye needs of a long run; the page interpolates).
pub const FRAME_CAP: usize = 2000;
/// Teams up to this size are drawn as quadrotor glyphs oriented by their
/// attitude; larger ones as instanced points.
pub const GLYPH_MAX_AGENTS: usize = 64;
/// Largest `--max-frames`.
const MAX_FRAMES_LIMIT: usize = 100_000;

/// Channels read per agent: position, attitude, desired position and
/// heading.
const CHANNELS: [&str; 10] = [
    "x",
    "y",
    "altitude",
    "phi",
    "theta",
    "psi",
    "x_ref",
    "y_ref",
    "altitude_ref",
    "psi_ref",
];
const NCH: usize = CHANNELS.len();

/// Writes the replay of `dir`: a `run` folder (one page, `out` or
/// `DIR/replay.html`) or a `reproduce` folder (one page per experiment,
/// `EXPERIMENT/replay.html`, or `out/EXPERIMENT.html`).
pub fn view(dir: &Path, out: Option<&Path>, max_frames: Option<usize>) -> CliResult {
    if let Some(m) = max_frames
        && !(2..=MAX_FRAMES_LIMIT).contains(&m)
    {
        return Err(CliError::Input(format!(
            "--max-frames: {m} is outside 2 to {MAX_FRAMES_LIMIT}"
        )));
    }
    let meta = std::fs::metadata(dir)
        .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", dir.display())))?;
    if !meta.is_dir() {
        return Err(CliError::Input(format!(
            "{}: not a folder; give the output folder of `rotorsync run` or `rotorsync reproduce`",
            dir.display()
        )));
    }
    if trace_file(dir).is_some() {
        let page = out.map_or_else(|| dir.join("replay.html"), Path::to_path_buf);
        let bytes = write_run_page(dir, &page, max_frames)?;
        println!("{} ({})", page.display(), size_text(bytes));
        return Ok(());
    }
    let mut experiments: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && trace_file(p).is_some())
        .collect();
    experiments.sort();
    if experiments.is_empty() {
        return Err(CliError::Input(format!(
            "{}: no trace.csv or trace.parquet in it or in its subfolders; give the output \
             folder of `rotorsync run` (with a trace) or `rotorsync reproduce`",
            dir.display()
        )));
    }
    if let Some(o) = out {
        super::check_out_dir(o, "--out")?;
        std::fs::create_dir_all(o)
            .map_err(|e| CliError::Other(format!("{}: cannot create: {e}", o.display())))?;
    }
    for e in &experiments {
        let name = e
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let page = out.map_or_else(|| e.join("replay.html"), |o| o.join(format!("{name}.html")));
        let bytes = write_run_page(e, &page, max_frames)?;
        println!("{} ({})", page.display(), size_text(bytes));
    }
    Ok(())
}

fn size_text(bytes: usize) -> String {
    format!("{:.1} MB", bytes as f64 / 1e6)
}

/// The trace of a run folder: `trace.parquet` or `trace.csv`.
fn trace_file(dir: &Path) -> Option<PathBuf> {
    ["trace.parquet", "trace.csv"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file())
}

/// The page of one run folder; returns its size in bytes.
fn write_run_page(dir: &Path, page: &Path, max_frames: Option<usize>) -> CliResult<usize> {
    let scene_path = dir.join("scene.json");
    if !scene_path.is_file() {
        return Err(CliError::Input(format!(
            "{}: missing; it is written by `rotorsync run` (with a trace) and `rotorsync \
             reproduce`; rerun to make it",
            scene_path.display()
        )));
    }
    let scene = SceneFile::read(&scene_path)?;
    let trace =
        trace_file(dir).ok_or_else(|| CliError::Input(format!("{}: no trace", dir.display())))?;
    let frames = if trace.extension().is_some_and(|e| e == "parquet") {
        read_parquet(&trace, &scene, max_frames)?
    } else {
        read_csv(&trace, &scene, max_frames)?
    };
    let title = format!("{} — rotorsync replay", scene.scenario);
    write_page(page, &title, &scene, frames)
}

/// Writes the replay of one `reproduce` experiment from its in-memory
/// trace: `dir/scene.json` and `dir/replay.html` (the link target of the
/// report). The spread shown is the trace's (q − q_ref over the team).
pub fn write_experiment(dir: &Path, sc: &Scenario, trace: &Trace) -> CliResult {
    let scene = SceneFile::of(sc);
    scene.write(&dir.join("scene.json"))?;
    let path = dir.join("trace.csv");
    let names: Vec<&str> = trace.columns.iter().skip(1).map(String::as_str).collect();
    let layout = Layout::of_wide(&path, &names, &scene)?;
    let mut b = FrameBuilder::new(layout, trace.rows(), None);
    for k in 0..trace.rows() {
        let row = trace.row(k);
        if b.keeps(k) {
            b.begin_row();
            for (c, &v) in row[1..].iter().enumerate() {
                b.set_column(c, v);
            }
            b.end_row(crate::output::trace_time(row[0]));
        }
    }
    write_page(
        &dir.join("replay.html"),
        &format!("{} — rotorsync replay", sc.name),
        &scene,
        b.finish(&scene),
    )?;
    Ok(())
}

/// Where each trace column goes: the agents shown (scenario indices, in the
/// trace's order) and, per column, (agent slot, channel, sign).
struct Layout {
    agents: Vec<usize>,
    columns: Vec<Option<(usize, usize, f64)>>,
    /// Which channels every agent has.
    has: [bool; NCH],
}

impl Layout {
    /// From a wide header's names after `t` (`ID.column`).
    fn of_wide(path: &Path, names: &[&str], scene: &SceneFile) -> CliResult<Layout> {
        let index: std::collections::HashMap<&str, usize> = scene
            .agents
            .iter()
            .enumerate()
            .map(|(i, id)| (id.as_str(), i))
            .collect();
        let mut agents = Vec::new();
        let mut slot_of = std::collections::HashMap::new();
        let mut cells = Vec::with_capacity(names.len());
        for name in names {
            let Some((id, col)) = name.rsplit_once('.') else {
                return Err(CliError::Input(format!(
                    "{}: column `{}` is not ID.QUANTITY",
                    path.display(),
                    rotorsync::limits::excerpt(name, 40)
                )));
            };
            let Some(&a) = index.get(id) else {
                return Err(CliError::Input(format!(
                    "{}: column `{}`: agent `{}` is not in scene.json",
                    path.display(),
                    rotorsync::limits::excerpt(name, 40),
                    rotorsync::limits::excerpt(id, 40)
                )));
            };
            let slot = *slot_of.entry(a).or_insert_with(|| {
                agents.push(a);
                agents.len() - 1
            });
            cells.push((slot, col));
        }
        Self::build(path, agents, &cells)
    }

    /// From the agents (scenario indices) and each column's (slot, name).
    fn build(path: &Path, agents: Vec<usize>, cells: &[(usize, &str)]) -> CliResult<Layout> {
        let n = agents.len();
        let mut seen = vec![[false; NCH + 1]; n];
        for &(a, col) in cells {
            if let Some(c) = CHANNELS.iter().position(|&k| k == col) {
                seen[a][c] = true;
            } else if col == "z" {
                seen[a][NCH] = true;
            }
        }
        let use_z: Vec<bool> = seen.iter().map(|s| !s[2] && s[NCH]).collect();
        let columns = cells
            .iter()
            .map(|&(a, col)| match CHANNELS.iter().position(|&k| k == col) {
                Some(c) => Some((a, c, 1.0)),
                None if col == "z" && use_z[a] => Some((a, 2, -1.0)),
                None => None,
            })
            .collect();
        let mut has = [true; NCH];
        for (a, s) in seen.iter().enumerate() {
            for c in 0..NCH {
                has[c] &= s[c] || (c == 2 && use_z[a]);
            }
        }
        if n == 0 || !(has[0] && has[1] && has[2]) {
            return Err(CliError::Input(format!(
                "{}: the replay needs the columns x, y and altitude (or z) of every agent \
                 traced; rerun with --trace-columns including x,y,altitude",
                path.display()
            )));
        }
        Ok(Layout {
            agents,
            columns,
            has,
        })
    }
}

/// The replay's frames, built row by row.
struct FrameBuilder {
    layout: Layout,
    n: usize,
    rows: usize,
    stride: usize,
    glyphs: bool,
    ghosts: bool,
    row: Vec<f64>,
    times: Vec<f64>,
    pos: Vec<f32>,
    att: Vec<f32>,
    ghost: Vec<f32>,
    /// Spread of q − q_ref per frame (x, y, h, ψ), from the trace.
    spread: Vec<f32>,
}

/// The frames as the page embeds them.
struct Frames {
    agents: Vec<usize>,
    times: Vec<f64>,
    pos: Vec<f32>,
    att: Option<Vec<f32>>,
    ghost: Option<Vec<f32>>,
    spread: Option<(String, Vec<f32>)>,
    stride: usize,
    rows: usize,
}

impl FrameBuilder {
    fn new(layout: Layout, rows: usize, max_frames: Option<usize>) -> Self {
        let n = layout.agents.len();
        let glyphs = n <= GLYPH_MAX_AGENTS && layout.has[3] && layout.has[4] && layout.has[5];
        let ghosts = layout.has[6] && layout.has[7] && layout.has[8];
        let per_frame = 3 * n * (1 + usize::from(glyphs) + usize::from(ghosts)) + 4;
        let max = max_frames.unwrap_or_else(|| (VALUE_BUDGET / per_frame).clamp(2, FRAME_CAP));
        // Kept: rows 0, s, 2s, … and the last, at most `max` in all.
        let stride = if rows <= max {
            1
        } else {
            (rows - 1).div_ceil(max.saturating_sub(1).max(1))
        };
        let frames = if rows == 0 {
            0
        } else {
            (rows - 1) / stride + 2
        };
        FrameBuilder {
            n,
            rows,
            stride,
            glyphs,
            ghosts,
            row: vec![f64::NAN; n * NCH],
            times: Vec::with_capacity(frames),
            pos: Vec::with_capacity(frames * n * 3),
            att: Vec::with_capacity(if glyphs { frames * n * 3 } else { 0 }),
            ghost: Vec::with_capacity(if ghosts { frames * n * 3 } else { 0 }),
            spread: Vec::with_capacity(frames * 4),
            layout,
        }
    }

    /// Whether row `k` (0-based) becomes a frame.
    fn keeps(&self, k: usize) -> bool {
        k.is_multiple_of(self.stride) || k + 1 == self.rows
    }

    fn begin_row(&mut self) {
        self.row.fill(f64::NAN);
    }

    /// Value of the trace's column `c` (after `t`) in the current row.
    fn set_column(&mut self, c: usize, v: f64) {
        if let Some(Some((a, ch, sign))) = self.layout.columns.get(c) {
            self.row[a * NCH + ch] = sign * v;
        }
    }

    fn end_row(&mut self, t: f64) {
        self.times.push(t);
        let r = &self.row;
        for a in 0..self.n {
            let v = &r[a * NCH..(a + 1) * NCH];
            self.pos.extend(v[0..3].iter().map(|&x| x as f32));
            if self.glyphs {
                self.att.extend(v[3..6].iter().map(|&x| x as f32));
            }
            if self.ghosts {
                self.ghost.extend(v[6..9].iter().map(|&x| x as f32));
            }
        }
        // Spread of q − q_ref over the agents with a finite reference.
        let pairs = [(0, 6), (1, 7), (2, 8), (5, 9)];
        for (q, rf) in pairs {
            let (mut lo, mut hi, mut any) = (f64::INFINITY, f64::NEG_INFINITY, false);
            for a in 0..self.n {
                let d = r[a * NCH + q] - r[a * NCH + rf];
                if d.is_finite() {
                    lo = lo.min(d);
                    hi = hi.max(d);
                    any = true;
                }
            }
            self.spread
                .push(if any { (hi - lo) as f32 } else { f32::NAN });
        }
    }

    fn finish(self, scene: &SceneFile) -> Frames {
        let n_times = self.times.len();
        // The run's spread (q − ρ, exactly as plots/spread.csv) at the frames'
        // times when scene.json has it, else the trace's.
        let spread = match &scene.spread {
            Some(s) if !s.t.is_empty() => {
                let mut v = Vec::with_capacity(n_times * 4);
                let mut j = 0;
                for &t in &self.times {
                    while j + 1 < s.t.len() && s.t[j] < t - 1e-9 {
                        j += 1;
                    }
                    let hit = (s.t[j] - t).abs() <= 1e-9;
                    for series in [&s.x, &s.y, &s.h, &s.psi] {
                        let x = if hit { series[j] } else { None };
                        v.push(x.map_or(f32::NAN, |x| x as f32));
                    }
                }
                Some((
                    "team spread, max − min of q − ρ [m; rad for ψ]".to_string(),
                    v,
                ))
            }
            _ => (self.layout.has[6] && self.layout.has[9]).then(|| {
                (
                    "spread of q − q_ref over the team [m; rad for ψ]".to_string(),
                    self.spread,
                )
            }),
        };
        Frames {
            agents: self.layout.agents,
            times: self.times,
            pos: self.pos,
            att: self.glyphs.then_some(self.att),
            ghost: self.ghosts.then_some(self.ghost),
            spread,
            stride: self.stride,
            rows: self.rows,
        }
    }
}

/// Reads the kept rows of a `trace.csv`.
fn read_csv(path: &Path, scene: &SceneFile, max_frames: Option<usize>) -> CliResult<Frames> {
    let io = |e: std::io::Error| CliError::Other(format!("{}: {e}", path.display()));
    let open = || -> CliResult<std::io::BufReader<std::fs::File>> {
        let f = std::fs::File::open(path)
            .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", path.display())))?;
        Ok(std::io::BufReader::with_capacity(1 << 20, f))
    };
    // Pass 1: count the rows.
    let mut r = open()?;
    let mut lines = 0usize;
    loop {
        let buf = r.fill_buf().map_err(io)?;
        if buf.is_empty() {
            break;
        }
        lines += buf.iter().filter(|&&b| b == b'\n').count();
        let n = buf.len();
        r.consume(n);
    }
    let mut r = open()?;
    let mut head = String::new();
    r.read_line(&mut head).map_err(io)?;
    let header: Vec<&str> = head.trim_end().split(',').collect();
    let mut line = String::new();
    if header.first() != Some(&"t") {
        return Err(CliError::Input(format!(
            "{}: not a rotorsync trace (the header does not start with `t`)",
            path.display()
        )));
    }
    let layout = Layout::of_wide(path, &header[1..], scene)?;
    let width = header.len();
    let rows = lines.saturating_sub(1);
    if rows == 0 {
        return Err(CliError::Input(format!("{}: no rows", path.display())));
    }
    let mut b = FrameBuilder::new(layout, rows, max_frames);
    // Pass 2: parse the rows kept.
    for k in 0..rows {
        line.clear();
        if r.read_line(&mut line).map_err(io)? == 0 {
            break;
        }
        if !b.keeps(k) {
            continue;
        }
        let bad =
            |what: String| CliError::Input(format!("{}: line {}: {what}", path.display(), k + 2));
        let mut fields = line.trim_end().split(',');
        let t: f64 = fields
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad("t: not a number".into()))?;
        b.begin_row();
        let mut count = 1;
        for (c, f) in fields.enumerate() {
            count += 1;
            if matches!(b.layout.columns.get(c), Some(Some(_))) {
                let v: f64 = f.parse().map_err(|_| {
                    bad(format!(
                        "{}: `{}` is not a number",
                        header[c + 1],
                        rotorsync::limits::excerpt(f, 40)
                    ))
                })?;
                b.set_column(c, v);
            }
        }
        if count != width {
            return Err(bad(format!("{count} fields, the header has {width}")));
        }
        b.end_row(t);
    }
    Ok(b.finish(scene))
}

/// Reads the kept rows of a `trace.parquet` (long layout, see
/// `output::parquet`), row group by row group.
fn read_parquet(path: &Path, scene: &SceneFile, max_frames: Option<usize>) -> CliResult<Frames> {
    use parquet::column::reader::get_typed_column_reader;
    use parquet::data_type::DoubleType;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let bad = |e: &dyn std::fmt::Display| CliError::Input(format!("{}: {e}", path.display()));
    let f = std::fs::File::open(path)
        .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", path.display())))?;
    let reader = SerializedFileReader::new(f).map_err(|e| bad(&e))?;
    let meta = reader.metadata().file_metadata();
    let ids: Vec<String> = meta
        .key_value_metadata()
        .and_then(|kv| {
            kv.iter()
                .find(|k| k.key == crate::output::parquet::AGENTS_KEY)
        })
        .and_then(|k| k.value.as_deref())
        .and_then(|v| serde_json::from_str(v).ok())
        .ok_or_else(|| {
            bad(&format!(
                "no `{}` key in its metadata",
                crate::output::parquet::AGENTS_KEY
            ))
        })?;
    let schema = meta.schema_descr();
    let names: Vec<String> = (0..schema.num_columns())
        .map(|i| schema.column(i).name().to_string())
        .collect();
    if names.len() < 3 || names[0] != "t" || names[1] != "agent" {
        return Err(bad(&"not a rotorsync trace (columns t, agent, …)"));
    }
    let index: std::collections::HashMap<&str, usize> = scene
        .agents
        .iter()
        .enumerate()
        .map(|(i, id)| (id.as_str(), i))
        .collect();
    let agents = ids
        .iter()
        .map(|id| {
            index.get(id.as_str()).copied().ok_or_else(|| {
                bad(&format!(
                    "agent `{}` is not in scene.json",
                    rotorsync::limits::excerpt(id, 40)
                ))
            })
        })
        .collect::<CliResult<Vec<usize>>>()?;
    let n = agents.len();
    // Columns of the wide layout, agent-major, as `Layout` expects.
    let q = &names[2..];
    let cells: Vec<(usize, &str)> = (0..n)
        .flat_map(|a| q.iter().map(move |c| (a, c.as_str())))
        .collect();
    let layout = Layout::build(path, agents, &cells)?;
    let total = usize::try_from(meta.num_rows()).unwrap_or(0);
    if n == 0 || total == 0 || !total.is_multiple_of(n) {
        return Err(bad(&format!(
            "{total} rows are not a whole number of rows of {n} agents"
        )));
    }
    let rows = total / n;
    let mut b = FrameBuilder::new(layout, rows, max_frames);
    let mut g0 = 0usize; // global row index of the group's first row
    let (mut t, mut vals) = (Vec::new(), vec![Vec::new(); q.len()]);
    for gi in 0..reader.num_row_groups() {
        let group = reader.get_row_group(gi).map_err(|e| bad(&e))?;
        let m = usize::try_from(group.metadata().num_rows()).unwrap_or(0);
        let read = |i: usize, out: &mut Vec<f64>| -> CliResult {
            out.clear();
            let col = group.get_column_reader(i).map_err(|e| bad(&e))?;
            let mut r = get_typed_column_reader::<DoubleType>(col);
            r.read_records(m, None, None, out).map_err(|e| bad(&e))?;
            Ok(())
        };
        // Only groups with a kept row are decoded.
        let kept = (g0 / n..=(g0 + m).saturating_sub(1) / n).any(|k| b.keeps(k));
        if kept {
            read(0, &mut t)?;
            for (j, v) in vals.iter_mut().enumerate() {
                read(j + 2, v)?;
            }
            for r in 0..m {
                let g = g0 + r;
                let (k, a) = (g / n, g % n);
                if !b.keeps(k) {
                    continue;
                }
                if a == 0 {
                    b.begin_row();
                }
                for (j, v) in vals.iter().enumerate() {
                    b.set_column(a * q.len() + j, v[r]);
                }
                if a + 1 == n {
                    b.end_row(t[r]);
                }
            }
        }
        g0 += m;
    }
    Ok(b.finish(scene))
}

/// Little-endian base64 of float32 values.
fn b64_f32(v: &[f32]) -> String {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// The page's data (the JSON the viewer reads).
#[derive(serde::Serialize)]
struct PageData<'a> {
    title: &'a str,
    agents: usize,
    ids: Vec<&'a str>,
    leader: Option<usize>,
    glyphs: bool,
    palette: Vec<String>,
    colour_of: Vec<u8>,
    times: String,
    pos: String,
    att: Option<String>,
    ghost: Option<String>,
    spread: Option<PageSpread>,
    graphs: Vec<PageGraph>,
    trace_rows: usize,
    stride: usize,
}

#[derive(serde::Serialize)]
struct PageSpread {
    label: String,
    values: String,
}

#[derive(serde::Serialize)]
struct PageGraph {
    t: f64,
    edges: String,
}

/// Writes the page; returns its size.
fn write_page(page: &Path, title: &str, scene: &SceneFile, fr: Frames) -> CliResult<usize> {
    let n = fr.agents.len();
    let mut slot_of = vec![usize::MAX; scene.agents.len()];
    for (s, &a) in fr.agents.iter().enumerate() {
        slot_of[a] = s;
    }
    let leader = scene
        .leader
        .map(|l| slot_of[l])
        .filter(|&s| s != usize::MAX);
    // Colours as the static plots: small teams, the leader in palette slot
    // 0 and the others in 1, 2, …; large teams by role (leader, followers,
    // solo agents in grey).
    let hex = |c: plotters::style::RGBColor| format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2);
    let (palette, colour_of): (Vec<String>, Vec<u8>) = if n <= PALETTE.len() {
        let mut next = 0u8;
        let colour = fr
            .agents
            .iter()
            .map(|&a| {
                if Some(a) == scene.leader {
                    0
                } else {
                    next += 1;
                    next % PALETTE.len() as u8
                }
            })
            .collect();
        (PALETTE.iter().map(|&c| hex(c)).collect(), colour)
    } else {
        let colour = fr
            .agents
            .iter()
            .map(|&a| match scene.roles[a] {
                Role::Leader => 0,
                Role::Follower => 1,
                Role::Solo => 2,
            })
            .collect();
        (
            vec![hex(PALETTE[0]), hex(PALETTE[1]), "#6e6e6e".to_string()],
            colour,
        )
    };
    let graphs = scene
        .graphs
        .iter()
        .map(|g| {
            let e: Vec<u8> = g
                .edges
                .iter()
                .filter(|e| slot_of[e[0]] != usize::MAX && slot_of[e[1]] != usize::MAX)
                .flat_map(|e| [slot_of[e[0]] as u32, slot_of[e[1]] as u32])
                .flat_map(u32::to_le_bytes)
                .collect();
            PageGraph {
                t: g.t,
                edges: base64::engine::general_purpose::STANDARD.encode(e),
            }
        })
        .collect();
    let times: Vec<u8> = fr.times.iter().flat_map(|t| t.to_le_bytes()).collect();
    let data = PageData {
        title,
        agents: n,
        ids: fr
            .agents
            .iter()
            .map(|&a| scene.agents[a].as_str())
            .collect(),
        leader,
        glyphs: fr.att.is_some(),
        palette,
        colour_of,
        times: base64::engine::general_purpose::STANDARD.encode(times),
        pos: b64_f32(&fr.pos),
        att: fr.att.as_deref().map(b64_f32),
        ghost: fr.ghost.as_deref().map(b64_f32),
        spread: fr.spread.map(|(label, v)| PageSpread {
            label,
            values: b64_f32(&v),
        }),
        graphs,
        trace_rows: fr.rows,
        stride: fr.stride,
    };
    let json = serde_json::to_string(&data).map_err(|e| CliError::Other(e.to_string()))?;
    let info = format!(
        "{n} agents · {} frames of {} trace rows (one in {}) · three.js {THREE_VERSION}",
        fr.times.len(),
        fr.rows,
        fr.stride
    );
    let html = page_html(title, &info, &json);
    std::fs::write(page, &html)
        .map_err(|e| CliError::Other(format!("{}: cannot write: {e}", page.display())))?;
    Ok(html.len())
}

/// Text safe inside HTML (element content and attribute values).
fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page: the template with the import map, the data and the code.
fn page_html(title: &str, info: &str, json: &str) -> String {
    let module = |src: &str| {
        format!(
            "data:text/javascript;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(src)
        )
    };
    let three = THREE_MODULE.replace(CORE_IMPORT, "\"three/core\"");
    let map = serde_json::json!({
        "imports": {
            "three": module(&three),
            "three/core": module(THREE_CORE),
            "three/addons/controls/OrbitControls.js": module(ORBIT_CONTROLS),
        }
    });
    // `<` never appears raw inside the scripts' JSON, so no `</script>`.
    let json = json.replace('<', "\\u003c");
    VIEWER_HTML
        .replace("@@THREE_VERSION@@", THREE_VERSION)
        .replace("@@TITLE@@", &html_escape(title))
        .replace("@@INFO@@", &html_escape(info))
        .replace("@@IMPORTMAP@@", &map.to_string())
        .replace("@@DATA@@", &json)
        .replace("@@VIEWER@@", VIEWER_JS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_imports_its_core_by_the_path_the_page_rewrites() {
        assert!(THREE_MODULE.contains(CORE_IMPORT));
        let rewritten = THREE_MODULE.replace(CORE_IMPORT, "\"three/core\"");
        assert!(!rewritten.contains("three.core.min.js\""));
        assert!(!VIEWER_JS.contains("</script"));
    }

    #[test]
    fn the_stride_keeps_the_first_and_last_rows_within_the_cap() {
        for rows in [1usize, 2, 3, 10, 99, 100, 101, 1000, 12345] {
            for max in [2usize, 3, 7, 100] {
                let layout = Layout::build(
                    Path::new("t.csv"),
                    vec![0],
                    &[(0, "x"), (0, "y"), (0, "altitude")],
                )
                .unwrap();
                let b = FrameBuilder::new(layout, rows, Some(max));
                let kept = (0..rows).filter(|&k| b.keeps(k)).count();
                assert!(kept <= max.max(2), "rows {rows}, max {max}: {kept}");
                assert!(b.keeps(0) && b.keeps(rows - 1));
                if rows <= max {
                    assert_eq!(kept, rows);
                }
            }
        }
    }

    #[test]
    fn a_trace_without_positions_is_refused() {
        let e = Layout::build(Path::new("t.csv"), vec![0], &[(0, "x"), (0, "y")])
            .err()
            .unwrap();
        assert!(e.to_string().contains("x, y and altitude (or z)"), "{e}");
        // z stands in for altitude, negated.
        let l =
            Layout::build(Path::new("t.csv"), vec![0], &[(0, "x"), (0, "y"), (0, "z")]).unwrap();
        assert_eq!(l.columns[2], Some((0, 2, -1.0)));
    }
}
