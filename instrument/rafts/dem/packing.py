"""Packing of the sector at a target surface fraction: random fill, growth, relaxation.

REFERENCE.md: random sequential insertion cannot reach phi = 0.75. Instead the disks of the
final size distribution are dropped at random positions with their radii shrunk to a
surface fraction of 0.4, then grown in stages back to full size; after each growth stage the
harmonic overlap energy is minimised by FIRE (walls and wall surfaces fixed). The
final relaxation runs until the largest overlap is below FINAL_TOLERANCE of the pair
diameter or the iteration budget is spent; a packing left with an overlap above 1 % of d is
refused (PackingError) rather than handed to the dynamics.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit, prange

import granular_raft.instrument.rafts.dem.layout as L
from granular_raft.instrument.rafts.dem.config import PHI_MAX, PHI_MIN, DemConfig
from granular_raft.instrument.rafts.dem.kernels import (
    SHARES_SLOTS,
    gather,
    liquid_constants,
    liquid_forces,
    pair_forces_range,
)
from granular_raft.instrument.rafts.dem.neighbours import rebuild
from granular_raft.instrument.rafts.dem.sizes import sample_diameters
from granular_raft.instrument.rafts.dem.system import RaftSystem
from granular_raft.instrument.rafts.dem.walls import WallSet, free_area_m2

MAX_MOVE_FRAC = 0.1  # largest move of a disk per iteration (fraction of its radius)
# FIRE parameters (Bitzek et al. 2006), time unit sqrt(m / k) with k = m = 1
FIRE_DT0, FIRE_DT_MAX, FIRE_INC, FIRE_DEC = 0.05, 0.2, 1.1, 0.5
FIRE_ALPHA0, FIRE_FALPHA, FIRE_NMIN = 0.1, 0.99, 5
START_FRACTION = 0.4  # surface fraction of the shrunk random fill
STAGES = 40
STAGE_TOLERANCE = 2e-3
STAGE_ITERATIONS = 300
FINAL_TOLERANCE = 1e-3
FINAL_ITERATIONS = 20000
REFUSE_OVERLAP = 0.01


class PackingError(ValueError):
    """The target surface fraction cannot be packed; the message gives the reason."""


@njit(parallel=True, cache=True, error_model="numpy")
def _fire_kick(P, n_mobile, FO, rstart, FJ, prm, h, pw):
    """v += F h (unit masses); per-disk power F.v, |F|^2 and |v|^2 into pw (summed serially)."""
    lc = liquid_constants(prm)
    for i in prange(n_mobile):
        fx, fy, _ = gather(i, n_mobile, FO, rstart, FJ)
        bx, by, _ = liquid_forces(P[i, L.X], P[i, L.Y], 0.0, 0.0, 0.0, P[i, L.RAD], 0.0, 0.0,
                                  lc)
        fx += bx
        fy += by
        vx = P[i, L.VX] + h * fx
        vy = P[i, L.VY] + h * fy
        P[i, L.VX] = vx
        P[i, L.VY] = vy
        pw[i, 0] = fx * vx + fy * vy
        pw[i, 1] = fx * fx + fy * fy
        pw[i, 2] = vx * vx + vy * vy
        pw[i, 3] = fx
        pw[i, 4] = fy


@njit(parallel=True, cache=True, error_model="numpy")
def _fire_drift(P, ref, n_mobile, pw, mix, scale, stop, h, skin_half2):
    """FIRE velocity mixing v = (1 - a) v + a |v| F/|F| (or v = 0), then x += v h (capped)."""
    moved = 0
    for i in prange(n_mobile):
        vx = P[i, L.VX]
        vy = P[i, L.VY]
        if stop:
            vx = 0.0
            vy = 0.0
        else:
            vx = (1.0 - mix) * vx + mix * scale * pw[i, 3]
            vy = (1.0 - mix) * vy + mix * scale * pw[i, 4]
        dx = h * vx
        dy = h * vy
        cap = MAX_MOVE_FRAC * P[i, L.RAD]
        d2 = dx * dx + dy * dy
        if d2 > cap * cap:
            f = cap / math.sqrt(d2)
            dx *= f
            dy *= f
            vx *= f
            vy *= f
        P[i, L.VX] = vx
        P[i, L.VY] = vy
        x = P[i, L.X] + dx
        y = P[i, L.Y] + dy
        P[i, L.X] = x
        P[i, L.Y] = y
        ex = x - ref[i, 0]
        ey = y - ref[i, 1]
        if not (ex * ex + ey * ey <= skin_half2):
            moved += 1
    return moved


@njit(cache=True, error_model="numpy")
def relax(parts, params, lists, scratch, pw, tol, max_iter):
    """FIRE minimisation of the overlap energy (Bitzek et al. 2006, PRL 97:170201) in units
    where k = 1 and m = 1; returns (status, iterations, largest overlap fraction)."""
    P = parts.P
    ref = parts.ref
    prm = params.prm
    n_mobile = params.n_mobile
    FO = scratch.FO
    FJ = scratch.FJ
    ovl = scratch.ovl
    rstart = lists.rstart
    skin_half2 = (0.5 * prm[L.SKIN]) ** 2
    h = FIRE_DT0
    h_max = FIRE_DT_MAX
    mix = FIRE_ALPHA0
    positive = 0
    for i in range(n_mobile):
        P[i, L.VX] = 0.0
        P[i, L.VY] = 0.0
    moved = 1
    omax = 0.0
    for it in range(max_iter):
        if moved > 0:
            status = rebuild(parts, params, lists, 0.0, 0.0)
            if status != L.OK:
                return status, it, omax
        ovl[:] = 0.0
        # shares go to their slots of FJ (the SH and via arguments are then not read)
        pair_forces_range(0, n_mobile, P, lists.start, lists.nbr, lists.shift, lists.act,
                          lists.H, FO, lists.rk, FJ, FO, lists.act, SHARES_SLOTS, ovl, 0.0,
                          prm, params.cos_s, params.sin_s, params.lub)
        omax = 0.0
        for i in range(n_mobile):
            omax = max(omax, ovl[i])
        if omax < tol:
            break
        _fire_kick(P, n_mobile, FO, rstart, FJ, prm, h, pw)
        power = 0.0
        f2 = 0.0
        v2 = 0.0
        for i in range(n_mobile):
            power += pw[i, 0]
            f2 += pw[i, 1]
            v2 += pw[i, 2]
        stop = power <= 0.0
        scale = math.sqrt(v2 / f2) if f2 > 0.0 else 0.0
        if stop:
            h *= FIRE_DEC
            mix = FIRE_ALPHA0
            positive = 0
        else:
            positive += 1
            if positive > FIRE_NMIN:
                h = min(h * FIRE_INC, h_max)
                mix *= FIRE_FALPHA
        moved = _fire_drift(P, ref, n_mobile, pw, mix, scale, stop, h, skin_half2)
    for i in range(n_mobile):
        P[i, L.VX] = 0.0
        P[i, L.VY] = 0.0
    return L.OK, max_iter, omax


def draw_radii(cfg: DemConfig, area_m2: float, rng: np.random.Generator) -> np.ndarray:
    """Radii (m) whose disks cover the fraction cfg.surface_fraction of ``area_m2``."""
    target = cfg.surface_fraction * area_m2
    mean_area = 0.25 * math.pi * cfg.particle_diameter_m**2 * (1 + cfg.size_spread**2)
    diam = sample_diameters(rng, int(1.2 * target / mean_area) + 16, cfg.particle_diameter_m,
                            cfg.size_spread, cfg.size_distribution)
    cum = np.cumsum(0.25 * math.pi * diam**2)
    n = int(np.searchsorted(cum, target))
    if n < cum.size - 1 and abs(cum[n] - target) < abs(cum[n - 1] - target):
        n += 1
    return 0.5 * diam[: max(n, 1)]


def pack(cfg: DemConfig, walls: WallSet, rng: np.random.Generator
         ) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) and radii (n,) in m of a relaxed packing at cfg.surface_fraction."""
    phi = cfg.surface_fraction
    if not PHI_MIN <= phi <= PHI_MAX:
        raise PackingError(
            f"surface fraction {phi} is outside [{PHI_MIN}, {PHI_MAX}]: above 0.84 (random "
            "close packing of polydisperse disks) disks cannot be placed without overlap")
    area = free_area_m2(cfg.r_in_m, cfg.r_out_m, cfg.sector_angle_rad, walls)
    radii = draw_radii(cfg, area, rng)
    d_max = 2.0 * float(radii.max())
    r_lo = cfg.r_in_m + d_max
    r_hi = cfg.r_out_m - d_max
    r = np.sqrt(rng.uniform(r_lo**2, r_hi**2, radii.size))
    th = rng.uniform(0.0, cfg.sector_angle_rad, radii.size)
    xy = np.column_stack((r * np.cos(th), r * np.sin(th)))
    soft = dataclasses.replace(cfg, stiffness_n_m=1.0, restitution=1.0, friction=0.0,
                               rolling_friction=0.0, cohesion_force_factor=0.0,
                               drag_factor=0.0, rotational_drag_factor=0.0, dt_s=None,
                               wall_backstop=True, lubrication_factor=0.0)
    s0 = math.sqrt(START_FRACTION / phi) if phi > START_FRACTION else 1.0
    system = RaftSystem(soft, xy, radii * s0, walls)
    params = system.params()
    b = system.buf
    pw = np.zeros((radii.size, 5))
    omax = 0.0
    for k in range(1, STAGES + 1):
        last = k == STAGES
        # fraction grows fast first, then in ever finer steps towards the target
        frac = START_FRACTION + (phi - START_FRACTION) * (1.0 - (1.0 - k / STAGES) ** 2)
        s = math.sqrt(frac / phi) if phi > START_FRACTION else 1.0
        b.P[: radii.size, L.RAD] = radii * s
        tol = FINAL_TOLERANCE if last else STAGE_TOLERANCE
        budget = FINAL_ITERATIONS if last else STAGE_ITERATIONS
        while True:
            status, _, omax = relax(b.particles(), params, b.lists(), b.scratch(), pw, tol,
                                    budget)
            if status == L.ERR_CAPACITY:
                b.grow()
                continue
            break
        if status != L.OK:
            raise PackingError(f"packing failed (status {status}) at growth stage {k}")
    if omax > REFUSE_OVERLAP:
        raise PackingError(
            f"surface fraction {phi} cannot be reached without overlaps: after relaxation the "
            f"largest overlap is {omax:.3g} of the pair diameter (> {REFUSE_OVERLAP}); the "
            "disks are jammed, lower the surface fraction or widen the size spread")
    return b.P[: radii.size, L.X:L.Y + 1].copy(), radii
