"""The calibrated rung's law against a face-value flow curve, point by point.

Reads a `rheo sim flow-curve` file of a DEM scene (combined: run to its end, or once with
`--no-run`), or the results file a flow-curve benchmark saved of one
(benchmarks/results/*-dem-flow-curve-*.json: scene, gap and per rate tau/sigma with its SE),
and the calibration table of the scene's
physics (shipped or cached), fits the law the calibrated rung uses to that table's points of
one gap (Bingham per gap by default), and prints at every rate of the flow curve the DEM's
steady wall stress with its SE, the law's wall stress at the same wall speed, and their
difference in per cent and in SEs, marking the rates outside the table's fitted range (where
the rung extrapolates). It answers whether the rate lever (a table measured at faster rates)
stands for the paper's slower rates. Asserts nothing::

    python benchmarks/calibrated_extrapolation.py FLOWCURVE.h5|RESULTS.json [--law bingham]
        [--save]
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import click
import h5py

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402


@click.command()
@click.argument("flow_curve", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--law", type=click.Choice(["bingham", "herschel-bulkley", "piecewise-linear"]),
              default="bingham", show_default=True)
@click.option("--drag", type=click.Choice(["liquid", "dem"]), default="liquid",
              show_default=True, help="the calibrated raft's drag key: dem fits and marches "
              "the law with the disks' drag towards the Couette flow, as the sector ran")
@click.option("--save/--no-save", "keep", default=False)
def main(flow_curve: Path, law: str, drag: str, keep: bool) -> None:
    from granular_raft.instrument.flowcurve import spec as S
    from granular_raft.instrument.rafts.calibrated.fit import GapModel, fit_law
    from granular_raft.instrument.rafts.calibrated.model import disk_drag_per_area_n_s_m3
    from granular_raft.instrument.rafts.calibrated.table import find_table, physics_key
    from granular_raft.instrument.rafts.dem.scene_io import load_dem_scene

    if flow_curve.suffix == ".json":
        figures = json.loads(flow_curve.read_text())["figures"]
        scene, gap = str(figures["scene"]), str(figures["gap"])
    else:
        with h5py.File(flow_curve, "r") as f:
            scene, gap = str(f.attrs["scene"]), str(f.attrs["gap"])
    sectors = {g_: load_dem_scene(scene, g_)[0] for g_ in ("inner", "outer")}
    cfg = sectors[gap]
    sigma = cfg.sigma_n_m
    r_move, r_fix = S.moving_wall_radius_m(cfg), S.fixed_wall_radius_m(cfg)
    if flow_curve.suffix == ".json":
        rows = [{"rate_gamma_m_t_c": float(p["rate_gamma_m_t_c"]),
                 "tau_n_m": float(p["tau_over_sigma"]) * sigma,
                 "tau_n_m_se": float(p["tau_over_sigma_se"]) * sigma}
                for p in figures["points"]]
    else:
        with h5py.File(flow_curve, "r") as f:
            g = f["flow_curve"]
            rows = [{k: float(g[k][i]) for k in ("rate_gamma_m_t_c", "tau_n_m", "tau_n_m_se")}
                    for i in range(len(g["rate_gamma_m_t_c"]))]
    speed_of = {row["rate_gamma_m_t_c"]: S.wall_speed_rad_s(cfg, row["rate_gamma_m_t_c"])
                for row in rows}
    key = physics_key(sectors)
    table = find_table(key)
    if table is None:
        raise click.ClickException(f"no calibration table of {scene}'s physics (key {key})")
    c = disk_drag_per_area_n_s_m3(cfg) if drag == "dem" else 0.0
    fit = fit_law(table, law, gaps=(gap,), drag_n_s_m3=c)
    low, high = fit.rate_range_gamma_m_t_c
    model = GapModel(r_move, r_fix, drag_n_s_m3=c)
    click.echo(f"{scene}, {gap} gap; table {key}; {fit.describe()}")
    click.echo(f"{'gamma_m t_c':>11} {'DEM tau/sigma':>20} {'law tau/sigma':>14} "
               f"{'law - DEM':>18}")
    points = []
    for row in rows:
        rate = row["rate_gamma_m_t_c"]
        law_tau = model.torque_of_law_n_m(speed_of[rate], fit.row()) / model.area_m2
        diff = law_tau - row["tau_n_m"]
        inside = low * (1 - 1e-9) <= rate <= high * (1 + 1e-9)
        point = {**row, "law_tau_n_m": law_tau, "difference_percent": 100 * diff / row["tau_n_m"],
                 "difference_se": diff / row["tau_n_m_se"], "inside_table_range": inside}
        points.append(point)
        click.echo(f"{rate:>11.3g} {row['tau_n_m'] / sigma:>9.4f} +- "
                   f"{row['tau_n_m_se'] / sigma:.4f} {law_tau / sigma:>14.4f} "
                   f"{point['difference_percent']:>+8.1f} % {point['difference_se']:>+5.1f} SE"
                   f"{'' if inside else '  (extrapolated)'}")
    if keep:
        figures = {"scene": scene, "gap": gap, "table_key": key, "law": law, "drag": drag,
                   "fit": fit.describe(), "table_rate_range": [low, high],
                   "flow_curve_file": flow_curve.name, "points": points}
        note = ("The calibrated rung's law (fitted to the table's points of this gap) against "
                "the face-value flow curve's steady wall stress at each rate.")
        click.echo(f"wrote {save_result('calibrated-extrapolation', figures, note)}", err=True)


if __name__ == "__main__":
    main()
