"""check(): the graph analysis of `rotorsync check` as Python objects;
tune(): the CLI's best for a seed, progress callbacks, TuneError."""

import struct

import numpy as np
import pytest

import rotorsync as rs
from conftest import read_json

SMALL_TUNE = """name = "small"
seed = 3
[scenario]
name = "small-case"
[scenario.sim]
dt = 0.001
t_final = 2.0
[[scenario.agents]]
id = "L"
initial = { x = 0.001, y = 0.001, altitude = 0.001 }
controller = { kind = "leader", references = { altitude = "u(t)" } }
[[scenario.agents]]
id = "F1"
initial = { x = 0.5, y = 0.5, altitude = 0.001 }
controller = { kind = "follower" }
[[scenario.agents]]
id = "F2"
initial = { x = -0.5, y = -0.5, altitude = 0.001 }
controller = { kind = "follower" }
[scenario.graph]
edges = [
  { from = "L", to = "F1" }, { from = "L", to = "F2" },
  { from = "F1", to = "F2" }, { from = "F2", to = "F1" },
]

[[parameters]]
path = "consensus.K_x"
lower = 0.1
upper = 10.0
scale = "log"

[[parameters]]
path = "consensus.K_z2"
lower = 50.0
upper = 800.0

[optimizer]
kind = "ga"
population = 6
generations = 3
"""


def hexbits(v):
    return struct.pack(">d", v).hex()


def test_check_gives_the_graph_analysis(root, cli):
    path = root / "scenarios/paper/consensus.toml"
    c = rs.check(path)
    assert c["agents"] == ["L", "F1", "F2"] and c["leader"] == "L"
    g = c["graphs"][0]
    lap = g["laplacian"]
    assert isinstance(lap, np.ndarray) and lap.shape == (3, 3)
    # Rows of a Laplacian sum to zero; the diagonal is the in-degree.
    assert np.allclose(lap.sum(axis=1), 0.0)
    edges = g["edges"]
    for i, a in enumerate(c["agents"]):
        assert lap[i, i] == pytest.approx(sum(w for f, t, w in edges if t == a))
    ev = np.array(g["eigenvalues"])
    assert np.allclose(np.sort_complex(ev), np.sort_complex(np.linalg.eigvals(lap)), atol=1e-9)
    lam = g["followers_eigenvalues"]
    assert len(lam) == 2
    for ch in ["x", "y", "altitude", "psi"]:
        modes = g["modes"][ch]
        assert [m["lambda"] for m in modes] == lam
        for m in modes:
            assert m["stable"] == (m["decay_rate"] > 0)
            assert m["settling_time_2pct"] == pytest.approx(4 / m["decay_rate"])
    dm = g["delay_margins"]
    assert dm["binding"] in dm["channels"]
    # The CLI prints the same binding channel.
    p = cli("check", path)
    assert p.returncode == 0
    assert f"binding channel: {dm['binding']} " in p.stdout


def test_tune_with_a_seed_equals_the_cli(cli, tmp_path):
    file = tmp_path / "small.toml"
    file.write_text(SMALL_TUNE)
    out = tmp_path / "out"
    p = cli("tune", file, "--out", out, "--quiet", "--seed", "5", "--threads", "2")
    assert p.returncode == 0, p.stderr
    best = read_json(out / "summary.json")["best"]
    gens = []
    r = rs.tune(file, seed=5, threads=1, progress=gens.append)
    assert hexbits(r.best_objective) == best["objective_hex"]
    assert [hexbits(u) for u in r.best_unit] == best["unit_hex"]
    assert {k: hexbits(v) for k, v in r.best_parameters.items()} == best["parameters_hex"]
    assert r.seed == 5 and r.optimizer == "ga" and r.evaluations > 0
    assert [g["generation"] for g in gens] == [h["generation"] for h in r.history]
    assert len(r.history) == 3
    hist = (out / "history.csv").read_text().splitlines()[1:]
    assert [float(line.split(",")[1]) for line in hist] == [h["best"] for h in r.history]
    # The tuned scenario runs, and its objective (the OPI) is the best.
    body = (out / "best.toml").read_text()
    assert r.best_toml in body
    res = rs.run(rs.Scenario.from_toml(r.best_toml), trace=False)
    assert res.summary["metrics"]["opi"] == pytest.approx(r.best_objective, rel=1e-12)


def test_tune_callback_exception_stops_the_run(tmp_path):
    file = tmp_path / "small.toml"
    file.write_text(SMALL_TUNE)

    class Stop(Exception):
        pass

    calls = []

    def cb(g):
        calls.append(g)
        raise Stop

    with pytest.raises(Stop):
        rs.tune(file, seed=1, threads=1, progress=cb)
    assert len(calls) == 1


def test_tune_errors(tmp_path, cli):
    file = tmp_path / "bad.toml"
    file.write_text(SMALL_TUNE.replace("upper = 10.0", "upper = 0.01"))
    with pytest.raises(rs.TuneError) as e:
        rs.tune(file)
    p = cli("tune", file, "--out", tmp_path / "o", "--quiet")
    assert p.returncode == 2
    assert str(e.value) == p.stderr.strip()[len("error: "):]
    assert e.value.field == "parameters[0].upper"
    good = tmp_path / "small.toml"
    good.write_text(SMALL_TUNE)
    with pytest.raises(rs.TuneError) as e:
        rs.tune(good, optimizer="nope")
    assert "nope" in str(e.value) and str(e.value).startswith(str(good))
