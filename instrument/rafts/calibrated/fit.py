"""One yield-stress law fitted to both gaps' DEM flow curves of a calibration table.

Three laws, all solved by the Bingham raft's march (:mod:`..bingham.solve`): Bingham's,
tau = tau_0 + eta_s gamma_dot, Herschel-Bulkley's, tau = tau_0 + K gamma_dot^n (flow index
n, consistency K in N s^n / m; 2D stresses in N/m), and the piecewise-linear law through one
knot per table rate (knot rate gamma_k = (gamma_m t_c)_k / t_c, knot stress fitted): it holds
the table's points whatever the curve's shape, is rate-independent below the lowest rate
(rigid below its first knot's stress, an assumption backed where measured: docs/fidelity.md,
"Rate") and continues the last segment above the highest. For each table point the model's wall
torque is the exact march of the law across the point's own gap (its moving and fixed wall
radii, no liquid under the raft: the DEM sectors were sheared alone) at the point's wall speed,
by the same :func:`~..bingham.solve.solve_gap` the raft uses on the rheometer. The parameters
are fitted to all points of both gaps at once by weighted least squares on the torque,
residual (T_model - T_table) / T_se with T = 2 pi R^2 tau (R: the gap's moving wall radius).
The fit runs in capillary units (tau_0 / sigma, K / (sigma t_c^n)) with tau_0 >= 0, K > 0 and
n in [FLOW_INDEX_BOUNDS] as bounds, starting from a weighted straight line (and the
Herschel-Bulkley fit from the Bingham one): deterministic, no random start. The knot
stresses are fitted as the first one and the rises between neighbours (each at least
KNOT_RISE_FLOOR sigma, so the law rises), started from the table's stresses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from granular_raft.instrument.rafts.bingham.solve import (
    MAX_KNOTS,
    law_row,
    march_tables,
    solve_gap,
    uniform_faces,
)
from granular_raft.instrument.rafts.calibrated.table import GAPS, CalibrationTable, GapCurve

PIECEWISE = "piecewise-linear"
LAWS = ("herschel-bulkley", "bingham", PIECEWISE)
"""The laws a table can be fitted with (the calibrated raft's ``law`` key)."""
FIT_BINS = 64
"""Bins across a gap in the model's march (8 midpoint sub-steps each: quadrature error of the
wall torque below 1e-6 relative)."""
SOLVE_REL_TOL = 1e-13
"""Shooting tolerance of the model torque: far below the finite-difference step of the fit."""
ETA_FLOOR = 1e-12
"""Lower bound of K / (sigma t_c^n): K > 0 (the march divides by it)."""
FLOW_INDEX_BOUNDS = (0.1, 2.0)
"""Range allowed to the fitted flow index n (shear-thinning to thickening)."""
KNOT_RISE_FLOOR = 1e-9
"""Smallest rise of the knot stress from one knot to the next, in sigma."""
KNOT_JAC_STEP = 1e-2
"""Relative step of the central differences behind the knot stresses' SEs."""


def drag_conductance_n_m_s(drag_n_s_m3: float, r_m: np.ndarray,
                           width_m: np.ndarray) -> np.ndarray:
    """G_j = c 2 pi r^3 dr (N m s): the torque on a ring of the raft per rad/s of its speed
    relative to the liquid, for a drag c (N s/m^3) per area and per m/s."""
    return drag_n_s_m3 * 2.0 * math.pi * np.asarray(r_m) ** 3 * np.asarray(width_m)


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
    """The fitted law, its standard errors and how well it meets every point.

    The law is tau = tau_0 + K gamma_dot^n; for ``law == "bingham"`` n is 1 (not fitted, SE 0)
    and K is the surface viscosity eta_s in N s/m.
    """

    law: str
    tau_0_n_m: float
    consistency_n_sn_m: float
    """K in N s^n / m (eta_s in N s/m for the Bingham law)."""
    flow_index: float
    tau_0_se_n_m: float
    consistency_se_n_sn_m: float
    flow_index_se: float
    residuals: tuple[PointResidual, ...]
    chi2: float
    dof: int
    rate_range_gamma_m_t_c: tuple[float, float]
    """Smallest and largest gamma_m t_c of the points (outside it the law is extrapolated)."""
    tau_0_at_bound: bool = False
    """True when the fit ended on tau_0 = 0 (its SE then only says how flat chi2 is there)."""
    knot_rate_1_s: tuple[float, ...] = ()
    """The piecewise-linear law's knot rates (1/s); empty for the closed forms."""
    knot_stress_n_m: tuple[float, ...] = ()
    knot_stress_se_n_m: tuple[float, ...] = ()
    drag_n_s_m3: float = 0.0
    """The disks' drag per area the fit's march applied towards the tables' Couette surface
    flow (0: the law carries the drag's share of the stress)."""

    @property
    def eta_s_n_s_m(self) -> float:
        """eta_s (N s/m) of a Bingham fit; a Herschel-Bulkley fit has none (ValueError)."""
        if self.law != "bingham":
            raise ValueError(f"a {self.law} law has a consistency K in N s^n/m (n = "
                             f"{self.flow_index:.4g}), not a surface viscosity")
        return self.consistency_n_sn_m

    @property
    def eta_s_se_n_s_m(self) -> float:
        """Standard error of eta_s (N s/m) of a Bingham fit."""
        if self.law != "bingham":
            raise ValueError(f"a {self.law} law has no surface viscosity")
        return self.consistency_se_n_sn_m

    @property
    def reduced_chi2(self) -> float:
        """chi2 / dof (nan without degrees of freedom)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def worst(self) -> PointResidual:
        """The point with the largest |residual| in standard errors."""
        return max(self.residuals, key=lambda p: abs(p.residual_se))

    def stress_n_m(self, shear_rate_1_s: float) -> float:
        """The law's stress (N/m) at a shear rate (1/s) above yield."""
        rate = abs(shear_rate_1_s)
        if self.knot_rate_1_s:
            knots, stress = np.array(self.knot_rate_1_s), np.array(self.knot_stress_n_m)
            if rate <= knots[0]:
                return float(stress[0])
            k = min(int(np.searchsorted(knots, rate)) - 1, knots.size - 2)
            slope = (stress[k + 1] - stress[k]) / (knots[k + 1] - knots[k])
            return float(stress[k] + slope * (rate - knots[k]))
        return self.tau_0_n_m + self.consistency_n_sn_m * rate ** self.flow_index

    def row(self) -> np.ndarray:
        """The law as the march reads it (bingham.solve.law_row)."""
        return law_row(self.tau_0_n_m, self.consistency_n_sn_m, self.flow_index,
                       self.knot_stress_n_m, self.knot_rate_1_s)

    def describe(self) -> str:
        """One paragraph: the law, its SEs, the rates covered and the worst point."""
        w = self.worst
        low, high = self.rate_range_gamma_m_t_c
        chi = (f"chi2 = {self.chi2:.3g} for {self.dof} dof" if self.dof > 0
               else f"chi2 = {self.chi2:.3g} (no dof: SEs from the table's alone)")
        bound = " (at its bound 0)" if self.tau_0_at_bound else ""
        if self.law == PIECEWISE:
            t_c_knots = ", ".join(f"{t:.4g}" for t in self.knot_stress_n_m)
            law = (f"piecewise-linear law through {len(self.knot_rate_1_s)} knots, tau = "
                   f"{t_c_knots} N/m at gamma_dot = "
                   + ", ".join(f"{g:.4g}" for g in self.knot_rate_1_s) + " 1/s")
        elif self.law == "bingham":
            law = (f"Bingham law tau_0 = {self.tau_0_n_m:.4g} +- {self.tau_0_se_n_m:.2g} N/m"
                   f"{bound}, eta_s = {self.consistency_n_sn_m:.4g} +- "
                   f"{self.consistency_se_n_sn_m:.2g} N s/m")
        else:
            law = (f"Herschel-Bulkley law tau_0 = {self.tau_0_n_m:.4g} +- "
                   f"{self.tau_0_se_n_m:.2g} N/m{bound}, K = {self.consistency_n_sn_m:.4g} +- "
                   f"{self.consistency_se_n_sn_m:.2g} N s^n/m, n = {self.flow_index:.4g} +- "
                   f"{self.flow_index_se:.2g}")
        drag = (f" with the disks' drag {self.drag_n_s_m3:.4g} N s/m^3 towards the Couette flow"
                if self.drag_n_s_m3 > 0 else "")
        return (f"{law}{drag}, fitted to {len(self.residuals)} points at gamma_m t_c {low:.3g} to "
                f"{high:.3g}; {chi}; worst point: {w.gap} gap at gamma_m t_c "
                f"{w.rate_gamma_m_t_c:.3g}, {w.residual_se:+.2f} SE ({w.residual_percent:+.2f} %)")


class GapModel:
    """The law's wall torque in one gap as the DEM sector was sheared: solve_gap on uniform
    bins, without liquid or, with ``drag_n_s_m3`` > 0, with the disks' drag per area
    (N s/m^3) towards the tables' linear (Couette) surface flow of the liquid, from R Omega at
    the moving wall to 0 at the fixed one."""

    def __init__(self, r_moving_m: float, r_fixed_m: float, n_bins: int = FIT_BINS,
                 drag_n_s_m3: float = 0.0) -> None:
        if not (r_moving_m > 0 and r_fixed_m > 0 and r_moving_m != r_fixed_m):
            raise FitError(f"a gap needs two different positive wall radii; got moving "
                           f"{r_moving_m!r} m, fixed {r_fixed_m!r} m")
        faces = uniform_faces(r_moving_m, r_fixed_m, n_bins)
        centres, self.inv_area, self.len_over_r = march_tables(faces)
        self.zeros = np.zeros(n_bins)
        self.conductance = drag_conductance_n_m_s(drag_n_s_m3, centres, np.abs(np.diff(faces)))
        s = np.abs(centres - r_moving_m) / abs(r_fixed_m - r_moving_m)
        self.couette_per_wall_speed = r_moving_m * (1.0 - s) / centres
        """omega of the tables' surface flow at the bin centres, per rad/s of the wall."""
        self.out = np.zeros(n_bins)
        self.info = np.zeros(2)
        self.area_m2 = 2.0 * math.pi * r_moving_m**2
        """2 pi R^2 (m^2): wall torque per wall stress."""

    def torque_n_m(self, wall_speed_rad_s: float, tau_0_n_m: float, consistency: float,
                   guess_n_m: float = 0.0, flow_index: float = 1.0) -> float:
        """Torque (N m) the law resists a wall turning at wall_speed_rad_s with
        (``consistency``: eta_s in N s/m for n = 1, K in N s^n / m otherwise)."""
        return self.torque_of_law_n_m(wall_speed_rad_s,
                                      law_row(tau_0_n_m, consistency, flow_index), guess_n_m)

    def torque_of_law_n_m(self, wall_speed_rad_s: float, law: np.ndarray,
                          guess_n_m: float = 0.0) -> float:
        """Torque (N m) of a law row (bingham.solve.law_row) at wall_speed_rad_s."""
        speed = float(wall_speed_rad_s)
        return float(solve_gap(speed, self.inv_area, self.len_over_r, law, self.conductance,
                               self.couette_per_wall_speed * speed, self.out, float(guess_n_m),
                               self.info, SOLVE_REL_TOL))

    def stress_n_m(self, wall_speed_rad_s: float, tau_0_n_m: float, consistency: float,
                   flow_index: float = 1.0) -> float:
        """Stress at the moving wall, T / (2 pi R^2) (N/m), as the table states it."""
        return self.torque_n_m(wall_speed_rad_s, tau_0_n_m, consistency,
                               flow_index=flow_index) / self.area_m2


def _points(table: CalibrationTable, law: str,
            gaps: tuple[str, ...]) -> list[tuple[str, int, GapCurve]]:
    rows = [(gap, i, table.gaps[gap]) for gap in gaps for i in range(len(table.gaps[gap].points))]
    need = _n_params(law)
    if len(rows) < need:
        raise FitError(f"the fit of the {law} law needs at least {need} points over both gaps; "
                       f"the table has {len(rows)}")
    for gap, i, curve in rows:
        if not curve.points[i].tau_n_m_se > 0:
            raise FitError(f"gaps.{gap}.points[{i}].tau_n_m_se = {curve.points[i].tau_n_m_se!r}:"
                           " the weighted fit needs a standard error > 0")
    if law == PIECEWISE:
        knots = _knot_rates(rows)
        if not 2 <= len(knots) <= MAX_KNOTS:
            raise FitError(f"the piecewise-linear law needs points at 2 to {MAX_KNOTS} rates; "
                           f"the table has {len(knots)} ({knots}): calibrate more rates, or "
                           "set the scene's raft.law to 'bingham'")
    if law == "herschel-bulkley":
        rates = {curve.points[i].rate_gamma_m_t_c for _, i, curve in rows}
        if len(rates) < 3:
            raise FitError(f"the Herschel-Bulkley law's flow index needs points at 3 or more "
                           f"rates; the table has {len(rates)} ({sorted(rates)}): calibrate "
                           "more rates, or set the scene's raft.law to 'bingham'")
    return rows


def _n_params(law: str) -> int:
    if law not in LAWS:
        raise FitError(f"unknown law {law!r}; allowed: {', '.join(LAWS)}")
    return 3 if law == "herschel-bulkley" else 2


def _knot_rates(rows: list[tuple[str, int, GapCurve]]) -> list[float]:
    """The distinct gamma_m t_c of the points (one knot each), increasing."""
    rates: list[float] = []
    for r in sorted(curve.points[i].rate_gamma_m_t_c for _, i, curve in rows):
        if not rates or not math.isclose(r, rates[-1], rel_tol=1e-9):
            rates.append(r)
    return rates


def _start(table: CalibrationTable, rows: list[tuple[str, int, GapCurve]]) -> np.ndarray:
    """Bingham start values in capillary units: a weighted straight line
    tau = tau_0 + eta_s gamma_m (gamma_m = R |Omega| / e, the narrow-gap estimate), kept
    inside the bounds."""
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


class _Problem:
    """Weighted torque residuals of one table for a law's parameters in capillary units."""

    def __init__(self, table: CalibrationTable, rows: list[tuple[str, int, GapCurve]],
                 n_bins: int, drag_n_s_m3: float = 0.0) -> None:
        self.rows = rows
        self.models = {gap: GapModel(table.gaps[gap].moving_wall_radius_m,
                                     table.gaps[gap].fixed_wall_radius_m, n_bins, drag_n_s_m3)
                       for gap in GAPS}
        self.sigma, self.t_c = table.sigma_n_m, table.capillary_time_s
        self.speed = np.array([curve.points[i].wall_speed_rad_s for _, i, curve in rows])
        self.t_table = np.array([self.models[gap].area_m2 * curve.points[i].tau_n_m
                                 for gap, i, curve in rows])
        self.t_se = np.array([self.models[gap].area_m2 * curve.points[i].tau_n_m_se
                              for gap, i, curve in rows])

    def si(self, x: np.ndarray) -> tuple[float, float, float]:
        """(tau_0 in N/m, K in N s^n / m, n) of capillary-unit parameters [tau_0 / sigma,
        K / (sigma t_c^n), n] (n = 1 when x has two entries)."""
        n = float(x[2]) if x.size > 2 else 1.0
        return float(x[0] * self.sigma), float(x[1] * self.sigma * self.t_c**n), n

    def torques(self, x: np.ndarray) -> np.ndarray:
        tau0, k, n = self.si(x)
        return np.array([self.models[gap].torque_n_m(w, tau0, k, guess, n)
                         for (gap, _, _), w, guess in zip(self.rows, self.speed, self.t_table,
                                                          strict=True)])

    def residual(self, x: np.ndarray) -> np.ndarray:
        return (self.torques(x) - self.t_table) / self.t_se

    def solve(self, start: np.ndarray, lower: list[float], upper: list[float]):
        return least_squares(self.residual, start, bounds=(lower, upper), method="trf",
                             x_scale="jac", diff_step=1e-6, ftol=1e-13, xtol=1e-13,
                             gtol=1e-13, max_nfev=500)


class _KnotProblem:
    """The piecewise-linear law's residuals for x = [tau_1, tau_2 - tau_1, ...] / sigma (the
    first knot's stress and the rises, all >= 0 by the bounds: the law cannot fall)."""

    def __init__(self, base: _Problem, rates_gamma_m_t_c: list[float]) -> None:
        self.base = base
        self.rate_1_s = np.array(rates_gamma_m_t_c) / base.t_c

    def stresses_n_m(self, x: np.ndarray) -> np.ndarray:
        return np.cumsum(x) * self.base.sigma

    def law(self, x: np.ndarray) -> np.ndarray:
        s = self.stresses_n_m(x)
        slope = (s[-1] - s[-2]) / (self.rate_1_s[-1] - self.rate_1_s[-2])
        return law_row(float(s[0]), float(slope), 1.0, tuple(s), tuple(self.rate_1_s))

    def torques(self, x: np.ndarray) -> np.ndarray:
        row, b = self.law(x), self.base
        return np.array([b.models[gap].torque_of_law_n_m(w, row, guess)
                         for (gap, _, _), w, guess in zip(b.rows, b.speed, b.t_table,
                                                          strict=True)])

    def residual(self, x: np.ndarray) -> np.ndarray:
        return (self.torques(x) - self.base.t_table) / self.base.t_se

    def start(self, rates_gamma_m_t_c: list[float]) -> np.ndarray:
        """The table's mean stress at each knot's rate, made to rise, as increments."""
        stress = []
        for rate in rates_gamma_m_t_c:
            at = [abs(c.points[i].tau_n_m) for _, i, c in self.base.rows
                  if math.isclose(c.points[i].rate_gamma_m_t_c, rate, rel_tol=1e-9)]
            stress.append(float(np.mean(at)) / self.base.sigma)
        rises = np.diff(stress, prepend=0.0)
        return np.maximum(rises, 10.0 * KNOT_RISE_FLOOR)


def _central_jacobian(residual, x: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """d residual / dx by central differences, the lower side kept within the bounds."""
    steps = KNOT_JAC_STEP * np.maximum(np.abs(x), 1e-6)
    columns = []
    for k, h in enumerate(steps):
        up, down = x.copy(), x.copy()
        up[k] += h
        down[k] = max(x[k] - h, lower[k])
        columns.append((residual(up) - residual(down)) / (up[k] - down[k]))
    return np.stack(columns, axis=1)


def _fit_piecewise(table: CalibrationTable, rows: list[tuple[str, int, GapCurve]],
                   n_bins: int, drag_n_s_m3: float) -> FitResult:
    rates = _knot_rates(rows)
    problem = _KnotProblem(_Problem(table, rows, n_bins, drag_n_s_m3), rates)
    n = len(rates)
    lower = np.array([0.0] + [KNOT_RISE_FLOOR] * (n - 1))
    fit = least_squares(problem.residual, problem.start(rates), bounds=(lower, [np.inf] * n),
                        method="trf", x_scale="jac", diff_step=1e-6, ftol=1e-13, xtol=1e-13,
                        gtol=1e-13, max_nfev=200 * n)
    # the march is only piecewise smooth in the knots (the rate jumps at the first knot's
    # stress; a knot's stress crossing a sub-step kinks the quadrature), so the optimiser's
    # last forward-difference Jacobian can sit on a kink: the SEs take a central difference
    # over KNOT_JAC_STEP of each parameter instead
    jac = _central_jacobian(problem.residual, fit.x, lower)
    if np.linalg.matrix_rank(jac) < n:
        raise FitError(f"the table's points cannot separate the piecewise-linear law's {n} "
                       "knot stresses")
    res = problem.residual(fit.x)
    chi2 = float(res @ res)
    dof = len(rows) - n
    cov_x = np.linalg.inv(jac.T @ jac) * (chi2 / dof if dof > 0 else 1.0)
    cumulative = np.tril(np.ones((n, n))) * problem.base.sigma
    cov = cumulative @ cov_x @ cumulative.T
    stress = problem.stresses_n_m(fit.x)
    d_slope = np.zeros(n)
    d_slope[-1], d_slope[-2] = 1.0, -1.0
    d_slope /= problem.rate_1_s[-1] - problem.rate_1_s[-2]
    row = problem.law(fit.x)
    torques = problem.torques(fit.x)
    base = problem.base
    residuals = _residuals(rows, base, torques, res)
    return FitResult(law=PIECEWISE, tau_0_n_m=float(stress[0]), consistency_n_sn_m=float(row[1]),
                     flow_index=1.0, tau_0_se_n_m=float(math.sqrt(cov[0, 0])),
                     consistency_se_n_sn_m=float(math.sqrt(max(d_slope @ cov @ d_slope, 0.0))),
                     flow_index_se=0.0, residuals=residuals, chi2=chi2, dof=dof,
                     rate_range_gamma_m_t_c=(rates[0], rates[-1]),
                     tau_0_at_bound=bool(fit.active_mask[0] != 0),
                     knot_rate_1_s=tuple(float(g) for g in problem.rate_1_s),
                     knot_stress_n_m=tuple(float(t) for t in stress),
                     knot_stress_se_n_m=tuple(float(math.sqrt(max(v, 0.0)))
                                              for v in np.diag(cov)),
                     drag_n_s_m3=drag_n_s_m3)


def _residuals(rows: list[tuple[str, int, GapCurve]], problem: _Problem, torques: np.ndarray,
               res: np.ndarray) -> tuple[PointResidual, ...]:
    return tuple(
        PointResidual(gap=gap, index=i, rate_gamma_m_t_c=curve.points[i].rate_gamma_m_t_c,
                      wall_speed_rad_s=float(w),
                      tau_table_n_m=curve.points[i].tau_n_m,
                      tau_model_n_m=float(t / problem.models[gap].area_m2),
                      residual_se=float(r),
                      residual_percent=(100.0 * float(t - tt) / float(tt) if tt != 0.0
                                        else math.nan))
        for (gap, i, curve), w, t, tt, r in zip(rows, problem.speed, torques, problem.t_table,
                                                res, strict=True))


def fit_law(table: CalibrationTable, law: str = "herschel-bulkley", n_bins: int = FIT_BINS,
            gaps: tuple[str, ...] = GAPS, drag_n_s_m3: float = 0.0) -> FitResult:
    """Fit ``law`` (one of LAWS) to both gaps' points of ``table`` (see module doc).

    Raises FitError for too few points (2 for Bingham; 3, at 3 or more rates, for
    Herschel-Bulkley; points at 2 to MAX_KNOTS rates for the piecewise-linear law), a point
    without a positive SE, or points that cannot separate the parameters.
    """
    n_params = _n_params(law)
    rows = _points(table, law, gaps)
    if law == PIECEWISE:
        return _fit_piecewise(table, rows, n_bins, drag_n_s_m3)
    problem = _Problem(table, rows, n_bins, drag_n_s_m3)
    fit = problem.solve(_start(table, rows), [0.0, ETA_FLOOR], [np.inf, np.inf])
    if law == "herschel-bulkley":
        low_n, high_n = FLOW_INDEX_BOUNDS
        fit = problem.solve(np.append(fit.x, 1.0), [0.0, ETA_FLOOR, low_n],
                            [np.inf, np.inf, high_n])
    jac = np.asarray(fit.jac, dtype=float)
    if np.linalg.matrix_rank(jac) < n_params:
        raise FitError(f"the table's points cannot separate the {law} law's {n_params} "
                       "parameters (they need different wall speeds, or two gaps)")
    res = problem.residual(fit.x)
    chi2 = float(res @ res)
    dof = len(rows) - n_params
    cov = np.linalg.inv(jac.T @ jac) * (chi2 / dof if dof > 0 else 1.0)
    se_x = np.sqrt(np.diag(cov))
    tau0, k, n = problem.si(fit.x)
    # K = x1 sigma t_c^n: its SE carries n's through t_c^n (first order, with the covariance)
    dk_dx = np.array([0.0, k / fit.x[1], k * math.log(problem.t_c)])[:n_params]
    k_se = float(math.sqrt(max(dk_dx[1:] @ cov[1:, 1:] @ dk_dx[1:], 0.0)))
    residuals = _residuals(rows, problem, problem.torques(fit.x), res)
    rates = [p.rate_gamma_m_t_c for p in residuals]
    return FitResult(law=law, tau_0_n_m=tau0, consistency_n_sn_m=k, flow_index=n,
                     tau_0_se_n_m=float(se_x[0] * problem.sigma), consistency_se_n_sn_m=k_se,
                     flow_index_se=float(se_x[2]) if n_params > 2 else 0.0,
                     residuals=residuals, chi2=chi2, dof=dof,
                     rate_range_gamma_m_t_c=(min(rates), max(rates)),
                     tau_0_at_bound=bool(fit.active_mask[0] != 0), drag_n_s_m3=drag_n_s_m3)


def fit_bingham(table: CalibrationTable, n_bins: int = FIT_BINS) -> FitResult:
    """The Bingham law's fit (:func:`fit_law` with law 'bingham')."""
    return fit_law(table, "bingham", n_bins)
