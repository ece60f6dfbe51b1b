"""Instrument-side commands of the ``rheo`` CLI: ``serve``, ``scenes``, ``sim ...`` and
``bench ...``.

They are attached to the ``rheo`` group by ``protocols.launcher`` (the one place outside
instrument/ that imports it), so that drivers and protocols stay usable against real hardware.
``rheo --help`` lists them from the launcher's table (``INSTRUMENT_COMMANDS``) without
importing this package; keep the two in step (a test compares them).
"""

from __future__ import annotations

import click


@click.group()
def sim() -> None:
    """Run one physics engine of the emulator on its own."""
    from granular_raft.instrument import jit_cache

    jit_cache.refresh()


@click.group()
def bench() -> None:
    """Benchmarks of the emulator's engines (print figures, never assert them)."""
    from granular_raft.instrument import jit_cache

    jit_cache.refresh()


SCENE_LINE_CHARS = 100
"""Longest description ``rheo scenes`` prints on a scene's line (then cut at a word)."""


@click.command()
def scenes() -> None:
    """List the built-in scenes, each with its one-line description."""
    import re
    from importlib import resources

    import yaml

    from granular_raft.instrument.scenes.load import builtin_scene_names

    folder = resources.files("granular_raft.instrument.scenes").joinpath("builtin")
    names = builtin_scene_names()
    width = max(len(name) for name in names)
    for name in names:
        try:
            text = folder.joinpath(f"{name}.yaml").read_text(encoding="utf-8")
            description = (yaml.safe_load(text) or {}).get("description", "")
        except (OSError, yaml.YAMLError, AttributeError):
            description = ""
        flat = " ".join(str(description).split())
        line = re.split(r"\.(?:\s|$)|:\s", flat, maxsplit=1)[0]
        if len(line) > SCENE_LINE_CHARS:
            line = line[: SCENE_LINE_CHARS].rsplit(" ", 1)[0].rstrip(",;") + " ..."
        click.echo(f"{name:<{width}}  {line}")


def register(group: click.Group) -> None:
    """Attach the instrument commands to ``group``."""
    from granular_raft.instrument.cli.serve import serve
    from granular_raft.instrument.rafts.bingham.shortcuts_cli import shortcuts

    group.add_command(serve)
    group.add_command(scenes)
    sim.add_command(shortcuts)
    try:
        from granular_raft.instrument.rafts.dem.cli import bench_dem, sim_dem
    except ImportError:  # DEM engine not built yet
        pass
    else:
        sim.add_command(sim_dem, "dem")
        bench.add_command(bench_dem, "dem")
        from granular_raft.instrument.flowcurve.cli import sim_flow_curve

        sim.add_command(sim_flow_curve, "flow-curve")
        from granular_raft.instrument.calibrate.cli import calibrate

        group.add_command(calibrate)
        from granular_raft.instrument.fidelity.cli import bench_fidelity

        bench.add_command(bench_fidelity, "fidelity")
    group.add_command(sim)
    group.add_command(bench)
