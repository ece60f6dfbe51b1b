"""Per-grain tracking (PTV): each bead of a frame pair located and its image matched.

Where the velocity varies over less than a PIV window (a DEM raft's profile localised over a
few grains next to the moving wall), a window's correlation peak is not the grains' mean
motion; tracking each grain gives v_theta(s) and T(s) at the scale of a grain instead.

- Location: trackpy's ``locate`` (band-pass, local maxima, refined centroids; BSD licence) on
  each frame, with the beads' diameter in pixels (odd, from the metadata's pixel size and the
  nominal bead diameter unless given).
- Matching (the default): each bead located in frame a is searched for in frame b, and each
  located in frame b searched for back in frame a (a bead lost one way, not located or not
  matched, is found the other way; next to the moving wall the beads lost are the fast ones,
  so one way only biases the first bin of s slow: 0.72 % of the wall speed against 0.30 %);
  a bead found both ways (mid-pair places within half a diameter) counts once. The search:
  the sum of squared differences of its neighbourhood (a patch of about two bead diameters:
  the bead and its neighbours, a texture no other place repeats) over the integer shifts within
  ``max_displacement_px`` of the guess (e.g. a PIV field), so that the search does not need
  the guess better than that: next to the moving wall a PIV window averages the wall's 3 px
  with the slower grains behind it and is up to 2.3 px off. The best shift is then refined by
  a symmetric Lucas-Kanade match of a Gaussian-weighted patch about the mid-pair position
  (frame a sampled at -d/2, frame b at +d/2, cubic splines, Gauss-Newton until the update is
  below 1e-4 px). Centroids' differences carry their pixel locking (errors that depend on each
  bead's sub-pixel place, 0.1 px rms on the camera's 4.7 px beads); matching the image itself
  does not (0.06 px rms), so the noise floor does not depend on the sub-pixel part of the
  displacement. Last, a displacement that fails the normalised median test against its
  neighbours (a false match) is dropped.
- Linking (``refine=False``, for comparison): mutual nearest neighbours between the located
  beads of the two frames within ``max_displacement_px`` of the guess; displacement = the
  centroids' difference.
- Profiles: the azimuthal velocity of every tracked bead binned in s = (r - R) / e (each
  bead at its mid-pair position: its place in frame a plus half its displacement); T(s) is
  the variance of V_theta about the local mean profile (interpolated at each bead's s, so
  that the mean shear across a bin stays out of T, as in profiles.fluctuation_profile), with
  the noise floor of rigidly moved pairs subtracted.

Assumptions: beads are bright on a darker background and about ``diameter_px`` across; a
bead seen in one frame and not in the other (out of view, hidden) is dropped, not guessed; a
bead's patch (a Gaussian weight of 0.3 bead diameters) moves rigidly over the pair, so next
to a wall that shears the raft across one bead the refined displacement is the patch's
weighted mean. The sizes below were chosen on the camera's frames of the DEM raft against
its ground truth (benchmarks/imaging_accuracy.py; docs/imaging.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .geometry import FrameGeometry, frame_geometry

BEAD_DIAMETER_M = 140e-6
"""The paper's particle diameter (arXiv 2212.03607): the default size the location looks for."""
SEPARATION_PER_DIAMETER = 0.7
"""Closest two located beads may be, in (odd pixel) diameters (d - 1 px lost 10 % of the
camera's touching beads; 0.7 d loses 1 %)."""
OUTLIER_THRESHOLD = 2.0
"""Normalised median test (Westerweel and Scarano 2005, as for PIV vectors): a displacement
further from its neighbours' median than this many times their median residual (plus
OUTLIER_EPS_PX) is a false match."""
OUTLIER_EPS_PX = 0.1
OUTLIER_NEIGHBOURS = 8
PATCH_HALF_PER_DIAMETER = 0.45
"""Half-side of the refinement patch in bead diameters (2 px for 4.7 px beads)."""
WEIGHT_SIGMA_PER_DIAMETER = 0.3
"""Gaussian weight's sigma in bead diameters: the match follows the bead, not its touching
neighbours, whose rims share its edge's light (0.4 diameters: 0.044 px rms noise but the first
bin at the moving wall 1.4 % of the wall speed slow; 0.3: 0.06 px, 0.6 %)."""
SEARCH_HALF_PER_DIAMETER = 1.1
"""Half-side of the flat patch of the integer search in bead diameters (5 px for 4.7 px)."""
SEARCH_SIGMA_PER_DIAMETER = 0.6
"""Gaussian weight of the search's squared differences, in bead diameters: the bead and its
nearest neighbours count, the far edge of the patch little (next to the moving wall the grains
a diameter away move at a different speed)."""
REFINE_ITERATIONS = 10
REFINE_TOL_PX = 1e-4
MAX_CORRECTION_PX = 1.0
"""A refined displacement that leaves the searched one by more than this is a lost match."""

Guess = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""(col, row) full-sensor px -> expected (dcol, drow) px over the pair."""


def bead_diameter_px(meta: Mapping[str, Any] | FrameGeometry,
                     diameter_m: float = BEAD_DIAMETER_M) -> int:
    """The odd number of pixels trackpy needs for beads of ``diameter_m`` in this frame: the
    bead's size rounded up to an odd integer, as trackpy advises (4.7 px -> 5; 3.5 px -> 5,
    where 3 px lost a third of the beads)."""
    size = diameter_m / frame_geometry(meta).pixel_size_m
    return max(3, 2 * int(math.ceil((size - 1.0) / 2.0 - 1e-9)) + 1)


def locate_beads(pixels: np.ndarray, diameter_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel centres (frame col, row) of the beads in one frame."""
    import trackpy

    trackpy.quiet()
    # touching beads' maxima lie closer than a diameter once blurred
    separation = max(1, int(math.floor(SEPARATION_PER_DIAMETER * int(diameter_px))))
    found = trackpy.locate(np.asarray(pixels, dtype=np.float64), int(diameter_px),
                           separation=separation, preprocess=True, characterize=False)
    return found["x"].to_numpy(), found["y"].to_numpy()


@dataclass(frozen=True)
class BeadTracks:
    """The beads tracked across one frame pair (full-sensor pixels, at the pair's mid-time)."""

    col: np.ndarray
    row: np.ndarray
    dcol: np.ndarray
    drow: np.ndarray
    dt_s: float
    time_s: float
    geometry: FrameGeometry
    found: tuple[int, int]
    """Beads located in frame a and in frame b (those tracked, one way or both: ``col.size``)."""


def search_displacements(pixels_a: np.ndarray, pixels_b: np.ndarray, i_a: np.ndarray,
                         j_a: np.ndarray, di_guess: np.ndarray, dj_guess: np.ndarray,
                         diameter_px: float, radius_px: float) -> tuple[np.ndarray, np.ndarray]:
    """The integer shift (rows, cols; px) that best maps each bead's neighbourhood in frame a
    (about its rounded position) onto frame b, searched within ``radius_px`` of the guess.

    Gaussian-weighted sum of squared differences over a square patch; one pass per candidate
    shift (a loop over the few dozen shifts, none over beads).
    """
    half = max(2, int(round(SEARCH_HALF_PER_DIAMETER * diameter_px)))
    reach = int(math.ceil(radius_px))
    h, w = np.shape(pixels_a)     # a guess beyond the frame (a wild PIV vector) is cut there
    gi0 = np.rint(np.clip(np.asarray(di_guess, dtype=float), -h, h)).astype(np.int64)
    gj0 = np.rint(np.clip(np.asarray(dj_guess, dtype=float), -w, w)).astype(np.int64)
    pad = half + reach + int(np.max(np.abs(np.concatenate([gi0, gj0, [0]])))) + 1
    a = np.pad(np.asarray(pixels_a, dtype=np.float64), pad, mode="edge")
    b = np.pad(np.asarray(pixels_b, dtype=np.float64), pad, mode="edge")
    ia = np.rint(i_a).astype(np.int64) + pad
    ja = np.rint(j_a).astype(np.int64) + pad
    off = np.arange(-half, half + 1)
    rows = ia[:, None, None] + off[None, :, None]
    cols = ja[:, None, None] + off[None, None, :]
    patch_a = a[rows, cols]
    weight = np.exp(-(off[:, None] ** 2 + off[None, :] ** 2)
                    / (2.0 * (SEARCH_SIGMA_PER_DIAMETER * diameter_px) ** 2))[None]
    best = np.full(ia.size, np.inf)
    best_i, best_j = gi0.copy(), gj0.copy()
    for ki in range(-reach, reach + 1):
        for kj in range(-reach, reach + 1):
            if ki * ki + kj * kj > radius_px * radius_px:
                continue
            si, sj = gi0 + ki, gj0 + kj
            moved = b[rows + si[:, None, None], cols + sj[:, None, None]]
            ssd = np.sum(weight * (moved - patch_a) ** 2, axis=(1, 2))
            better = ssd < best
            best = np.where(better, ssd, best)
            best_i = np.where(better, si, best_i)
            best_j = np.where(better, sj, best_j)
    return best_i.astype(float), best_j.astype(float)


def refine_displacements(pixels_a: np.ndarray, pixels_b: np.ndarray, i_mid: np.ndarray,
                         j_mid: np.ndarray, di: np.ndarray, dj: np.ndarray,
                         diameter_px: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each bead's displacement (rows di, cols dj; px) matched about its mid-pair position.

    Minimises sum w (b(x + d/2) - a(x - d/2))^2 over the patch by Gauss-Newton, every bead at
    once (arrays of (beads, patch) samples, no loop over beads). Returns (di, dj, ok): ok is
    False where the patch leaves the frame, the match is singular or it moved more than
    MAX_CORRECTION_PX from the start.
    """
    from scipy.ndimage import map_coordinates, spline_filter

    coeff_a = spline_filter(np.asarray(pixels_a, dtype=np.float64), order=3, mode="mirror")
    coeff_b = spline_filter(np.asarray(pixels_b, dtype=np.float64), order=3, mode="mirror")
    half = max(2, int(round(PATCH_HALF_PER_DIAMETER * diameter_px)))
    sigma = WEIGHT_SIGMA_PER_DIAMETER * diameter_px
    grid = np.arange(-half - 1, half + 2, dtype=np.float64)     # one more for the gradients
    gi, gj = (g.ravel() for g in np.meshgrid(grid, grid, indexing="ij"))
    side = grid.size
    inner = np.exp(-(grid[1:-1, None] ** 2 + grid[None, 1:-1] ** 2) / (2.0 * sigma**2))
    weight = inner.ravel()[None, :]
    di0, dj0 = np.asarray(di, dtype=float), np.asarray(dj, dtype=float)
    di, dj = di0.copy(), dj0.copy()
    n = di.size

    def sample(coeff: np.ndarray, sign: float) -> np.ndarray:
        rows = i_mid[:, None] + gi[None, :] + sign * 0.5 * di[:, None]
        cols = j_mid[:, None] + gj[None, :] + sign * 0.5 * dj[:, None]
        values = map_coordinates(coeff, [rows.ravel(), cols.ravel()], order=3,
                                 mode="mirror", prefilter=False)
        return values.reshape(n, side, side)

    active = np.ones(n, dtype=bool)
    for _ in range(REFINE_ITERATIONS):
        a, b = sample(coeff_a, -1.0), sample(coeff_b, +1.0)
        mean = 0.5 * (a + b)
        g_i = 0.5 * (mean[:, 2:, 1:-1] - mean[:, :-2, 1:-1]).reshape(n, -1)
        g_j = 0.5 * (mean[:, 1:-1, 2:] - mean[:, 1:-1, :-2]).reshape(n, -1)
        diff = (b - a)[:, 1:-1, 1:-1].reshape(n, -1)
        h_ii = np.sum(weight * g_i * g_i, axis=1)
        h_ij = np.sum(weight * g_i * g_j, axis=1)
        h_jj = np.sum(weight * g_j * g_j, axis=1)
        r_i = -np.sum(weight * g_i * diff, axis=1)
        r_j = -np.sum(weight * g_j * diff, axis=1)
        det = h_ii * h_jj - h_ij**2
        good = det > 1e-12 * np.maximum(h_ii * h_jj, 1e-300)
        with np.errstate(invalid="ignore", divide="ignore"):
            step_i = np.where(good, (h_jj * r_i - h_ij * r_j) / det, 0.0)
            step_j = np.where(good, (h_ii * r_j - h_ij * r_i) / det, 0.0)
        active &= good
        di = di + np.where(active, step_i, 0.0)
        dj = dj + np.where(active, step_j, 0.0)
        if np.all(np.abs(step_i[active]) < REFINE_TOL_PX) and \
                np.all(np.abs(step_j[active]) < REFINE_TOL_PX):
            break
    h, w = np.shape(pixels_a)
    reach = half + 1 + 0.5 * np.maximum(np.abs(di), np.abs(dj))
    inside = ((i_mid - reach >= 0) & (i_mid + reach <= h - 1)
              & (j_mid - reach >= 0) & (j_mid + reach <= w - 1))
    near = np.hypot(di - di0, dj - dj0) <= MAX_CORRECTION_PX
    return di, dj, active & inside & near & np.isfinite(di) & np.isfinite(dj)


def median_outliers(col: np.ndarray, row: np.ndarray, dcol: np.ndarray,
                    drow: np.ndarray) -> np.ndarray:
    """True where a displacement fails the normalised median test against its
    OUTLIER_NEIGHBOURS nearest tracked neighbours (a false match: the search's best shift
    at a neighbour's place, a bead hidden in one frame)."""
    from scipy.spatial import cKDTree

    k = min(OUTLIER_NEIGHBOURS, col.size - 1)
    if k < 3:
        return np.zeros(col.size, dtype=bool)
    _, near = cKDTree(np.column_stack([col, row])).query(np.column_stack([col, row]), k=k + 1)
    near = near[:, 1:]                       # the bead itself is its own nearest
    mc, mr = np.median(dcol[near], axis=1), np.median(drow[near], axis=1)
    spread = np.median(np.hypot(dcol[near] - mc[:, None], drow[near] - mr[:, None]), axis=1)
    return np.hypot(dcol - mc, drow - mr) > OUTLIER_THRESHOLD * (spread + OUTLIER_EPS_PX)


def track_pair(pixels_a: np.ndarray, pixels_b: np.ndarray, meta_a: Mapping[str, Any],
               meta_b: Mapping[str, Any], diameter_px: int | None = None,
               max_displacement_px: float = 3.0, guess: Guess | None = None,
               refine: bool = True) -> BeadTracks:
    """The beads of frame a and their displacements to frame b (module doc).

    ``max_displacement_px``: how far the true displacement may lie from the guess (no
    motion without one). ``refine``: match each bead's image (search_displacements, then
    refine_displacements); False links located centroids instead.
    """
    geom = frame_geometry(meta_a)
    if frame_geometry(meta_b) != geom:
        raise ValueError("the two frames of a pair must share their geometry (ROI, mapping)")
    dt = float(meta_b["sim_time_s"]) - float(meta_a["sim_time_s"])
    if not dt > 0.0:
        raise ValueError(f"frame b must follow frame a; got dt = {dt} s")
    if not (math.isfinite(max_displacement_px) and max_displacement_px > 0.0):
        raise ValueError(f"max_displacement_px must be a positive number of pixels; got "
                         f"{max_displacement_px}")
    size = bead_diameter_px(geom) if diameter_px is None else int(diameter_px)
    ja, ia = locate_beads(pixels_a, size)
    jb, ib = locate_beads(pixels_b, size)
    ca, ra = geom.frame_to_sensor(ia, ja)
    cb, rb = geom.frame_to_sensor(ib, jb)
    ca, ra, cb, rb = (np.asarray(v, dtype=float) for v in (ca, ra, cb, rb))
    found = (int(ca.size), int(cb.size))
    time_s = float(meta_a["sim_time_s"]) + dt / 2
    if not (ca.size and cb.size):
        empty = np.zeros(0)
        return BeadTracks(empty, empty, empty, empty, dt, time_s, geom, found)
    shift_c, shift_r = (np.zeros_like(ca), np.zeros_like(ra)) if guess is None else guess(ca, ra)
    shift_c, shift_r = np.nan_to_num(shift_c), np.nan_to_num(shift_r)
    if not refine:
        col, row, dcol, drow = _link(ca, ra, cb, rb, shift_c, shift_r, max_displacement_px)
        return BeadTracks(col, row, dcol, drow, dt, time_s, geom, found)
    bead_px = BEAD_DIAMETER_M / geom.pixel_size_m if diameter_px is None else float(diameter_px)
    forward = _match(pixels_a, pixels_b, ia, ja, shift_r, shift_c, bead_px, max_displacement_px)
    back_c, back_r = guess(cb, rb) if guess is not None else (np.zeros_like(cb), np.zeros_like(rb))
    back = _match(pixels_b, pixels_a, ib, jb, -np.nan_to_num(back_r), -np.nan_to_num(back_c),
                  bead_px, max_displacement_px)
    i_mid, j_mid, di, dj = _merge(forward, (back[0], back[1], -back[2], -back[3]),
                                  0.5 * bead_px)
    col, row = (np.asarray(v, dtype=float) for v in geom.frame_to_sensor(i_mid, j_mid))
    keep = ~median_outliers(col, row, dj, di)
    return BeadTracks(col=col[keep], row=row[keep], dcol=dj[keep], drow=di[keep], dt_s=dt,
                      time_s=time_s, geometry=geom, found=found)


Matches = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(row, col) of the beads at mid-pair and their displacements (rows, cols), frame px."""


def _match(pixels_from: np.ndarray, pixels_to: np.ndarray, i: np.ndarray, j: np.ndarray,
           guess_i: np.ndarray, guess_j: np.ndarray, bead_px: float,
           radius_px: float) -> Matches:
    """The beads located at (i, j) of one frame found in the other: search, then refine; each
    at its located place plus half its displacement."""
    i, j = np.asarray(i, dtype=float), np.asarray(j, dtype=float)
    di, dj = search_displacements(pixels_from, pixels_to, i, j, guess_i, guess_j, bead_px,
                                  radius_px)
    di, dj, ok = refine_displacements(pixels_from, pixels_to, i + di / 2, j + dj / 2, di, dj,
                                      bead_px)
    return (i + di / 2)[ok], (j + dj / 2)[ok], di[ok], dj[ok]


def _merge(forward: Matches, backward: Matches, same_px: float) -> Matches:
    """The forward matches and those backward ones (already turned a -> b) that are not the
    same bead again (mid-pair places within ``same_px``)."""
    if not (forward[0].size and backward[0].size):
        return forward if forward[0].size else backward
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(np.column_stack(forward[:2])).query(np.column_stack(backward[:2]))
    new = dist > same_px
    return tuple(np.concatenate([f, b[new]]) for f, b in zip(forward, backward, strict=True))


def _link(ca: np.ndarray, ra: np.ndarray, cb: np.ndarray, rb: np.ndarray, shift_c: np.ndarray,
          shift_r: np.ndarray, max_displacement_px: float) -> tuple[np.ndarray, ...]:
    """(col, row, dcol, drow) of the mutual nearest neighbours (full-sensor px) of the
    located beads of a (moved by the guess) and b, within ``max_displacement_px``."""
    from scipy.spatial import cKDTree

    moved = np.column_stack([ca + shift_c, ra + shift_r])
    dist, to_b = cKDTree(np.column_stack([cb, rb])).query(moved,
                                                          distance_upper_bound=max_displacement_px)
    near = np.isfinite(dist)
    back = cKDTree(moved).query(np.column_stack([cb, rb])[to_b[near]])[1]
    mutual = back == np.flatnonzero(near)
    a_idx, b_idx = np.flatnonzero(near)[mutual], to_b[near][mutual]
    dcol, drow = cb[b_idx] - ca[a_idx], rb[b_idx] - ra[a_idx]
    return ca[a_idx] + dcol / 2, ra[a_idx] + drow / 2, dcol, drow


@dataclass(frozen=True)
class BeadProfile:
    """v_theta(s) and T(s) from tracked beads (m/s, m^2/s^2), per bin of s."""

    s_edges: np.ndarray
    s: np.ndarray
    counts: np.ndarray
    v_theta_m_s: np.ndarray
    v_theta_se_m_s: np.ndarray
    t_m2_s2: np.ndarray
    """T with the noise floor subtracted (negative where the motion is below the noise)."""
    raw_m2_s2: np.ndarray
    noise_m2_s2: np.ndarray


def _azimuthal(tracks: Sequence[BeadTracks]) -> tuple[np.ndarray, np.ndarray]:
    """(s, V_theta in m/s) of every tracked bead of every pair."""
    s_all, v_all = [], []
    for t in tracks:
        _, _, s = t.geometry.polar(t.col, t.row)
        _, v_theta = t.geometry.polar_components(t.col, t.row, t.dcol, t.drow)
        s_all.append(s)
        v_all.append(v_theta / t.dt_s)
    if not s_all:
        raise ValueError("no frame pairs")
    return np.concatenate(s_all), np.concatenate(v_all)


def _local_mean(s: np.ndarray, v: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The mean profile at each bead's s: bin means on bins four times finer, interpolated."""
    fine = np.linspace(edges[0], edges[-1], 4 * (edges.size - 1) + 1)
    b = np.clip(np.digitize(s, fine) - 1, 0, fine.size - 2)
    n = np.bincount(b, minlength=fine.size - 1)
    total = np.bincount(b, v, minlength=fine.size - 1)
    centres = 0.5 * (fine[:-1] + fine[1:])
    have = n > 0
    return np.interp(s, centres[have], total[have] / n[have])


def bead_noise_variance(rigid_tracks: Sequence[BeadTracks]) -> float:
    """The tracking noise (m^2): variance of the azimuthal displacement about a rigid turn.

    ``rigid_tracks``: pairs of a raft at rest or turned rigidly about the axis. Each pair's
    turn is fitted (d_theta = alpha r, least squares) and the residuals' variance pooled.
    With the image match (the default) a raft at rest and one that moves give the same floor
    (tests/test_imaging_ptv.py); the centroids' linking (``refine=False``) needs a turn of a
    fraction of a pixel: at rest its pixel-locking errors cancel and the floor comes out low.
    """
    residuals = []
    for t in rigid_tracks:
        r, _, _ = t.geometry.polar(t.col, t.row)
        _, d_theta = t.geometry.polar_components(t.col, t.row, t.dcol, t.drow)
        if r.size:
            alpha = float(np.dot(d_theta, r) / np.dot(r, r))
            residuals.append(d_theta - alpha * r)
    values = np.concatenate(residuals) if residuals else np.zeros(0)
    if values.size < 2:
        raise ValueError("the noise floor needs pairs with tracked beads")
    return float(np.sum(values**2) / (values.size - len(residuals)))


def bead_profile(tracks: Sequence[BeadTracks], s_edges: np.ndarray | None = None,
                 noise_m2: float = 0.0) -> BeadProfile:
    """v_theta(s) with its standard error, and T(s) about the local mean profile.

    ``noise_m2``: the tracking noise of the displacement (bead_noise_variance), converted to
    (m/s)^2 with these pairs' time differences and subtracted from T.
    """
    edges = np.linspace(0.0, 1.0, 11) if s_edges is None else np.asarray(s_edges, float)
    s, v = _azimuthal(tracks)
    keep = (s >= edges[0]) & (s < edges[-1])
    s, v = s[keep], v[keep]
    b = np.digitize(s, edges) - 1
    n_bins = edges.size - 1
    counts = np.bincount(b, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(b, v, n_bins) / counts
        s_mean = np.bincount(b, s, n_bins) / counts
        square = np.bincount(b, v * v, n_bins) / counts
        spread = np.sqrt(np.maximum(square - mean**2, 0.0) * counts / np.maximum(counts - 1, 1))
        se = spread / np.sqrt(counts)
        dev = v - _local_mean(s, v, edges) if s.size else v
        raw = np.bincount(b, dev * dev, n_bins) / np.maximum(counts - 1, 1)
    noise = noise_m2 * float(np.mean([1.0 / t.dt_s**2 for t in tracks]))
    raw = np.where(counts > 1, raw, np.nan)
    return BeadProfile(s_edges=edges, s=s_mean, counts=counts, v_theta_m_s=mean,
                       v_theta_se_m_s=se, t_m2_s2=raw - noise, raw_m2_s2=raw,
                       noise_m2_s2=np.full(n_bins, noise))
