"""The time loop on a team of threads that stay inside one compiled loop between builds.

Each of ``nteam`` threads (the caller's and nteam - 1 Python threads, all running nogil
numba code) owns an angular slice of the disks: the pairs they own (a share balanced by the
threads' measured speeds) and their integration, with the glued particles of the slice. The
threads meet through point-to-point flags (sync.py), well under a microsecond each, against
several microseconds of fork and join for each of the two numba parallel regions a step
would need. The step itself is described in team_segment.

Every thread takes the same decisions from the same shared numbers (the counts of disks past
half the skin and of contacts, each thread's in its own row of ``red``, summed in a fixed
order once every thread has signalled), so the team never disagrees on when to stop. Each
thread adds the torques on its own glued particles to their running sums (tw[1]); on
sampled steps thread 0 alone sums this step's wall torques, checks the health of the run
and writes the sample. When a neighbour build is due, the segment ends and the caller
builds the list (no team thread spinning meanwhile) and starts the next segment; builds are
rare (about one per 1,300 steps in the benchmark).

The arithmetic of every particle and pair is that of stepper.run_steps, in the same order,
so one thread and a team give bit-identical results.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit

from instrument.dem.kernels import (
    INTEGRATE_BLOCKS,
    MODE_FINAL,
    MODE_STEP,
    SHARES_BY_PAIR,
    integrate_runs,
    kick_drift,
    pair_forces_range,
    sample_flow,
)
from instrument.dem.layout import (
    ABORTED,
    N_MOBILE,
    N_MOVING,
    NEED_BUILD,
    OK,
    SKIN,
    X,
    Y,
)
from instrument.dem.stepper import (
    build,
    check_sample,
    finish,
    wall_torques,
    write_sample,
)
from instrument.dem.sync import abort_team, cycle_counter, new_flags, signal, wait_for

R_CONTACTS, R_MOVED, R_STATUS, R_CYCLES = 0, 1, 2, 3  # columns of red (64 bytes a row)
RED_COLS = 8
O_STATUS, O_STEP, O_NSAMP, O_BAD, O_PHI = range(5)
CH_PAIRS, CH_DONE, CH_CHECKED = range(3)  # flag channels
N_CHANNELS = 3  # thread 0's report in out


@njit(cache=True, error_model="numpy", nogil=True)
def team_segment(tid, nteam, flags, red, own, runs, trun, out, step0, nsteps, dt, omega,
                 sample_every, t0, P, A, ref, ext, has_ext, iprm, prm, cos_s, sin_s,
                 wall_rmax, wst, uc, start, nbr, shift, act, H, rk, FO, FJ, SH, via,
                 rstart, ovl, ke, tw, samples, nsamp0):
    """Thread ``tid``'s part of steps step0, step0 + 1, ... until a build is due or the end.

    The state is at a half step on entry (the opening kick done) and a build, if one was
    due at step0, is done. Thread 0 writes (status, next step, samples written, bad value,
    wall angle) to ``out``; a status of NEED_BUILD asks for a neighbour build before
    ``next step``. The wall torques accumulate in tw[1], per glued particle.

    Step e of the segment: wait until every thread is DONE with step e - 1 (positions
    final, counts published); own pairs; signal PAIRS; integrate the own interior runs;
    wait for every thread's PAIRS (the shares written into the boundary particles' slots,
    and the reads of their positions, are then finished); integrate the boundary runs;
    publish the count of disks past half the skin; signal DONE. A sampled step adds a check
    by thread 0 (CHECKED).
    """
    n_mobile = iprm[N_MOBILE]
    n_moving = iprm[N_MOVING]
    half_skin = 0.5 * prm[SKIN]
    skin_half2 = half_skin * half_skin
    cw = math.cos(omega * dt)
    sw = math.sin(omega * dt)
    r0 = trun[tid, 0]
    r_mid = trun[tid, 1]
    r1 = trun[tid, 2]
    phi = wst[0]
    phi_build = wst[1]
    nsamp = nsamp0
    status = OK
    bad = 0.0
    step = step0
    epoch = 0
    while step < nsteps:
        if epoch > 0:
            if not wait_for(flags, CH_DONE, tid, nteam, epoch, -1):
                status = ABORTED
                break
            moved = 0
            for t in range(nteam):
                moved += red[t, R_MOVED]
            if moved > 0 or wall_rmax * abs(phi - phi_build) > half_skin:
                status = NEED_BUILD
                break
        epoch += 1
        final = step == nsteps - 1
        record = final or (step + 1) % sample_every == 0
        mode = MODE_FINAL if final else MODE_STEP
        tick = cycle_counter()
        nc = pair_forces_range(own[tid, 0], own[tid, 1], P, start, nbr, shift, act, H, FO,
                               rk, FJ, SH, via, SHARES_BY_PAIR, ovl, dt, prm, cos_s, sin_s)
        if own[tid, 3] > own[tid, 2]:
            nc += pair_forces_range(own[tid, 2], own[tid, 3], P, start, nbr, shift, act, H,
                                    FO, rk, FJ, SH, via, SHARES_BY_PAIR, ovl, dt, prm, cos_s,
                                    sin_s)
        red[tid, R_CONTACTS] = nc
        signal(flags, CH_PAIRS, tid, nteam, epoch)
        mv = integrate_runs(runs, r0, r_mid, P, A, ref, ext, has_ext, n_mobile, n_moving, FO,
                            rstart, FJ, SH, False, prm, uc, dt, mode, record, ke, tw, omega,
                            cw, sw, skin_half2)
        busy = cycle_counter() - tick
        if not wait_for(flags, CH_PAIRS, tid, nteam, epoch, -1):
            status = ABORTED
            break
        tick = cycle_counter()
        mv += integrate_runs(runs, r_mid, r1, P, A, ref, ext, has_ext, n_mobile, n_moving,
                             FO, rstart, FJ, SH, True, prm, uc, dt, mode, record, ke, tw,
                             omega, cw, sw, skin_half2)
        red[tid, R_MOVED] = mv
        red[tid, R_CYCLES] += busy + cycle_counter() - tick
        signal(flags, CH_DONE, tid, nteam, epoch)
        if not final:
            phi += omega * dt
        step += 1
        if record:
            if not wait_for(flags, CH_DONE, tid, nteam, epoch, -1):
                status = ABORTED
                break
            if tid == 0:
                ncontact = 0
                for t in range(nteam):
                    ncontact += red[t, R_CONTACTS]
                tq_move, tq_fixed = wall_torques(tw, n_moving)
                st, bad, kesum, omax, vmax = check_sample(P, n_mobile, ovl, ke, prm, dt)
                if nsamp < samples.shape[0]:
                    write_sample(samples[nsamp], t0 + step * dt, tq_move, tq_fixed, kesum,
                                 omax, ncontact, vmax)
                    nsamp += 1
                red[0, R_STATUS] = st
                signal(flags, CH_CHECKED, 0, nteam, epoch)
            elif not wait_for(flags, CH_CHECKED, tid, nteam, epoch, 0):
                status = ABORTED
                break
            if red[0, R_STATUS] != OK:
                status = red[0, R_STATUS]
                break
    if tid == 0:
        out[O_STATUS] = status
        out[O_STEP] = step
        out[O_NSAMP] = nsamp
        out[O_BAD] = bad
        out[O_PHI] = phi
    return status


def owner_split(start: np.ndarray, n_mobile: int, shares: np.ndarray) -> np.ndarray:
    """Each thread's pair owners: rows (lo, hi, lo2, hi2), the ranges lo:hi and lo2:hi2.

    The work of disk i is its listed pairs plus one (about the cost of its integration);
    thread t gets the fraction shares[t] of the total. Thread t < nteam - 1 owns c_t:c_{t+1}
    and the last one 0:c_0 and c_{nteam-1}:n, with c_0 at half the last share. The disks
    are stored by angular column, so the last range runs across the periodic seam and every
    cut lies inside the sector: the pairs that straddle a cut are owned by the thread below
    it, one cut each, instead of one thread owning those of the seam and of its cut.
    """
    nteam = shares.size
    work = start[1:n_mobile + 1] + np.arange(1, n_mobile + 1)
    total = work[-1] if n_mobile else 0
    edges = total * (0.5 * shares[-1] + np.concatenate(([0.0], np.cumsum(shares[:-1]))))
    cuts = np.minimum(np.searchsorted(work, edges, side="left") + 1, n_mobile)
    own = np.zeros((nteam, 4), np.int64)
    for t in range(nteam - 1):
        own[t, 0], own[t, 1] = cuts[t], cuts[t + 1]
    own[-1] = (0, cuts[0], cuts[-1], n_mobile)  # ascending: shares add in owner order
    return own


def owner_work(start: np.ndarray, own: np.ndarray) -> np.ndarray:
    """Work (listed pairs plus one per disk) of each thread's owner ranges."""
    w = start[own[:, 1]] - start[own[:, 0]] + own[:, 1] - own[:, 0]
    return (w + start[own[:, 3]] - start[own[:, 2]] + own[:, 3] - own[:, 2]).astype(float)


def update_speed(speed: np.ndarray, work: np.ndarray, cycles: np.ndarray, steps: int
                 ) -> None:
    """Blend each thread's measured speed (work per cycle) into ``speed`` (in place).

    A thread whose core is slower (or busier) gets a smaller share at the next segment. The
    weight of a measurement grows with its steps, so that short segments barely move it.
    """
    if steps <= 0 or np.any(cycles <= 0) or np.any(work <= 0):
        return
    measured = work / cycles
    measured /= measured.mean()
    weight = min(1.0, steps / 2000.0)
    speed *= 1.0 - weight
    speed += weight * measured


def team_runs(P: np.ndarray, own: np.ndarray, start: np.ndarray, nbr: np.ndarray,
              rstart: np.ndarray, via: np.ndarray, act: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Each thread's particles to integrate, as index runs: (runs, trun).

    Thread t integrates the disks whose pairs it owns (the ranges of ``own``) and the glued
    particles in the same angular range, from the angle of the disk at its first cut to
    that at the next: the partner shares a thread reads were then mostly written by its own
    core, and each wall row splits into a few long runs (no two threads writing into one
    cache line). Glued particles without listed pairs are left out, as in
    kernels.serial_runs. Its boundary particles are those that partner a pair owned by
    another thread (that thread reads their positions and writes into their share slots);
    they are integrated late, after the wait for the other threads' pairs (about 25 disks
    in some 20 short runs a thread in the benchmark: since kernels.integrate_runs loops
    over the runs itself, grouping more disks into fewer late runs no longer pays).
    runs[trun[t, 0]:trun[t, 1]] are t's early runs and runs[trun[t, 1]:trun[t, 2]] its
    late ones. No late run is longer than 1/INTEGRATE_BLOCKS of the disks, so that its
    partner slots and rows stay in the L1 cache between the gather and the kick; early runs
    (no gather) are as long as they come, since a run that starts elsewhere in memory costs
    more than its loop: 42 to 46 early runs a thread became 36 to 38, and the team went from
    45.4 to 44.9 us per step.

    Also sets ``via``: 1 for the pairs whose partner is a boundary particle, whose shares then
    go through FJ (summed by the partner's integration, in slot order); the others are
    added directly to SH by the owner, which is then the partner's thread too. ``act`` is
    set to 1 for every pair, so that each slot of FJ is written at the next step.
    """
    nteam = own.shape[0]
    n_mobile = int(own[-1, 3])
    if n_mobile:
        cut = np.append(own[:-1, 0], own[-1, 2]) % n_mobile  # first disk past each cut
        bounds = np.sort(np.arctan2(P[cut, Y], P[cut, X]) % (2.0 * np.pi))
    else:
        bounds = np.zeros(nteam)
    runs = np.empty((P.shape[0] + 2 * nteam, 2), np.int64)
    trun = np.zeros((nteam, 3), np.int64)
    count = _assign_runs(P, own, start, nbr, rstart, bounds,
                         max(1, -(-n_mobile // INTEGRATE_BLOCKS)), runs, trun, via, act)
    return runs[:count].copy(), trun


@njit(cache=True, error_model="numpy", nogil=True)
def _assign_runs(P, own, start, nbr, rstart, bounds, longest, runs, trun, via, act):
    """team_runs' work: thread of each particle, boundary or not, runs; returns run count."""
    nteam = own.shape[0]
    n_total = P.shape[0]
    n_mobile = own[nteam - 1, 3]
    team_of = np.full(n_total, -1, np.int64)
    for t in range(nteam):
        team_of[own[t, 0]:own[t, 1]] = t
        team_of[own[t, 2]:own[t, 3]] = t
    for g in range(n_mobile, n_total):
        if rstart[g + 1] == rstart[g]:
            continue  # no pairs: not integrated
        if n_mobile == 0:
            team_of[g] = (g * nteam) // n_total
            continue
        th = math.atan2(P[g, Y], P[g, X])
        if th < 0.0:
            th += 2.0 * math.pi
        k = np.searchsorted(bounds, th, side="right")
        team_of[g] = nteam - 1 if k == 0 or k == nteam else k - 1
    boundary = np.zeros(n_total, np.bool_)
    for i in range(n_mobile):
        for q in range(start[i], start[i + 1]):
            j = nbr[q]
            if team_of[j] != team_of[i]:
                boundary[j] = True
    for q in range(start[n_mobile]):
        via[q] = 1 if boundary[nbr[q]] else 0
        act[q] = 1
    count = 0
    for t in range(nteam):
        trun[t, 0] = count
        for side in range(2):
            last = -2
            for i in range(n_total):
                if team_of[i] != t or boundary[i] != (side == 1):
                    continue
                if i == last + 1 and i != n_mobile and (side == 0 or
                                                        i - runs[count - 1, 0] < longest):
                    runs[count - 1, 1] = i + 1
                else:
                    runs[count, 0] = i
                    runs[count, 1] = i + 1
                    count += 1
                last = i
            if side == 0:
                trun[t, 1] = count
        trun[t, 2] = count
    return count


def _run_team(nteam: int, args: tuple) -> None:
    """Run team_segment on nteam threads (this one is thread 0); re-raise a worker's error."""
    flags = args[0]
    errors: list[BaseException] = []

    def worker(tid: int) -> None:
        try:
            team_segment(tid, nteam, *args)
        except BaseException as exc:  # release the others, report after the join
            errors.append(exc)
            abort_team(flags)

    threads = [threading.Thread(target=worker, args=(t,), daemon=True)
               for t in range(1, nteam)]
    for th in threads:
        th.start()
    worker(0)
    for th in threads:
        th.join()
    if errors:
        raise errors[0]


def run_steps_team(nteam, nsteps, dt, omega, sample_every, resume, t0, P, A, ref, ext,
                   has_ext, iprm, prm, cos_s, sin_s, wall_r, wall_th0, wst, ugrid, wgrid,
                   cell_of, cell_start, cell_list, tmp_j, tmp_s, tmp_n, start, nbr, shift,
                   act, H, old_start, old_nbr, old_H, rstart, rk, FO, FJ, SH, ovl, ke, tw,
                   uc, runs, samples, speed=None, via=None):
    """stepper.run_steps on a team of ``nteam`` threads: same arguments, same returns.

    ``via`` (int8, one per listed pair) is the team's own buffer for where each pair's
    partner share goes (see team_runs); a fresh one is made if none is given.

    ``speed`` (nteam floats, updated in place) carries the threads' measured speeds from
    one call to the next, so that the work is split by what each core delivers.
    """
    if speed is None or speed.size != nteam:
        speed = np.ones(nteam)
    if via is None or via.size < nbr.size:
        via = np.zeros(nbr.size, np.int8)
    n_mobile = int(iprm[N_MOBILE])
    n_moving = int(iprm[N_MOVING])
    half_skin = 0.5 * float(prm[SKIN])
    wall_rmax = max(0.0, float(wall_r.max())) if wall_r.size else 0.0
    sample_flow(P, n_mobile, prm, ugrid, wgrid, uc)
    if resume:
        moved = 1
    else:
        moved = kick_drift(P, A, ref, n_mobile, n_moving, dt, omega, math.cos(omega * dt),
                           math.sin(omega * dt), half_skin * half_skin)
        wst[0] += omega * dt
    wst[2] = 0.0
    tw[1, :] = 0.0
    red = np.zeros((nteam, RED_COLS), np.int64)
    out = np.zeros(5)
    step = 0
    nsamp = 0
    must_build = moved > 0 or wall_rmax * abs(wst[0] - wst[1]) > half_skin
    while True:
        if must_build:
            status, _ = build(P, A, ref, n_mobile, prm, cos_s, sin_s, wall_r, wall_th0, wst,
                              omega, ugrid, wgrid, uc, tw, runs, cell_of, cell_start,
                              cell_list, tmp_j, tmp_s, tmp_n, start, nbr, shift, act, H,
                              old_start, old_nbr, old_H, rstart, rk)
            if status != OK:
                finish(P, n_mobile, n_moving, wall_r, wall_th0, wst, omega, prm, rstart, tw)
                return status, step, nsamp, 0.0
        own = owner_split(start, n_mobile, speed / speed.sum())
        team, trun = team_runs(P, own, start, nbr, rstart, via, act)
        red[:, R_CYCLES] = 0
        first = step
        _run_team(nteam, (new_flags(nteam, N_CHANNELS), red, own, team, trun, out,
                          step, nsteps, dt, omega, sample_every, t0, P, A, ref, ext,
                          has_ext, iprm, prm, cos_s, sin_s, wall_rmax, wst, uc, start, nbr,
                          shift, act, H, rk, FO, FJ, SH, via, rstart, ovl, ke, tw, samples,
                          nsamp))
        status = int(out[O_STATUS])
        step = int(out[O_STEP])
        nsamp = int(out[O_NSAMP])
        wst[0] = out[O_PHI]
        update_speed(speed, owner_work(start, own), red[:, R_CYCLES].astype(float),
                     step - first)
        if status == NEED_BUILD:
            must_build = True
            continue
        finish(P, n_mobile, n_moving, wall_r, wall_th0, wst, omega, prm, rstart, tw)
        return status, step, nsamp, float(out[O_BAD])
