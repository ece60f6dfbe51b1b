"""A flow-curve pool's workers end when their parent is killed outright (SIGKILL skips every
clean-up of the parent), so that a killed ``rheo sim flow-curve`` leaves no DEM computing on.

The parent here is a small Python process with the pool's own initializer; its second task
blocks (the workload of a long DEM task), the test kills the parent and polls the worker's
state until it is gone, with a generous deadline.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from granular_raft.instrument.flowcurve import pool

PARENT = """
import multiprocessing, os, sys, time
from concurrent.futures import ProcessPoolExecutor
from granular_raft.instrument.flowcurve import pool
ctx = multiprocessing.get_context("spawn")
ex = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=pool._init_worker,
                         initargs=(ctx.Queue(),))
print(ex.submit(os.getpid).result(), flush=True)
ex.submit(time.sleep, 600)
time.sleep(600)
"""
DEADLINE_S = 30.0


def _alive(pid: int) -> bool:
    """Running (a zombie, waiting for a reaper, counts as ended)."""
    status = Path(f"/proc/{pid}/status")
    try:
        state = next(line for line in status.read_text().splitlines()
                     if line.startswith("State:"))
    except (FileNotFoundError, ProcessLookupError, StopIteration):
        return False
    return "Z" not in state.split()[1]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
@pytest.mark.timeout(120)
def test_workers_end_when_their_parent_is_killed() -> None:
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    worker = None
    try:
        worker = int(parent.stdout.readline())
        assert _alive(worker)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + DEADLINE_S
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)  # polling a condition, not waiting for a time
        assert not _alive(worker), "the worker outlived its killed parent"
    finally:
        parent.kill()
        if worker is not None and _alive(worker):
            os.kill(worker, signal.SIGKILL)  # a failed check leaves no stray behind


def test_the_parent_death_signal_is_set_in_this_process() -> None:
    import ctypes

    if not sys.platform.startswith("linux"):
        assert not pool.die_with_parent()
        return
    assert pool.die_with_parent()
    value = ctypes.c_int(0)
    libc = ctypes.CDLL(None)
    assert libc.prctl(pool.PR_GET_PDEATHSIG, ctypes.byref(value), 0, 0, 0) == 0
    assert value.value == signal.SIGTERM
    libc.prctl(pool.PR_SET_PDEATHSIG, 0, 0, 0, 0)  # this test process keeps living
