"""The Bingham raft's compiled fast path: its exchange inside the rotor kernel's loop.

The raft is solved quasi-statically once per liquid period (its coupling period) at the
rotor's present speed, by exact shooting in each gap (:mod:`.solve`), and handed to the rotor
as a linearisation (torque, sensitivity). At rest (|Omega| within the stick band) it is solved
at +-band: those torques are the static yield torques of Karnopp's stick, and the side the
drive pushes toward gives the linearisation. Doing this in Python once per liquid period would
cost more than the physics, hence one compiled loop (:func:`advance_bingham`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from granular_raft.instrument.cell.liquid import surface_omega
from granular_raft.instrument.devices.rheometer import kernel as rk
from granular_raft.instrument.rafts.bingham.solve import REL_TOL, solve_gap

C_BAND = 0      # Karnopp stick band (rad/s)
N_CONSTS = 1
GAP_ORDER = ("inner", "outer")
"""Row order of the per-gap arrays (index, laws, guess)."""


class BinghamTables(NamedTuple):
    """March tables of both gaps and the solver's work arrays.

    inv_area, len_over_r (2, n + 1, S): per gap, segment and sub-step (see
    :func:`.solve.march_tables`); index (2, n) int64: liquid bin of each march position, from
    the cylinder to the fixed wall; conductance (n_bins,): the liquid's G_j; march_g,
    march_wl, march_out (n,): work; info (2,): the solver's sensitivity and call count;
    consts (N_CONSTS,): the stick band; laws (2, N_LAW): per gap its law (solve.law_row);
    guess (2,): last wall torque per gap. Gaps in GAP_ORDER.
    """

    inv_area: np.ndarray
    len_over_r: np.ndarray
    index: np.ndarray
    conductance: np.ndarray
    march_g: np.ndarray
    march_wl: np.ndarray
    march_out: np.ndarray
    info: np.ndarray
    consts: np.ndarray
    laws: np.ndarray
    guess: np.ndarray


@njit(cache=True)
def _solve_both(omega: float, fstate: np.ndarray, raft: rk.RaftIO, t: BinghamTables) -> float:
    """Raft torque on the cylinder (N m) at cylinder speed ``omega``, both gaps.

    Fills the raft's bin angular velocities and the sensitivity slot S_RAFT_SENS.
    """
    total = 0.0
    sens = 0.0
    n = t.index.shape[1]
    for gap in range(2):
        for j in range(n):
            t.march_g[j] = t.conductance[t.index[gap, j]]
            t.march_wl[j] = raft.omega_liquid[t.index[gap, j]]
        torque = solve_gap(omega, t.inv_area[gap], t.len_over_r[gap], t.laws[gap], t.march_g,
                           t.march_wl, t.march_out, t.guess[gap], t.info, REL_TOL)
        t.guess[gap] = torque
        for j in range(n):
            raft.omega_raft[t.index[gap, j]] = t.march_out[j]
        total += torque
        sens += t.info[0]
    fstate[rk.S_RAFT_SENS] = sens
    return total


@njit(cache=True)
def bingham_exchange(fstate: np.ndarray, raft: rk.RaftIO, t: BinghamTables) -> None:
    """Solve the raft for the coming period at the rotor's speed fstate[S_OMEGA]; write the
    coupling slots and the raft's bin speeds. Reads the liquid under the raft from
    raft.omega_liquid and the drive's side from fstate[S_DRIVE_LAST]."""
    band = t.consts[C_BAND]
    fstate[rk.S_RAFT_STICK] = band
    omega = fstate[rk.S_OMEGA]
    if abs(omega) > band:
        fstate[rk.S_RAFT_TORQUE] = _solve_both(omega, fstate, raft, t)
        fstate[rk.S_RAFT_OMEGA] = omega
        return
    neg = _solve_both(-band, fstate, raft, t)
    sens_neg = fstate[rk.S_RAFT_SENS]
    pos = _solve_both(band, fstate, raft, t)
    fstate[rk.S_RAFT_STATIC_POS] = pos
    fstate[rk.S_RAFT_STATIC_NEG] = neg
    if fstate[rk.S_DRIVE_LAST] >= 0.0:
        fstate[rk.S_RAFT_TORQUE] = pos
        fstate[rk.S_RAFT_OMEGA] = band
    else:  # solve again on the backward side so the bins hold that profile
        fstate[rk.S_RAFT_TORQUE] = _solve_both(-band, fstate, raft, t)
        fstate[rk.S_RAFT_SENS] = sens_neg
        fstate[rk.S_RAFT_OMEGA] = -band


@njit(cache=True)
def start_bingham(rotor: rk.RotorArrays, liquid: rk.LiquidArrays, raft: rk.RaftIO,
                  t: BinghamTables) -> None:
    """Solve the raft for the present state (at power-on, before the first liquid period)."""
    surface_omega(liquid.amplitudes, liquid.surface_matrix, raft.omega_liquid)
    bingham_exchange(rotor.fstate, raft, t)


@njit(cache=True, nogil=True)
def advance_bingham(n_steps: int, rotor: rk.RotorArrays, liquid: rk.LiquidArrays,
                    raft: rk.RaftIO, rng: np.random.Generator, trace_out: np.ndarray,
                    t: BinghamTables) -> int:
    """``n_steps`` control periods: the rotor kernel's loop up to each exchange, then the
    raft solved for the next coupling period; returns n_steps."""
    done = 0
    while done < n_steps:
        done += rk.advance(n_steps - done, rotor, liquid, raft, rng, trace_out)
        if rotor.istate[rk.I_EXCHANGE_DUE]:
            bingham_exchange(rotor.fstate, raft, t)
            rotor.istate[rk.I_EXCHANGE_DUE] = 0
    return n_steps
