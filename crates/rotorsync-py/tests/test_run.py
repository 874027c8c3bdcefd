"""run(): the numpy trace and the summary equal the CLI's files, value for
value; stepping a Simulation equals run; the numpy columns are the Rust
buffers (no per-value conversion)."""

import math

import numpy as np
import pytest

import rotorsync as rs
from conftest import read_csv_columns, read_json

CONSENSUS = "scenarios/paper/consensus.toml"
# Fields of summary.json that are wall-clock measurements.
WALL = {"wall_time_s", "agent_steps_per_s"}


def same(a, b):
    """Equal JSON values, NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def test_trace_and_summary_equal_the_cli(root, cli, tmp_path):
    out = tmp_path / "cli"
    p = cli("run", root / CONSENSUS, "--out", out, "--quiet")
    assert p.returncode == 0, p.stderr
    csv = read_csv_columns(out / "trace.csv")
    res = rs.run(root / CONSENSUS)
    assert res.status == "ok" and res.ok
    assert res.columns == list(csv)
    for name, values in csv.items():
        col = res[name]
        assert col.dtype == np.float64 and col.shape == (len(values),), name
        # Value for value, bit for bit.
        assert np.array_equal(col, np.array(values)), name
    summary = read_json(out / "summary.json")
    assert set(res.summary) == set(summary)
    for k in summary:
        if k not in WALL:
            assert same(res.summary[k], summary[k]), k
    assert res.summary["metrics"]["opi"] > 0


def test_trace_selection_equals_the_cli(root, cli, tmp_path):
    out = tmp_path / "cli"
    args = ["--trace-agents", "F1,F2", "--trace-columns", "x,altitude", "--trace-every", "7"]
    p = cli("run", root / CONSENSUS, "--out", out, "--quiet", *args)
    assert p.returncode == 0, p.stderr
    csv = read_csv_columns(out / "trace.csv")
    res = rs.run(
        root / CONSENSUS,
        trace_agents=["F1", "F2"],
        trace_columns=["x", "altitude"],
        trace_every=7,
    )
    assert res.columns == list(csv) == ["t", "F1.x", "F1.altitude", "F2.x", "F2.altitude"]
    for name, values in csv.items():
        assert np.array_equal(res[name], np.array(values)), name


def test_columns_are_the_rust_buffers():
    res = rs.run(CONSENSUS_DICT)
    t = res["t"]
    # A numpy array over memory it does not own (the Rust Vec), not a copy.
    assert not t.flags["OWNDATA"] and t.base is not None
    assert t.flags["C_CONTIGUOUS"]
    df = res.to_pandas()
    assert list(df.columns) == res.columns
    assert np.array_equal(df["F1.x"].to_numpy(), res["F1.x"])


def test_to_polars():
    pl = pytest.importorskip("polars")
    res = rs.run(CONSENSUS_DICT)
    df = res.to_polars()
    assert isinstance(df, pl.DataFrame)
    assert df.columns == res.columns and df.height == len(res["t"])
    assert np.array_equal(df["F2.y"].to_numpy(), res["F2.y"])


def test_no_trace():
    res = rs.run(CONSENSUS_DICT, trace=False)
    assert res.trace is None and res.columns == []
    with pytest.raises(KeyError):
        res["t"]


CONSENSUS_DICT = {
    "name": "small",
    "sim": {"dt": 0.001, "t_final": 1.5, "record_every": 5},
    "agents": [
        {
            "id": "L",
            "initial": {"x": 0.001, "y": 0.001, "altitude": 0.001},
            "controller": {"kind": "leader", "references": {"x": "1", "altitude": "u(t)"}},
        },
        {"id": "F1", "initial": {"x": 0.5, "y": 0.5}, "controller": {"kind": "follower"}},
        {"id": "F2", "initial": {"x": -0.5, "y": -0.5}, "controller": {"kind": "follower"}},
    ],
    "graph": {
        "edges": [
            {"from": "L", "to": "F1"},
            {"from": "L", "to": "F2"},
            {"from": "F1", "to": "F2"},
            {"from": "F2", "to": "F1"},
        ]
    },
}


def assert_same_result(a, b):
    assert a.columns == b.columns
    for name in a.columns:
        assert np.array_equal(a[name], b[name]), name
    for k in a.summary:
        if k not in WALL:
            assert same(a.summary[k], b.summary[k]), k


def test_stepping_to_t_final_equals_run(root):
    ref = rs.run(root / CONSENSUS)
    sim = rs.Simulation(root / CONSENSUS, trace=True)
    # A mix of single steps and advances, at times that fall between steps.
    for _ in range(17):
        assert sim.step()
    assert sim.advance_to(0.5)
    assert sim.time == pytest.approx(0.5)
    assert sim.advance_to(3.2571)
    states = sim.states
    assert states.shape == (3, 16) and sim.ids == ["L", "F1", "F2"]
    assert states[1, 0] == sim.state("F1")["x"]
    res = sim.finish()
    assert sim.done and not sim.step()
    assert_same_result(res, ref)


def test_references_changed_between_steps():
    ref = rs.run(CONSENSUS_DICT)
    # Setting the file's own reference again changes nothing, bit for bit.
    sim = rs.Simulation(CONSENSUS_DICT, trace=True)
    sim.advance_to(0.5)
    sim.set_references(x=1.0)
    assert_same_result(sim.finish(), ref)
    # Moving the leader to x = 3 at t = 0.5 moves it, and the team follows.
    sim = rs.Simulation(CONSENSUS_DICT, trace=True)
    sim.advance_to(0.5)
    sim.set_references(x=3.0, y="0.5*(t-0.5)")
    res = sim.finish()
    assert res["L.x_ref"][-1] == 3.0
    assert res["L.y_ref"][-1] == pytest.approx(0.5, abs=2e-3)  # the last control instant's
    assert res["L.x"][-1] > ref["L.x"][-1] + 0.2
    assert res["F1.x"][-1] > ref["F1.x"][-1] + 0.01  # moving towards it
    # Before the change, the same run.
    k = int(np.searchsorted(res["t"], 0.5))
    assert np.array_equal(res["L.x"][:k], ref["L.x"][:k])


def test_set_references_refuses_bad_input():
    sim = rs.Simulation(CONSENSUS_DICT)
    with pytest.raises(rs.ScenarioError) as e:
        sim.set_references(x="1/(")
    assert e.value.field == "set_references.x"
    with pytest.raises(rs.ScenarioError):
        sim.set_references(psi=float("nan"))


def test_same_seed_same_result_on_any_thread_count():
    a = rs.run(CONSENSUS_DICT, threads=1)
    b = rs.run(CONSENSUS_DICT, threads=2)
    assert_same_result(a, b)


def test_progress_callback_and_its_exception():
    seen = []
    rs.run(CONSENSUS_DICT, progress=lambda t, t_final: seen.append((t, t_final)))
    assert seen and seen[-1] == (1.5, 1.5)
    assert all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))

    class Stop(Exception):
        pass

    def stop(t, t_final):
        raise Stop

    # An exception in the callback stops the run and propagates (as
    # Ctrl-C's KeyboardInterrupt does from the same place).
    with pytest.raises(Stop):
        rs.run(CONSENSUS_DICT, progress=stop)
