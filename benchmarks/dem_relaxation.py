"""Stress relaxation of a DEM sector after its wall stops: the raft's own rearrangement time.

A sector is sheared at gamma_m t_c = --rate (the drag towards the linear surface flow, as
`rheo sim flow-curve`) for --shear-strain strain units; then the wall and the liquid stop
at once and the wall torque is followed for --relax capillary times t_c. Printed per seed
and pooled: the stress while flowing (mean over the last strain unit), the residual stress
it relaxes to (mean over the last fifth of the relaxation), the times at which the stress
in excess of that residual has fallen to 1/2 and to 1/e, and the decay at 1, 3, 10, 30, 100
t_c. docs/dem.md ("The missing dissipation") uses these times against the rearrangement
time that an inertial-number law with the paper's eta_s would need (~300 t_c). Asserts
nothing::

    python benchmarks/dem_relaxation.py [--scene raft-dem-0.76] [--rate 1e-2] [--seeds 1,2]
        [--sector 0.15] [--shear-strain 2] [--relax 200] [--window 0.5] [--save]
"""

from __future__ import annotations

import math
import os
import sys
import time

import click
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

MARKS_T_C = (1.0, 3.0, 10.0, 30.0, 100.0)


def relax_one(cfg, seed: int, rate: float, shear_strain: float, relax_t_c: float,
              window_t_c: float) -> dict:
    """One seed: shear, stop, follow; stresses in N/m (tau = -T / (2 pi R^2))."""
    from granular_raft.instrument.flowcurve.spec import (
        capillary_time_s,
        moving_wall_radius_m,
        wall_speed_rad_s,
    )
    from granular_raft.instrument.rafts.dem.bench import couette_flow
    from granular_raft.instrument.rafts.dem.model import build_sector

    t_cpu = time.process_time()
    raft, _ = build_sector(cfg, seed)
    raft.threads = 1
    t_c = capillary_time_s(cfg)
    omega = wall_speed_rad_s(cfg, rate)
    r_move = moving_wall_radius_m(cfg)
    scale = -1.0 / (2.0 * math.pi * r_move**2)
    flow = couette_flow(cfg, omega)
    per_strain = max(1, round(t_c / (rate * raft.dt_s)))  # steps per strain unit
    chunk = max(1, per_strain // 20)
    flowing = []
    for _ in range(math.ceil(shear_strain * 20)):
        res = raft.run(chunk, raft.dt_s, omega, flow, sample_every=chunk)
        flowing.append(scale * res.wall_torque_n_m)
    tau_flow = float(np.mean(flowing[-20:]))
    n_win = max(1, round(window_t_c * t_c / raft.dt_s))
    n_out = math.ceil(relax_t_c / window_t_c)
    times = (np.arange(n_out) + 0.5) * n_win * raft.dt_s / t_c
    tau = np.zeros(n_out)
    for k in range(n_out):
        res = raft.run(n_win, raft.dt_s, 0.0, None, sample_every=n_win)
        tau[k] = scale * res.wall_torque_n_m
    residual = float(tau[int(0.8 * n_out):].mean())
    excess = (tau - residual) / (tau_flow - residual)
    return {"seed": seed, "n_mobile": raft.n_mobile, "dt_s": raft.dt_s,
            "tau_flow_over_sigma": tau_flow / cfg.sigma_n_m,
            "tau_residual_over_sigma": residual / cfg.sigma_n_m,
            "t_half_t_c": first_below(times, excess, 0.5),
            "t_1_over_e_t_c": first_below(times, excess, math.exp(-1.0)),
            "excess_at_t_c": {f"{m:g}": float(np.interp(m, times, excess)) for m in MARKS_T_C
                              if m <= times[-1]},
            # the curve at 40 log-spaced times (the windows themselves are many thousands)
            "curve_times_t_c": (marks := np.geomspace(times[0], times[-1], 40)).tolist(),
            "curve_tau_over_sigma": (np.interp(marks, times, tau) / cfg.sigma_n_m).tolist(),
            "cpu_s": time.process_time() - t_cpu}


def first_below(times: np.ndarray, excess: np.ndarray, level: float) -> float:
    """First time (t_c) the excess stress is below ``level`` (linear between windows); the
    first window's mid-time when it is below already there (the decay is not resolved: the
    time is at most one window)."""
    below = np.nonzero(excess < level)[0]
    if below.size == 0:
        return float("nan")
    k = int(below[0])
    if k == 0:
        return float(times[0])
    t0, t1, e0, e1 = times[k - 1], times[k], excess[k - 1], excess[k]
    return float(t0 + (level - e0) * (t1 - t0) / (e1 - e0))


@click.command()
@click.option("--scene", default="raft-dem-0.76", show_default=True)
@click.option("--gap", default="outer", show_default=True)
@click.option("--rate", default=1e-2, show_default=True, help="gamma_m t_c while shearing")
@click.option("--seeds", default="1,2", show_default=True,
              help="offsets added to the scene's sector seed")
@click.option("--sector", default=0.15, show_default=True, help="sector angle, rad")
@click.option("--shear-strain", default=2.0, show_default=True)
@click.option("--relax", default=200.0, show_default=True, help="followed for this many t_c")
@click.option("--window", default=0.5, show_default=True, help="torque averaged per window, t_c")
@click.option("--save/--no-save", "keep", default=False)
def main(scene: str, gap: str, rate: float, seeds: str, sector: float, shear_strain: float,
         relax: float, window: float, keep: bool) -> None:
    from granular_raft.instrument.flowcurve.spec import sector_config
    from granular_raft.instrument.rafts.dem.scene_io import load_dem_scene

    cfg, base_seed, name = load_dem_scene(scene, gap)
    cfg = sector_config(cfg, sector)
    runs = []
    for offset in (int(s) for s in seeds.split(",")):
        run = relax_one(cfg, base_seed + offset - 1, rate, shear_strain, relax, window)
        runs.append(run)
        marks = "  ".join(f"{k} t_c: {v:.3f}" for k, v in run["excess_at_t_c"].items())
        click.echo(f"seed {run['seed']}: {run['n_mobile']} disks, tau/sigma flowing "
                   f"{run['tau_flow_over_sigma']:.4f}, residual "
                   f"{run['tau_residual_over_sigma']:.4f}"
                   f"; excess down to 1/2 at {run['t_half_t_c']:.2f} t_c, to 1/e at "
                   f"{run['t_1_over_e_t_c']:.2f} t_c; excess {marks}; {run['cpu_s']:.0f} CPU s")
    if any(r["t_half_t_c"] <= 0.5 * window for r in runs):
        click.echo(f"note: the excess fell below 1/2 within the first window: the decay is "
                   f"faster than --window {window:g} t_c (not resolved)")
    halves = [r["t_half_t_c"] for r in runs]
    es = [r["t_1_over_e_t_c"] for r in runs]
    click.echo(f"pooled: t_1/2 = {np.mean(halves):.2f} t_c, t_1/e = {np.mean(es):.2f} t_c "
               f"(seeds' spread {np.ptp(halves):.2f}, {np.ptp(es):.2f})")
    if keep:
        figures = {"scene": name, "gap": gap, "rate_gamma_m_t_c": rate, "sector_angle_rad": sector,
                   "shear_strain": shear_strain, "relax_t_c": relax, "window_t_c": window,
                   "t_half_t_c_mean": float(np.mean(halves)),
                   "t_1_over_e_t_c_mean": float(np.mean(es)), "runs": runs}
        note = ("Wall and liquid stopped at once after steady shearing; excess stress = "
                "(tau - residual) / (tau_flowing - residual), residual the mean of the last "
                "fifth of the relaxation.")
        click.echo(f"wrote {save_result('dem-relaxation', figures, note)}", err=True)


if __name__ == "__main__":
    main()
