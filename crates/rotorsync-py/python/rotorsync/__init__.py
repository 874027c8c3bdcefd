"""rotorsync: simulate and tune consensus formation flight of 6-DoF
quadrotor swarms from Python (the Rust library, through PyO3).

    import rotorsync as rs
    res = rs.run("scenarios/paper/consensus.toml")
    res.status, res.summary["metrics"]["opi"], res["F1.x"], res.to_pandas()

Scenarios come from a file (a path), a TOML string
(``Scenario.from_toml``) or a dict (``Scenario.from_dict``), validated as
the CLI validates them. ``Simulation`` steps a run from Python; ``check``
is the graph analysis of ``rotorsync check``; ``tune`` the tuner of
``rotorsync tune``; ``Study`` and ``sweep`` the studies of ``rotorsync
sweep`` (the same rows and files), and ``rotorsync.distributed`` runs them
as Ray tasks or on any futures executor. Errors are ``ScenarioError``
(with the field path), ``DivergenceError`` (time, agent, state),
``TuneError`` and ``StudyError``. See docs/python.md.
"""

from ._rotorsync import (  # noqa: F401 (re-exported)
    STATE_NAMES,
    TRACE_COLUMNS,
    DivergenceError,
    RotorsyncError,
    RunResult,
    Scenario,
    ScenarioError,
    Simulation,
    Study,
    StudyError,
    SweepResult,
    SweepWriter,
    TuneError,
    TuneResult,
    check,
    run,
    sweep,
    tune,
)

__all__ = [
    "STATE_NAMES",
    "TRACE_COLUMNS",
    "DivergenceError",
    "RotorsyncError",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "Study",
    "StudyError",
    "SweepResult",
    "SweepWriter",
    "TuneError",
    "TuneResult",
    "check",
    "run",
    "sweep",
    "tune",
]

__version__ = "0.1.0"
