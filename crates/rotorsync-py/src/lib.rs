//! `rotorsync._rotorsync`: the native half of the Python package
//! `rotorsync` (PyO3 + numpy). Thin: every computation is the library's
//! (`crates/rotorsync`); this crate turns Python arguments into library
//! calls, the results into Python objects, and reads the files the
//! library is given as text.
//!
//! - Scenarios from a file, a TOML string or a dict ([`PyScenario`]): the
//!   library's validation and one-line messages, raised as `ScenarioError`
//!   with the field path.
//! - [`run`]: the whole run with the GIL released, in chunks of steps
//!   between which Ctrl-C (`check_signals`) and the progress callback are
//!   served; the trace is kept column by column ([`Columns`]) and handed to
//!   numpy without a copy (each column's `Vec` becomes its array's buffer).
//! - [`PySimulation`]: step, advance to a time, read the states, move the
//!   leader's references between steps.
//! - [`check`]: the graph analysis of `rotorsync check` as Python objects.
//! - [`tune`]: the library's executor with a progress callback and a stop
//!   flag; the same result as `rotorsync tune` for a seed.
//!
//! - [`study`]: studies (`Study`, `sweep`, `SweepWriter`, `SweepResult`),
//!   the rows and files of `rotorsync sweep`.

mod study;

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString, PyTuple};
use rotorsync::graph::delay::{Analysis, DelayMarginError, follower_channel_models};
use rotorsync::graph::{Complex64, ModePrediction};
use rotorsync::scenario::ScenarioError as LibScenarioError;
use rotorsync::signal::Formula;
use rotorsync::sim::trace::RowCounter;
use rotorsync::sim::{
    Failure, RunSummary, TraceError, TraceRow, TraceSelection, TraceSink, trace_time,
};
use rotorsync::tune::{ExecError, Executor, Observer, Report, Stop, TuneError as LibTuneError};
use rotorsync::{Channel, Limit, Limits, Scenario, Simulation};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

create_exception!(
    _rotorsync,
    RotorsyncError,
    PyException,
    "Base class of the errors of rotorsync."
);
create_exception!(
    _rotorsync,
    ScenarioError,
    RotorsyncError,
    "A scenario (file, TOML text or dict) that cannot be used. Attributes: `source` (the file, or \
     None), `field` (the field's path, e.g. `agents[1].vehicle.m`, or None for a syntax error), \
     `reason`, `line` and `column` (of a syntax error, else None). The message is the CLI's \
     one line."
);
create_exception!(
    _rotorsync,
    DivergenceError,
    RotorsyncError,
    "The simulation diverged. Attributes: `t` (time of the last good state, s), `agent`, \
     `state` (the state's name, or the formula's key), `value`, `reason`, and `result` (the \
     RunResult up to there: its trace ends at the last good state)."
);
create_exception!(
    _rotorsync,
    TuneError,
    RotorsyncError,
    "A tuning file, its base scenario or the tuning settings cannot be used (the CLI's one-line \
     message). Attributes: `source` (the file), `field` (or None), `reason`."
);

/// Agent-steps between two returns to Python during a run (Ctrl-C, the
/// progress callback): about 0.1 s at 2 million agent-steps per second.
const AGENT_STEPS_PER_CHUNK: usize = 200_000;

// ---------------------------------------------------------------- errors

fn set<'py>(err: &PyErr, py: Python<'py>, name: &str, value: impl IntoPyObjectExt<'py>) {
    if let Ok(v) = value.into_py_any(py) {
        let _ = err.value(py).setattr(name, v);
    }
}

use pyo3::IntoPyObjectExt;

/// A `ScenarioError` from the library's, with `source` (a file) prefixed
/// to the message as the CLI does.
fn scenario_error(py: Python<'_>, source: Option<&str>, e: &LibScenarioError) -> PyErr {
    let msg = match source {
        Some(s) => format!("{s}: {e}"),
        None => e.to_string(),
    };
    let err = ScenarioError::new_err(msg);
    set(&err, py, "source", source.map(str::to_string));
    match e {
        LibScenarioError::Syntax {
            line,
            column,
            message,
        } => {
            set(&err, py, "field", None::<String>);
            set(&err, py, "reason", message.clone());
            set(&err, py, "line", *line);
            set(&err, py, "column", *column);
        }
        LibScenarioError::Field { field, reason } => {
            set(&err, py, "field", field.clone());
            set(&err, py, "reason", reason.clone());
            set(&err, py, "line", None::<usize>);
            set(&err, py, "column", None::<usize>);
        }
    }
    err
}

/// A `ScenarioError` about an argument or a file that is not a field.
fn input_error(py: Python<'_>, source: Option<&str>, field: Option<&str>, reason: &str) -> PyErr {
    let msg = match (source, field) {
        (Some(s), Some(f)) => format!("{s}: field `{f}`: {reason}"),
        (Some(s), None) => format!("{s}: {reason}"),
        (None, Some(f)) => format!("field `{f}`: {reason}"),
        (None, None) => reason.to_string(),
    };
    let err = ScenarioError::new_err(msg);
    set(&err, py, "source", source.map(str::to_string));
    set(&err, py, "field", field.map(str::to_string));
    set(&err, py, "reason", reason.to_string());
    set(&err, py, "line", None::<usize>);
    set(&err, py, "column", None::<usize>);
    err
}

// ----------------------------------------------------------------- input

/// Budgets: the defaults with `limits` (`{"steps": 1e10}`) applied, as
/// the CLI's `--limit NAME=VALUE`.
fn limits_arg(limits: Option<&Bound<'_, PyDict>>) -> PyResult<Limits> {
    let mut l = Limits::default();
    if let Some(d) = limits {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let v: f64 = v.extract()?;
            l.apply(&format!("{k}={v}"))
                .map_err(|e| PyValueError::new_err(format!("limits: {e}")))?;
        }
    }
    Ok(l)
}

/// The text of an input file, or why not (the CLI's rules: a regular file,
/// at most `input_bytes`, UTF-8).
fn read_input(path: &Path, limits: &Limits) -> Result<String, String> {
    use std::io::Read;
    let max = limits.get(Limit::InputBytes);
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read: {e}"))?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a device, FIFO or socket)"
        };
        return Err(format!("cannot read: {what}; give a file"));
    }
    let too_big = |n: u64| {
        format!(
            "cannot read: {n} bytes, over the limit of {max} bytes (raise it with limits={{\"input_bytes\": N}})"
        )
    };
    if meta.len() > max {
        return Err(too_big(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    let mut bytes = Vec::new();
    file.take(max.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > max {
        return Err(too_big(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "cannot read: not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        )
    })
}

/// A Python value of a scenario dict as TOML (`path` names it in errors).
fn to_toml(py: Python<'_>, v: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    use toml::Value as V;
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(V::Boolean(b.is_true()));
    }
    if v.cast::<PyString>().is_ok() {
        return Ok(V::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let Ok(k) = k.extract::<String>() else {
                return Err(input_error(
                    py,
                    None,
                    (!path.is_empty()).then_some(path),
                    &format!("keys must be strings, not {}", k.get_type().name()?),
                ));
            };
            let sub = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            t.insert(k, to_toml(py, &x, &sub)?);
        }
        return Ok(V::Table(t));
    }
    if v.cast::<PyList>().is_ok() || v.cast::<PyTuple>().is_ok() {
        let mut a = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            a.push(to_toml(py, &x?, &format!("{path}[{i}]"))?);
        }
        return Ok(V::Array(a));
    }
    if v.cast::<PyFloat>().is_ok() {
        return Ok(V::Float(v.extract()?));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(V::Integer(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(V::Float(x));
    }
    Err(input_error(
        py,
        None,
        Some(path),
        &format!(
            "a {} cannot be a TOML value (give a bool, int, float, str, list or dict)",
            v.get_type().name()?
        ),
    ))
}

/// A validated scenario with what it was loaded from.
#[pyclass(name = "Scenario", module = "rotorsync", frozen)]
struct PyScenario {
    sc: Arc<Scenario>,
    /// The file (errors of a run name it), if any.
    source: Option<String>,
    limits: Limits,
}

impl PyScenario {
    fn load_file(py: Python<'_>, path: PathBuf, limits: Limits) -> PyResult<Self> {
        let shown = path.display().to_string();
        let src =
            read_input(&path, &limits).map_err(|e| input_error(py, Some(&shown), None, &e))?;
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario")
            .to_string();
        let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        let sc = Scenario::from_toml_str_limited(
            &src,
            &stem,
            &mut |f| read_input(&dir.join(f), &limits),
            &limits,
        )
        .map_err(|e| scenario_error(py, Some(&shown), &e))?;
        Ok(PyScenario {
            sc: Arc::new(sc),
            source: Some(shown),
            limits,
        })
    }
}

fn base_reader<'a>(
    base_dir: Option<&'a Path>,
    limits: &'a Limits,
) -> impl FnMut(&str) -> Result<String, String> + 'a {
    move |f: &str| {
        match base_dir {
        Some(d) => read_input(&d.join(f), limits),
        None => Err(
            "no files can be read here: give base_dir= (the folder the file names are relative to) \
             or the rows inline (layout = \"points\")"
                .into(),
        ),
    }
    }
}

#[pymethods]
impl PyScenario {
    /// Loads and validates a scenario file (TOML). Files it names (a
    /// `layout = "csv"`) are read relative to it. `limits` raises budgets
    /// as the CLI's `--limit NAME=VALUE` does (`{"steps": 1e10}`).
    ///
    /// Raises ScenarioError naming the file, the field and the reason.
    #[staticmethod]
    #[pyo3(signature = (path, *, limits=None))]
    fn from_file(
        py: Python<'_>,
        path: PathBuf,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        Self::load_file(py, path, limits_arg(limits)?)
    }

    /// Validates a scenario given as TOML text; `name` names a scenario
    /// without `name`; `base_dir` is where files it names are read from.
    #[staticmethod]
    #[pyo3(signature = (text, *, name="scenario", base_dir=None, limits=None))]
    fn from_toml(
        py: Python<'_>,
        text: &str,
        name: &str,
        base_dir: Option<PathBuf>,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let limits = limits_arg(limits)?;
        let sc = Scenario::from_toml_str_limited(
            text,
            name,
            &mut base_reader(base_dir.as_deref(), &limits),
            &limits,
        )
        .map_err(|e| scenario_error(py, None, &e))?;
        Ok(PyScenario {
            sc: Arc::new(sc),
            source: None,
            limits,
        })
    }

    /// Validates a scenario given as a dict with the file's structure
    /// (tables as dicts, arrays of tables as lists of dicts): the same
    /// validation and messages as the equivalent TOML.
    #[staticmethod]
    #[pyo3(signature = (d, *, name="scenario", base_dir=None, limits=None))]
    fn from_dict(
        py: Python<'_>,
        d: &Bound<'_, PyDict>,
        name: &str,
        base_dir: Option<PathBuf>,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let limits = limits_arg(limits)?;
        let toml::Value::Table(mut table) = to_toml(py, d.as_any(), "")? else {
            unreachable!("a dict converts to a table")
        };
        rotorsync::scenario::files::inline_csv_layouts(
            &mut table,
            &mut base_reader(base_dir.as_deref(), &limits),
        )
        .map_err(|e| scenario_error(py, None, &e))?;
        let sc = Scenario::from_table_limited(table, name, &limits)
            .map_err(|e| scenario_error(py, None, &e))?;
        Ok(PyScenario {
            sc: Arc::new(sc),
            source: None,
            limits,
        })
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.sc.name
    }

    /// The scenario's description.
    #[getter]
    fn description(&self) -> &str {
        &self.sc.description
    }

    /// The agents' ids in file order.
    #[getter]
    fn agents(&self) -> Vec<String> {
        self.sc.agents.iter().map(|a| a.id.clone()).collect()
    }

    /// The leader's id, or None.
    #[getter]
    fn leader(&self) -> Option<String> {
        self.sc.leader.map(|l| self.sc.agents[l].id.clone())
    }

    /// Integration step [s].
    #[getter]
    fn dt(&self) -> f64 {
        self.sc.sim.dt
    }

    /// Final time [s].
    #[getter]
    fn t_final(&self) -> f64 {
        self.sc.sim.t_final
    }

    /// Integration steps to t_final.
    #[getter]
    fn steps(&self) -> usize {
        self.sc.sim.steps
    }

    /// The seed of the simulation's randomness (`[sim] seed`).
    #[getter]
    fn seed(&self) -> u64 {
        self.sc.sim.seed
    }

    /// The file it was loaded from, or None.
    #[getter]
    fn source(&self) -> Option<String> {
        self.source.clone()
    }

    /// A copy with `[sim] seed` replaced (as `rotorsync run --seed`).
    fn with_seed(&self, seed: u64) -> Self {
        let mut sc = (*self.sc).clone();
        sc.sim.seed = seed;
        PyScenario {
            sc: Arc::new(sc),
            source: self.source.clone(),
            limits: self.limits,
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}: {} agents, dt = {} s, t_final = {} s)",
            self.sc.name,
            self.sc.agents.len(),
            self.sc.sim.dt,
            self.sc.sim.t_final
        )
    }
}

/// A scenario argument: a `Scenario`, a dict, or a path (str or PathLike).
fn scenario_arg(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Py<PyScenario>> {
    if let Ok(s) = obj.cast::<PyScenario>() {
        return Ok(s.clone().unbind());
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return Py::new(py, PyScenario::from_dict(py, d, "scenario", None, None)?);
    }
    match obj.extract::<PathBuf>() {
        Ok(p) => Py::new(py, PyScenario::load_file(py, p, Limits::default())?),
        Err(_) => Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "scenario: give a rotorsync.Scenario, a dict or a path, not {}",
            obj.get_type().name()?
        ))),
    }
}

// ----------------------------------------------------------------- trace

/// The trace kept column by column (`t`, then `<id>.<column>`), each
/// column a `Vec` reserved for the whole run so that it is never moved,
/// and handed to numpy as is.
struct Columns {
    selection: TraceSelection,
    counter: RowCounter,
    names: Vec<String>,
    cols: Vec<Vec<f64>>,
    rows: usize,
}

impl Columns {
    fn new(selection: TraceSelection, rows: usize) -> Self {
        Columns {
            selection,
            counter: RowCounter::default(),
            names: Vec::new(),
            cols: Vec::new(),
            rows,
        }
    }
}

impl TraceSink for Columns {
    fn begin(&mut self, ids: &[String]) -> Result<(), TraceError> {
        self.names = self.selection.header(ids);
        self.cols = (0..self.names.len())
            .map(|_| Vec::with_capacity(self.rows))
            .collect();
        Ok(())
    }

    fn row(&mut self, row: &TraceRow<'_>) -> Result<(), TraceError> {
        if !self.counter.keep(self.selection.every, row.last) {
            return Ok(());
        }
        let (first, rest) = self.cols.split_first_mut().expect("the column t");
        first.push(trace_time(row.t));
        let mut k = 0;
        self.selection.for_each_value(row, |v| {
            rest[k].push(v);
            k += 1;
        });
        Ok(())
    }
}

/// What part of the trace to keep.
struct TraceArgs {
    agents: Option<Vec<String>>,
    columns: Option<Vec<String>>,
    every: usize,
}

/// The trace sink of a run (`None`: no trace), after the CLI's checks:
/// the selection's names and the `trace_values` budget.
fn trace_sink(py: Python<'_>, s: &PyScenario, t: Option<TraceArgs>) -> PyResult<Option<Columns>> {
    let Some(t) = t else { return Ok(None) };
    let sc = &s.sc;
    let ids: Vec<String> = sc.agents.iter().map(|a| a.id.clone()).collect();
    fn names(v: &Option<Vec<String>>) -> Option<Vec<&str>> {
        v.as_ref().map(|v| v.iter().map(String::as_str).collect())
    }
    let (agents, columns) = (names(&t.agents), names(&t.columns));
    let sel = TraceSelection::by_name(&ids, agents.as_deref(), columns.as_deref(), t.every)
        .map_err(|e| {
            let arg = match e {
                rotorsync::sim::SelectionError::UnknownAgent(_) => "trace_agents",
                rotorsync::sim::SelectionError::UnknownColumn(_) => "trace_columns",
                rotorsync::sim::SelectionError::ZeroPeriod => "trace_every",
            };
            PyValueError::new_err(format!("{arg}: {e}"))
        })?;
    let mut cells = 0usize;
    sel.for_each_cell(sc.agents.len(), |_, _| cells += 1);
    let every = (sc.sim.record_every as f64) * t.every.max(1) as f64;
    let rows = (sc.sim.steps as f64 / every).floor() + 2.0;
    s.limits
        .check(
            Limit::TraceValues,
            rows * (cells + 1) as f64,
            &format!(
                "the trace ({} rows × {} columns)",
                rotorsync::limits::num(rows),
                cells + 1
            ),
            "sim.record_every, trace_every, trace_agents or trace_columns, or trace=False",
        )
        .map_err(|e| input_error(py, s.source.as_deref(), None, &e))?;
    Ok(Some(Columns::new(sel, rows as usize)))
}

// ----------------------------------------------------------------- results

/// The result of a run: `status`, `summary` (the content of the CLI's
/// `summary.json`), and the trace as numpy arrays by column.
#[pyclass(name = "RunResult", module = "rotorsync", frozen)]
struct PyRunResult {
    /// `"ok"`, or the divergence in one line.
    #[pyo3(get)]
    status: String,
    /// The summary (the CLI's `summary.json`) as Python objects.
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// Column names in trace order (`t` first), empty without a trace.
    #[pyo3(get)]
    columns: Vec<String>,
    /// Column name → 1-D float64 array (None without a trace).
    trace: Option<Py<PyDict>>,
    /// Steps completed.
    #[pyo3(get)]
    steps: usize,
    /// Time reached [s].
    #[pyo3(get)]
    t_end: f64,
    /// Wall time of the stepping [s].
    #[pyo3(get)]
    wall_time_s: f64,
}

fn json_to_py(py: Python<'_>, text: &str) -> PyResult<Py<PyAny>> {
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

fn summary_py(
    py: Python<'_>,
    sc: &Scenario,
    outcome: &rotorsync::Outcome,
    wall: f64,
) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(&RunSummary::new(sc, outcome, wall))
        .map_err(|e| PyValueError::new_err(format!("summary: {e}")))?;
    json_to_py(py, &text)
}

impl PyRunResult {
    /// The result; `cols` (taken) become numpy arrays without a copy,
    /// `copy` (borrowed) with one memcpy each.
    fn build(
        py: Python<'_>,
        sc: &Scenario,
        outcome: &rotorsync::Outcome,
        wall: f64,
        trace: Option<TraceData<'_>>,
    ) -> PyResult<Self> {
        let summary = summary_py(py, sc, outcome, wall)?;
        let (columns, trace) = match trace {
            None => (Vec::new(), None),
            Some(data) => {
                let d = PyDict::new(py);
                let names = match data {
                    TraceData::Owned(names, cols) => {
                        for (n, c) in names.iter().zip(cols) {
                            d.set_item(n, c.into_pyarray(py))?;
                        }
                        names
                    }
                    TraceData::Borrowed(names, cols) => {
                        for (n, c) in names.iter().zip(cols) {
                            d.set_item(n, PyArray1::from_slice(py, c))?;
                        }
                        names.to_vec()
                    }
                };
                (names, Some(d.unbind()))
            }
        };
        Ok(PyRunResult {
            status: rotorsync::sim::summary::status(outcome),
            summary,
            columns,
            trace,
            steps: outcome.steps,
            t_end: outcome.t_end,
            wall_time_s: wall,
        })
    }
}

enum TraceData<'a> {
    Owned(Vec<String>, Vec<Vec<f64>>),
    Borrowed(&'a [String], &'a [Vec<f64>]),
}

#[pymethods]
impl PyRunResult {
    /// Whether the run reached t_final.
    #[getter]
    fn ok(&self) -> bool {
        self.status == "ok"
    }

    /// Column name → 1-D float64 numpy array: `t` (k·dt rounded to 1 ns, as
    /// trace.csv), then `<id>.<column>`. None if the run kept no trace.
    #[getter]
    fn trace(&self, py: Python<'_>) -> Option<Py<PyDict>> {
        self.trace.as_ref().map(|d| d.clone_ref(py))
    }

    /// One trace column by name (`"t"`, `"F1.x"`).
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let Some(d) = &self.trace else {
            return Err(PyKeyError::new_err(format!(
                "{name}: the run kept no trace (trace=False)"
            )));
        };
        d.bind(py)
            .get_item(name)?
            .ok_or_else(|| PyKeyError::new_err(format!("{name}: no such trace column")))
    }

    /// The trace as a pandas DataFrame (one column per trace column, the
    /// numpy arrays as they are: no CSV round trip).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pd = py.import("pandas")?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("copy", false)?;
        pd.call_method("DataFrame", (self.ordered(py)?,), Some(&kwargs))
    }

    /// The trace as a polars DataFrame (from the numpy arrays).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pl = py.import("polars")?;
        pl.call_method1("DataFrame", (self.ordered(py)?,))
    }

    fn __repr__(&self) -> String {
        format!(
            "RunResult(status={:?}, steps={}, t_end={}, columns={})",
            self.status,
            self.steps,
            self.t_end,
            self.columns.len()
        )
    }
}

impl PyRunResult {
    fn ordered<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        match &self.trace {
            Some(d) => Ok(d.bind(py).clone()),
            None => Err(PyValueError::new_err(
                "the run kept no trace (trace=False): nothing to convert",
            )),
        }
    }
}

/// A `DivergenceError` for `f`, carrying `result`.
fn divergence_error(
    py: Python<'_>,
    source: Option<&str>,
    f: &Failure,
    result: PyRunResult,
) -> PyErr {
    let msg = match source {
        Some(s) => format!("{s}: {f}"),
        None => f.to_string(),
    };
    let err = DivergenceError::new_err(msg);
    set(&err, py, "t", f.t);
    set(&err, py, "agent", f.agent.clone());
    set(&err, py, "state", f.state.clone());
    set(&err, py, "value", f.value);
    set(&err, py, "reason", f.reason.clone());
    if let Ok(r) = Py::new(py, result) {
        set(&err, py, "result", r);
    }
    err
}

// ----------------------------------------------------------------- stepping

/// Steps `sim` until `until` returns true or the run ends, with the GIL
/// released, returning to Python every chunk of steps for Ctrl-C and
/// `progress(t, t_final)`. Returns whether the run goes on and the wall
/// time spent stepping.
fn stepped<S: TraceSink + Send>(
    py: Python<'_>,
    sim: &mut Simulation<S>,
    target_steps: usize,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<(bool, Duration)> {
    let chunk = (AGENT_STEPS_PER_CHUNK / sim.len().max(1)).max(1);
    let t_final = sim.scenario().sim.t_final;
    let mut stepping = Duration::ZERO;
    loop {
        let next = (sim.steps_done() + chunk).min(target_steps);
        let (going, wall) = py.detach(|| {
            let t0 = Instant::now();
            let going = loop {
                if sim.steps_done() >= next {
                    break true;
                }
                if !sim.step() {
                    break false;
                }
            };
            (going, t0.elapsed())
        });
        stepping += wall;
        py.check_signals()?;
        if let Some(cb) = progress {
            cb.call1((sim.time(), t_final))?;
        }
        if !going || sim.steps_done() >= target_steps {
            return Ok((going && !sim.is_done(), stepping));
        }
    }
}

/// Runs a scenario to t_final (or its divergence) with the GIL released.
///
/// `scenario`: a Scenario, a dict or a path. `trace`: keep the trace
/// (numpy arrays by column; `trace_agents`, `trace_columns`, `trace_every`
/// select part of it, as the CLI's `--trace-*` flags). `threads`: threads
/// for the agents of each step (results identical on any number).
/// `seed`: replaces `[sim] seed`. `progress`: called as
/// `progress(t, t_final)` about every 0.1 s. Ctrl-C stops the run
/// (KeyboardInterrupt).
///
/// Raises DivergenceError if the run diverges (its `result` holds the
/// trace up to there), unless `raise_on_divergence=False` (the result's
/// `status` then says what diverged).
#[pyfunction]
#[pyo3(signature = (scenario, *, trace=true, trace_agents=None, trace_columns=None, trace_every=1, threads=1, seed=None, progress=None, raise_on_divergence=true))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    trace: bool,
    trace_agents: Option<Vec<String>>,
    trace_columns: Option<Vec<String>>,
    trace_every: usize,
    threads: usize,
    seed: Option<u64>,
    progress: Option<&Bound<'_, PyAny>>,
    raise_on_divergence: bool,
) -> PyResult<PyRunResult> {
    let s = scenario_arg(py, scenario)?;
    let s = s.get();
    let sc = match seed {
        Some(seed) => {
            let mut sc = (*s.sc).clone();
            sc.sim.seed = seed;
            Arc::new(sc)
        }
        None => Arc::clone(&s.sc),
    };
    let sink = trace_sink(
        py,
        s,
        trace.then_some(TraceArgs {
            agents: trace_agents,
            columns: trace_columns,
            every: trace_every,
        }),
    )?;
    let mut sim = Simulation::with_sink(Arc::clone(&sc), sink)
        .map_err(|e| input_error(py, s.source.as_deref(), None, &e.to_string()))?;
    if threads == 0 {
        return Err(PyValueError::new_err("threads: must be at least 1"));
    }
    sim.set_threads(threads)
        .map_err(|e| PyValueError::new_err(format!("threads: {e}")))?;
    let (_, mut wall) = stepped(py, &mut sim, usize::MAX, progress)?;
    let t0 = Instant::now();
    let outcome = sim.outcome();
    wall += t0.elapsed();
    if let Some(e) = &outcome.trace_error {
        return Err(PyValueError::new_err(format!("trace: {e}")));
    }
    let data = sim.into_sink().map(|c| TraceData::Owned(c.names, c.cols));
    let result = PyRunResult::build(py, &sc, &outcome, wall.as_secs_f64(), data)?;
    match &outcome.failure {
        Some(f) if raise_on_divergence => Err(divergence_error(py, s.source.as_deref(), f, result)),
        _ => Ok(result),
    }
}

struct SimState {
    sim: Simulation<Option<Columns>>,
    stepping: Duration,
}

/// A simulation driven from Python: `step()`, `advance_to(t)`, the states
/// of all agents as a numpy array, the leader's references changed between
/// steps (`set_references`). The same numbers as `run` for the same
/// scenario, however it is stepped.
#[pyclass(name = "Simulation", module = "rotorsync", frozen)]
struct PySimulation {
    state: Mutex<SimState>,
    scenario: Py<PyScenario>,
}

impl PySimulation {
    fn lock(&self) -> std::sync::MutexGuard<'_, SimState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The names of the 16 states of an agent (the columns of `states`).
const STATE_NAMES: [&str; 16] = [
    "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "omega1", "omega2",
    "omega3", "omega4",
];

fn formula_arg(py: Python<'_>, v: &Bound<'_, PyAny>, key: &str) -> PyResult<Formula> {
    if let Ok(s) = v.extract::<String>() {
        return Formula::parse(&s).map_err(|e| input_error(py, None, Some(key), &e.to_string()));
    }
    let x: f64 = v.extract().map_err(|_| {
        input_error(
            py,
            None,
            Some(key),
            "give a number or a formula of t (a str)",
        )
    })?;
    if !x.is_finite() {
        return Err(input_error(py, None, Some(key), "must be finite"));
    }
    Ok(Formula::constant(x))
}

#[pymethods]
impl PySimulation {
    /// Builds a simulation of `scenario` (a Scenario, a dict or a path).
    /// With `trace=True` it keeps the trace (see `run`); `threads` and
    /// `seed` as `run`.
    #[new]
    #[pyo3(signature = (scenario, *, trace=false, trace_agents=None, trace_columns=None, trace_every=1, threads=1, seed=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        trace: bool,
        trace_agents: Option<Vec<String>>,
        trace_columns: Option<Vec<String>>,
        trace_every: usize,
        threads: usize,
        seed: Option<u64>,
    ) -> PyResult<Self> {
        let mut s = scenario_arg(py, scenario)?;
        if let Some(seed) = seed {
            s = Py::new(py, s.get().with_seed(seed))?;
        }
        let sr = s.get();
        let sink = trace_sink(
            py,
            sr,
            trace.then_some(TraceArgs {
                agents: trace_agents,
                columns: trace_columns,
                every: trace_every,
            }),
        )?;
        let mut sim = Simulation::with_sink(Arc::clone(&sr.sc), sink)
            .map_err(|e| input_error(py, sr.source.as_deref(), None, &e.to_string()))?;
        if threads == 0 {
            return Err(PyValueError::new_err("threads: must be at least 1"));
        }
        sim.set_threads(threads)
            .map_err(|e| PyValueError::new_err(format!("threads: {e}")))?;
        Ok(PySimulation {
            state: Mutex::new(SimState {
                sim,
                stepping: Duration::ZERO,
            }),
            scenario: s,
        })
    }

    /// Advances one integration step; returns whether the run goes on
    /// (False at t_final or after a divergence: see `failure`).
    fn step(&self, py: Python<'_>) -> bool {
        let mut st = self.lock();
        let st = &mut *st;
        let (going, wall) = py.detach(|| {
            let t0 = Instant::now();
            (st.sim.step(), t0.elapsed())
        });
        st.stepping += wall;
        going
    }

    /// Steps until the time reaches `t` (or the run ends); returns whether
    /// the run goes on. Ctrl-C stops it between chunks of steps.
    #[pyo3(signature = (t, *, progress=None))]
    fn advance_to(
        &self,
        py: Python<'_>,
        t: f64,
        progress: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        let mut st = self.lock();
        let st = &mut *st;
        let dt = st.sim.scenario().sim.dt;
        // The steps `Simulation::advance_to` takes.
        let target = ((t / dt) - 1e-9).ceil().max(0.0);
        let target = if target >= usize::MAX as f64 {
            usize::MAX
        } else {
            target as usize
        };
        let (going, wall) = stepped(py, &mut st.sim, target, progress)?;
        st.stepping += wall;
        Ok(going)
    }

    /// Steps to t_final (or a divergence) and returns the RunResult (as
    /// `run`, with `raise_on_divergence`).
    #[pyo3(signature = (*, progress=None, raise_on_divergence=true))]
    fn finish(
        &self,
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        raise_on_divergence: bool,
    ) -> PyResult<PyRunResult> {
        {
            let mut st = self.lock();
            let st = &mut *st;
            let (_, wall) = stepped(py, &mut st.sim, usize::MAX, progress)?;
            st.stepping += wall;
        }
        let r = self.result(py)?;
        let failure = self.lock().sim.failure().cloned();
        match failure {
            Some(f) if raise_on_divergence => Err(divergence_error(
                py,
                self.scenario.get().source.as_deref(),
                &f,
                r,
            )),
            _ => Ok(r),
        }
    }

    /// The result so far: status, summary (metrics up to now) and the trace
    /// kept so far (copied: the simulation can go on).
    fn result(&self, py: Python<'_>) -> PyResult<PyRunResult> {
        let st = self.lock();
        let outcome = st.sim.outcome();
        let data = st
            .sim
            .sink()
            .as_ref()
            .map(|c| TraceData::Borrowed(&c.names, &c.cols));
        PyRunResult::build(
            py,
            st.sim.scenario(),
            &outcome,
            st.stepping.as_secs_f64(),
            data,
        )
    }

    /// Replaces the leader's references from the next control instant on:
    /// each of `x`, `y`, `altitude` (up-positive), `psi` a number or a
    /// formula of t (a str, as in a scenario file); None keeps it. The
    /// leader must be flown by `kind = "leader"`.
    #[pyo3(signature = (*, x=None, y=None, altitude=None, psi=None))]
    fn set_references(
        &self,
        py: Python<'_>,
        x: Option<&Bound<'_, PyAny>>,
        y: Option<&Bound<'_, PyAny>>,
        altitude: Option<&Bound<'_, PyAny>>,
        psi: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let mut refs: [Option<Formula>; 4] = Default::default();
        for (k, (v, key)) in [(x, "x"), (y, "y"), (altitude, "altitude"), (psi, "psi")]
            .into_iter()
            .enumerate()
        {
            if let Some(v) = v {
                refs[k] = Some(formula_arg(py, v, &format!("set_references.{key}"))?);
            }
        }
        self.lock()
            .sim
            .set_leader_references(refs)
            .map_err(|e| input_error(py, None, None, &format!("set_references: {e}")))
    }

    /// The states of all agents, an (agents × 16) float64 array: the 12
    /// rigid-body states of Eq. (1) `x y z φ θ ψ u v w p q r` (z down,
    /// altitude = −z) and the 4 rotor speeds (see `state_names`). A copy.
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let st = self.lock();
        let n = st.sim.len();
        let mut flat = Vec::with_capacity(n * 16);
        for s in st.sim.states() {
            flat.extend_from_slice(&s[..]);
        }
        let a = PyArray1::from_vec(py, flat);
        a.reshape([n, 16])
    }

    /// The names of the columns of `states`.
    #[getter]
    fn state_names(&self) -> Vec<&'static str> {
        STATE_NAMES.to_vec()
    }

    /// The state of one agent (by id) as a dict name → value.
    fn state<'py>(&self, py: Python<'py>, agent: &str) -> PyResult<Bound<'py, PyDict>> {
        let st = self.lock();
        let i = st
            .sim
            .ids()
            .iter()
            .position(|id| id == agent)
            .ok_or_else(|| PyKeyError::new_err(format!("{agent}: no such agent")))?;
        let d = PyDict::new(py);
        for (name, v) in STATE_NAMES.iter().zip(st.sim.state(i).iter()) {
            d.set_item(name, *v)?;
        }
        Ok(d)
    }

    /// The agents' ids in order (the rows of `states`).
    #[getter]
    fn ids(&self) -> Vec<String> {
        self.lock().sim.ids().to_vec()
    }

    /// Current time [s].
    #[getter]
    fn time(&self) -> f64 {
        self.lock().sim.time()
    }

    /// Steps completed.
    #[getter]
    fn steps_done(&self) -> usize {
        self.lock().sim.steps_done()
    }

    /// Whether the run is over (t_final reached or diverged).
    #[getter]
    fn done(&self) -> bool {
        self.lock().sim.is_done()
    }

    /// The divergence that stopped the run as a dict (t, agent, state,
    /// value, reason), or None.
    #[getter]
    fn failure<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let st = self.lock();
        let Some(f) = st.sim.failure() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("t", f.t)?;
        d.set_item("agent", &f.agent)?;
        d.set_item("state", &f.state)?;
        d.set_item("value", f.value)?;
        d.set_item("reason", &f.reason)?;
        Ok(Some(d))
    }

    /// The scenario.
    #[getter]
    fn scenario(&self, py: Python<'_>) -> Py<PyScenario> {
        self.scenario.clone_ref(py)
    }
}

// ----------------------------------------------------------------- check

fn complex(z: &Complex64) -> num_complex_py::C {
    num_complex_py::C(z.re, z.im)
}

/// Python complex numbers from nalgebra's.
mod num_complex_py {
    use pyo3::prelude::*;
    use pyo3::types::PyComplex;

    /// A complex number on its way to Python.
    pub struct C(pub f64, pub f64);

    impl<'py> IntoPyObject<'py> for C {
        type Target = PyComplex;
        type Output = Bound<'py, PyComplex>;
        type Error = std::convert::Infallible;
        fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
            Ok(PyComplex::from_doubles(py, self.0, self.1))
        }
    }
}

fn mode_dict<'py>(py: Python<'py>, p: &ModePrediction) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("lambda", complex(&p.lambda))?;
    d.set_item("roots", (complex(&p.roots[0]), complex(&p.roots[1])))?;
    d.set_item("decay_rate", p.decay_rate)?;
    d.set_item("time_constant", p.time_constant)?;
    d.set_item("settling_time_2pct", p.settling_time_2pct)?;
    d.set_item("stable", p.is_stable())?;
    Ok(d)
}

/// The graph analysis of `rotorsync check` (the dense form, up to 5 000
/// agents) as Python objects: per graph of the schedule its edges, the
/// Laplacian L = Δ − A (a numpy array), eig(L), the followers' eigenvalues
/// λ, the predicted consensus mode of each λ per channel (for the first
/// follower's gains and vehicle), the ramp lag of x, and the delay margins
/// (`docs/delay-margins.md`; the library's GraphDelayMargins as dicts).
#[pyfunction]
fn check<'py>(py: Python<'py>, scenario: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    /// As `check --full`: the dense analysis holds N×N matrices.
    const FULL_MAX: usize = 5000;
    let s = scenario_arg(py, scenario)?;
    let s = s.get();
    let sc = &*s.sc;
    let n = sc.agents.len();
    if n > FULL_MAX {
        return Err(input_error(
            py,
            s.source.as_deref(),
            None,
            &format!(
                "check: {n} agents is beyond the limit of {FULL_MAX} for the dense analysis \
                 (N×N Laplacian, Schur decomposition); `rotorsync check` prints the sparse summary"
            ),
        ));
    }
    let out = PyDict::new(py);
    out.set_item("scenario", &sc.name)?;
    out.set_item(
        "agents",
        sc.agents.iter().map(|a| a.id.as_str()).collect::<Vec<_>>(),
    )?;
    out.set_item("leader", sc.leader.map(|l| sc.agents[l].id.as_str()))?;
    let models = follower_channel_models(sc);
    out.set_item(
        "modes_follower",
        models.as_ref().map(|(i, _)| sc.agents[*i].id.as_str()),
    )?;
    let graphs = PyList::empty(py);
    for (k, (t0, g)) in sc.graphs.iter().enumerate() {
        let gd = PyDict::new(py);
        gd.set_item("t_start", *t0)?;
        let edges: Vec<(&str, &str, f64)> = g
            .edges()
            .map(|(a, b, w)| (sc.agents[a].id.as_str(), sc.agents[b].id.as_str(), w))
            .collect();
        gd.set_item("edges", edges)?;
        let l = g.laplacian();
        let mut flat = Vec::with_capacity(n * n);
        for i in 0..l.nrows() {
            for j in 0..l.ncols() {
                flat.push(l[(i, j)]);
            }
        }
        gd.set_item(
            "laplacian",
            PyArray1::from_vec(py, flat).reshape([l.nrows(), l.ncols()])?,
        )?;
        match g.laplacian_eigenvalues() {
            Ok(ev) => gd.set_item("eigenvalues", ev.iter().map(complex).collect::<Vec<_>>())?,
            Err(e) => gd.set_item("eigenvalues_error", e.to_string())?,
        }
        let lambdas = match sc.leader {
            Some(l) => {
                gd.set_item("roots", vec![sc.agents[l].id.as_str()])?;
                g.reduced_laplacian_eigenvalues(l)
            }
            None => {
                let roots: Vec<&str> = g
                    .spanning_tree_roots()
                    .iter()
                    .map(|&i| sc.agents[i].id.as_str())
                    .collect();
                gd.set_item("roots", roots)?;
                g.laplacian_eigenvalues()
                    .map(|v| v.into_iter().filter(|z| z.norm() > 1e-9).collect())
            }
        };
        match lambdas {
            Ok(lambdas) => {
                gd.set_item(
                    "followers_eigenvalues",
                    lambdas.iter().map(complex).collect::<Vec<_>>(),
                )?;
                if let Some((_, m)) = &models {
                    let modes = PyDict::new(py);
                    for c in Channel::ALL {
                        let list = PyList::empty(py);
                        for p in m[c].predict(&lambdas) {
                            list.append(mode_dict(py, &p)?)?;
                        }
                        modes.set_item(c.name(), list)?;
                    }
                    gd.set_item("modes", modes)?;
                    gd.set_item(
                        "ramp_lag_x",
                        rotorsync::graph::ramp_lag(m[Channel::X].a, m[Channel::X].c, 1.0),
                    )?;
                }
            }
            Err(e) => gd.set_item("followers_eigenvalues_error", e.to_string())?,
        }
        match rotorsync::graph::delay::graph_delay_margins(sc, k, Analysis::Dense) {
            Ok(m) => {
                let text = serde_json::to_string(&m)
                    .map_err(|e| PyValueError::new_err(format!("delay margins: {e}")))?;
                let d = json_to_py(py, &text)?;
                let d = d.bind(py);
                d.set_item("binding", m.binding().name())?;
                d.set_item("binding_sampled", m.binding_sampled().name())?;
                d.set_item("follower", sc.agents[m.follower].id.as_str())?;
                gd.set_item("delay_margins", d)?;
            }
            Err(DelayMarginError::NoFollower) => gd.set_item("delay_margins", None::<()>)?,
            Err(e) => gd.set_item("delay_margins_error", e.to_string())?,
        }
        graphs.append(gd)?;
    }
    out.set_item("graphs", graphs)?;
    Ok(out)
}

// ----------------------------------------------------------------- tune

fn tune_err(msg: String) -> PyErr {
    TuneError::new_err(msg)
}

/// The result of `tune`: the best point (as the CLI's `summary.json`'s
/// `best`), the history, the run's counters.
#[pyclass(name = "TuneResult", module = "rotorsync", frozen, get_all)]
struct PyTuneResult {
    /// The problem's name.
    problem: String,
    /// `ga`, `cmaes` or `de`.
    optimizer: String,
    /// The seed used.
    seed: u64,
    /// Best objective as seen by the optimizer (bit-exact with the CLI's).
    best_objective: f64,
    /// The best point in the unit cube.
    best_unit: Vec<f64>,
    /// Parameter path → physical value at the best point.
    best_parameters: Py<PyDict>,
    /// The best point re-evaluated: its metrics (dict) or None.
    best_metrics: Py<PyAny>,
    /// Why the best point's run failed, or None.
    best_failed: Option<String>,
    /// The base scenario's objective.
    base_objective: f64,
    /// The tuned scenario as TOML (the CLI's `best.toml` without its
    /// comment header).
    best_toml: String,
    /// One dict per generation: generation, best, mean, worst,
    /// evaluations, wall_time_s.
    history: Py<PyList>,
    /// Evaluations.
    evaluations: usize,
    /// Why the optimizer stopped, or None if it was stopped.
    stop_reason: Option<String>,
    /// Wall time [s].
    wall_time_s: f64,
    /// Threads used.
    threads: usize,
}

#[pymethods]
impl PyTuneResult {
    fn __repr__(&self) -> String {
        format!(
            "TuneResult({:?}: {} seed {}, best objective {}, {} evaluations)",
            self.problem, self.optimizer, self.seed, self.best_objective, self.evaluations
        )
    }
}

/// A long call's hook back into Python: the progress callback and Ctrl-C,
/// served between batches from the thread that runs them. What either
/// raises is kept and the stop flag set (the executor stops after the
/// batch); the call raises it once the executor has returned.
struct ProgressHook {
    callback: Option<Py<PyAny>>,
    stop: Arc<AtomicBool>,
    error: Mutex<Option<PyErr>>,
}

impl ProgressHook {
    fn new(callback: Option<Py<PyAny>>) -> Self {
        ProgressHook {
            callback,
            stop: Arc::new(AtomicBool::new(false)),
            error: Mutex::new(None),
        }
    }

    /// Checks for Ctrl-C, then calls the callback with the dict `fill` writes.
    fn report(&self, fill: impl FnOnce(&Bound<'_, PyDict>) -> PyResult<()>) {
        Python::attach(|py| {
            let res = py.check_signals().and_then(|()| match &self.callback {
                None => Ok(()),
                Some(cb) => {
                    let d = PyDict::new(py);
                    fill(&d)?;
                    cb.bind(py).call1((d,)).map(|_| ())
                }
            });
            if let Err(e) = res {
                *self.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                self.stop.store(true, Ordering::SeqCst);
            }
        });
    }

    /// What the callback or Ctrl-C raised, if anything.
    fn raised(&self) -> Option<PyErr> {
        self.error.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// An executor's error as Python's: `threads: …` for no threads, else
/// `new`'s (TuneError, StudyError) naming `file`.
fn exec_error(py: Python<'_>, new: fn(String) -> PyErr, file: &str, e: ExecError) -> PyErr {
    match e {
        ExecError::NoThreads => PyValueError::new_err("threads: must be at least 1"),
        other => plain_error(py, new, file, other.to_string()),
    }
}

/// The observer of a tuning run: the progress hook after each generation.
struct PyObserver(ProgressHook);

impl Observer for PyObserver {
    fn on_generation(&mut self, r: &Report<'_>) {
        self.0.report(|d| {
            d.set_item("generation", r.row.generation)?;
            d.set_item("max_generations", r.plan.max_generations)?;
            d.set_item("best", r.row.best)?;
            d.set_item("mean", r.row.mean)?;
            d.set_item("worst", r.row.worst)?;
            d.set_item("evaluations", r.row.evaluations)?;
            d.set_item("evaluations_per_s", r.evaluations_per_s)?;
            d.set_item("eta_s", r.eta_s)
        });
    }
}

/// The error of a file loaded with its base scenario (a tuning or a study
/// file): `new` makes the exception (TuneError, StudyError) from the CLI's
/// one-line message; `source`, `field` and `reason` are set on it.
fn file_error(
    py: Python<'_>,
    new: fn(String) -> PyErr,
    file: &str,
    base_dir: &Path,
    e: LibTuneError,
) -> PyErr {
    let (msg, field, reason) = match e {
        LibTuneError::Tuning(e) => {
            let (field, reason) = match &e {
                LibScenarioError::Field { field, reason } => (Some(field.clone()), reason.clone()),
                LibScenarioError::Syntax { message, .. } => (None, message.clone()),
            };
            (format!("{file}: {e}"), field, reason)
        }
        LibTuneError::Load { path, reason } => (
            format!(
                "{file}: field `scenario`: cannot read {}: {reason}",
                base_dir.join(&path).display()
            ),
            Some("scenario".to_string()),
            reason,
        ),
        LibTuneError::Base { path, error } => {
            let (field, reason) = match &error {
                LibScenarioError::Field { field, reason } => (Some(field.clone()), reason.clone()),
                LibScenarioError::Syntax { message, .. } => (None, message.clone()),
            };
            (
                format!("{}: {error}", base_dir.join(path).display()),
                field,
                reason,
            )
        }
    };
    let err = new(msg);
    set(&err, py, "source", file.to_string());
    set(&err, py, "field", field);
    set(&err, py, "reason", reason);
    err
}

/// An error about a file as a whole (`new`: its exception), with
/// `source`, `field` (None) and `reason` set.
fn plain_error(py: Python<'_>, new: fn(String) -> PyErr, file: &str, msg: String) -> PyErr {
    let err = new(format!("{file}: {msg}"));
    set(&err, py, "source", file.to_string());
    set(&err, py, "field", None::<String>);
    set(&err, py, "reason", msg);
    err
}

/// Tunes a scenario's parameters as `rotorsync tune FILE` does, and
/// returns the same best point for the same seed (on any number of
/// threads). `file`: a tuning file (docs/tuning.md). `seed`, `optimizer`
/// (`ga`, `cmaes`, `de`), `population`, `generations`: the CLI's
/// overrides. `threads`: default all cores. `progress`: called after each
/// generation with a dict (generation, max_generations, best, mean,
/// worst, evaluations, evaluations_per_s, eta_s); an exception it raises,
/// or Ctrl-C, stops the run after that generation and is raised.
///
/// Raises TuneError for a bad tuning file, base scenario or override.
#[pyfunction]
#[pyo3(signature = (file, *, seed=None, optimizer=None, population=None, generations=None, threads=None, progress=None, limits=None))]
#[allow(clippy::too_many_arguments)]
fn tune(
    py: Python<'_>,
    file: PathBuf,
    seed: Option<u64>,
    optimizer: Option<String>,
    population: Option<usize>,
    generations: Option<usize>,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
    limits: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyTuneResult> {
    use rotorsync::tune::TuningProblem;
    let limits = limits_arg(limits)?;
    let shown = file.display().to_string();
    let text = read_input(&file, &limits).map_err(|e| plain_error(py, tune_err, &shown, e))?;
    let stem = file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("tuning")
        .to_string();
    let dir = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let problem = TuningProblem::from_toml_str_limited(
        &text,
        &stem,
        |p| read_input(&dir.join(p), &limits),
        &limits,
    )
    .map_err(|e| file_error(py, tune_err, &shown, &dir, e))?;
    let threads = match threads {
        Some(0) => return Err(PyValueError::new_err("threads: must be at least 1")),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    let cfg = problem
        .optimizer
        .with_overrides(problem.dim(), optimizer.as_deref(), population, generations)
        .map_err(|e| plain_error(py, tune_err, &shown, format!("optimizer: {e}")))?;
    problem.check_budget(&cfg).map_err(|e| {
        plain_error(
            py,
            tune_err,
            &shown,
            format!("population/generations: {e} (optimizer {})", cfg.kind()),
        )
    })?;
    cfg.build(problem.dim(), 0, None).map_err(|e| {
        plain_error(
            py,
            tune_err,
            &shown,
            format!("population/generations: {e} (optimizer {})", cfg.kind()),
        )
    })?;
    let seed = seed.unwrap_or(problem.seed);
    let mut run = problem
        .start(&cfg, seed)
        .map_err(|e| plain_error(py, tune_err, &shown, e.to_string()))?
        .with_label(shown.clone());
    let mut observer = PyObserver(ProgressHook::new(progress));
    let stop = Arc::clone(&observer.0.stop);
    let (outcome, best, base) = py.detach(|| {
        let outcome = Executor::new()
            .threads(threads)
            .stop_flag(Arc::clone(&stop))
            .run(&mut run, |x| problem.objective(x), &mut observer);
        let (best_x, best_objective) = run
            .best()
            .unwrap_or_else(|| (vec![0.5; problem.dim()], f64::INFINITY));
        let best = outcome
            .as_ref()
            .ok()
            .filter(|o| matches!(o.stop, Stop::Finished(_)))
            .map(|_| (problem.evaluate(&best_x), best_x, best_objective));
        let base = best.as_ref().map(|_| problem.evaluate_base());
        (outcome, best, base)
    });
    if let Some(e) = observer.0.raised() {
        return Err(e);
    }
    let outcome = outcome.map_err(|e| exec_error(py, tune_err, &shown, e))?;
    let (Some((best_eval, best_x, best_objective)), Some(base)) = (best, base) else {
        return Err(plain_error(
            py,
            tune_err,
            &shown,
            format!(
                "the run stopped before the optimizer finished ({:?})",
                outcome.stop
            ),
        ));
    };
    let params = PyDict::new(py);
    for (p, v) in problem.parameters.iter().zip(&best_eval.values) {
        params.set_item(&p.path, *v)?;
    }
    let best_metrics = match &best_eval.metrics {
        Some(m) => json_to_py(
            py,
            &serde_json::to_string(m).map_err(|e| PyValueError::new_err(e.to_string()))?,
        )?,
        None => py.None(),
    };
    let history = PyList::empty(py);
    for r in run.history() {
        let d = PyDict::new(py);
        d.set_item("generation", r.generation)?;
        d.set_item("best", r.best)?;
        d.set_item("mean", r.mean)?;
        d.set_item("worst", r.worst)?;
        d.set_item("evaluations", r.evaluations)?;
        d.set_item("wall_time_s", r.wall_time_s)?;
        history.append(d)?;
    }
    let best_toml = toml::to_string(&problem.apply(&best_x))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(PyTuneResult {
        problem: problem.name.clone(),
        optimizer: run.config().kind().to_string(),
        seed: run.seed(),
        best_objective,
        best_unit: best_x,
        best_parameters: params.unbind(),
        best_metrics,
        best_failed: best_eval.failed.clone(),
        base_objective: base.objective,
        best_toml,
        history: history.unbind(),
        evaluations: run.evaluations(),
        stop_reason: run.stop_reason().map(|r| r.to_string()),
        wall_time_s: run.wall_time_s(),
        threads,
    })
}

// ----------------------------------------------------------------- module

/// The native module `rotorsync._rotorsync` (use `import rotorsync`).
#[pymodule]
fn _rotorsync(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("RotorsyncError", py.get_type::<RotorsyncError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("DivergenceError", py.get_type::<DivergenceError>())?;
    m.add("TuneError", py.get_type::<TuneError>())?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PyRunResult>()?;
    m.add_class::<PySimulation>()?;
    m.add_class::<PyTuneResult>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add("STATE_NAMES", STATE_NAMES.to_vec())?;
    m.add("TRACE_COLUMNS", rotorsync::sim::AGENT_COLUMNS.to_vec())?;
    study::register(m)
}
