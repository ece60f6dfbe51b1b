"""The constitutive (Bingham) raft behind the raft-model seam.

Physics and assumptions: :mod:`.solve` (exact shooting per gap, no regularisation of the
yield); configuration: :mod:`.config`; the compiled exchange inside the rotor loop:
:mod:`.kernel`. The model carries no particles; its snapshot is its angular velocity field
per liquid bin.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from granular_raft.instrument.devices.rheometer import kernel as rk
from granular_raft.instrument.rafts.base import CompiledRaft, RaftCell, RaftCoupling, RaftSnapshot
from granular_raft.instrument.rafts.bingham.config import (
    BinghamRaftConfig,
    bingham_config_from_section,
)
from granular_raft.instrument.rafts.bingham.kernel import (
    C_BAND,
    GAP_ORDER,
    N_CONSTS,
    BinghamTables,
    advance_bingham,
    bingham_exchange,
    start_bingham,
)
from granular_raft.instrument.rafts.bingham.solve import N_LAW, march_tables


class BinghamRaft:
    """tau = tau_0 + eta_s gamma_dot across both gaps, solved at every liquid period.

    The law of each gap is the config's ``law(gap)``: one Bingham law for a ``bingham``
    scene; the calibrated raft may give Herschel-Bulkley laws (tau = tau_0 + K gamma_dot^n)
    and a law per gap.
    """

    key: ClassVar[str] = "bingham"
    surface: ClassVar[str] = "raft"

    @staticmethod
    def parse(section: Mapping[str, Any], scene: Mapping[str, Any],
              source: str) -> BinghamRaftConfig:
        return bingham_config_from_section(section, scene["liquid"], source)

    @classmethod
    def build(cls, config: BinghamRaftConfig, cell: RaftCell, liquid_period_s: float,
              seed: int) -> BinghamRaft:
        return cls(config, cell, liquid_period_s)

    def __init__(self, config: BinghamRaftConfig, cell: RaftCell,
                 liquid_period_s: float) -> None:
        gaps = [cell.gaps[name] for name in GAP_ORDER]
        if gaps[0][1].shape != gaps[1][1].shape:
            raise ValueError("the Bingham raft needs the same number of bins in both gaps")
        tables = [march_tables(faces) for faces, _ in gaps]
        n = gaps[0][1].shape[0]
        consts = np.zeros(N_CONSTS)
        consts[C_BAND] = config.stick_speed_rad_s
        laws = np.zeros((len(GAP_ORDER), N_LAW))
        for row, name in enumerate(GAP_ORDER):
            laws[row] = config.law(name).row()
        self.config = config
        self.cell = cell
        self.tables = BinghamTables(
            inv_area=np.ascontiguousarray(np.stack([t[1] for t in tables])),
            len_over_r=np.ascontiguousarray(np.stack([t[2] for t in tables])),
            index=np.ascontiguousarray(np.stack([index for _, index in gaps]).astype(np.int64)),
            conductance=np.ascontiguousarray(cell.conductance_n_m_s, dtype=np.float64),
            march_g=np.zeros(n), march_wl=np.zeros(n), march_out=np.zeros(n), info=np.zeros(2),
            consts=consts, laws=laws, guess=np.zeros(2),
        )
        self.coupling_period_s = float(liquid_period_s)
        self.omega_raft_rad_s = np.zeros(cell.n_bins)
        self.compiled = CompiledRaft(advance_bingham, start_bingham, self.tables)
        self._last = RaftCoupling()

    def reset(self) -> RaftCoupling:
        self.tables.guess[:] = 0.0
        self.omega_raft_rad_s[:] = 0.0
        self._last = RaftCoupling(stick_speed_rad_s=self.config.stick_speed_rad_s)
        return self._last

    def exchange(self, period_s: float, omega_now_rad_s: float, omega_mean_rad_s: float,
                 liquid_omega_rad_s: np.ndarray, drive_n_m: float) -> RaftCoupling:
        """The same solve as the compiled path, from Python (for checks of the seam)."""
        fstate = np.zeros(rk.N_FSTATE)
        fstate[rk.S_OMEGA] = omega_now_rad_s
        fstate[rk.S_DRIVE_LAST] = drive_n_m
        # a solve away from rest leaves the static torques of the last stick solve in force
        fstate[rk.S_RAFT_STATIC_POS] = self._last.static_forward_n_m
        fstate[rk.S_RAFT_STATIC_NEG] = self._last.static_backward_n_m
        io = rk.RaftIO(self.omega_raft_rad_s, np.ascontiguousarray(liquid_omega_rad_s))
        bingham_exchange(fstate, io, self.tables)
        self._last = RaftCoupling(
            torque_n_m=float(fstate[rk.S_RAFT_TORQUE]),
            sensitivity_n_m_s=float(fstate[rk.S_RAFT_SENS]),
            omega_ref_rad_s=float(fstate[rk.S_RAFT_OMEGA]),
            stick_speed_rad_s=float(fstate[rk.S_RAFT_STICK]),
            static_forward_n_m=float(fstate[rk.S_RAFT_STATIC_POS]),
            static_backward_n_m=float(fstate[rk.S_RAFT_STATIC_NEG]),
        )
        return self._last

    def static_yield_torque_n_m(self) -> float:
        """Smallest cylinder torque (N m) that makes the raft flow, without liquid: each gap
        yields first where its stress T / (2 pi r^2) is largest, at its smaller radius."""
        return sum(2.0 * math.pi * self.config.law(name).yield_stress_n_m
                   * float(np.min(self.cell.gaps[name][0])) ** 2 for name in GAP_ORDER)

    def sample(self) -> dict[str, Any]:
        """The raft as this model runs it (SCENE:RAFT?): scales, each gap's law, static yield."""
        laws = {name: {"yield_stress_n_m": law.yield_stress_n_m, "consistency": law.consistency,
                       "flow_index": law.flow_index,
                       **({"knot_stress_n_m": list(law.knot_stress_n_m),
                           "knot_rate_1_s": list(law.knot_rate_1_s)} if law.knot_rate_1_s
                          else {})}
                for name, law in ((n, self.config.law(n)) for n in GAP_ORDER)}
        return {"phi": self.config.phi, "sigma_n_m": self.config.sigma_n_m,
                "capillary_time_s": self.config.capillary_time_s, "laws": laws,
                "static_yield_torque_n_m": self.static_yield_torque_n_m(),
                "describe": self.describe()}

    def describe(self) -> str:
        law = self.config.law("outer")
        return (f"bingham raft (phi = {self.config.phi:g}): tau_0 = {law.yield_stress_n_m:.4g} "
                f"N/m, eta_s = {law.consistency:.4g} N s/m")

    def snapshot(self, time_s: float) -> RaftSnapshot:
        return RaftSnapshot(time_s, bin_centres_m=self.cell.bin_centres_m.copy(),
                            omega_rad_s=self.omega_raft_rad_s.copy())
