"""The Bingham raft's shooting solver against the exact Couette solution (protocols)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granular_raft.instrument.rafts.bingham.exact import gap_torque_n_m
from granular_raft.instrument.rafts.bingham.solve import (
    law_row,
    march_tables,
    solve_gap,
    uniform_faces,
)

R, E = 0.030, 0.0045
TAU0, ETA = 1e-4, 4e-4


def solve(omega: float, r_moving: float, r_fixed: float, n: int,
          conductance: np.ndarray | None = None, omega_liquid: np.ndarray | None = None,
          ) -> tuple[float, np.ndarray, np.ndarray]:
    centres, inv_area, len_over_r = march_tables(uniform_faces(r_moving, r_fixed, n))
    g = np.zeros(n) if conductance is None else conductance
    wl = np.zeros(n) if omega_liquid is None else omega_liquid
    out, info = np.zeros(n), np.zeros(2)
    torque = solve_gap(omega, inv_area, len_over_r, law_row(TAU0, ETA), g, wl, out, 0.0, info)
    return torque, out, info


@pytest.mark.parametrize("gap", ["outer", "inner"])
@pytest.mark.parametrize("omega", [1e-3, 0.1, 1.0])
def test_wall_torque_matches_the_exact_solution(gap: str, omega: float) -> None:
    r_fixed = R + E if gap == "outer" else R - E
    torque, _, _ = solve(omega, R, r_fixed, 32)
    exact = gap_torque_n_m(omega, min(R, r_fixed), max(R, r_fixed), TAU0, ETA)
    assert torque == pytest.approx(exact, rel=2e-5)


def test_error_falls_with_resolution() -> None:
    exact = gap_torque_n_m(0.01, R, R + E, TAU0, ETA)
    errors = [abs(solve(0.01, R, R + E, n)[0] / exact - 1) for n in (8, 32, 128)]
    assert errors[0] > errors[1] > errors[2]


def test_low_speed_outer_gap_forms_a_plug_at_rest() -> None:
    torque, omega_bins, _ = solve(1e-4, R, R + E, 64)
    r_yield = math.sqrt(torque / (2 * math.pi * TAU0))
    assert R < r_yield < R + E
    centres = np.linspace(R, R + E, 65)
    centres = 0.5 * (centres[1:] + centres[:-1])
    assert np.all(np.abs(omega_bins[centres > r_yield + E / 64]) < 1e-12)
    assert np.all(omega_bins[centres < r_yield - E / 64] > 0)


def test_sensitivity_is_the_slope_of_the_torque() -> None:
    _, _, info = solve(0.1, R, R + E, 32)
    slope = (gap_torque_n_m(0.1001, R, R + E, TAU0, ETA)
             - gap_torque_n_m(0.0999, R, R + E, TAU0, ETA)) / 2e-4
    assert info[0] == pytest.approx(slope, rel=2e-2)


def test_a_faster_liquid_underneath_pulls_the_raft_forward() -> None:
    n = 32
    conductance = np.full(n, 1e-6)
    dry, _, _ = solve(0.05, R, R + E, n)
    pulled, _, _ = solve(0.05, R, R + E, n, conductance, np.full(n, 0.05))
    assert pulled < dry  # the liquid does part of the work: the wall needs less torque
