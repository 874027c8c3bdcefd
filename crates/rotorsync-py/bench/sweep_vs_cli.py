"""A study from Python against the CLI, in one script (docs/performance.md,
"Python package"): the same study file, the same thread count, wall time
of each, alternating; the runs per second of each and their ratio.

- cli: `rotorsync sweep FILE --out DIR --threads T --quiet` as a process
  (its folder, plots and report included);
- sweep: `rotorsync.sweep(FILE, out=DIR, threads=T)` (the folder without
  the Parquet copy, plots and report);
- ray: `rotorsync.distributed.ray_sweep(FILE, out=DIR)` on a local Ray of
  T CPUs (start-up of Ray excluded: it is started once, before timing).

    python crates/rotorsync-py/bench/sweep_vs_cli.py [FILE] [THREADS] [REPS]

Default FILE: scenarios/studies/bench/tune_case_sweep.toml (1 000 runs of
the 10-s tuning case).
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rotorsync as rs
from rotorsync.distributed import ray_sweep

ROOT = Path(__file__).resolve().parents[3]
file = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "scenarios/studies/bench/tune_case_sweep.toml"
threads = int(sys.argv[2]) if len(sys.argv) > 2 else 2
reps = int(sys.argv[3]) if len(sys.argv) > 3 else 2
binary = os.environ.get("ROTORSYNC_BIN", str(ROOT / "target/release/rotorsync"))
runs = rs.Study.from_file(file).runs


def timed(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def main():
    import ray

    ray.init(num_cpus=threads, include_dashboard=False, log_to_driver=False)
    res = {"cli": [], "sweep": [], "ray": []}
    with tempfile.TemporaryDirectory() as d:
        for k in range(reps):
            res["cli"].append(timed(lambda: subprocess.run(
                [binary, "sweep", str(file), "--out", f"{d}/c{k}", "--threads", str(threads), "--quiet"],
                check=True)))
            res["sweep"].append(timed(lambda: rs.sweep(file, out=f"{d}/p{k}", threads=threads)))
            res["ray"].append(timed(lambda: ray_sweep(file, out=f"{d}/r{k}")))
    ray.shutdown()
    best = {k: min(v) for k, v in res.items()}
    print(f"{file.name}: {runs} runs on {threads} threads, best of {reps}")
    for k, v in best.items():
        print(f"  {k:5s} {v:7.2f} s  {runs / v:7.1f} runs/s  ({v / best['cli']:.3f}x the CLI's time)"
              f"  all: {', '.join(f'{x:.2f}' for x in res[k])}")


main()
