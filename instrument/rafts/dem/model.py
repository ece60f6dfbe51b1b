"""The DEM raft on the rheometer: one discrete-element sector per gap, behind the raft seam.

At face value: every DEM step the physics needs, no shortcut. Each coupling period
(``raft.coupling_period_s``, a whole number of control periods) the rheometer hands over the
cylinder's mean speed over the period and the liquid's top-cell angular velocities, and the
model

- advances both sectors over the period, concurrently on two threads (they are independent
  between exchanges), with the glued wall of the measuring cylinder turning at that mean speed
  (so the DEM wall turns by exactly the angle the rotor turned) and the disks' drag acting
  towards the liquid's surface velocity u_theta(r) under them;
- returns the sectors' torques on the cylinder, each the period's mean scaled by 2 pi / Theta
  to the full circumference, summed, as the raft's torque for the next period (explicit: the
  sensitivity is 0; the rotor's inertia, 1e-4 kg m^2, dwarfs what the raft can change in one
  period);
- sets the raft's angular velocity per liquid bin to the mean azimuthal velocity of the disks
  whose centres lie in that bin (glued wall disks included), so that the liquid's surface
  moves with the raft (no slip); an empty bin takes the value interpolated from its neighbours.

Sector seeds: the outer sector is drawn from the scene's seed (as ``rheo sim dem`` of the same
scene), the inner one from seed + 1. Packings are cached on disk (packing_cache.py). A DEM
blow-up restores both sectors to the end of the last good exchange and raises event 201.
"""

from __future__ import annotations

import copy
import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from granular_raft.instrument.errors import NUMERICAL_FAULT, SETTINGS_CONFLICT, InstrumentError
from granular_raft.instrument.rafts.base import RaftCell, RaftCoupling, RaftSnapshot
from granular_raft.instrument.rafts.dem import packing_cache
from granular_raft.instrument.rafts.dem.config import (
    DEM_RAFT_FIELDS,
    DemConfig,
    dem_sector_configs,
)
from granular_raft.instrument.rafts.dem.engine import DemRaft
from granular_raft.instrument.rafts.dem.errors import DemInstabilityError
from granular_raft.instrument.rafts.dem.geometry import spatial_order
from granular_raft.instrument.rafts.dem.packing import pack
from granular_raft.instrument.validation import ConfigError, validate_section

GAPS = ("inner", "outer")


@dataclass(frozen=True)
class _Mean:
    """A sector's mean wall torque over a period run in pieces."""

    wall_torque_n_m: float


@dataclass(frozen=True)
class DemRaftSetup:
    """The validated ``raft:`` section of a DEM scene: one sector config per gap it names."""

    sectors: Mapping[str, DemConfig]
    coupling_period_s: float
    source: str

    def sector(self, gap: str | None = None) -> DemConfig:
        """The sector of ``gap`` (default: the outer one, or the only one)."""
        if gap is None:
            gap = "outer" if "outer" in self.sectors else next(iter(self.sectors))
        if gap not in self.sectors:
            raise ConfigError(self.source, "raft.gap", gap,
                              "allowed: one of " + ", ".join(self.sectors))
        return self.sectors[gap]


def sector_seed(seed: int, gap: str) -> int:
    """The seed a gap's sector is drawn from."""
    return int(seed) + (1 if gap == "inner" else 0)


def build_sector(cfg: DemConfig, seed: int) -> tuple[DemRaft, bool]:
    """The sector of ``cfg`` drawn from ``seed``, its packing from the disk cache when there;
    (raft, whether the packing was cached)."""
    key = packing_cache.packing_key(cfg, seed)
    cached = packing_cache.load(key)
    if cached is not None:
        xy, radii, walls = cached
        return DemRaft(cfg, xy, radii, walls), True
    rng = np.random.default_rng(seed)
    walls = DemRaft.make_walls(cfg, rng)
    xy, radii = pack(cfg, walls, rng)
    order = spatial_order(xy, 2.0 * cfg.particle_diameter_m / cfg.r_in_m)
    xy, radii = xy[order], radii[order]
    packing_cache.store(key, xy, radii, walls)
    return DemRaft(cfg, xy, radii, walls), False


def bin_omega(state: Any, faces_m: np.ndarray) -> np.ndarray:
    """Mean angular velocity (rad/s) of the disks whose centres lie between consecutive faces;
    empty bins interpolated from their neighbours (faces in either order)."""
    x, y = state.positions_m[:, 0], state.positions_m[:, 1]
    vx, vy = state.velocities_m_s[:, 0], state.velocities_m_s[:, 1]
    r = np.hypot(x, y)
    v_theta = (x * vy - y * vx) / r
    ascending = faces_m[0] < faces_m[-1]
    edges = faces_m if ascending else faces_m[::-1]
    which = np.searchsorted(edges, r, side="right") - 1
    inside = (which >= 0) & (which < edges.size - 1)
    n = edges.size - 1
    counts = np.bincount(which[inside], minlength=n)
    sums = np.bincount(which[inside], weights=v_theta[inside], minlength=n)
    centres = 0.5 * (edges[1:] + edges[:-1])
    filled = counts > 0
    if not filled.any():
        return np.zeros(n)
    omega = np.interp(centres, centres[filled], sums[filled] / counts[filled] / centres[filled])
    return omega if ascending else omega[::-1]


class DemRaftModel:
    """Two discrete-element sectors (inner and outer gap) coupled to rotor and liquid."""

    key: ClassVar[str] = "dem"
    surface: ClassVar[str] = "raft"

    @staticmethod
    def parse(section: Mapping[str, Any], scene: Mapping[str, Any], source: str
              ) -> DemRaftSetup:
        sectors = dem_sector_configs(section, scene["geometry"], scene["liquid"], source)
        period = validate_section(section, DEM_RAFT_FIELDS, source, "raft")["coupling_period_s"]
        control = scene.get("rheometer", {}).get("control_period_s")
        if control:
            steps = period / control
            if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
                raise ConfigError(source, "raft.coupling_period_s", period,
                                  f"allowed: a whole number of the rheometer's control "
                                  f"periods ({control:g} s)")
        return DemRaftSetup(sectors, float(period), source)

    @classmethod
    def build(cls, config: DemRaftSetup, cell: RaftCell, liquid_period_s: float,
              seed: int) -> DemRaftModel:
        if set(config.sectors) != set(GAPS):
            raise InstrumentError(
                SETTINGS_CONFLICT, f"{config.source}: the rheometer needs a DEM sector in both "
                "gaps (raft.gap: both); a one-gap scene runs alone with `rheo sim dem`")
        return cls(config, cell, seed)

    def __init__(self, config: DemRaftSetup, cell: RaftCell, seed: int) -> None:
        self.config = config
        self.cell = cell
        self.coupling_period_s = config.coupling_period_s
        self.compiled = None
        self.omega_raft_rad_s = np.zeros(cell.n_bins)
        self.sectors: dict[str, DemRaft] = {}
        self.packings_cached: dict[str, bool] = {}
        for gap in GAPS:
            raft, cached = build_sector(config.sectors[gap], sector_seed(seed, gap))
            raft.threads = 1  # the two sectors run side by side, one thread each
            self.sectors[gap] = raft
            self.packings_cached[gap] = cached
        self._surface = {gap: self._surface_points(gap) for gap in GAPS}
        self.sector_torques_n_m = {gap: 0.0 for gap in GAPS}
        """Resisting torque of each gap's raft on the cylinder at the last exchange (N m)."""
        self.exchanges = 0
        self.time_s = 0.0
        """Sim time the sectors have reached (the end of the last exchange)."""
        self._wanted: list[float] = []
        self._taken: list[tuple[float, RaftSnapshot]] = []
        self.parallel = True
        """Step the two sectors side by side on two threads (False: one after the other)."""

    def _surface_points(self, gap: str) -> tuple[np.ndarray, np.ndarray]:
        """Radii of a gap's liquid bins in increasing order, and the bins' indices."""
        faces, index = self.cell.gaps[gap]
        radii = self.cell.bin_centres_m[index]
        order = np.argsort(radii)
        return radii[order], np.asarray(index)[order]

    # ------------------------------------------------------------------ seam
    def reset(self) -> RaftCoupling:
        self.omega_raft_rad_s[:] = 0.0
        return RaftCoupling()

    def exchange(self, period_s: float, omega_now_rad_s: float, omega_mean_rad_s: float,
                 liquid_omega_rad_s: np.ndarray, drive_n_m: float) -> RaftCoupling:
        saved = {gap: copy.deepcopy(raft) for gap, raft in self.sectors.items()}
        results: dict[str, Any] = {}
        failures: dict[str, BaseException] = {}

        start = self.time_s
        wanted = [t for t in self._wanted if t <= start + period_s * (1 + 1e-12)]
        self._wanted = [t for t in self._wanted if t > start + period_s * (1 + 1e-12)]
        taken: list[tuple[float, RaftSnapshot]] = []

        def run(gap: str) -> None:
            radii, index = self._surface[gap]
            flow = (radii, np.asarray(liquid_omega_rad_s)[index] * radii)
            try:
                instants = wanted if gap == "outer" else []
                results[gap] = self._advance_recording(gap, start, period_s, omega_mean_rad_s,
                                                       flow, instants, taken)
            except BaseException as exc:  # reported below, in the calling thread
                failures[gap] = exc

        if self.parallel:
            helper = threading.Thread(target=run, args=("inner",), name="dem-inner",
                                      daemon=True)
            helper.start()
            run("outer")
            helper.join()
        else:
            run("inner")
            run("outer")
        if failures:
            self.sectors = saved
            self._wanted = sorted(wanted + self._wanted)
            gap, exc = next(iter(failures.items()))
            if isinstance(exc, DemInstabilityError | ValueError):
                raise InstrumentError(NUMERICAL_FAULT, f"DEM instability in the {gap} gap's "
                                      f"sector: {exc}") from exc
            raise exc
        for gap in GAPS:
            self.sector_torques_n_m[gap] = -float(results[gap].wall_torque_n_m)
            faces, index = self.cell.gaps[gap]
            self.omega_raft_rad_s[index] = bin_omega(self.sectors[gap].state(), faces)
        self.exchanges += 1
        self.time_s = start + period_s
        self._taken.extend(taken)
        return RaftCoupling(torque_n_m=sum(self.sector_torques_n_m.values()),
                            sensitivity_n_m_s=0.0, omega_ref_rad_s=omega_now_rad_s)

    def _advance_recording(self, gap: str, start: float, period_s: float, omega: float,
                           flow: tuple[np.ndarray, np.ndarray], instants: list[float],
                           taken: list[tuple[float, RaftSnapshot]]) -> Any:
        """Advance one sector over the period, stopping at whole DEM steps nearest to the
        ``instants`` to record the sector there (the same steps as one run: the pieces are
        the period's steps, of the same size)."""
        raft = self.sectors[gap]
        if not instants:
            return raft.advance(period_s, omega, flow)
        nsteps = max(1, math.ceil(period_s / raft.dt_s - 1e-9))
        dt = period_s / nsteps
        marks = sorted({min(nsteps, max(0, round((t - start) / dt))) for t in instants})
        done, weighted, last = 0, 0.0, None
        states: dict[int, Any] = {}
        for mark in marks:
            if mark > done:
                last = raft.run(mark - done, dt, omega, flow)
                weighted += last.wall_torque_n_m * (mark - done)
                done = mark
            states[mark] = raft.state()
        if done < nsteps:
            last = raft.run(nsteps - done, dt, omega, flow)
            weighted += last.wall_torque_n_m * (nsteps - done)
        for t in instants:
            mark = min(nsteps, max(0, round((t - start) / dt)))
            taken.append((t, self._sector_snapshot(states[mark])))
        return _Mean(weighted / nsteps)

    def _sector_snapshot(self, state: Any) -> RaftSnapshot:
        return RaftSnapshot(state.time_s, extra={
            "sectors": {"outer": state},
            "sector_angle_rad": {g: r.sector for g, r in self.sectors.items()}})

    def schedule_snapshots(self, times_s: Any) -> None:
        """Record the outer (filmed) sector at these sim times as the sectors pass them."""
        self._wanted = sorted(set(self._wanted) | {float(t) for t in times_s})

    def take_snapshots(self) -> list[tuple[float, RaftSnapshot]]:
        """(requested time, snapshot) of every instant recorded since the last call."""
        taken, self._taken = self._taken, []
        return taken

    def snapshot(self, time_s: float) -> RaftSnapshot:
        """The outer (filmed) sector's disks; both sectors' states in ``extra``."""
        states = {gap: raft.state() for gap, raft in self.sectors.items()}
        outer = states["outer"]
        mobile = outer.kinds == 0
        return RaftSnapshot(time_s, positions_m=outer.positions_m[mobile],
                            velocities_m_s=outer.velocities_m_s[mobile],
                            radii_m=outer.radii_m[mobile], bin_centres_m=self.cell.bin_centres_m,
                            omega_rad_s=self.omega_raft_rad_s.copy(),
                            extra={"sectors": states,
                                   "sector_angle_rad": {g: r.sector for g, r in
                                                        self.sectors.items()}})

    @property
    def particle_count(self) -> int:
        return sum(raft.n_mobile for raft in self.sectors.values())

    def sample(self) -> dict[str, Any]:
        """The raft as this model runs it (SCENE:RAFT?): disks per gap; no closed-form yield."""
        return {"phi": self.config.sectors["outer"].surface_fraction,
                "disks": {gap: raft.n_mobile for gap, raft in self.sectors.items()},
                "static_yield_torque_n_m": None, "describe": self.describe()}

    def describe(self) -> str:
        parts = [f"{gap}: {raft.n_mobile} disks in {raft.sector:.3g} rad"
                 for gap, raft in self.sectors.items()]
        return "; ".join(parts) + f"; coupling every {self.coupling_period_s * 1e3:g} ms"

