"""Configuration of the constitutive (Bingham) raft: scene section ``raft: {model: bingham}``.

The surface viscosity eta_s is either given or follows the paper's law
eta_s / (sigma t_c) = eta_0 phi_c (phi_c - phi)^(-2 phi_c) (phi_c = 0.82, eta_0 = 1.22); the
yield stress tau_0 is given either in N/m or as tau_0 / sigma. The capillary scales are
sigma = chi cos(zeta) (chi: the liquid's surface tension, zeta: contact angle) and
t_c = d sqrt(rho d / sigma) (REFERENCE.md: 5.9 mN/m and 0.699 ms for the paper's raft).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from granular_raft.instrument.rafts.bingham.solve import law_row
from granular_raft.instrument.validation import ConfigError, Field, check_relation, validate_section

LAW_FIELDS = [
    Field("phi_c", "float", 0.82, minimum=0.5, maximum=0.95, note="paper: phi_c = 0.82"),
    Field("eta_0", "float", 1.22, minimum=1e-3, maximum=1e3, note="paper: eta_0 = 1.22"),
]

BINGHAM_FIELDS = [
    Field("model", "str", "bingham", choices=("bingham",)),
    Field("phi", "float", 0.74, minimum=0.3, maximum=0.9,
          note="surface fraction; paper: 0.71, 0.74, 0.76, 0.77, 0.79"),
    Field("particle_diameter_m", "float", 140e-6, minimum=1e-6, maximum=5e-3,
          note="m; paper: 140 um polystyrene spheres"),
    Field("particle_density_kg_m3", "float", 1050.0, minimum=100.0, maximum=20000.0,
          note="kg/m^3; REFERENCE: polystyrene, density-matched"),
    Field("contact_angle_deg", "float", 80.0, minimum=0.0, maximum=90.0,
          exclusive_maximum=True, note="deg; paper: zeta ~ 80 deg"),
    Field("yield_stress_n_m", "float", optional=True, minimum=0.0, maximum=1.0,
          note="N/m; tau_0, or give yield_stress_over_sigma"),
    Field("yield_stress_over_sigma", "float", optional=True, minimum=0.0, maximum=10.0,
          note="tau_0 / sigma; assumption per phi within the range of the paper's fig. 3c"),
    Field("surface_viscosity_n_s_m", "float", optional=True, minimum=0.0, maximum=10.0,
          exclusive_minimum=True, note="N s/m; eta_s; omitted: the paper's law"),
    Field("law", "section", fields=LAW_FIELDS),
    Field("stick_speed_rad_s", "float", 1e-6, minimum=1e-12, maximum=1e-2,
          note="rad/s; Karnopp stick band: below it the cylinder is at rest if the drive is "
               "below the static yield torque (the only 'regularisation' of the yield)"),
]


@dataclass(frozen=True)
class YieldLaw:
    """tau = tau_0 + K gamma_dot^n above tau_0 (N/m), rigid below: Bingham's for n = 1 (K is
    then eta_s in N s/m), Herschel-Bulkley's otherwise (K in N s^n / m). With knots, the
    piecewise-linear law through (knot_rate_1_s, knot_stress_n_m) instead (solve.py): tau_0
    is then the first knot's stress and K the last segment's slope (N s/m)."""

    yield_stress_n_m: float
    consistency: float
    flow_index: float = 1.0
    knot_stress_n_m: tuple[float, ...] = ()
    knot_rate_1_s: tuple[float, ...] = ()

    def row(self) -> np.ndarray:
        """The law as the march reads it (solve.law_row)."""
        return law_row(self.yield_stress_n_m, self.consistency, self.flow_index,
                       self.knot_stress_n_m, self.knot_rate_1_s)


@dataclass(frozen=True)
class BinghamRaftConfig:
    """Validated Bingham raft with its derived constants (SI).

    ``gap_laws`` (only the DEM-calibrated raft sets it; a ``bingham`` scene section has no
    such key) gives each gap ("inner", "outer") its own :class:`YieldLaw`; without it both
    gaps carry the Bingham law of ``yield_stress_n_m`` and ``surface_viscosity_n_s_m``.
    """

    phi: float
    sigma_n_m: float
    capillary_time_s: float
    yield_stress_n_m: float
    surface_viscosity_n_s_m: float
    stick_speed_rad_s: float
    viscosity_from_law: bool
    gap_laws: Mapping[str, YieldLaw] | None = None

    def law(self, gap: str) -> YieldLaw:
        """The law of ``gap`` ("inner" or "outer")."""
        if self.gap_laws is not None:
            return self.gap_laws[gap]
        return YieldLaw(self.yield_stress_n_m, self.surface_viscosity_n_s_m)


def capillary_scales(chi_n_m: float, contact_angle_deg: float, diameter_m: float,
                     density_kg_m3: float) -> tuple[float, float]:
    """(sigma = chi cos zeta in N/m, t_c = d sqrt(rho d / sigma) in s)."""
    sigma = chi_n_m * math.cos(math.radians(contact_angle_deg))
    return sigma, diameter_m * math.sqrt(density_kg_m3 * diameter_m / sigma)


def law_viscosity_n_s_m(phi: float, sigma_n_m: float, t_c_s: float, phi_c: float = 0.82,
                        eta_0: float = 1.22) -> float:
    """eta_s = sigma t_c eta_0 phi_c (phi_c - phi)^(-2 phi_c) (paper, fig. 3b)."""
    if phi >= phi_c:
        raise ValueError(f"phi = {phi} is at or above phi_c = {phi_c}: the law diverges")
    return sigma_n_m * t_c_s * eta_0 * phi_c * (phi_c - phi) ** (-2.0 * phi_c)


def bingham_config_from_section(raft: Mapping[str, Any], liquid: Mapping[str, Any],
                                source: str) -> BinghamRaftConfig:
    """Validate a ``raft:`` section of model bingham; derive sigma, t_c, tau_0 and eta_s."""
    sec = validate_section(raft, BINGHAM_FIELDS, source, "raft")
    sigma, t_c = capillary_scales(liquid["surface_tension_n_m"], sec["contact_angle_deg"],
                                  sec["particle_diameter_m"], sec["particle_density_kg_m3"])
    given = [k for k in ("yield_stress_n_m", "yield_stress_over_sigma") if sec[k] is not None]
    if len(given) != 1:
        raise ConfigError(source, "raft.yield_stress_n_m", given or "<missing>",
                          "give exactly one of yield_stress_n_m or yield_stress_over_sigma")
    tau0 = (sec["yield_stress_n_m"] if sec["yield_stress_n_m"] is not None
            else sec["yield_stress_over_sigma"] * sigma)
    law = sec["law"]
    from_law = sec["surface_viscosity_n_s_m"] is None
    if from_law:
        check_relation(sec["phi"] < law["phi_c"], source, "raft.phi", sec["phi"],
                       f"must be below law.phi_c = {law['phi_c']} when the surface viscosity "
                       "follows the paper's law (it diverges at phi_c)")
        eta_s = law_viscosity_n_s_m(sec["phi"], sigma, t_c, law["phi_c"], law["eta_0"])
    else:
        eta_s = sec["surface_viscosity_n_s_m"]
    return BinghamRaftConfig(phi=sec["phi"], sigma_n_m=sigma, capillary_time_s=t_c,
                             yield_stress_n_m=tau0, surface_viscosity_n_s_m=eta_s,
                             stick_speed_rad_s=sec["stick_speed_rad_s"],
                             viscosity_from_law=from_law)
