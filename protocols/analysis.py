"""The paper's data reduction: blank subtraction, Bingham fit, the viscosity law in phi.

Conventions of the paper (../shared/paper): tau = (M - M_f) / (4 pi R^2) is the raft's stress
(N/m, integrated over its thickness) with M_f the blank's torque at the same Omega_inf, and
gamma_m = R Omega_inf / e the mean shear rate. A Bingham law tau = tau_0 + eta_s gamma_m is
fitted to the flowing points, and eta_s / (sigma t_c) = eta_0 phi_c (phi_c - phi)^(-2 phi_c)
across surface fractions. Only numpy/scipy: this module must run against a real instrument's
data too (it never imports the emulator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats


@dataclass(frozen=True)
class BinghamFit:
    """tau = tau_0 + eta_s gamma_m, with standard errors and the points used."""

    yield_stress_n_m: float
    yield_stress_err_n_m: float
    surface_viscosity_n_s_m: float
    surface_viscosity_err_n_s_m: float
    n_points: int
    r_squared: float


@dataclass(frozen=True)
class ViscosityLawFit:
    """eta_s / (sigma t_c) = eta_0 phi_c (phi_c - phi)^(-2 phi_c), with standard errors."""

    phi_c: float
    phi_c_err: float
    eta_0: float
    eta_0_err: float


def raft_stress_n_m(torque_n_m: np.ndarray, blank_torque_n_m: np.ndarray,
                    radius_m: float) -> np.ndarray:
    """tau = (M - M_f) / (4 pi R^2): the blank-subtracted stress on the raft (N/m)."""
    return (np.asarray(torque_n_m) - np.asarray(blank_torque_n_m)) / (4.0 * math.pi * radius_m**2)


def mean_shear_rate_1_s(speed_rad_s: np.ndarray, radius_m: float, gap_m: float) -> np.ndarray:
    """gamma_m = R Omega_inf / e (1/s)."""
    return np.asarray(speed_rad_s) * radius_m / gap_m


def interpolate_blank(speed_rad_s: np.ndarray, blank_speed_rad_s: np.ndarray,
                      blank_torque_n_m: np.ndarray) -> np.ndarray:
    """M_f at the given speeds from a measured blank flow curve.

    Linear in Omega between blank points (the blank is linear at these Reynolds numbers), and
    through the origin below the first point; a straight-line fit beyond the last point.
    """
    order = np.argsort(blank_speed_rad_s)
    xs = np.concatenate([[0.0], np.asarray(blank_speed_rad_s)[order]])
    ys = np.concatenate([[0.0], np.asarray(blank_torque_n_m)[order]])
    speeds = np.asarray(speed_rad_s, dtype=float)
    result = np.interp(speeds, xs, ys)
    beyond = speeds > xs[-1]
    if np.any(beyond):
        slope = np.polyfit(xs, ys, 1)
        result[beyond] = np.polyval(slope, speeds[beyond])
    return result


def fit_bingham(shear_rate_1_s: np.ndarray, stress_n_m: np.ndarray,
                min_shear_rate_1_s: float = 0.0) -> BinghamFit:
    """Least-squares Bingham fit over the points with gamma_m > min_shear_rate_1_s."""
    x = np.asarray(shear_rate_1_s, dtype=float)
    y = np.asarray(stress_n_m, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y) & (x > min_shear_rate_1_s)
    if keep.sum() < 3:
        raise ValueError(f"a Bingham fit needs at least 3 flowing points, got {int(keep.sum())}")
    fit = stats.linregress(x[keep], y[keep])
    return BinghamFit(yield_stress_n_m=float(fit.intercept),
                      yield_stress_err_n_m=float(fit.intercept_stderr),
                      surface_viscosity_n_s_m=float(fit.slope),
                      surface_viscosity_err_n_s_m=float(fit.stderr),
                      n_points=int(keep.sum()), r_squared=float(fit.rvalue**2))


def viscosity_law(phi: np.ndarray, phi_c: float, eta_0: float) -> np.ndarray:
    """eta_0 phi_c (phi_c - phi)^(-2 phi_c) (dimensionless viscosity eta_s / (sigma t_c))."""
    return eta_0 * phi_c * (phi_c - np.asarray(phi)) ** (-2.0 * phi_c)


def fit_viscosity_law(phi: np.ndarray, reduced_viscosity: np.ndarray) -> ViscosityLawFit:
    """Fit phi_c and eta_0 to eta_s / (sigma t_c) against phi (in log space)."""
    phi = np.asarray(phi, dtype=float)
    y = np.asarray(reduced_viscosity, dtype=float)
    if phi.size < 3:
        raise ValueError(f"the viscosity law has 2 parameters: give at least 3 phi, got {phi.size}")

    def log_model(p: np.ndarray, phi_c: float, eta_0: float) -> np.ndarray:
        return np.log(viscosity_law(p, phi_c, eta_0))

    lower = phi.max() + 1e-4
    popt, pcov = optimize.curve_fit(log_model, phi, np.log(y), p0=(max(0.82, lower + 0.01), 1.0),
                                    bounds=([lower, 1e-6], [1.0, 1e4]))
    err = np.sqrt(np.diag(pcov))
    return ViscosityLawFit(phi_c=float(popt[0]), phi_c_err=float(err[0]),
                           eta_0=float(popt[1]), eta_0_err=float(err[1]))


def blank_slope_n_m_s(blank_speed_rad_s: np.ndarray, blank_torque_n_m: np.ndarray) -> float:
    """c of M_f = c Omega, least squares through the origin over the blank's points.

    A Newtonian liquid at these Reynolds numbers resists linearly; the fit averages the noise
    and the once-per-revolution ripple of the single points that interpolation would keep.
    """
    speeds = np.asarray(blank_speed_rad_s, dtype=float)
    torques = np.asarray(blank_torque_n_m, dtype=float)
    if speeds.size == 0 or not np.any(speeds != 0):
        raise ValueError("a blank fit needs at least one point at a non-zero speed")
    return float(np.sum(speeds * torques) / np.sum(speeds * speeds))
