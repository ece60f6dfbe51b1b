"""A pair's PIV field as the motion guess of per-grain tracking (ptv.track_pair's ``guess``).

Tracking searches each bead of frame A in frame B within ``max_displacement_px`` (3 px) of
the expected motion. The acquisitions move the raft at the moving wall by ``target_px`` (3 px)
per pair, more than half a bead (4.7 px), so the search starts from the PIV field of the same
pair: its
valid vectors interpolated bilinearly on the field's grid of window centres (scipy's
RegularGridInterpolator: exact for a linear field), the nearest valid vector where a point
lies outside the grid or next to a window without a valid vector (beads in windows cut by a
wall, rejected vectors). Positions and displacements are full-sensor pixels.

The grid's interpolation is plain arithmetic on purpose: scipy's scattered (Delaunay) linear
interpolation computes a small LAPACK factorisation per triangle, and with a multi-threaded
OpenBLAS on a busy machine that took up to 2 s per pair instead of 1 ms.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import NearestNDInterpolator, RegularGridInterpolator

from .piv import VectorField
from .ptv import Guess


def _axes(field: VectorField) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols): the 1-D axes of the field's grid of window centres."""
    col = np.asarray(field.col, dtype=float)
    row = np.asarray(field.row, dtype=float)
    cols, rows = col[0, :], row[:, 0]
    if not (np.array_equal(col, np.broadcast_to(cols, col.shape))
            and np.array_equal(row, np.broadcast_to(rows[:, None], row.shape))
            and np.all(np.diff(cols) > 0) and np.all(np.diff(rows) > 0)):
        raise ValueError("a VectorField's window centres must form a regular grid")
    return rows, cols


def field_guess(field: VectorField) -> Guess:
    """(col, row) -> (dcol, drow) px of the field's valid vectors, interpolated.

    Bilinear between the window centres where the four around a point are valid, the nearest
    valid vector elsewhere (off the grid, next to NaN or rejected windows); a field without a
    valid vector guesses no motion. Non-finite query points give NaN.
    """
    rows, cols = _axes(field)
    dcol = np.asarray(field.dcol, dtype=float)
    drow = np.asarray(field.drow, dtype=float)
    ok = np.asarray(field.valid, dtype=bool) & np.isfinite(dcol) & np.isfinite(drow)
    values = np.where(ok[..., None], np.stack([dcol, drow], axis=-1), np.nan)
    grid = (RegularGridInterpolator((rows, cols), values, method="linear", bounds_error=False,
                                    fill_value=np.nan)
            if rows.size >= 2 and cols.size >= 2 else None)
    nearest = (NearestNDInterpolator(np.column_stack([field.col[ok], field.row[ok]]),
                                     values[ok]) if ok.any() else None)

    def guess(col: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, r = np.broadcast_arrays(np.asarray(col, dtype=float), np.asarray(row, dtype=float))
        query = np.column_stack([c.ravel(), r.ravel()])
        finite = np.isfinite(query).all(axis=1)
        out = np.full((len(query), 2), np.nan)
        if nearest is None:
            out[finite] = 0.0
        else:
            if grid is not None:
                out[finite] = grid(query[finite][:, ::-1])      # (row, col) order
            missing = finite & ~np.isfinite(out).all(axis=1)
            if missing.any():
                out[missing] = nearest(query[missing])
        return out[:, 0].reshape(c.shape), out[:, 1].reshape(c.shape)

    return guess
