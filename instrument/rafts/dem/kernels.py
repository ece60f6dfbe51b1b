"""Per-step numba kernels: pair forces, force gathering with drag, and the integrator.

Determinism: pair forces are computed once per pair (half list, owner i < j) and stored in a
pair buffer; every particle then sums its own pairs in a fixed order (first those it owns, in
list order, then those it is the partner of, in reverse-list order). The kernels work on a
range of owners or of blocks, so that a team of threads (team_stepper) can split a step
between them; no floating-point sum is shared between threads, so one or two threads give
bit-identical results.

Integration (velocity Verlet, kick-drift-kick): v(n+1/2) = v(n) + a(n) dt/2;
x(n+1) = x(n) + v(n+1/2) dt; a(n+1) from x(n+1) and v(n+1/2) (velocity-dependent dashpots
and drag use the half-step velocity, as LAMMPS does); v(n+1) = v(n+1/2) + a(n+1) dt/2. Inside
a run the closing and opening half kicks of consecutive steps are fused into one full kick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granular_raft.instrument.rafts.dem.contact import contact_coeffs, pair_contact, reach_factor
from granular_raft.instrument.rafts.dem.layout import (
    BACKSTOP,
    DRAG_C,
    DRAG_ROT_C,
    FJ_PARTNER,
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
SHARES_SLOTS, SHARES_DIRECT, SHARES_BY_PAIR = 0, 1, 2  # where pair_forces puts partner shares


# The two inlined kernels of a step, pair_forces_range and integrate_runs, take their
# arrays one by one, not as bundles (bundles.py): numba increments and decrements the
# reference count of every array passed to an inlined function at each call, with atomic
# operations on counts that the team's threads share, and a bundle brings along every array
# it holds, not only those the kernel reads. Taking bundles here made the step slower
# (benchmarks/results/2026-12-16-kernel-bundles.json, benchmarks/dem_bundle_refcounts.py).
@njit(cache=True, error_model="numpy", nogil=True, inline="always")
def pair_forces_range(i0, i1, P, start, nbr, shift, act, H, FO, rk, FJ, SH, via, share_mode,
                      ovl, dt, prm, cos_s, sin_s, lub):
    """Forces of the pairs owned by disks i0 <= i < i1: owner sums into FO, partner shares
    added to SH or stored in FJ; spring history H.

    Where a partner share goes (``share_mode``): SHARES_DIRECT adds it to the partner's row
    of SH at once (one thread: owners run in ascending order, so each partner's shares are
    added in ascending owner order); SHARES_SLOTS stores it at slot ``rk[k]`` of FJ, its
    place in the reverse list (pairs grouped by partner, owners ascending), to be summed
    later by the gather of the partner's integration in the same order; SHARES_BY_PAIR
    does either as ``via[k]`` says (a team: shares for a partner that another thread's pairs also
    reach go through FJ, the others directly). A thread of a team runs its own owners; the
    writes of two threads never overlap (owner rows of FO, rows of SH of its own particles,
    the pairs' slots of FJ, H and act).

    ``act[k]`` is 1 while pair k is in range (or was at the last evaluation): a pair out of
    range whose share is already zero is skipped after the distance test, which saves the
    stores of most listed pairs. The pair's sqrt(effective mass) is computed on the fly.

    ``ovl[i]`` keeps the largest overlap fraction seen by owner i since it was last reset.
    ``lub``: Params.lub, None (lubrication off: compiled out) or its constants.
    Returns the number of pairs in contact.
    """
    c = contact_coeffs(prm)
    grow = reach_factor(c, lub)
    rolling = c[5] > 0.0
    ncontact = 0
    # the owner's rows through views that start at i0: numba adds a negative-index
    # wraparound to every access with a signed index it cannot prove >= 0, and a loop
    # from a run-time i0 keeps it on every access of the owner's rows; an index from 0
    # drops it. Partner rows use the index as unsigned, which drops it too (measured:
    # benchmarks/results/2026-12-13-indexing-and-calls.json).
    Pi = P[i0:]
    st = start[i0:]
    FOi = FO[i0:]
    ovi = ovl[i0:]
    for i in range(i1 - i0):
        xi = Pi[i, X]
        yi = Pi[i, Y]
        vxi = Pi[i, VX]
        vyi = Pi[i, VY]
        wi = Pi[i, W]
        ri = Pi[i, RAD]
        omax0 = ovi[i]
        omax = omax0
        nc = 0
        sfx = 0.0
        sfy = 0.0
        stq = 0.0
        for k in range(st[i], st[i + 1]):
            j = np.uint64(nbr[k])
            xj = P[j, X]
            yj = P[j, Y]
            s = shift[k]
            if s != 0:
                sn = s * sin_s
                xj, yj = cos_s * xj - sn * yj, sn * xj + cos_s * yj
            dx = xj - xi
            dy = yj - yi
            rj = P[j, RAD]
            r2 = dx * dx + dy * dy
            reach = (ri + rj) * grow
            direct = share_mode == SHARES_DIRECT or (share_mode == SHARES_BY_PAIR and
                                                      via[k] == 0)
            if r2 >= reach * reach:
                # fast path: apart and out of the capillary and lubrication ranges
                if act[k]:
                    if not direct:
                        q = rk[k]
                        FJ[q, FX] = 0.0
                        FJ[q, FY] = 0.0
                        FJ[q, TQ] = 0.0
                        FJ[q, FJ_PARTNER] = j
                    H[0, k] = 0.0
                    H[1, k] = 0.0
                    act[k] = 0
                continue
            act[k] = 1
            vxj = P[j, VX]
            vyj = P[j, VY]
            if s != 0:
                vxj, vyj = cos_s * vxj - sn * vyj, sn * vxj + cos_s * vyj
            fx, fy, ti, tj, ht, hr, ov, touch = pair_contact(
                dx, dy, r2, ri, rj, vxi - vxj, vyi - vyj, wi, P[j, W],
                Pi[i, INV_M] + P[j, INV_M], H[0, k],
                H[1, k] if rolling else 0.0, dt, c, lub)
            sfx += fx
            sfy += fy
            stq += ti
            if s != 0:
                sn = -s * sin_s
                fx, fy = cos_s * fx - sn * fy, sn * fx + cos_s * fy
            if direct:
                SH[j, FX] -= fx
                SH[j, FY] -= fy
                SH[j, TQ] += tj
            else:
                q = rk[k]
                FJ[q, FX] = -fx
                FJ[q, FY] = -fy
                FJ[q, TQ] = tj
                FJ[q, FJ_PARTNER] = j
            H[0, k] = ht
            if rolling:
                H[1, k] = hr
            if touch:
                nc += 1
                if ov > omax * (ri + rj):
                    omax = ov / (ri + rj)
        FOi[i, FX] = sfx
        FOi[i, FY] = sfy
        FOi[i, TQ] = stq
        if omax > omax0:
            ovi[i] = omax
        ncontact += nc
    return ncontact


@njit(cache=True, error_model="numpy", inline="always")
def gather(i, n_mobile, FO, rstart, FJ):
    """Total pair force and torque on particle i: its own pairs, then its partners' in order."""
    fx = 0.0
    fy = 0.0
    tq = 0.0
    if i < n_mobile:
        fx = FO[i, FX]
        fy = FO[i, FY]
        tq = FO[i, TQ]
    for q in range(rstart[i], rstart[i + 1]):
        fx += FJ[q, FX]
        fy += FJ[q, FY]
        tq += FJ[q, TQ]
    return fx, fy, tq


@njit(cache=True, error_model="numpy", inline="always")
def liquid_constants(prm):
    """Constants of liquid_forces read once per kernel call."""
    return (prm[U_R0], prm[U_DRINV], prm[U_N] - 1.0, prm[DRAG_C], prm[DRAG_ROT_C],
            prm[R_BACK_IN], prm[R_BACK_OUT], prm[K_N], prm[BACKSTOP] > 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def flow_at(x, y, lc, ugrid, wgrid):
    """Surface flow at a point: (u_theta / r in 1/s, liquid spin in rad/s).

    The flow is tabulated on a grid uniform in r^2 (``ugrid`` u/r, ``wgrid`` spin), so that
    neither a square root nor a division is needed: u e_theta = (u / r) (-y, x).
    """
    u0, uinv, gmax = lc[0], lc[1], lc[2]
    g = min(max((x * x + y * y - u0) * uinv, 0.0), gmax)
    m = min(int(g), int(gmax) - 1)
    f = g - m
    ua = ugrid[m]
    wa = wgrid[m]
    return ua + f * (ugrid[m + 1] - ua), wa + f * (wgrid[m + 1] - wa)


@njit(cache=True, error_model="numpy", nogil=True)
def sample_flow(P, n_mobile, prm, flow):
    """Surface flow seen by each disk, uc[i] = (u/r, spin), at its current position.

    Sampled at every neighbour build and at the start of every run: between builds a disk
    moves less than half the skin, so the drag uses u at a radius off by at most skin/2
    (relative error below (du/dr) skin / (2 u), ~1e-3 for the Couette flow of the cell).
    """
    sample_flow_range(P, 0, n_mobile, prm, flow)


@njit(cache=True, error_model="numpy", nogil=True)
def sample_flow_range(P, i0, i1, prm, flow):
    """sample_flow for the disks i0:i1 (a team thread's share of a build)."""
    lc = liquid_constants(prm)
    ugrid = flow.ugrid
    wgrid = flow.wgrid
    uc = flow.uc
    for i in range(i0, i1):
        a, b = flow_at(P[i, X], P[i, Y], lc, ugrid, wgrid)
        uc[i, 0] = a
        uc[i, 1] = b


@njit(cache=True, error_model="numpy", inline="always")
def liquid_forces(x, y, vx, vy, w, rad, uor, wf, lc):
    """Drag towards the surface flow (u/r ``uor``, spin ``wf``) and backstop on one disk."""
    u0, uinv, gmax, drag_c, drag_rot_c, r_in, r_out, kn, backstop = lc
    r2 = x * x + y * y
    zeta = drag_c * rad
    fx = -zeta * (vx + uor * y)
    fy = -zeta * (vy - uor * x)
    tq = -drag_rot_c * rad * rad * rad * (w - wf)
    if backstop:
        lo = r_in + rad
        hi = r_out - rad
        if r2 < lo * lo or r2 > hi * hi:
            r = math.sqrt(r2)
            kr = kn / r
            if r < lo:
                fx += kr * (lo - r) * x
                fy += kr * (lo - r) * y
            else:
                fx -= kr * (r - hi) * x
                fy -= kr * (r - hi) * y
    return fx, fy, tq


@njit(cache=True, error_model="numpy", inline="always")
def turn_wall_row(P, i, omega, cw, sw):
    """Row i of the moving wall turned by the angle whose cosine and sine are cw, sw, with
    the wall's rigid-body velocity (omega in rad/s) at its new position."""
    x = P[i, X]
    y = P[i, Y]
    xn = cw * x - sw * y
    yn = sw * x + cw * y
    P[i, X] = xn
    P[i, Y] = yn
    P[i, VX] = -omega * yn
    P[i, VY] = omega * xn
    P[i, W] = omega


@njit(cache=True, error_model="numpy", inline="always")
def store_drifted(P, ref, i, x, y, vx, vy, w, skin_half2):
    """Row i of P set to a disk's new position (m), velocity (m/s) and spin (rad/s);
    returns 1 if it is now more than half the skin from its place at the last neighbour
    build (ref, squared half skin ``skin_half2`` in m^2) or not finite, else 0."""
    P[i, X] = x
    P[i, Y] = y
    P[i, VX] = vx
    P[i, VY] = vy
    P[i, W] = w
    ddx = x - ref[i, 0]
    ddy = y - ref[i, 1]
    return 0 if ddx * ddx + ddy * ddy <= skin_half2 else 1


INTEGRATE_BLOCKS = 16


@njit(cache=True, error_model="numpy", nogil=True)
def serial_runs(rstart, n_mobile, n_total, runs):
    """The one-thread integration runs into ``runs``; returns their count.

    INTEGRATE_BLOCKS equal runs of consecutive disks (one thread gathers no slots, so the
    cut only matters to a team's late runs; consecutive runs cost nothing extra), then the
    runs of consecutive glued particles that have listed pairs. A glued particle
    without pairs feels no force until the next neighbour build, so it is skipped: its
    torque stays zero (tw[0] is cleared at each build) and, on the moving wall, its
    position is set exactly at each build and at the end of a run (place_moving_wall).
    """
    count = 0
    for h in range(INTEGRATE_BLOCKS):
        b0 = n_mobile * h // INTEGRATE_BLOCKS
        b1 = n_mobile * (h + 1) // INTEGRATE_BLOCKS
        if b1 > b0:
            runs[count, 0] = b0
            runs[count, 1] = b1
            count += 1
    g = n_mobile
    while g < n_total:
        if rstart[g + 1] == rstart[g]:
            g += 1
            continue
        runs[count, 0] = g
        while g < n_total and rstart[g + 1] > rstart[g]:
            g += 1
        runs[count, 1] = g
        count += 1
    return count


@njit(cache=True, error_model="numpy", nogil=True, inline="always")
def integrate_runs(runs, r0, r1, P, A, ref, ext, has_ext, n_mobile, n_moving, FO, rstart,
                   FJ, SH, gather_slots, prm, uc, dt, mode, record, ke, tw, omega, cw, sw,
                   skin_half2):
    """Sum the forces on, add drag to, then kick (and drift) the particles of the index runs
    runs[r0:r1] = (b0, b1), each of consecutive indices, either all disks or all glued
    particles (the runs never straddle n_mobile).

    mode: MODE_ACCEL (accelerations only), MODE_STEP (full kick + drift; the moving wall
    turns by omega dt), MODE_FINAL (closing half kick). With ``record`` the kinetic energy of
    each disk at the integer time is written to ``ke``. Glued particles write the torque
    about the axis of the forces they receive into tw[0] and add it to tw[1] (each thread
    keeps to its own particles' entries: no per-step sum over both walls reads all of
    them). Returns how many disks moved more than half the skin since the last neighbour
    build (non-finite positions count too).

    The force on a particle is its partner shares, summed in ascending owner order into SH
    (added there directly by pair_forces, or, with ``gather_slots``, summed here from the
    particles' rows of FJ, which are contiguous: one flat pass, no per-particle loop whose
    variable length defeats branch prediction), plus the sum over the pairs it owns (FO).
    Both ways give the same bits, so any split between threads does. SH is cleared for
    the next step as it is read.

    The loop over the runs is written here rather than as a call per run: numba counts a
    reference to every array passed to an inlined function, with atomic increments and
    decrements at each call, and a team thread has tens of runs a step. Indices are
    unsigned, for the reason given in pair_forces_range.
    """
    moved = 0
    half = 0.5 * dt
    lc = liquid_constants(prm)
    for r in range(r0, r1):
        b0 = runs[r, 0]
        b1 = runs[r, 1]
        if gather_slots:
            for q in range(rstart[b0], rstart[b1]):
                j = int(FJ[q, FJ_PARTNER])
                SH[j, FX] += FJ[q, FX]
                SH[j, FY] += FJ[q, FY]
                SH[j, TQ] += FJ[q, TQ]
        if b0 >= n_mobile:
            for g in range(b0, b1):
                i = np.uint64(g)
                m = np.uint64(g - n_mobile)
                fx = SH[i, FX]
                fy = SH[i, FY]
                tq = SH[i, TQ]
                SH[i, FX] = 0.0
                SH[i, FY] = 0.0
                SH[i, TQ] = 0.0
                tqa = P[i, X] * fy - P[i, Y] * fx + tq
                tw[0, m] = tqa
                tw[1, m] += tqa
                if g - n_mobile < n_moving and mode == MODE_STEP:
                    turn_wall_row(P, i, omega, cw, sw)
            continue
        for d in range(b0, b1):
            i = np.uint64(d)
            fx = SH[i, FX] + FO[i, FX]
            fy = SH[i, FY] + FO[i, FY]
            tq = SH[i, TQ] + FO[i, TQ]
            SH[i, FX] = 0.0
            SH[i, FY] = 0.0
            SH[i, TQ] = 0.0
            x = P[i, X]
            y = P[i, Y]
            vx = P[i, VX]
            vy = P[i, VY]
            w = P[i, W]
            dfx, dfy, dtq = liquid_forces(x, y, vx, vy, w, P[i, RAD], uc[i, 0], uc[i, 1], lc)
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
            if mode != MODE_STEP:  # inside a run the next step recomputes them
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
                moved += store_drifted(P, ref, i, x + dt * vx, y + dt * vy, vx, vy, w,
                                       skin_half2)
            elif mode == MODE_FINAL:
                P[i, VX] = vx + half * ax
                P[i, VY] = vy + half * ay
                P[i, W] = w + half * aw
    return moved


@njit(cache=True, error_model="numpy", nogil=True)
def kick_drift(P, A, ref, n_mobile, n_moving, dt, omega, cw, sw, skin_half2):
    """Opening half kick and drift of a run; the moving wall turns by omega dt."""
    moved = 0
    half = 0.5 * dt
    for i in range(n_mobile + n_moving):
        if i >= n_mobile:
            turn_wall_row(P, i, omega, cw, sw)
            continue
        vx = P[i, VX] + half * A[i, 0]
        vy = P[i, VY] + half * A[i, 1]
        moved += store_drifted(P, ref, i, P[i, X] + dt * vx, P[i, Y] + dt * vy, vx, vy,
                               P[i, W] + half * A[i, 2], skin_half2)
    return moved
