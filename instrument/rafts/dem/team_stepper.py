"""The time loop on a team of threads that stay inside one compiled loop for a whole run.

Each of ``nteam`` threads (the caller's and nteam - 1 Python threads, all running nogil
numba code, started once per run) owns an angular slice of the disks: the pairs they own (a
share balanced by the threads' measured speeds) and their integration, with the glued
particles of the slice. The threads meet through point-to-point flags (sync.py), well
under a microsecond each, against microseconds of fork and join for each of the two numba
parallel regions a step would need. The step itself is described in
team_segment; a run (team_run) is a sequence of segments, from one neighbour build to the
next, with the build shared by the threads (team_build) and the next segment's plan made
by thread 0 (team_plan) in between. Builds are rare (a disk must move half the skin).

Every thread takes the same decisions from the same shared numbers (the counts of disks past
half the skin and of contacts, each thread's in its own row of ``red``, summed in a fixed
order once every thread has signalled), so the team never disagrees on when to stop. Each
thread adds the torques on its own glued particles to their running sums (tw[1]); on
sampled steps thread 0 alone sums this step's wall torques, checks the health of the run
and writes the sample.

The arithmetic of every particle and pair is that of stepper.run_steps, in the same order,
so one thread and a team give bit-identical results.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit

from granular_raft.instrument.rafts.dem.bundles import (
    Flow,
    Lists,
    Params,
    Particles,
    Scratch,
    Team,
)
from granular_raft.instrument.rafts.dem.kernels import (
    INTEGRATE_BLOCKS,
    MODE_FINAL,
    MODE_STEP,
    SHARES_BY_PAIR,
    integrate_runs,
    kick_drift,
    pair_forces_range,
    sample_flow,
)
from granular_raft.instrument.rafts.dem.layout import (
    ABORTED,
    CH_CHECKED,
    CH_DONE,
    CH_PAIRS,
    N_CHANNELS,
    NEED_BUILD,
    OK,
    R_CONTACTS,
    R_CYCLES,
    R_MOVED,
    R_STATUS,
    RED_COLS,
    SKIN,
)
from granular_raft.instrument.rafts.dem.stepper import (
    check_sample,
    finish,
    wall_torques,
    write_sample,
)
from granular_raft.instrument.rafts.dem.sync import (
    abort_team,
    cycle_counter,
    new_flags,
    signal,
    wait_for,
)
from granular_raft.instrument.rafts.dem.team_build import barrier, team_build
from granular_raft.instrument.rafts.dem.team_plan import (
    owner_split,
    owner_work,
    plan_runs,
    update_speed,
)

O_STATUS, O_STEP, O_NSAMP, O_BAD = range(4)  # thread 0's report in out


@njit(cache=True, error_model="numpy", nogil=True)
def team_segment(tid, nteam, team, epoch0, step0, nsteps, dt, omega, sample_every, t0,
                 wall_rmax, parts, params, flow, lists, scratch, samples, nsamp0):
    """Thread ``tid``'s part of steps step0, step0 + 1, ... until a build is due or the end;
    returns (status, next step, epoch).

    The state is at a half step on entry (the opening kick done) and a build, if one was
    due at step0, is done; the step channels stand at ``epoch0``. Every thread returns the
    same status and step; a status of NEED_BUILD asks for a neighbour build before the next
    step. Thread 0 writes (status, next step, samples written, bad value) to team.out and
    the wall angle to wst[0]. The wall torques accumulate in tw[1], per glued particle.

    Step e of the segment: wait until every thread is DONE with step e - 1 (positions
    final, counts published); own pairs; signal PAIRS; integrate the own interior runs;
    wait for every thread's PAIRS (the shares written into the boundary particles' slots,
    and the reads of their positions, are then finished); integrate the boundary runs;
    publish the count of disks past half the skin; signal DONE. A sampled step adds a check
    by thread 0 (CHECKED).
    """
    # the inlined kernels take their arrays one by one: see kernels.pair_forces_range
    flags = team.flags
    red = team.red
    own = team.own
    runs = team.runs
    trun = team.trun
    out = team.out
    P = parts.P
    A = parts.A
    ref = parts.ref
    ext = parts.ext
    wst = parts.wst
    tw = parts.tw
    prm = params.prm
    lub = params.lub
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
    via = scratch.via
    ovl = scratch.ovl
    ke = scratch.ke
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
    epoch = epoch0
    while step < nsteps:
        if epoch > epoch0:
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
                               rk, FJ, SH, via, SHARES_BY_PAIR, ovl, dt, prm, cos_s, sin_s,
                               lub)
        if own[tid, 3] > own[tid, 2]:
            nc += pair_forces_range(own[tid, 2], own[tid, 3], P, start, nbr, shift, act, H,
                                    FO, rk, FJ, SH, via, SHARES_BY_PAIR, ovl, dt, prm, cos_s,
                                    sin_s, lub)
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
        wst[0] = phi
    return status, step, epoch


@njit(cache=True, error_model="numpy", nogil=True)
def team_run(tid, nteam, team, must_build, nsteps, dt, omega, sample_every, t0, wall_rmax,
             parts, params, flow, lists, scratch, samples):
    """Thread ``tid``'s part of a whole run: segments of steps, with the neighbour builds
    (team_build) and the plan of each segment (team_plan, by thread 0) between them.

    The threads stay in this compiled loop from the first step to the last: starting a
    Python thread per segment, and planning in numpy, cost more than the build itself.
    Thread 0 leaves the report in team.out: (status, steps done, samples written, bad
    value).
    """
    flags = team.flags
    red = team.red
    own = team.own
    out = team.out
    speed = team.speed
    start = lists.start
    n_mobile = params.n_mobile
    longest = max(1, -(-n_mobile // INTEGRATE_BLOCKS))
    step = 0
    nsamp = 0
    epoch = 0  # of the step channels
    bepoch = 0  # of CH_BUILD
    status = OK
    while True:
        if must_build:
            status, bepoch = team_build(tid, nteam, team, bepoch, parts, params, flow, lists,
                                        omega)
            if status != OK:
                if tid == 0:
                    out[O_BAD] = 0.0
                break
        if tid == 0:
            own[:, :] = owner_split(start, n_mobile, speed / speed.sum())
            plan_runs(parts.P, own, start, lists.nbr, lists.rstart, scratch.via, lists.act,
                      longest, team.runs, team.trun)
        red[tid, R_CYCLES] = 0
        bepoch += 1
        if not barrier(flags, tid, nteam, bepoch):
            status = ABORTED
            break
        first = step
        status, step, epoch = team_segment(tid, nteam, team, epoch, step, nsteps, dt, omega,
                                           sample_every, t0, wall_rmax, parts, params, flow,
                                           lists, scratch, samples, nsamp)
        bepoch += 1
        if not barrier(flags, tid, nteam, bepoch):  # every thread's cycles are in
            status = ABORTED
            break
        if tid == 0:
            nsamp = int(out[O_NSAMP])
            update_speed(speed, owner_work(start, own), red[:, R_CYCLES].astype(np.float64),
                         step - first)
        if status != NEED_BUILD:
            break
        must_build = True
    if tid == 0:
        out[O_STATUS] = status
        out[O_STEP] = step
        out[O_NSAMP] = nsamp
    return status


def _run_team(nteam: int, team: Team, args: tuple) -> None:
    """Run team_run on nteam threads (this one is thread 0); re-raise a worker's error."""
    errors: list[BaseException] = []

    def worker(tid: int) -> None:
        try:
            team_run(tid, nteam, team, *args)
        except BaseException as exc:  # release the others, report after the join
            errors.append(exc)
            abort_team(team.flags)

    threads = [threading.Thread(target=worker, args=(t,), daemon=True)
               for t in range(1, nteam)]
    for th in threads:
        th.start()
    worker(0)
    for th in threads:
        th.join()
    if errors:
        raise errors[0]


def run_steps_team(nteam: int, nsteps: int, dt: float, omega: float, sample_every: int,
                   resume: bool, t0: float, parts: Particles, params: Params, flow: Flow,
                   lists: Lists, scratch: Scratch, samples: np.ndarray,
                   speed: np.ndarray | None = None) -> tuple[int, int, int, float]:
    """stepper.run_steps on a team of ``nteam`` threads: same arguments, same returns.

    ``speed`` (nteam floats, updated in place) carries the threads' measured speeds from
    one call to the next, so that the work is split by what each core delivers.
    scratch.via (int8, one per listed pair) is where each pair's partner share goes (see
    team_plan.plan_runs).
    """
    if speed is None or speed.size != nteam:
        speed = np.ones(nteam)
    P = parts.P
    wst = parts.wst
    n_mobile = params.n_mobile
    half_skin = 0.5 * float(params.prm[SKIN])
    wall_r = params.wall_r
    wall_rmax = max(0.0, float(wall_r.max())) if wall_r.size else 0.0
    sample_flow(P, n_mobile, params.prm, flow)
    if resume:
        moved = 1
    else:
        moved = kick_drift(P, parts.A, parts.ref, n_mobile, params.n_moving, dt, omega,
                           math.cos(omega * dt), math.sin(omega * dt), half_skin * half_skin)
        wst[0] += omega * dt
    wst[2] = 0.0
    parts.tw[1, :] = 0.0
    must_build = moved > 0 or wall_rmax * abs(wst[0] - wst[1]) > half_skin
    team = Team(flags=new_flags(nteam, N_CHANNELS), red=np.zeros((nteam, RED_COLS), np.int64),
                own=np.zeros((nteam, 4), np.int64),
                runs=np.zeros((P.shape[0] + 2 * nteam, 2), np.int64),
                trun=np.zeros((nteam, 3), np.int64), out=np.zeros(4), speed=speed)
    _run_team(nteam, team, (must_build, nsteps, dt, omega, sample_every, t0, wall_rmax,
                            parts, params, flow, lists, scratch, samples))
    finish(parts, params, lists, omega)
    out = team.out
    return int(out[O_STATUS]), int(out[O_STEP]), int(out[O_NSAMP]), float(out[O_BAD])
