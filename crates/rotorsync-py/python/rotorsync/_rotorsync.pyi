"""Type stubs of the native module rotorsync._rotorsync (see docs/python.md)."""

import os
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

ScenarioLike = Union["Scenario", Mapping[str, Any], str, os.PathLike[str]]
Limits = Mapping[str, float]

STATE_NAMES: list[str]
"""The 16 states of an agent, the columns of Simulation.states."""
TRACE_COLUMNS: list[str]
"""The per-agent trace columns (x … psi_ref), as in trace.csv."""

class RotorsyncError(Exception):
    """Base class of rotorsync's errors."""

class ScenarioError(RotorsyncError):
    """A scenario that cannot be used; the message is the CLI's one line."""

    source: Optional[str]
    """The file, or None for a TOML string or a dict."""
    field: Optional[str]
    """The field's path (``agents[1].vehicle.m``), None for a syntax error."""
    reason: str
    line: Optional[int]
    column: Optional[int]

class DivergenceError(RotorsyncError):
    """The simulation diverged."""

    t: float
    """Time of the last good state [s]."""
    agent: str
    state: str
    """The state's name (``theta``), or a formula's key."""
    value: float
    reason: str
    result: "RunResult"
    """The result up to there (its trace ends at the last good state)."""

class TuneError(RotorsyncError):
    """A tuning file, its base scenario or a tuning setting cannot be used."""

    source: str
    field: Optional[str]
    reason: str

class Scenario:
    """A validated scenario."""

    @staticmethod
    def from_file(path: Union[str, os.PathLike[str]], *, limits: Optional[Limits] = None) -> "Scenario":
        """Loads a scenario file (TOML); files it names are read relative to it."""
    @staticmethod
    def from_toml(
        text: str,
        *,
        name: str = "scenario",
        base_dir: Optional[Union[str, os.PathLike[str]]] = None,
        limits: Optional[Limits] = None,
    ) -> "Scenario":
        """Validates TOML text."""
    @staticmethod
    def from_dict(
        d: Mapping[str, Any],
        *,
        name: str = "scenario",
        base_dir: Optional[Union[str, os.PathLike[str]]] = None,
        limits: Optional[Limits] = None,
    ) -> "Scenario":
        """Validates a dict with the file's structure (as tomllib.loads gives)."""
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def agents(self) -> list[str]:
        """Agent ids in file order."""
    @property
    def leader(self) -> Optional[str]: ...
    @property
    def dt(self) -> float: ...
    @property
    def t_final(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def source(self) -> Optional[str]: ...
    def with_seed(self, seed: int) -> "Scenario":
        """A copy with [sim] seed replaced."""

class RunResult:
    """The result of a run."""

    status: str
    """``"ok"`` or the divergence in one line."""
    summary: dict[str, Any]
    """The content of the CLI's summary.json."""
    columns: list[str]
    """Trace column names, ``t`` first (empty without a trace)."""
    steps: int
    t_end: float
    wall_time_s: float
    @property
    def ok(self) -> bool: ...
    @property
    def trace(self) -> Optional[dict[str, npt.NDArray[np.float64]]]:
        """Column name → float64 array (the Rust buffers, not copies)."""
    def __getitem__(self, name: str) -> npt.NDArray[np.float64]: ...
    def to_pandas(self) -> Any:
        """The trace as a pandas.DataFrame."""
    def to_polars(self) -> Any:
        """The trace as a polars.DataFrame."""

class Simulation:
    """A run driven from Python."""

    def __init__(
        self,
        scenario: ScenarioLike,
        *,
        trace: bool = False,
        trace_agents: Optional[Sequence[str]] = None,
        trace_columns: Optional[Sequence[str]] = None,
        trace_every: int = 1,
        threads: int = 1,
        seed: Optional[int] = None,
    ) -> None: ...
    def step(self) -> bool:
        """One integration step; whether the run goes on."""
    def advance_to(self, t: float, *, progress: Optional[Callable[[float, float], Any]] = None) -> bool:
        """Steps until time t; whether the run goes on."""
    def finish(
        self,
        *,
        progress: Optional[Callable[[float, float], Any]] = None,
        raise_on_divergence: bool = True,
    ) -> RunResult:
        """Steps to t_final and returns the result."""
    def result(self) -> RunResult:
        """The result so far (the trace copied)."""
    def set_references(
        self,
        *,
        x: Optional[Union[float, str]] = None,
        y: Optional[Union[float, str]] = None,
        altitude: Optional[Union[float, str]] = None,
        psi: Optional[Union[float, str]] = None,
    ) -> None:
        """Replaces the leader's references (numbers or formulas of t)."""
    @property
    def states(self) -> npt.NDArray[np.float64]:
        """(agents × 16) array, columns STATE_NAMES."""
    @property
    def state_names(self) -> list[str]: ...
    def state(self, agent: str) -> dict[str, float]: ...
    @property
    def ids(self) -> list[str]: ...
    @property
    def time(self) -> float: ...
    @property
    def steps_done(self) -> int: ...
    @property
    def done(self) -> bool: ...
    @property
    def failure(self) -> Optional[dict[str, Any]]: ...
    @property
    def scenario(self) -> Scenario: ...

class TuneResult:
    """The result of tune()."""

    problem: str
    optimizer: str
    seed: int
    best_objective: float
    best_unit: list[float]
    best_parameters: dict[str, float]
    best_metrics: Optional[dict[str, Any]]
    best_failed: Optional[str]
    base_objective: float
    best_toml: str
    history: list[dict[str, float]]
    evaluations: int
    stop_reason: Optional[str]
    wall_time_s: float
    threads: int

def run(
    scenario: ScenarioLike,
    *,
    trace: bool = True,
    trace_agents: Optional[Sequence[str]] = None,
    trace_columns: Optional[Sequence[str]] = None,
    trace_every: int = 1,
    threads: int = 1,
    seed: Optional[int] = None,
    progress: Optional[Callable[[float, float], Any]] = None,
    raise_on_divergence: bool = True,
) -> RunResult:
    """Runs a scenario to t_final with the GIL released."""

def check(scenario: ScenarioLike) -> dict[str, Any]:
    """The graph analysis of `rotorsync check` (dense, up to 5 000 agents)."""

def tune(
    file: Union[str, os.PathLike[str]],
    *,
    seed: Optional[int] = None,
    optimizer: Optional[str] = None,
    population: Optional[int] = None,
    generations: Optional[int] = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[dict[str, float]], Any]] = None,
    limits: Optional[Limits] = None,
) -> TuneResult:
    """Tunes as `rotorsync tune FILE`: the same best for a seed."""

PathLike = Union[str, os.PathLike[str]]

class StudyError(RotorsyncError):
    """A study file, its base scenario, a study folder or a sweep setting cannot be used."""

    source: str
    field: Optional[str]
    reason: str

class Study:
    """A study (docs/studies.md), loaded and checked; picklable with its files' texts."""

    @staticmethod
    def from_file(path: PathLike, *, limits: Optional[Limits] = None) -> "Study":
        """Loads a study file; its base scenario is read relative to it."""
    @staticmethod
    def from_toml(
        text: str,
        *,
        name: str = "study",
        base_dir: Optional[PathLike] = None,
        limits: Optional[Limits] = None,
    ) -> "Study":
        """A study from its TOML text; `base_dir`: where its base scenario's path is relative to."""
    name: str
    description: str
    seed: int
    runs: int
    points: int
    replicates: int
    design: str
    parameters: list[str]
    metrics: list[str]
    fingerprint: str
    source: Optional[str]
    info: dict[str, Any]
    """The content of study.json."""
    columns: list[str]
    """The columns of runs.csv."""
    def run_csv(self, indices: Sequence[int], *, threads: int = 1) -> bytes:
        """The runs.csv lines (no header) of these runs, in the order given."""

class SweepResult:
    """The result of a sweep: every row in run order, the summary, the folder."""

    name: str
    shard: str
    out: Optional[os.PathLike[str]]
    runs: int
    ok: int
    diverged: int
    invalid: int
    success_rate: Optional[float]
    summary: dict[str, Any]
    """summary.json's `summary`."""
    study: dict[str, Any]
    """study.json."""
    rows: list[dict[str, Any]]
    wall_time_s: float
    threads: int
    def csv(self) -> bytes:
        """The text of runs.csv, as the CLI writes it."""
    def columns(self) -> dict[str, Union[npt.NDArray[Any], list[Optional[str]]]]: ...
    def to_pandas(self) -> Any: ...
    def to_polars(self) -> Any: ...
    def write(self, out: PathLike) -> os.PathLike[str]:
        """Writes study.json, runs.csv, checkpoint.json, summary.json (the CLI's bytes)."""

class SweepWriter:
    """A study's output folder (or memory), filled in run order by whoever runs the runs."""

    def __init__(
        self,
        study: Union[Study, PathLike],
        *,
        out: Optional[PathLike] = None,
        resume: Optional[PathLike] = None,
        shard: Optional[str] = None,
    ) -> None: ...
    study: Study
    done: int
    runs: int
    def pending(self) -> list[int]:
        """Run indices still to run, in the order their rows are expected."""
    def push_csv(self, data: bytes) -> None:
        """Lines of runs.csv for the next pending runs, in order; then a checkpoint."""
    def finish(self, *, threads: int = 1) -> SweepResult:
        """The result once every run is done (summary.json written)."""

def sweep(
    study: Union[Study, PathLike],
    *,
    out: Optional[PathLike] = None,
    resume: Optional[PathLike] = None,
    shard: Optional[str] = None,
    threads: Optional[int] = None,
    batch: Optional[int] = None,
    progress: Optional[Callable[[dict[str, float]], Any]] = None,
    limits: Optional[Limits] = None,
) -> SweepResult:
    """Runs a study as `rotorsync sweep FILE`: the same rows and files."""
