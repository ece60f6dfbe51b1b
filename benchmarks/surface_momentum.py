"""Momentum across the liquid's surface: what the raft loses to the liquid and what the liquid gets.

A continuum raft (bingham, dem-calibrated) feels conductance_j (w_top_j - omega_raft_j) per
liquid bin j, and the liquid under it G_j (omega_raft_j - w_top_j), G_j being the liquid's
top half-cell conductance. With ``drag: liquid`` the raft's conductance is G_j and the two
cancel; with ``drag: dem`` it is the disks' Stokes drag per area, 22.6 times G_j at phi =
0.75, and the difference is torque that leaves the raft and reaches no liquid. Over the
fidelity audit's CSR window (the rotor settled, then 4 strain units) at each speed this
prints, per gap, both torques averaged over the window, the raft share of the rheometer's
torque (instrument minus blank, as ``rheo bench fidelity``) and the rung's laws marched as
the tables' sectors were sheared (the fit's model, drag towards the Couette flow), with the
drag's part of it. Asserts nothing::

    python benchmarks/surface_momentum.py [--scene S] [--drag liquid|dem] [--speeds 1,3] [--save]
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import click
import numpy as np
import yaml

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

from granular_raft.instrument.fidelity.csr import AVERAGING_PERIOD_S, ROTOR_SETTLE_S  # noqa: E402

GAPS = ("inner", "outer")


def scene_file(scene: str, drag: str, folder: Path) -> Path:
    """The scene with its raft's drag set (a YAML copy, as the fidelity ladder's rungs)."""
    from granular_raft.instrument.scenes.load import load_scene

    data = yaml.safe_load(load_scene(scene).yaml_text)
    data.setdefault("raft", {})["drag"] = drag
    data["name"] = f"{scene}-drag-{drag}"
    path = folder / "scene.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def laws_as_fitted(scene: str | Path, speed_rad_s: float) -> tuple[float, float]:
    """The rung's laws marched across each gap as its DEM sectors were sheared (fit.py's
    GapModel: drag, if any, towards the tables' Couette flow), summed over the gaps (N m),
    and the drag's part of that sum (N m)."""
    from granular_raft.instrument.rafts.calibrated.fit import GapModel
    from granular_raft.instrument.scenes.load import load_scene

    raft = load_scene(scene).raft
    total = drag_part = 0.0
    for gap, curve in raft.table.gaps.items():
        row = raft.law(gap).row()
        radii = (curve.moving_wall_radius_m, curve.fixed_wall_radius_m)
        with_drag = GapModel(*radii, drag_n_s_m3=raft.drag_n_s_m3).torque_of_law_n_m(
            speed_rad_s, row)
        total += with_drag
        drag_part += with_drag - GapModel(*radii).torque_of_law_n_m(speed_rad_s, row)
    return total, drag_part


def window(scene: str | Path, speed_rad_s: float, strain: float = 4.0) -> dict:
    """Mean torques over the CSR window at one speed (N m): the rheometer's, and per gap the
    raft's loss to the liquid and the liquid's gain from the raft."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    rheo = emu.rheometer
    rheo.set_mode("CSR")
    rheo.set_motor(True)
    rheo.set_speed_setpoint(speed_rad_s)
    rheo.set_trace_period(rheo.control_period_s)
    per_strain = emu.scene.geometry["outer_gap_m"] / (
        emu.scene.geometry["cylinder_radius_m"] * speed_rad_s)
    emu.process(max(per_strain, ROTOR_SETTLE_S))
    torque, loss, gain = [], {g: [] for g in GAPS}, {g: [] for g in GAPS}
    raft = emu.raft
    for _ in range(round(strain * per_strain / AVERAGING_PERIOD_S)):
        torque.append(emu.process(AVERAGING_PERIOD_S)["rheometer"][:, 1])
        if raft is None:
            continue
        omega_raft, omega_liquid = rheo.raft_profile()
        slip = omega_raft - omega_liquid
        for gap in GAPS:
            index = np.asarray(raft.cell.gaps[gap][1])
            loss[gap].append(float(np.sum(raft.tables.conductance[index] * slip[index])))
            gain[gap].append(float(np.sum(raft.cell.conductance_n_m_s[index] * slip[index])))
    out = {"torque_n_m": float(np.concatenate(torque).mean())}
    for gap in GAPS:
        out[f"{gap}_raft_loss_n_m"] = float(np.mean(loss[gap])) if loss[gap] else 0.0
        out[f"{gap}_liquid_gain_n_m"] = float(np.mean(gain[gap])) if gain[gap] else 0.0
    return out


@click.command()
@click.option("--scene", default="raft-dem-calibrated-0.75", show_default=True)
@click.option("--drag", type=click.Choice(["liquid", "dem"]), default="dem", show_default=True)
@click.option("--speeds", default="1,3", show_default=True, help="rad/s, comma-separated")
@click.option("--save/--no-save", "keep", default=False)
def main(scene: str, drag: str, speeds: str, keep: bool) -> None:
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        path = scene_file(scene, drag, Path(folder))
        for speed in (float(s) for s in speeds.split(",")):
            blank = window("blank", speed)["torque_n_m"]
            row = {"speed_rad_s": speed, **window(path, speed)}
            row["raft_share_n_m"] = row["torque_n_m"] - blank
            row["laws_as_fitted_n_m"], row["fitted_drag_part_n_m"] = laws_as_fitted(path, speed)
            row["unreceived_n_m"] = sum(row[f"{g}_raft_loss_n_m"] - row[f"{g}_liquid_gain_n_m"]
                                        for g in GAPS)
            rows.append(row)
            parts = "; ".join(f"{g}: raft loses {row[f'{g}_raft_loss_n_m']:.3e}, liquid gets "
                              f"{row[f'{g}_liquid_gain_n_m']:.3e}" for g in GAPS)
            click.echo(f"{speed:g} rad/s, drag {drag}: raft share {row['raft_share_n_m']:.4e} "
                       f"N m (laws as fitted {row['laws_as_fitted_n_m']:.4e}, of which drag "
                       f"towards Couette {row['fitted_drag_part_n_m']:.3e}); {parts}; "
                       f"unreceived {row['unreceived_n_m']:.3e} N m")
    if keep:
        note = ("Torques in N m averaged over the fidelity audit's CSR window; 'raft loses' is "
                "the raft march's conductance times (omega_raft - w_top) summed over a gap's "
                "bins, 'liquid gets' the liquid's G_j times the same; 'unreceived' their "
                "difference over both gaps.")
        out = save_result("surface-momentum", {"scene": scene, "drag": drag, "points": rows},
                          note)
        click.echo(f"wrote {out}", err=True)


if __name__ == "__main__":
    main()
