"""Command-line options that every command running flow-curve tasks shares (``rheo sim
flow-curve``, ``rheo calibrate``): how long a task runs and how its averages are cut."""

from __future__ import annotations

from collections.abc import Callable

import click


def task_length_options(strain_default: float) -> Callable:
    """``--strain`` (default ``strain_default``), ``--settle-strain`` and ``--blocks``."""
    options = [
        click.option("--strain", type=float, default=strain_default, show_default=True,
                     help="measured strain gamma_m t per task, after the settle strain"),
        click.option("--settle-strain", type=float, default=1.0, show_default=True,
                     help="strain run first from rest and discarded"),
        click.option("--blocks", type=int, default=4, show_default=True,
                     help="blocks per task for the averages and SEs (at least 3)"),
    ]

    def decorate(command: Callable) -> Callable:
        for option in reversed(options):
            command = option(command)
        return command

    return decorate


def checked_task_counts(rates: str, seeds: int, blocks: int, workers: int) -> list[float]:
    """The ``--rates`` list, once ``--seeds``, ``--blocks`` and ``--workers`` are in range
    (click.BadParameter naming the option and what is allowed otherwise)."""
    from granular_raft.instrument.flowcurve import spec as S

    try:
        rate_list = S.parse_rates(rates)
    except ValueError as err:
        raise click.BadParameter(str(err), param_hint="--rates") from None
    for name, value, low in (("--seeds", seeds, 1), ("--blocks", blocks, S.MIN_BLOCKS),
                             ("--workers", workers, 1)):
        if value < low:
            raise click.BadParameter(f"{value}: allowed {low} or more", param_hint=name)
    return rate_list
