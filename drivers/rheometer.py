"""Client of the rotational rheometer: typed properties and methods in SI units.

``Rheometer`` speaks the wire protocol (the core contract of docs/protocol.md plus the trace,
scene, seed, limit and version commands) through a swappable backend. Against the emulator or
the real instrument it is used the same way::

    with Rheometer("tcp://127.0.0.1:5555") as rheo:
        rheo.mode = Mode.CSR
        rheo.speed_setpoint_rad_s = 1.0
        rheo.motor = True
        rheo.advance(10.0)            # LOCKSTEP only
        samples = rheo.read_trace()   # n x 4: t_s, torque_n_m, speed_rad_s, angle_rad

Every ``ERR`` reply is raised as :class:`~drivers.errors.InstrumentError` with its code and
message; a missing reply as :class:`~drivers.errors.InstrumentTimeout` after the retries.
"""

from __future__ import annotations

import json
import re

import numpy as np

from granular_raft.drivers.client import InstrumentClient
from granular_raft.drivers.errors import InstrumentError, ProtocolError
from granular_raft.drivers.properties import (
    Control,
    Reading,
    enum_formatter,
    enum_parser,
    format_float,
    format_int,
    format_on_off,
    parse_float,
    parse_floats,
    parse_int,
    parse_on_off,
)
from granular_raft.drivers.records import (
    TRACE_COLUMNS,
    Clock,
    Identity,
    Measurement,
    Mode,
    TraceBlock,
)
from granular_raft.drivers.transport import BinaryReply

_ERROR_ENTRY = re.compile(r'^([+-]?\d+)\s*,\s*"(.*)"\s*$', re.DOTALL)


def parse_error_entry(text: str) -> tuple[int, str]:
    """``(code, message)`` of a ``SYST:ERR?`` answer (``0,"No error"`` when empty)."""
    match = _ERROR_ENTRY.match(text.strip())
    if match is None:
        raise ProtocolError(f'expected <code>,"<message>", got {text!r}')
    return int(match.group(1)), match.group(2)


def parse_identity(text: str) -> Identity:
    """``*IDN?`` as an :class:`Identity` (the version may itself contain commas)."""
    parts = [part.strip() for part in text.split(",", 3)]
    if len(parts) != 4:
        raise ProtocolError(f"expected <maker>,<model>,<serial>,<version>, got {text!r}")
    return Identity(*parts)


def parse_versions(text: str) -> dict[str, str]:
    """``SYST:VERS?`` as a mapping: ``name=version`` pairs (``,`` or ``;`` separated).

    A reply without ``=`` is kept whole under ``"instrument"``.
    """
    pairs: dict[str, str] = {}
    for item in re.split(r"[;,]", text):
        name, sep, value = item.partition("=")
        if not sep:
            return {"instrument": text.strip()}
        pairs[name.strip()] = value.strip()
    return pairs


def _parse_measurement(text: str) -> Measurement:
    values = parse_floats(text)
    if len(values) != 4:
        raise ProtocolError(f"MEAS? should give 4 values (t, M, Omega, angle), got {text!r}")
    return Measurement(*values)


def _trace_block(reply: BinaryReply) -> TraceBlock:
    """Check a ``TRAC:DATA?`` reply and bring its columns into :data:`TRACE_COLUMNS` order."""
    data = reply.array()
    if data.ndim != 2:
        raise ProtocolError(f"trace should be 2-D, got shape {data.shape}")
    columns = list(reply.header.get("columns", TRACE_COLUMNS))
    if len(columns) != data.shape[1]:
        raise ProtocolError(f"trace header names {columns} but has {data.shape[1]} columns")
    missing = [name for name in TRACE_COLUMNS if name not in columns]
    if missing:
        raise ProtocolError(f"trace lacks column(s) {missing}; it has {columns}")
    order = [columns.index(name) for name in TRACE_COLUMNS]
    data = np.ascontiguousarray(data[:, order], dtype=np.float64)
    first_seq = reply.header.get("first_seq")
    period = reply.header.get("period_s")
    return TraceBlock(
        data=data,
        first_seq=None if first_seq is None else int(first_seq),
        period_s=None if period is None else float(period),
    )


class Rheometer(InstrumentClient):
    """The rheometer, reached through ``backend`` (an address string makes a ZmqBackend)."""

    def __enter__(self) -> Rheometer:
        return self

    # -- identity, state, errors ------------------------------------------------------------

    identity = Reading("*IDN?", parse_identity, "Maker, model, serial and firmware version.")
    versions_text = Reading("SYST:VERS?", str, "Raw SYST:VERS? reply (software versions).")
    error_count = Reading("SYST:ERR:COUN?", parse_int, "Entries waiting in the error queue.")

    @property
    def versions(self) -> dict[str, str]:
        """Software versions of the instrument side, by component."""
        return parse_versions(self.versions_text)

    def reset(self) -> None:
        """``*RST``: motor off, setpoints zero, mode CSS; the scene stays loaded."""
        self.write("*RST")

    def clear(self) -> None:
        """``*CLS``: empty the error queue."""
        self.write("*CLS")

    def next_error(self) -> InstrumentError | None:
        """Pop the oldest queued error, ``None`` when the queue is empty."""
        code, message = parse_error_entry(self.ask("SYST:ERR?"))
        return None if code == 0 else InstrumentError(code, message)

    def drain_errors(self, limit: int = 1000) -> list[InstrumentError]:
        """Pop every queued error (oldest first), at most ``limit`` of them."""
        errors: list[InstrumentError] = []
        for _ in range(limit):
            error = self.next_error()
            if error is None:
                break
            errors.append(error)
        return errors

    # -- clock ------------------------------------------------------------------------------

    time_s = Reading("SYST:TIME?", parse_float, "Simulated time since the scene was loaded, s.")
    clock = Control(
        "SYST:CLOCK?",
        "SYST:CLOCK {}",
        enum_parser(Clock),
        enum_formatter(Clock),
        "LOCKSTEP or REALTIME (accepts a Clock or its name).",
    )
    clock_rate = Control(
        "SYST:CLOCK:RATE?",
        "SYST:CLOCK:RATE {}",
        parse_float,
        format_float,
        "Speed factor of the REALTIME clock (simulated s per wall s).",
    )

    def advance(
        self, seconds: float, *, timeout_s: float | None = None, retries: int | None = None
    ) -> None:
        """Advance simulated time by ``seconds`` (LOCKSTEP only; REALTIME answers -221).

        Not idempotent: if the reply is lost and the lazy-pirate transport resends, the clock
        may advance twice. Pass ``retries=0`` where an exact time matters more than robustness,
        and a ``timeout_s`` long enough for the physics of a slow scene.
        """
        self.write(f"SYST:ADV {format_float(seconds)}", timeout_s=timeout_s, retries=retries)

    # -- scene ------------------------------------------------------------------------------

    scene = Reading("SCENE?", str, "Name of the loaded scene.")
    scene_yaml = Reading("SCENE:YAML?", str, "Full text of the loaded scene (store it with data).")
    raft_sample = Reading(
        "SCENE:RAFT?", json.loads,
        "The loaded raft as the emulator models it (dict: model, laws, static yield torque); "
        "an emulator extension: a real instrument answers -113.")
    seed = Control(
        "SYST:SEED?",
        "SYST:SEED {}",
        parse_int,
        format_int,
        "Seed of the instrument's random numbers (noise), for reproducible runs.",
    )

    @property
    def scenes(self) -> list[str]:
        """Names of the built-in scenes."""
        text = self.ask("SCENE:LIST?")
        return [name.strip() for name in text.split(",") if name.strip()]

    def load_scene(self, name_or_path: str) -> None:
        """Load a built-in scene by name or a scene file; resets simulated time."""
        self.write(f"SCENE:LOAD {name_or_path}")

    # -- drive ------------------------------------------------------------------------------

    motor = Control("MOT?", "MOT {}", parse_on_off, format_on_off, "Motor power (True = ON).")
    mode = Control(
        "MODE?",
        "MODE {}",
        enum_parser(Mode),
        enum_formatter(Mode),
        "CSS (torque setpoint) or CSR (speed setpoint); accepts a Mode or its name.",
    )
    torque_setpoint_n_m = Control(
        "TORQ?", "TORQ {}", parse_float, format_float, "Torque setpoint used in CSS, N·m."
    )
    speed_setpoint_rad_s = Control(
        "SPE?", "SPE {}", parse_float, format_float, "Speed setpoint used in CSR, rad/s."
    )
    torque_limit_n_m = Reading("LIM:TORQ?", parse_float, "Largest torque the motor gives, N·m.")
    speed_limit_rad_s = Reading("LIM:SPE?", parse_float, "Largest allowed speed, rad/s.")

    # -- measurement ------------------------------------------------------------------------

    torque_n_m = Reading("MEAS:TORQ?", parse_float, "Torque the motor applies now, N·m.")
    speed_rad_s = Reading("MEAS:SPE?", parse_float, "Angular velocity of the cylinder, rad/s.")
    angle_rad = Reading("MEAS:ANGL?", parse_float, "Accumulated deflection angle, rad.")
    averaging_s = Control(
        "MEAS:AVER?",
        "MEAS:AVER {}",
        parse_float,
        format_float,
        "Averaging time of MEAS?, s.",
    )

    def measure(self) -> Measurement:
        """One ``MEAS?`` reading: time, torque, speed and angle together."""
        return _parse_measurement(self.ask("MEAS?"))

    # -- trace ------------------------------------------------------------------------------

    trace_count = Reading("TRAC:COUN?", parse_int, "Samples waiting in the trace FIFO.")
    trace_period_s = Control(
        "TRAC:PER?",
        "TRAC:PER {}",
        parse_float,
        format_float,
        "Sampling period of the trace and of the PUB stream, simulated s.",
    )

    def read_trace_block(self, max_rows: int | None = None) -> TraceBlock:
        """Take the trace samples since the last read (FIFO, at most ``max_rows``).

        If a reply is lost and the transport resends, the lost block is gone; the gap shows as
        a jump in ``first_seq`` against the previous block's ``next_seq``.
        """
        command = "TRAC:DATA?" if max_rows is None else f"TRAC:DATA? {format_int(max_rows)}"
        return _trace_block(self.ask_binary(command))

    def read_trace(self, max_rows: int | None = None) -> np.ndarray:
        """Trace samples since the last read as an ``n x 4`` array (see :data:`TRACE_COLUMNS`)."""
        return self.read_trace_block(max_rows).data

    def clear_trace(self) -> None:
        """Drop the samples waiting in the trace FIFO."""
        self.write("TRAC:CLE")
