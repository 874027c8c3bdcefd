"""Ctrl-C (SIGINT) stops a long run cleanly: KeyboardInterrupt within a
chunk of steps, and the package works afterwards. The GIL is released while
Rust steps: another Python thread runs meanwhile."""

import os
import signal
import threading
import time

import pytest

import rotorsync as rs
from test_run import CONSENSUS_DICT

LONG = dict(CONSENSUS_DICT, sim=dict(CONSENSUS_DICT["sim"], t_final=2000.0, record_every=1.0))


def test_ctrl_c_stops_a_long_run():
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        rs.run(LONG, trace=False)
    elapsed = time.perf_counter() - t0
    timer.join()
    # The whole run takes minutes; the interrupt is served within a chunk.
    assert elapsed < 5.0
    assert rs.run(CONSENSUS_DICT, trace=False).ok


def test_other_threads_run_while_rust_steps():
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=count)
    th.start()
    scenario = dict(LONG, sim=dict(LONG["sim"], t_final=40.0))
    try:
        t0 = time.perf_counter()
        rs.run(scenario, trace=False)
        t1 = time.perf_counter()
    finally:
        stop.set()
        th.join()
    during = [t for t in ticks if t0 < t < t1]
    # With the GIL held for the whole call the other thread would tick only
    # at the few chunk boundaries (~10 per second of run); released, it
    # ticks about every millisecond.
    assert t1 - t0 > 0.05
    assert len(during) > 30 * (t1 - t0) + 5, (len(during), t1 - t0)
