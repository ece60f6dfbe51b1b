"""The ``rheo`` command as a new user meets it (issue "The user's path", points 2 and 5).

``rheo --help``, ``--version`` and ``procedures`` import neither numba nor the emulator (they
answered in 2 to 4 s when they did); the emulator's commands are still listed, and attached
when one is invoked. ``rheo --version`` names the installed version, ``rheo scenes`` the
built-in scenes. A slow first start of the embedded emulator (numba compiling its kernels)
is said in one line. An interrupt of any command is one line and exit status 130.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import subprocess
import sys
import threading
import time

import click
import pytest
from click.testing import CliRunner

from granular_raft.drivers import FakeBackend
from granular_raft.protocols.cli import files, run
from granular_raft.protocols.cli.main import main
from granular_raft.protocols.run.launcher import INSTRUMENT_COMMANDS

PROBE = """
import json, sys
from granular_raft.protocols.cli.main import main
try:
    main(sys.argv[1:], prog_name="rheo")
except SystemExit as exc:
    code = exc.code
heavy = sorted(name for name in sys.modules
               if name.split(".")[0] in {"numba", "numpy", "h5py", "zmq", "scipy", "matplotlib"}
               or name.startswith("granular_raft.instrument"))
print("\\nMODULES " + json.dumps({"code": code, "heavy": heavy}))
"""


def probe(*args: str) -> tuple[str, dict[str, object]]:
    done = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True,
                          timeout=60, check=False)
    text, _, found = done.stdout.rpartition("\nMODULES ")
    assert found, done.stdout + done.stderr
    return text, json.loads(found)


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["procedures"]])
def test_help_version_and_procedures_import_no_numba_and_no_emulator(args: list[str]) -> None:
    _, seen = probe(*args)
    assert seen["code"] in (0, None)
    assert seen["heavy"] == [], f"rheo {' '.join(args)} imported {seen['heavy']}"


def test_scenes_attaches_only_itself_and_imports_no_engine() -> None:
    """``rheo scenes`` reads the scene files: no server, numba, scipy or h5py (it took
    8.7 s on a loaded host when every instrument command was attached at once)."""
    if importlib.util.find_spec("granular_raft.instrument") is None:
        pytest.skip("no emulator")
    text, seen = probe("scenes")
    assert seen["code"] in (0, None) and "raft-dem-0.76" in text
    engines = [name for name in seen["heavy"]
               if name.split(".")[0] in {"numba", "scipy", "h5py"}
               or name.startswith(("granular_raft.instrument.server",
                                   "granular_raft.instrument.cli.serve"))]
    assert engines == [], engines


def test_help_lists_the_emulators_commands_without_importing_it() -> None:
    text, _ = probe("--help")
    listed = {line.split()[0] for line in text.split("Commands:")[1].splitlines()
              if line.strip()}
    assert {"run", "report", "export", "procedures"} <= listed
    if importlib.util.find_spec("granular_raft.instrument") is not None:
        assert set(INSTRUMENT_COMMANDS) <= listed
        assert "List the built-in scenes" in text


def test_the_launchers_table_matches_the_emulators_commands() -> None:
    if importlib.util.find_spec("granular_raft.instrument") is None:
        pytest.skip("no emulator")
    from granular_raft.instrument.cli import register

    group = click.Group()
    register(group)
    assert set(group.commands) == set(INSTRUMENT_COMMANDS)
    for name, command in group.commands.items():
        assert command.get_short_help_str(200) == INSTRUMENT_COMMANDS[name], name
    one = click.Group()
    register(one, "scenes")
    assert set(one.commands) == {"scenes"}


def test_version_is_the_installed_one() -> None:
    result = CliRunner().invoke(main, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == (
        f"rheo {importlib.metadata.version('granular-raft-rheometer')}")


def test_scenes_lists_every_built_in_scene_with_a_description() -> None:
    if importlib.util.find_spec("granular_raft.instrument") is None:
        pytest.skip("no emulator")
    from granular_raft.instrument.scenes.load import builtin_scene_names

    result = CliRunner().invoke(main, ["scenes"])
    assert result.exit_code == 0, result.output
    lines = result.output.strip().splitlines()
    assert [line.split()[0] for line in lines] == builtin_scene_names()
    assert all(len(line.split(maxsplit=1)) == 2 for line in lines)  # a description each
    blank = next(line for line in lines if line.startswith("blank "))
    assert "Double-gap Couette cell" in blank
    assert max(len(line) for line in lines) < 140  # one line each


def test_procedures_still_lists_every_built_in() -> None:
    result = CliRunner().invoke(main, ["procedures"])
    assert result.exit_code == 0
    assert [line.split()[0] for line in result.output.splitlines()] == [
        "blank", "blank-flow-curve", "imaging", "paper", "preshear", "torque-steps"]
    assert "Resisting torque M_f" in result.output


# -- the first-run message ---------------------------------------------------------------


def test_slow_notice_says_its_line_once_and_only_when_slow() -> None:
    said: list[str] = []
    notice = run.SlowNotice("compiling", after_s=0.05, say=said.append)
    with notice:
        pass  # fast: nothing
    time.sleep(0.1)
    assert said == []
    with notice:
        time.sleep(0.2)
    with notice:
        time.sleep(0.2)
    assert said == ["compiling"]


def test_the_first_advance_is_watched_and_no_other_request() -> None:
    said: list[str] = []
    slow = threading.Event()

    class Slow(FakeBackend):
        def query(self, command: str, **kwargs: object):  # type: ignore[override]
            if slow.is_set():
                time.sleep(0.2)
            return super().query(command, **kwargs)

    backend = Slow([("SYST:TIME?", "0.0"), ("SYST:ADV 5.0", "OK"), ("SYST:ADV 5.0", "OK")])
    watch = run.FirstAdvanceWatch(backend, run.SlowNotice("compiling", 0.05, say=said.append))
    slow.set()
    watch.query("SYST:TIME?")
    assert said == []
    watch.query("SYST:ADV 5.0")
    assert said == ["compiling"]
    watch.query("SYST:ADV 5.0")
    assert said == ["compiling"]


def test_rheo_run_says_when_the_embedded_emulator_is_slow_to_start(
        monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    if importlib.util.find_spec("granular_raft.instrument.server.__main__") is None:
        pytest.skip("the emulator's server is not built")
    monkeypatch.setattr(run, "SLOW_START_S", 0.01)  # every start is "slow" now
    result = CliRunner().invoke(main, ["run", "blank-flow-curve", "--set", "points=1",
                                       "--out", str(tmp_path / "b.h5"), "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.output.count(run.COMPILING_NOTICE) == 1


# -- interrupts ----------------------------------------------------------------------------


def test_an_interrupted_command_is_one_line_and_status_130(monkeypatch: pytest.MonkeyPatch,
                                                           tmp_path) -> None:
    def interrupted(*args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(files, "_report", interrupted)
    path = tmp_path / "x.h5"
    path.write_bytes(b"")
    result = CliRunner().invoke(main, ["report", str(path)])
    assert result.exit_code == 130
    assert result.output.strip() == "Error: interrupted"
