"""The compiled time loop: many steps per call, neighbour rebuilds and checks inside.

Keeping the loop in numba avoids a Python round trip per step, which would cost about as
much as the step itself. Each step: rebuild the neighbour list if a disk or the moving wall
moved more than half the skin; pair forces; gather + integrate; the torques on the glued
particles added up.
Every ``sample_every`` steps (and at the last step) a sample row is written and the run is
checked: non-finite energy or positions, overlap beyond the stop fraction, a disk through a
wall surface, or a disk crossing more than a tenth of its radius in one step end the run
with a status code that the engine turns into DemInstabilityError.
"""

from __future__ import annotations

import math

from numba import njit

from granular_raft.instrument.rafts.dem.kernels import (
    MODE_ACCEL,
    MODE_FINAL,
    MODE_STEP,
    SHARES_DIRECT,
    integrate_runs,
    kick_drift,
    pair_forces_range,
    sample_flow,
    serial_runs,
)
from granular_raft.instrument.rafts.dem.layout import (
    ERR_ESCAPED,
    ERR_NONFINITE,
    ERR_OVERLAP,
    ERR_SPEED,
    OK,
    OVERLAP_STOP,
    R_ESC_IN,
    R_ESC_OUT,
    RAD,
    S_CONTACTS,
    S_KE,
    S_MAXSPEED,
    S_OVERLAP,
    S_TIME,
    S_TORQUE,
    S_TORQUE_FIXED,
    SECTOR,
    SKIN,
    VX,
    VY,
    X,
    Y,
)
from granular_raft.instrument.rafts.dem.neighbours import place_idle_moving_wall, rebuild


@njit(cache=True, error_model="numpy", nogil=True)
def check_sample(P, n_mobile, ovl, ke, prm, dt):
    """Sample quantities and health: (status, bad value, ke sum, max overlap, max speed)."""
    kesum = 0.0
    omax = 0.0
    vmax = 0.0
    status = OK
    bad = 0.0
    for i in range(n_mobile):
        kesum += ke[i]
        if ovl[i] > omax:
            omax = ovl[i]
        ovl[i] = 0.0
        v2 = P[i, VX] * P[i, VX] + P[i, VY] * P[i, VY]
        if v2 > vmax:
            vmax = v2
        r = math.sqrt(P[i, X] * P[i, X] + P[i, Y] * P[i, Y])
        if status == OK and not (prm[R_ESC_IN] < r < prm[R_ESC_OUT]):
            status = ERR_ESCAPED if math.isfinite(r) else ERR_NONFINITE
            bad = r
        if status == OK and not (math.sqrt(v2) * dt <= 0.1 * P[i, RAD]):
            status = ERR_SPEED if math.isfinite(v2) else ERR_NONFINITE
            bad = math.sqrt(v2)
    vmax = math.sqrt(vmax)
    if status == OK and not math.isfinite(kesum):
        status = ERR_NONFINITE
        bad = kesum
    if status == OK and omax > prm[OVERLAP_STOP]:
        status = ERR_OVERLAP
        bad = omax
    return status, bad, kesum, omax, vmax


@njit(cache=True, error_model="numpy", nogil=True, inline="always")
def wall_torques(tw, n_moving):
    """(moving, fixed) wall torque of this step, summed serially in a fixed order."""
    tq_move = 0.0
    for m in range(n_moving):
        tq_move += tw[0, m]
    tq_fixed = 0.0
    for m in range(n_moving, tw.shape[1]):
        tq_fixed += tw[0, m]
    return tq_move, tq_fixed


@njit(cache=True, error_model="numpy", nogil=True)
def moving_torque_sum(tw, n_moving):
    """Torque on the moving wall summed over the steps of a run: sum of tw[1, :n_moving]."""
    total = 0.0
    for m in range(n_moving):
        total += tw[1, m]
    return total


@njit(cache=True, error_model="numpy", nogil=True, inline="always")
def write_sample(row, t, tq_move, tq_fixed, kesum, omax, ncontact, vmax):
    """One row of the time series (layout S_*)."""
    row[S_TIME] = t
    row[S_TORQUE] = tq_move
    row[S_TORQUE_FIXED] = tq_fixed
    row[S_KE] = kesum
    row[S_OVERLAP] = omax
    row[S_CONTACTS] = ncontact
    row[S_MAXSPEED] = vmax


@njit(cache=True, error_model="numpy", nogil=True)
def build(parts, params, flow, lists, scratch, omega):
    """Neighbour build at the wall angle wst[0] and what follows it: the flow at each disk,
    cleared glued torques, the one-thread integration runs. Returns (status, run count)."""
    P = parts.P
    wst = parts.wst
    status = rebuild(parts, params, lists, wst[0], omega)
    if status != OK:
        return status, 0
    wst[1] = wst[0]
    wst[3] += 1.0
    sample_flow(P, params.n_mobile, params.prm, flow)
    parts.tw[0, :] = 0.0
    return OK, serial_runs(lists.rstart, params.n_mobile, P.shape[0], scratch.runs)


@njit(cache=True, error_model="numpy", nogil=True)
def finish(parts, params, lists, omega):
    """End of a run: idle moving-wall disks to the wall's angle, torque sum into wst[2]."""
    wst = parts.wst
    place_idle_moving_wall(parts.P, params.n_mobile, params.wall_r, params.wall_th0, wst[0],
                           omega, params.prm[SECTOR], lists.rstart)
    wst[2] = moving_torque_sum(parts.tw, params.n_moving)


@njit(cache=True, error_model="numpy", nogil=True)
def run_steps(nsteps, dt, omega, sample_every, resume, t0, parts, params, flow, lists,
              scratch, samples):
    """Advance ``nsteps`` steps of ``dt`` with the moving wall at ``omega`` (rad/s).

    ``parts.wst`` holds [wall angle phi, phi at the last build, torque sum over these
    steps, neighbour builds so far]; the torque sum is that of tw[1] (summed per glued
    particle over the steps, then over the particles).
    Returns (status, steps done, samples written, bad value). ``resume`` skips the opening
    half kick when a previous call stopped for more list capacity (state at a half step).
    This is the reference one-thread loop (DemRaft.serial_loop; the engine runs a team of
    one instead, which is faster); team_stepper.run_steps_team splits the same steps between
    threads with bit-identical results.
    """
    # the inlined kernels take their arrays one by one: see kernels.pair_forces_range
    P = parts.P
    A = parts.A
    ref = parts.ref
    ext = parts.ext
    wst = parts.wst
    tw = parts.tw
    prm = params.prm
    cos_s = params.cos_s
    sin_s = params.sin_s
    has_ext = params.has_ext
    n_mobile = params.n_mobile
    n_moving = params.n_moving
    uc = flow.uc
    start = lists.start
    nbr = lists.nbr
    shift = lists.shift
    act = lists.act
    H = lists.H
    rstart = lists.rstart
    rk = lists.rk
    FO = scratch.FO
    FJ = scratch.FJ
    SH = scratch.SH
    ovl = scratch.ovl
    ke = scratch.ke
    runs = scratch.runs
    skin_half2 = (0.5 * prm[SKIN]) ** 2
    cw = math.cos(omega * dt)
    sw = math.sin(omega * dt)
    wall_rmax = 0.0
    for m in range(params.wall_r.size):
        wall_rmax = max(wall_rmax, params.wall_r[m])
    moved = 0
    sample_flow(P, n_mobile, prm, flow)
    if resume:
        moved = 1
    else:
        moved = kick_drift(P, A, ref, n_mobile, n_moving, dt, omega, cw, sw, skin_half2)
    if not resume:
        wst[0] += omega * dt
    nsamp = 0
    tw[1, :] = 0.0
    wst[2] = 0.0
    nruns = serial_runs(rstart, n_mobile, P.shape[0], runs)
    for step in range(nsteps):
        if moved > 0 or wall_rmax * abs(wst[0] - wst[1]) > 0.5 * prm[SKIN]:
            status, nruns = build(parts, params, flow, lists, scratch, omega)
            if status != OK:
                finish(parts, params, lists, omega)
                return status, step, nsamp, 0.0
        final = step == nsteps - 1
        record = final or (step + 1) % sample_every == 0
        mode = MODE_FINAL if final else MODE_STEP
        ncontact = pair_forces_range(0, n_mobile, P, start, nbr, shift, act, H, FO, rk, FJ,
                                     SH, act, SHARES_DIRECT, ovl, dt, prm, cos_s, sin_s,
                                     params.lub)
        moved = integrate_runs(runs, 0, nruns, P, A, ref, ext, has_ext, n_mobile, n_moving,
                               FO, rstart, FJ, SH, False, prm, uc, dt, mode, record, ke, tw,
                               omega, cw, sw, skin_half2)
        if not final:
            wst[0] += omega * dt
        if record:
            tq_move, tq_fixed = wall_torques(tw, n_moving)
            status, bad, kesum, omax, vmax = check_sample(P, n_mobile, ovl, ke, prm, dt)
            if nsamp < samples.shape[0]:
                write_sample(samples[nsamp], t0 + (step + 1) * dt, tq_move, tq_fixed, kesum,
                             omax, ncontact, vmax)
                nsamp += 1
            if status != OK:
                finish(parts, params, lists, omega)
                return status, step + 1, nsamp, bad
    finish(parts, params, lists, omega)
    return OK, nsteps, nsamp, 0.0


@njit(cache=True, error_model="numpy", nogil=True)
def prime(parts, params, flow, lists, scratch, omega):
    """Neighbour build and accelerations at the current state (no motion); returns status."""
    status, nruns = build(parts, params, flow, lists, scratch, omega)
    if status != OK:
        return status
    P = parts.P
    n_mobile = params.n_mobile
    FO = scratch.FO
    FJ = scratch.FJ
    SH = scratch.SH
    pair_forces_range(0, n_mobile, P, lists.start, lists.nbr, lists.shift, lists.act,
                      lists.H, FO, lists.rk, FJ, SH, lists.act, SHARES_DIRECT, scratch.ovl,
                      0.0, params.prm, params.cos_s, params.sin_s, params.lub)
    integrate_runs(scratch.runs, 0, nruns, P, parts.A, parts.ref, parts.ext, params.has_ext,
                   n_mobile, params.n_moving, FO, lists.rstart, FJ, SH, False, params.prm,
                   flow.uc, 0.0, MODE_ACCEL, True, scratch.ke, parts.tw, omega, 1.0, 0.0,
                   1.0)
    finish(parts, params, lists, omega)
    return OK
