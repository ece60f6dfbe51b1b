"""Per-step numba kernels: pair forces, force gathering with drag, and the integrator.

Determinism: pair forces are computed once per pair (half list, owner i < j) and stored in a
pair buffer; every particle then sums its own pairs in a fixed order (first those it owns, in
list order, then those it is the partner of, in reverse-list order). No floating-point sum is
shared between threads, so one or two threads give bit-identical results. Integer counts
(contacts, particles past the skin) are the only prange reductions; they are exact.

Integration (velocity Verlet, kick-drift-kick): v(n+1/2) = v(n) + a(n) dt/2;
x(n+1) = x(n) + v(n+1/2) dt; a(n+1) from x(n+1) and v(n+1/2) (velocity-dependent dashpots
and drag use the half-step velocity, as LAMMPS does); v(n+1) = v(n+1/2) + a(n+1) dt/2. Inside
a run the closing and opening half kicks of consecutive steps are fused into one full kick.
"""

from __future__ import annotations

import math

from numba import njit, prange

from instrument.dem.contact import contact_coeffs, pair_contact
from instrument.dem.layout import (
    BACKSTOP,
    DRAG_C,
    DRAG_ROT_C,
    FX,
    FY,
    INV_I,
    INV_M,
    K_N,
    R_BACK_IN,
    R_BACK_OUT,
    RAD,
    TQ,
    U_DRINV,
    U_N,
    U_R0,
    VX,
    VY,
    W,
    X,
    Y,
)

MODE_ACCEL, MODE_STEP, MODE_FINAL = 0, 1, 2


@njit(parallel=True, cache=True, error_model="numpy")
def pair_forces(P, n_mobile, start, nbr, shift, smeff, H, FO, FJ, ovl, dt, prm, cos_s, sin_s):
    """Forces of all listed pairs: owner sums into FO, partner shares into FJ; history H.

    ``ovl[i]`` keeps the largest overlap fraction seen by owner i since it was last reset.
    Returns the number of pairs in contact.
    """
    c = contact_coeffs(prm)
    ncontact = 0
    for i in prange(n_mobile):
        xi = P[i, X]
        yi = P[i, Y]
        vxi = P[i, VX]
        vyi = P[i, VY]
        wi = P[i, W]
        ri = P[i, RAD]
        omax = ovl[i]
        nc = 0
        sfx = 0.0
        sfy = 0.0
        stq = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            xj = P[j, X]
            yj = P[j, Y]
            vxj = P[j, VX]
            vyj = P[j, VY]
            s = shift[k]
            if s != 0:
                sn = s * sin_s
                xj, yj = cos_s * xj - sn * yj, sn * xj + cos_s * yj
                vxj, vyj = cos_s * vxj - sn * vyj, sn * vxj + cos_s * vyj
            dx = xj - xi
            dy = yj - yi
            rj = P[j, RAD]
            fx, fy, ti, tj, ht, hr, ov, touch = pair_contact(
                dx, dy, dx * dx + dy * dy, ri, rj, vxi - vxj, vyi - vyj, wi, P[j, W],
                smeff[k], H[k, 0], H[k, 1], dt, c)
            sfx += fx
            sfy += fy
            stq += ti
            if s != 0:
                sn = -s * sin_s
                fx, fy = cos_s * fx - sn * fy, sn * fx + cos_s * fy
            FJ[k, FX] = -fx
            FJ[k, FY] = -fy
            FJ[k, TQ] = tj
            H[k, 0] = ht
            H[k, 1] = hr
            if touch:
                nc += 1
                if ov > omax * (ri + rj):
                    omax = ov / (ri + rj)
        FO[i, FX] = sfx
        FO[i, FY] = sfy
        FO[i, TQ] = stq
        ovl[i] = omax
        ncontact += nc
    return ncontact


@njit(cache=True, error_model="numpy", inline="always")
def gather(i, n_mobile, FO, rstart, rk, FJ):
    """Total pair force and torque on particle i: its own pairs, then its partners' in order."""
    fx = 0.0
    fy = 0.0
    tq = 0.0
    if i < n_mobile:
        fx = FO[i, FX]
        fy = FO[i, FY]
        tq = FO[i, TQ]
    for q in range(rstart[i], rstart[i + 1]):
        k = rk[q]
        fx += FJ[k, FX]
        fy += FJ[k, FY]
        tq += FJ[k, TQ]
    return fx, fy, tq


@njit(cache=True, error_model="numpy", inline="always")
def liquid_forces(x, y, vx, vy, w, rad, prm, ugrid, wgrid):
    """Drag (relative to the surface flow) and backstop force on one disk.

    The flow is tabulated on a grid uniform in r^2 as u_theta(r) / r (``ugrid``, 1/s) and
    the liquid's local spin (``wgrid``, rad/s), so that the drag needs neither a square
    root nor a division: u e_theta = (u / r) (-y, x).
    """
    r2 = x * x + y * y
    g = (r2 - prm[U_R0]) * prm[U_DRINV]
    if g < 0.0:
        g = 0.0
    m = int(g)
    nu2 = int(prm[U_N]) - 2
    if m > nu2:
        m = nu2
    f = g - m
    if f > 1.0:
        f = 1.0
    uor = ugrid[m] + f * (ugrid[m + 1] - ugrid[m])
    wf = wgrid[m] + f * (wgrid[m + 1] - wgrid[m])
    zeta = prm[DRAG_C] * rad
    fx = -zeta * (vx + uor * y)
    fy = -zeta * (vy - uor * x)
    tq = -prm[DRAG_ROT_C] * rad * rad * rad * (w - wf)
    if prm[BACKSTOP] > 0.0:
        lo = prm[R_BACK_IN] + rad
        hi = prm[R_BACK_OUT] - rad
        if r2 < lo * lo or r2 > hi * hi:
            r = math.sqrt(r2)
            kr = prm[K_N] / r
            if r < lo:
                fx += kr * (lo - r) * x
                fy += kr * (lo - r) * y
            else:
                fx -= kr * (r - hi) * x
                fy -= kr * (r - hi) * y
    return fx, fy, tq


@njit(parallel=True, cache=True, error_model="numpy")
def integrate(P, A, ref, ext, has_ext, n_mobile, n_moving, FO, rstart, rk, FJ, prm, ugrid,
              wgrid, dt, mode, record, ke, tw, omega, cw, sw, skin_half2):
    """Gather forces, add drag, update accelerations, then kick (and drift) every particle.

    mode: MODE_ACCEL (accelerations only), MODE_STEP (full kick + drift; the moving wall
    turns by omega dt), MODE_FINAL (closing half kick). With ``record`` the kinetic energy of
    each disk at the integer time is written to ``ke``. Glued particles write the torque
    about the axis of the forces they receive into ``tw``. Returns how many disks moved more
    than half the skin since the last neighbour build (non-finite positions count too).
    """
    n_total = P.shape[0]
    moved = 0
    half = 0.5 * dt
    for i in prange(n_total):
        fx, fy, tq = gather(i, n_mobile, FO, rstart, rk, FJ)
        if i >= n_mobile:
            tw[i - n_mobile] = P[i, X] * fy - P[i, Y] * fx + tq
            if i < n_mobile + n_moving and mode == MODE_STEP:
                x = P[i, X]
                y = P[i, Y]
                xn = cw * x - sw * y
                yn = sw * x + cw * y
                P[i, X] = xn
                P[i, Y] = yn
                P[i, VX] = -omega * yn
                P[i, VY] = omega * xn
                P[i, W] = omega
            continue
        x = P[i, X]
        y = P[i, Y]
        vx = P[i, VX]
        vy = P[i, VY]
        w = P[i, W]
        dfx, dfy, dtq = liquid_forces(x, y, vx, vy, w, P[i, RAD], prm, ugrid, wgrid)
        fx += dfx
        fy += dfy
        tq += dtq
        if has_ext:
            fx += ext[i, 0]
            fy += ext[i, 1]
            tq += ext[i, 2]
        ax = fx * P[i, INV_M]
        ay = fy * P[i, INV_M]
        aw = tq * P[i, INV_I]
        A[i, 0] = ax
        A[i, 1] = ay
        A[i, 2] = aw
        if record:
            ux = vx + half * ax
            uy = vy + half * ay
            uw = w + half * aw
            ke[i] = 0.5 * ((ux * ux + uy * uy) / P[i, INV_M] + uw * uw / P[i, INV_I])
        if mode == MODE_STEP:
            vx += dt * ax
            vy += dt * ay
            w += dt * aw
            x += dt * vx
            y += dt * vy
            P[i, X] = x
            P[i, Y] = y
            P[i, VX] = vx
            P[i, VY] = vy
            P[i, W] = w
            ddx = x - ref[i, 0]
            ddy = y - ref[i, 1]
            if not (ddx * ddx + ddy * ddy <= skin_half2):
                moved += 1
        elif mode == MODE_FINAL:
            P[i, VX] = vx + half * ax
            P[i, VY] = vy + half * ay
            P[i, W] = w + half * aw
    return moved


@njit(parallel=True, cache=True, error_model="numpy")
def kick_drift(P, A, ref, n_mobile, n_moving, dt, omega, cw, sw, skin_half2):
    """Opening half kick and drift of a run; the moving wall turns by omega dt."""
    moved = 0
    half = 0.5 * dt
    for i in prange(n_mobile + n_moving):
        if i >= n_mobile:
            x = P[i, X]
            y = P[i, Y]
            xn = cw * x - sw * y
            yn = sw * x + cw * y
            P[i, X] = xn
            P[i, Y] = yn
            P[i, VX] = -omega * yn
            P[i, VY] = omega * xn
            P[i, W] = omega
            continue
        vx = P[i, VX] + half * A[i, 0]
        vy = P[i, VY] + half * A[i, 1]
        P[i, W] += half * A[i, 2]
        x = P[i, X] + dt * vx
        y = P[i, Y] + dt * vy
        P[i, X] = x
        P[i, Y] = y
        P[i, VX] = vx
        P[i, VY] = vy
        ddx = x - ref[i, 0]
        ddy = y - ref[i, 1]
        if not (ddx * ddx + ddy * ddy <= skin_half2):
            moved += 1
    return moved
