"""Instrument-side commands of the ``rheo`` CLI: ``serve``, ``scenes``, ``sim ...`` and
``bench ...``.

They are attached to the ``rheo`` group by ``protocols.launcher`` (the one place outside
instrument/ that imports it), so that drivers and protocols stay usable against real hardware.
``rheo --help`` lists them from the launcher's table (``INSTRUMENT_COMMANDS``) without
importing this package; keep the two in step (a test compares them).
"""

from __future__ import annotations

import importlib

import click


class LazyGroup(click.Group):
    """A click group whose subcommands are imported when one is asked for (or listed):
    ``lazy`` maps a name to (module, attribute)."""

    def __init__(self, *args, lazy: dict[str, tuple[str, str]] | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.lazy = dict(lazy or {})

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(self.commands) | set(self.lazy))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in self.lazy:
            module, attribute = self.lazy[cmd_name]
            self.add_command(getattr(importlib.import_module(module), attribute), cmd_name)
        return super().get_command(ctx, cmd_name)


SIM_COMMANDS = {
    "shortcuts": ("granular_raft.instrument.rafts.bingham.shortcuts_cli", "shortcuts"),
    "dem": ("granular_raft.instrument.rafts.dem.cli", "sim_dem"),
    "flow-curve": ("granular_raft.instrument.flowcurve.cli", "sim_flow_curve"),
}
BENCH_COMMANDS = {
    "dem": ("granular_raft.instrument.rafts.dem.cli", "bench_dem"),
    "fidelity": ("granular_raft.instrument.fidelity.cli", "bench_fidelity"),
}


@click.group(cls=LazyGroup, lazy=SIM_COMMANDS)
def sim() -> None:
    """Run one physics engine of the emulator on its own."""
    from granular_raft.instrument import jit_cache

    jit_cache.refresh()


@click.group(cls=LazyGroup, lazy=BENCH_COMMANDS)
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


TOP_COMMANDS: dict[str, tuple[str, str]] = {
    "serve": ("granular_raft.instrument.cli.serve", "serve"),
    "scenes": (__name__, "scenes"),
    "sim": (__name__, "sim"),
    "bench": (__name__, "bench"),
    "calibrate": ("granular_raft.instrument.calibrate.cli", "calibrate"),
}
"""The commands ``register`` adds: name -> (module, attribute), imported only when added."""


def register(group: click.Group, name: str | None = None) -> None:
    """Attach the instrument commands to ``group``: all of them, or only ``name`` (so that
    ``rheo scenes`` does not import the server, the liquid and numba's kernels)."""
    for command_name, (module, attribute) in TOP_COMMANDS.items():
        if name is None or command_name == name:
            group.add_command(getattr(importlib.import_module(module), attribute),
                              command_name)
