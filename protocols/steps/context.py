"""What a step sees of the run it is part of: the instrument, the store, the outcome so far.

The runner makes one :class:`RunContext` per run and hands it to every step's ``perform``;
steps change the instrument through ``rheo`` (the driver only), write through ``store`` (when
the run has a file) and put what they measured into ``outcome``. The helpers here are the ones
several kinds share: the scene (load, text, what it says), progress reports, group attributes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import h5py

from granular_raft.drivers.errors import InstrumentError
from granular_raft.drivers.records import Clock
from granular_raft.drivers.rheometer import Rheometer
from granular_raft.protocols.measure.hold import HoldResult
from granular_raft.protocols.measure.results import PointResult
from granular_raft.protocols.measure.sampler import Sampler
from granular_raft.protocols.measure.scene_info import SceneInfo, SceneInfoError, parse_scene_info
from granular_raft.protocols.storage.metadata import utc_now
from granular_raft.protocols.storage.resume_plan import ResumePlan
from granular_raft.protocols.storage.store import RunStore

if TYPE_CHECKING:  # scipy: imported only by the analyse step
    from granular_raft.protocols.analysis.rheology.reduction import RunAnalysis


SCENE_FILE_SUFFIXES = (".yaml", ".yml")


def is_scene_file(scene: str) -> bool:
    """A scene named as a file (a folder separator or a ``.yaml``/``.yml`` suffix), not as a
    built-in scene's name."""
    path = Path(scene.strip())
    return bool(scene.strip()) and (path.suffix.lower() in SCENE_FILE_SUFFIXES
                                    or len(path.parts) > 1)


def scene_reference(scene: str, folder: str | Path | None) -> str:
    """The scene as sent with ``SCENE:LOAD``: a scene file named by a relative path is
    resolved against ``folder``, the folder of the procedure file that names it; a built-in
    name, or a scene without a folder to resolve against, as is."""
    if not folder or not is_scene_file(scene):
        return scene
    path = Path(scene.strip()).expanduser()
    return str(path if path.is_absolute() else (Path(folder) / path).resolve())


class StepError(RuntimeError):
    """A step that cannot be performed as written (e.g. yield torques without a scene text)."""


@dataclass
class Progress:
    """State shown by a progress display after each chunk and each point."""

    points_done: int
    points_total: int
    sim_time_s: float
    control: str = ""
    setpoint: float = float("nan")
    last: PointResult | None = None
    label: str = ""


ProgressCallback = Callable[[Progress], None]


@dataclass
class RunOutcome:
    """What a run measured: points (in order), holds, per-step points, the analysis.

    ``steps`` is keyed by (sample name, step name); the sample name is "" outside samples.
    """

    points: list[PointResult] = field(default_factory=list)
    clock: Clock = Clock.LOCKSTEP
    lost_samples: int = 0
    sim_time_s: float = 0.0
    holds: list[HoldResult] = field(default_factory=list)
    steps: dict[tuple[str, str], list[PointResult]] = field(default_factory=dict)
    analysis: RunAnalysis | None = None


class SampleInfo(Protocol):
    """A sample as the context knows it (a samples step's ``Sample``)."""

    @property
    def name(self) -> str: ...

    @property
    def phi(self) -> float: ...

    @property
    def scene(self) -> str: ...


@dataclass
class RunContext:
    """The state of one run while it goes (``sample``, ``group``: the sample being measured)."""

    rheo: Rheometer
    sampler: Sampler
    outcome: RunOutcome
    store: RunStore | None = None
    resume: ResumePlan | None = None
    seed: int | None = None
    """Sent again after every scene load (a load re-seeds the noise)."""
    total_points: int = 0
    samples: tuple[SampleInfo, ...] = ()
    """Every sample of the procedure, in order (what the analyse step reduces)."""
    on_progress: ProgressCallback | None = None
    done: int = 0
    scene: str | None = None
    scene_text: str | None = None
    yield_torque: float | None = None
    """The instrument's stated static yield torque (N·m; nan: none), cached per scene load."""
    sample: SampleInfo | None = None
    group: h5py.Group | None = None
    measured: dict[str, list[PointResult]] = field(default_factory=dict)
    """The sweeps measured so far in the current sample (or at top level), by step name."""
    folder: str = ""
    """The procedure file's folder: scene files named in it are relative to it."""

    def label(self, name: str) -> str:
        """The step's name as shown in progress: ``sample/step`` inside a sample."""
        return f"{self.sample.name}/{name}" if self.sample else name

    def step_key(self, name: str) -> tuple[str, str]:
        """The key of a step's points in ``outcome.steps``."""
        return (self.sample.name if self.sample else "", name)

    def report(self, sim_time_s: float, label: str, control: str = "",
               setpoint: float = float("nan"), last: PointResult | None = None) -> None:
        """Tell the progress display (called often: keep ``on_progress`` cheap)."""
        if self.on_progress is not None:
            self.on_progress(Progress(self.done, self.total_points, sim_time_s, control,
                                      setpoint, last, label))

    def load_scene(self, scene: str) -> None:
        """Swap the cell: SCENE:LOAD (a scene file relative to the procedure's folder), the
        run's seed again, a fresh trace sequence."""
        self.rheo.load_scene(scene_reference(scene, self.folder))
        if self.seed is not None:
            self.rheo.seed = self.seed
        self.sampler.resync()
        self.scene, self.scene_text, self.yield_torque = scene, None, None

    def scene_yaml(self) -> str:
        """SCENE:YAML? of the loaded scene ("" if the instrument has none), cached per load."""
        if self.scene_text is None:
            try:
                self.scene_text = self.rheo.scene_yaml
            except InstrumentError:
                self.rheo.clear()
                self.scene_text = ""
        return self.scene_text

    def scene_info(self) -> SceneInfo:
        """What the scene text says of the sample (for torques relative to the yield torque).

        A raft whose scene text states no yield stress (its law is fitted when the scene
        loads) takes the static yield torque the instrument states (``SCENE:RAFT?``, an
        emulator extension; an instrument without it leaves the torque unknown)."""
        try:
            info = parse_scene_info(self.scene_yaml())
        except SceneInfoError as exc:
            raise StepError(
                f"torques relative to the yield torque need the sample's yield stress: {exc}; "
                "give the torques in N·m instead (relative_to: none)"
            ) from None
        if info.yield_stress_n_m is None and info.raft_model is not None:
            info = dataclasses.replace(info, yield_torque_n_m=self.stated_yield_torque_n_m())
        return info

    def stated_yield_torque_n_m(self) -> float | None:
        """The instrument's static yield torque of its raft (N·m), or None where it states
        none (no such query, or a model without a closed form); cached per scene load."""
        if self.yield_torque is None:
            try:
                value = self.rheo.raft_sample.get("static_yield_torque_n_m")
            except (InstrumentError, ValueError, AttributeError):
                self.rheo.clear()
                value = None
            self.yield_torque = (float(value) if isinstance(value, (int, float))
                                 and math.isfinite(value) and value > 0 else math.nan)
        return None if math.isnan(self.yield_torque) else self.yield_torque

    def step_attrs(self, kind: str) -> dict[str, object]:
        """The attributes every step group starts with."""
        return {"kind": kind, "scene": self.scene or "", "started_utc": utc_now(),
                "trace_period_s": self.rheo.trace_period_s}

    def keep_scene_text(self, group: h5py.Group) -> None:
        """A step run on another scene than its sample's keeps that scene's text."""
        if self.store is not None and self.sample is not None and self.scene != self.sample.scene:
            self.store.write_text(group, "scene_yaml", self.scene_yaml())

    def collect_events(self, point: PointResult) -> None:
        """Move instrument events queued during the point into it (status ``error``)."""
        if self.rheo.error_count:
            errors = self.rheo.drain_errors()
            point.events = [f"{error.code},{error.message}" for error in errors]
            if errors:
                point.status = "error"
