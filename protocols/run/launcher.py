"""Start an embedded emulator for ``rheo run`` and attach the instrument's CLI commands.

This is the one module of drivers/ and protocols/ that may touch ``instrument``: it starts
``python -m instrument.server`` as a subprocess on free loopback ports, reads the endpoints it
prints (``control tcp://...``, ``stream tcp://...``), and stops it again (SIGTERM, then SIGKILL),
also when the run is interrupted. Everything else talks to the server over the wire only, so
that it works unchanged against a real instrument.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path
from types import TracebackType

import click

PR_SET_PDEATHSIG = 1
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 for the server unless already set: it is single-threaded, and a multi-threaded
BLAS (the liquid's eigen-decomposition at every SCENE:LOAD) slows down ten- to twenty-fold
when another process keeps the other core busy (0.3 s -> 5 to 8 s per load on 2 cores)."""
_ENDPOINT = re.compile(r"^(control|stream)\s+(\S+://\S+)\s*$")


class LauncherError(RuntimeError):
    """The embedded emulator could not be started (or died while starting)."""


INSTRUMENT_COMMANDS: dict[str, str] = {
    "serve": "Serve the emulator with SCENE (a built-in name or a scene file; default: blank).",
    "sim": "Run one physics engine of the emulator on its own.",
    "bench": "Benchmarks of the emulator's engines (print figures, never assert them).",
    "scenes": "List the built-in scenes, each with its one-line description.",
    "calibrate": "Measure the calibration table of SCENE's DEM sectors (both gaps' flow "
                 "curves) on dask.",
}
"""The commands that instrument/cli/__init__.py ``register`` adds, with their short help:
what ``rheo --help`` lists without importing the emulator (numba and all; a test checks this
table against the commands themselves)."""


def instrument_installed() -> bool:
    """True when the emulator's package can be imported (found without importing it)."""
    try:
        return importlib.util.find_spec("granular_raft.instrument") is not None
    except (ImportError, ValueError):
        return False


def instrument_commands() -> dict[str, str]:
    """The emulator's command names and short help, when it is installed (else empty)."""
    return dict(INSTRUMENT_COMMANDS) if instrument_installed() else {}


def attach_instrument_commands(group: click.Group, name: str | None = None) -> bool:
    """Add the emulator's commands (``serve``, ``sim``, ``bench``, ``scenes``,
    ``calibrate``), or only ``name``, when it is installed; this imports that part of it, so
    call it only when one of them is asked for."""
    try:
        from granular_raft.instrument.cli import register
    except ImportError:
        return False
    register(group, name)
    return True


def _detach_and_die_with_parent() -> None:
    """In the child before exec: own session (Ctrl-C reaches only the runner, which stops the
    server in order) and, on Linux, SIGTERM when the runner dies, even by SIGKILL."""
    os.setsid()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            pass


def _source_root() -> str | None:
    """Folder holding the ``instrument`` package, so the subprocess finds it too."""
    spec = importlib.util.find_spec("granular_raft.instrument")
    if spec is None or spec.origin is None:
        return None
    return str(Path(spec.origin).resolve().parent.parent)


class EmbeddedEmulator:
    """``python -m instrument.server SCENE`` on loopback port 0, as a context manager."""

    def __init__(
        self,
        scene: str = "blank",
        *,
        seed: int | None = None,
        clock: str = "lockstep",
        rate: float | None = None,
        startup_timeout_s: float = 60.0,
        scene_dirs: tuple[str, ...] | list[str] = (),
    ) -> None:
        self.scene = scene
        self.scene_dirs = tuple(scene_dirs)
        """Folders whose scene files clients may load (``--scene-dir``; none: built-ins)."""
        self.seed = seed
        self.clock = clock
        self.rate = rate
        self.startup_timeout_s = startup_timeout_s
        self.control: str | None = None
        self.stream: str | None = None
        self._process: subprocess.Popen[str] | None = None
        self._stderr: deque[str] = deque(maxlen=40)
        self._endpoints: dict[str, str] = {}
        self._ready = threading.Event()

    def command(self) -> list[str]:
        """The command line of the server."""
        cmd = [
            sys.executable,
            "-m",
            "granular_raft.instrument.server",
            self.scene,
            "--bind",
            "tcp://127.0.0.1:0",
            "--stream",
            "tcp://127.0.0.1:0",
            "--clock",
            self.clock,
        ]
        if self.rate is not None:
            cmd += ["--rate", repr(float(self.rate))]
        if self.seed is not None:
            cmd += ["--seed", str(int(self.seed))]
        for folder in self.scene_dirs:
            cmd += ["--scene-dir", folder]
        return cmd

    def _read_stdout(self, stream: object) -> None:
        for line in stream:  # type: ignore[attr-defined]
            match = _ENDPOINT.match(line)
            if match:
                self._endpoints[match.group(1)] = match.group(2)
                if {"control", "stream"} <= self._endpoints.keys():
                    self._ready.set()

    def _read_stderr(self, stream: object) -> None:
        for line in stream:  # type: ignore[attr-defined]
            self._stderr.append(line.rstrip())

    def start(self) -> EmbeddedEmulator:
        """Start the server and wait until it has printed both endpoints."""
        root = _source_root()
        if root is None:
            raise LauncherError(
                "the emulator (package 'granular_raft.instrument') is not installed; "
                "start an instrument yourself and pass --connect ADDRESS"
            )
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [root, env.get("PYTHONPATH")]))
        for name in BLAS_THREAD_VARIABLES:
            env.setdefault(name, "1")
        self._process = subprocess.Popen(
            self.command(),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            preexec_fn=_detach_and_die_with_parent,
        )
        for target, pipe in (
            (self._read_stdout, self._process.stdout),
            (self._read_stderr, self._process.stderr),
        ):
            threading.Thread(target=target, args=(pipe,), daemon=True).start()
        deadline = time.monotonic() + self.startup_timeout_s
        while not self._ready.wait(0.05):
            if self._process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                how = "exited" if self._process.returncode is not None else "timed out"
                raise LauncherError(
                    f"embedded emulator {how} before printing its endpoints "
                    f"({' '.join(self.command())}): " + " | ".join(self._stderr)
                )
        self.control = self._endpoints["control"]
        self.stream = self._endpoints["stream"]
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Terminate the server (SIGTERM, SIGKILL after ``timeout_s``); safe to call twice."""
        process = self._process
        if process is None or process.poll() is not None:
            return
        try:
            process.send_signal(signal.SIGTERM)
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout_s)

    @property
    def running(self) -> bool:
        """True while the server process lives."""
        return self._process is not None and self._process.poll() is None

    @property
    def stderr_tail(self) -> list[str]:
        """The last lines the server wrote on stderr."""
        return list(self._stderr)

    def __enter__(self) -> EmbeddedEmulator:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
