"""Steady CSR torques of scenes or rungs, held as the fidelity ladder's ramp holds its steps
(instrument/fidelity/ramp.py: at least 60 s of sim time, then until the two halves of the
last 20 s agree to 1e-3). Prints figures, asserts nothing::

    python benchmarks/steady_torque.py --rung default=raft-dem-calibrated-0.75 \\
        --rung drag=raft-dem-calibrated-0.75?drag=dem --speeds 1,3 [--save]

A rung is NAME=SCENE or NAME=SCENE?key=value&... (raft keys overridden), as in
``rheo bench fidelity``.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import click

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

from granular_raft.instrument.fidelity.ladder import parse_rung, scene_path  # noqa: E402
from granular_raft.instrument.fidelity.ramp import steady_csr_torque  # noqa: E402


@click.command()
@click.option("--rung", "rungs", multiple=True, required=True, help="NAME=SCENE or NAME=SCENE?k=v")
@click.option("--speeds", default="1,3", show_default=True, help="rad/s, comma-separated")
@click.option("--save/--no-save", "keep", default=False)
def main(rungs: tuple[str, ...], speeds: str, keep: bool) -> None:
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for spec in rungs:
            rung = parse_rung(spec)
            scene = scene_path(rung, Path(folder))
            for speed in (float(s) for s in speeds.split(",")):
                torque = steady_csr_torque(scene, speed)
                rows.append({"rung": rung.name, "scene": rung.label, "speed_rad_s": speed,
                             "steady_torque_n_m": torque})
                click.echo(f"{rung.name} ({rung.label}) at {speed:g} rad/s: {torque:.4e} N m")
    if keep:
        note = "Steady CSR torque of the instrument (raft + liquid), held as ramp.py holds a step."
        click.echo(f"wrote {save_result('steady-torque', {'rows': rows}, note)}", err=True)


if __name__ == "__main__":
    main()
