"""Running calibration tasks on dask.distributed, one single-threaded task per worker thread.

Every task is independent (one gap, rate and seed: ``flowcurve.task.run_task``), so any
dask cluster can run them: by default a LocalCluster of ``workers`` processes of one thread
each, started here and closed at the end (or on an error or Ctrl-C); or the scheduler at an
address, whose workers (on any machines with this package installed) are used as they are.
Tasks are submitted longest first (cost ~ disks x strain / rate) with falling priority, which
balances the workers. Results come back to this process as they finish (``as_completed``),
so the caller stores each at once. Progress: each task sends the strain it has run as a dask
event (topic ``PROGRESS_TOPIC``) about every ``REPORT_EVERY_S``; a finished task makes up
whatever its events did not report.

On Ctrl-C the futures are cancelled and the client (and a local cluster) closed; a local
cluster's workers ignore SIGINT (they are ended by the close), a task already running on a
remote worker finishes there and its result is dropped.
"""

from __future__ import annotations

import contextlib
import logging
import math
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from granular_raft.instrument.flowcurve.pool import TaskFailed
from granular_raft.instrument.flowcurve.spec import FlowCurveSpec, Task
from granular_raft.instrument.flowcurve.task import TaskResult, run_task
from granular_raft.instrument.rafts.dem.config import DemConfig

PROGRESS_TOPIC = "rheo-calibrate-progress"
REPORT_EVERY_S = 0.5
CONNECT_TIMEOUT_S = 10.0
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
_REFRESHED = False  # numba's cache checked against the sources, in a worker process


class SchedulerUnreachable(ConnectionError):
    """No dask scheduler answered at the address given."""


@dataclass(frozen=True)
class Job:
    """One task of one gap's flow curve."""

    gap: str
    cfg: DemConfig
    spec: FlowCurveSpec
    task: Task

    @property
    def name(self) -> str:
        return f"{self.gap}/{self.task.name}"

    @property
    def strain(self) -> float:
        """Strain the task runs (settle and measured)."""
        return self.spec.settle_strain + self.spec.strain

    @property
    def cost(self) -> float:
        """Relative CPU cost, disks x strain / rate (a strain unit is t_c / (rate dt) steps)."""
        c = self.cfg
        area_m2 = 0.5 * c.sector_angle_rad * (c.r_out_m**2 - c.r_in_m**2)
        disks = c.surface_fraction * area_m2 / (0.25 * math.pi * c.particle_diameter_m**2)
        return disks * self.strain / self.task.rate


def longest_first(jobs: Sequence[Job]) -> list[Job]:
    return sorted(jobs, key=lambda j: (-j.cost, j.gap, j.task.rate, j.task.seed))


class _Reporter:
    """``progress`` callback of a task on a worker: strain run, sent as dask events."""

    def __init__(self, run_id: str, name: str) -> None:
        from distributed import get_worker

        try:
            self.worker = get_worker()
        except ValueError:  # not on a worker (called directly): nothing to report to
            self.worker = None
        self.run_id, self.name = run_id, name
        self.pending, self.last = 0.0, time.monotonic()

    def __call__(self, strain: float) -> None:
        self.pending += strain
        now = time.monotonic()
        if self.worker is not None and now - self.last >= REPORT_EVERY_S:
            self.worker.log_event(PROGRESS_TOPIC, (self.run_id, self.name, self.pending))
            self.pending, self.last = 0.0, now


def run_job(job: Job, run_id: str) -> TaskResult:
    """The task on a worker: numba on one thread, the result sent back whole (TaskResult is
    a dataclass of a Task, a dict and numpy arrays: it pickles)."""
    global _REFRESHED
    import numba

    from granular_raft.instrument import jit_cache

    if not _REFRESHED:
        jit_cache.refresh()
        _REFRESHED = True
    numba.set_num_threads(1)
    try:
        return run_task(job.cfg, job.spec, job.task, progress=_Reporter(run_id, job.name))
    except Exception as err:
        raise TaskFailed(f"{type(err).__name__}: {err}") from None


class IgnoreInterrupt(WorkerPlugin):
    """Worker plugin of the local cluster: its processes ignore SIGINT. A Ctrl-C in the
    terminal reaches the whole process group; only this process acts on it (and closes the
    cluster, which ends the workers), so the workers print no tracebacks."""

    def setup(self, worker: Any) -> None:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def dask_client(workers: int, scheduler: str | None) -> Iterator[Any]:
    """A dask Client: to ``scheduler`` if given, else to a LocalCluster of ``workers``
    single-threaded processes started here; closed (with the cluster) on leaving."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            raise SchedulerUnreachable(f"no dask scheduler answered at {scheduler} within "
                                       f"{CONNECT_TIMEOUT_S:g} s ({err})") from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, env=dict(WORKER_ENV),
                           silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            client.register_plugin(IgnoreInterrupt(), name="rheo-ignore-sigint")
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def run_jobs(client: Any, jobs: Sequence[Job],
             on_done: Callable[[Job, TaskResult], None],
             on_error: Callable[[Job, BaseException], None],
             progress: Callable[[float], None]) -> None:
    """Run ``jobs`` on ``client``'s cluster; ``on_done`` gets each result in this process as
    it finishes, ``on_error`` each job that raised (the others go on), ``progress`` the work
    done, in units of Job.cost (a task's strain weighted by its cost per strain, so that a
    slow low-rate task counts for what it costs and the bar's remaining time means time)."""
    from distributed import as_completed

    run_id = uuid.uuid4().hex
    ordered = longest_first(jobs)
    by_name = {j.name: j for j in ordered}
    reported: dict[str, float] = {}
    finished: set[str] = set()
    lock = threading.Lock()

    def on_event(event: Any) -> None:  # in the client's event-loop thread
        _, (rid, name, strain) = event
        with lock:
            if rid != run_id or name in finished or name not in by_name:
                return
            job = by_name[name]
            step = min(strain, job.strain - reported.get(name, 0.0))
            reported[name] = reported.get(name, 0.0) + step
        progress(step * job.cost / job.strain)

    def finish(job: Job) -> None:
        with lock:
            finished.add(job.name)
            rest = job.strain - reported.get(job.name, 0.0)
        progress(max(rest, 0.0) * job.cost / job.strain)

    client.subscribe_topic(PROGRESS_TOPIC, on_event)
    futures = {}
    try:
        for i, job in enumerate(ordered):
            fut = client.submit(run_job, job, run_id, pure=False, priority=len(ordered) - i,
                                key=f"rheo-calibrate-{job.gap}-{job.task.name}-{run_id[:8]}")
            futures[fut] = job
        for fut in as_completed(list(futures)):
            job = futures[fut]
            try:
                res = fut.result()
            except Exception as err:  # the task's error, a lost worker, a cancellation
                finish(job)
                on_error(job, err)
                continue
            finish(job)
            on_done(job, res)
            fut.release()
    finally:
        # a broken connection must not hide the error or interrupt that brought us here
        with contextlib.suppress(Exception):
            client.unsubscribe_topic(PROGRESS_TOPIC)
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)
