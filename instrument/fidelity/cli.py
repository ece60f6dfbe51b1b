"""``rheo bench fidelity``: speed against error of the raft models' ladder (prints figures,
asserts nothing)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from granular_raft.instrument.fidelity.audits import AuditError, read_audit, shipped_audits
from granular_raft.instrument.fidelity.ladder import (
    DEFAULT_STRAIN,
    RungError,
    default_rungs,
    face_value_row,
    format_table,
    parse_rung,
    rung_row,
)


@click.command("fidelity")
@click.option("--face-value", "files", multiple=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="face-value audit or results files (default: the shipped audit, "
                   "instrument/fidelity/audits/)")
@click.option("--rung", "rungs", multiple=True,
              help="NAME=SCENE or NAME=SCENE?key=value&... (raft keys overridden); default: "
                   "the audited scene's calibrated twin with each of its laws")
@click.option("--strain", default=DEFAULT_STRAIN, show_default=True,
              help="strain window of each CSR run, as the audit points'")
@click.option("--ramp/--no-ramp", default=True, show_default=True,
              help="also each calibrated rung's torque ramp: tau_0 and eta_s by the paper's "
                   "reduction against face value's from the rung's table (~15 s a rung)")
@click.option("--json", "as_json", is_flag=True,
              help="one JSON object per rung: rung, scene, instrument_s_per_wall_s, "
                   "max_rel_torque_error, audit, ramp")
def bench_fidelity(files: tuple[Path, ...], rungs: tuple[str, ...], strain: float,
                   ramp: bool, as_json: bool) -> None:
    """Each rung's instrument s per wall s and steady-torque error against face value.

    The audit points are face-value DEM runs (CSR, the raft's share of the torque paired with
    the blank over the same window), measured once and kept (docs/fidelity.md); each rung
    runs the same CSR windows now, about 10 s per rung, and a calibrated rung its torque
    ramp (about 15 s more).
    """
    try:
        audit = read_audit(list(files) or shipped_audits())
        chosen = [parse_rung(r) for r in rungs] or default_rungs(audit)
    except (AuditError, RungError) as exc:
        raise click.UsageError(str(exc)) from None
    rows = [face_value_row(audit)]
    for rung in chosen:
        rows.append(rung_row(rung, audit, strain, ramp=ramp,
                             on_point=lambda what: click.echo(f"measuring {what}", err=True)))
    if as_json:
        for row in rows:
            click.echo(json.dumps(row))
    else:
        click.echo(format_table(rows))
