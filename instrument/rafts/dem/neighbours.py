"""Verlet neighbour list with a skin, built from a periodic polar cell grid.

A build (1) puts every disk that crossed the seam back into [0, Theta), rotating its
position, velocity and acceleration, and places the moving wall exactly at its accumulated
angle; (2) bins all particles into (r, theta) cells by a stable counting sort; (3) lists for
each mobile disk i the partners j > i within (R_i + R_j)(1 + lambda) + skin (lambda the
widest range of the forces switched on: capillary, lubrication), scanning the
nine surrounding cells in a fixed order; a partner in a cell across the seam is recorded with
shift +-1, meaning its image rotated by +-Theta; (4) carries the spring history of pairs that
survive over to the new list; (5) builds the reverse list (pairs by partner) used to gather
forces without races. The list order depends only on positions, never on thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granular_raft.instrument.rafts.dem.contact import contact_coeffs, reach_factor
from granular_raft.instrument.rafts.dem.layout import (
    ERR_CAPACITY,
    ERR_NONFINITE,
    GRID_DR,
    GRID_DT,
    GRID_NR,
    GRID_NT,
    GRID_R0,
    OK,
    RAD,
    SECTOR,
    SKIN,
    VX,
    VY,
    W,
    X,
    Y,
)

TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy", inline="always")
def _rot(x, y, c, s):
    return c * x - s * y, s * x + c * y


@njit(cache=True, error_model="numpy", nogil=True)
def wrap_mobile(P, A, n_mobile, sector, cos_s, sin_s):
    """Bring disks that left [0, Theta) back through the seam; returns non-finite count."""
    return wrap_mobile_range(P, A, 0, n_mobile, sector, cos_s, sin_s)


@njit(cache=True, error_model="numpy", nogil=True)
def wrap_mobile_range(P, A, i0, i1, sector, cos_s, sin_s):
    """wrap_mobile for the disks i0:i1 (a team thread's share of a build)."""
    bad = 0
    for i in range(i0, i1):
        x = P[i, X]
        y = P[i, Y]
        if not (math.isfinite(x) and math.isfinite(y)):
            bad += 1
            continue
        th = math.atan2(y, x)
        if th < 0.0:
            th += TWO_PI
        if th >= sector:
            sgn = -1.0 if th - sector < TWO_PI - th else 1.0
            c = cos_s
            s = sgn * sin_s
            P[i, X], P[i, Y] = _rot(x, y, c, s)
            P[i, VX], P[i, VY] = _rot(P[i, VX], P[i, VY], c, s)
            A[i, 0], A[i, 1] = _rot(A[i, 0], A[i, 1], c, s)
    return bad


@njit(cache=True, error_model="numpy", nogil=True)
def place_moving_wall(P, n_mobile, wall_r, wall_th0, phi, omega, sector):
    """Moving glued disks at their exact angle theta0 + phi (mod Theta), turning at omega."""
    for m in range(wall_r.size):
        _place_wall_disk(P, n_mobile + m, wall_r[m], wall_th0[m], phi, omega, sector)


@njit(cache=True, error_model="numpy", nogil=True)
def place_idle_moving_wall(P, n_mobile, wall_r, wall_th0, phi, omega, sector, rstart):
    """place_moving_wall for the moving glued disks without listed pairs only.

    The integrator skips glued particles without pairs (kernels.serial_runs); this brings
    those of the moving wall to the wall's angle at the end of a run, so that snapshots are
    exact. The others are turned step by step and left untouched.
    """
    for m in range(wall_r.size):
        i = n_mobile + m
        if rstart[i + 1] == rstart[i]:
            _place_wall_disk(P, i, wall_r[m], wall_th0[m], phi, omega, sector)


@njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _place_wall_disk(P, i, r, th0, phi, omega, sector):
    th = th0 + phi
    th -= sector * math.floor(th / sector)
    x = r * math.cos(th)
    y = r * math.sin(th)
    P[i, X] = x
    P[i, Y] = y
    P[i, VX] = -omega * y
    P[i, VY] = omega * x
    P[i, W] = omega


@njit(cache=True, error_model="numpy", nogil=True)
def bin_cells(P, prm, lists):
    """Stable counting sort of all particles into the polar grid."""
    cell_of = lists.cell_of
    cell_start = lists.cell_start
    cell_list = lists.cell_list
    n = P.shape[0]
    nr = int(prm[GRID_NR])
    nt = int(prm[GRID_NT])
    r0 = prm[GRID_R0]
    dr = prm[GRID_DR]
    dth = prm[GRID_DT]
    cell_start[:] = 0
    for i in range(n):
        x = P[i, X]
        y = P[i, Y]
        r = math.sqrt(x * x + y * y)
        th = math.atan2(y, x)
        if th < 0.0:
            th += TWO_PI
        ir = int((r - r0) / dr)
        ir = min(max(ir, 0), nr - 1)
        it = int(th / dth)
        it = min(max(it, 0), nt - 1)
        c = ir * nt + it
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(nr * nt):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    for i in range(n):
        c = cell_of[i]
        cell_list[fill[c]] = i
        fill[c] += 1


@njit(cache=True, error_model="numpy", nogil=True)
def find_pairs(P, params, lists):
    """Candidate partners of each mobile disk into (tmp_j, tmp_s); returns overflow count."""
    return find_pairs_range(P, 0, params.n_mobile, params, lists)


@njit(cache=True, error_model="numpy", nogil=True)
def find_pairs_range(P, i0, i1, params, lists):
    """find_pairs for the disks i0:i1: each disk's candidates depend on positions only."""
    prm = params.prm
    cos_s = params.cos_s
    sin_s = params.sin_s
    cell_of = lists.cell_of
    cell_start = lists.cell_start
    cell_list = lists.cell_list
    tmp_j = lists.tmp_j
    tmp_s = lists.tmp_s
    tmp_n = lists.tmp_n
    nr = int(prm[GRID_NR])
    nt = int(prm[GRID_NT])
    grow = reach_factor(contact_coeffs(prm), params.lub)
    skin = prm[SKIN]
    cap = tmp_j.shape[1]
    over = 0
    for i in range(i0, i1):
        c = cell_of[i]
        ir = c // nt
        it = c - ir * nt
        xi = P[i, X]
        yi = P[i, Y]
        ri = P[i, RAD]
        n = 0
        for dr in range(-1, 2):
            jr = ir + dr
            if jr < 0 or jr >= nr:
                continue
            for dth in range(-1, 2):
                jt = it + dth
                s = 0
                if jt < 0:
                    jt += nt
                    s = -1
                elif jt >= nt:
                    jt -= nt
                    s = 1
                cc = jr * nt + jt
                for q in range(cell_start[cc], cell_start[cc + 1]):
                    j = cell_list[q]
                    if j <= i:
                        continue
                    xj = P[j, X]
                    yj = P[j, Y]
                    if s != 0:
                        xj, yj = _rot(xj, yj, cos_s, s * sin_s)
                    dx = xj - xi
                    dy = yj - yi
                    reach = (ri + P[j, RAD]) * grow + skin
                    if dx * dx + dy * dy < reach * reach:
                        if n < cap:
                            tmp_j[i, n] = j
                            tmp_s[i, n] = s
                        n += 1
        if n > cap:
            over += 1
        tmp_n[i] = n
    return over


@njit(cache=True, error_model="numpy", nogil=True)
def fill_pairs_range(i0, i1, lists):
    """The listed pairs of the disks i0:i1 from their candidates (start already set), each
    with the spring history of the same pair in the old list (zero for a new pair)."""
    tmp_j = lists.tmp_j
    tmp_s = lists.tmp_s
    start = lists.start
    nbr = lists.nbr
    shift = lists.shift
    act = lists.act
    H = lists.H
    old_start = lists.old_start
    old_nbr = lists.old_nbr
    old_H = lists.old_H
    for i in range(i0, i1):
        base = start[i]
        for c in range(start[i + 1] - base):
            k = base + c
            j = tmp_j[i, c]
            nbr[k] = j
            shift[k] = tmp_s[i, c]
            act[k] = 1  # evaluated (and its partner share written) at the next step
            h0 = 0.0
            h1 = 0.0
            for q in range(old_start[i], old_start[i + 1]):
                if old_nbr[q] == j:
                    h0 = old_H[0, q]
                    h1 = old_H[1, q]
                    break
            H[0, k] = h0
            H[1, k] = h1


@njit(cache=True, error_model="numpy", nogil=True)
def list_starts(n_mobile, lists):
    """Keep the old list (for its histories) and set the new CSR starts; returns the pair
    count, or -1 if the list's capacity is too small."""
    tmp_n = lists.tmp_n
    start = lists.start
    nbr = lists.nbr
    H = lists.H
    old_start = lists.old_start
    old_nbr = lists.old_nbr
    old_H = lists.old_H
    total = 0
    for i in range(n_mobile):
        total += tmp_n[i]
    if total > nbr.size:
        return -1
    npairs_old = start[n_mobile]
    old_start[:] = start
    old_nbr[:npairs_old] = nbr[:npairs_old]
    old_H[:, :npairs_old] = H[:, :npairs_old]
    start[0] = 0
    for i in range(n_mobile):
        start[i + 1] = start[i] + tmp_n[i]
    return total


@njit(cache=True, error_model="numpy", nogil=True)
def reverse_list(n_mobile, n_total, lists):
    """Pairs by partner: rstart (CSR over all particles) and rk, pair k's partner slot."""
    start = lists.start
    nbr = lists.nbr
    rstart = lists.rstart
    rk = lists.rk
    rstart[:] = 0
    for k in range(start[n_mobile]):
        rstart[nbr[k] + 1] += 1
    for i in range(n_total):
        rstart[i + 1] += rstart[i]
    fill = rstart[:-1].copy()
    for i in range(n_mobile):
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            rk[k] = fill[j]  # slot of pair k's partner share in the reverse list
            fill[j] += 1


@njit(cache=True, error_model="numpy", nogil=True)
def store_reference(P, ref, i0, i1):
    """Positions of particles i0:i1 at this build, against which their moves are measured."""
    for i in range(i0, i1):
        ref[i, 0] = np.float32(P[i, X])
        ref[i, 1] = np.float32(P[i, Y])


@njit(cache=True, error_model="numpy", nogil=True)
def assemble(n_mobile, n_total, lists):
    """CSR list from the candidates, history carried over, reverse list; returns pairs or -1."""
    total = list_starts(n_mobile, lists)
    if total < 0:
        return -1
    fill_pairs_range(0, n_mobile, lists)
    reverse_list(n_mobile, n_total, lists)
    return total


@njit(cache=True, error_model="numpy", nogil=True)
def rebuild(parts, params, lists, phi, omega):
    """Full neighbour build at the wall angle ``phi`` (rad) with the wall turning at
    ``omega`` (rad/s), see the module docstring; returns a status code from layout."""
    P = parts.P
    n_mobile = params.n_mobile
    sector = params.prm[SECTOR]
    if wrap_mobile(P, parts.A, n_mobile, sector, params.cos_s, params.sin_s) > 0:
        return ERR_NONFINITE
    place_moving_wall(P, n_mobile, params.wall_r, params.wall_th0, phi, omega, sector)
    bin_cells(P, params.prm, lists)
    if find_pairs(P, params, lists) > 0:
        return ERR_CAPACITY
    if assemble(n_mobile, P.shape[0], lists) < 0:
        return ERR_CAPACITY
    store_reference(P, parts.ref, 0, P.shape[0])
    return OK
