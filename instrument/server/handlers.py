"""Handlers of the command table: each one does one command on an already parsed argument.

Arguments reach a handler parsed and range-checked (see instrument.server.spec); a handler still
checks conditions that depend on state (SYST:ADV in REALTIME) before it changes anything.
"""

from __future__ import annotations

import json

from granular_raft.instrument.errors import (
    DATA_OUT_OF_RANGE,
    SCENE_ERROR,
    SETTINGS_CONFLICT,
    InstrumentError,
)
from granular_raft.instrument.server.clock import LOCKSTEP
from granular_raft.instrument.server.reply import Reply, error_text, fmt
from granular_raft.instrument.server.spec import AdvanceOrder, Context
from granular_raft.instrument.server.versions import versions
from granular_raft.instrument.validation import ConfigError

OK = "OK"


def on_off(flag: bool) -> str:
    """``ON`` or ``OFF``."""
    return "ON" if flag else "OFF"


# --- common commands and the system subtree --------------------------------------------------

def identity(ctx: Context, _arg: None) -> Reply:
    return str(ctx.emulator.identity())


def reset(ctx: Context, _arg: None) -> Reply:
    ctx.emulator.reset()
    ctx.state.take_events(ctx.emulator)
    return OK


def clear_status(ctx: Context, _arg: None) -> Reply:
    ctx.state.errors.clear()
    return OK


def next_error(ctx: Context, _arg: None) -> Reply:
    return error_text(*ctx.state.errors.pop())


def error_count(ctx: Context, _arg: None) -> Reply:
    return fmt(len(ctx.state.errors))


def sim_time(ctx: Context, _arg: None) -> Reply:
    return fmt(ctx.emulator.sim_time_s)


def set_clock(ctx: Context, mode: str) -> Reply:
    ctx.clock.set_mode(mode, ctx.emulator.sim_time_s)
    return OK


def clock_mode(ctx: Context, _arg: None) -> Reply:
    return str(ctx.clock.mode)


def set_rate(ctx: Context, rate: float) -> Reply:
    ctx.clock.set_rate(rate, ctx.emulator.sim_time_s)
    return OK


def clock_rate(ctx: Context, _arg: None) -> Reply:
    return fmt(ctx.clock.rate)


def advance(ctx: Context, seconds: float) -> Reply:
    if ctx.clock.mode != LOCKSTEP:
        raise InstrumentError(
            SETTINGS_CONFLICT,
            f"SYSTem:ADVance: the clock is {ctx.clock.mode}, where time follows the wall clock; "
            "allowed only with SYST:CLOCK LOCKSTEP",
        )
    return AdvanceOrder(seconds)


def set_lock(ctx: Context, state: str) -> Reply:
    control, client = ctx.state.control, ctx.state.client
    if state == "ON":
        if not control.take(client):
            raise InstrumentError(SETTINGS_CONFLICT, "SYSTem:LOCK ON: another client holds "
                                  f"control; it returns once that client has sent nothing for "
                                  f"{control.lease_s:g} s (SYST:LOCK:LEASE)")
    elif not control.give_back(client):
        raise InstrumentError(SETTINGS_CONFLICT, "SYSTem:LOCK OFF: this client does not hold "
                              "control (SYST:LOCK? tells who does)")
    return OK


def lock(ctx: Context, _arg: None) -> Reply:
    holder = ctx.state.control.holder()
    if holder is None:
        return "NONE"
    return "OWNER" if holder == ctx.state.client else "OTHER"


def set_lease(ctx: Context, seconds: float) -> Reply:
    ctx.state.control.lease_s = float(seconds)
    return OK


def lease(ctx: Context, _arg: None) -> Reply:
    return fmt(ctx.state.control.lease_s)


def abort(ctx: Context, _arg: None) -> Reply:
    """ABORt: a running advance stops after its current chunk; with none running, nothing."""
    if ctx.state.advancing:
        ctx.state.abort.set()
    return OK


def set_seed(ctx: Context, seed: int) -> Reply:
    ctx.emulator.reseed(seed)
    return OK


def seed(ctx: Context, _arg: None) -> Reply:
    value = ctx.emulator.seed
    return "NONE" if value is None else fmt(int(value))


def software_versions(_ctx: Context, _arg: None) -> Reply:
    return ",".join(f"{name}={version}" for name, version in versions().items())


# --- scenes ------------------------------------------------------------------------------------

def scene_name(ctx: Context, _arg: None) -> Reply:
    return str(ctx.emulator.scene.name)


def load_scene(ctx: Context, name_or_path: str) -> Reply:
    """Load a scene the server's library allows; errors name keys, never values of the file
    (the client may not have written it: a value could be a secret)."""
    library = ctx.state.scene_library
    try:
        if library is None:
            ctx.emulator.load_scene(name_or_path)
        else:
            ctx.emulator.load_scene(name_or_path, library=library)
    except FileNotFoundError as exc:
        raise InstrumentError(DATA_OUT_OF_RANGE, f"SCENE:LOAD: {exc}") from None
    except ConfigError as exc:
        raise InstrumentError(SCENE_ERROR, f"SCENE:LOAD: {exc.source}: {exc.key_path}: "
                              f"{exc.allowed}") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # a scene that cannot be built
        raise InstrumentError(SCENE_ERROR, f"SCENE:LOAD: the scene cannot be built: "
                              f"{type(exc).__name__}: {str(exc)[:300]}") from None
    for _client, fifo in ctx.state.traces():  # a new scene: nobody's old samples remain
        fifo.clear()
    ctx.state.carry_s = 0.0
    ctx.state.take_events(ctx.emulator)
    ctx.clock.resync(ctx.emulator.sim_time_s)
    return OK


def scene_list(ctx: Context, _arg: None) -> Reply:
    return ",".join(ctx.emulator.builtin_scenes())


def scene_yaml(ctx: Context, _arg: None) -> Reply:
    return str(ctx.emulator.scene.yaml_text)


def scene_raft(ctx: Context, _arg: None) -> Reply:
    return json.dumps(ctx.emulator.raft_sample(), sort_keys=True, allow_nan=False)
