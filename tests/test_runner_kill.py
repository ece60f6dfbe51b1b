"""A run killed with SIGKILL (or stopped with Ctrl-C) keeps every completed point, readable.

The run goes on in a subprocess (``python -m protocols run ...``) so that it can really be
killed; the file is watched until some points are in, then the process is killed mid-run.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from child_signals import default_sigint  # tests/child_signals.py

from granular_raft.protocols.storage.store import read_results

if importlib.util.find_spec("granular_raft.instrument") is None or (
    importlib.util.find_spec("granular_raft.instrument.server.__main__") is None
):
    pytest.skip("the emulator's server is not built", allow_module_level=True)

ROOT = Path(__file__).resolve().parents[1]
# points that never settle (tolerance far below the noise): each lasts its 30 s timeout
OVERRIDES = (
    "points=200",
    "tolerance=1e-9",
    "abs_tolerance_n_m=0.0",
    "timeout_s=30.0",
    "min_time_s=1.0",
    "window_s=1.0",
    "averaging_s=1.0",
)
SLOW = [arg for item in OVERRIDES for arg in ("--set", item)]


def start_run(args: list[str]) -> subprocess.Popen[bytes]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return subprocess.Popen(
        [sys.executable, "-m", "granular_raft.protocols", "run", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        preexec_fn=default_sigint,  # noqa: PLW1509 - only signal.signal runs in the child
    )


def points_in(path: Path) -> int:
    """Completed points of a file being written (read without the writer's lock)."""
    try:
        with h5py.File(path, "r", locking=False) as file:
            return int(file["results"].attrs["n_points"])
    except (OSError, KeyError, RuntimeError, ValueError):
        return 0


def wait_for_points(process: subprocess.Popen[bytes], path: Path, count: int) -> None:
    deadline = time.monotonic() + 60
    while points_in(path) < count:
        if process.poll() is not None:
            _, err = process.communicate()
            pytest.fail(f"run ended early ({process.returncode}): {err.decode()[-2000:]}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail("run made no progress")
        time.sleep(0.02)


def test_sigkill_keeps_every_completed_point(tmp_path: Path) -> None:
    out = tmp_path / "killed.h5"
    process = start_run(["blank-flow-curve", "--out", str(out), "--quiet", *SLOW])
    wait_for_points(process, out, 3)
    servers = _children(process.pid)
    process.send_signal(signal.SIGKILL)
    process.wait(10)
    assert process.returncode == -signal.SIGKILL

    table = read_results(out)  # opens normally: no repair, no lock left behind
    n = len(table["index"])
    assert 3 <= n < 200
    assert list(table["index"]) == list(range(n))
    assert np.all(table["torque_n_m"] > 0) and np.all(np.diff(table["omega_rad_s"]) > 0)
    assert set(table["status"]) == {"timeout"}
    with h5py.File(out, "r") as file:
        assert file.attrs["status"] == "running"  # it never got to say otherwise
        for index in range(n):
            trace = file[f"points/{index:04d}/trace"][()]
            assert trace.shape[1] == 4 and len(trace) == table["n_samples"][index]

    if sys.platform.startswith("linux"):  # PR_SET_PDEATHSIG: the emulator follows its runner
        assert servers, "the embedded emulator should be a child of the run"
        deadline = time.monotonic() + 10
        while any(Path(f"/proc/{pid}").exists() and not _is_zombie(pid) for pid in servers):
            assert time.monotonic() < deadline, "embedded emulator outlived its runner"
            time.sleep(0.05)


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_ctrl_c_stops_cleanly_and_stops_the_embedded_emulator(tmp_path: Path) -> None:
    out = tmp_path / "interrupted.h5"
    process = start_run(["blank-flow-curve", "--out", str(out), "--quiet", *SLOW])
    wait_for_points(process, out, 2)
    servers = _children(process.pid)
    assert servers, "the embedded emulator should be a child of the run"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 130
    message = err.decode()
    assert "interrupted" in message and "completed point(s) kept in" in message
    assert "Traceback" not in message
    with h5py.File(out, "r") as file:
        assert file.attrs["status"] == "interrupted"
        assert file["results"].attrs["n_points"] >= 2
    deadline = time.monotonic() + 15.0  # the emulator may still be closing its sockets
    alive = servers
    while alive and time.monotonic() < deadline:
        alive = [pid for pid in alive if Path(f"/proc/{pid}").exists() and not _is_zombie(pid)]
        time.sleep(0.05)
    assert not alive, f"embedded emulator(s) {alive} still running after the run stopped"


def _is_zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"
    except (OSError, IndexError):
        return True
