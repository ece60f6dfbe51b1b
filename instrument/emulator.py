"""The emulated instrument as a whole: a scene, the cell's models and the devices it names.

The emulator builds only what the loaded scene needs, through the registries: the liquid of
the cell (a clean surface, or one that moves with a raft), the raft model named by
``raft.model`` (rafts/registry.py), and the devices (devices/registry.py; every scene has the
rheometer). The server drives it through a small surface: ``device(name)`` for settings and
readings, ``process(dt)`` to advance simulated time (each device in registration order, the
rheometer first since it moves rotor, liquid and raft), ``pop_events()`` for the error queue.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from granular_raft.instrument.cell.liquid import DoubleGapGeometry, LiquidFlow, LiquidGridSpec
from granular_raft.instrument.devices.base import BuildContext, Device
from granular_raft.instrument.devices.registry import DEVICE_KINDS
from granular_raft.instrument.errors import SETTINGS_CONFLICT, InstrumentError
from granular_raft.instrument.rafts.base import RaftCell, RaftModel
from granular_raft.instrument.rafts.registry import NO_RAFT, raft_kind
from granular_raft.instrument.scenes.load import SceneLibrary, builtin_scene_names, load_scene
from granular_raft.instrument.scenes.schema import Scene

LIQUIDS_KEPT = 4
"""Liquid models an emulator keeps decomposed, so that swapping between scenes of one cell
(the paper's five rafts and the blank) reuses the eigendecomposition (~0.3 s each)."""


@cache
def project_version() -> str:
    """Installed version of this project (or 'dev' when run from a source tree)."""
    try:
        return metadata.version("granular-raft-rheometer")
    except metadata.PackageNotFoundError:
        return "dev"


def surface_of(scene: Scene) -> str:
    """The liquid's top condition the scene's raft model needs ("free" without a raft)."""
    return "free" if scene.raft_model == NO_RAFT else raft_kind(scene.raft_model).surface


def _liquid_key(scene: Scene) -> tuple:
    return (tuple(sorted(scene.geometry.items())), scene.liquid["density_kg_m3"],
            scene.liquid["viscosity_pa_s"], tuple(sorted(scene.numerics["liquid_grid"].items())),
            surface_of(scene))


def build_liquid(scene: Scene) -> LiquidFlow:
    """The liquid model of a scene's cell, eigendecomposed (a new model every call)."""
    liquid = LiquidFlow.double_gap(DoubleGapGeometry(**scene.geometry),
                                   scene.liquid["density_kg_m3"], scene.liquid["viscosity_pa_s"],
                                   LiquidGridSpec(**scene.numerics["liquid_grid"]),
                                   surface=surface_of(scene))
    liquid.modal()
    return liquid


def raft_cell(liquid: LiquidFlow, geometry: Mapping[str, float]) -> RaftCell:
    """The raft's view of a raft-covered liquid: its bins, conductances and gaps."""
    modal = liquid.modal()
    gaps = {}
    for gap in ("inner", "outer"):
        bins = modal.raft_gap_bins(gap)
        gaps[gap] = (bins.faces_m, bins.index)
    return RaftCell(modal.raft_bin_centres_m, modal.raft_conductance_n_m_s, gaps, dict(geometry))


def build_raft(scene: Scene, liquid: LiquidFlow, seed: int) -> RaftModel | None:
    """The scene's raft model on its liquid (None without a raft)."""
    if scene.raft_model == NO_RAFT:
        return None
    kind = raft_kind(scene.raft_model)
    return kind.build(scene.raft, raft_cell(liquid, scene.geometry),
                      scene.numerics["liquid_period_s"], seed)


def _call(work: Callable[[], Any]) -> Any:
    return work()


class Emulator:
    """Scene, cell models and devices; advanced by ``process(dt)``."""

    def __init__(self, scene: str | Path = "blank", seed: int | None = None) -> None:
        self._liquids: dict[tuple, LiquidFlow] = {}
        self.long_call: Callable[[Callable[[], Any]], Any] = _call
        """How a device runs a long computation that touches no state others read (a raft
        exchange): plainly here; a server replaces it to answer queries meanwhile."""
        self.stop_requested: Callable[[], bool] = lambda: False
        """Whether the running advance is to end: never here; a server answers from ABOR."""
        self._build(load_scene(scene), seed)

    def _long_call(self, work: Callable[[], Any]) -> Any:
        return self.long_call(work)

    def _stop_requested(self) -> bool:
        return bool(self.stop_requested())

    def _liquid_for(self, scene: Scene) -> LiquidFlow:
        key = _liquid_key(scene)
        liquid = self._liquids.pop(key, None) or build_liquid(scene)
        self._liquids[key] = liquid  # most recently used last
        while len(self._liquids) > LIQUIDS_KEPT:
            self._liquids.pop(next(iter(self._liquids)))
        return liquid

    def _build(self, scene: Scene, seed: int | None) -> None:
        seed = scene.seed if seed is None else seed
        liquid = self._liquid_for(scene)
        raft = build_raft(scene, liquid, seed)
        devices: dict[str, Device] = {}
        for kind in DEVICE_KINDS:
            section = scene.raw.get(kind.section)
            if section is None:
                continue
            devices[kind.name] = kind.build(
                section, scene.raw, BuildContext(liquid, raft, seed, dict(devices),
                                                 self._long_call, self._stop_requested))
        # commit only once everything is built, so a failed load keeps the old scene
        self.scene = scene
        self.liquid = liquid
        self.raft = raft
        self.devices = devices

    def load_scene(self, name_or_path: str | Path, seed: int | None = None,
                   library: SceneLibrary | None = None) -> None:
        """Replace the scene; time restarts at 0. On any error the old scene stays loaded.

        ``library``: where the scene may come from (a server's confinement); None reads any
        built-in name or file path.
        """
        scene = load_scene(name_or_path) if library is None else library.load(name_or_path)
        self._build(scene, seed)

    def device(self, name: str) -> Any:
        """The loaded scene's device ``name``, or -221 naming what the scene has."""
        try:
            return self.devices[name]
        except KeyError:
            raise InstrumentError(
                SETTINGS_CONFLICT, f"the loaded scene {self.scene.name!r} has no {name}; its "
                f"devices: {', '.join(self.devices)}") from None

    @property
    def rheometer(self) -> Any:
        """The rheometer device (every scene has one)."""
        return self.devices["rheometer"]

    @staticmethod
    def builtin_scenes() -> list[str]:
        return builtin_scene_names()

    @property
    def seed(self) -> int:
        return self.rheometer.seed

    def reseed(self, seed: int) -> None:
        for device in self.devices.values():
            device.reseed(seed)

    @property
    def sim_time_s(self) -> float:
        return self.rheometer.sim_time_s

    @property
    def trace_period_s(self) -> float:
        return self.rheometer.trace_period_s

    def set_trace_period(self, seconds: float) -> None:
        self.rheometer.set_trace_period(seconds)

    def identity(self) -> str:
        p = self.scene.rheometer
        return f"{p['maker']},{p['model']},{p['serial']},{project_version()}"

    def reset(self) -> None:
        """*RST: every device to its power-on settings; the scene stays loaded."""
        for device in self.devices.values():
            device.reset()

    def process(self, dt_s: float) -> dict[str, Any]:
        """Advance simulated time; return each device's output (the rheometer's trace rows
        t_s, torque, speed, angle), by device name.

        A device that fails part way raises InstrumentError with what it produced up to its
        last good state in ``outputs``; the devices after it do not run.
        """
        for device in self.devices.values():
            prepare = getattr(device, "prepare", None)
            if prepare is not None:  # a device that needs the raft recorded during the step
                prepare(dt_s)
        outputs: dict[str, Any] = {}
        for name, device in self.devices.items():
            try:
                outputs[name] = device.process(dt_s)
            except InstrumentError as err:
                outputs.update(err.outputs or {})
                err.outputs = outputs
                raise
        return outputs

    def raft_sample(self) -> dict[str, Any]:
        """The loaded raft as its model runs it (``SCENE:RAFT?``): ``model`` ("none" without a
        raft) and what the model's optional ``sample()`` adds (laws, static yield torque)."""
        if self.raft is None:
            return {"model": NO_RAFT}
        sample = getattr(self.raft, "sample", None)
        return {"model": self.raft.key, **(sample() if callable(sample) else {})}

    def pop_events(self) -> list[tuple[int, str]]:
        events: list[tuple[int, str]] = []
        for device in self.devices.values():
            events += device.pop_events()
        return events
