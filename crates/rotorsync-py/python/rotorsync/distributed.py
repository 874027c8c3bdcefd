"""Studies beyond one process: the runs of a study as Ray tasks
(``ray_sweep``) or as futures of any ``concurrent.futures``-style executor
(``futures_sweep``: a ``ProcessPoolExecutor``, a Dask ``distributed.Client``,
an ``mpi4py.futures.MPIPoolExecutor``).

Both split the runs still to do into chunks of consecutive run indices;
each chunk is one task that calls ``Study.run_csv`` on a worker (the study
is pickled with the texts of its files, so workers need rotorsync installed
but no shared disk). The driver hands the chunks' lines, in run order, to a
``SweepWriter``: the rows, the folder and the summary are those of
``rotorsync sweep`` for the same study, byte for byte, whatever the number
of workers or the chunk size. With ``out=`` the folder is written as the
chunks come in (checkpointed after each), so an interrupted study resumes
with ``resume=`` here, ``rotorsync.sweep(study, resume=...)`` or the CLI's
``rotorsync sweep FILE --resume DIR``; ``rotorsync merge DIR --out FULL``
adds the Parquet copy, the plots and ``report.html``.

See docs/python.md and docs/cluster.md.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any, Callable, Optional, Union

from ._rotorsync import Study, SweepResult, SweepWriter

StudyLike = Union[Study, str, "os.PathLike[str]"]


def _study(study: StudyLike) -> Study:
    return study if isinstance(study, Study) else Study.from_file(study)


def _chunks(pending: list[int], chunk: Optional[int], workers: int) -> list[list[int]]:
    if chunk is None:
        # About four chunks per worker (load balance), at most 64 runs each
        # (progress and checkpoints), at least one.
        chunk = max(1, min(64, math.ceil(len(pending) / max(1, 4 * workers))))
    if chunk < 1:
        raise ValueError("chunk: must be at least 1")
    return [pending[i : i + chunk] for i in range(0, len(pending), chunk)]


def _report(progress, writer: SweepWriter, t0: float, start: int) -> None:
    if progress is None:
        return
    s = max(time.monotonic() - t0, 1e-9)
    rate = (writer.done - start) / s
    progress(
        {
            "done": writer.done,
            "runs": writer.runs,
            "runs_per_s": rate,
            "eta_s": (writer.runs - writer.done) / max(rate, 1e-9),
        }
    )


def run_chunk(study: Study, indices: list[int]) -> bytes:
    """One task: the ``runs.csv`` lines of the runs ``indices`` (one thread)."""
    return study.run_csv(indices, threads=1)


def ray_sweep(
    study: StudyLike,
    *,
    address: Optional[str] = None,
    chunk: Optional[int] = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    resume: Optional[Union[str, "os.PathLike[str]"]] = None,
    shard: Optional[str] = None,
    progress: Optional[Callable[[dict[str, Any]], None]] = None,
    **init: Any,
) -> SweepResult:
    """Runs a study's runs as Ray tasks and returns the sweep's result.

    Ray is started with ``ray.init(address=address, **init)`` unless it is
    already (then the running instance is used and left running); a local
    instance when ``address`` is None, a cluster's with ``address="auto"``
    or ``"ray://head:10001"``. ``chunk``: runs per task (default: about four
    tasks per CPU of the cluster, at most 64 runs each). ``out``,
    ``resume``, ``shard``, ``progress``: as ``rotorsync.sweep`` (progress
    after each chunk handed over in order).
    """
    import ray

    study = _study(study)
    writer = SweepWriter(study, out=out, resume=resume, shard=shard)
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, **init)
    try:
        workers = int(ray.cluster_resources().get("CPU", 1))
        task = ray.remote(num_cpus=1)(run_chunk)
        ref = ray.put(study)
        chunks = _chunks(writer.pending(), chunk, workers)
        futures = [task.remote(ref, c) for c in chunks]
        t0, start = time.monotonic(), writer.done
        for f in futures:
            writer.push_csv(ray.get(f))
            _report(progress, writer, t0, start)
        return writer.finish(threads=workers)
    finally:
        if started:
            ray.shutdown()


def futures_sweep(
    study: StudyLike,
    executor: Any,
    *,
    chunk: Optional[int] = None,
    workers: Optional[int] = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    resume: Optional[Union[str, "os.PathLike[str]"]] = None,
    shard: Optional[str] = None,
    progress: Optional[Callable[[dict[str, Any]], None]] = None,
) -> SweepResult:
    """Runs a study's runs on ``executor`` (anything with
    ``submit(fn, *args)`` returning a future with ``result()``: a
    ``concurrent.futures.ProcessPoolExecutor``, a Dask
    ``distributed.Client``, ...) and returns the sweep's result.

    ``workers``: how many run at once, to size the chunks (default: the
    executor's ``_max_workers`` or the CPU count). The other arguments as
    ``ray_sweep``.
    """
    study = _study(study)
    writer = SweepWriter(study, out=out, resume=resume, shard=shard)
    if workers is None:
        workers = getattr(executor, "_max_workers", None) or os.cpu_count() or 1
    chunks = _chunks(writer.pending(), chunk, workers)
    futures = [executor.submit(run_chunk, study, c) for c in chunks]
    t0, start = time.monotonic(), writer.done
    for f in futures:
        writer.push_csv(f.result())
        _report(progress, writer, t0, start)
    return writer.finish(threads=workers)


__all__ = ["futures_sweep", "ray_sweep", "run_chunk"]
