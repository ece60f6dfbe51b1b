"""The ``rheo`` command group: run measurement procedures, list them, report and export run
files; plus the emulator's commands when it is installed.

The commands themselves: cli/run.py (``rheo run``), cli/files.py (``rheo report``,
``rheo export``), cli/watch.py (``rheo watch``); the emulator's (``serve``, ``sim``,
``bench``, ``scenes``) are attached by protocols/run/launcher.py only when one of them is
invoked. Start-up imports click and the
light modules only (no numpy, h5py, zmq, numba or emulator): ``rheo --help``, ``rheo
--version`` and ``rheo procedures`` answer at once; each command imports what it needs.

Exit status: 0 done, 1 failed, 2 bad input (a usage error, a bad procedure, a file that is not
a run file), 130 interrupted (Ctrl-C); every error is one line ``Error: ...`` on stderr.
"""

from __future__ import annotations

import click
from click.utils import make_default_short_help

from granular_raft.protocols.cli.files import export_command, report_command
from granular_raft.protocols.cli.keys import keys_command
from granular_raft.protocols.cli.run import run_command
from granular_raft.protocols.cli.watch import watch_command
from granular_raft.protocols.procedure.builtin import builtin_names, builtin_summary
from granular_raft.protocols.run.launcher import attach_instrument_commands, instrument_commands

DISTRIBUTION = "granular-raft-rheometer"
EXIT_INTERRUPTED = 130
EXIT_FAILED = 1


class Interrupted(click.ClickException):
    """Ctrl-C (or SIGTERM where a command turns it into one): exit status 130."""

    exit_code = EXIT_INTERRUPTED


class RheoGroup(click.Group):
    """Click group that lists the emulator's commands without importing it, and attaches them
    only when one is asked for.

    ``rheo run`` then never imports the emulator (nor its numba kernels): faster to start, and
    a run against real hardware does not depend on it at all. An interrupt of any command ends
    in one line and exit status 130.
    """

    def _lazy(self) -> dict[str, str]:
        """The emulator's commands not attached yet: name -> short help."""
        return {name: text for name, text in instrument_commands().items()
                if name not in self.commands}

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in self._lazy():
            attach_instrument_commands(self, cmd_name)  # that one only: each imports its own
        return super().get_command(ctx, cmd_name)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(self.commands) | set(self._lazy()))

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """As click's, with the short help of the commands not attached yet from the table."""
        lazy = self._lazy()
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(name) for name in names)
        rows = []
        for name in names:
            command = self.commands.get(name)
            if command is not None:
                if command.hidden:
                    continue
                rows.append((name, command.get_short_help_str(limit)))
            else:
                rows.append((name, make_default_short_help(lazy[name], limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            raise Interrupted("interrupted") from None
        except BrokenPipeError:
            raise  # stdout closed (``rheo ... | head``): click ends quietly
        except OSError as exc:  # a file that cannot be written, ...: one line, not a traceback
            error = click.ClickException(str(exc))
            error.exit_code = EXIT_FAILED
            raise error from None


@click.group(cls=RheoGroup)
@click.version_option(package_name=DISTRIBUTION, prog_name="rheo",
                      message="%(prog)s %(version)s")
def main() -> None:
    """Virtual rotational rheometer: measurement procedures (and the emulator, if installed)."""


@main.command("procedures")
def list_procedures() -> None:
    """List the built-in procedures."""
    for name in builtin_names():
        click.echo(f"{name:<24} {builtin_summary(name)}")


main.add_command(run_command)
main.add_command(report_command)
main.add_command(export_command)
main.add_command(keys_command)
main.add_command(watch_command)


if __name__ == "__main__":  # pragma: no cover
    main()
