"""`run` from Python against the CLI on the same scenario, in one script
(docs/performance.md, "Python package"). Each figure is the median of
REPS runs, alternating the two:

- cli: `rotorsync run FILE --out DIR --quiet` as a process (start-up,
  load, run, trace.csv and summary.json written), wall time;
- python: `rotorsync.run(FILE)` in this process (load, validation, run,
  the trace as numpy arrays by column, the summary as a dict), wall time;
- the same pair without a trace (`--no-trace`, `trace=False`).

    python crates/rotorsync-py/bench/run_vs_cli.py [FILE] [REPS]
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rotorsync as rs

ROOT = Path(__file__).resolve().parents[3]
file = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "scenarios/paper/consensus.toml"
reps = int(sys.argv[2]) if len(sys.argv) > 2 else 15
binary = os.environ.get("ROTORSYNC_BIN", str(ROOT / "target/release/rotorsync"))


def cli(out, *extra):
    t0 = time.perf_counter()
    subprocess.run([binary, "run", str(file), "--out", out, "--quiet", *extra], check=True)
    return time.perf_counter() - t0


def py(**kw):
    t0 = time.perf_counter()
    rs.run(file, **kw)
    return time.perf_counter() - t0


with tempfile.TemporaryDirectory() as tmp:
    # The first call of a process imports numpy (its one-off cost, shown).
    first = py()
    times = {k: [] for k in ["cli", "python", "cli --no-trace", "python trace=False"]}
    for _ in range(reps):
        times["cli"].append(cli(tmp))
        times["python"].append(py())
        times["cli --no-trace"].append(cli(tmp, "--no-trace"))
        times["python trace=False"].append(py(trace=False))
    med = {k: statistics.median(v) for k, v in times.items()}
    res = rs.run(file)
    print(f"{file.name}: {len(res.summary['agents'])} agents, {res.steps} steps, "
          f"{len(res.columns)} trace columns × {len(res['t'])} rows; median of {reps}")
    print(f"  first python call of the process (numpy imported): {first * 1e3:.1f} ms")
    for k, v in med.items():
        print(f"  {k:<20} {v * 1e3:8.1f} ms")
    for a, b in [("python", "cli"), ("python trace=False", "cli --no-trace")]:
        print(f"  {a} / {b}: {med[a] / med[b]:.3f}")
