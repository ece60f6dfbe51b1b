"""The tracking's motion guess from a PIV field (protocols/analysis/imaging/guess.py).

Synthetic VectorFields of known displacement: a uniform and a linear field come back exactly
at arbitrary points between the window centres; points outside the valid vectors (beyond the
grid, or next to NaN / rejected windows) take the nearest valid vector; a field without a
valid vector guesses no motion; a field whose centres are not a grid is refused.
"""

from __future__ import annotations

import numpy as np
import pytest

from granular_raft.protocols.analysis.imaging.guess import field_guess
from granular_raft.protocols.analysis.imaging.piv import VectorField

META = {"roi": [0, 0, 256, 192], "cell_from_pixel": [[0, 3e-5, 0.03], [3e-5, 0, 0]],
        "moving_wall_radius_m": 0.03, "fixed_wall_radius_m": 0.0345}


def _field(dcol: np.ndarray, drow: np.ndarray, valid: np.ndarray | None = None) -> VectorField:
    """A 6 x 8 grid of windows 16 px apart, centres from (40, 30)."""
    col, row = np.meshgrid(np.arange(8) * 16.0 + 40, np.arange(6) * 16.0 + 30)
    dcol, drow = (np.broadcast_to(np.asarray(v, float), col.shape).copy()
                  for v in (dcol(col, row) if callable(dcol) else dcol,
                            drow(col, row) if callable(drow) else drow))
    ok = np.isfinite(dcol) & np.isfinite(drow) if valid is None else valid
    ones = np.ones(col.shape)
    return VectorField(col=col, row=row, dcol=np.where(ok, dcol, np.nan),
                       drow=np.where(ok, drow, np.nan), quality=ones, peak_ratio=2 * ones,
                       coverage=ones, valid=ok, window=32, step=16, passes=4, dt_s=0.01,
                       time_s=1.0, frame_ids=(0, 1), metadata=META)


def _linear(col: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return 0.5 + 0.02 * (col - 100) - 0.01 * row, -1.25 + 0.015 * row + 0.005 * col


POINTS = np.random.default_rng(3).uniform([41, 31], [151, 109], size=(200, 2))


def test_a_uniform_field_is_guessed_everywhere_inside_and_outside() -> None:
    guess = field_guess(_field(np.full((6, 8), 2.7), np.full((6, 8), -0.4)))
    col = np.concatenate([POINTS[:, 0], [0.0, 250.0, -30.0]])
    row = np.concatenate([POINTS[:, 1], [0.0, 190.0, 400.0]])
    dcol, drow = guess(col, row)
    np.testing.assert_allclose(dcol, 2.7, atol=1e-12)
    np.testing.assert_allclose(drow, -0.4, atol=1e-12)


def test_a_linear_field_is_exact_between_the_window_centres() -> None:
    guess = field_guess(_field(lambda c, r: _linear(c, r)[0], lambda c, r: _linear(c, r)[1]))
    dcol, drow = guess(POINTS[:, 0], POINTS[:, 1])
    want_c, want_r = _linear(POINTS[:, 0], POINTS[:, 1])
    np.testing.assert_allclose(dcol, want_c, atol=1e-9)
    np.testing.assert_allclose(drow, want_r, atol=1e-9)
    # shapes follow the query (2-D here)
    c2, r2 = guess(POINTS[:, 0].reshape(20, 10), POINTS[:, 1].reshape(20, 10))
    assert c2.shape == r2.shape == (20, 10)
    np.testing.assert_allclose(c2.ravel(), want_c, atol=1e-9)


def test_nan_and_rejected_windows_take_the_nearest_valid_vector() -> None:
    dcol = np.tile(np.arange(8.0), (6, 1))      # dcol = column index of the window
    drow = np.full((6, 8), 1.0)
    dcol[:, 6:] = np.nan                          # the last two columns: no vector
    valid = np.isfinite(dcol)
    valid[0, 0] = False                           # rejected (its numbers are not used)
    fld = _field(dcol, drow, valid)
    fld.dcol[0, 0] = 99.0
    guess = field_guess(fld)
    # at the centres of the NaN columns: the nearest valid vector is column 5's
    got_c, got_r = guess(fld.col[:, 6:].ravel(), fld.row[:, 6:].ravel())
    np.testing.assert_allclose(got_c, 5.0)
    np.testing.assert_allclose(got_r, 1.0)
    # in the rejected window: its nearest valid neighbour's vector, its 99 unused
    c00, _ = guess(np.array([fld.col[0, 0] + 3.0]), np.array([fld.row[0, 0] + 1.0]))
    assert c00[0] == 1.0
    # between four valid windows: bilinear (dcol linear in the column)
    c12, _ = guess(np.array([fld.col[0, 1] + 8.0]), np.array([fld.row[0, 1] + 4.0]))
    assert c12[0] == pytest.approx(1.5, abs=1e-12)
    assert np.all(np.isfinite(guess(POINTS[:, 0], POINTS[:, 1])[0]))


def test_a_field_with_too_few_vectors_still_guesses() -> None:
    valid = np.zeros((6, 8), bool)
    valid[2, 3] = True
    one = field_guess(_field(np.full((6, 8), 1.5), np.full((6, 8), 0.5), valid))
    c, r = one(POINTS[:, 0], POINTS[:, 1])
    np.testing.assert_allclose(c, 1.5)
    np.testing.assert_allclose(r, 0.5)
    none = field_guess(_field(np.full((6, 8), 1.5), np.full((6, 8), 0.5),
                              np.zeros((6, 8), bool)))
    c, r = none(POINTS[:, 0], POINTS[:, 1])
    assert np.all(c == 0.0) and np.all(r == 0.0)
    nan_c, _ = none(np.array([np.nan]), np.array([1.0]))
    assert np.isnan(nan_c[0])


@pytest.mark.parametrize("row", [2, 5])
def test_vectors_on_one_line_fall_back_to_the_nearest(row: int) -> None:
    valid = np.zeros((6, 8), bool)
    valid[row] = True                              # collinear: no triangulation
    dcol = np.tile(np.arange(8.0), (6, 1))
    guess = field_guess(_field(dcol, np.zeros((6, 8)), valid))
    got, _ = guess(np.array([40.0 + 16 * 3 + 2]), np.array([0.0]))
    assert got[0] == 3.0


def test_window_centres_off_a_grid_are_refused() -> None:
    fld = _field(np.zeros((6, 8)), np.zeros((6, 8)))
    fld.col[2, 3] += 0.5
    with pytest.raises(ValueError, match="regular grid"):
        field_guess(fld)
