"""What a calibration measures, whether a table already holds it, and the table it makes.

The sectors are the scene's two DEM sectors (a ``raft.model: dem`` scene with ``gap: both``,
or a ``dem-calibrated`` scene, whose raft section carries the same DEM keys, read without
its table). ``--sector``
sets the outer sector's angle and the inner one is scaled by the same factor, so the ratio of
the scene's two angles is kept (for the built-in scenes that ratio holds as many disks in
both gaps: the ratio of the gaps' areas). Each gap is one flow curve of the flow-curve
machinery (instrument/flowcurve) at its defaults for sampling, bins and surface flow; the
table key hashes the sectors' physics (rafts/calibrated/table.py), not the sector angle.
"""

from __future__ import annotations

import calendar
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from granular_raft.drivers.schema import load_yaml
from granular_raft.instrument.flowcurve import spec as S
from granular_raft.instrument.rafts.calibrated.table import (
    GAPS,
    CalibrationPoint,
    CalibrationTable,
    GapCurve,
    physics_key,
)
from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.geometry import min_sector_angle_rad
from granular_raft.instrument.rafts.dem.model import DemRaftSetup, sector_seed
from granular_raft.instrument.scenes.load import resolve_scene_text
from granular_raft.instrument.scenes.schema import parse_scene

CALIBRATED_MODEL = "dem-calibrated"
SAMPLES_PER_STRAIN = 50
"""Measurement chunks per strain unit (``rheo sim flow-curve``'s default)."""
BINS = 16
SURFACE_FLOW = "couette"
COMMAND_MERGE_S = 2.0
"""Both working files record each command; entries this close with the same text are one."""


class PlanError(ValueError):
    """A setting that cannot be measured; ``param`` names the option or argument."""

    def __init__(self, param: str, message: str) -> None:
        super().__init__(message)
        self.param = param


@dataclass(frozen=True)
class Plan:
    """Both gaps' sectors (at the calibration's angles), specs and seeds, and the settings a
    table records."""

    key: str
    scene: str
    cfgs: Mapping[str, DemConfig]
    specs: Mapping[str, S.FlowCurveSpec]
    base_seeds: Mapping[str, int]
    blocks: int

    def settings(self) -> dict[str, Any]:
        """The settings that decide a table's numbers (seeds and rates apart)."""
        spec = self.specs["outer"]
        return {"sector_angle_rad": {g: self.cfgs[g].sector_angle_rad for g in GAPS},
                "strain": spec.strain, "settle_strain": spec.settle_strain,
                "blocks": self.blocks, "samples_per_strain": spec.samples_per_strain,
                "bins": spec.bins, "surface_flow": spec.surface_flow}

    def tasks(self, rates: Sequence[float], seeds: int) -> list[tuple[str, S.Task]]:
        """(gap, task) for every gap, rate and seed (seeds: the gap's sector seed, +1, ...)."""
        return [(g, S.Task(r, self.base_seeds[g] + k)) for g in GAPS for r in rates
                for k in range(seeds)]


@dataclass(frozen=True)
class SceneSectors:
    """What a calibration needs of a scene: its name, seed and two DEM sectors."""

    name: str
    seed: int
    sectors: Mapping[str, DemConfig]


def load_sectors(name_or_path: str) -> SceneSectors:
    """The DEM sectors of a built-in scene or a scene file. A dem-calibrated scene is read
    without its raft's table (loading it needs the table, which is what is made here): the
    rest of the scene is validated as usual, then its raft section by the calibrated model's
    ``calibrated_sectors``. PlanError("SCENE") for a scene without both sectors; ConfigError
    or FileNotFoundError for a scene that cannot be loaded."""
    source, text = resolve_scene_text(name_or_path)
    try:
        data = load_yaml(text)
    except yaml.YAMLError:
        data = None  # parse_scene reports it
    raft = data.get("raft") if isinstance(data, Mapping) else None
    if isinstance(raft, Mapping) and raft.get("model") == CALIBRATED_MODEL:
        from granular_raft.instrument.rafts.calibrated.model import calibrated_sectors

        bare = {k: v for k, v in data.items() if k != "raft"}
        scene = parse_scene(yaml.safe_dump(bare, sort_keys=False), source)
        sectors, _ = calibrated_sectors(raft, scene.raw, source)
        return SceneSectors(scene.name, scene.seed, sectors)
    scene = parse_scene(text, source)
    if not isinstance(scene.raft, DemRaftSetup):
        raise PlanError("SCENE", f"{scene.name}: raft.model is {scene.raft_model!r}; allowed: "
                        f"a scene with DEM sectors (raft.model dem with gap both, or "
                        f"{CALIBRATED_MODEL})")
    if set(scene.raft.sectors) != set(GAPS):
        raise PlanError("SCENE", f"{scene.name}: raft.gap gives a sector only in the "
                        f"{'/'.join(sorted(scene.raft.sectors))} gap; a calibration needs "
                        "both (allowed: raft.gap both)")
    return SceneSectors(scene.name, scene.seed, dict(scene.raft.sectors))


def _sector_range(sectors: Mapping[str, DemConfig]) -> tuple[float, float]:
    """The outer angles (rad) for which both sectors fit their neighbour grids and 2 pi."""
    low, high = 0.0, math.inf
    for gap in GAPS:
        c = sectors[gap]
        ratio = c.sector_angle_rad / sectors["outer"].sector_angle_rad
        smallest = min_sector_angle_rad(c.r_in_m, c.particle_diameter_m, c.size_spread,
                                        max(c.cohesion_range_frac, c.reach_frac),
                                        c.neighbour_skin_frac,
                                        c.wall_rows)
        low, high = max(low, smallest / ratio), min(high, 2 * math.pi / ratio)
    return low, high


def make_plan(scene: SceneSectors, outer_angle_rad: float, strain: float,
              settle_strain: float, blocks: int) -> Plan:
    """The plan of ``scene``; PlanError naming the option that cannot work."""
    sectors = scene.sectors
    if not (strain > 0 and math.isfinite(strain)):
        raise PlanError("--strain", f"{strain!r}: allowed a positive finite strain")
    if not (settle_strain >= 0 and math.isfinite(settle_strain)):
        raise PlanError("--settle-strain", f"{settle_strain!r}: allowed >= 0 and finite")
    factor = outer_angle_rad / sectors["outer"].sector_angle_rad
    key = physics_key(sectors)
    cfgs, specs = {}, {}
    for gap in GAPS:
        angle = sectors[gap].sector_angle_rad * factor
        try:
            cfgs[gap] = S.sector_config(sectors[gap], angle)
        except ValueError as err:
            low, high = _sector_range(sectors)
            raise PlanError("--sector", f"{outer_angle_rad:g} rad gives the {gap} sector "
                            f"{angle:.4g} rad: {err}; allowed: --sector {low:.4g} to "
                            f"{high:.4g} rad") from None
        specs[gap] = S.FlowCurveSpec(
            scene=f"calibration-{key}", gap=gap, sector_angle_rad=cfgs[gap].sector_angle_rad,
            strain=float(strain), settle_strain=float(settle_strain),
            samples_per_strain=SAMPLES_PER_STRAIN, bins=BINS, surface_flow=SURFACE_FLOW)
    samples = S.measured_samples(specs["outer"])
    if samples < S.MIN_BLOCKS:
        raise PlanError("--strain", f"{strain:g} gives {samples} samples at "
                        f"{SAMPLES_PER_STRAIN} per strain; allowed: at least "
                        f"{S.MIN_BLOCKS / SAMPLES_PER_STRAIN:g} ({S.MIN_BLOCKS} samples)")
    if blocks > samples:
        raise PlanError("--blocks", f"{blocks} blocks of {samples} samples (--strain "
                        f"{strain:g} at {SAMPLES_PER_STRAIN} per strain); allowed: "
                        f"{S.MIN_BLOCKS} to {samples}, or a longer --strain")
    seeds = {g: sector_seed(scene.seed, g) for g in GAPS}
    return Plan(key, scene.name, cfgs, specs, seeds, blocks)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return set(a) == set(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    return a == b


def other_settings(table: CalibrationTable, plan: Plan) -> str | None:
    """Which setting of ``table`` differs from ``plan``'s (None: its points are the plan's
    measurements, at whatever rates and seeds it holds)."""
    for name, wanted in plan.settings().items():
        if not _same(table.run.get(name), wanted):
            return f"its {name} is {table.run.get(name)!r}, asked {wanted!r}"
    if not _same(table.run.get("first_seed"), dict(plan.base_seeds)):
        return f"its first_seed is {table.run.get('first_seed')!r}, asked {dict(plan.base_seeds)!r}"
    return None


def _point_at(points: Sequence[CalibrationPoint], rate: float) -> CalibrationPoint | None:
    found = [p for p in points if math.isclose(p.rate_gamma_m_t_c, rate, rel_tol=1e-9)]
    return found[0] if found else None


def covers(table: CalibrationTable, gap: str, rate: float, seeds: int) -> bool:
    """Whether ``table`` has ``gap``'s point at ``rate`` from at least ``seeds`` seeds."""
    point = _point_at(table.gaps[gap].points, rate)
    return point is not None and point.n_seeds >= seeds


def shortfall(table: CalibrationTable, plan: Plan, rates: Sequence[float],
              seeds: int) -> str | None:
    """Why ``table`` does not hold what ``plan`` asks (None when it does)."""
    other = other_settings(table, plan)
    if other is not None:
        return other
    for gap in GAPS:
        for rate in rates:
            point = _point_at(table.gaps[gap].points, rate)
            if point is None:
                return f"it has no {gap}-gap point at gamma_m t_c = {rate:g}"
            if point.n_seeds < seeds:
                return (f"its {gap}-gap point at {rate:g} has {point.n_seeds} seed(s), "
                        f"asked {seeds}")
    return None


def _seconds(entry: Mapping[str, str]) -> float:
    return float(calendar.timegm(time.strptime(entry["utc"], "%Y-%m-%dT%H:%M:%SZ")))


def _merge_two(a: Sequence[Mapping[str, str]], b: Sequence[Mapping[str, str]]) -> list[dict]:
    """Merge two time-ordered lists; an entry of each with the same command within
    COMMAND_MERGE_S is one invocation (it opened both files)."""
    out: list[dict] = []
    i = j = 0
    while i < len(a) or j < len(b):
        if i < len(a) and j < len(b) and a[i]["command"] == b[j]["command"] \
                and abs(_seconds(a[i]) - _seconds(b[j])) <= COMMAND_MERGE_S:
            out.append(dict(a[i]))
            i, j = i + 1, j + 1
        elif j >= len(b) or (i < len(a) and _seconds(a[i]) <= _seconds(b[j])):
            out.append(dict(a[i]))
            i += 1
        else:
            out.append(dict(b[j]))
            j += 1
    return out


def merge_commands(lists: Sequence[Sequence[Mapping[str, str]]]) -> tuple[dict, ...]:
    """The commands recorded by the working files, in time order, each invocation once."""
    merged: list[dict] = []
    for entries in lists:
        merged = _merge_two(merged, sorted(entries, key=_seconds))
    return tuple({"utc": e["utc"], "command": e["command"]} for e in merged)


def gap_curve(summary: Mapping[str, np.ndarray], cfg: DemConfig) -> GapCurve:
    """One gap's points from ``combine.summarise``'s arrays."""
    points = tuple(CalibrationPoint(
        rate_gamma_m_t_c=float(summary["rate_gamma_m_t_c"][i]),
        wall_speed_rad_s=float(summary["wall_speed_rad_s"][i]),
        tau_n_m=float(summary["tau_n_m"][i]), tau_n_m_se=float(summary["tau_n_m_se"][i]),
        slip=float(summary["slip"][i]), slip_se=float(summary["slip_se"][i]),
        n_seeds=int(summary["n_seeds"][i]), n_blocks=int(summary["n_blocks"][i]),
        cpu_s=float(summary["cpu_s"][i])) for i in range(len(summary["rate_gamma_m_t_c"])))
    return GapCurve(S.moving_wall_radius_m(cfg), S.fixed_wall_radius_m(cfg), points)


def _with_kept(curve: GapCurve | None, kept: GapCurve | None) -> GapCurve:
    """``curve``'s points and those of ``kept`` at rates ``curve`` lacks, by rate."""
    if kept is None:
        assert curve is not None
        return curve
    if curve is None:
        return kept
    extra = [p for p in kept.points if _point_at(curve.points, p.rate_gamma_m_t_c) is None]
    points = sorted((*curve.points, *extra), key=lambda p: p.rate_gamma_m_t_c)
    return GapCurve(curve.moving_wall_radius_m, curve.fixed_wall_radius_m, tuple(points))


def build_table(plan: Plan, summaries: Mapping[str, Mapping[str, np.ndarray] | None],
                n_disks: Mapping[str, int], commands: Sequence[Mapping[str, str]],
                kept: CalibrationTable | None = None) -> CalibrationTable:
    """The table of every task the working files hold (all their rates and seeds), with the
    points of ``kept`` (an earlier table of the same settings, ``other_settings``) at the
    rates the working files do not hold: a table grows by the rates measured since. A gap
    whose working file holds nothing (summary None) keeps ``kept``'s points."""
    gaps = {g: _with_kept(None if summaries.get(g) is None else
                          gap_curve(summaries[g], plan.cfgs[g]),
                          None if kept is None else kept.gaps[g]) for g in GAPS}
    if kept is not None:
        commands = merge_commands([kept.commands, commands])
    run = plan.settings()
    run["seeds"] = min(p.n_seeds for c in gaps.values() for p in c.points)
    run["first_seed"] = dict(plan.base_seeds)
    run["n_disks"] = {g: int(n_disks[g]) for g in GAPS}
    cfg = plan.cfgs["outer"]
    return CalibrationTable(key=plan.key, scene=plan.scene, sigma_n_m=cfg.sigma_n_m,
                            capillary_time_s=S.capillary_time_s(cfg), run=run, gaps=gaps,
                            commands=tuple(commands))
