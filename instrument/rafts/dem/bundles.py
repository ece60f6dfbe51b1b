"""The arrays and constants that the compiled kernels take, grouped by role.

numba passes a NamedTuple by value: its scalars arrive as values and its arrays as array
structs, as separate arguments would, so a kernel can take a few bundles instead of some
fifty positional arguments. ``Buffers`` makes the array bundles (anew after ``grow``, which
replaces the pair arrays), ``DemRaft`` the parameters and the flow of each run, and
``team_stepper`` its team's tables.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Particles(NamedTuple):
    """What moves: particle rows and their history, and the running state of the walls."""

    P: np.ndarray  # (n_total, P_COLS) rows X, Y, VX, VY, W, RAD, INV_M, INV_I (layout.py)
    A: np.ndarray  # (n_total, 3) accelerations x, y and angular at the last evaluation
    ref: np.ndarray  # (n_total, 2) float32 positions at the last neighbour build
    ext: np.ndarray  # (max(n_mobile, 1), 3) external force (N) and torque (N m) on disks
    wst: np.ndarray  # (4,) wall angle, that angle at the last build, torque sum, builds
    tw: np.ndarray  # (2, n_glued) torque on each glued particle: this step, over the run


class Params(NamedTuple):
    """Constants of a run: the parameter vector, counts, the seam and the moving wall."""

    prm: np.ndarray  # (N_PRM,) float parameters, indices K_N ... SIGMA of layout.py
    n_mobile: int  # free disks, rows 0 .. n_mobile - 1
    n_moving: int  # glued disks of the moving wall, the rows after the free disks
    cos_s: float  # cosine and sine of the sector angle: the seam rotation
    sin_s: float
    has_ext: bool  # Particles.ext is loaded (else it is not read)
    wall_r: np.ndarray  # (n_moving,) radius of each moving glued disk (m)
    wall_th0: np.ndarray  # (n_moving,) its angle at wall angle 0 (rad)
    # lubrication constants (lubrication.lubrication_args) or None when it is off: a
    # type, not a value, so that the loops are compiled without it then
    lub: tuple[float, float, float, float] | None


class Flow(NamedTuple):
    """The liquid surface flow: its table (flow.surface_grid) and its value at each disk."""

    ugrid: np.ndarray  # u_theta / r (1/s) on a grid uniform in r^2
    wgrid: np.ndarray  # the liquid's spin (rad/s) on the same grid
    uc: np.ndarray  # (max(n_mobile, 1), 2) both at each disk, sampled at each build


class Lists(NamedTuple):
    """The neighbour list (CSR half list with history), its cell grid and build scratch."""

    cell_of: np.ndarray  # (n_total,) cell of each particle
    cell_start: np.ndarray  # (n_cells + 1,) CSR starts of the cells in cell_list
    cell_list: np.ndarray  # (n_total,) particles sorted by cell
    tmp_j: np.ndarray  # (n_mobile, width) int32 candidate partners of each disk
    tmp_s: np.ndarray  # (n_mobile, width) int8 their seam shifts
    tmp_n: np.ndarray  # (n_mobile,) candidate count of each disk
    start: np.ndarray  # (n_mobile + 1,) CSR starts of each owner's pairs
    nbr: np.ndarray  # (capacity,) int32 partner of pair k
    shift: np.ndarray  # (capacity,) int8 seam shift of the partner: -1, 0, +1
    act: np.ndarray  # (capacity,) int8 1 while the pair is in range
    H: np.ndarray  # (H_COLS, capacity) spring history: tangential (m), rolling (rad)
    old_start: np.ndarray  # the previous list, whose histories a build carries over
    old_nbr: np.ndarray
    old_H: np.ndarray
    rstart: np.ndarray  # (n_total + 1,) CSR starts of the reverse list (pairs by partner)
    rk: np.ndarray  # (capacity,) int32 slot of pair k in the reverse list


class Scratch(NamedTuple):
    """Per-step sums and buffers, written and read within a step or a sample interval."""

    FO: np.ndarray  # (n_mobile, F_COLS) sum over each disk's own pairs
    FJ: np.ndarray  # (capacity, FJ_COLS) partner shares at their reverse-list slots
    SH: np.ndarray  # (n_total, F_COLS) partner shares summed, cleared when read
    via: np.ndarray  # (capacity,) int8, team only: 1 = pair k's share goes through FJ
    ovl: np.ndarray  # (n_mobile,) largest overlap fraction of each owner since a sample
    ke: np.ndarray  # (n_mobile,) kinetic energy of each disk at a sampled step
    runs: np.ndarray  # (INTEGRATE_BLOCKS + n_glued + 1, 2) one thread's integration runs


class Team(NamedTuple):
    """Shared tables of a team of threads (team_stepper); each row is one thread's."""

    flags: np.ndarray  # sync.new_flags: the flag channels and the abort word
    red: np.ndarray  # (nteam, RED_COLS) counts each thread publishes (layout.R_*)
    own: np.ndarray  # (nteam, 4) pair owner ranges lo:hi, lo2:hi2 (team_plan.owner_split)
    runs: np.ndarray  # (n_total + 2 nteam, 2) integration runs of all threads
    trun: np.ndarray  # (nteam, 3) a thread's early runs trun[t,0]:[t,1], late [t,1]:[t,2]
    out: np.ndarray  # (4,) thread 0's report: status, steps, samples, bad value
    speed: np.ndarray  # (nteam,) measured relative speed of each thread
