"""The DEM-calibrated raft: a yield-stress raft whose law comes from the DEM's own sectors.

Scene section ``raft: {model: dem-calibrated, ...}``: every key of a DEM raft
(:data:`~..dem.config.DEM_RAFT_FIELDS`), so that a calibrated scene states exactly the
physics of its face-value DEM scene and shares its calibration key
(:func:`~.table.physics_key`), plus its own keys (:data:`OWN_FIELDS`: the law's form, one law
or one per gap, the Karnopp band). At load the key's table is looked up
(:func:`~.table.find_table`), the law is fitted to the gaps' flow curves (:mod:`.fit`) and
the raft on the rheometer is the Bingham raft's march with that law, on its compiled fast path
(:mod:`..bingham.model`). Its torque carries no particles; a camera films grains: the outer
gap's DEM sector, built and run only while the camera acquires (:mod:`.filming`). Physics and
assumptions: docs/calibrated-raft.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from granular_raft.instrument.flowcurve.spec import (
    capillary_time_s,
    fixed_wall_radius_m,
    moving_wall_radius_m,
)
from granular_raft.instrument.rafts.base import CompiledRaft, RaftCell, RaftSnapshot
from granular_raft.instrument.rafts.bingham.config import BinghamRaftConfig, YieldLaw
from granular_raft.instrument.rafts.bingham.kernel import advance_bingham, start_bingham
from granular_raft.instrument.rafts.bingham.model import BinghamRaft
from granular_raft.instrument.rafts.calibrated.filming import FilmedSector
from granular_raft.instrument.rafts.calibrated.fit import (
    LAWS,
    FitError,
    FitResult,
    drag_conductance_n_m_s,
    fit_law,
)
from granular_raft.instrument.rafts.calibrated.table import (
    GAPS,
    CalibrationTable,
    TableError,
    find_table,
    physics_key,
    table_locations,
)
from granular_raft.instrument.rafts.dem.config import DemConfig, dem_sector_configs
from granular_raft.instrument.validation import ConfigError, Field, validate_section

KEY = "dem-calibrated"
DRAGS = ("liquid", "dem")
OWN_FIELDS = (
    Field("stick_speed_rad_s", "float", 1e-6, minimum=1e-12, maximum=1e-2,
          note="rad/s; Karnopp stick band of the Bingham raft (as raft model bingham)"),
    Field("law", "str", "bingham", choices=LAWS,
          note="form of the fitted law: tau_0 + eta_s gamma_dot, tau_0 + K gamma_dot^n, or "
               "piecewise-linear through one knot per table rate (rigid below the first)"),
    Field("drag", "str", "liquid", choices=DRAGS,
          note="the raft's exchange with the liquid: 'liquid', the liquid's own surface "
               "traction G_j (the fit's march without liquid, the drag's share of the "
               "tables' stress carried by the law); 'dem', the disks' Stokes drag per area "
               "(the fit marches it towards the tables' Couette surface flow, the raft "
               "towards the liquid's top cell, as the face-value DEM's disks)"),
    Field("law_per_gap", "bool", True,
          note="fit each gap's flow curve with its own law (the DEM's two gaps are not one "
               "local law: docs/calibrated-raft.md), or one law to both"),
    Field("film_grains", "bool", True,
          note="the camera films the outer gap's DEM sector, run only while it acquires "
               "(filming.py); false: the synthetic raft of a constitutive model"),
    Field("film_lead_in_strain", "float", 1.0, minimum=0.0, maximum=100.0,
          note="strain units the filmed sector is sheared at the rotor's speed before its "
               "first frame"),
    Field("film_max_gap_s", "float", 0.05, minimum=0.0, maximum=10.0,
          note="s; instants closer than this are filmed continuously, longer gaps are not "
               "run through"),
)
"""Keys of the section beyond the DEM raft's (they do not enter the calibration key)."""
RADIUS_REL_TOL = 1e-9


class CalibrationTableProblem(ConfigError, TableError):
    """A scene whose calibration table exists but cannot be used (names the file and field).

    A ConfigError, so that every scene loader reports it as a scene problem, and a TableError.
    """


@dataclass(frozen=True)
class CalibratedRaftConfig:
    """A validated calibrated raft: its DEM sectors, table, fits and the laws it runs.

    ``fits`` maps each gap to the fit its law comes from (the same object for both gaps when
    one law is fitted to both). The Bingham raft's fields are repeated as properties (phi,
    tau_0, ...; tau_0 and the consistency of the outer gap's law, the gap the camera films), so
    that code reading a constitutive raft's config (the camera, steady solvers) reads this one.
    """

    sectors: Mapping[str, DemConfig]
    key: str
    table: CalibrationTable
    table_path: str
    fits: Mapping[str, FitResult]
    bingham: BinghamRaftConfig
    source: str
    film: Mapping[str, Any]
    """The camera's keys: film_grains, film_lead_in_strain, film_max_gap_s."""
    drag_n_s_m3: float = 0.0
    """With drag: dem, the disks' drag per area (N s/m^3) the raft feels towards the
    liquid's top cell instead of the liquid's surface traction; 0 with drag: liquid."""

    @property
    def fit(self) -> FitResult:
        """The outer gap's fit (the only one when one law is fitted to both gaps)."""
        return self.fits["outer"]

    @property
    def per_gap(self) -> bool:
        """True when each gap has its own fitted law."""
        return self.fits["inner"] is not self.fits["outer"]

    def law(self, gap: str) -> YieldLaw:
        """The law of ``gap`` ("inner" or "outer") on the rheometer."""
        return self.bingham.law(gap)

    @property
    def phi(self) -> float:
        return self.bingham.phi

    @property
    def particle_diameter_m(self) -> float:
        return self.sectors["outer"].particle_diameter_m

    @property
    def sigma_n_m(self) -> float:
        return self.bingham.sigma_n_m

    @property
    def capillary_time_s(self) -> float:
        return self.bingham.capillary_time_s

    @property
    def yield_stress_n_m(self) -> float:
        return self.bingham.yield_stress_n_m

    @property
    def surface_viscosity_n_s_m(self) -> float:
        return self.bingham.surface_viscosity_n_s_m

    @property
    def stick_speed_rad_s(self) -> float:
        return self.bingham.stick_speed_rad_s

    @property
    def viscosity_from_law(self) -> bool:
        return False

    def sector(self, gap: str | None = None) -> DemConfig:
        """The DEM sector of ``gap`` (default: the outer one) the law was calibrated on."""
        return self.sectors["outer" if gap is None else gap]

    def describe(self) -> str:
        """The fitted law and where it comes from, for people."""
        if self.per_gap:
            laws = "; ".join(f"{gap} gap: {self.fits[gap].describe()}" for gap in GAPS)
        else:
            laws = f"both gaps: {self.fit.describe()}"
        return (f"dem-calibrated raft (phi = {self.phi:g}), {laws}; table {self.table_path} "
                f"(key {self.key})")


def _command_scene(scene: Mapping[str, Any], source: str) -> str:
    """How the user names this scene on the command line."""
    if source.startswith("<built-in scene"):
        return str(scene.get("name", source))
    return source


def calibrated_sectors(section: Mapping[str, Any], scene: Mapping[str, Any],
                       source: str) -> tuple[dict[str, DemConfig], dict[str, Any]]:
    """The two DEM sectors a calibrated ``raft:`` section states, and its own keys.

    ``scene`` needs the validated ``geometry`` and ``liquid`` sections. ``gap`` may be
    omitted (it is "both"); any other value is refused. Needs no table (``rheo calibrate``
    uses it to find what to measure).
    """
    if not isinstance(section, Mapping):
        raise ConfigError(source, "raft", section, "allowed: a mapping with a key 'model'")
    names = {f.name for f in OWN_FIELDS}
    own = validate_section({k: v for k, v in section.items() if k in names}, OWN_FIELDS,
                           source, "raft")
    dem = {k: v for k, v in section.items() if k not in names}
    dem["model"] = "dem"
    dem.setdefault("gap", "both")
    if dem["gap"] != "both":
        raise ConfigError(source, "raft.gap", dem["gap"],
                          "allowed: 'both' (the calibrated raft fills both gaps, its table "
                          "holds a flow curve of each gap's sector)")
    return dem_sector_configs(dem, scene["geometry"], scene["liquid"], source), own


def _problem(source: str, path: str, message: str, scene_name: str) -> CalibrationTableProblem:
    """The scene error of an unusable table; ``message`` is prefixed with the file unless it
    names it already."""
    where = message if message.startswith(path) else f"{path}: {message}"
    return CalibrationTableProblem(
        source, "raft.model", KEY, f"its calibration table cannot be used: {where}; remake it "
        f"with `rheo calibrate {scene_name}`")


def _check_matches(table: CalibrationTable, sectors: Mapping[str, DemConfig], path: str) -> None:
    """The table's radii and scales are the scene's (they are in the key: a hand-edited or
    foreign file fails here)."""
    for gap in GAPS:
        cfg, curve = sectors[gap], table.gaps[gap]
        for name, ours in (("moving_wall_radius_m", moving_wall_radius_m(cfg)),
                           ("fixed_wall_radius_m", fixed_wall_radius_m(cfg))):
            theirs = getattr(curve, name)
            if not math.isclose(theirs, ours, rel_tol=RADIUS_REL_TOL):
                raise TableError(f"{path}: gaps.{gap}.{name} = {theirs!r}, but the scene's "
                                 f"{gap} sector has {ours!r}")
    cfg = sectors["outer"]
    for name, ours in (("sigma_n_m", cfg.sigma_n_m), ("capillary_time_s", capillary_time_s(cfg))):
        theirs = getattr(table, name)
        if not math.isclose(theirs, ours, rel_tol=RADIUS_REL_TOL):
            raise TableError(f"{path}: {name} = {theirs!r}, but the scene has {ours!r}")


def disk_drag_per_area_n_s_m3(cfg: DemConfig) -> float:
    """The DEM's translational drag per raft area and per m/s (N s/m^3): drag_factor 3 pi eta
    d per disk (its mean diameter), times the disks per area phi / a_mean, a_mean =
    (pi d^2 / 4)(1 + spread^2) as the packing draws them."""
    mean_area = 0.25 * math.pi * cfg.particle_diameter_m**2 * (1.0 + cfg.size_spread**2)
    per_disk = cfg.drag_factor * 3.0 * math.pi * cfg.viscosity_pa_s * cfg.particle_diameter_m
    return per_disk * cfg.surface_fraction / mean_area


def calibrated_config(section: Mapping[str, Any], scene: Mapping[str, Any],
                      source: str) -> CalibratedRaftConfig:
    """Validate the section, find its table, fit the law (errors: see the module doc)."""
    sectors, own = calibrated_sectors(section, scene, source)
    key = physics_key(sectors)
    scene_name = _command_scene(scene, source)
    places = table_locations(key)
    try:
        table = find_table(key)
    except TableError as err:
        path = next((str(p) for p in places if p.exists()), str(places[0]))
        raise _problem(source, path, str(err), scene_name) from None
    if table is None:
        raise ConfigError(
            source, "raft.model", KEY,
            f"no calibration table for this scene's DEM physics (key {key}) in "
            f"{places[0].parent} or {places[1].parent}; make one with "
            f"`rheo calibrate {scene_name}`")
    path = str(next(p for p in places if p.exists()))
    try:
        _check_matches(table, sectors, path)
        drag = disk_drag_per_area_n_s_m3(sectors["outer"]) if own["drag"] == "dem" else 0.0
        if own["law_per_gap"]:
            fits = {gap: fit_law(table, own["law"], gaps=(gap,), drag_n_s_m3=drag)
                    for gap in GAPS}
        else:
            joint = fit_law(table, own["law"], drag_n_s_m3=drag)
            fits = {gap: joint for gap in GAPS}
    except (TableError, FitError) as err:
        raise _problem(source, path, str(err), scene_name) from None
    outer = sectors["outer"]
    laws = {gap: YieldLaw(f.tau_0_n_m, f.consistency_n_sn_m, f.flow_index, f.knot_stress_n_m,
                          f.knot_rate_1_s) for gap, f in fits.items()}
    bingham = BinghamRaftConfig(
        phi=outer.surface_fraction, sigma_n_m=outer.sigma_n_m,
        capillary_time_s=capillary_time_s(outer), yield_stress_n_m=laws["outer"].yield_stress_n_m,
        surface_viscosity_n_s_m=laws["outer"].consistency,
        stick_speed_rad_s=own["stick_speed_rad_s"], viscosity_from_law=False, gap_laws=laws)
    film = {k: own[k] for k in ("film_grains", "film_lead_in_strain", "film_max_gap_s")}
    return CalibratedRaftConfig(sectors=sectors, key=key, table=table, table_path=path,
                                fits=fits, bingham=bingham, source=source, film=film,
                                drag_n_s_m3=drag)


def disk_drag_conductance_n_m_s(cell: RaftCell, drag_n_s_m3: float) -> np.ndarray:
    """Per liquid bin, c 2 pi r^3 dr (N m s) of a drag c per area: each bin's radius and the
    width it has in its gap's march."""
    out = np.zeros(cell.n_bins)
    for faces, index in cell.gaps.values():
        widths = np.abs(np.diff(np.asarray(faces, dtype=float)))
        out[np.asarray(index)] = drag_conductance_n_m_s(
            drag_n_s_m3, cell.bin_centres_m[np.asarray(index)], widths)
    return out


class DemCalibratedRaft(BinghamRaft):
    """The Bingham raft's march with the laws fitted to the scene's DEM sectors (compiled)."""

    key: ClassVar[str] = KEY
    surface: ClassVar[str] = "raft"

    @staticmethod
    def parse(section: Mapping[str, Any], scene: Mapping[str, Any],
              source: str) -> CalibratedRaftConfig:
        return calibrated_config(section, scene, source)

    @classmethod
    def build(cls, config: CalibratedRaftConfig, cell: RaftCell, liquid_period_s: float,
              seed: int) -> DemCalibratedRaft:
        return cls(config, cell, liquid_period_s, seed)

    def __init__(self, config: CalibratedRaftConfig, cell: RaftCell,
                 liquid_period_s: float, seed: int = 0) -> None:
        super().__init__(config.bingham, cell, liquid_period_s)
        self.config = config  # duck-types BinghamRaftConfig (stick band, phi, diameter)
        if config.drag_n_s_m3 > 0:  # the disks' drag replaces the liquid's traction G_j
            # a new array: the cell's own G_j is the liquid's and stays as it is
            self.tables = self.tables._replace(
                conductance=disk_drag_conductance_n_m_s(cell, config.drag_n_s_m3))
            self.compiled = CompiledRaft(advance_bingham, start_bingham, self.tables)
        outer = config.sectors["outer"]
        angles = config.table.run.get("sector_angle_rad", {})
        filmed_cfg = dataclasses.replace(  # the table's sector (its physics, fewer disks)
            outer, sector_angle_rad=float(angles.get("outer", outer.sector_angle_rad))
            if isinstance(angles, dict) else outer.sector_angle_rad)
        self.filmed = FilmedSector(filmed_cfg, seed,
                                   config.film["film_lead_in_strain"],
                                   config.film["film_max_gap_s"])
        """The grains the camera films (built on its first acquisition)."""

    @property
    def films_particles(self) -> bool:
        """Whether a camera films grains (the filmed sector) or a synthetic raft."""
        return bool(self.config.film["film_grains"])

    def schedule_snapshots(self, times_s: Any) -> None:
        """The camera's exposure instants: the filmed sector records itself there."""
        self.filmed.schedule(times_s)

    def film(self, now_s: float, wall_speed_rad_s: float,
             stop_requested: Callable[[], bool] | None = None) -> None:
        """Run the filmed sector through the instants up to now at the rotor's speed
        (``stop_requested``: an ABOR cuts its lead-in short; filming.FilmedSector.film)."""
        self.filmed.film(now_s, wall_speed_rad_s, stop_requested)

    def take_snapshots(self) -> list[tuple[float, RaftSnapshot]]:
        return self.filmed.take()

    @property
    def fit(self) -> FitResult:
        """The outer gap's fitted law (both gaps' with law_per_gap false): its parameters,
        SEs, rate range and residuals."""
        return self.config.fit

    @property
    def fits(self) -> Mapping[str, FitResult]:
        """Each gap's fitted law."""
        return self.config.fits

    def describe(self) -> str:
        return f"{self.config.describe()}; {self.filmed.describe()}"

    def sample(self) -> dict[str, Any]:
        """The Bingham raft's sample, plus the table it was fitted to and each gap's fit."""
        info = super().sample()
        info.update(table_key=self.config.key, table_path=self.config.table_path,
                    filmed_disks=self.filmed.disks,
                    fits={gap: {"law": f.law, "chi2": f.chi2, "dof": f.dof,
                                "tau_0_se_n_m": f.tau_0_se_n_m,
                                "consistency_se": f.consistency_se_n_sn_m,
                                "flow_index_se": f.flow_index_se,
                                "rate_range_gamma_m_t_c": list(f.rate_range_gamma_m_t_c)}
                          for gap, f in self.config.fits.items()})
        return info

