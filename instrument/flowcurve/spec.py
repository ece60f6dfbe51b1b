"""What a flow-curve measurement is: its settings, its tasks and the scales of its rates.

Rates are given as gamma_m t_c (dimensionless): gamma_m = R Omega / e is the mean shear rate
of the gap (R the radius of the moving wall's surface, Omega its angular velocity, e the gap
width; the paper's definition, docs/reference.md), and t_c = d sqrt(rho d / sigma) is the
scene's capillary time (d the mean diameter, rho the particles' density, sigma = chi cos(zeta)
the raft's 2D pressure scale: 0.699 ms for the paper's raft). t_c is not the DEM's collision
time (6.7 us), which only sets the time step.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.geometry import min_sector_angle_rad

DEFAULT_RATES = (2e-4, 5e-4, 1e-3, 3e-3)
"""gamma_m t_c of the paper's rheometry (docs/reference.md: about 2e-4 to 3e-3)."""
MIN_BLOCKS = 3
SURFACE_FLOWS = ("couette", "rest")


@dataclass(frozen=True)
class FlowCurveSpec:
    """Settings that decide the numbers of every task (a file holds one spec).

    strain: measured strain per task after the settle strain (gamma_m t); settle_strain:
    strain run first and discarded; samples_per_strain: measurement chunks per strain unit
    (each chunk gives one torque mean, one displacement-based velocity of every disk);
    bins: bins of s across the gap for the profile; surface_flow: the liquid's surface
    velocity the drag acts towards ("couette": linear from R Omega at the moving wall to 0 at
    the fixed one, as ``rheo sim dem``; "rest").
    """

    scene: str
    gap: str
    sector_angle_rad: float
    strain: float
    settle_strain: float
    samples_per_strain: int
    bins: int
    surface_flow: str

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Task:
    """One steady shear run: rate gamma_m t_c and the seed of walls and packing."""

    rate: float
    seed: int

    @property
    def name(self) -> str:
        """Group name in the HDF5 file, unique per (rate, seed)."""
        return f"rate_{self.rate:.6g}_seed_{self.seed}"


def capillary_time_s(cfg: DemConfig) -> float:
    """t_c = d sqrt(rho d / sigma) (s), the paper's time scale of gamma_m t_c."""
    d = cfg.particle_diameter_m
    return d * math.sqrt(cfg.particle_density_kg_m3 * d / cfg.sigma_n_m)


def moving_wall_radius_m(cfg: DemConfig) -> float:
    """Radius R of the moving wall's surface (the measuring cylinder's side of the gap)."""
    return cfg.r_in_m if cfg.moving_wall == "inner" else cfg.r_out_m


def fixed_wall_radius_m(cfg: DemConfig) -> float:
    return cfg.r_out_m if cfg.moving_wall == "inner" else cfg.r_in_m


def wall_speed_rad_s(cfg: DemConfig, rate: float) -> float:
    """Omega giving gamma_m t_c = rate: Omega = rate e / (t_c R)."""
    return rate * cfg.gap_width_m / (capillary_time_s(cfg) * moving_wall_radius_m(cfg))


def parse_rates(text: str) -> tuple[float, ...]:
    """Comma-separated positive numbers, sorted and unique; ValueError naming the bad one."""
    rates = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        try:
            value = float(item)
        except ValueError:
            raise ValueError(f"{item!r} is not a number (rates are gamma_m t_c, e.g. "
                             "2e-4,1e-3)") from None
        if not (value > 0 and math.isfinite(value)):
            raise ValueError(f"{item!r}: a rate gamma_m t_c must be positive and finite")
        rates.append(value)
    if not rates:
        raise ValueError("no rate given (comma-separated gamma_m t_c, e.g. 2e-4,1e-3)")
    return tuple(sorted(set(rates)))


def sector_config(cfg: DemConfig, angle_rad: float | None) -> DemConfig:
    """``cfg`` with the sector angle replaced (None: kept); ValueError below the smallest."""
    if angle_rad is None:
        return cfg
    smallest = min_sector_angle_rad(cfg.r_in_m, cfg.particle_diameter_m, cfg.size_spread,
                                    max(cfg.cohesion_range_frac, cfg.reach_frac),
                                    cfg.neighbour_skin_frac,
                                    cfg.wall_rows)
    if not (smallest <= angle_rad <= 2 * math.pi):
        raise ValueError(f"sector angle {angle_rad:g} rad is outside {smallest:.4g} to 2 pi "
                         "(three neighbour cells along the innermost radius)")
    return replace(cfg, sector_angle_rad=float(angle_rad))


def check_spec(spec: FlowCurveSpec) -> None:
    """ValueError naming the setting that cannot work."""
    if not (spec.strain > 0 and math.isfinite(spec.strain)):
        raise ValueError(f"strain {spec.strain!r} must be positive and finite")
    if not (spec.settle_strain >= 0 and math.isfinite(spec.settle_strain)):
        raise ValueError(f"settle strain {spec.settle_strain!r} must be >= 0 and finite")
    if spec.samples_per_strain < 1:
        raise ValueError(f"samples per strain {spec.samples_per_strain} must be at least 1")
    if spec.bins < 1:
        raise ValueError(f"bins {spec.bins} must be at least 1")
    if spec.surface_flow not in SURFACE_FLOWS:
        raise ValueError(f"surface flow {spec.surface_flow!r}: allowed "
                         + ", ".join(SURFACE_FLOWS))
    if measured_samples(spec) < MIN_BLOCKS:
        raise ValueError(f"strain {spec.strain:g} at {spec.samples_per_strain} samples per "
                         f"strain gives fewer than {MIN_BLOCKS} samples: no {MIN_BLOCKS} blocks")


def settle_samples(spec: FlowCurveSpec) -> int:
    return math.ceil(spec.settle_strain * spec.samples_per_strain - 1e-9)


def measured_samples(spec: FlowCurveSpec) -> int:
    return math.ceil(spec.strain * spec.samples_per_strain - 1e-9)
