"""Contact time, stability limit and the default time step of the DEM.

Shortest contact time: a head-on collision of the two lightest disks, t_c = pi / (omega_0
sqrt(1 - zeta^2)), omega_0 = sqrt(k / m_eff), m_eff = m_min / 2 (Hertz: with the tangent
stiffness at the reference overlap). Default dt = t_c / dt_safety_factor (REFERENCE.md: 50).

Stability limit: for the explicit scheme used (velocity Verlet with dashpots evaluated at the
half-step velocity) a mode of stiffness eigenvalue lambda_K and damping eigenvalue lambda_C
(per unit mass) is stable if lambda_K dt^2 + 2 lambda_C dt < 4, i.e.
dt < (sqrt(lambda_C^2 + 4 lambda_K) - lambda_C) / lambda_K. The largest eigenvalues are bounded
(Gershgorin) by the sum over the contacts of the lightest disk, at most Z_MAX = 6 in 2D, of
the largest per-contact eigenvalue: normal 2 k / m, tangential k_t (2 / m)(1 + m R^2 / I) =
7 k_t / m, damping likewise with gamma_n and gamma_t, plus the drag rate zeta / m. This bound
is conservative: dt = 0.9 of it stays stable in a dense sheared packing (tested).
Lubrication (when on) acts along the normal in parallel with the dashpot: the per-contact
normal damping eigenvalue becomes 2 (gamma_n + xi_max) / m, xi_max the bound on the
lubrication resistance at the smallest gap of a pair of the lightest disk
(system.lubrication_xi_bound). It acts within its range, not only in contact, but a disk has
at most Z_MAX such neighbours as well. The tangential lubrication term acts in parallel with
the tangential dashpot: 7 (gamma_t + xi_t,max) / m (system.tangential_xi_bound).

Default dt: t_c / dt_safety_factor; with lubrication on, lowered to DEFAULT_LIMIT_FRACTION
of the limit where that is smaller (a strong lubrication at a small gap). Any other dt above
the limit (an explicit dt_s, or a default without lubrication) is refused.
"""

from __future__ import annotations

import math

from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.contact import damping_ratio

Z_MAX = 6  # most contacts of a disk in 2D (hexagonal) used in the eigenvalue bound
HERTZ_STABILITY_OVERLAP = 0.05  # overlap fraction at which the Hertz tangent stiffness is taken
DEFAULT_LIMIT_FRACTION = 0.9  # default dt at most this fraction of the limit (stable, tested)


def stiffness_for_timing(cfg: DemConfig, overlap_frac: float) -> float:
    """Normal tangent stiffness (N/m) used for timing: k, or Hertz's at the given overlap."""
    if cfg.contact_model == "hertz":
        return 1.5 * cfg.stiffness_n_m * math.sqrt(overlap_frac / cfg.hertz_reference_overlap_frac)
    return cfg.stiffness_n_m


def contact_time_s(cfg: DemConfig, m_min_kg: float) -> float:
    """Duration of a head-on collision of the two lightest disks (s)."""
    k = stiffness_for_timing(cfg, cfg.hertz_reference_overlap_frac)
    zeta = damping_ratio(cfg.restitution)
    omega0 = math.sqrt(k / (0.5 * m_min_kg))
    return math.pi / (omega0 * math.sqrt(1.0 - zeta * zeta))


def stability_limit_s(cfg: DemConfig, m_min_kg: float, drag_rate_per_s: float,
                      lubrication_xi_kg_s: float = 0.0,
                      lubrication_xi_t_kg_s: float = 0.0) -> float:
    """Conservative stability limit of dt (s), see the module docstring;
    ``lubrication_xi_kg_s``, ``lubrication_xi_t_kg_s`` the bounds on a pair's normal and
    sliding lubrication resistance (kg/s, 0: off)."""
    k = stiffness_for_timing(cfg, HERTZ_STABILITY_OVERLAP)
    kt = cfg.tangential_stiffness_ratio * k
    zeta = damping_ratio(cfg.restitution)
    gn = 2.0 * zeta * math.sqrt(k * 0.5 * m_min_kg)
    gt = cfg.tangential_damping_ratio * gn
    lam_k = Z_MAX * max(2.0 * k, 7.0 * kt) / m_min_kg
    lam_c = (Z_MAX * max(2.0 * (gn + lubrication_xi_kg_s), 7.0 * (gt + lubrication_xi_t_kg_s))
             / m_min_kg + drag_rate_per_s)
    return (math.sqrt(lam_c * lam_c + 4.0 * lam_k) - lam_c) / lam_k


def choose_dt(cfg: DemConfig, m_min_kg: float, drag_rate_per_s: float,
              lubrication_xi_kg_s: float = 0.0,
              lubrication_xi_t_kg_s: float = 0.0) -> tuple[float, float]:
    """(dt, limit): the configured dt or t_c / safety (with lubrication on, capped at
    DEFAULT_LIMIT_FRACTION of the limit); ValueError for a dt above the limit."""
    limit = stability_limit_s(cfg, m_min_kg, drag_rate_per_s, lubrication_xi_kg_s,
                              lubrication_xi_t_kg_s)
    if cfg.dt_s is None:
        dt = contact_time_s(cfg, m_min_kg) / cfg.dt_safety_factor
        if dt > limit and lubrication_xi_kg_s > 0.0:
            dt = DEFAULT_LIMIT_FRACTION * limit
    else:
        dt = cfg.dt_s
    if dt > limit:
        raise ValueError(
            f"time step {dt:.4g} s is above the stability limit {limit:.4g} s of this scene "
            f"(contact time {contact_time_s(cfg, m_min_kg):.4g} s); use dt <= {limit:.4g} s")
    return dt, limit
