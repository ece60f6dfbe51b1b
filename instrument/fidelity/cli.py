"""``rheo bench fidelity``: speed against error of the raft models' ladder (prints figures,
asserts nothing)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from granular_raft.instrument.fidelity.audits import AuditError, read_audits, shipped_audits
from granular_raft.instrument.fidelity.ladder import (
    DEFAULT_STRAIN,
    RungError,
    format_table,
    ladder_rows,
    parse_rung,
)


@click.command("fidelity")
@click.option("--face-value", "files", multiple=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="face-value audit or results files (default: the shipped audits, "
                   "instrument/fidelity/audits/)")
@click.option("--rung", "rungs", multiple=True,
              help="NAME=SCENE or NAME=SCENE?key=value&... (raft keys overridden); default: "
                   "each audited scene's calibrated twin with each of its laws")
@click.option("--strain", default=DEFAULT_STRAIN, show_default=True,
              help="strain window of each CSR run, as the CSR audit points'")
@click.option("--ramp/--no-ramp", default=True, show_default=True,
              help="also each calibrated rung's torque ramp: tau_0 and eta_s by the paper's "
                   "reduction against face value's from the rung's table (~15 s a rung)")
@click.option("--json", "as_json", is_flag=True,
              help="one JSON object per rung: rung, scene, audited_scene, "
                   "instrument_s_per_wall_s, max_rel_torque_error, max_rel_speed_error_css, "
                   "audit, css_audit, ramp")
def bench_fidelity(files: tuple[Path, ...], rungs: tuple[str, ...], strain: float,
                   ramp: bool, as_json: bool) -> None:
    """Each rung's instrument s per wall s and error against face value.

    The audit points are face-value DEM runs, measured once and kept (docs/fidelity.md): CSR
    points (the raft's share of the torque, paired with the blank over the same window) and
    CSS steps from rest (the rotor's speed over a step's last fifth and its angle). Each rung
    runs the same windows now, about 10 s per rung, and a calibrated rung its torque ramp
    (about 15 s more). One table per audited scene.
    """
    try:
        audits = read_audits(list(files) or shipped_audits())
        chosen = [parse_rung(r) for r in rungs] or None
    except (AuditError, RungError) as exc:
        raise click.UsageError(str(exc)) from None
    rows = ladder_rows(audits, chosen, strain, ramp,
                       on_point=lambda what: click.echo(f"measuring {what}", err=True))
    if as_json:
        for row in rows:
            click.echo(json.dumps(row))
    else:
        click.echo(format_table(rows))
