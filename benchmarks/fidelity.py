"""Speed against error: each rung of the raft-model ladder against the face-value DEM raft.

Audit points are the face-value runs of ``benchmarks/dem_rheometer.py face-value`` (CSR at a
speed Omega, the raft's share of the torque = instrument minus the blank over the same window,
paired block means, with its standard error), read from benchmarks/results/. Each cheaper rung
is run through the same CSR window at the same speeds, its raft share measured the same way,
and compared: relative error and difference in standard errors. Speed: instrument seconds per
wall second in lock-step (CSR at the first audit speed); for face value, the face-value runs'
own sim time over wall time. Prints a table, or one JSON object per rung with --json (keys
rung, scene, instrument_s_per_wall_s, max_rel_torque_error, audit). Asserts nothing::

    python benchmarks/fidelity.py [--face-value FILE ...] [--rung dem-calibrated=SCENE] [--json]
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import click
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from dem_rheometer import steady_csr  # noqa: E402
from results_io import RESULTS, save_result  # noqa: E402

DEFAULT_RUNGS = ("dem-calibrated=raft-dem-calibrated-0.75",)
SPEED_SIM_S = 20.0
"""Sim time timed for a cheap rung's speed (s)."""


def audit_points(files: list[Path]) -> tuple[str, list[dict], float]:
    """(scene, audit points by speed, face value's instrument s per wall s) from face-value
    results files; the newest file wins for a speed measured twice."""
    points: dict[float, dict] = {}
    sim_s = wall_s = 0.0
    scene = None
    for path in sorted(files):
        data = json.loads(path.read_text(encoding="utf-8"))
        command = data["command"]
        name = command.split("--scene ")[1].split()[0] if "--scene " in command else None
        for p in data["figures"]["speeds"]:
            if "instrument_minus_blank_n_m" not in p:
                continue  # an older file, compared with the steady blank
            scene = scene or name
            mean, se = p["instrument_minus_blank_n_m"]
            points[p["speed_rad_s"]] = {"speed_rad_s": p["speed_rad_s"], "face_value_n_m": mean,
                                        "face_value_se_n_m": se, "file": path.name}
            sim_s += p["instrument"]["sim_s"]
            wall_s += p["instrument"]["wall_s"]
    if not points:
        raise click.ClickException("no face-value results with paired blank blocks; run "
                                   "`python benchmarks/dem_rheometer.py face-value --save`")
    return scene, [points[s] for s in sorted(points)], sim_s / wall_s


def raft_share(scene: str, speed: float, strain: float) -> tuple[float, float]:
    """The raft's share of the torque in CSR at ``speed``: instrument minus blank, paired."""
    rung = steady_csr(scene, speed, strain, period_s=2e-3)
    blank = steady_csr("blank", speed, strain, period_s=2e-3)
    paired = np.array(rung["torque_block_means_n_m"]) - np.array(blank["torque_block_means_n_m"])
    return float(paired.mean()), float(paired.std(ddof=1) / math.sqrt(paired.size))


def lockstep_speed(scene: str, speed: float) -> float:
    """Instrument s per wall s in CSR at ``speed`` after a warm-up second."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    emu.rheometer.set_mode("CSR")
    emu.rheometer.set_motor(True)
    emu.rheometer.set_speed_setpoint(speed)
    emu.process(1.0)
    start = time.perf_counter()
    emu.process(SPEED_SIM_S)
    return SPEED_SIM_S / (time.perf_counter() - start)


@click.command()
@click.option("--face-value", "files", multiple=True, type=click.Path(exists=True,
              dir_okay=False, path_type=Path),
              help="face-value results files (default: all in benchmarks/results)")
@click.option("--rung", "rungs", multiple=True, default=DEFAULT_RUNGS, show_default=True,
              help="NAME=SCENE of a rung to audit")
@click.option("--strain", default=4.0, show_default=True,
              help="strain window, as the face-value runs (same settle and blocks)")
@click.option("--json", "as_json", is_flag=True, help="one JSON object per rung")
@click.option("--save/--no-save", "keep", default=False)
def main(files: tuple[Path, ...], rungs: tuple[str, ...], strain: float, as_json: bool,
         keep: bool) -> None:
    from granular_raft.instrument import jit_cache

    jit_cache.refresh()
    found = list(files) or sorted(RESULTS.glob("*-dem-rheometer-face-value.json"))
    scene, audit, face_speed = audit_points(found)
    rows = [{"rung": "dem", "scene": scene, "instrument_s_per_wall_s": face_speed,
             "max_rel_torque_error": 0.0,
             "audit": [dict(p, rung_n_m=p["face_value_n_m"], rung_se_n_m=p["face_value_se_n_m"],
                            rel_error=0.0, difference_sigma=0.0) for p in audit]}]
    for spec in rungs:
        name, _, rung_scene = spec.partition("=")
        checked = []
        for p in audit:
            mean, se = raft_share(rung_scene, p["speed_rad_s"], strain)
            diff = mean - p["face_value_n_m"]
            checked.append(dict(p, rung_n_m=mean, rung_se_n_m=se,
                                rel_error=diff / p["face_value_n_m"],
                                difference_sigma=diff / math.hypot(se, p["face_value_se_n_m"])))
        rows.append({"rung": name, "scene": rung_scene,
                     "instrument_s_per_wall_s": lockstep_speed(rung_scene,
                                                               audit[0]["speed_rad_s"]),
                     "max_rel_torque_error": max(abs(c["rel_error"]) for c in checked),
                     "audit": checked})
    if as_json:
        for row in rows:
            click.echo(json.dumps(row))
    else:
        click.echo(f"{'rung':<16} {'scene':<28} {'inst s / wall s':>15} {'speed-up':>9} "
                   f"{'max |error|':>11}   audit points (Omega: rung vs face value)")
        for row in rows:
            points = "; ".join(f"{c['speed_rad_s']:g} rad/s: {c['rung_n_m']:.3e} vs "
                               f"{c['face_value_n_m']:.3e} N m ({100 * c['rel_error']:+.1f} %, "
                               f"{c['difference_sigma']:+.1f} sig)" for c in row["audit"])
            click.echo(f"{row['rung']:<16} {row['scene']:<28} "
                       f"{row['instrument_s_per_wall_s']:>15.3g} "
                       f"{row['instrument_s_per_wall_s'] / face_speed:>9.3g} "
                       f"{100 * row['max_rel_torque_error']:>10.1f} %   {points}")
    if keep:
        note = ("Audit points: CSR at the face-value speeds, raft share = instrument - blank "
                "over the same window (paired blocks). Face value's speed is its runs' sim "
                "time over wall time (including the controller's settling).")
        path = save_result("fidelity", {"rungs": rows}, note)
        click.echo(f"wrote {path}", err=True)


if __name__ == "__main__":
    main()
