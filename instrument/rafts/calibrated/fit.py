"""One Bingham law fitted to both gaps' DEM flow curves of a calibration table.

The law is tau = tau_0 + eta_s gamma_dot (2D stresses in N/m, eta_s in N s/m), the one the
Bingham raft solves (:mod:`..bingham.solve`). For each table point the model's wall torque is
the exact march of that law across the point's own gap (its moving and fixed wall radii, no
liquid under the raft: the DEM sectors were sheared alone) at the point's wall speed, by the
same :func:`~..bingham.solve.solve_gap` the raft uses on the rheometer. Both parameters are
fitted to all points of both gaps at once by weighted least squares on the torque,
residual (T_model - T_table) / T_se with T = 2 pi R^2 tau (R: the gap's moving wall radius).
The fit runs in the capillary units of the table (tau_0 / sigma, eta_s / (sigma t_c)) with
tau_0 >= 0 and eta_s > 0 as bounds; it is deterministic (no random start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from granular_raft.instrument.rafts.bingham.solve import march_tables, solve_gap, uniform_faces
from granular_raft.instrument.rafts.calibrated.table import GAPS, CalibrationTable, GapCurve

FIT_BINS = 64
"""Bins across a gap in the model's march (8 midpoint sub-steps each: quadrature error of the
wall torque below 1e-6 relative)."""
SOLVE_REL_TOL = 1e-13
"""Shooting tolerance of the model torque: far below the finite-difference step of the fit."""
MIN_POINTS = 2
ETA_FLOOR = 1e-12
"""Lower bound of eta_s / (sigma t_c): eta_s > 0 (the march divides by it)."""


class FitError(ValueError):
    """A table whose points cannot determine the law; the message says what is missing."""


@dataclass(frozen=True)
class PointResidual:
    """How far the fitted law is from one table point (stresses at the moving wall, N/m)."""

    gap: str
    index: int
    rate_gamma_m_t_c: float
    wall_speed_rad_s: float
    tau_table_n_m: float
    tau_model_n_m: float
    residual_se: float
    """(model - table) / standard error of the table value."""
    residual_percent: float
    """(model - table) / table in per cent (nan where the table value is 0)."""


@dataclass(frozen=True)
class FitResult:
    """The fitted law, its standard errors and how well it meets every point."""

    tau_0_n_m: float
    eta_s_n_s_m: float
    tau_0_se_n_m: float
    eta_s_se_n_s_m: float
    residuals: tuple[PointResidual, ...]
    chi2: float
    dof: int
    rate_range_gamma_m_t_c: tuple[float, float]
    """Smallest and largest gamma_m t_c of the points (outside it the law is extrapolated)."""
    tau_0_at_bound: bool = False
    """True when the fit ended on tau_0 = 0 (its SE then only says how flat chi2 is there)."""

    @property
    def reduced_chi2(self) -> float:
        """chi2 / dof (nan without degrees of freedom)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def worst(self) -> PointResidual:
        """The point with the largest |residual| in standard errors."""
        return max(self.residuals, key=lambda p: abs(p.residual_se))

    def describe(self) -> str:
        """One paragraph: the law, its SEs, the rates covered and the worst point."""
        w = self.worst
        low, high = self.rate_range_gamma_m_t_c
        chi = (f"chi2 = {self.chi2:.3g} for {self.dof} dof" if self.dof > 0
               else f"chi2 = {self.chi2:.3g} (no dof: SEs from the table's alone)")
        bound = " (at its bound 0)" if self.tau_0_at_bound else ""
        return (f"tau_0 = {self.tau_0_n_m:.4g} +- {self.tau_0_se_n_m:.2g} N/m{bound}, "
                f"eta_s = {self.eta_s_n_s_m:.4g} +- {self.eta_s_se_n_s_m:.2g} N s/m, "
                f"fitted to {len(self.residuals)} points at gamma_m t_c {low:.3g} to "
                f"{high:.3g}; {chi}; worst point: {w.gap} gap at gamma_m t_c "
                f"{w.rate_gamma_m_t_c:.3g}, {w.residual_se:+.2f} SE ({w.residual_percent:+.2f} %)")


class GapModel:
    """The Bingham law's wall torque in one gap without liquid: solve_gap on uniform bins."""

    def __init__(self, r_moving_m: float, r_fixed_m: float, n_bins: int = FIT_BINS) -> None:
        if not (r_moving_m > 0 and r_fixed_m > 0 and r_moving_m != r_fixed_m):
            raise FitError(f"a gap needs two different positive wall radii; got moving "
                           f"{r_moving_m!r} m, fixed {r_fixed_m!r} m")
        _, self.inv_area, self.len_over_r = march_tables(
            uniform_faces(r_moving_m, r_fixed_m, n_bins))
        self.zeros = np.zeros(n_bins)
        self.out = np.zeros(n_bins)
        self.info = np.zeros(2)
        self.area_m2 = 2.0 * math.pi * r_moving_m**2
        """2 pi R^2 (m^2): wall torque per wall stress."""

    def torque_n_m(self, wall_speed_rad_s: float, tau_0_n_m: float, eta_s_n_s_m: float,
                   guess_n_m: float = 0.0) -> float:
        """Torque (N m) the law resists a wall turning at wall_speed_rad_s with."""
        return float(solve_gap(float(wall_speed_rad_s), self.inv_area, self.len_over_r,
                               float(tau_0_n_m), float(eta_s_n_s_m), self.zeros, self.zeros,
                               self.out, float(guess_n_m), self.info, SOLVE_REL_TOL))

    def stress_n_m(self, wall_speed_rad_s: float, tau_0_n_m: float, eta_s_n_s_m: float) -> float:
        """Stress at the moving wall, T / (2 pi R^2) (N/m), as the table states it."""
        return self.torque_n_m(wall_speed_rad_s, tau_0_n_m, eta_s_n_s_m) / self.area_m2


def _points(table: CalibrationTable) -> list[tuple[str, int, GapCurve]]:
    rows = [(gap, i, table.gaps[gap]) for gap in GAPS for i in range(len(table.gaps[gap].points))]
    if len(rows) < MIN_POINTS:
        raise FitError(f"the fit of tau_0 and eta_s needs at least {MIN_POINTS} points over both "
                       f"gaps; the table has {len(rows)}")
    for gap, i, curve in rows:
        if not curve.points[i].tau_n_m_se > 0:
            raise FitError(f"gaps.{gap}.points[{i}].tau_n_m_se = {curve.points[i].tau_n_m_se!r}:"
                           " the weighted fit needs a standard error > 0")
    return rows


def _start(table: CalibrationTable, rows: list[tuple[str, int, GapCurve]]) -> np.ndarray:
    """Start values in capillary units: a weighted straight line tau = tau_0 + eta_s gamma_m
    (gamma_m = R |Omega| / e, the narrow-gap estimate), kept inside the bounds."""
    rate, tau, weight = [], [], []
    for _, i, curve in rows:
        p = curve.points[i]
        width = abs(curve.fixed_wall_radius_m - curve.moving_wall_radius_m)
        rate.append(curve.moving_wall_radius_m * abs(p.wall_speed_rad_s) / width)
        tau.append(abs(p.tau_n_m))
        weight.append(1.0 / p.tau_n_m_se)
    rate_a, tau_a, w = np.array(rate), np.array(tau), np.array(weight)
    design = np.stack([np.ones_like(rate_a), rate_a], axis=1) * w[:, None]
    (tau0, eta), *_ = np.linalg.lstsq(design, tau_a * w, rcond=None)
    if not (np.isfinite(eta) and eta > 0):
        tau0, eta = 0.0, float(np.max(tau_a) / max(np.max(rate_a), 1e-300))
    sigma, t_c = table.sigma_n_m, table.capillary_time_s
    return np.array([max(float(tau0), 0.0) / sigma,
                     max(float(eta) / (sigma * t_c), 10 * ETA_FLOOR)])


def fit_bingham(table: CalibrationTable, n_bins: int = FIT_BINS) -> FitResult:
    """Fit tau_0 (N/m) and eta_s (N s/m) to both gaps' points of ``table`` (see module doc).

    Raises FitError for fewer than two points, a point without a positive SE, or points that
    cannot separate the two parameters.
    """
    rows = _points(table)
    models = {gap: GapModel(table.gaps[gap].moving_wall_radius_m,
                            table.gaps[gap].fixed_wall_radius_m, n_bins) for gap in GAPS}
    sigma, t_c = table.sigma_n_m, table.capillary_time_s
    speed = np.array([curve.points[i].wall_speed_rad_s for _, i, curve in rows])
    t_table = np.array([models[gap].area_m2 * curve.points[i].tau_n_m for gap, i, curve in rows])
    t_se = np.array([models[gap].area_m2 * curve.points[i].tau_n_m_se for gap, i, curve in rows])

    def model_torques(x: np.ndarray) -> np.ndarray:
        tau0, eta = x[0] * sigma, x[1] * sigma * t_c
        return np.array([models[gap].torque_n_m(w, tau0, eta, guess)
                         for (gap, _, _), w, guess in zip(rows, speed, t_table, strict=True)])

    def residual(x: np.ndarray) -> np.ndarray:
        return (model_torques(x) - t_table) / t_se

    fit = least_squares(residual, _start(table, rows), bounds=([0.0, ETA_FLOOR], [np.inf, np.inf]),
                        method="trf", x_scale="jac", diff_step=1e-6, ftol=1e-13, xtol=1e-13,
                        gtol=1e-13, max_nfev=500)
    jac = np.asarray(fit.jac, dtype=float)
    if np.linalg.matrix_rank(jac) < 2:
        raise FitError("the table's points cannot separate tau_0 from eta_s (they need at "
                       "least two different wall speeds or two gaps)")
    res = residual(fit.x)
    chi2 = float(res @ res)
    dof = len(rows) - 2
    cov = np.linalg.inv(jac.T @ jac) * (chi2 / dof if dof > 0 else 1.0)
    se = np.sqrt(np.diag(cov)) * np.array([sigma, sigma * t_c])
    tau0, eta = float(fit.x[0] * sigma), float(fit.x[1] * sigma * t_c)
    torques = model_torques(fit.x)
    residuals = tuple(
        PointResidual(gap=gap, index=i, rate_gamma_m_t_c=curve.points[i].rate_gamma_m_t_c,
                      wall_speed_rad_s=float(w), tau_table_n_m=curve.points[i].tau_n_m,
                      tau_model_n_m=float(t / models[gap].area_m2), residual_se=float(r),
                      residual_percent=(100.0 * float(t - tt) / float(tt) if tt != 0.0
                                        else math.nan))
        for (gap, i, curve), w, t, tt, r in zip(rows, speed, torques, t_table, res,
                                                strict=True))
    rates = [p.rate_gamma_m_t_c for p in residuals]
    return FitResult(tau_0_n_m=tau0, eta_s_n_s_m=eta, tau_0_se_n_m=float(se[0]),
                     eta_s_se_n_s_m=float(se[1]), residuals=residuals, chi2=chi2, dof=dof,
                     rate_range_gamma_m_t_c=(min(rates), max(rates)),
                     tau_0_at_bound=bool(fit.active_mask[0] != 0))
