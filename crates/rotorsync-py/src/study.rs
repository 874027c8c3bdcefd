//! Studies from Python (issue 12's `rotorsync sweep`): [`PyStudy`] (a
//! study file, loaded once, picklable so Ray or a process pool can ship it
//! to workers), [`sweep`] (the library's executor with a progress callback,
//! Ctrl-C and a checkpoint), [`PySweepWriter`] (the output folder, for
//! front ends that schedule the runs themselves: the Ray and futures
//! runners of `rotorsync.distributed`) and [`PySweepResult`].
//!
//! The folder a sweep writes (`study.json`, `runs.csv`, `checkpoint.json`,
//! then `summary.json`) is the CLI's, byte for byte, through the library's
//! [`rotorsync::study::rows`]: `rotorsync sweep FILE --resume DIR` resumes
//! a Python sweep and `rotorsync merge DIR --out FULL` adds the Parquet
//! copy, the plots and `report.html`.

use super::{
    ProgressHook, RotorsyncError, exec_error, file_error, json_to_py, limits_arg, plain_error,
    read_input,
};
use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};
use rotorsync::study::{
    CheckpointFile, Row, Shard, Study, StudyInfo, Summary, SweepCheckpoint, SweepExecutor,
    SweepObserver, rows,
};
use rotorsync::tune::ObserverError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

create_exception!(
    _rotorsync,
    StudyError,
    RotorsyncError,
    "A study file, its base scenario, a study folder or the sweep's settings cannot be used (the \
     CLI's one-line message). Attributes: `source` (the file or folder), `field` (or None), \
     `reason`."
);

fn study_error(msg: String) -> PyErr {
    StudyError::new_err(msg)
}

/// Budgets as given (`{"steps": 1e10}`), kept to rebuild a pickled study.
fn limit_pairs(limits: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, f64)>> {
    let mut v = Vec::new();
    if let Some(d) = limits {
        // Checked here, so a bad name fails where it was given.
        limits_arg(Some(d))?;
        for (k, x) in d.iter() {
            v.push((k.extract()?, x.extract()?));
        }
    }
    Ok(v)
}

fn limits_of(pairs: &[(String, f64)]) -> PyResult<rotorsync::Limits> {
    let mut l = rotorsync::Limits::default();
    for (k, v) in pairs {
        l.apply(&format!("{k}={v}"))
            .map_err(|e| PyValueError::new_err(format!("limits: {e}")))?;
    }
    Ok(l)
}

/// A study: a designed set of runs of one base scenario (docs/studies.md).
/// Load it with `Study.from_file` or `Study.from_toml`; run it with
/// `rotorsync.sweep`, or run chosen runs with `run_csv` (what the Ray and
/// futures runners of `rotorsync.distributed` do on their workers). A study
/// pickles with the texts of its files, so workers need no shared disk.
#[pyclass(name = "Study", module = "rotorsync", frozen)]
pub struct PyStudy {
    pub(crate) study: Arc<Study>,
    text: String,
    name: String,
    source: Option<String>,
    /// The files read while loading (as the study names them, and their text).
    files: Vec<(String, String)>,
    limits: Vec<(String, f64)>,
}

impl PyStudy {
    /// Loads a study from its text; files it names are read from `dir`, or
    /// taken from `given` (a pickled study's).
    fn build(
        py: Python<'_>,
        text: String,
        name: String,
        source: Option<String>,
        dir: Option<PathBuf>,
        given: Option<Vec<(String, String)>>,
        limits: Vec<(String, f64)>,
    ) -> PyResult<Self> {
        let lim = limits_of(&limits)?;
        let shown = source.clone().unwrap_or_else(|| format!("<study {name}>"));
        let mut files = Vec::new();
        let loaded = Study::from_toml_str_limited(
            &text,
            &name,
            |p| {
                let t = match (&given, &dir) {
                    (Some(g), _) => g
                        .iter()
                        .find(|(k, _)| k == p)
                        .map(|(_, t)| t.clone())
                        .ok_or_else(|| {
                            "not among the files the study was pickled with".to_string()
                        })?,
                    (None, Some(d)) => read_input(&d.join(p), &lim)?,
                    (None, None) => {
                        return Err(
                            "no files can be read here: give base_dir= (the folder the study's file names are relative to) or the scenario inline ([scenario])"
                                .into(),
                        );
                    }
                };
                files.push((p.to_string(), t.clone()));
                Ok(t)
            },
            &lim,
        );
        let base_dir = dir.clone().unwrap_or_else(|| PathBuf::from("."));
        let study = loaded.map_err(|e| file_error(py, study_error, &shown, &base_dir, e))?;
        Ok(PyStudy {
            study: Arc::new(study),
            text,
            name,
            source,
            files,
            limits,
        })
    }

    fn info(&self) -> &StudyInfo {
        self.study.info()
    }

    fn shown(&self) -> String {
        self.source
            .clone()
            .unwrap_or_else(|| format!("<study {}>", self.name))
    }
}

#[pymethods]
impl PyStudy {
    /// Loads and checks a study file (TOML, docs/studies.md); its base
    /// scenario is read relative to it. `limits` raises budgets as the CLI's
    /// `--limit` (`{"evaluations": 1e6}`).
    ///
    /// Raises StudyError naming the file, the field and the reason.
    #[staticmethod]
    #[pyo3(signature = (path, *, limits=None))]
    fn from_file(
        py: Python<'_>,
        path: PathBuf,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let limits = limit_pairs(limits)?;
        let lim = limits_of(&limits)?;
        let shown = path.display().to_string();
        let text = read_input(&path, &lim).map_err(|e| plain_error(py, study_error, &shown, e))?;
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("study")
            .to_string();
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        Self::build(py, text, stem, Some(shown), Some(dir), None, limits)
    }

    /// A study from its TOML text. `name` names a study without `name`;
    /// `base_dir` is the folder the base scenario's path is relative to
    /// (none: the scenario must be inline).
    #[staticmethod]
    #[pyo3(signature = (text, *, name="study", base_dir=None, limits=None))]
    fn from_toml(
        py: Python<'_>,
        text: String,
        name: &str,
        base_dir: Option<PathBuf>,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let limits = limit_pairs(limits)?;
        Self::build(py, text, name.to_string(), None, base_dir, None, limits)
    }

    /// Rebuilds a pickled study (the texts it was loaded from).
    #[staticmethod]
    fn _restore(
        py: Python<'_>,
        text: String,
        name: String,
        source: Option<String>,
        files: Vec<(String, String)>,
        limits: Vec<(String, f64)>,
    ) -> PyResult<Self> {
        Self::build(py, text, name, source, None, Some(files), limits)
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let me = slf.get();
        let f = py.get_type::<PyStudy>().getattr("_restore")?;
        let args = PyTuple::new(
            py,
            [
                me.text.clone().into_pyobject(py)?.into_any(),
                me.name.clone().into_pyobject(py)?.into_any(),
                me.source.clone().into_pyobject(py)?.into_any(),
                me.files.clone().into_pyobject(py)?.into_any(),
                me.limits.clone().into_pyobject(py)?.into_any(),
            ],
        )?;
        Ok((f, args))
    }

    /// The study's name.
    #[getter]
    fn name(&self) -> &str {
        &self.info().name
    }

    /// Its description.
    #[getter]
    fn description(&self) -> &str {
        &self.info().description
    }

    /// The study's seed (every run's seed derives from it).
    #[getter]
    fn seed(&self) -> u64 {
        self.info().seed
    }

    /// Runs in all (points × replicates).
    #[getter]
    fn runs(&self) -> usize {
        self.study.runs()
    }

    /// Design points.
    #[getter]
    fn points(&self) -> usize {
        self.info().points
    }

    /// Runs per point.
    #[getter]
    fn replicates(&self) -> usize {
        self.info().replicates
    }

    /// `grid`, `random`, `lhs` or `sobol`.
    #[getter]
    fn design(&self) -> &str {
        &self.info().design
    }

    /// The varied parameters' paths, in file order.
    #[getter]
    fn parameters(&self) -> Vec<String> {
        self.info()
            .parameters
            .iter()
            .map(|p| p.path.clone())
            .collect()
    }

    /// The collected metrics' paths, in file order.
    #[getter]
    fn metrics(&self) -> Vec<String> {
        self.info().metrics.clone()
    }

    /// The study's identity (of its file's and its base scenario's texts):
    /// what a resume and a merge check.
    #[getter]
    fn fingerprint(&self) -> &str {
        self.study.fingerprint()
    }

    /// The file it was loaded from, or None.
    #[getter]
    fn source(&self) -> Option<String> {
        self.source.clone()
    }

    /// The content of `study.json` as Python objects.
    #[getter(info)]
    fn info_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &rows::study_json(self.info()))
    }

    /// The columns of `runs.csv` (and of `SweepResult.to_pandas()`).
    #[getter]
    fn columns(&self) -> Vec<String> {
        rows::header(self.info())
    }

    /// Runs the runs `indices` (each below `runs`) on `threads` threads
    /// (default 1: a worker of a cluster runs one) and returns their lines of
    /// `runs.csv`, in the order given, without the header. The GIL is
    /// released meanwhile. What a Ray or futures worker calls.
    #[pyo3(signature = (indices, *, threads=1))]
    fn run_csv<'py>(
        &self,
        py: Python<'py>,
        indices: Vec<usize>,
        threads: usize,
    ) -> PyResult<Bound<'py, PyBytes>> {
        if threads == 0 {
            return Err(PyValueError::new_err("threads: must be at least 1"));
        }
        if let Some(bad) = indices.iter().find(|&&i| i >= self.study.runs()) {
            return Err(PyValueError::new_err(format!(
                "run {bad} does not exist: the study has {} runs (0 to {})",
                self.study.runs(),
                self.study.runs().saturating_sub(1)
            )));
        }
        struct Lines(Vec<u8>);
        impl SweepObserver for Lines {
            fn on_row(&mut self, row: &Row) -> Result<(), ObserverError> {
                self.0.extend_from_slice(&rows::row_line(row));
                Ok(())
            }
        }
        let mut lines = Lines(Vec::new());
        let study = Arc::clone(&self.study);
        py.detach(|| {
            SweepExecutor::new()
                .threads(threads)
                .run_indices(&study, &indices, 0, &mut lines)
        })
        .map_err(|e| study_error(format!("{}: {e}", self.shown())))?;
        Ok(PyBytes::new(py, &lines.0))
    }

    fn __repr__(&self) -> String {
        let i = self.info();
        format!(
            "Study({:?}: {} design, {} points × {} replicates = {} runs, seed {})",
            i.name, i.design, i.points, i.replicates, i.runs, i.seed
        )
    }
}

// ---------------------------------------------------------------- writer

/// A study's rows as they come in run order, and their folder if any.
struct Writer {
    dir: Option<PathBuf>,
    info: StudyInfo,
    shard: Shard,
    /// Runs of the shard.
    runs: usize,
    rows: Vec<Row>,
    csv: Option<std::io::BufWriter<std::fs::File>>,
    csv_bytes: u64,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

fn write_atomic(path: &Path, text: &str) -> Result<(), String> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).map_err(io_err(path))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

impl Writer {
    /// A new session of `shard`, in `dir` (created; what it held of a
    /// study is replaced) or in memory.
    fn create(study: &Study, shard: Shard, dir: Option<&Path>) -> Result<Self, String> {
        let info = study.info().clone();
        let runs = shard.len(info.runs);
        let (csv, csv_bytes) = match dir {
            None => (None, 0),
            Some(d) => {
                std::fs::create_dir_all(d)
                    .map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
                write_atomic(&d.join("study.json"), &rows::study_json(&info))?;
                let header = rows::header_line(&info);
                let p = d.join("runs.csv");
                std::fs::write(&p, &header).map_err(io_err(&p))?;
                let c = CheckpointFile::at(&info, shard, 0, header.len() as u64);
                write_atomic(&d.join("checkpoint.json"), &rows::checkpoint_json(&c))?;
                let f = std::fs::OpenOptions::new()
                    .append(true)
                    .open(&p)
                    .map_err(io_err(&p))?;
                (Some(std::io::BufWriter::new(f)), header.len() as u64)
            }
        };
        Ok(Writer {
            dir: dir.map(Path::to_path_buf),
            info,
            shard,
            runs,
            rows: Vec::new(),
            csv,
            csv_bytes,
        })
    }

    /// Continues the session whose checkpoint is in `dir` (the CLI's or
    /// this package's): the same study (fingerprint), the rows it covers
    /// read back, what was written after it cut off.
    fn resume(study: &Study, dir: &Path, shard: Option<Shard>) -> Result<Self, String> {
        let cp = dir.join("checkpoint.json");
        let text = std::fs::read_to_string(&cp).map_err(|e| {
            format!(
                "{}: cannot read the checkpoint of a study: {e}",
                cp.display()
            )
        })?;
        let c = rows::parse_checkpoint(&text).map_err(|e| format!("{}: {e}", cp.display()))?;
        if c.checkpoint.fingerprint != study.fingerprint() {
            return Err(format!(
                "{}: is not the checkpoint of this study (fingerprint {} in the checkpoint, {} of the study and its base scenario); resume with the same, unchanged files",
                cp.display(),
                c.checkpoint.fingerprint,
                study.fingerprint()
            ));
        }
        if let Some(s) = shard
            && s != c.checkpoint.shard
        {
            return Err(format!(
                "shard {s}: the checkpoint in {} is of shard {}; give the same or none",
                dir.display(),
                c.checkpoint.shard
            ));
        }
        let info = study.info().clone();
        let p = dir.join("runs.csv");
        let data = std::fs::read(&p).map_err(io_err(&p))?;
        let n = c.csv_bytes as usize;
        if n > data.len() {
            return Err(format!(
                "{}: {} bytes, fewer than the {n} its checkpoint covers",
                p.display(),
                data.len()
            ));
        }
        let rows =
            rows::parse_rows(&data[..n], &info).map_err(|e| format!("{}: {e}", p.display()))?;
        if rows.len() != c.checkpoint.done {
            return Err(format!(
                "{}: {} rows, the checkpoint says {}",
                p.display(),
                rows.len(),
                c.checkpoint.done
            ));
        }
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&p)
            .map_err(io_err(&p))?;
        f.set_len(c.csv_bytes).map_err(io_err(&p))?;
        drop(f);
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(&p)
            .map_err(io_err(&p))?;
        Ok(Writer {
            dir: Some(dir.to_path_buf()),
            info,
            shard: c.checkpoint.shard,
            runs: c.checkpoint.runs,
            rows,
            csv: Some(std::io::BufWriter::new(f)),
            csv_bytes: c.csv_bytes,
        })
    }

    fn done(&self) -> usize {
        self.rows.len()
    }

    fn push(&mut self, row: Row) -> Result<(), String> {
        if let (Some(csv), Some(d)) = (&mut self.csv, &self.dir) {
            let line = rows::row_line(&row);
            csv.write_all(&line).map_err(io_err(&d.join("runs.csv")))?;
            self.csv_bytes += line.len() as u64;
        }
        self.rows.push(row);
        Ok(())
    }

    /// Makes the rows so far durable: `runs.csv` flushed and synced, then
    /// `checkpoint.json` replaced.
    fn checkpoint(&mut self) -> Result<(), String> {
        let (Some(csv), Some(d)) = (&mut self.csv, &self.dir) else {
            return Ok(());
        };
        let p = d.join("runs.csv");
        csv.flush().map_err(io_err(&p))?;
        csv.get_ref().sync_data().map_err(io_err(&p))?;
        let c = CheckpointFile::at(&self.info, self.shard, self.rows.len(), self.csv_bytes);
        write_atomic(&d.join("checkpoint.json"), &rows::checkpoint_json(&c))
    }

    /// The result of a complete session; `summary.json` written.
    fn finish(&mut self, wall_time_s: f64, threads: usize) -> Result<PySweepResult, String> {
        if self.done() < self.runs {
            return Err(format!(
                "{} of the {} runs of shard {} are done: nothing to finish yet",
                self.done(),
                self.runs,
                self.shard
            ));
        }
        self.checkpoint()?;
        let summary = Summary::of(&self.info, &self.rows);
        if let Some(d) = &self.dir {
            write_atomic(
                &d.join("summary.json"),
                &rows::summary_json(&self.info, &summary),
            )?;
        }
        Ok(PySweepResult {
            info: self.info.clone(),
            rows: std::mem::take(&mut self.rows),
            summary,
            shard: self.shard,
            out: self.dir.clone(),
            wall_time_s,
            threads,
        })
    }
}

fn shard_arg(s: Option<&str>) -> PyResult<Option<Shard>> {
    s.map(|s| {
        s.parse::<Shard>()
            .map_err(|e| PyValueError::new_err(format!("shard: {e}")))
    })
    .transpose()
}

fn study_arg(
    py: Python<'_>,
    study: &Bound<'_, PyAny>,
    limits: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyStudy>> {
    if let Ok(s) = study.cast::<PyStudy>() {
        if limits.is_some() {
            return Err(PyValueError::new_err(
                "limits: give them to Study.from_file, not with a loaded Study",
            ));
        }
        return Ok(s.clone().unbind());
    }
    let path: PathBuf = study.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "study: a Study or a path, not {}",
            study
                .get_type()
                .name()
                .map_or("?".into(), |n| n.to_string())
        ))
    })?;
    Py::new(py, PyStudy::from_file(py, path, limits)?)
}

fn open_writer(
    py: Python<'_>,
    study: &PyStudy,
    out: Option<PathBuf>,
    resume: Option<PathBuf>,
    shard: Option<Shard>,
) -> PyResult<Writer> {
    let shown = study.shown();
    let w = match (&out, &resume) {
        (Some(_), Some(_)) => {
            return Err(PyValueError::new_err(
                "out and resume: give one (resume continues in its own folder)",
            ));
        }
        (_, Some(r)) => Writer::resume(&study.study, r, shard),
        (o, None) => Writer::create(&study.study, shard.unwrap_or_default(), o.as_deref()),
    };
    w.map_err(|e| plain_error(py, study_error, &shown, e))
}

/// A study's output folder, filled in run order by whoever runs the runs:
/// the Ray and futures runners of `rotorsync.distributed` (which call
/// `Study.run_csv` on their workers and hand the lines here). `out`: a
/// folder to write (`study.json`, `runs.csv`, `checkpoint.json` after each
/// `push_csv`, `summary.json` at `finish`: the CLI's files), or None to keep
/// the rows in memory only; `resume`: the folder of an interrupted sweep
/// (this package's or the CLI's) to continue; `shard`: `"I/N"`.
#[pyclass(name = "SweepWriter", module = "rotorsync", frozen)]
pub struct PySweepWriter {
    study: Py<PyStudy>,
    inner: Mutex<Writer>,
    t0: Instant,
}

impl PySweepWriter {
    fn lock(&self) -> std::sync::MutexGuard<'_, Writer> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PySweepWriter {
    #[new]
    #[pyo3(signature = (study, *, out=None, resume=None, shard=None))]
    fn new(
        py: Python<'_>,
        study: &Bound<'_, PyAny>,
        out: Option<PathBuf>,
        resume: Option<PathBuf>,
        shard: Option<&str>,
    ) -> PyResult<Self> {
        let study = study_arg(py, study, None)?;
        let w = open_writer(py, study.get(), out, resume, shard_arg(shard)?)?;
        Ok(PySweepWriter {
            study,
            inner: Mutex::new(w),
            t0: Instant::now(),
        })
    }

    /// The study.
    #[getter]
    fn study(&self, py: Python<'_>) -> Py<PyStudy> {
        self.study.clone_ref(py)
    }

    /// Runs of the shard done.
    #[getter]
    fn done(&self) -> usize {
        self.lock().done()
    }

    /// Runs of the shard.
    #[getter]
    fn runs(&self) -> usize {
        self.lock().runs
    }

    /// The run indices still to run, in the order their rows are expected.
    fn pending(&self) -> Vec<usize> {
        let w = self.lock();
        (w.done()..w.runs).map(|k| w.shard.run(k)).collect()
    }

    /// Hands over lines of `runs.csv` (from `Study.run_csv`) for the next
    /// pending runs, in order; then checkpoints. Lines out of order, of
    /// another study or malformed raise StudyError and change nothing.
    fn push_csv(&self, py: Python<'_>, data: &[u8]) -> PyResult<()> {
        let shown = self.study.get().shown();
        let bad = |m: String| plain_error(py, study_error, &shown, m);
        let mut w = self.lock();
        let mut text = rows::header_line(&w.info);
        text.extend_from_slice(data);
        let got = rows::parse_rows(&text, &w.info).map_err(|e| bad(format!("push_csv: {e}")))?;
        for (k, r) in got.iter().enumerate() {
            let want = w.shard.run(w.done() + k);
            if w.done() + k >= w.runs || r.run != want {
                return Err(bad(format!(
                    "push_csv: line {} is run {}, run {} was expected next ({} of {} done)",
                    k + 1,
                    r.run,
                    if w.done() + k >= w.runs {
                        "none".to_string()
                    } else {
                        want.to_string()
                    },
                    w.done(),
                    w.runs
                )));
            }
        }
        for r in got {
            w.push(r).map_err(&bad)?;
        }
        w.checkpoint().map_err(bad)
    }

    /// The result, once every run is done (`summary.json` written to the
    /// folder). `threads`: what to record as the threads used.
    #[pyo3(signature = (*, threads=1))]
    fn finish(&self, py: Python<'_>, threads: usize) -> PyResult<PySweepResult> {
        let shown = self.study.get().shown();
        let wall = self.t0.elapsed().as_secs_f64();
        self.lock()
            .finish(wall, threads)
            .map_err(|e| plain_error(py, study_error, &shown, e))
    }

    fn __repr__(&self) -> String {
        let w = self.lock();
        format!(
            "SweepWriter(shard {}: {} of {} runs done, {})",
            w.shard,
            w.done(),
            w.runs,
            w.dir
                .as_ref()
                .map_or("in memory".to_string(), |d| d.display().to_string())
        )
    }
}

// ----------------------------------------------------------------- sweep

struct PySweepObserver<'a> {
    writer: &'a mut Writer,
    hook: ProgressHook,
    t0: Instant,
    start: usize,
}

impl SweepObserver for PySweepObserver<'_> {
    fn on_row(&mut self, row: &Row) -> Result<(), ObserverError> {
        Ok(self.writer.push(row.clone())?)
    }

    fn on_checkpoint(&mut self, c: &SweepCheckpoint) -> Result<(), ObserverError> {
        self.writer.checkpoint()?;
        let s = self.t0.elapsed().as_secs_f64();
        let rate = (c.done - self.start) as f64 / s.max(1e-9);
        self.hook.report(|d| {
            d.set_item("done", c.done)?;
            d.set_item("runs", c.runs)?;
            d.set_item("runs_per_s", rate)?;
            d.set_item("eta_s", (c.runs - c.done) as f64 / rate.max(1e-9))
        });
        Ok(())
    }
}

/// Runs a study as `rotorsync sweep FILE` does, with the same rows (on any
/// number of threads) and, with `out`, the same files: `study.json`,
/// `runs.csv` and `checkpoint.json` after each batch, `summary.json` at the
/// end (`rotorsync merge OUT --out FULL` adds the Parquet copy, the plots
/// and the report). `study`: a Study or a study file's path. `resume`: the
/// folder of an interrupted sweep (this function's or the CLI's) to
/// continue. `shard`: `"I/N"`, the runs `i` with `i mod N = I`. `threads`:
/// default all cores. `batch`: runs between checkpoints (default 32 per
/// thread). `progress`: called after each batch with a dict (done, runs,
/// runs_per_s, eta_s); an exception it raises, or Ctrl-C, stops the sweep
/// after that batch (its checkpoint written: resume it) and is raised.
///
/// Raises StudyError for a bad study file, folder or shard.
#[pyfunction]
#[pyo3(signature = (study, *, out=None, resume=None, shard=None, threads=None, batch=None, progress=None, limits=None))]
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    py: Python<'_>,
    study: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
    resume: Option<PathBuf>,
    shard: Option<&str>,
    threads: Option<usize>,
    batch: Option<usize>,
    progress: Option<Py<PyAny>>,
    limits: Option<&Bound<'_, PyDict>>,
) -> PyResult<PySweepResult> {
    let study = study_arg(py, study, limits)?;
    let st = study.get();
    let shown = st.shown();
    let threads = match threads {
        Some(0) => return Err(PyValueError::new_err("threads: must be at least 1")),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    if batch == Some(0) {
        return Err(PyValueError::new_err("batch: must be at least 1"));
    }
    let mut writer = open_writer(py, st, out, resume, shard_arg(shard)?)?;
    let start = writer.done();
    let shard = writer.shard;
    let mut observer = PySweepObserver {
        writer: &mut writer,
        hook: ProgressHook::new(progress),
        t0: Instant::now(),
        start,
    };
    let stop = Arc::clone(&observer.hook.stop);
    let mut exec = SweepExecutor::new()
        .threads(threads)
        .stop_flag(Arc::clone(&stop));
    if let Some(b) = batch {
        exec = exec.batch(b);
    }
    let study_arc = Arc::clone(&st.study);
    let outcome = py.detach(|| exec.run(&study_arc, shard, start, &mut observer));
    if let Some(e) = observer.hook.raised() {
        return Err(e);
    }
    let outcome = outcome.map_err(|e| exec_error(py, study_error, &shown, e))?;
    writer
        .finish(outcome.wall_time_s, outcome.threads)
        .map_err(|e| plain_error(py, study_error, &shown, e))
}

// ---------------------------------------------------------------- result

/// The result of a sweep: every row in run order, the summary, the folder.
#[pyclass(name = "SweepResult", module = "rotorsync", frozen)]
pub struct PySweepResult {
    info: StudyInfo,
    rows: Vec<Row>,
    summary: Summary,
    shard: Shard,
    out: Option<PathBuf>,
    /// Wall time of the (last) session [s].
    #[pyo3(get)]
    wall_time_s: f64,
    /// Threads used.
    #[pyo3(get)]
    threads: usize,
}

fn opt_str(py: Python<'_>, v: &Option<String>) -> Py<PyAny> {
    match v {
        Some(s) => s
            .clone()
            .into_pyobject(py)
            .map_or(py.None(), |s| s.into_any().unbind()),
        None => py.None(),
    }
}

#[pymethods]
impl PySweepResult {
    /// The study's name.
    #[getter]
    fn name(&self) -> &str {
        &self.info.name
    }

    /// The shard, `"I/N"` (`"0/1"`: the whole study).
    #[getter]
    fn shard(&self) -> String {
        self.shard.to_string()
    }

    /// The folder written, or None.
    #[getter]
    fn out(&self) -> Option<PathBuf> {
        self.out.clone()
    }

    /// Runs.
    #[getter]
    fn runs(&self) -> usize {
        self.rows.len()
    }

    /// Runs that reached t_final.
    #[getter]
    fn ok(&self) -> usize {
        self.summary.ok
    }

    /// Runs that diverged.
    #[getter]
    fn diverged(&self) -> usize {
        self.summary.diverged
    }

    /// Runs refused or not simulable.
    #[getter]
    fn invalid(&self) -> usize {
        self.summary.invalid
    }

    /// Share of the runs that met the success criterion (None: no runs).
    #[getter]
    fn success_rate(&self) -> Option<f64> {
        self.summary.success_rate
    }

    /// `summary.json`'s `summary` (statistics per metric and per point,
    /// divergences by agent and state) as Python objects.
    #[getter]
    fn summary(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let text = serde_json::to_string(&self.summary)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        json_to_py(py, &text)
    }

    /// `study.json` as Python objects.
    #[getter]
    fn study(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &rows::study_json(&self.info))
    }

    /// The text of `runs.csv` (header and every row), as the CLI writes it.
    fn csv<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &rows::csv_text(&self.info, &self.rows))
    }

    /// The rows as dicts (the columns of `runs.csv`; None for empty fields).
    #[getter]
    fn rows<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let header = rows::header(&self.info);
        let np = self.info.parameters.len();
        let list = PyList::empty(py);
        for r in &self.rows {
            let d = PyDict::new(py);
            let mut k = 0;
            let mut put = |d: &Bound<'py, PyDict>, v: Py<PyAny>| -> PyResult<()> {
                d.set_item(&header[k], v)?;
                k += 1;
                Ok(())
            };
            let f = |x: Option<f64>| -> Py<PyAny> {
                match x.filter(|v| v.is_finite()) {
                    Some(v) => v
                        .into_pyobject(py)
                        .map_or(py.None(), |v| v.into_any().unbind()),
                    None => py.None(),
                }
            };
            let i =
                |x: u64| -> PyResult<Py<PyAny>> { Ok(x.into_pyobject(py)?.into_any().unbind()) };
            put(&d, i(r.run as u64)?)?;
            put(&d, i(r.point as u64)?)?;
            put(&d, i(r.replicate as u64)?)?;
            put(&d, i(r.seed)?)?;
            for v in r.values.iter().take(np) {
                put(&d, f(Some(*v)))?;
            }
            put(&d, r.status.name().into_pyobject(py)?.into_any().unbind())?;
            put(
                &d,
                pyo3::types::PyBool::new(py, r.success)
                    .to_owned()
                    .into_any()
                    .unbind(),
            )?;
            put(&d, f(Some(r.t_end)))?;
            put(&d, opt_str(py, &r.agent))?;
            put(&d, opt_str(py, &r.state))?;
            put(&d, opt_str(py, &r.reason))?;
            for m in &r.metrics {
                put(&d, f(*m))?;
            }
            list.append(d)?;
        }
        Ok(list)
    }

    /// Column name → values: numpy arrays for the numbers (run, point,
    /// replicate int64; seed uint64; parameters, t_end and metrics float64
    /// with NaN for empty fields; success bool), lists for the text columns
    /// (None for empty fields). The columns of `runs.csv`, in its order.
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let header = rows::header(&self.info);
        let np = self.info.parameters.len();
        let nm = self.info.metrics.len();
        let d = PyDict::new(py);
        let ints = |f: &dyn Fn(&Row) -> i64| self.rows.iter().map(f).collect::<Vec<i64>>();
        let floats = |f: &dyn Fn(&Row) -> f64| self.rows.iter().map(f).collect::<Vec<f64>>();
        let texts = |f: &dyn Fn(&Row) -> &Option<String>| -> PyResult<Bound<'py, PyList>> {
            let l = PyList::empty(py);
            for r in &self.rows {
                l.append(opt_str(py, f(r)))?;
            }
            Ok(l)
        };
        let mut k = 0;
        let mut name = || {
            k += 1;
            header[k - 1].clone()
        };
        d.set_item(name(), ints(&|r| r.run as i64).into_pyarray(py))?;
        d.set_item(name(), ints(&|r| r.point as i64).into_pyarray(py))?;
        d.set_item(name(), ints(&|r| r.replicate as i64).into_pyarray(py))?;
        d.set_item(
            name(),
            self.rows
                .iter()
                .map(|r| r.seed)
                .collect::<Vec<u64>>()
                .into_pyarray(py),
        )?;
        for j in 0..np {
            d.set_item(name(), floats(&|r| r.values[j]).into_pyarray(py))?;
        }
        let status = PyList::empty(py);
        for r in &self.rows {
            status.append(r.status.name())?;
        }
        d.set_item(name(), status)?;
        d.set_item(
            name(),
            self.rows
                .iter()
                .map(|r| r.success)
                .collect::<Vec<bool>>()
                .into_pyarray(py),
        )?;
        d.set_item(name(), floats(&|r| r.t_end).into_pyarray(py))?;
        d.set_item(name(), texts(&|r| &r.agent)?)?;
        d.set_item(name(), texts(&|r| &r.state)?)?;
        d.set_item(name(), texts(&|r| &r.reason)?)?;
        for j in 0..nm {
            d.set_item(
                name(),
                floats(&|r| r.metrics[j].filter(|v| v.is_finite()).unwrap_or(f64::NAN))
                    .into_pyarray(py),
            )?;
        }
        Ok(d)
    }

    /// The rows as a pandas DataFrame (the columns of `columns()`).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("pandas")?
            .call_method1("DataFrame", (self.columns(py)?,))
    }

    /// The rows as a polars DataFrame (the columns of `columns()`).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("polars")?
            .call_method1("DataFrame", (self.columns(py)?,))
    }

    /// Writes the folder of the result (`study.json`, `runs.csv`,
    /// `checkpoint.json`, `summary.json`: the CLI's bytes) to `out`,
    /// created if needed; returns `out`.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<PathBuf> {
        let go = || -> Result<(), String> {
            std::fs::create_dir_all(&out)
                .map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
            write_atomic(&out.join("study.json"), &rows::study_json(&self.info))?;
            let csv = rows::csv_text(&self.info, &self.rows);
            let p = out.join("runs.csv");
            std::fs::write(&p, &csv).map_err(io_err(&p))?;
            let c = CheckpointFile::finished(&self.info, self.shard, csv.len() as u64);
            write_atomic(&out.join("checkpoint.json"), &rows::checkpoint_json(&c))?;
            write_atomic(
                &out.join("summary.json"),
                &rows::summary_json(&self.info, &self.summary),
            )
        };
        go().map_err(|e| plain_error(py, study_error, &out.display().to_string(), e))?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "SweepResult({:?}, shard {}: {} runs, {} ok, {} diverged, {} invalid)",
            self.info.name,
            self.shard,
            self.rows.len(),
            self.summary.ok,
            self.summary.diverged,
            self.summary.invalid
        )
    }
}

/// Registers the study classes and functions in the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("StudyError", py.get_type::<StudyError>())?;
    m.add_class::<PyStudy>()?;
    m.add_class::<PySweepWriter>()?;
    m.add_class::<PySweepResult>()?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    Ok(())
}
