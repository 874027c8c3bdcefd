"""Shared fixtures: the repository's root and the CLI binary the tests
compare with (``ROTORSYNC_BIN``, default ``target/release/rotorsync``,
built by scripts/test.sh before pytest runs)."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def cli():
    """Runs the CLI; returns the completed process (check=False)."""
    binary = Path(os.environ.get("ROTORSYNC_BIN", ROOT / "target" / "release" / "rotorsync"))
    if not binary.exists():
        pytest.fail(f"{binary}: the CLI is not built (cargo build --release)")

    def call(*args):
        return subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)

    return call


def read_json(path):
    return json.loads(Path(path).read_text())


def read_csv_columns(path):
    """trace.csv as name → list of floats (Python's float() is exact for
    the shortest round-trip decimal the CLI writes)."""
    lines = Path(path).read_text().splitlines()
    names = lines[0].split(",")
    cols = [[] for _ in names]
    for line in lines[1:]:
        for c, v in zip(cols, line.split(",")):
            c.append(float(v))
    return dict(zip(names, cols))
