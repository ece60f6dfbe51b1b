"""Benchmark of the DEM engine: particle-steps per second of the issue's benchmark scene.

Scene (instrument/scenes/raft-dem-bench.yaml): polydisperse disks at phi 0.75 in the outer
gap between glued walls, drag towards a Couette surface flow, mu = 0.5, linear contacts,
dt = contact time / 50; the moving wall turns at R Omega = 17.5 mm/s (paper, fig. 2a). The
sector is sized for the requested particle count; beyond a full ring the gap is widened.
Compilation (jit_s) and a settling run are kept out of the timed steps.
"""

from __future__ import annotations

import math
import os
import resource
import time
from dataclasses import replace

import numba
import numpy as np

from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.engine import DemRaft
from granular_raft.instrument.rafts.dem.scene_io import load_dem_scene

BENCH_SCENE = "raft-dem-bench"
WALL_SPEED_M_S = 17.5e-3  # paper, fig. 2a: R Omega_inf at M = 6 uN m
SETTLE_STEPS = 2000


def sized_config(cfg: DemConfig, particles: int, phi: float) -> DemConfig:
    """``cfg`` with the sector (and if needed the gap) sized for ``particles`` disks at phi."""
    d, s = cfg.particle_diameter_m, cfg.size_spread
    area = particles * 0.25 * math.pi * d * d * (1 + s * s) / phi
    r_in, r_out = cfg.r_in_m, cfg.r_out_m
    while True:
        per_rad = 0.5 * (r_out**2 - r_in**2) - 0.25 * math.pi * d * (1 + s * s) * (r_in + r_out)
        sector = area / per_rad
        if sector <= 2 * math.pi:
            break
        r_out += 0.1 * (r_out - r_in)
    return replace(cfg, sector_angle_rad=sector, r_out_m=r_out, surface_fraction=phi)


def steal_seconds() -> float | None:
    """CPU time the hypervisor gave to others while this machine's vCPUs wanted to run (s,
    summed over the CPUs, from /proc/stat; None where there is none). On a virtual machine
    it tells a benchmark taken while the host was busy from one taken on a quiet host."""
    try:
        with open("/proc/stat") as stat:
            fields = stat.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def couette_flow(cfg: DemConfig, omega: float):
    """Linear surface flow between the turning wall and the fixed one."""
    r_move = cfg.r_in_m if cfg.moving_wall == "inner" else cfg.r_out_m
    r_fix = cfg.r_out_m if cfg.moving_wall == "inner" else cfg.r_in_m

    def u(r: np.ndarray) -> np.ndarray:
        return r_move * omega * (r - r_fix) / (r_move - r_fix)

    return u


def run_bench(particles: int, phi: float, steps: int, threads: int, cohesion: bool,
              rolling: bool = False, seed: int | None = None,
              settle_steps: int = SETTLE_STEPS, lubrication: float = 0.0) -> dict:
    """Pack, compile, settle, then time ``steps`` steps; returns the figures as a dict.
    ``lubrication``: the scene's lubrication_factor (0: off, the scene as it is)."""
    numba.set_num_threads(threads)
    base, scene_seed, _ = load_dem_scene(BENCH_SCENE)
    cfg = sized_config(base, particles, phi)
    if cohesion:
        cfg = replace(cfg, cohesion_force_factor=0.05, cohesion_range_frac=0.05)
    if rolling:
        cfg = replace(cfg, rolling_friction=0.1)
    if lubrication > 0:
        cfg = replace(cfg, lubrication_factor=float(lubrication))
    t0 = time.perf_counter()
    raft = DemRaft.from_config(cfg, scene_seed if seed is None else seed)
    pack_s = time.perf_counter() - t0
    r_move = cfg.r_in_m if cfg.moving_wall == "inner" else cfg.r_out_m
    omega = WALL_SPEED_M_S / r_move
    flow = couette_flow(cfg, omega)
    t0 = time.perf_counter()
    raft.run(10, raft.dt_s, omega, flow)
    jit_s = time.perf_counter() - t0
    if settle_steps > 0:
        raft.run(settle_steps, raft.dt_s, omega, flow, sample_every=settle_steps)
    builds0 = raft.buf.wst[3]
    steal0 = steal_seconds()
    t0, c0 = time.perf_counter(), time.process_time()
    res = raft.run(steps, raft.dt_s, omega, flow, sample_every=max(1, steps // 20))
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    steal1 = steal_seconds()
    n = raft.n_mobile
    return {
        "particle_steps_per_s": n * steps / wall,
        "jit_s": jit_s,
        "max_overlap_frac": res.max_overlap_frac,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "particles": n,
        "glued_particles": raft.buf.n_total - n,
        "phi": raft.surface_fraction(),
        "steps": steps,
        "settle_steps": settle_steps,
        "simulated_s_before_timing": raft.time_s - steps * raft.dt_s,
        "threads": threads,
        "cohesion": cohesion,
        "rolling_resistance": rolling,
        "lubrication_factor": cfg.lubrication_factor,
        "wall_s": wall,
        "cpu_s": cpu,
        "us_per_step": wall / steps * 1e6,
        "dt_s": raft.dt_s,
        "contact_time_s": raft.contact_time_s,
        "pack_s": pack_s,
        "neighbour_builds": int(raft.buf.wst[3] - builds0),
        "pairs": raft.buf.n_pairs,
        "contacts": res.contact_count,
        "wall_torque_n_m": res.wall_torque_n_m,
        "sector_angle_rad": raft.sector,
        "gap_m": cfg.r_out_m - cfg.r_in_m,
        "threading_layer": numba.threading_layer(),
        "load_average_1min": os.getloadavg()[0],
        "steal_s": None if steal0 is None or steal1 is None else steal1 - steal0,
    }
