"""Keep face-value results as the shipped audit of their scene (instrument/fidelity/audits/):

    python benchmarks/keep_audit.py benchmarks/results/...-dem-rheometer-css.json [...]

The scene's shipped audit file, if any, is read first, so new points join its points (a
speed or torque given again replaces the old one). Prints what it wrote.
"""

from __future__ import annotations

from pathlib import Path

import click

from granular_raft.instrument.fidelity.audits import (
    AuditError,
    read_audits,
    shipped_audits,
    write_audit,
)


@click.command()
@click.argument("files", nargs=-1, required=True,
                type=click.Path(exists=True, dir_okay=False, path_type=Path))
def main(files: tuple[Path, ...]) -> None:
    shipped = {p.stem: p for p in shipped_audits()}
    folder = Path(__file__).resolve().parents[1] / "instrument" / "fidelity" / "audits"
    try:
        audits = read_audits(list(files))
    except AuditError as exc:
        raise click.UsageError(str(exc)) from None
    for audit in audits:
        earlier = [shipped[audit.scene]] if audit.scene in shipped else []
        merged = next(a for a in read_audits(earlier + list(files)) if a.scene == audit.scene)
        path = write_audit(merged, folder / f"{audit.scene}.json")
        click.echo(f"wrote {path}: {len(merged.points)} CSR and {len(merged.css_points)} CSS "
                   "points")


if __name__ == "__main__":
    main()
