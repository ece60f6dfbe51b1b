"""The command set as data, and the pure dispatcher ``handle``.

``COMMANDS`` lists every header the control endpoint understands, assembled from the system's
table and each device kind's fragment (its ``commands.py``): the core of the wire contract
(``core=True``, spellings and meanings fixed) and the project's extensions. ``handle`` turns one
request line into one reply without touching any socket: decode and size check, split, look the
header up in every accepted spelling, parse and range-check the argument, then run the handler.
Any failure answers ``ERR <code>,"<message>"`` and queues the same entry; nothing is changed
before everything has been validated, and an unexpected exception becomes -200.
"""

from __future__ import annotations

from granular_raft.instrument.errors import (
    EXECUTION_ERROR,
    SETTINGS_CONFLICT,
    UNDEFINED_HEADER,
    InstrumentError,
)
from granular_raft.instrument.limits import ADVANCE_MAX_S, SEED_MAX
from granular_raft.instrument.server import handlers as h
from granular_raft.instrument.server.clock import MODES, RATE_MAX, Clock
from granular_raft.instrument.server.control import LEASE_MAX_S
from granular_raft.instrument.server.devices import INTERFACES
from granular_raft.instrument.server.interface import EmulatorLike
from granular_raft.instrument.server.parse import decode_request, show, spellings, split_request
from granular_raft.instrument.server.reply import Reply, error_reply
from granular_raft.instrument.server.spec import AdvanceOrder, Arg, Command, Context, fixed
from granular_raft.instrument.server.state import LOCAL_CLIENT, ServerState

SYSTEM_COMMANDS: tuple[Command, ...] = (
    Command("*IDN?", h.identity, "identity", core=True, reply="<maker>,<model>,<serial>,<version>"),
    Command("*RST", h.reset, "motor off, setpoints 0, mode CSS; scene, time, clock stay",
            core=True),
    Command("*CLS", h.clear_status, "clear this client's error queue", core=True, always=True),
    Command("SYSTem:ERRor?", h.next_error, "pop the oldest error", core=True,
            reply='<code>,"<message>"'),
    Command("SYSTem:TIME?", h.sim_time, "sim time since the scene was loaded", core=True,
            reply="s"),
    Command("SYSTem:CLOCk", h.set_clock, "clock mode", core=True,
            arg=Arg("choice", "clock mode", choices={m: m for m in MODES})),
    Command("SYSTem:CLOCk?", h.clock_mode, "clock mode", core=True, reply="LOCKSTEP|REALTIME"),
    Command("SYSTem:CLOCk:RATE", h.set_rate, "REALTIME speed factor", core=True,
            arg=Arg("float", "clock rate (sim s per wall s)", "",
                    fixed(0.0, RATE_MAX, low_open=True))),
    Command("SYSTem:CLOCk:RATE?", h.clock_rate, "REALTIME speed factor", core=True, reply="k"),
    Command("SYSTem:ADVance", h.advance, "advance sim time (LOCKSTEP only)", core=True,
            arg=Arg("float", "time step", "s", fixed(0.0, ADVANCE_MAX_S, low_open=True))),
    Command("ABORt", h.abort, "stop a running SYST:ADV at the end of its current chunk",
            core=True, always=True),
    Command("SYSTem:LOCK", h.set_lock, "take (ON) or give back (OFF) control of the instrument",
            core=True, always=True, arg=Arg("choice", "control", choices={
                "ON": "ON", "OFF": "OFF", "1": "ON", "0": "OFF"})),
    Command("SYSTem:LOCK?", h.lock, "who holds control, seen from this client", core=True,
            reply="NONE|OWNER|OTHER"),
    Command("SYSTem:LOCK:LEASE", h.set_lease, "how long control lasts without a request",
            arg=Arg("float", "lease", "s", fixed(1.0, LEASE_MAX_S))),
    Command("SYSTem:LOCK:LEASE?", h.lease, "how long control lasts without a request",
            reply="s"),
    Command("SCENE?", h.scene_name, "name of the loaded scene", core=True, reply="name"),
    Command("SCENE:LOAD", h.load_scene, "load a built-in scene or a scene file; time to 0",
            core=True, arg=Arg("text", "a built-in scene name or a path to a scene file")),
    Command("SCENE:LIST?", h.scene_list, "built-in scene names", reply="name,name,..."),
    Command("SCENE:YAML?", h.scene_yaml, "the loaded scene as YAML text", reply="YAML text"),
    Command("SCENE:RAFT?", h.scene_raft, "the loaded raft as the emulator models it (JSON)",
            reply='{"model": ..., "static_yield_torque_n_m": ..., ...}'),
    Command("SYSTem:SEED", h.set_seed, "re-seed the noise generators now",
            arg=Arg("int", "seed", "", fixed(0, SEED_MAX))),
    Command("SYSTem:SEED?", h.seed, "seed of the noise generators", reply="integer"),
    Command("SYSTem:ERRor:COUNt?", h.error_count, "errors queued", reply="n"),
    Command("SYSTem:VERSion?", h.software_versions, "software versions",
            reply="project=...,numpy=...,numba=...,pyzmq=...,python=..."),
)
"""The instrument as a whole: identity, errors, clock and time, scenes, seed, versions."""


COMMANDS: tuple[Command, ...] = SYSTEM_COMMANDS + tuple(
    command for interface in INTERFACES.values() for command in interface.commands)
"""The whole command table: the system's and every device kind's fragment."""


def _index(commands: tuple[Command, ...]) -> dict[str, Command]:
    """Every accepted spelling -> its command; two commands may not share one."""
    table: dict[str, Command] = {}
    for command in commands:
        for spelling in spellings(command.header):
            if spelling in table:
                raise ValueError(f"{spelling} is claimed by {table[spelling].header} and "
                                 f"{command.header}")
            table[spelling] = command
    return table


LOOKUP = _index(COMMANDS)


def find(header: str) -> Command:
    """The command for an upper-case header, or -113 with a hint at the right form."""
    command = LOOKUP.get(header)
    if command is not None:
        return command
    toggled = header[:-1] if header.endswith("?") else header + "?"
    other = LOOKUP.get(toggled)
    if other is not None and header.endswith("?"):
        hint = f": {other.header} has no query form (drop the ?)"
    elif other is not None:
        hint = f": {other.header} is a query only (add ?)"
    else:
        hint = "; see docs/protocol.md for the command set, e.g. *IDN?"
    raise InstrumentError(UNDEFINED_HEADER, f"undefined header {show(header)}{hint}")


def dispatch(emulator: EmulatorLike, clock: Clock, line: str | bytes, state: ServerState,
             busy: str | None = None, client: bytes = LOCAL_CLIENT) -> Reply | AdvanceOrder:
    """Answer one request of ``client``, or return the advance it asks for (the caller runs
    it).

    Anything that would change a setting or the scene, or advance time, is refused with -221
    and changes nothing when ``busy`` describes an advance that is running, or when another
    client holds control (SYST:LOCK); queries and ``ABORt`` are always served. Errors become
    ``ERR`` replies and entries of the client's error queue.
    """
    state.client = client
    state.record_of(client)  # the client's trace buffer collects from its first request on
    ctx = Context(emulator, clock, state)
    name = "request"
    try:
        request = split_request(decode_request(line))
        command = find(request.header)
        name = command.name
        value = command.argument(request.argument, ctx)
        if not (command.header.endswith("?") or command.always):
            if busy is not None:
                raise InstrumentError(SETTINGS_CONFLICT, f"{name}: {busy}; allowed until it "
                                      "ends: queries and ABORt")
            if state.control.refuses(client):
                raise InstrumentError(SETTINGS_CONFLICT, f"{name}: another client controls the "
                                      "instrument (SYST:LOCK); allowed: queries and ABORt, or "
                                      "SYST:LOCK ON once its lease has run out")
        return command.handler(ctx, value)
    except InstrumentError as err:
        code, message = err.code, err.message
    except Exception as exc:  # a handler bug must not kill the server
        code = EXECUTION_ERROR
        message = f"{name}: unexpected {type(exc).__name__}: {exc}"
    return reject(state, code, message)


def handle(emulator: EmulatorLike, clock: Clock, line: str | bytes, state: ServerState) -> Reply:
    """Answer one request, running any advance it asks for here and now."""
    reply = dispatch(emulator, clock, line, state)
    if not isinstance(reply, AdvanceOrder):
        return reply
    try:
        state.advance(emulator, reply.seconds, carry=True)
    except InstrumentError as err:
        state.report(state.client, err.code, err.message)
        return error_reply(err.code, err.message)
    return h.OK


def reject(state: ServerState, code: int, message: str) -> Reply:
    """Queue an error found outside the dispatcher (a multi-frame request) and answer it."""
    state.errors.push(code, message)
    return error_reply(code, message)
