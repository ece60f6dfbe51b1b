"""The DEM sector's wall stress from rest against strain, at fixed wall speeds: how fast a
raft packed at rest builds up its flowing stress (the start of a CSS step, docs/fidelity.md).
Reads ``rheo sim dem`` files; prints figures, asserts nothing::

    rheo sim dem raft-dem-0.76 --time 0.05 --wall-speed 2.146 --out r1e-2.h5 --samples 400
    rheo sim dem raft-dem-0.76 --time 0.1 --wall-speed 0.644 --out r3e-3.h5 --samples 400
    rheo sim dem raft-dem-0.76 --time 2.1 --wall-speed 0.02146 --out r1e-4.h5 --samples 2000
    python benchmarks/dem_startup.py r1e-2.h5 r3e-3.h5 r1e-4.h5 [--save]

(wall speeds for gamma_m t_c = 1e-2, 3e-3, 1e-4 in the outer gap; add --threads 2 on two
cores). Stress at the moving wall tau = |T| / (2 pi R^2) (the file's torque is the full
circle's), strain gamma = R Omega t / e, averaged over strain windows [0.8, 1.25] x each
listed strain.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import click
import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

STRAINS = (0.003, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5)


def startup(path: Path) -> dict:
    """One file's tau / sigma at each of STRAINS it reaches, and its run's settings."""
    with h5py.File(path, "r") as f:
        config = json.loads(f.attrs["config_json"])
        t = f["series/time_s"][:]
        torque = f["series/wall_torque_n_m"][:]
        speed = float(f.attrs["wall_speed_rad_s"])
        t_c = float(f.attrs["contact_time_s"])
        scene = str(f.attrs["scene"])
    radius, gap = config["r_in_m"], config["r_out_m"] - config["r_in_m"]
    sigma = config["sigma_n_m"]
    capillary_time = config["particle_diameter_m"] * math.sqrt(
        config["particle_density_kg_m3"] * config["particle_diameter_m"] / sigma)
    strain = radius * speed * t / gap
    tau = np.abs(torque) / (2 * math.pi * radius**2)
    points = []
    for target in STRAINS:
        window = (strain > 0.8 * target) & (strain < 1.25 * target)
        if window.any():
            points.append({"strain": target, "tau_over_sigma": float(tau[window].mean() / sigma),
                           "samples": int(window.sum())})
    return {"file": str(path), "scene": scene, "gap": config["gap"], "wall_speed_rad_s": speed,
            "rate_gamma_m_t_c": radius * speed / gap * capillary_time, "contact_time_s": t_c,
            "final_strain": float(strain[-1]), "points": points}


@click.command()
@click.argument("files", nargs=-1, required=True,
                type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--save/--no-save", "keep", default=False)
def main(files: tuple[Path, ...], keep: bool) -> None:
    runs = [startup(p) for p in files]
    for run in runs:
        row = "; ".join(f"{p['strain']:g}: {p['tau_over_sigma']:.3f}" for p in run["points"])
        click.echo(f"{run['scene']} {run['gap']} gamma_m t_c = {run['rate_gamma_m_t_c']:.2g}: "
                   f"tau/sigma at strain {row} (to strain {run['final_strain']:.3f})")
    if keep:
        note = ("DEM sector from rest at a fixed wall speed (rheo sim dem, seed 1, 0.3 rad "
                "sector); tau/sigma in strain windows [0.8, 1.25] x strain.")
        click.echo(f"wrote {save_result('dem-startup', {'runs': runs}, note)}", err=True)


if __name__ == "__main__":
    main()
