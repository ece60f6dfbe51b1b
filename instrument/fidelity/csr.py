"""Steady controlled-rate runs on the emulator, block-averaged: the measurement every rung of
the fidelity ladder is audited with.

A CSR run at speed Omega: the speed controller settles for at least ROTOR_SETTLE_S (and one
strain unit), then ``strain`` strain units (gamma = R Omega t / e) are recorded in steps of
the averaging period and cut into consecutive blocks. The raft's share of the torque is the
run's torque minus the blank's over the same window of the same CSR start, block by block:
the liquid spins up over its viscous time (~12 s, longer than a face-value DEM run), and the
paired difference cancels that trend (docs/fidelity.md).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

ROTOR_SETTLE_S = 0.4
"""Sim time the speed controller needs to settle from rest (bandwidth 30 rad/s: e^-12)."""
AVERAGING_PERIOD_S = 2e-3
"""Averaging step of a rung without a coupling period of its own (the DEM raft's default)."""


def block_means(values: np.ndarray, blocks: int = 5) -> np.ndarray:
    """Means of ``blocks`` consecutive, nearly equal parts (numpy's array_split)."""
    return np.array([p.mean() for p in np.array_split(np.asarray(values, float), blocks)])


def block_mean(values: np.ndarray, blocks: int = 5) -> tuple[float, float]:
    """Mean and standard error from ``blocks`` consecutive block means."""
    means = block_means(values, blocks)
    return float(means.mean()), float(means.std(ddof=1) / math.sqrt(blocks))


def steady_csr(scene: Path | str, speed: float, strain: float, settle_strain: float = 1.0,
               blocks: int = 5, period_s: float | None = None) -> dict:
    """CSR at ``speed`` (rad/s): the instrument's torque (trace means) and the raft's torque
    per exchange, block-averaged over ``strain`` strain units after ``settle_strain`` strain
    units (and at least ROTOR_SETTLE_S). ``period_s``: the averaging step, by default the
    raft's coupling period (a scene without a raft needs it given)."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    rheo = emu.rheometer
    rheo.set_mode("CSR")
    rheo.set_motor(True)
    rheo.set_speed_setpoint(speed)
    rheo.set_trace_period(rheo.control_period_s)  # a trace row per control period
    gap = emu.scene.geometry["outer_gap_m"]
    radius = emu.scene.geometry["cylinder_radius_m"]
    per_strain = gap / (radius * speed)  # s of sim time per strain unit (mean shear rate)
    started = time.perf_counter()
    emu.process(max(settle_strain * per_strain, ROTOR_SETTLE_S))
    rows, raft = [], []
    period = period_s or emu.raft.coupling_period_s
    n = max(blocks, round(strain * per_strain / period))
    for _ in range(n):
        rows.append(emu.process(period)["rheometer"])
        sectors = getattr(emu.raft, "sector_torques_n_m", None)  # DEM rafts only
        raft.append(sum(sectors.values()) if sectors else 0.0)
    trace = np.concatenate(rows)
    torque, torque_se = block_mean(trace[:, 1], blocks)
    raft_mean, raft_se = block_mean(np.array(raft), blocks)
    return {"speed_rad_s": speed, "torque_n_m": torque, "torque_se_n_m": torque_se,
            "raft_torque_n_m": raft_mean, "raft_torque_se_n_m": raft_se,
            "measured_speed_rad_s": float(trace[:, 2].mean()), "sim_s": emu.sim_time_s,
            "wall_s": time.perf_counter() - started, "strain": strain,
            "coupling_period_s": period, "disks": getattr(emu.raft, "particle_count", 0),
            "torque_block_means_n_m": block_means(trace[:, 1], blocks).tolist()}


def raft_share(scene: Path | str, speed: float, strain: float) -> tuple[float, float]:
    """The raft's share of the torque (N m) in CSR at ``speed`` and its SE: the run's block
    means minus the blank's over the same window (paired)."""
    rung = steady_csr(scene, speed, strain, period_s=AVERAGING_PERIOD_S)
    blank = steady_csr("blank", speed, strain, period_s=AVERAGING_PERIOD_S)
    paired = np.array(rung["torque_block_means_n_m"]) - np.array(blank["torque_block_means_n_m"])
    return float(paired.mean()), float(paired.std(ddof=1) / math.sqrt(paired.size))


def lockstep_speed(scene: Path | str, speed: float, seconds: float = 20.0) -> float:
    """Instrument s per wall s in lock-step CSR at ``speed`` over ``seconds`` of sim time,
    after a warm-up second."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    emu.rheometer.set_mode("CSR")
    emu.rheometer.set_motor(True)
    emu.rheometer.set_speed_setpoint(speed)
    emu.process(1.0)
    start = time.perf_counter()
    emu.process(seconds)
    return seconds / (time.perf_counter() - start)
