"""Keep a combined `rheo sim flow-curve` file's figures as a dated result.

A flow-curve HDF5 file is a working file (it lives where the user ran the command); this
copies its per-rate figures (tau/sigma with its SE, slip, the tasks' CPU seconds per strain,
the steady-state checks and omega(s)/Omega) into benchmarks/results/ with the command that
made it and the machine check, so that the documents can cite them::

    python benchmarks/flow_curve_result.py FLOWCURVE.h5 --name dem-flow-curve-0.79 \\
        --command "rheo sim flow-curve ..." --wall-s 3600 --note "..."
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import click
import h5py

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402


@click.command()
@click.argument("flow_curve", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--name", required=True, help="the result's name after its UTC stamp")
@click.option("--command", "command", required=True, help="the command that made the file")
@click.option("--wall-s", type=float, default=None, help="its wall time (s), if known")
@click.option("--note", default="", help="what a reader should know about the run")
def main(flow_curve: Path, name: str, command: str, wall_s: float | None, note: str) -> None:
    with h5py.File(flow_curve, "r") as f:
        sigma = float(f.attrs["sigma_n_m"])
        g = f["flow_curve"]
        tasks = list(f["tasks"].values())
        figures = {"scene": str(f.attrs["scene"]), "gap": str(f.attrs["gap"]),
                   "sector_angle_rad": float(tasks[0].attrs["sector_angle_rad"]),
                   "disks": int(tasks[0].attrs["n_mobile"]), "s": g["s"][()].tolist(),
                   "points": [], "cpu_s_total": float(sum(t.attrs["cpu_s"] for t in tasks)),
                   "wall_s": wall_s}
        for i, rate in enumerate(g["rate_gamma_m_t_c"][()]):
            figures["points"].append({
                "rate_gamma_m_t_c": float(rate),
                "n_seeds": int(g["n_seeds"][i]),
                "tau_over_sigma": float(g["tau_n_m"][i]) / sigma,
                "tau_over_sigma_se": float(g["tau_n_m_se"][i]) / sigma,
                "slip": float(g["slip"][i]), "slip_se": float(g["slip_se"][i]),
                "cpu_s_per_strain": float(g["cpu_s_per_strain"][i]),
                "drift_z_max": float(g["drift_z_max"][i]),
                "mser_strain_max": float(g["mser_strain_max"][i]),
                "omega_over_wall": g["omega_over_wall"][i].tolist()})
    click.echo(f"wrote {save_result(name, figures, note, command)}")


if __name__ == "__main__":
    main()
