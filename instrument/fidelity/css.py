"""Controlled-stress steps from rest, the fidelity ladder's CSS measurement.

A face-value DEM run reaches about 0.3 s of sim time in a quarter of an hour, while the rotor
(moment of inertia about 1e-4 kg m^2) and the liquid need tens of seconds to reach a steady
speed at the paper's torques. So a CSS audit point is the start of a step: torque M applied
at rest, the rotor's speed Omega(t) and angle recorded over ``seconds``, summarised by the
speed over the last fifth of the window (mean and SE of LAST_FIFTH_BLOCKS block means; the
speed still rises there, so the SE holds that trend and is an upper bound of the noise) and
the angle at its end. Over this window the raft is sheared to a strain of order 1e-2: the
comparison checks a rung's start-up (the raft's elastic loading, its yield) against the
grains', not its steady flow (that is the torque ramp's job, ramp.py).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from granular_raft.instrument.fidelity.csr import AVERAGING_PERIOD_S, block_mean

CSS_SECONDS = 0.3
"""Sim time of a step (s): what a face-value run covers in about 15 min of a 2-core host."""
LAST_FIFTH_BLOCKS = 5
"""Block means over the last fifth of the step."""


def css_summary(omega_rad_s: np.ndarray, angle_rad: np.ndarray) -> dict[str, float]:
    """Speed over the last fifth of a step's evenly spaced samples (mean, SE) and the final
    angle."""
    omega = np.asarray(omega_rad_s, float)
    last = omega[-(omega.size // 5):] if omega.size >= 5 else omega[:0]
    if last.size < LAST_FIFTH_BLOCKS:
        raise ValueError(f"a step's last fifth needs at least {LAST_FIFTH_BLOCKS} samples; "
                         f"got {last.size}")
    mean, se = block_mean(last, LAST_FIFTH_BLOCKS)
    return {"last_fifth_omega_rad_s": mean, "last_fifth_omega_se_rad_s": se,
            "final_angle_rad": float(np.asarray(angle_rad, float)[-1])}


def css_from_rest(scene: Path | str, torque_n_m: float, seconds: float = CSS_SECONDS,
                  period_s: float = AVERAGING_PERIOD_S) -> dict:
    """CSS at ``torque_n_m`` from rest for ``seconds``: the trace (sampled every
    ``period_s``), its summary (:func:`css_summary`), sim and wall time. A DEM raft's sector
    torques are recorded too (``raft_torque_n_m``)."""
    from granular_raft.instrument.emulator import Emulator

    if not (math.isfinite(seconds) and seconds >= LAST_FIFTH_BLOCKS * 5 * period_s):
        raise ValueError(f"a CSS step of {seconds!r} s is too short: at least "
                         f"{LAST_FIFTH_BLOCKS * 5 * period_s:g} s at a period of {period_s:g} s")
    emu = Emulator(scene)
    rheo = emu.rheometer
    rheo.set_mode("CSS")
    rheo.set_motor(True)
    rheo.set_torque_setpoint(torque_n_m)
    started = time.perf_counter()
    rows = []
    for _ in range(round(seconds / period_s)):
        emu.process(period_s)
        sectors = getattr(emu.raft, "sector_torques_n_m", None)  # DEM rafts only
        rows.append((emu.sim_time_s, rheo.true_speed_rad_s(), rheo.angle_rad(),
                     sum(sectors.values()) if sectors else math.nan))
    t, omega, angle, raft = (np.array(c) for c in zip(*rows, strict=True))
    return {"torque_n_m": torque_n_m, "seconds": seconds, "time_s": t.tolist(),
            "omega_rad_s": omega.tolist(), "angle_rad": angle.tolist(),
            "raft_torque_n_m": raft.tolist(), **css_summary(omega, angle),
            "sim_s": emu.sim_time_s, "wall_s": time.perf_counter() - started}
