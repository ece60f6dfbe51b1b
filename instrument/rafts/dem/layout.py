"""Column layout of the engine's packed arrays and indices of its parameter vector.

Particles are packed one row each (``P``, 8 doubles: one cache line, so that a neighbour's
data is one memory access) and the float parameters into one vector (``prm``); bundles.py
groups these and the other arrays for the kernels. Module-level integers are compile-time
constants in numba.
"""

from __future__ import annotations

# particle rows P[i, :]
X, Y, VX, VY, W, RAD, INV_M, INV_I = range(8)
P_COLS = 8

# force rows: FO[i, :] the sum over the pairs that disk i owns; SH[i, :] the sum of the
# partner shares that particle i receives; FJ[rk[k], :] the force of pair k on its partner j
# (in j's frame, seam rotation applied) and the torque on j, stored at the pair's slot in
# the reverse list so that each particle's shares are contiguous (used by a team for its
# boundary particles, and by the packing)
FX, FY, TQ = range(3)
F_COLS = 3
# FJ rows carry a fourth column: the partner's index (as a float), written with the share,
# so that the integrator sums all shares in one flat pass without a per-particle inner loop
FJ_PARTNER = 3
FJ_COLS = 4

# pair history H[:, k]: tangential spring (m) and rolling spring (rad), one row each so
# that the rolling row is never touched when rolling resistance is off
HT, HR = range(2)
H_COLS = 2

# sample rows written by the stepper
S_TIME, S_TORQUE, S_TORQUE_FIXED, S_KE, S_OVERLAP, S_CONTACTS, S_MAXSPEED = range(7)
S_COLS = 7

# parameter vector prm[...]; LUB_C, LUB_RANGE, LUB_MIN, LUB_T: lubrication (contact.py), its
# coefficient lubrication_factor * 6 pi eta (Pa s), range and smallest gap (fractions of
# R_i + R_j), the tangential term's coefficient (Pa s, 0 without it); LUB_C = 0 switches
# lubrication off
(K_N, K_T_RATIO, ZETA_N, G_T_RATIO, MU, MU_R, HERTZ, HERTZ_REF, COH_F, COH_RANGE,
 DRAG_C, DRAG_ROT_C, SECTOR, COS_S, SIN_S, SKIN, R_BACK_IN, R_BACK_OUT, BACKSTOP,
 GRID_R0, GRID_DR, GRID_NR, GRID_NT, GRID_DT, U_R0, U_DRINV, U_N, OVERLAP_STOP,
 R_ESC_IN, R_ESC_OUT, SIGMA, LUB_C, LUB_RANGE, LUB_MIN, LUB_T) = range(35)
N_PRM = 35

# status codes returned by the stepper (the last two only inside the team stepper)
OK, ERR_OVERLAP, ERR_NONFINITE, ERR_ESCAPED, ERR_CAPACITY, ERR_SPEED, NEED_BUILD, ABORTED = (
    range(8))

# a team of threads (team_stepper, team_build): columns of its shared integer table
# red[t, :] (one 64-byte row per thread, each written by its own thread only) ...
(R_CONTACTS, R_MOVED, R_STATUS, R_CYCLES, R_NONFINITE, R_OVERFLOW, R_PAIRS) = range(7)
RED_COLS = 8
# ... and its flag channels (sync.py), each with its own epoch count
CH_PAIRS, CH_DONE, CH_CHECKED, CH_BUILD = range(4)
N_CHANNELS = 4
