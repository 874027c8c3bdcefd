"""Scenarios from a dict equal the same TOML; bad input raises
ScenarioError naming the field, with the CLI's message; divergence raises
DivergenceError with time, agent and state."""

import copy
import tomllib

import numpy as np
import pytest

import rotorsync as rs
from test_run import CONSENSUS_DICT, assert_same_result

FIXTURES = "crates/rotorsync-cli/tests/fixtures"


def to_toml(d, prefix=""):
    """A minimal TOML writer for the test's dicts (tables, arrays of
    tables, inline values)."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, dict):
            return "{ " + ", ".join(f'"{k}" = {val(x)}' for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v) and k == "agents":
            tables.append((k, v, True))
        else:
            lines.append(f'"{k}" = {val(v)}')
    for k, v, array in tables:
        name = f"{prefix}{k}"
        for t in v if array else [v]:
            lines.append(f"[[{name}]]" if array else f"[{name}]")
            lines.extend(f'"{a}" = {val(b)}' for a, b in t.items())
    return "\n".join(lines) + "\n"


def test_dict_and_toml_give_the_same_scenario():
    text = to_toml(CONSENSUS_DICT)
    assert tomllib.loads(text) == CONSENSUS_DICT
    a = rs.Scenario.from_dict(CONSENSUS_DICT)
    b = rs.Scenario.from_toml(text)
    assert (a.name, a.agents, a.dt, a.t_final, a.steps) == (b.name, b.agents, b.dt, b.t_final, b.steps)
    assert_same_result(rs.run(a), rs.run(b))


def test_a_file_read_as_a_dict_gives_the_same_run(root):
    path = root / "scenarios/paper/consensus.toml"
    d = tomllib.loads(path.read_text())
    a = rs.run(rs.Scenario.from_dict(d, name="consensus"), trace_every=50)
    b = rs.run(path, trace_every=50)
    assert_same_result(a, b)


def bad(d, path, value):
    d = copy.deepcopy(d)
    keys = path.split(".")
    at = d
    for k in keys[:-1]:
        at = at[int(k)] if isinstance(at, list) else at[k]
    at[keys[-1]] = value
    return d


@pytest.mark.parametrize(
    "path, value, field, words",
    [
        ("agents.1.vehicle", {"m": -1.0}, "agents[1].vehicle.m", "positive"),
        ("sim.dt", 0.0, "sim.dt", ""),
        ("sim.sede", 1, "sim", "unknown field `sede`"),
        ("agents.0.controller", {"kind": "pilot"}, "agents[0].controller", "pilot"),
        ("agents.2.id", "F1", "agents[2].id", "F1"),
    ],
)
def test_bad_input_raises_scenario_error_naming_the_field(path, value, field, words):
    d = bad(CONSENSUS_DICT, path, value)
    with pytest.raises(rs.ScenarioError) as e:
        rs.Scenario.from_dict(d)
    assert e.value.field is not None and e.value.field.startswith(field), e.value.field
    msg = str(e.value)
    assert "\n" not in msg and f"`{e.value.field}`" in msg and words in msg
    # The TOML of the same dict gives the same error.
    with pytest.raises(rs.ScenarioError) as t:
        rs.Scenario.from_toml(to_toml(d))
    assert str(t.value) == msg and t.value.field == e.value.field


def test_a_python_value_toml_cannot_hold():
    with pytest.raises(rs.ScenarioError) as e:
        rs.Scenario.from_dict(bad(CONSENSUS_DICT, "sim.dt", None))
    assert e.value.field == "sim.dt" and "NoneType" in str(e.value)


@pytest.mark.parametrize(
    "fixture",
    ["negative_inertia.toml", "unknown_agent_key.toml", "syntax_error.toml", "zero_dt.toml"],
)
def test_file_errors_are_the_cli_line(root, cli, tmp_path, fixture):
    path = root / FIXTURES / fixture
    p = cli("run", path, "--out", tmp_path / "o", "--quiet")
    assert p.returncode == 2
    line = p.stderr.strip()
    assert line.startswith("error: ")
    with pytest.raises(rs.ScenarioError) as e:
        rs.run(path)
    assert str(e.value) == line[len("error: "):]
    assert e.value.source == str(path)
    if fixture == "syntax_error.toml":
        assert e.value.field is None and e.value.line >= 1 and e.value.column >= 1
    else:
        assert e.value.field


def test_missing_file():
    with pytest.raises(rs.ScenarioError) as e:
        rs.Scenario.from_file("no/such/file.toml")
    assert str(e.value).startswith("no/such/file.toml: cannot read")


def test_divergence_raises_divergence_error(root, cli, tmp_path):
    path = root / FIXTURES / "diverges.toml"
    p = cli("run", path, "--out", tmp_path / "o", "--quiet")
    assert p.returncode == 3
    with pytest.raises(rs.DivergenceError) as e:
        rs.run(path)
    err = e.value
    assert (err.agent, err.state) == ("Flipper", "theta")
    assert abs(err.value) > 0 and err.t > 0 and err.reason
    assert str(err) in p.stderr
    # The result up to there: its trace ends at the last good state.
    res = err.result
    assert not res.ok and "diverged" in res.status
    assert res.summary["failure"]["agent"] == "Flipper"
    assert res["t"][-1] == pytest.approx(err.t, abs=1e-9)
    cli_summary = __import__("json").loads((tmp_path / "o" / "summary.json").read_text())
    assert res.summary["failure"] == cli_summary["failure"]
    # Without raising: the same result.
    res2 = rs.run(path, raise_on_divergence=False)
    assert res2.status == res.status
    assert np.array_equal(res2["Flipper.theta"], res["Flipper.theta"])
