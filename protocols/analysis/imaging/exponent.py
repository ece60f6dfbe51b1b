"""The exponent of the fluctuations against the inertial number: T^(1/2) ~ I_c^(1/(2 beta - 1)).

The paper (arXiv 2212.03607, fig. 4b) finds the granular temperature T and the local capillary
inertial number I_c = gamma_l t_c related by T^(1/2) ~ I_c^(1/(2 beta - 1)) above the crossover
I_c* = 2e-4, with beta = 1.25 +- 0.05. :func:`fluctuation_exponent` fits the slope m of
log T^(1/2) against log I_c over the points given (every filmed bin of every torque where both
are positive) by least squares (scipy.stats.linregress) and turns it into beta = (1/m + 1)/2.
Its standard error is the fit's, which takes the points as independent: bins of one profile
share the pairs, so it is a lower bound. :func:`bead_inertial_points` gives the per-grain
tracking's points, I_c from the tracked profile itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .profiles import local_shear_rate
from .ptv import BeadProfile


@dataclass(frozen=True)
class FluctuationExponent:
    """The fitted slope m of log T^(1/2) on log I_c and beta = (1/m + 1)/2, with their
    standard errors; the points used and the span of I_c they cover."""

    slope: float
    slope_se: float
    beta: float
    beta_se: float
    n_points: int
    i_c_min: float
    i_c_max: float


def fluctuation_exponent(i_c: np.ndarray, t_m2_s2: np.ndarray) -> FluctuationExponent | None:
    """The fit over the points with I_c > 0 and T > 0 (None with fewer than 3 of them or a
    span of I_c under a factor 2, where no slope is determined)."""
    from scipy.stats import linregress

    i_c, t = np.asarray(i_c, dtype=float).ravel(), np.asarray(t_m2_s2, dtype=float).ravel()
    ok = np.isfinite(i_c) & np.isfinite(t) & (i_c > 0) & (t > 0)
    if ok.sum() < 3 or i_c[ok].max() < 2.0 * i_c[ok].min():
        return None
    fit = linregress(np.log(i_c[ok]), 0.5 * np.log(t[ok]))
    m = float(fit.slope)
    beta = (1.0 / m + 1.0) / 2.0 if m != 0.0 else math.nan
    beta_se = float(fit.stderr) / (2.0 * m * m) if m != 0.0 else math.nan
    return FluctuationExponent(m, float(fit.stderr), beta, beta_se, int(ok.sum()),
                               float(i_c[ok].min()), float(i_c[ok].max()))


def bead_inertial_points(profile: BeadProfile, radius_m: float, gap_m: float,
                         t_c_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(I_c, T) of a tracked profile's bins where both are positive (T after its floor);
    gamma_l = -r d(v_theta/r)/dr of the tracked v_theta(s) itself; empty below 3 bins."""
    ok = np.isfinite(profile.s) & np.isfinite(profile.v_theta_m_s)
    if ok.sum() < 3:
        return np.zeros(0), np.zeros(0)
    gamma = local_shear_rate(profile.s[ok], profile.v_theta_m_s[ok], radius_m, gap_m)
    i_c, t = gamma * t_c_s, np.asarray(profile.t_m2_s2, dtype=float)[ok]
    keep = (i_c > 0) & np.isfinite(t) & (t > 0)
    return i_c[keep], t[keep]
