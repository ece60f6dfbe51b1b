"""Steady state of the raft-covered cell, and how far the paper's data reduction is from it.

The coupled steady problem at a cylinder speed Omega: the Bingham raft (quasi-static, exact
shooting per gap) with the liquid's top-cell angular velocities under it, and the liquid's
steady flow with its surface moving with the raft. A fixed-point iteration between the two
converges because the raft is far stiffer than the liquid's pull on it.

From it, :func:`shortcut_errors` measures the two shortcuts of the paper's reduction on a
torque ramp: the narrow-gap formulas (tau = M / (4 pi R^2), gamma_m = R Omega / e, with
e/R = 0.15 and partial yielding) and the blank subtraction (the liquid under a moving raft does
not flow as under a clean surface).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

from granular_raft.instrument.cell.liquid import LiquidFlow
from granular_raft.instrument.rafts.bingham.config import BinghamRaftConfig
from granular_raft.instrument.rafts.bingham.solve import REL_TOL, march_tables, solve_gap

GAP_NAMES = ("inner", "outer")


@dataclass(frozen=True)
class SteadyRaftState:
    """Steady torques on the cylinder (N m, resisting) and the raft's profile."""

    speed_rad_s: float
    raft_torque_n_m: float
    liquid_torque_n_m: float
    raft_omega_rad_s: np.ndarray
    iterations: int

    @property
    def total_torque_n_m(self) -> float:
        return self.raft_torque_n_m + self.liquid_torque_n_m


class SteadyRaftCell:
    """The coupled steady raft + liquid problem of one scene's cell."""

    def __init__(self, raft_liquid: LiquidFlow, raft: BinghamRaftConfig) -> None:
        self._liquid = raft_liquid
        self._raft = raft
        modal = raft_liquid.modal()
        self._gaps = [modal.raft_gap_bins(gap) for gap in GAP_NAMES]
        self._tables = [march_tables(g.faces_m) for g in self._gaps]
        self._conductance = np.asarray(modal.raft_conductance_n_m_s, dtype=float)
        self._guess = [0.0, 0.0]

    def raft_only_torque_n_m(self, speed_rad_s: float) -> float:
        """Raft torque with no liquid underneath (G = 0): the pure Bingham double gap."""
        return self._raft_torque(speed_rad_s, np.zeros_like(self._conductance),
                                 np.zeros_like(self._conductance))[0]

    def _raft_torque(self, speed: float, conductance: np.ndarray,
                     omega_top: np.ndarray) -> tuple[float, np.ndarray]:
        omega_raft = np.zeros_like(self._conductance)
        total = 0.0
        info = np.zeros(2)
        for k, (name, gap, (_, inv_area, len_over_r)) in enumerate(
                zip(GAP_NAMES, self._gaps, self._tables, strict=True)):
            out = np.zeros(gap.index.shape[0])
            torque = solve_gap(speed, inv_area, len_over_r, self._raft.law(name).row(),
                               np.ascontiguousarray(conductance[gap.index]),
                               np.ascontiguousarray(omega_top[gap.index]), out,
                               self._guess[k], info, REL_TOL)
            self._guess[k] = torque
            omega_raft[gap.index] = out
            total += torque
        return total, omega_raft

    def solve(self, speed_rad_s: float, tol: float = 1e-10, max_iter: int = 200
              ) -> SteadyRaftState:
        """Steady coupled state at cylinder speed ``speed_rad_s`` (> 0)."""
        omega_top = self._liquid.steady_response(
            speed_rad_s, np.zeros_like(self._conductance)).surface_omega_rad_s
        iterations = 0
        while True:
            iterations += 1
            raft_torque, omega_raft = self._raft_torque(speed_rad_s, self._conductance,
                                                        omega_top)
            state = self._liquid.steady_response(speed_rad_s, omega_raft)
            change = np.max(np.abs(state.surface_omega_rad_s - omega_top))
            omega_top = state.surface_omega_rad_s
            if change <= max(tol * abs(speed_rad_s), 1e-15):
                break
            if iterations >= max_iter:
                raise RuntimeError(
                    f"raft-liquid iteration did not converge at {speed_rad_s} rad/s")
        return SteadyRaftState(speed_rad_s, raft_torque, state.cylinder_torque_n_m, omega_raft,
                               iterations)

    def speed_at_torque_rad_s(self, torque_n_m: float) -> float:
        """Steady Omega under an imposed total torque (0 if the raft does not yield)."""
        if self.solve(1e-9).total_torque_n_m >= torque_n_m:
            return 0.0
        high = 1e-3
        while self.solve(high).total_torque_n_m < torque_n_m:
            high *= 4.0
        return optimize.brentq(lambda w: self.solve(w).total_torque_n_m - torque_n_m,
                               1e-9, high, xtol=1e-14, rtol=1e-11)


@dataclass(frozen=True)
class ShortcutErrors:
    """Relative errors of fitted tau_0 and eta_s against the model's values."""

    narrow_gap_tau0: float
    narrow_gap_eta_s: float
    total_tau0: float
    total_eta_s: float
    speeds_rad_s: np.ndarray


def _fit(speeds: np.ndarray, stresses: np.ndarray, radius_m: float,
         gap_m: float) -> tuple[float, float]:
    fit = stats.linregress(speeds * radius_m / gap_m, stresses)
    return float(fit.intercept), float(fit.slope)


def shortcut_errors(cell: SteadyRaftCell, clean_liquid: LiquidFlow, raft: BinghamRaftConfig,
                    torques_n_m: np.ndarray, radius_m: float, gap_m: float) -> ShortcutErrors:
    """Errors of the paper's reduction on the model's exact steady states.

    Narrow gap: the raft-only torque (no liquid) reduced with the narrow-gap formulas. Total:
    the coupled model's total torque at each steady Omega, minus the clean blank at that Omega,
    reduced the same way (what the procedure measures, without noise or inertia).
    """
    area = 4.0 * math.pi * radius_m**2
    blank_per_speed = clean_liquid.steady_torque_per_speed_n_m_s()
    speeds = np.array([cell.speed_at_torque_rad_s(m) for m in torques_n_m])
    flowing = speeds > 0
    if flowing.sum() < 3:
        raise ValueError("fewer than three of the torques make the raft flow")
    speeds = speeds[flowing]
    torques = np.asarray(torques_n_m, dtype=float)[flowing]
    raft_only = np.array([cell.raft_only_torque_n_m(w) for w in speeds])
    tau0_ng, eta_ng = _fit(speeds, raft_only / area, radius_m, gap_m)
    tau0_tot, eta_tot = _fit(speeds, (torques - blank_per_speed * speeds) / area, radius_m,
                             gap_m)
    tau0, eta = raft.yield_stress_n_m, raft.surface_viscosity_n_s_m
    return ShortcutErrors(narrow_gap_tau0=tau0_ng / tau0 - 1, narrow_gap_eta_s=eta_ng / eta - 1,
                          total_tau0=tau0_tot / tau0 - 1, total_eta_s=eta_tot / eta - 1,
                          speeds_rad_s=speeds)
