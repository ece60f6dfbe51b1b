"""Speed against error of the raft models' ladder, saved: ``rheo bench fidelity`` plus a dated
results file (benchmarks/results/*-fidelity.json). Asserts nothing::

    python benchmarks/fidelity.py [--face-value FILE ...] [--rung NAME=SCENE?k=v ...] [--save]

The measurement itself is the package's (instrument/fidelity/; docs/fidelity.md); face-value
audit points default to the shipped audit files.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import click

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

from granular_raft.instrument.fidelity.audits import read_audits, shipped_audits  # noqa: E402
from granular_raft.instrument.fidelity.ladder import (  # noqa: E402
    DEFAULT_STRAIN,
    format_table,
    ladder_rows,
    parse_rung,
)


@click.command()
@click.option("--face-value", "files", multiple=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--rung", "rungs", multiple=True, help="NAME=SCENE or NAME=SCENE?key=value&...")
@click.option("--strain", default=DEFAULT_STRAIN, show_default=True)
@click.option("--save/--no-save", "keep", default=False)
def main(files: tuple[Path, ...], rungs: tuple[str, ...], strain: float, keep: bool) -> None:
    from granular_raft.instrument import jit_cache

    jit_cache.refresh()
    audits = read_audits(list(files) or shipped_audits())
    rows = ladder_rows(audits, [parse_rung(s) for s in rungs] or None, strain,
                       on_point=lambda what: click.echo(f"measuring {what}", err=True))
    click.echo(format_table(rows))
    if keep:
        note = ("Audit points: CSR at the face-value speeds, raft share = instrument - blank "
                "over the same window (paired blocks); CSS steps from rest at the face-value "
                "torques, the rotor's speed over the last fifth and final angle (css.py). "
                "Face value's speed is its runs' sim "
                "time over wall time (including the controller's settling). Ramp: a calibrated "
                "rung's CSS torque ramp reduced the paper's way against face value's line "
                "from the rung's table (instrument/fidelity/ramp.py).")
        click.echo(f"wrote {save_result('fidelity', {'rungs': rows}, note)}", err=True)


if __name__ == "__main__":
    main()
