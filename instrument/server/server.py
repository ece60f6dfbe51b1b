"""The ZeroMQ server: a ROUTER control endpoint that behaves like REP, and a PUB stream.

One loop on one thread owns the sockets: it polls the control socket, answers every waiting
request through the pure dispatcher and, in REALTIME, advances the emulator towards the
wall-clock target. An advance that would take longer than a poll interval runs on a worker
thread (instrument.server.advance) while the loop keeps answering: queries see the state as of
the last completed chunk, ABOR ends the advance, anything that would change a setting is
refused with -221; one lock guards the emulator and the server state. A ROUTER rather than a
REP socket, so that a client that vanishes mid-request blocks nobody: its reply is dropped.
Every device's new output goes to its interface (the rheometer's trace rows to the trace FIFO
for TRAC:DATA?) and, independently, to the PUB stream under the device's topic (``rheo``: one
JSON object per sample), sent by the loop's thread. SIGINT and SIGTERM stop the loop; sockets
close with linger 0. An endpoint reachable from other machines is bound only with CURVE (both
sockets, clients checked against an allow-list through ZAP) or when ``insecure`` is given
(instrument.server.security).
"""

from __future__ import annotations

import os
import re
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import zmq

from granular_raft.instrument.errors import COMMAND_ERROR, EXECUTION_ERROR, InstrumentError
from granular_raft.instrument.scenes.load import SceneLibrary
from granular_raft.instrument.server.advance import (
    INLINE_BUDGET_S,
    AdvanceJob,
    ChunkSizer,
    CostModel,
    StateLock,
)
from granular_raft.instrument.server.clock import LOCKSTEP, Clock
from granular_raft.instrument.server.commands import dispatch, reject
from granular_raft.instrument.server.interface import DeviceInterface, EmulatorLike
from granular_raft.instrument.server.reply import Reply, error_reply, frames
from granular_raft.instrument.server.security import CurveGate, ServerCurve, check_exposure
from granular_raft.instrument.server.spec import AdvanceOrder
from granular_raft.instrument.server.state import ServerState

DEFAULT_CONTROL = "tcp://127.0.0.1:5555"
DEFAULT_STREAM = "tcp://127.0.0.1:5556"
PUB_HWM = 100_000
"""Messages a slow subscriber may lag behind before the PUB socket drops for it."""
MAX_MESSAGE_BYTES = 1 << 16
"""Larger control frames make ZeroMQ drop the sender's connection (protects memory); anything
up to this size that is over the request limit is answered with an error. ZeroMQ applies the
cap to each frame of a message, so a message of many frames is read frame by frame and only
its first ``MAX_KEPT_FRAMES`` are kept."""
MAX_KEPT_FRAMES = 4
"""Frames of a control message the server keeps: routing identity, delimiter, request (one
more tells that there were too many)."""
REQUESTS_PER_TURN = 100
"""Requests answered before the loop gives REALTIME a chance to advance."""
JOB_POLL_MS = 100
"""Poll timeout while an advance runs on the worker (its end wakes the poll at once)."""
STOP_WAIT_S = 1.0
"""How long a stopping server waits for a running advance to end its chunk."""

_ANY_PORT = re.compile(r"^(tcp://.+):0$")


def bind_address(endpoint: str) -> str:
    """ZeroMQ bind address for ``endpoint``: port 0 means any free port (``:*``)."""
    match = _ANY_PORT.match(endpoint)
    return f"{match.group(1)}:*" if match else endpoint


class Server:
    """Serves one emulator on a control endpoint and a stream endpoint."""

    def __init__(
        self,
        emulator: EmulatorLike,
        clock: Clock | None = None,
        control: str = DEFAULT_CONTROL,
        stream: str = DEFAULT_STREAM,
        state: ServerState | None = None,
        scene_library: SceneLibrary | None = None,
        curve: ServerCurve | None = None,
        insecure: bool = False,
    ) -> None:
        # before anything is started: an exposed endpoint needs CURVE or an explicit insecure
        self.exposed = check_exposure((control, stream), curve, insecure)
        self.curve = curve
        self.emulator = emulator
        self.clock = clock or Clock()
        self.state = state or ServerState()
        # over the wire, SCENE:LOAD reads only what the operator allowed (built-ins by default)
        self.state.scene_library = scene_library or SceneLibrary()
        self.state.sinks.append(self._queue_output)
        self._stopping = False
        self._subscriptions: frozenset[bytes] = frozenset()
        """Topic prefixes subscribed to; replaced whole by the loop, read by the worker."""
        self._lock = StateLock()
        self._outbox: deque[tuple[DeviceInterface, int, Any]] = deque()
        self._job: AdvanceJob | None = None
        self._cost = CostModel()
        self._sizer = ChunkSizer(min_s=self._control_period_s())
        # the worker writes a byte here when an advance ends, waking the loop's poll at once
        self._wake_read, self._wake_write = os.pipe()
        os.set_blocking(self._wake_read, False)
        self._hook_long_calls()
        self._context = zmq.Context()
        self._gate = CurveGate(self._context, curve) if curve is not None else None
        try:
            # handover: a client that reconnects with its routing id (the driver keeps one)
            # takes it over at once, so its control lock and queues stay with it
            self._control = self._socket(zmq.ROUTER, control, {zmq.MAXMSGSIZE: MAX_MESSAGE_BYTES,
                                                                zmq.ROUTER_HANDOVER: 1})
            # XPUB: a PUB that also hears subscriptions, so that samples are encoded only
            # while somebody listens (encoding them costs as much as the physics in LOCKSTEP)
            self._stream = self._socket(zmq.XPUB, stream, {zmq.SNDHWM: PUB_HWM})
        except zmq.ZMQError:
            self._stop_gate()
            self._context.destroy(linger=0)
            raise
        self.control_endpoint = self._endpoint(self._control)
        self.stream_endpoint = self._endpoint(self._stream)

    def _socket(self, kind: int, endpoint: str, options: dict[int, int]) -> zmq.Socket:
        """A socket with linger 0 and ``options`` set before it binds (they apply per peer)."""
        sock = self._context.socket(kind)
        sock.setsockopt(zmq.LINGER, 0)
        for option, value in options.items():
            sock.setsockopt(option, value)
        if self.curve is not None:
            self.curve.apply(sock)
        if "[" in endpoint:
            sock.setsockopt(zmq.IPV6, 1)
        sock.bind(bind_address(endpoint))
        return sock

    @staticmethod
    def _endpoint(sock: zmq.Socket) -> str:
        return sock.getsockopt(zmq.LAST_ENDPOINT).decode("ascii")

    # ------------------------------------------------------------------ loop
    def stop(self) -> None:
        """Ask the loop to end (safe from a signal handler or another thread)."""
        self._stopping = True

    def serve_forever(self) -> None:
        """Run until :meth:`stop`; closes the sockets on the way out.

        A running advance is asked to stop after its current chunk; the loop waits for it at
        most ``STOP_WAIT_S`` (a chunk that does not return, a long raft exchange, is left to
        end with the process).
        """
        poller = zmq.Poller()
        poller.register(self._control, zmq.POLLIN)
        poller.register(self._wake_read, zmq.POLLIN)
        try:
            while not self._stopping:
                try:
                    self._turn(poller)
                except zmq.ContextTerminated:
                    raise
                except Exception:  # a bug here must not take the instrument down
                    traceback.print_exc(file=sys.stderr)
                    time.sleep(0.01)  # no hot loop if the failure repeats
        finally:
            job = self._job
            if job is not None:
                self.state.abort.set()
                job.done.wait(STOP_WAIT_S)
            self.close()

    @property
    def advancing(self) -> bool:
        """True while an advance runs on the worker thread."""
        return self._job is not None

    def _turn(self, poller: zmq.Poller) -> None:
        """One pass of the loop: wait for requests, answer them, finish or start advances."""
        if self._job is not None:
            timeout = JOB_POLL_MS
        else:
            with self._lock:
                timeout = self.clock.poll_timeout_ms(self.emulator.sim_time_s)
        if poller.poll(timeout):
            self._answer_waiting()
        self._finish_job()
        self._flush_outbox()
        if self._job is None:
            self._advance_realtime()
            self._flush_outbox()

    def close(self) -> None:
        """Close both sockets without lingering and end the ZeroMQ context."""
        self._stop_gate()
        self._context.destroy(linger=0)
        job = self._job
        # a worker still running would write to the pipe: leave it open rather than let its
        # descriptor be reused by another file
        if job is None or job.done.is_set():
            for fd in (self._wake_read, self._wake_write):
                try:
                    os.close(fd)
                except OSError:
                    pass

    def _stop_gate(self) -> None:
        gate, self._gate = self._gate, None
        if gate is not None:
            gate.stop()

    def _answer_waiting(self) -> None:
        for _ in range(REQUESTS_PER_TURN):
            try:
                message, extra = self._receive()
            except zmq.Again:
                return
            envelope, body = split_envelope(message)
            client = envelope[0]
            with self._lock.for_request():
                self.state.control.request_started(client)
                if len(body) == 1:
                    reply = dispatch(self.emulator, self.clock, body[0], self.state,
                                     busy=self._busy_text(), client=client)
                else:
                    self.state.client = client
                    reply = reject(self.state, COMMAND_ERROR,
                                   f"a request is one frame; got {len(body) + extra} frames")
                if isinstance(reply, AdvanceOrder):
                    reply = self._advance(envelope, reply.seconds, client=client)
                    if reply is None:  # runs on the worker; answered when done
                        continue
                self.state.control.request_ended(client)
            self._send(envelope, reply)
            self._flush_outbox()

    def _receive(self) -> tuple[list[bytes], int]:
        """The first frames of the next control message and how many more were dropped,
        read one frame at a time (zmq.Again when none is waiting)."""
        kept = [self._control.recv(zmq.NOBLOCK)]
        dropped = 0
        while self._control.getsockopt(zmq.RCVMORE):
            frame = self._control.recv(copy=False)
            if len(kept) < MAX_KEPT_FRAMES:
                kept.append(frame.bytes)
            else:
                dropped += 1
        return kept, dropped

    def _send(self, envelope: list[bytes], reply: Reply) -> None:
        try:
            self._control.send_multipart(envelope + frames(reply), zmq.NOBLOCK)
        except zmq.Again:  # the client is gone or not reading: drop its reply
            pass

    def _busy_text(self) -> str | None:
        """What refuses settings now: a client's SYST:ADV running (a REALTIME catch-up takes
        settings between its chunks, as time does not wait for a client there)."""
        job = self._job
        if job is None or job.envelope is None:
            return None
        return (f"SYSTem:ADVance to t = {job.target_s:.6g} s is running "
                f"(t = {self.emulator.sim_time_s:.6g} s now)")

    # ------------------------------------------------------------------ advancing
    def _control_period_s(self) -> float:
        rheometer = getattr(self.emulator, "devices", {}).get("rheometer")
        return float(getattr(rheometer, "control_period_s", 1e-3))

    def _hook_long_calls(self) -> None:
        """Let the emulator run a long computation that touches no observable state (a raft
        exchange) with the state lock released, so that queries are answered meanwhile, and
        let such a computation see an ABOR (or a stop) while it runs."""
        if hasattr(self.emulator, "long_call"):
            self.emulator.long_call = self._unlocked
        if hasattr(self.emulator, "stop_requested"):
            self.emulator.stop_requested = self.state.abort.is_set

    def _unlocked(self, work: Callable[[], Any]) -> Any:
        job = self._job
        if job is None or threading.current_thread() is not job.thread:
            return work()
        self._lock.release()
        try:
            return work()
        finally:
            self._lock.acquire()

    def _advance(self, envelope: list[bytes] | None, seconds: float, carry: bool = True,
                 client: bytes = b"") -> Reply | None:
        """Run an advance inline when it is cheap, else start it on the worker (None).

        Called with the lock held.
        """
        self.state.abort.clear()
        self._sizer.min_s = self._control_period_s()
        if self._cost.predict_wall_s(seconds) < INLINE_BUDGET_S:
            started = time.perf_counter()
            before = self.emulator.sim_time_s
            try:
                self.state.advance(self.emulator, seconds, carry=carry)
            except InstrumentError as err:
                self.state.report(client, err.code, err.message)
                return error_reply(err.code, err.message)
            finally:
                self._cost.record(self.emulator.sim_time_s - before,
                                  time.perf_counter() - started)
            return "OK"
        job = AdvanceJob(self.emulator, self.state, self._lock, seconds, self._sizer,
                         self._cost, envelope=envelope, carry=carry, client=client,
                         on_done=self._job_ended)
        self._job = job
        self.state.advancing = True
        job.start()
        return None

    def _job_ended(self, _job: AdvanceJob) -> None:
        """Called on the worker as an advance ends: wake the loop (any thread)."""
        try:
            os.write(self._wake_write, b"!")
        except OSError:
            pass  # the server is closing

    def _finish_job(self) -> None:
        """Answer a finished advance's client (or, for REALTIME, note what it cost)."""
        try:
            os.read(self._wake_read, 64)
        except (BlockingIOError, OSError):
            pass
        job = self._job
        if job is None or not job.done.is_set():
            return
        self._job = None
        with self._lock:
            self.state.advancing = False
            self.state.abort.clear()
            self.state.control.request_ended(job.client)
        if job.envelope is not None:
            self._send(job.envelope, job.reply)
        elif isinstance(job.reply, str) and job.reply.startswith("ERR"):
            with self._lock:
                self.clock.set_mode(LOCKSTEP, self.emulator.sim_time_s)

    def _advance_realtime(self) -> None:
        """Advance by one chunk towards the wall-clock target (REALTIME only)."""
        with self._lock:
            dt = self.clock.next_chunk_s(self.emulator.sim_time_s)
            if dt <= 0.0:
                return
            if self._cost.predict_wall_s(dt) >= INLINE_BUDGET_S:
                self._advance(None, dt, carry=False)
                return
            started = time.perf_counter()
            before = self.emulator.sim_time_s
            try:
                self.state.advance(self.emulator, dt, chunk_s=dt)
            except InstrumentError as err:
                self.state.broadcast(err.code, err.message)
            except Exception as exc:  # keep serving; stop the clock that keeps failing
                self.clock.set_mode(LOCKSTEP, self.emulator.sim_time_s)
                self.state.broadcast(
                    EXECUTION_ERROR,
                    f"REALTIME advance failed ({type(exc).__name__}: {exc}); clock set to "
                    "LOCKSTEP",
                )
            wall = time.perf_counter() - started
            self._cost.record(self.emulator.sim_time_s - before, wall)
            self.clock.chunk_done(dt, wall)

    # ------------------------------------------------------------------ stream
    def _read_subscriptions(self) -> None:
        """Take pending (un)subscriptions off the XPUB socket (main thread only)."""
        while True:
            try:
                event = self._stream.recv(zmq.NOBLOCK)
            except zmq.Again:
                return
            if event[:1] == b"\x01":
                self._subscriptions = self._subscriptions | {event[1:]}
            elif event[:1] == b"\x00":
                self._subscriptions = self._subscriptions - {event[1:]}

    def _listened(self, topic: bytes) -> bool:
        return any(topic.startswith(prefix) for prefix in self._subscriptions)

    def _queue_output(self, interface: DeviceInterface, first_seq: int, output: Any) -> None:
        """Keep a device's new output for the stream, if anybody listens to its topic (any
        thread: sockets are used by the loop's thread only)."""
        if self._listened(interface.topic):
            self._outbox.append((interface, first_seq, output))

    def _flush_outbox(self) -> None:
        """Publish what the devices produced since the last flush (main thread)."""
        self._read_subscriptions()
        while self._outbox:
            interface, first_seq, output = self._outbox.popleft()
            device = self.emulator.devices[interface.device]
            for message in interface.encode(first_seq, output, device):
                try:
                    self._stream.send_multipart([interface.topic, *message], zmq.NOBLOCK)
                except zmq.Again:  # at the high-water mark PUB drops; never block the loop
                    pass


def split_envelope(message: list[bytes]) -> tuple[list[bytes], list[bytes]]:
    """Routing frames (identity and, from REQ, the empty delimiter) and the body."""
    for index, frame in enumerate(message):
        if not frame:
            return message[: index + 1], message[index + 1:]
    return message[:1], message[1:]


class SignalStop:
    """Remembers a SIGINT/SIGTERM and stops the attached server (now or once attached)."""

    def __init__(self) -> None:
        self.requested = False
        self._server: Server | None = None

    def __call__(self, _signum: int, _frame: object) -> None:
        self.requested = True
        if self._server is not None:
            self._server.stop()

    def attach(self, server: Server) -> None:
        """Stop ``server`` on a signal; at once if one came before."""
        self._server = server
        if self.requested:
            server.stop()


@contextmanager
def stop_on_signals() -> Iterator[SignalStop]:
    """Turn SIGINT and SIGTERM into a clean stop for the whole serving life, startup included."""
    stopper = SignalStop()
    previous = {sig: signal.signal(sig, stopper) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stopper
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
