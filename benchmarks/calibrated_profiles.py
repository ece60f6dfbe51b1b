"""How a gap's local law flows against the DEM sector it was fitted to: velocity profiles.

Reads a `rheo sim flow-curve` file of a DEM scene (combined) and the calibration table of the
scene's physics, fits the calibrated rung's law to the table's points of the file's gap, and
marches that law across the gap (no liquid, 64 bins) at each of the file's wall speeds. It
prints, per rate, the DEM's and the law's angular velocity omega(s) / Omega at a few s
(s = |r - R| / e from the moving wall) and the width of the gap that flows (omega / Omega
above FLOWING at the fixed-wall side of the last flowing bin), and plots both profiles. A
local law in the outer gap, whose stress falls as 1/r^2 from the moving wall, flows in a
layer that thins as the wall slows; a DEM sector that flows across the gap at the same
speed is what a nonlocal model would be needed for. Asserts nothing::

    python benchmarks/calibrated_profiles.py FLOWCURVE.h5 [--law bingham] [--plot FILE]
        [--save]
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import click
import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

FLOWING = 0.01
"""omega / Omega above which a bin counts as flowing (moving with the wall counts too)."""
SHOWN_S = (0.05, 0.25, 0.5, 0.75, 0.95)


def flowing_width(s: np.ndarray, omega_over_wall: np.ndarray) -> float:
    """The largest s (in gap widths) whose omega / Omega is above FLOWING."""
    moving = np.nonzero(omega_over_wall > FLOWING)[0]
    return float(s[moving[-1]]) if moving.size else 0.0


@click.command()
@click.argument("flow_curve", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--law", type=click.Choice(["bingham", "herschel-bulkley", "piecewise-linear"]),
              default="bingham", show_default=True)
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--drag", type=click.Choice(["liquid", "dem"]), default="liquid",
              show_default=True, help="the calibrated raft's drag key: dem fits and marches "
              "the law with the disks' drag towards the Couette flow, as the sector ran")
@click.option("--save/--no-save", "keep", default=False)
def main(flow_curve: Path, law: str, plot_path: Path | None, drag: str,
         keep: bool) -> None:
    from granular_raft.instrument.flowcurve import spec as S
    from granular_raft.instrument.rafts.calibrated.fit import GapModel, fit_law
    from granular_raft.instrument.rafts.calibrated.model import disk_drag_per_area_n_s_m3
    from granular_raft.instrument.rafts.calibrated.table import find_table, physics_key
    from granular_raft.instrument.rafts.dem.scene_io import load_dem_scene

    with h5py.File(flow_curve, "r") as f:
        scene, gap = str(f.attrs["scene"]), str(f.attrs["gap"])
        g = f["flow_curve"]
        rates = g["rate_gamma_m_t_c"][()]
        speeds = g["wall_speed_rad_s"][()]
        dem_omega = g["omega_over_wall"][()]
        s_dem = g["s"][()]
    sectors = {g_: load_dem_scene(scene, g_)[0] for g_ in ("inner", "outer")}
    cfg = sectors[gap]
    table = find_table(physics_key(sectors))
    if table is None:
        raise click.ClickException(f"no calibration table of {scene}'s physics")
    c = disk_drag_per_area_n_s_m3(cfg) if drag == "dem" else 0.0
    fit = fit_law(table, law, gaps=(gap,), drag_n_s_m3=c)
    r_move, r_fix = S.moving_wall_radius_m(cfg), S.fixed_wall_radius_m(cfg)
    model = GapModel(r_move, r_fix, drag_n_s_m3=c)
    s_law = (np.arange(model.out.size) + 0.5) / model.out.size
    click.echo(f"{scene}, {gap} gap; {fit.describe()}")
    click.echo("gamma_m t_c   flowing width (gap widths) DEM / law   omega/Omega at s = "
               + ", ".join(f"{s:g}" for s in SHOWN_S) + " (DEM | law)")
    rows, law_profiles = [], []
    for rate, speed, dem in zip(rates, speeds, dem_omega, strict=True):
        model.torque_of_law_n_m(float(speed), fit.row())
        law_profile = model.out / float(speed)
        law_profiles.append(law_profile.copy())
        at_dem = np.interp(SHOWN_S, s_dem, dem)
        at_law = np.interp(SHOWN_S, s_law, law_profile)
        row = {"rate_gamma_m_t_c": float(rate), "wall_speed_rad_s": float(speed),
               "flowing_width_dem": flowing_width(s_dem, dem),
               "flowing_width_law": flowing_width(s_law, law_profile),
               "omega_over_wall_dem": at_dem.tolist(), "omega_over_wall_law": at_law.tolist()}
        rows.append(row)
        click.echo(f"{rate:<12.3g}  {row['flowing_width_dem']:>10.2f} / "
                   f"{row['flowing_width_law']:<10.2f}            "
                   + ", ".join(f"{a:.3f} | {b:.3f}" for a, b in zip(at_dem, at_law,
                                                                   strict=True)))
    if plot_path is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for k, (rate, dem) in enumerate(zip(rates, dem_omega, strict=True)):
            colour = f"C{k}"
            ax.plot(s_dem, dem, "o", color=colour, label=f"DEM, gamma_m t_c = {rate:g}")
            ax.plot(s_law, law_profiles[k], "-", color=colour, label=f"{law} law")
        ax.set_xlabel("s = |r - R| / e (from the moving wall)")
        ax.set_ylabel("omega / Omega")
        ax.set_title(f"{scene}, {gap} gap: DEM against its fitted local law")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(plot_path, dpi=120)
        click.echo(f"wrote {plot_path}", err=True)
    if keep:
        figures = {"scene": scene, "gap": gap, "law": law, "drag": drag, "fit": fit.describe(),
                   "flow_curve_file": flow_curve.name, "flowing_threshold": FLOWING,
                   "shown_s": list(SHOWN_S), "points": rows}
        note = ("Velocity profiles omega(s)/Omega of the DEM sector and of its gap's fitted "
                "local law marched without liquid at the same wall speeds.")
        click.echo(f"wrote {save_result('calibrated-profiles', figures, note)}", err=True)


if __name__ == "__main__":
    main()
