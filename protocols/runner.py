"""The procedure runner: performs the steps of a procedure on an instrument and stores points.

It knows the instrument only through the driver (``drivers.Rheometer``), detects the clock with
``SYST:CLOCK?`` and lets :class:`~protocols.sampler.Sampler` move time (LOCKSTEP) or wait for it
(REALTIME). Each completed point goes to the run file at once. If the run stops early, by an
instrument error, a timeout of the transport or Ctrl-C, the motor is switched off (best effort)
and the exception goes on to the caller with every completed point already on disk.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from drivers.records import Clock, Mode
from drivers.rheometer import Rheometer
from protocols.point import measure_point
from protocols.procedure import Procedure
from protocols.results import PointResult
from protocols.sampler import Sampler, SamplerOptions
from protocols.steps import Configure, Hold, Motor, Reset, Step, Sweep
from protocols.store import RunStore


@dataclass
class Progress:
    """State shown by a progress display after each chunk and each point."""

    points_done: int
    points_total: int
    sim_time_s: float
    control: str = ""
    setpoint: float = float("nan")
    last: PointResult | None = None


ProgressCallback = Callable[[Progress], None]


@dataclass
class RunOutcome:
    """The points of a run and the clock it ran on."""

    points: list[PointResult] = field(default_factory=list)
    clock: Clock = Clock.LOCKSTEP
    lost_samples: int = 0


class Runner:
    """Runs procedures on ``rheo``; ``on_progress`` is called often (keep it cheap)."""

    def __init__(
        self,
        rheo: Rheometer,
        *,
        options: SamplerOptions | None = None,
        on_progress: ProgressCallback | None = None,
    ) -> None:
        self.rheo = rheo
        self.options = options or SamplerOptions()
        self.on_progress = on_progress

    def prepare(self, procedure: Procedure, seed: int | None = None) -> None:
        """Load the procedure's scene if another is loaded, and set the seed if given."""
        if procedure.scene is not None and self.rheo.scene != procedure.scene:
            self.rheo.load_scene(procedure.scene)
        if seed is not None:
            self.rheo.seed = seed

    def run(self, procedure: Procedure, store: RunStore | None = None) -> RunOutcome:
        """Perform every step; completed points go to ``store`` as they come.

        Call :meth:`prepare` first when the scene or seed matter.
        """
        sampler = Sampler(self.rheo, self.rheo.clock, self.options)
        outcome = RunOutcome(clock=sampler.clock)
        total = procedure.total_points
        try:
            sampler.read()  # start from an empty FIFO
            for step in procedure.steps:
                self._perform(step, sampler, outcome, total, store)
        except BaseException:
            self._safe_stop()
            raise
        finally:
            outcome.lost_samples = sampler.lost_samples
        return outcome

    def _perform(
        self,
        step: Step,
        sampler: Sampler,
        outcome: RunOutcome,
        total: int,
        store: RunStore | None,
    ) -> None:
        rheo = self.rheo
        if isinstance(step, Reset):
            rheo.reset()
            rheo.clear()
        elif isinstance(step, Configure):
            self._configure(step)
        elif isinstance(step, Motor):
            rheo.motor = step.on
        elif isinstance(step, Hold):
            sampler.run_for(step.duration_s)
            self._report(Progress(len(outcome.points), total, sampler.last_time_s or 0.0))
        elif isinstance(step, Sweep):
            self._sweep(step, sampler, outcome, total, store)
        else:  # pragma: no cover - parse_step makes only the kinds above
            raise TypeError(f"unknown step {step!r}")

    def _configure(self, step: Configure) -> None:
        rheo = self.rheo
        if step.mode is not None:
            rheo.mode = Mode[step.mode]
        if step.speed_rad_s is not None:
            rheo.speed_setpoint_rad_s = step.speed_rad_s
        if step.torque_n_m is not None:
            rheo.torque_setpoint_n_m = step.torque_n_m
        if step.averaging_s is not None:
            rheo.averaging_s = step.averaging_s
        if step.trace_period_s is not None:
            rheo.trace_period_s = step.trace_period_s

    def _sweep(
        self,
        sweep: Sweep,
        sampler: Sampler,
        outcome: RunOutcome,
        total: int,
        store: RunStore | None,
    ) -> None:
        if self.rheo.mode.value != sweep.mode:
            self.rheo.mode = Mode[sweep.mode]
        for setpoint in sweep.setpoints():
            done = len(outcome.points)

            def tick(sim_time_s: float, value: float = float(setpoint), done: int = done) -> None:
                self._report(Progress(done, total, sim_time_s, sweep.control, value))

            point = measure_point(self.rheo, sampler, sweep, done, float(setpoint), tick)
            self._collect_events(point)
            outcome.points.append(point)
            if store is not None:
                store.add_point(point)
            self._report(
                Progress(done + 1, total, point.t_end_s, sweep.control, float(setpoint), point)
            )

    def _collect_events(self, point: PointResult) -> None:
        """Move instrument events queued during the point into it (status ``error``)."""
        if self.rheo.error_count:
            errors = self.rheo.drain_errors()
            point.events = [f"{error.code},{error.message}" for error in errors]
            if errors:
                point.status = "error"

    def _report(self, progress: Progress) -> None:
        if self.on_progress is not None:
            self.on_progress(progress)

    def _safe_stop(self) -> None:
        """Switch the motor off after an aborted run, ignoring a dead connection."""
        try:
            self.rheo.write("MOT OFF", retries=0)
        except Exception:  # noqa: BLE001 - the error that aborted the run matters, not this one
            pass
