"""How long does ``rheo run paper`` take on this machine? (Issue target: under 2 minutes.)

Runs the command as a user would (a subprocess, the embedded emulator in LOCKSTEP, the default
five phi with eight torques up and down and the blanks), times it on the wall clock, then reads
the run file: the instrument time simulated (in all, per phi, per step) and the split of the
wall time that ``rheo run`` records (SYST:ADV = the emulator's physics plus one round trip each,
SCENE:LOAD, the other requests, the client). Prints figures, asserts nothing::

    python benchmarks/paper_speed.py [--set phis=[0.74]] [--keep runs/paper-bench.h5]
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import click
import h5py


def step_seconds(group: h5py.Group) -> float:
    """Instrument time of one step group (a hold's trace, or the points of a sweep)."""
    if "trace" in group:
        trace = group["trace"]
        return float(trace[-1, 0] - group.attrs["t_start_s"]) if len(trace) else 0.0
    if "results" in group:
        rows = group["results"][: int(group["results"].attrs["n_points"])]
        return float((rows["t_end_s"] - rows["t_start_s"]).sum())
    return 0.0


def report(path: Path, wall_s: float) -> dict:
    """Print the figures of a finished run file; return them."""
    with h5py.File(path, "r") as file:
        session = json.loads(file.attrs["sessions"])[-1]
        sim = float(file.attrs["sim_time_s"])
        points = int(file.attrs["points_completed"])
        click.echo(f"rheo run paper: {wall_s:.1f} s wall (target < 120 s), "
                   f"{sim:.0f} s of instrument time ({sim / wall_s:.0f} x real time), "
                   f"{int(file.attrs['points_completed'])} points")
        click.echo("instrument time per phi and step:")
        for name, sample in file["samples"].items():
            parts = {step: step_seconds(node) for step, node in sample.items()
                     if isinstance(node, h5py.Group)}
            listed = ", ".join(f"{step} {seconds:.0f} s" for step, seconds in parts.items())
            click.echo(f"  {name}: {sum(parts.values()):.0f} s ({listed})")
    inside = session["wall_s"]
    click.echo(f"wall time inside rheo run {inside:.1f} s (the rest, {wall_s - inside:.1f} s, is "
               "the interpreter starting and importing):")
    for key, label in (("advance_s", "SYST:ADV (emulator physics + round trips)"),
                       ("scene_load_s", "SCENE:LOAD"),
                       ("other_requests_s", "other requests (wire)"),
                       ("client_s", "client: runner, criterion, HDF5, emulator start")):
        click.echo(f"  {label:<48} {session[key]:7.2f} s ({session[key] / inside:5.1%})")
    click.echo(f"  {int(session['requests'])} requests, {int(session['advances'])} SYST:ADV")
    return {"wall_s": wall_s, "instrument_s": sim, "points": points, "session": session}


@click.command()
@click.option("--set", "assignments", multiple=True, metavar="KEY=VALUE",
              help="Passed on to rheo run (e.g. phis=[0.74]).")
@click.option("--keep", type=click.Path(dir_okay=False, path_type=Path),
              help="Keep the run file here.")
@click.option("--save/--no-save", "save", default=False,
              help="Write the figures to benchmarks/results/.")
def main(assignments: tuple[str, ...], keep: Path | None, save: bool) -> None:
    """Time `rheo run paper` and print where the time went."""
    rheo = shutil.which("rheo")
    command = [rheo] if rheo else [sys.executable, "-m", "granular_raft.protocols"]
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "paper.h5"
        args = [*command, "run", "paper", "--quiet", "--out", str(out)]
        for item in assignments:
            args += ["--set", item]
        click.echo("$ " + " ".join(["rheo", *args[len(command):]]))
        start = time.perf_counter()
        done = subprocess.run(args, capture_output=True, text=True)
        wall = time.perf_counter() - start
        if done.returncode != 0:
            raise click.ClickException(f"rheo run paper failed ({done.returncode}): "
                                       f"{done.stderr[-2000:]}")
        figures = report(out, wall)
        if save:
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            from results_io import save_result

            figures["set"] = list(assignments)
            click.echo(f"wrote {save_result('paper-speed', figures, 'rheo run paper, timed')}")
        if keep is not None:
            keep.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(out, keep)


if __name__ == "__main__":
    main()
