"""Studies from Python: `sweep`, the Ray and futures runners, against the
CLI's `rotorsync sweep` on the same study file, byte for byte."""

import json
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

import rotorsync as rs
from rotorsync.distributed import futures_sweep, ray_sweep

# Every file of a finished sweep's folder that does not depend on the
# machine (timing.json does; the plots and the report come from `merge`).
FOLDER = ["study.json", "runs.csv", "checkpoint.json", "summary.json"]


@pytest.fixture(scope="module")
def study_file(tmp_path_factory, root):
    """A small latency × loss study (8 runs, two of which diverge, with
    losses drawn from the runs' seeds) on the paper's consensus team."""
    d = tmp_path_factory.mktemp("study")
    p = d / "links.toml"
    p.write_text(
        f"""
name = "links"
description = "latency x loss, uniform delay model"
scenario = "{(root / 'scenarios/paper/consensus.toml').as_posix()}"
seed = 7
metrics = ["consensus.altitude.time", "formation.max_error", "consensus.psi.time"]

[overrides]
sim = {{ dt = 0.0001, t_final = 0.3 }}
network = {{ delay_model = "uniform" }}

[design]
kind = "grid"
replicates = 2

[[parameters]]
path = "network.latency"
values = [0.0, 0.0012]

[[parameters]]
path = "network.loss"
values = [0.0, 0.3]

[success]
consensus = ["altitude"]
"""
    )
    return p


@pytest.fixture(scope="module")
def cli_out(study_file, cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "sweep"
    r = cli("sweep", study_file, "--out", out, "--threads", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def same_folder(a: Path, b: Path, files=FOLDER):
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f"{f} differs between {a} and {b}"


def test_sweep_equals_cli(study_file, cli_out, tmp_path):
    res = rs.sweep(study_file, out=tmp_path / "py", threads=1)
    same_folder(cli_out, tmp_path / "py")
    assert res.runs == 8
    assert res.diverged == 4  # 1.2 ms is past the 1.16 ms margin, at either loss
    assert res.csv() == (cli_out / "runs.csv").read_bytes()
    assert res.summary == json.loads((cli_out / "summary.json").read_text())["summary"]


def test_result_tables(study_file, cli_out):
    import pandas as pd

    res = rs.sweep(study_file, threads=2)
    assert res.out is None
    df = res.to_pandas()
    cli_df = pd.read_csv(cli_out / "runs.csv")
    assert list(df.columns) == list(cli_df.columns) == rs.Study.from_file(study_file).columns
    for c in ["run", "seed", "network.latency", "t_end", "consensus.altitude.time", "formation.max_error"]:
        assert df[c].tolist() == pytest.approx(cli_df[c].tolist(), nan_ok=True, rel=0, abs=0), c
    assert df["status"].tolist() == cli_df["status"].tolist()
    assert df["agent"].fillna("").tolist() == cli_df["agent"].fillna("").tolist()
    assert res.rows[0]["status"] == "ok" and res.rows[0]["agent"] is None
    assert len(res.to_polars()) == 8


def test_study_pickles_without_its_files(study_file, tmp_path):
    s = rs.Study.from_file(study_file)
    # The copy needs no file: it carries the texts it was loaded from.
    moved = tmp_path / "elsewhere.toml"
    moved.write_text(study_file.read_text())
    t = pickle.loads(pickle.dumps(s))
    assert (t.fingerprint, t.runs, t.metrics) == (s.fingerprint, s.runs, s.metrics)
    assert t.run_csv([5, 1]) == s.run_csv([5, 1])
    assert s.run_csv([1, 5]) == b"".join(s.run_csv([i]) for i in [1, 5])
    with pytest.raises(ValueError, match="run 8 does not exist"):
        s.run_csv([8])


def test_futures_sweep_equals_cli(study_file, cli_out, tmp_path):
    with ProcessPoolExecutor(max_workers=2) as ex:
        futures_sweep(study_file, ex, chunk=3, out=tmp_path / "fut")
    same_folder(cli_out, tmp_path / "fut")


def test_ray_sweep_equals_cli_and_merges(study_file, cli_out, cli, tmp_path):
    seen = []
    res = ray_sweep(
        study_file,
        chunk=3,
        out=tmp_path / "ray",
        progress=seen.append,
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
    )
    same_folder(cli_out, tmp_path / "ray")
    assert [p["done"] for p in seen] == [3, 6, 8]
    assert res.runs == 8
    # The CLI completes the folder: merge adds Parquet, plots and report,
    # the same bytes as the CLI's own sweep.
    r = cli("merge", tmp_path / "ray", "--out", tmp_path / "full")
    assert r.returncode == 0, r.stderr
    same_folder(cli_out, tmp_path / "full", FOLDER + ["runs.parquet", "report.html"])


def test_interrupted_sweep_resumes(study_file, cli_out, cli, tmp_path):
    calls = []

    def stop_after_first(p):
        calls.append(p["done"])
        raise KeyboardInterrupt

    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        rs.sweep(study_file, out=out, threads=1, batch=3, progress=stop_after_first)
    assert calls == [3]
    assert not (out / "summary.json").exists()
    # Resumed here, it completes to the CLI's folder.
    rs.sweep(study_file, resume=out, threads=2)
    same_folder(cli_out, out)
    # Cut again, and resumed by the CLI this time.
    out2 = tmp_path / "cut2"
    with pytest.raises(KeyboardInterrupt):
        rs.sweep(study_file, out=out2, threads=1, batch=5, progress=stop_after_first)
    r = cli("sweep", study_file, "--resume", out2, "--quiet")
    assert r.returncode == 0, r.stderr
    same_folder(cli_out, out2)


def test_shards_merge_to_the_whole(study_file, cli_out, cli, tmp_path):
    dirs = []
    for i in range(3):
        d = tmp_path / f"s{i}"
        res = rs.sweep(study_file, out=d, shard=f"{i}/3", threads=1)
        assert res.shard == f"{i}/3"
        dirs.append(d)
    r = cli("merge", *dirs, "--out", tmp_path / "m")
    assert r.returncode == 0, r.stderr
    same_folder(cli_out, tmp_path / "m")


def test_writer_refuses_rows_out_of_order(study_file):
    s = rs.Study.from_file(study_file)
    w = rs.SweepWriter(s)
    assert w.pending() == list(range(8))
    with pytest.raises(rs.StudyError, match="run 2, run 0 was expected next"):
        w.push_csv(s.run_csv([2]))
    w.push_csv(s.run_csv([0, 1]))
    assert w.done == 2
    with pytest.raises(rs.StudyError, match="2 of the 8 runs"):
        w.finish()


def test_bad_study_raises_study_error(tmp_path, study_file):
    p = tmp_path / "bad.toml"
    p.write_text(study_file.read_text().replace('path = "network.loss"', 'path = "network.lost"'))
    with pytest.raises(rs.StudyError) as e:
        rs.Study.from_file(p)
    assert e.value.field is not None and "parameters[1]" in e.value.field
    assert str(e.value).startswith(str(p))
    with pytest.raises(rs.StudyError, match="cannot read"):
        rs.sweep(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="shard"):
        rs.sweep(study_file, shard="5/4")
    other = tmp_path / "other.toml"
    other.write_text(study_file.read_text().replace("seed = 7", "seed = 8"))
    out = tmp_path / "o"
    rs.sweep(study_file, out=out, threads=1)
    with pytest.raises(rs.StudyError, match="fingerprint"):
        rs.sweep(other, resume=out)
