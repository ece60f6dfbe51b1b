"""Where a calibrated rung's torque error comes from: its laws alone against the liquid's part.

At each audit speed of the shipped face-value audit, the calibrated rung's raft share
(instrument minus blank over the same CSR window, as ``rheo bench fidelity``) is split into

- the laws alone: each gap's fitted law marched across its gap without liquid (what the
  table's DEM sectors were fitted to);
- the rung with the liquid's drag on the raft switched off (the raft march's conductance set
  to 0; the liquid still moves with the raft), and the rung as it is.

Face value's share is printed beside them. Asserts nothing::

    python benchmarks/fidelity_decompose.py [--scene raft-dem-calibrated-0.75] [--save]
"""

from __future__ import annotations

import os
import sys

import click
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

from granular_raft.instrument.fidelity.audits import read_audits, shipped_audits  # noqa: E402
from granular_raft.instrument.fidelity.csr import (  # noqa: E402
    AVERAGING_PERIOD_S,
    ROTOR_SETTLE_S,
    block_means,
)


def share(scene: str, speed: float, drag: bool, strain: float = 4.0,
          blocks: int = 5) -> np.ndarray:
    """Block means of the CSR torque (the audit's window); drag False zeroes the raft's G."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    if emu.raft is not None and not drag:
        emu.raft.tables.conductance[:] = 0.0
    rheo = emu.rheometer
    rheo.set_mode("CSR")
    rheo.set_motor(True)
    rheo.set_speed_setpoint(speed)
    rheo.set_trace_period(rheo.control_period_s)
    per_strain = emu.scene.geometry["outer_gap_m"] / (emu.scene.geometry["cylinder_radius_m"]
                                                      * speed)
    emu.process(max(per_strain, ROTOR_SETTLE_S))
    rows = [emu.process(AVERAGING_PERIOD_S)["rheometer"]
            for _ in range(round(strain * per_strain / AVERAGING_PERIOD_S))]
    return block_means(np.concatenate(rows)[:, 1], blocks)


@click.command()
@click.option("--scene", default="raft-dem-calibrated-0.75", show_default=True)
@click.option("--save/--no-save", "keep", default=False)
def main(scene: str, keep: bool) -> None:
    from granular_raft.instrument.rafts.calibrated.fit import GapModel
    from granular_raft.instrument.scenes.load import load_scene

    raft = load_scene(scene).raft
    audited = scene.replace("raft-dem-calibrated-", "raft-dem-", 1)
    audit = next((a for a in read_audits(shipped_audits()) if a.scene == audited and a.points),
                 None)
    if audit is None:
        raise click.UsageError(f"no shipped CSR audit of {audited}")
    rows = []
    for p in audit.points:
        alone = 0.0
        for gap, curve in raft.table.gaps.items():
            law = raft.law(gap)
            model = GapModel(curve.moving_wall_radius_m, curve.fixed_wall_radius_m)
            alone += model.torque_n_m(p.speed_rad_s, law.yield_stress_n_m, law.consistency,
                                      flow_index=law.flow_index)
        blank = share("blank", p.speed_rad_s, True)
        rung = float((share(scene, p.speed_rad_s, True) - blank).mean())
        no_drag = float((share(scene, p.speed_rad_s, False) - blank).mean())
        rows.append({"speed_rad_s": p.speed_rad_s, "face_value_n_m": p.raft_share_n_m,
                     "face_value_se_n_m": p.raft_share_se_n_m, "laws_alone_n_m": alone,
                     "rung_without_raft_drag_n_m": no_drag, "rung_n_m": rung})
        click.echo(f"{p.speed_rad_s:g} rad/s: face value {p.raft_share_n_m:.4e} +- "
                   f"{p.raft_share_se_n_m:.1e}; laws alone {alone:.4e} "
                   f"({100 * (alone / p.raft_share_n_m - 1):+.1f} %); rung without the raft's "
                   f"drag {no_drag:.4e}; rung {rung:.4e} "
                   f"({100 * (rung / p.raft_share_n_m - 1):+.1f} %)")
    if keep:
        note = ("Raft shares (N m) paired with the blank over the audit's CSR window; laws "
                "alone: each gap's fitted law without liquid.")
        path = save_result("fidelity-decompose", {"scene": scene, "points": rows}, note)
        click.echo(f"wrote {path}", err=True)


if __name__ == "__main__":
    main()
