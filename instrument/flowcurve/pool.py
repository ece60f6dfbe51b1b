"""Running the tasks of a flow curve: in this process (one worker) or on a process pool.

Each task is single-threaded (numba's thread count 1 in the workers, ``DemRaft.threads`` 1),
so that N workers keep N cores busy with independent sectors, which scales better than a
team of threads on one sector. Workers are started by "spawn" (a fresh interpreter: numba's
threads are not forked) and ignore SIGINT: on Ctrl-C only this process sees the interrupt,
ends its workers (by their process ids) and re-raises, keeping what was stored. If this
process is killed outright, Linux ends the workers (die_with_parent). Tasks are
submitted longest first (lowest rate), which balances the pool. Progress: every worker
puts the work of each finished chunk (its strain over the task's rate: a strain unit at
gamma_m t_c costs 1 / (gamma_m t_c) units, so that a bar of work shows time) into a queue
that this process reads.
"""

from __future__ import annotations

import multiprocessing
import queue as queue_mod
import signal
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

from granular_raft.instrument.flowcurve.spec import FlowCurveSpec, Task
from granular_raft.instrument.flowcurve.task import TaskResult, run_task
from granular_raft.instrument.rafts.dem.config import DemConfig

POLL_S = 0.5
_QUEUE = None  # the progress queue, in a worker process


PR_SET_PDEATHSIG, PR_GET_PDEATHSIG = 1, 2  # linux/prctl.h


def die_with_parent() -> bool:
    """Ask Linux to end this process when its parent dies (prctl PR_SET_PDEATHSIG, SIGTERM):
    a parent killed outright (SIGKILL, or SIGTERM, which skips its clean-up) would otherwise
    leave its workers computing on. False where the call is not available."""
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _init_worker(progress_queue) -> None:
    global _QUEUE
    import numba

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    numba.set_num_threads(1)
    _QUEUE = progress_queue


class TaskFailed(RuntimeError):
    """A task's error as it crosses back from a worker: the text of the original (some
    errors, DemInstabilityError among them, cannot be rebuilt from their pickled args)."""


def task_work(strain: float, task: Task) -> float:
    """The DEM work of ``strain`` units of ``task`` (strain / rate; the sector is the same
    for every task of a flow curve)."""
    return strain / task.rate


def _work(cfg: DemConfig, spec: FlowCurveSpec, task: Task) -> TaskResult:
    report = (None if _QUEUE is None
              else lambda strain: _QUEUE.put(task_work(strain, task)))
    try:
        return run_task(cfg, spec, task, progress=report)
    except Exception as err:
        raise TaskFailed(f"{type(err).__name__}: {err}") from None


def run_tasks(cfg: DemConfig, spec: FlowCurveSpec, tasks: list[Task], workers: int,
              on_done: Callable[[TaskResult], None],
              on_error: Callable[[Task, BaseException], None],
              progress: Callable[[float], None]) -> None:
    """Run ``tasks``; ``on_done`` gets each result as it finishes (in this process),
    ``on_error`` each task that raised (the others go on), ``progress`` the work of each
    chunk done (task_work)."""
    ordered = sorted(tasks, key=lambda t: (t.rate, t.seed))
    if workers <= 1 or len(ordered) <= 1:
        _run_here(cfg, spec, ordered, on_done, on_error, progress)
        return
    ctx = multiprocessing.get_context("spawn")
    steps = ctx.Queue()
    pool = ProcessPoolExecutor(max_workers=min(workers, len(ordered)), mp_context=ctx,
                               initializer=_init_worker, initargs=(steps,))
    pending: dict[Future, Task] = {}
    try:
        pending = {pool.submit(_work, cfg, spec, t): t for t in ordered}
        while pending:
            done, _ = wait(list(pending), timeout=POLL_S, return_when=FIRST_COMPLETED)
            _drain(steps, progress)
            for fut in done:
                task = pending.pop(fut)
                err = fut.exception()
                if err is None:
                    on_done(fut.result())
                else:
                    on_error(task, err)
        _drain(steps, progress)
        pool.shutdown(wait=True)
    except BaseException:
        for fut in pending:
            fut.cancel()
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()  # our own workers, by their process ids
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        steps.close()


def _run_here(cfg, spec, tasks, on_done, on_error, progress) -> None:
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for task in tasks:
            try:
                res = run_task(cfg, spec, task,
                               progress=lambda strain, t=task: progress(task_work(strain, t)))
            except (RuntimeError, ValueError) as err:  # DemInstabilityError is a RuntimeError
                on_error(task, err)
                continue
            on_done(res)
    finally:
        numba.set_num_threads(previous)


def _drain(steps, progress: Callable[[float], None]) -> None:
    while True:
        try:
            progress(steps.get_nowait())
        except queue_mod.Empty:
            return
