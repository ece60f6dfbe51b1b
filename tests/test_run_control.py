"""One controlling client (issue 15, point 3): a run holds SYST:LOCK from start to end.

Against the real emulator over the wire: a second client's ``SPE 3`` during
``rheo run blank-flow-curve --connect`` is refused (-221) and every stored Omega equals its
setpoint; a run does not start while another client holds control; control is given back after
a run, a failed one included. The driver keeps one routing id across its lazy-pirate
reconnects, so control (and the client's queues) survive a retried request; the lease is
renewed while a run is idle, and a run that lost control stops at its next request.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from granular_raft.drivers import FakeBackend, InstrumentTimeout, ZmqBackend
from granular_raft.protocols.cli.main import main
from granular_raft.protocols.run.control import ControlLost, HeldBackend, RunControl
from granular_raft.protocols.run.launcher import EmbeddedEmulator, instrument_installed
from granular_raft.protocols.storage.store import read_results

needs_emulator = pytest.mark.skipif(not instrument_installed(), reason="no emulator installed")
FLOW = ["--set", "points=3", "--set", "omega_min_rad_s=0.1", "--set", "omega_max_rad_s=2.0"]
WAIT_S = 60.0


@pytest.fixture(scope="module")
def emulator() -> Iterator[EmbeddedEmulator]:
    with EmbeddedEmulator("blank") as emu:
        yield emu


@pytest.fixture
def other(emulator: EmbeddedEmulator) -> Iterator[ZmqBackend]:
    """A second client of the instrument (its own routing id)."""
    backend = ZmqBackend(emulator.control, timeout_s=10.0, curve=None)
    yield backend
    backend.close()


def run_cli(address: str, out: Path, *extra: str) -> tuple[int, str]:
    result = CliRunner().invoke(main, ["run", "blank-flow-curve", "--connect", address,
                                       "--out", str(out), "--quiet", *FLOW, *extra])
    return result.exit_code, result.output


class Interferer(threading.Thread):
    """Waits until the run holds control, then sends ``SPE 3`` until control is back."""

    def __init__(self, backend: ZmqBackend) -> None:
        super().__init__(daemon=True)
        self.backend = backend
        self.replies: list[tuple[str, str]] = []  # (reply to SPE 3, SYST:LOCK? right after)
        self.saw_run = threading.Event()
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            holder = self.backend.query("SYST:LOCK?")
            if holder == "OTHER":
                self.saw_run.set()
                reply = str(self.backend.query("SPE 3"))
                # the run may give control back between the two requests: then the setting
                # is taken, and who holds control right after says so
                self.replies.append((reply, str(self.backend.query("SYST:LOCK?"))))
            elif self.saw_run.is_set():  # the run gave control back
                return
            self.stop.wait(0.02)  # pacing, not timing: a few requests per point suffice


@needs_emulator
def test_a_second_clients_setting_during_a_run_is_refused_and_cannot_corrupt_it(
        emulator: EmbeddedEmulator, other: ZmqBackend, tmp_path: Path) -> None:
    interferer = Interferer(other)
    interferer.start()
    out = tmp_path / "flow.h5"
    try:
        code, output = run_cli(emulator.control, out)
    finally:
        interferer.stop.set()
        interferer.join(WAIT_S)
    assert code == 0, output
    assert interferer.saw_run.is_set() and interferer.replies
    refused = [r for r, _ in interferer.replies if r.startswith("ERR -221,") and "SYST:LOCK" in r]
    assert refused, interferer.replies[:3]
    # a setting taken was sent once the run had given control back (nobody held it after)
    assert all(reply.startswith("ERR -221,") or (reply == "OK" and holder == "NONE")
               for reply, holder in interferer.replies), interferer.replies[:3]
    table = read_results(out)
    np.testing.assert_allclose(table["omega_rad_s"], np.geomspace(0.1, 2.0, 3), rtol=1e-4)
    assert other.query("SYST:LOCK?") == "NONE"  # given back at the end


@needs_emulator
def test_a_run_does_not_start_while_another_client_holds_control(
        emulator: EmbeddedEmulator, other: ZmqBackend, tmp_path: Path) -> None:
    assert other.query("SYST:LOCK ON") == "OK"
    try:
        code, output = run_cli(emulator.control, tmp_path / "x.h5")
    finally:
        assert other.query("SYST:LOCK OFF") == "OK"
    assert code == 1
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1, output
    assert lines[0].startswith(f"Error: another client controls the instrument at "
                               f"{emulator.control} (SYST:LOCK); the run did not start")
    assert not (tmp_path / "x.h5").exists()


@needs_emulator
def test_a_failed_run_gives_control_back(emulator: EmbeddedEmulator, other: ZmqBackend,
                                         tmp_path: Path) -> None:
    code, output = run_cli(emulator.control, tmp_path / "bad.h5",
                           "--set", "omega_max_rad_s=1000")  # beyond LIM:SPE?: -222
    assert code == 1 and "-222" in output, output
    assert other.query("SYST:LOCK?") == "NONE"


@needs_emulator
def test_control_survives_a_lazy_pirate_reconnect(emulator: EmbeddedEmulator,
                                                 other: ZmqBackend) -> None:
    owner = ZmqBackend(emulator.control, timeout_s=10.0, curve=None)
    try:
        assert owner.query("SYST:LOCK ON") == "OK"
        for line in ("MODE CSR", "SPE 1", "MOT ON"):
            assert owner.query(line) == "OK"
        # the reply cannot come within 0.2 s (an hour of simulated time): the attempt is
        # abandoned and the next request goes out on a new socket
        with pytest.raises(InstrumentTimeout):
            owner.query("SYST:ADV 3600", timeout_s=0.2, retries=0)
        assert owner.query("SYST:LOCK?") == "OWNER"  # the same client for the server
        assert other.query("ABOR") == "OK"
        # the abandoned SYST:ADV's late reply is never taken for a later request's
        assert float(owner.query("SYST:TIME?")) > 0.0
        deadline = time.monotonic() + WAIT_S
        while (reply := str(owner.query("SPE 2"))) != "OK":  # until the advance has ended
            assert "is running" in reply and time.monotonic() < deadline, reply
        refused = str(other.query("SPE 3"))
        assert refused.startswith("ERR -221,") and "SYST:LOCK" in refused
        assert other.query("SPE?") == "2.0"
    finally:
        owner.query("MOT OFF")
        owner.query("SYST:LOCK OFF")
        owner.close()


def test_control_is_given_back_when_the_run_is_interrupted() -> None:
    backend = FakeBackend([("SYST:LOCK ON", "OK"), ("SYST:LOCK:LEASE?", "60.0"),
                           ("SYST:LOCK OFF", "OK")])
    with pytest.raises(KeyboardInterrupt), RunControl(backend):
        raise KeyboardInterrupt
    assert backend.log == ["SYST:LOCK ON", "SYST:LOCK:LEASE?", "SYST:LOCK OFF"]


def test_the_lease_is_renewed_while_idle_and_a_lost_control_stops_the_run() -> None:
    backend = FakeBackend([("SYST:LOCK ON", "OK"), ("SYST:LOCK:LEASE?", "0.2"),
                           ("SYST:LOCK?", "OWNER"), ("SYST:LOCK?", "OTHER"),
                           ("SYST:LOCK OFF", 'ERR -221,"not held"')])
    control = RunControl(backend)
    held = HeldBackend(backend, control)
    with control:
        assert control._keeper is not None
        control._keeper.join(WAIT_S)  # the keeper ends when it finds control gone
        assert not control._keeper.is_alive()
        with pytest.raises(ControlLost, match="SYST:LOCK\\? answers OTHER"):
            held.query("SPE 3")
    assert backend.log == ["SYST:LOCK ON", "SYST:LOCK:LEASE?", "SYST:LOCK?", "SYST:LOCK?",
                           "SYST:LOCK OFF"]
