"""The fidelity ladder's torque ramp: face value's line is the paper's reduction of a table,
and a calibrated rung's ramp gives back its table's line."""

from __future__ import annotations

import dataclasses
import math

import pytest

from granular_raft.instrument.fidelity import ramp
from granular_raft.instrument.fidelity.ramp import (
    RampError,
    compare,
    face_value_line,
    ramp_row,
)
from granular_raft.instrument.rafts.calibrated.table import (
    CalibrationPoint,
    CalibrationTable,
    GapCurve,
)
from granular_raft.instrument.scenes.load import load_scene

R, E = 0.030, 0.0045


def _curve(speeds: list[float], tau_0: float, slope: float) -> GapCurve:
    points = tuple(CalibrationPoint(0.0, s, tau_0 + slope * s, 1e-6, 0.0, 0.0, 2, 4, 1.0)
                   for s in speeds)
    return GapCurve(R, R + E, points)


def _table(inner: GapCurve, outer: GapCurve) -> CalibrationTable:
    return CalibrationTable("k", "s", 5.9e-3, 7e-4, {}, {"inner": inner, "outer": outer})


def test_face_value_line_is_the_papers_reduction_of_both_gaps_at_shared_speeds() -> None:
    """tau = sum 2 pi R^2 tau_gap / (4 pi R^2), the mean of the gaps; gamma_m = R Omega / e:
    two exact lines give tau_0 = mean of the intercepts, eta_s = mean slope e / R. A speed only
    one gap has is left out."""
    inner = _curve([0.5, 1.0, 2.0, 4.0], 2e-4, 3e-5)
    outer = _curve([0.5, 1.0, 4.0], 1e-4, 5e-5)
    line, speeds = face_value_line(_table(inner, outer), R, E)
    assert speeds.tolist() == [0.5, 1.0, 4.0]
    assert math.isclose(line.tau_0_n_m, 1.5e-4, rel_tol=1e-9)
    assert math.isclose(line.eta_s_n_s_m, 4e-5 * E / R, rel_tol=1e-9)
    assert line.tau_0_se_n_m > 0 and line.eta_s_se_n_s_m > 0
    with pytest.raises(RampError, match="fewer than 2 wall speeds"):
        face_value_line(_table(_curve([0.5, 1.0], 2e-4, 3e-5), _curve([2.0], 1e-4, 0.0)), R, E)


def test_a_calibrated_rungs_ramp_gives_back_its_tables_line() -> None:
    """The Bingham-per-gap rung of raft-dem-calibrated-0.75 through the paper's reduction:
    tau_0 within 3 % and eta_s within 5 % of its table's (the exchange with the liquid and the
    two laws' sum are what separate them); against a table 25 % stronger the comparison shows
    -20 %."""
    name = "raft-dem-calibrated-0.75"
    scene = load_scene(name)
    table = scene.raft.table
    row = ramp_row(name, table, scene.geometry["cylinder_radius_m"],
                   scene.geometry["outer_gap_m"])
    assert len(row["steps"]) == ramp.RAMP_POINTS
    speeds = [s["omega_inf_rad_s"] for s in row["steps"]]
    assert speeds == sorted(speeds)
    assert abs(row["tau_0_rel_error"]) < 0.03 and abs(row["eta_s_rel_error"]) < 0.05
    face = ramp.BinghamLine(**row["face_value"])
    stronger = dataclasses.replace(face, tau_0_n_m=1.25 * face.tau_0_n_m,
                                   eta_s_n_s_m=1.25 * face.eta_s_n_s_m)
    against = compare(stronger, ramp.BinghamLine(**row["rung"]))
    assert against["tau_0_rel_error"] == pytest.approx(
        (1 + row["tau_0_rel_error"]) / 1.25 - 1, rel=1e-9)
    assert -0.23 < against["tau_0_rel_error"] < -0.17


def test_a_step_that_never_settles_names_the_step(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ramp, "HOLD_TIMEOUT_S", 3.0)
    with pytest.raises(RampError, match=r"blank at 1 rad/s: not steady after 3 s"):
        ramp.steady_csr_torque("blank", 1.0)
