"""The piecewise-linear law of the calibrated raft: its march, its fit and its plateau.

Synthetic tables as in test_raft_calibrated.py: each point's stress is a known law's exact
march across its gap without liquid, so the fit has a known answer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from granular_raft.instrument.rafts.bingham.solve import law_row
from granular_raft.instrument.rafts.calibrated.fit import FitError, GapModel, fit_law
from granular_raft.instrument.rafts.calibrated.table import (
    CalibrationPoint,
    CalibrationTable,
    GapCurve,
)

SIGMA_N_M = 5.9e-3
T_C_S = 6.99e-4
CYLINDER_M, GAP_M = 0.030, 0.0045
RADII = {"inner": (CYLINDER_M, CYLINDER_M - GAP_M), "outer": (CYLINDER_M, CYLINDER_M + GAP_M)}
RATES = (1e-3, 3e-3, 1e-2, 3e-2)
"""gamma_m t_c of the synthetic tables (the knots' rates)."""
# a DEM-like curve (raft-dem-0.76's outer gap, in sigma): flat below 3e-3, then a Bingham rise
KNOT_STRESS_OVER_SIGMA = (0.0480, 0.0560, 0.0720, 0.1180)


def knot_law(stress_over_sigma=KNOT_STRESS_OVER_SIGMA, rates=RATES) -> np.ndarray:
    stress = tuple(s * SIGMA_N_M for s in stress_over_sigma)
    rate = tuple(r / T_C_S for r in rates)
    slope = (stress[-1] - stress[-2]) / (rate[-1] - rate[-2])
    return law_row(stress[0], slope, 1.0, stress, rate)


def wall_speed(gap: str, rate: float) -> float:
    r_moving, r_fixed = RADII[gap]
    return rate * abs(r_fixed - r_moving) / (T_C_S * r_moving)


def table_of(law: np.ndarray, rates=RATES, rel_se: float = 0.02) -> CalibrationTable:
    """Both gaps at ``rates``, each point the march of ``law`` (stress at the moving wall)."""
    gaps = {}
    for gap, (r_moving, r_fixed) in RADII.items():
        model = GapModel(r_moving, r_fixed)
        points = []
        for rate in rates:
            omega = wall_speed(gap, rate)
            tau = model.torque_of_law_n_m(omega, law) / model.area_m2
            points.append(CalibrationPoint(rate, omega, tau, rel_se * tau, 0.1, 0.01, 2, 8,
                                           1.0))
        gaps[gap] = GapCurve(r_moving, r_fixed, tuple(points))
    return CalibrationTable(key="k", scene="synthetic", sigma_n_m=SIGMA_N_M,
                            capillary_time_s=T_C_S, run={"seeds": 2}, gaps=gaps)


def test_inside_one_segment_the_march_is_the_analytic_couette_of_its_line() -> None:
    """Where every stress of a fully yielded gap lies on one segment, tau = a + b gamma_dot
    with a = tau_k - b gamma_k (negative here): Omega = (T / (4 pi b)) (1/R1^2 - 1/R2^2) -
    (a / b) ln(R2 / R1), R1 < R2."""
    stress = (0.010 * SIGMA_N_M, 0.012 * SIGMA_N_M, 10.0 * SIGMA_N_M)
    rate = (1.0, 2.0, 100.0)
    law = law_row(stress[0], 1.0, 1.0, stress, rate)
    b = (stress[2] - stress[1]) / (rate[2] - rate[1])
    a = stress[1] - b * rate[1]
    r1, r2 = RADII["outer"]
    omega = 20.0
    torque = 4 * math.pi * (b * omega + a * math.log(r2 / r1)) / (1 / r1**2 - 1 / r2**2)
    assert a < 0 and stress[1] < torque / (2 * math.pi * r2**2)  # all on the last segment
    assert GapModel(r1, r2).torque_of_law_n_m(omega, law) == pytest.approx(torque, rel=1e-6)


def test_fit_recovers_each_gaps_knots_and_holds_every_point() -> None:
    """The march is only piecewise smooth in the knots (the rate jump at the first one), so
    the optimiser stops near, not at, the knots (within 0.3 % here; the inner gap, whose
    stress rises towards its fixed wall, is the harder one): every point is still held
    within 0.01 of its SE."""
    law = knot_law()
    table = table_of(law)
    for gap in ("inner", "outer"):
        fit = fit_law(table, "piecewise-linear", gaps=(gap,))
        assert fit.knot_stress_n_m == pytest.approx(
            [s * SIGMA_N_M for s in KNOT_STRESS_OVER_SIGMA], rel=3e-3)
        assert fit.knot_rate_1_s == pytest.approx([r / T_C_S for r in RATES], rel=1e-12)
        assert fit.dof == 0 and max(abs(p.residual_se) for p in fit.residuals) < 0.01
        assert fit.tau_0_n_m == fit.knot_stress_n_m[0]
        # SEs from the table's 2 %: a few per cent of each knot, not a degenerate blow-up
        assert all(0.005 < se / t < 0.2 for se, t in zip(fit.knot_stress_se_n_m,
                                                          fit.knot_stress_n_m, strict=True))
        assert "piecewise-linear law through 4 knots" in fit.describe()
        # the fit's law is the table's law: the same torque at a speed between the knots
        speed = wall_speed(gap, 5e-3)
        model = GapModel(*RADII[gap])
        assert model.torque_of_law_n_m(speed, fit.row()) == pytest.approx(
            model.torque_of_law_n_m(speed, law), rel=1e-3)


def test_a_bingham_line_misses_a_plateau_the_piecewise_law_holds() -> None:
    """The outer gap's wall stresses of raft-dem-0.76 at face value (tau / sigma at gamma_m
    t_c 1e-3 to 3e-2: a plateau below 3e-3, then a rise; docs/fidelity.md), SE 2 %."""
    measured = {1e-3: 0.0502, 3e-3: 0.0651, 1e-2: 0.0820, 3e-2: 0.1293}
    r_moving, r_fixed = RADII["outer"]
    points = tuple(CalibrationPoint(rate, wall_speed("outer", rate), tau * SIGMA_N_M,
                                    0.02 * tau * SIGMA_N_M, 0.03, 0.003, 2, 8, 1.0)
                   for rate, tau in measured.items())
    table = table_of(knot_law())
    table = CalibrationTable("k", "synthetic", SIGMA_N_M, T_C_S, {"seeds": 2},
                             {**table.gaps, "outer": GapCurve(r_moving, r_fixed, points)})
    line = fit_law(table, "bingham", gaps=("outer",))
    assert line.reduced_chi2 > 10 and line.residuals[0].residual_percent > 5.0
    knots = fit_law(table, "piecewise-linear", gaps=("outer",))
    assert max(abs(p.residual_se) for p in knots.residuals) < 0.01


def test_below_the_lowest_rate_the_wall_stress_stays_on_the_first_knot() -> None:
    """Rigid below tau_1, flowing at gamma_1 or faster above: as the wall slows below the
    first knot's speed the yielded layer thins and the wall stress falls to tau_1, no lower
    (the outer gap's stress is largest at the moving wall, so T -> 2 pi R^2 tau_1)."""
    law = knot_law()
    model = GapModel(*RADII["outer"])
    first = KNOT_STRESS_OVER_SIGMA[0] * SIGMA_N_M
    stresses = [model.torque_of_law_n_m(wall_speed("outer", rate), law) / model.area_m2
                for rate in (1e-3, 3e-4, 1e-4, 1e-5)]
    assert all(b < a for a, b in zip(stresses, stresses[1:], strict=False))
    assert first < stresses[-1] < first * (1 + 1e-2)
    assert stresses[0] < KNOT_STRESS_OVER_SIGMA[1] * SIGMA_N_M


def test_knots_must_rise_and_the_fit_needs_two_rates() -> None:
    with pytest.raises(ValueError, match="knots must rise in stress"):
        law_row(1e-4, 1.0, 1.0, (1e-4, 1e-4), (1.0, 2.0))
    with pytest.raises(ValueError, match="in rate"):
        law_row(1e-4, 1.0, 1.0, (1e-4, 2e-4), (2.0, 1.0))
    with pytest.raises(ValueError, match="2 to 12 knots"):
        law_row(1e-4, 1.0, 1.0, (1e-4,), (1.0,))
    with pytest.raises(FitError, match="2 to 12 rates; the table has 1.*'bingham'"):
        fit_law(table_of(knot_law(), rates=(1e-2,)), "piecewise-linear")


def test_noisy_points_that_fall_with_rate_give_a_rising_law() -> None:
    """A table whose stress falls between two rates (noise) is held as closely as a law that
    cannot fall allows: the rise there sits at its floor, the other points are held."""
    stress = [s * SIGMA_N_M for s in KNOT_STRESS_OVER_SIGMA]
    table = table_of(knot_law())
    points = list(table.gaps["outer"].points)
    points[1] = CalibrationPoint(points[1].rate_gamma_m_t_c, points[1].wall_speed_rad_s,
                                 points[0].tau_n_m * 0.99, points[1].tau_n_m_se, 0.1, 0.01, 2,
                                 8, 1.0)
    bad = CalibrationTable("k", "synthetic", SIGMA_N_M, T_C_S, {"seeds": 2},
                           {**table.gaps, "outer": GapCurve(*RADII["outer"], tuple(points))})
    fit = fit_law(bad, "piecewise-linear", gaps=("outer",))
    assert np.all(np.diff(fit.knot_stress_n_m) > 0)
    assert fit.knot_stress_n_m[3] == pytest.approx(stress[3], rel=0.02)
    assert abs(fit.residuals[3].residual_percent) < 0.5


def test_the_fits_march_with_the_disks_drag_recovers_a_law_marched_with_it() -> None:
    """drag: dem fits the law with the disks' drag towards the tables' Couette flow in the
    march; a table made that way gives its law back, and the drag's share is not the law's
    (the same points fitted without drag give another law)."""
    drag = 57.0  # N s/m^3, the built-in scenes' disks at phi = 0.75
    tau_0, eta = 0.04 * SIGMA_N_M, 2.0 * SIGMA_N_M * T_C_S
    gaps = {}
    for gap, (r_moving, r_fixed) in RADII.items():
        model = GapModel(r_moving, r_fixed, drag_n_s_m3=drag)
        assert np.all(model.conductance > 0) and model.couette_per_wall_speed[0] < 1.0
        points = []
        for rate in RATES:
            omega = wall_speed(gap, rate)
            tau = model.torque_n_m(omega, tau_0, eta) / model.area_m2
            points.append(CalibrationPoint(rate, omega, tau, 0.02 * tau, 0.1, 0.01, 2, 8, 1.0))
        gaps[gap] = GapCurve(r_moving, r_fixed, tuple(points))
    table = CalibrationTable("k", "synthetic", SIGMA_N_M, T_C_S, {"seeds": 2}, gaps)
    fit = fit_law(table, "bingham", drag_n_s_m3=drag)
    assert (fit.tau_0_n_m, fit.eta_s_n_s_m) == pytest.approx((tau_0, eta), rel=1e-5)
    assert fit.chi2 < 1e-8 and "with the disks' drag 57 N s/m^3" in fit.describe()
    without = fit_law(table, "bingham")
    assert without.reduced_chi2 > 20  # without the drag one local law misses the two gaps
