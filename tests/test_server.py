"""The real server in a subprocess, on free loopback ports, talked to with plain pyzmq sockets.

The clients here know only PROTOCOL.md and docs/protocol.md. Every socket has a receive and a
send timeout and linger 0, every wait polls for a condition with a deadline, so that a broken
server fails a test instead of hanging it.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import click
import numpy as np
import pytest
import zmq
from click.testing import CliRunner

from granular_raft.instrument.cli import register
from granular_raft.instrument.cli.serve import serve

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_MS = 10_000
STARTUP_S = 60.0


class ServerProcess:
    """``python -m instrument.server`` on port 0, with the endpoints it printed."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "granular_raft.instrument.server", *args,
             "--bind", "tcp://127.0.0.1:0", "--stream", "tcp://127.0.0.1:0"],
            cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True,
        )
        self._lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        self.stderr: list[str] = []
        threading.Thread(target=self._read_stderr, daemon=True).start()
        self.control = self._endpoint("control")
        self.stream = self._endpoint("stream")

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._lines.put(line)

    def _read_stderr(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.stderr.append(line)

    def _endpoint(self, name: str) -> str:
        try:
            line = self._lines.get(timeout=STARTUP_S)
        except queue.Empty:
            self.kill()
            pytest.fail(f"server printed no {name} line; stderr: {''.join(self.stderr)}")
        word, _, endpoint = line.strip().partition(" ")
        assert word == name and endpoint.startswith("tcp://127.0.0.1:"), line
        return endpoint

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)


@pytest.fixture(scope="module")
def zctx() -> Iterator[zmq.Context]:
    context = zmq.Context()
    yield context
    context.destroy(linger=0)


@pytest.fixture(scope="module")
def server() -> Iterator[ServerProcess]:
    srv = ServerProcess("blank")
    yield srv
    srv.proc.send_signal(signal.SIGTERM)
    try:
        srv.proc.wait(timeout=10)
    finally:
        srv.kill()


def socket(zctx: zmq.Context, kind: int, endpoint: str) -> zmq.Socket:
    sock = zctx.socket(kind)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, TIMEOUT_MS)
    sock.setsockopt(zmq.SNDTIMEO, TIMEOUT_MS)
    sock.connect(endpoint)
    return sock


class Client:
    """A plain REQ client."""

    def __init__(self, zctx: zmq.Context, endpoint: str) -> None:
        self.sock = socket(zctx, zmq.REQ, endpoint)

    def ask_frames(self, line: str) -> list[bytes]:
        self.sock.send_string(line)
        return self.sock.recv_multipart()

    def ask(self, line: str) -> str:
        reply = self.ask_frames(line)
        assert len(reply) == 1, reply[:2]
        return reply[0].decode("utf-8")

    def close(self) -> None:
        self.sock.close(linger=0)


@pytest.fixture
def client(zctx: zmq.Context, server: ServerProcess) -> Iterator[Client]:
    c = Client(zctx, server.control)
    for line in ("SYST:CLOCK LOCKSTEP", "SCENE:LOAD blank", "*CLS"):
        assert c.ask(line) == "OK"
    yield c
    c.close()


# --------------------------------------------------------------------------- sessions

@pytest.mark.timeout(120)
def test_plain_client_gets_a_steady_torque(client: Client) -> None:
    assert client.ask("*IDN?").count(",") == 3
    for line in ("MOT ON", "MODE CSR", "SPE 1", "SYST:ADV 300"):
        assert client.ask(line) == "OK", line
    torque = float(client.ask("MEAS:TORQ?"))
    assert 1.0e-6 < torque < 3.0e-6
    assert client.ask("SYST:ADV 20") == "OK"
    assert float(client.ask("MEAS:TORQ?")) == pytest.approx(torque, rel=1e-2)
    assert float(client.ask("MEAS:SPE?")) == pytest.approx(1.0, rel=1e-3)
    assert client.ask("SYST:ERR?") == '0,"No error"'


@pytest.mark.timeout(120)
def test_errors_over_the_wire(client: Client, zctx: zmq.Context, server: ServerProcess) -> None:
    assert client.ask("SPE 1e9").startswith("ERR -222,")
    assert client.ask("X" * 10_000).startswith("ERR -100,")
    dealer = socket(zctx, zmq.DEALER, server.control)
    dealer.send_multipart([b"", b"MOT ON", b"MODE CSR"])
    assert dealer.recv_multipart() == [b"", b'ERR -100,"a request is one frame; got 2 frames"']
    dealer.send_multipart([b"*IDN?"])  # a DEALER without the empty delimiter works too
    assert dealer.recv_multipart()[0].count(b",") == 3
    dealer.close()
    assert client.ask("SYST:ERR:COUN?") == "2"  # each client has its own queue (the contract)
    assert client.ask("MOT?") == "OFF"


@pytest.mark.timeout(120)
def test_trace_data_binary_reply(client: Client) -> None:
    assert client.ask("TRAC:CLE") == "OK"
    assert client.ask("SYST:ADV 3") == "OK"
    marker, header_bytes, data = client.ask_frames("TRAC:DATA?")
    header = json.loads(header_bytes)
    assert marker == b"#BIN" and header["shape"] == [30, 4] and header["dtype"] == "<f8"
    rows = np.frombuffer(data, dtype="<f8").reshape(header["shape"])
    assert rows[:, 0] == pytest.approx(np.arange(1, 31) * 0.1)
    assert client.ask("TRAC:COUN?") == "0"


@pytest.mark.timeout(120)
def test_vanished_client_blocks_nobody(zctx: zmq.Context, server: ServerProcess,
                                       client: Client) -> None:
    for line in ("SYST:ADV 1", "SYST:ADV 3600", "*IDN?"):
        gone = socket(zctx, zmq.REQ, server.control)
        gone.send_string(line)
        gone.close(linger=0)
    silent = socket(zctx, zmq.DEALER, server.control)
    for _ in range(5):
        silent.send_multipart([b"", b"SYST:TIME?"])  # asks, never reads its replies
    other = Client(zctx, server.control)
    try:
        assert other.ask("*IDN?").count(",") == 3
        assert other.ask("MOT?") == "OFF"
        # the vanished client's SYST:ADV 3600 may still run: end it, so that the next test
        # (which shares this server) finds the instrument idle
        assert other.ask("ABOR") == "OK"
        deadline = time.monotonic() + 60.0
        while (reply := other.ask("SYST:CLOCK LOCKSTEP")) != "OK":
            assert reply.startswith("ERR -221") and time.monotonic() < deadline, reply
            time.sleep(0.01)
    finally:
        other.close()
        silent.close(linger=0)


@pytest.mark.timeout(120)
def test_stream_seq_consecutive_and_trace_independent(zctx: zmq.Context, server: ServerProcess,
                                                     client: Client) -> None:
    sub = socket(zctx, zmq.SUB, server.stream)
    sub.setsockopt(zmq.SUBSCRIBE, b"rheo")
    sub.setsockopt(zmq.RCVTIMEO, 200)
    deadline = time.monotonic() + 30.0
    first: dict[str, object] | None = None
    while first is None:  # wait until the subscription has reached the server
        assert time.monotonic() < deadline, "no stream message arrived"
        assert client.ask("SYST:ADV 0.1") == "OK"
        try:
            topic, body = sub.recv_multipart()
        except zmq.Again:
            continue
        assert topic == b"rheo"
        first = json.loads(body)
    sub.setsockopt(zmq.RCVTIMEO, TIMEOUT_MS)
    while True:  # drain anything the warm-up still has in flight
        try:
            sub.recv_multipart(zmq.NOBLOCK)
        except zmq.Again:
            break
    assert client.ask("TRAC:CLE") == "OK"
    for line in ("MOT ON", "MODE CSR", "SPE 2", "SYST:ADV 20"):
        assert client.ask(line) == "OK"
    samples = [json.loads(sub.recv_multipart()[1]) for _ in range(200)]
    sub.close()
    seqs = [s["seq"] for s in samples]
    assert seqs == list(range(seqs[0], seqs[0] + 200))
    assert set(samples[0]) == {"seq", "t_s", "torque_n_m", "speed_rad_s", "angle_rad",
                               "motor", "mode"}
    assert np.diff([s["t_s"] for s in samples]) == pytest.approx(0.1)
    assert samples[-1]["motor"] == "ON" and samples[-1]["mode"] == "CSR"
    assert samples[-1]["speed_rad_s"] == pytest.approx(2.0, rel=1e-2)
    _marker, header_bytes, data = client.ask_frames("TRAC:DATA?")
    header = json.loads(header_bytes)
    assert header["first_seq"] == seqs[0] and header["shape"] == [200, 4]
    rows = np.frombuffer(data, "<f8").reshape(200, 4)
    assert rows[:, 1].tolist() == [s["torque_n_m"] for s in samples]


@pytest.mark.timeout(120)
def test_realtime_follows_wall_time(client: Client) -> None:
    rate = 20.0
    assert client.ask(f"SYST:CLOCK:RATE {rate:g}") == "OK"
    assert client.ask("SYST:ADV 1") == "OK"
    start_sim = float(client.ask("SYST:TIME?"))
    wall_before = time.monotonic()
    assert client.ask("SYST:CLOCK REALTIME") == "OK"
    wall_after_switch = time.monotonic()
    deadline = wall_before + 30.0
    worst_rtt = 0.0
    while True:
        sent = time.monotonic()
        sim = float(client.ask("SYST:TIME?"))
        now = time.monotonic()
        worst_rtt = max(worst_rtt, now - sent)
        if sim - start_sim >= 10.0:
            break
        assert now < deadline, f"sim time only reached {sim} s"
    advanced = sim - start_sim
    # never ahead of the wall clock times the rate, not far behind it
    assert advanced <= rate * (now - wall_before) + 0.5
    assert advanced >= 0.5 * rate * (sent - wall_after_switch)
    assert worst_rtt < 1.0, "requests must stay responsive in REALTIME"
    assert client.ask("SYST:ADV 1").startswith("ERR -221,")
    assert client.ask("SYST:CLOCK LOCKSTEP") == "OK"
    frozen = client.ask("SYST:TIME?")
    assert client.ask("*IDN?") and client.ask("SYST:TIME?") == frozen


# --------------------------------------------------------------------------- process

@pytest.mark.timeout(120)
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_exits_0_and_frees_the_port(zctx: zmq.Context, signum: int) -> None:
    srv = ServerProcess("--clock", "realtime", "--rate", "5", "--seed", "3")
    try:
        c = Client(zctx, srv.control)
        assert c.ask("SYST:CLOCK?") == "REALTIME"
        assert c.ask("SYST:CLOCK:RATE?") == "5.0"
        assert c.ask("SYST:SEED?") == "3"
        c.close()
        srv.proc.send_signal(signum)
        assert srv.proc.wait(timeout=20) == 0, "".join(srv.stderr)
    finally:
        srv.kill()
    for endpoint in (srv.control, srv.stream):
        probe = zctx.socket(zmq.ROUTER)
        probe.setsockopt(zmq.LINGER, 0)
        try:
            probe.bind(endpoint)  # raises EADDRINUSE unless the server freed it
        finally:
            probe.close(linger=0)


def test_serve_is_a_rheo_subcommand() -> None:
    group = click.Group("rheo")
    register(group)
    assert group.commands["serve"] is serve


def test_cli_refuses_bad_scene_and_options() -> None:
    runner = CliRunner()
    result = runner.invoke(serve, ["no-such-scene", "--bind", "tcp://127.0.0.1:0",
                                   "--stream", "tcp://127.0.0.1:0"])
    assert result.exit_code == 1 and "no-such-scene" in result.output
    result = runner.invoke(serve, ["--rate", "0"])
    assert result.exit_code == 2
    result = runner.invoke(serve, ["--clock", "sometimes"])
    assert result.exit_code == 2


def test_cli_refuses_a_busy_port(zctx: zmq.Context) -> None:
    busy = zctx.socket(zmq.ROUTER)
    busy.setsockopt(zmq.LINGER, 0)
    busy.bind("tcp://127.0.0.1:*")
    try:
        endpoint = busy.getsockopt(zmq.LAST_ENDPOINT).decode()
        result = CliRunner().invoke(serve, ["--bind", endpoint, "--stream", "tcp://127.0.0.1:0"])
        assert result.exit_code == 1 and "cannot bind" in result.output
    finally:
        busy.close(linger=0)


def test_stream_samples_are_the_json_of_their_values() -> None:
    """The fast encoding of trace samples is exactly json.dumps of the sample, NaN included."""
    import json as _json
    from types import SimpleNamespace

    import numpy as _np

    from granular_raft.instrument.devices.rheometer.commands import encode_trace

    rheometer = SimpleNamespace(motor_on=True, mode="CSS")
    rows = _np.array([[0.01, 3.0e-6, 1.0 / 3.0, -2.5e-300], [0.02, 1e20, 0.0, 7.0]])
    for rows_in in (rows, _np.vstack([rows, [[0.03, _np.nan, _np.inf, 0.0]]])):
        encoded = [m[0] for m in encode_trace(41, rows_in, rheometer)]
        expected = [_json.dumps({"seq": 41 + k, "t_s": r[0], "torque_n_m": r[1],
                                 "speed_rad_s": r[2], "angle_rad": r[3], "motor": "ON",
                                 "mode": "CSS"}).encode() for k, r in enumerate(rows_in.tolist())]
        assert encoded == expected
