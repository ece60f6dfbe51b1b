"""Configuration of the discrete-element raft: the scene's ``raft`` section when model is "dem".

``DEM_RAFT_FIELDS`` declares every key with its unit and the origin of its default (paper,
docs/reference.md, literature, or "assumption"). ``dem_config_from_section`` validates the
section, reads what it needs from ``geometry`` and ``liquid`` and returns a frozen
:class:`DemConfig` in SI units, so that the engine never sees a raw mapping.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from granular_raft.instrument.validation import ConfigError, Field, check_relation, validate_section

PHI_MIN = 0.50
PHI_MAX = 0.84  # random close packing of polydisperse disks (2D), beyond which overlaps grow

DEM_RAFT_FIELDS: tuple[Field, ...] = (
    Field("model", "str", default="dem", choices=("dem",),
          note="selects this discrete-element engine"),
    Field("gap", "str", default="outer", choices=("outer", "inner", "both"),
          note="which gap carries a sector: both on the rheometer (one sector per gap), one "
               "for `rheo sim dem` (both: the outer); paper: the camera films the outer gap"),
    Field("sector_angle_rad", "float", default=0.30, minimum=0.0, maximum=2 * math.pi,
          exclusive_minimum=True,
          note="rad, periodic sector simulated; assumption: 0.30 holds ~2,000 disks at "
               "phi 0.75 in the outer gap; torque is scaled by 2 pi / angle"),
    Field("inner_sector_angle_rad", "float", optional=True, minimum=0.0,
          maximum=2 * math.pi, exclusive_minimum=True,
          note="rad, sector of the inner gap; omitted: as many disks as the outer sector "
               "(the angle scaled by the ratio of the gaps' areas)"),
    Field("coupling_period_s", "float", default=2e-3, minimum=1e-5, maximum=1.0,
          note="s, sim time between exchanges with rotor and liquid (a whole number of the "
               "rheometer's control periods); assumption, its splitting error in docs/dem.md"),
    Field("surface_fraction", "float", default=0.75, minimum=PHI_MIN, maximum=PHI_MAX,
          note="target surface fraction of the free area of the gap; paper: 0.71 to 0.79; "
               "above 0.84 (2D random close packing) disks cannot be placed without overlap"),
    Field("particle_diameter_m", "float", default=140e-6, minimum=0.0,
          exclusive_minimum=True, note="m, mean diameter; paper: d = 140 um"),
    Field("size_distribution", "str", default="normal", choices=("normal", "uniform"),
          note="shape of the diameter distribution; assumption (paper silent)"),
    Field("size_spread", "float", default=0.15, minimum=0.0, maximum=0.25,
          note="relative standard deviation of d; assumption: REFERENCE.md suggests 10 to "
               "20 % so that the 2D packing does not crystallise; normal is cut at 2 sigma"),
    Field("particle_density_kg_m3", "float", default=1050.0, minimum=0.0,
          exclusive_minimum=True,
          note="kg/m^3; paper: polystyrene, density-matched liquid (REFERENCE.md 1050)"),
    Field("sigma_n_m", "float", default=5.9e-3, minimum=0.0, exclusive_minimum=True,
          note="N/m, sigma = chi cos(zeta), the raft's 2D pressure scale; paper: 5.9 mN/m"),
    Field("contact_model", "str", default="linear", choices=("linear", "hertz"),
          note="normal contact law; linear spring-dashpot (REFERENCE.md practice) or Hertz"),
    Field("stiffness_number", "float", default=1.0e4, minimum=10.0,
          note="k_n / sigma (2D pressure in N/m); REFERENCE.md: >= 1e3 to 1e4 for the "
               "rigid-grain limit"),
    Field("stiffness_n_m", "float", optional=True, minimum=0.0, exclusive_minimum=True,
          note="N/m, normal stiffness; overrides stiffness_number when given"),
    Field("hertz_reference_overlap_frac", "float", default=0.01, minimum=1e-5, maximum=0.1,
          note="Hertz only: overlap (fraction of the pair diameter) at which the Hertz "
               "secant stiffness equals k_n; assumption"),
    Field("restitution", "float", default=0.6, minimum=0.01, maximum=1.0,
          note="normal restitution coefficient; assumption: as the LAMMPS peer scene "
               "(REFERENCE.md ~0.6)"),
    Field("tangential_stiffness_ratio", "float", default=2.0 / 7.0, minimum=0.0,
          maximum=1.0, exclusive_minimum=True,
          note="k_t / k_n; 2/7 matches normal and tangential frequencies of spheres "
               "(LAMMPS granular default)"),
    Field("tangential_damping_ratio", "float", default=0.5, minimum=0.0, maximum=1.0,
          note="gamma_t / gamma_n; LAMMPS gran/hooke/history default 1/2"),
    Field("friction", "float", default=0.5, minimum=0.0, maximum=2.0,
          note="Coulomb coefficient mu; REFERENCE.md peer scene 0.5 (polystyrene ~0.3-0.5)"),
    Field("rolling_friction", "float", default=0.0, minimum=0.0, maximum=1.0,
          note="rolling resistance coefficient mu_r (elastic-plastic spring, Ai et al. "
               "2011); 0 switches it off; assumption"),
    Field("cohesion_force_factor", "float", default=0.05, minimum=0.0, maximum=100.0,
          note="capillary attraction at contact F_c = factor * sigma * d_ij; assumption: "
               "sets a Coulomb yield estimate mu F_c / d of order 1e-2 sigma; 0 = off"),
    Field("cohesion_range_frac", "float", default=0.05, minimum=0.0, maximum=0.5,
          note="distance (fraction of d_ij) over which the attraction falls linearly to 0; "
               "assumption: short range, meniscus overlap at near contact"),
    Field("drag_factor", "float", default=0.5, minimum=0.0, maximum=2.0,
          note="translational drag = factor * 3 pi eta d; 0.5 is exact for a half-immersed "
               "sphere at a clean flat interface (mirror symmetry); contact angle and "
               "surfactant corrections not applied"),
    Field("rotational_drag_factor", "float", default=0.5, minimum=0.0, maximum=2.0,
          note="rotational drag about the vertical = factor * pi eta d^3 (full sphere "
               "8 pi eta a^3); 0.5 by the same symmetry"),
    Field("lubrication_factor", "float", default=0.0, minimum=0.0, maximum=2.0,
          note="normal squeeze lubrication between neighbours = factor * 6 pi eta a_r^2 / h "
               "(Kim & Karrila 1991, two spheres; a_r = a_i a_j / (a_i + a_j)); 0 = off; "
               "1 = fully immersed spheres; 0.5 for spheres half immersed at a clean flat "
               "interface is an assumption (mirror symmetry, as drag_factor)"),
    Field("lubrication_range_frac", "float", default=0.05, minimum=0.0, maximum=0.5,
          exclusive_minimum=True,
          note="surface gap (fraction of a_i + a_j) below which lubrication acts; "
               "assumption: as cohesion_range_frac, where the 1/h term dominates"),
    Field("lubrication_min_gap_frac", "float", default=1e-3, minimum=1e-5, maximum=0.1,
          note="smallest gap (fraction of a_i + a_j) in the lubrication force, also used in "
               "overlap; assumption: 0.14 um at d = 140 um, the low end of the 0.1-1 um "
               "roughness of polystyrene beads"),
    Field("lubrication_tangential", "bool", default=False,
          note="with lubrication on, add the shearing film's resistance to sliding = factor * "
               "6 pi eta g ln((a_i + a_j) / 2h), g = a / 6 for equal spheres (Jeffrey & "
               "Onishi 1984, leading term of Y^A_11; rotation couplings folded into the "
               "sliding velocity at the gap's mid-point: an assumption)"),
    Field("dt_safety_factor", "float", default=50.0, minimum=1.0,
          note="dt = shortest contact time / factor; REFERENCE.md: ~50"),
    Field("dt_s", "float", optional=True, minimum=0.0, exclusive_minimum=True,
          note="s, explicit time step; refused above the stability limit"),
    Field("wall_rows", "int", default=3, minimum=1, maximum=10,
          note="rows of glued particles per wall (1 at the surface, the rest behind it); "
               "REFERENCE.md: two rows let dilatant flow through without a backstop"),
    Field("wall_backstop", "bool", default=True,
          note="smooth repulsive wall surface behind the glued particles that no disk "
               "centre can cross (REFERENCE.md: thicker walls or a backstop)"),
    Field("neighbour_skin_frac", "float", default=0.05, minimum=0.01, maximum=1.0,
          note="Verlet skin as a fraction of d; tuned by the benchmark (rebuilds are rare at "
               "rheometer speeds, so a thin skin pays)"),
    Field("max_overlap_stop_frac", "float", default=0.2, minimum=0.05, maximum=0.5,
          note="a run whose overlap exceeds this fraction of the pair diameter is "
               "stopped as unstable"),
)


@dataclass(frozen=True)
class DemConfig:
    """Validated DEM settings in SI units (see DEM_RAFT_FIELDS for meaning and origin)."""

    gap: str
    r_in_m: float
    r_out_m: float
    sector_angle_rad: float
    surface_fraction: float
    particle_diameter_m: float
    size_distribution: str
    size_spread: float
    particle_density_kg_m3: float
    sigma_n_m: float
    contact_model: str
    stiffness_n_m: float
    hertz_reference_overlap_frac: float
    restitution: float
    tangential_stiffness_ratio: float
    tangential_damping_ratio: float
    friction: float
    rolling_friction: float
    cohesion_force_factor: float
    cohesion_range_frac: float
    viscosity_pa_s: float
    liquid_density_kg_m3: float
    drag_factor: float
    rotational_drag_factor: float
    dt_safety_factor: float
    dt_s: float | None
    wall_rows: int
    wall_backstop: bool
    neighbour_skin_frac: float
    max_overlap_stop_frac: float
    lubrication_factor: float = 0.0
    lubrication_range_frac: float = 0.05
    lubrication_min_gap_frac: float = 1e-3
    lubrication_tangential: bool = False
    source: str = "<unknown>"

    @property
    def moving_wall(self) -> str:
        """Which radial boundary is the measuring cylinder: 'inner' in the outer gap."""
        return "inner" if self.gap == "outer" else "outer"

    @property
    def gap_width_m(self) -> float:
        return self.r_out_m - self.r_in_m

    @property
    def reach_frac(self) -> float:
        """Widest surface gap (fraction of a_i + a_j) at which a pair feels a force: the
        capillary range when cohesion is on, the lubrication range when lubrication is on."""
        coh = self.cohesion_range_frac if self.cohesion_force_factor > 0 else 0.0
        return max(coh, self.lubrication_range_frac) if self.lubrication_factor > 0 else coh


def _number(section: Mapping[str, Any], key: str, source: str, path: str,
            positive: bool = True, nonneg: bool = False) -> float:
    """Read one number of a sibling section (geometry, liquid) that this engine needs."""
    key_path = f"{path}.{key}"
    if not isinstance(section, Mapping) or key not in section:
        raise ConfigError(source, key_path, None, "required by the DEM raft; a number")
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(source, key_path, value, "allowed: a finite number")
    if positive and not nonneg and value <= 0:
        raise ConfigError(source, key_path, value, "allowed: > 0")
    if nonneg and value < 0:
        raise ConfigError(source, key_path, value, "allowed: >= 0")
    return float(value)


def gap_radii(geometry: Mapping[str, Any], gap: str, source: str) -> tuple[float, float]:
    """Inner and outer radius (m) of the chosen gap from the cell geometry.

    The measuring cylinder's mid-wall radius is cylinder_radius_m; its wall of thickness t
    spans R -/+ t/2. The inner gap lies inside it, the outer gap outside it.
    """
    radius = _number(geometry, "cylinder_radius_m", source, "geometry")
    wall = _number(geometry, "cylinder_wall_thickness_m", source, "geometry", nonneg=True)
    if gap == "outer":
        width = _number(geometry, "outer_gap_m", source, "geometry")
        r_in = radius + 0.5 * wall
        return r_in, r_in + width
    width = _number(geometry, "inner_gap_m", source, "geometry")
    r_out = radius - 0.5 * wall
    check_relation(r_out - width > 0, source, "geometry.inner_gap_m", width,
                   "the inner gap must be narrower than the cylinder's inner radius")
    return r_out - width, r_out


def dem_sector_configs(
    raft: Mapping[str, Any], geometry: Mapping[str, Any], liquid: Mapping[str, Any],
    source: str,
) -> dict[str, DemConfig]:
    """The sector of each gap the section names ({"inner": ..., "outer": ...} for both)."""
    gap = validate_section(raft, DEM_RAFT_FIELDS, source, "raft")["gap"]
    gaps = ("inner", "outer") if gap == "both" else (gap,)
    return {name: dem_config_from_section(raft, geometry, liquid, source, gap=name)
            for name in gaps}


def _inner_angle(r: Mapping[str, Any], geometry: Mapping[str, Any], source: str) -> float:
    """The inner sector's angle: given, or as many disks as the outer sector holds."""
    if r["inner_sector_angle_rad"] is not None:
        return float(r["inner_sector_angle_rad"])
    (a_in, a_out), (b_in, b_out) = (gap_radii(geometry, g, source) for g in ("inner", "outer"))
    return float(r["sector_angle_rad"] * (b_out**2 - b_in**2) / (a_out**2 - a_in**2))


def dem_config_from_section(
    raft: Mapping[str, Any], geometry: Mapping[str, Any], liquid: Mapping[str, Any],
    source: str, gap: str | None = None,
) -> DemConfig:
    """Validate the raft section (model "dem") with its geometry and liquid; return DemConfig.

    ``gap`` picks the sector of a section with ``gap: both`` (default: the outer one).
    Raises ConfigError naming ``source`` and the key on any problem, including relations
    between fields (a gap too narrow for the walls and a few particles, a sector too small for
    the neighbour grid).
    """
    r = dict(validate_section(raft, DEM_RAFT_FIELDS, source, "raft"))
    if gap is None:
        gap = "outer" if r["gap"] == "both" else r["gap"]
    if gap == "inner" and r["gap"] == "both":
        r["sector_angle_rad"] = _inner_angle(r, geometry, source)
    r["gap"] = gap
    r_in, r_out = gap_radii(geometry, r["gap"], source)
    viscosity = _number(liquid, "viscosity_pa_s", source, "liquid")
    density = _number(liquid, "density_kg_m3", source, "liquid")
    d = r["particle_diameter_m"]
    check_relation((r_out - r_in) >= 6 * d, source, "raft.particle_diameter_m", d,
                   f"the gap ({r_out - r_in:g} m) must be at least 6 particle diameters")
    stiffness = r["stiffness_n_m"]
    if stiffness is None:
        stiffness = r["stiffness_number"] * r["sigma_n_m"]
    # the periodic cell grid needs >= 3 columns of width >= the interaction cutoff
    from granular_raft.instrument.rafts.dem.geometry import min_sector_angle_rad

    if r["lubrication_factor"] > 0:
        check_relation(r["lubrication_min_gap_frac"] < r["lubrication_range_frac"], source,
                       "raft.lubrication_min_gap_frac", r["lubrication_min_gap_frac"],
                       "the smallest lubrication gap must be below lubrication_range_frac "
                       f"({r['lubrication_range_frac']:g})")
    lub_range = r["lubrication_range_frac"] if r["lubrication_factor"] > 0 else 0.0
    smallest = min_sector_angle_rad(r_in, d, r["size_spread"],
                                    max(r["cohesion_range_frac"], lub_range),
                                    r["neighbour_skin_frac"], r["wall_rows"])
    angle_key = "raft.inner_sector_angle_rad" if gap == "inner" and raft.get("gap") == "both" \
        else "raft.sector_angle_rad"
    check_relation(r["sector_angle_rad"] >= smallest, source, angle_key,
                   r["sector_angle_rad"],
                   f"the sector must be at least {smallest:.4g} rad wide (three neighbour "
                   "cells along the innermost radius)")
    return DemConfig(
        gap=r["gap"], r_in_m=r_in, r_out_m=r_out,
        sector_angle_rad=r["sector_angle_rad"], surface_fraction=r["surface_fraction"],
        particle_diameter_m=d, size_distribution=r["size_distribution"],
        size_spread=r["size_spread"], particle_density_kg_m3=r["particle_density_kg_m3"],
        sigma_n_m=r["sigma_n_m"], contact_model=r["contact_model"],
        stiffness_n_m=float(stiffness),
        hertz_reference_overlap_frac=r["hertz_reference_overlap_frac"],
        restitution=r["restitution"],
        tangential_stiffness_ratio=r["tangential_stiffness_ratio"],
        tangential_damping_ratio=r["tangential_damping_ratio"], friction=r["friction"],
        rolling_friction=r["rolling_friction"],
        cohesion_force_factor=r["cohesion_force_factor"],
        cohesion_range_frac=r["cohesion_range_frac"], viscosity_pa_s=viscosity,
        liquid_density_kg_m3=density, drag_factor=r["drag_factor"],
        rotational_drag_factor=r["rotational_drag_factor"],
        dt_safety_factor=r["dt_safety_factor"], dt_s=r["dt_s"], wall_rows=r["wall_rows"],
        wall_backstop=r["wall_backstop"], neighbour_skin_frac=r["neighbour_skin_frac"],
        max_overlap_stop_frac=r["max_overlap_stop_frac"],
        lubrication_factor=r["lubrication_factor"],
        lubrication_range_frac=r["lubrication_range_frac"],
        lubrication_min_gap_frac=r["lubrication_min_gap_frac"],
        lubrication_tangential=r["lubrication_tangential"], source=source,
    )
