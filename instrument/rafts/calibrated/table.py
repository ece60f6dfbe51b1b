"""Calibration tables of the DEM-calibrated raft: the DEM sectors' own flow curves, per gap.

A table holds, for each gap of a DEM scene, the steady stress of its sector sheared alone at
a few rates (``rheo sim flow-curve``'s machinery, run by ``rheo calibrate``), with standard
errors. It depends only on the sectors' physics, so it is stored under a key that hashes the
two sectors' DEM settings (the sector angle, a lever measured on its own, and the settings
that change speed but not results are left out) and PHYSICS_VERSION, which is raised when the
DEM engine's physics changes (a change of code alone keeps the key: the engine's results are
checked by its tests, and the table states the commands that made it). A mechanism added to
the engine later, opt-in through a switch field, is keyed only when switched on: while its
switch holds its off value (NEUTRAL), the switch and the fields that only matter when it is
on are dropped from the key, so that tables made before the mechanism existed, and scenes
that leave it off, keep their keys.

Where tables live: ``$GRANULAR_RAFT_CACHE/calibration/<key>.json`` (default
``~/.cache/granular-raft/calibration``) for tables made here, and the project's shipped
tables in this package's ``tables/`` folder. :func:`find_table` looks in that order.

File format (JSON, SI, stresses 2D in N/m): see :meth:`CalibrationTable.to_json`; the field
list is in docs/data.md, "Calibration tables".
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from granular_raft.instrument.cache_dirs import cache_dir as cache_root
from granular_raft.instrument.rafts.dem.config import DemConfig

FORMAT = "rheo-dem-calibration/1"
PHYSICS_VERSION = 1
"""Raised when the DEM engine's physics changes, so that older tables stop matching."""
NOT_PHYSICS = ("source", "sector_angle_rad", "neighbour_skin_frac", "max_overlap_stop_frac")
"""DemConfig fields left out of the key: labels, the sector angle (a lever with its own
measurement) and settings that change the speed or the failure threshold, not the results."""
NEUTRAL: Mapping[str, tuple[float, tuple[str, ...]]] = {
    "lubrication_factor": (0.0, ("lubrication_range_frac", "lubrication_min_gap_frac",
                                 "lubrication_tangential")),
}
"""Switch field -> (its off value, the fields that only matter when it is on). A sector whose
switch is off has the switch and those fields dropped from its key."""
GAPS = ("inner", "outer")
SHIPPED = Path(__file__).resolve().parent / "tables"


class TableError(ValueError):
    """A calibration table that cannot be used; the message names the file and the field."""


def physics_key(sectors: Mapping[str, DemConfig]) -> str:
    """Hash of the physics both gaps' sectors depend on (32 hex digits)."""
    if set(sectors) != set(GAPS):
        raise ValueError(f"a calibration covers both gaps {GAPS}; got {sorted(sectors)}")
    physics = {gap: keyed_fields(sectors[gap]) for gap in GAPS}
    text = json.dumps({"format": FORMAT, "physics_version": PHYSICS_VERSION,
                       "sectors": physics}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def keyed_fields(cfg: DemConfig) -> dict[str, Any]:
    """The fields of one sector that enter the key: all but NOT_PHYSICS, and without the
    switch and dependent fields of each NEUTRAL mechanism that is off."""
    fields = {k: v for k, v in dataclasses.asdict(cfg).items() if k not in NOT_PHYSICS}
    for switch, (off, dependent) in NEUTRAL.items():
        if fields[switch] == off:
            for name in (switch, *dependent):
                del fields[name]
    return fields


def cache_dir() -> Path:
    """Where tables made on this machine are kept."""
    return cache_root("calibration")


@dataclass(frozen=True)
class CalibrationPoint:
    """One rate of one gap's flow curve (SI; stress at the moving wall, -T / (2 pi R^2))."""

    rate_gamma_m_t_c: float
    wall_speed_rad_s: float
    tau_n_m: float
    tau_n_m_se: float
    slip: float
    slip_se: float
    n_seeds: int
    n_blocks: int
    cpu_s: float


@dataclass(frozen=True)
class GapCurve:
    """One gap's points, by increasing rate, with the radii of its walls (m)."""

    moving_wall_radius_m: float
    fixed_wall_radius_m: float
    points: tuple[CalibrationPoint, ...]


@dataclass(frozen=True)
class CalibrationTable:
    """Both gaps' flow curves of one DEM physics, and how they were measured."""

    key: str
    scene: str
    sigma_n_m: float
    capillary_time_s: float
    run: Mapping[str, Any]
    """The flow-curve settings: sector_angle_rad per gap, seeds, strain, settle_strain, blocks."""
    gaps: Mapping[str, GapCurve]
    commands: tuple[Mapping[str, str], ...] = field(default_factory=tuple)
    """Every command that added to the table: {"utc", "command"}."""

    def to_json(self) -> str:
        data = {"format": FORMAT, "key": self.key, "scene": self.scene,
                "sigma_n_m": self.sigma_n_m, "capillary_time_s": self.capillary_time_s,
                "run": dict(self.run), "commands": [dict(c) for c in self.commands],
                "gaps": {g: {"moving_wall_radius_m": c.moving_wall_radius_m,
                             "fixed_wall_radius_m": c.fixed_wall_radius_m,
                             "points": [dataclasses.asdict(p) for p in c.points]}
                         for g, c in self.gaps.items()}}
        return json.dumps(data, indent=1, sort_keys=True) + "\n"


def _finite(value: Any, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TableError(f"{where}: {value!r} is not a finite number")
    if positive and value <= 0:
        raise TableError(f"{where}: {value!r} must be > 0")
    return float(value)


def table_from_json(text: str, source: str) -> CalibrationTable:
    """Parse and check a table; TableError names ``source`` and the field on any problem."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise TableError(f"{source}: not JSON ({err})") from None
    found = data.get("format") if isinstance(data, dict) else None
    if found != FORMAT:
        raise TableError(f"{source}: format is {found!r}, expected {FORMAT!r}")
    gaps = data.get("gaps")
    if not isinstance(gaps, dict) or set(gaps) != set(GAPS):
        raise TableError(f"{source}: gaps must be {list(GAPS)}")
    curves = {}
    names = [f.name for f in dataclasses.fields(CalibrationPoint)]
    for gap in GAPS:
        g = gaps[gap]
        if not isinstance(g, dict) or not isinstance(g.get("points", []), list):
            raise TableError(f"{source}: gaps.{gap} must be a mapping whose points are a list")
        points = []
        for i, p in enumerate(g.get("points", [])):
            where = f"{source}: gaps.{gap}.points[{i}]"
            if not isinstance(p, dict) or set(p) != set(names):
                raise TableError(f"{where}: fields must be {names}")
            values = {k: _finite(p[k], f"{where}.{k}") for k in names}
            if values["rate_gamma_m_t_c"] <= 0 or values["tau_n_m_se"] < 0:
                raise TableError(f"{where}: rate must be > 0 and tau_n_m_se >= 0")
            values["n_seeds"], values["n_blocks"] = int(values["n_seeds"]), int(values["n_blocks"])
            points.append(CalibrationPoint(**values))
        points.sort(key=lambda p: p.rate_gamma_m_t_c)
        curves[gap] = GapCurve(_finite(g.get("moving_wall_radius_m"), f"{source}: gaps.{gap}."
                                       "moving_wall_radius_m", positive=True),
                               _finite(g.get("fixed_wall_radius_m"), f"{source}: gaps.{gap}."
                                       "fixed_wall_radius_m", positive=True), tuple(points))
    return CalibrationTable(
        key=str(data.get("key")), scene=str(data.get("scene")),
        sigma_n_m=_finite(data.get("sigma_n_m"), f"{source}: sigma_n_m", positive=True),
        capillary_time_s=_finite(data.get("capillary_time_s"), f"{source}: capillary_time_s",
                                 positive=True),
        run=dict(data.get("run") or {}), gaps=curves,
        commands=tuple(dict(c) for c in data.get("commands") or ()))


def read_table(path: Path) -> CalibrationTable:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise TableError(f"{path}: cannot be read ({err.strerror})") from None
    return table_from_json(text, str(path))


def write_table(table: CalibrationTable, path: Path) -> Path:
    """Write atomically (a killed write leaves the previous file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(path.suffix + ".partial")
    partial.write_text(table.to_json(), encoding="utf-8")
    os.replace(partial, path)
    return path


def table_locations(key: str) -> list[Path]:
    """Where a table of this key is looked for, in order: this machine's cache, shipped."""
    return [cache_dir() / f"{key}.json", SHIPPED / f"{key}.json"]


def find_table(key: str) -> CalibrationTable | None:
    """The first table of this key that exists (cache, then shipped), or None."""
    for path in table_locations(key):
        if path.exists():
            table = read_table(path)
            if table.key != key:
                raise TableError(f"{path}: holds key {table.key}, expected {key} (renamed file?)")
            return table
    return None
