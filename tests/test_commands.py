"""The pure dispatcher against the real emulator: protocol tests as lists of exchanges.

Each exchange is ``(request, expected)`` where ``expected`` is the exact reply, a compiled
regular expression the reply must match in full, or a predicate on the reply. Every error path
is checked for its code, for naming the offending value, for queueing the same entry, and for
leaving the instrument exactly as it was.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from granular_raft.instrument.emulator import Emulator
from granular_raft.instrument.errors import (
    COMMAND_ERROR,
    DATA_OUT_OF_RANGE,
    DATA_TYPE_ERROR,
    EXECUTION_ERROR,
    MISSING_PARAMETER,
    OVERSPEED_TRIP,
    QUEUE_OVERFLOW,
    SCENE_ERROR,
    SETTINGS_CONFLICT,
    SYNTAX_ERROR,
    TRACE_OVERFLOW,
    UNDEFINED_HEADER,
)
from granular_raft.instrument.server.clock import Clock
from granular_raft.instrument.server.commands import COMMANDS, handle
from granular_raft.instrument.server.parse import spellings
from granular_raft.instrument.server.reply import BinaryReply, Reply
from granular_raft.instrument.server.state import ServerState

Expected = str | re.Pattern[str] | Callable[[str], bool]
NUMBER = r"[-+]?\d+(\.\d*)?([eE][-+]?\d+)?"


class Bench:
    """An emulator, a clock and a server state, driven through ``handle`` only."""

    def __init__(self, trace_capacity: int = 100_000) -> None:
        self.emulator = Emulator("blank")
        self.clock = Clock()
        self.state = ServerState(trace_capacity)

    def ask(self, line: str | bytes) -> Reply:
        return handle(self.emulator, self.clock, line, self.state)

    def text(self, line: str | bytes) -> str:
        reply = self.ask(line)
        assert isinstance(reply, str), f"{line!r} gave a binary reply"
        return reply

    def run(self, exchanges: list[tuple[str, Expected]]) -> None:
        for request, expected in exchanges:
            reply = self.text(request)
            if isinstance(expected, str):
                assert reply == expected, f"{request!r} -> {reply!r}, expected {expected!r}"
            elif isinstance(expected, re.Pattern):
                assert expected.fullmatch(reply), f"{request!r} -> {reply!r} !~ {expected}"
            else:
                assert expected(reply), f"{request!r} -> {reply!r} failed its check"

    def snapshot(self) -> dict[str, Any]:
        """Everything a client can observe, except the error queue."""
        queries = ["MOT?", "MODE?", "TORQ?", "SPE?", "SYST:TIME?", "SYST:CLOCK?",
                   "SYST:CLOCK:RATE?", "SCENE?", "SCENE:YAML?", "MEAS?", "MEAS:AVER?",
                   "TRAC:PER?", "TRAC:COUN?", "SYST:SEED?"]
        return {q: self.text(q) for q in queries}


def close_to(value: float, rel: float = 1e-6, abs_: float = 0.0) -> Callable[[str], bool]:
    return lambda reply: float(reply) == pytest.approx(value, rel=rel, abs=abs_)


def within(low: float, high: float) -> Callable[[str], bool]:
    return lambda reply: low <= float(reply) <= high


@pytest.fixture
def bench() -> Bench:
    return Bench()


# --------------------------------------------------------------------------- core session

def test_core_session(bench: Bench) -> None:
    bench.run([
        ("*IDN?", re.compile(r"[^,]+,[^,]+,[^,]+,[^,]+")),
        ("*RST", "OK"),
        ("MOT?", "OFF"),
        ("MODE?", "CSS"),
        ("TORQ?", "0.0"),
        ("SPE?", "0.0"),
        ("SYST:TIME?", "0.0"),
        ("SYST:CLOCK?", "LOCKSTEP"),
        ("SYST:CLOCK:RATE?", "1.0"),
        ("SCENE?", "blank"),
        ("SYST:ERR?", '0,"No error"'),
        ("MOT ON", "OK"),
        ("MOT?", "ON"),
        ("MODE CSR", "OK"),
        ("MODE?", "CSR"),
        ("SPE 1", "OK"),
        ("SPE?", "1.0"),
        ("SYST:ADV 300", "OK"),
        ("SYST:TIME?", close_to(300.0, rel=1e-9)),
        ("MEAS:SPE?", close_to(1.0, rel=1e-3)),
        # the clean cell resists about 1.4e-6 N·m s per rad/s from its side walls, plus bottom
        ("MEAS:TORQ?", within(1.0e-6, 3.0e-6)),
        ("MEAS:ANGL?", close_to(300.0, rel=2e-3)),
        ("SYST:ERR?", '0,"No error"'),
    ])


def test_steady_torque_is_steady(bench: Bench) -> None:
    bench.run([("MOT ON", "OK"), ("MODE CSR", "OK"), ("SPE 1", "OK"), ("SYST:ADV 300", "OK")])
    first = float(bench.text("MEAS:TORQ?"))
    bench.text("SYST:ADV 30")
    assert float(bench.text("MEAS:TORQ?")) == pytest.approx(first, rel=1e-2)


def test_css_torque_setpoint_and_measure(bench: Bench) -> None:
    bench.run([
        ("TORQ 2e-6", "OK"),
        ("TORQ?", "2e-06"),
        ("MOT ON", "OK"),
        ("SYST:ADV 200", "OK"),
        ("MEAS:TORQ?", close_to(2e-6, rel=1e-2)),
        ("MEAS:SPE?", within(0.5, 2.0)),
    ])


def test_rst_keeps_scene_time_and_seed(bench: Bench) -> None:
    bench.run([
        ("SYST:SEED 9", "OK"), ("MOT ON", "OK"), ("MODE CSR", "OK"), ("SPE 2", "OK"),
        ("SYST:ADV 1", "OK"), ("*RST", "OK"),
        ("MOT?", "OFF"), ("MODE?", "CSS"), ("SPE?", "0.0"), ("TORQ?", "0.0"),
        ("SYST:TIME?", close_to(1.0)), ("SCENE?", "blank"), ("SYST:SEED?", "9"),
    ])


# --------------------------------------------------------------------------- spellings

def test_spellings_of_one_query(bench: Bench) -> None:
    bench.run([("TORQ 1e-6", "OK"), ("MOT ON", "OK"), ("SYST:ADV 1", "OK")])
    expected = bench.text("MEAS:TORQ?")
    for line in ["MEASURE:TORQUE?", "meas:torq?", "Measure:Torq?", "MEAS:TORQUE?",
                 ":MEAS:TORQ?", "  MEAS:TORQ?  ", "MEAS:TORQ?\n", "\tMEAS:TORQ?\r\n"]:
        assert bench.text(line) == expected, line


def test_long_forms(bench: Bench) -> None:
    bench.run([
        ("SYSTEM:ADVANCE 0.5", "OK"), ("SYSTEM:TIME?", "0.5"), ("MOTOR ON", "OK"),
        ("MOTOR?", "ON"), ("TORQUE 1e-6", "OK"), ("TORQUE?", "1e-06"), ("SPEED 0.5", "OK"),
        ("SPEED?", "0.5"), ("SYSTEM:CLOCK:RATE 3", "OK"), ("SYST:CLOC:RATE?", "3.0"),
        ("LIMIT:TORQUE?", "0.2"), ("LIMIT:SPEED?", "314.0"), ("TRACE:PERIOD?", "0.1"),
        ("MEASURE:AVERAGE?", "1.0"), ("SYSTEM:ERROR:COUNT?", "0"),
        ("SYSTEM:ERROR?", '0,"No error"'), ("TRACE:COUNT?", "5"), ("TRACE:CLEAR", "OK"),
        ("SYSTEM:SEED 3", "OK"), ("SYSTEM:SEED?", "3"), ("SYSTEM:VERSION?", re.compile(".+")),
        ("MEASURE:ANGLE?", re.compile(NUMBER)), ("MEASURE:SPEED?", re.compile(NUMBER)),
        ("MEASURE?", re.compile(",".join([NUMBER] * 4))),
    ])


def test_docs_list_every_command() -> None:
    docs = (Path(__file__).resolve().parents[1] / "docs" / "protocol.md").read_text("utf-8")
    missing = [c.header for c in COMMANDS if f"`{c.header}`" not in docs]
    assert not missing, f"docs/protocol.md does not list {missing}"


def test_every_spelling_is_unique() -> None:
    seen: dict[str, str] = {}
    for command in COMMANDS:
        for spelling in spellings(command.header):
            assert spelling not in seen, (spelling, seen.get(spelling), command.header)
            seen[spelling] = command.header


def test_core_spellings_of_protocol_md_exist() -> None:
    core = ["*IDN?", "*RST", "*CLS", "SYST:ERR?", "SYST:TIME?", "SYST:CLOCK", "SYST:CLOCK?",
            "SYST:CLOCK:RATE", "SYST:CLOCK:RATE?", "SYST:ADV", "SCENE?", "SCENE:LOAD", "MOT",
            "MOT?", "MODE", "MODE?", "TORQ", "TORQ?", "SPE", "SPE?", "MEAS:TORQ?", "MEAS:SPE?",
            "MEAS:ANGL?", "ABOR", "SYST:LOCK", "SYST:LOCK?", "CAM?", "CAM:EXP", "CAM:EXP?",
            "CAM:RATE", "CAM:RATE?",
            "CAM:ROI", "CAM:ROI?", "CAM:PIX", "CAM:PIX?", "CAM:ACQ", "CAM:ACQ?", "CAM:GRAB?",
            "CAM:DATA?", "CAM:COUN?"]
    table = {s: c for c in COMMANDS for s in spellings(c.header)}
    for header in core:
        assert header in table and table[header].core, header
    assert sum(c.core for c in COMMANDS) == len(core)


# --------------------------------------------------------------------------- extensions

def test_meas_point_and_averaging(bench: Bench) -> None:
    bench.run([
        ("MEAS:AVER?", "1.0"),
        ("MEAS:AVER 0", "OK"),
        ("MEAS:AVER?", "0.0"),
        ("MOT ON", "OK"), ("MODE CSR", "OK"), ("SPE 1", "OK"), ("SYST:ADV 100", "OK"),
        ("MEAS?", re.compile(",".join([NUMBER] * 4))),
        ("MEAS:AVER 10", "OK"),
    ])
    t_s, torque, speed, angle = (float(x) for x in bench.text("MEAS?").split(","))
    assert t_s == pytest.approx(100.0)
    assert speed == pytest.approx(1.0, rel=1e-3)
    assert 1e-6 < torque < 3e-6
    assert angle == pytest.approx(float(bench.text("MEAS:ANGL?")))


def read_trace(bench: Bench, line: str = "TRAC:DATA?") -> tuple[dict[str, Any], np.ndarray]:
    reply = bench.ask(line)
    assert isinstance(reply, BinaryReply)
    marker, header_bytes, data = reply.frames()
    assert marker == b"#BIN"
    header = json.loads(header_bytes)
    rows = np.frombuffer(data, dtype=header["dtype"]).reshape(header["shape"])
    return header, rows


def test_trace_data_fifo(bench: Bench) -> None:
    bench.run([("TRAC:COUN?", "0"), ("SYST:ADV 2", "OK"), ("TRAC:COUN?", "20")])
    header, rows = read_trace(bench, "TRAC:DATA? 5")
    assert header == {"shape": [5, 4], "dtype": "<f8",
                      "columns": ["t_s", "torque_n_m", "speed_rad_s", "angle_rad"],
                      "first_seq": 0, "period_s": 0.1}
    assert rows[:, 0] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])
    header, rows = read_trace(bench)
    assert header["first_seq"] == 5 and rows.shape == (15, 4)
    assert rows[0, 0] == pytest.approx(0.6) and rows[-1, 0] == pytest.approx(2.0)
    assert bench.text("TRAC:COUN?") == "0"
    header, rows = read_trace(bench)
    assert header["shape"] == [0, 4] and header["first_seq"] == 20


def test_trace_period_and_clear(bench: Bench) -> None:
    bench.run([("TRAC:PER 0.5", "OK"), ("TRAC:PER?", "0.5"), ("SYST:ADV 5", "OK"),
               ("TRAC:COUN?", "10"), ("TRAC:CLE", "OK"), ("TRAC:COUN?", "0"),
               ("SYST:ADV 1", "OK")])
    header, rows = read_trace(bench)
    assert header["period_s"] == 0.5 and header["first_seq"] == 10
    assert np.diff(rows[:, 0]) == pytest.approx([0.5])


def test_trace_overflow_raises_110_once_per_episode() -> None:
    bench = Bench(trace_capacity=10)
    bench.run([("SYST:ADV 2", "OK"), ("SYST:ADV 1", "OK"), ("TRAC:COUN?", "10"),
               ("SYST:ERR:COUN?", "1"),
               ("SYST:ERR?", re.compile(rf'{TRACE_OVERFLOW},"trace buffer overflow.*"'))])
    header, rows = read_trace(bench)
    assert header["first_seq"] == 20 and rows[0, 0] == pytest.approx(2.1)
    bench.run([("SYST:ADV 2", "OK"), ("SYST:ERR:COUN?", "1")])


def test_scene_commands(bench: Bench, tmp_path: Path) -> None:
    assert "blank" in bench.text("SCENE:LIST?").split(",")
    text = bench.text("SCENE:YAML?")
    assert "name: blank" in text
    other = tmp_path / "other scene.yaml"
    other.write_text(text.replace("name: blank", "name: copy").replace("seed: 0", "seed: 4"))
    bench.run([
        ("SYST:ADV 3", "OK"), ("SYST:SEED 11", "OK"), ("SYST:SEED?", "11"),
        (f'SCENE:LOAD "{other}"', "OK"),
        ("SCENE?", "copy"), ("SYST:TIME?", "0.0"), ("TRAC:COUN?", "0"), ("SYST:SEED?", "4"),
        ("SCENE:LOAD blank", "OK"), ("SCENE?", "blank"), ("SYST:SEED?", "0"),
    ])


def test_scene_raft_states_the_model_and_its_static_yield_torque(bench: Bench) -> None:
    """SCENE:RAFT? is JSON; a Bingham raft's static yield torque is what its scene text gives
    through the yield formula 2 pi tau_0 ((R - e)^2 + R^2) (the protocols' own reading)."""
    from granular_raft.protocols.measure.scene_info import parse_scene_info

    assert json.loads(bench.text("SCENE:RAFT?")) == {"model": "none"}
    bench.run([("SCENE:LOAD raft-bingham-0.76", "OK")])
    sample = json.loads(bench.text("SCENE:RAFT?"))
    assert sample["model"] == "bingham" and sample["phi"] == 0.76
    stated = parse_scene_info(bench.text("SCENE:YAML?")).static_yield_torque_n_m
    assert sample["static_yield_torque_n_m"] == pytest.approx(stated, rel=1e-12)
    assert sample["laws"]["inner"] == sample["laws"]["outer"]
    assert sample["laws"]["outer"]["flow_index"] == 1.0


def test_seed_makes_runs_repeatable(bench: Bench) -> None:
    def run() -> str:
        bench.run([("SCENE:LOAD blank", "OK"), ("SYST:SEED 123", "OK"), ("TORQ 1e-6", "OK"),
                   ("MOT ON", "OK"), ("MEAS:AVER 0", "OK"), ("SYST:ADV 5", "OK")])
        return bench.text("MEAS?")

    assert run() == run()


def test_limits_and_versions(bench: Bench) -> None:
    bench.run([
        ("LIM:TORQ?", "0.2"),
        ("LIM:SPE?", "314.0"),
        ("SYST:VERS?", re.compile(r"project=[^,]+,numpy=[^,]+,numba=[^,]+,pyzmq=[^,]+,"
                                  r"python=[^,]+")),
    ])


def test_clock_commands(bench: Bench) -> None:
    bench.run([
        ("SYST:CLOCK REALTIME", "OK"), ("SYST:CLOCK?", "REALTIME"),
        ("SYST:CLOCK:RATE 2.5", "OK"), ("SYST:CLOCK:RATE?", "2.5"),
        ("syst:clock lockstep", "OK"), ("SYST:CLOCK?", "LOCKSTEP"),
        ("SYST:CLOCK:RATE 1e4", "OK"),
    ])


def test_instrument_event_reaches_the_queue(bench: Bench) -> None:
    bench.run([
        ("TORQ 0.2", "OK"), ("MOT ON", "OK"), ("SYST:ADV 2", "OK"), ("MOT?", "OFF"),
        ("SYST:ERR:COUN?", "1"),
        ("SYST:ERR?", re.compile(rf'{OVERSPEED_TRIP},"Overspeed trip.*"')),
        ("SYST:ERR?", '0,"No error"'),
    ])


# --------------------------------------------------------------------------- error paths

BAD_REQUESTS: list[tuple[str | bytes, int, str]] = [
    # (request, code, text the message must contain)
    ("", SYNTAX_ERROR, "empty"),
    ("   \n", SYNTAX_ERROR, "empty"),
    (b"\xff\xfeMOT ON", SYNTAX_ERROR, "UTF-8"),
    ("1234", SYNTAX_ERROR, "'1234'"),
    ("MEAS:TORQ?junk", SYNTAX_ERROR, "MEAS:TORQ?junk"),
    ("MOT ON;MODE CSR", COMMAND_ERROR, "several commands"),
    ("X" * 5000, COMMAND_ERROR, "5000 bytes"),
    ("SPE " + "1" * 4100, COMMAND_ERROR, "4096"),
    ("FOO?", UNDEFINED_HEADER, "FOO?"),
    ("MEAS:TORQUES?", UNDEFINED_HEADER, "MEAS:TORQUES?"),
    ("MEAS:TORQ", UNDEFINED_HEADER, "query only"),
    ("SYST:ADV?", UNDEFINED_HEADER, "no query form"),
    ("TORQ", MISSING_PARAMETER, "-0.2 <= x <= 0.2 N·m"),
    ("SYST:ADV", MISSING_PARAMETER, "0 < x <= 3600 s"),
    ("SCENE:LOAD", MISSING_PARAMETER, "scene"),
    ("MOT", MISSING_PARAMETER, "ON, OFF"),
    ("SPE nan", DATA_TYPE_ERROR, "'nan'"),
    ("SPE NaN", DATA_TYPE_ERROR, "'NaN'"),
    ("TORQ inf", DATA_TYPE_ERROR, "'inf'"),
    ("TORQ -Infinity", DATA_TYPE_ERROR, "'-Infinity'"),
    ("SPE 1e999", DATA_OUT_OF_RANGE, "1e999"),
    ("SPE 1_0", DATA_TYPE_ERROR, "'1_0'"),
    ("SPE 0x10", DATA_TYPE_ERROR, "'0x10'"),
    ("SPE 1 rad/s", DATA_TYPE_ERROR, "'1 rad/s'"),
    ("SPE 1,2", DATA_TYPE_ERROR, "'1,2'"),
    ("SPE 1e9", DATA_OUT_OF_RANGE, "SPEed: 1e9 rad/s is above the maximum 314 rad/s"),
    ("SPE -400", DATA_OUT_OF_RANGE, "below the minimum -314 rad/s"),
    ("TORQ 0.3", DATA_OUT_OF_RANGE, "0.3 N·m is above the maximum 0.2 N·m"),
    ("SYST:ADV 0", DATA_OUT_OF_RANGE, "0 s must be above 0 s"),
    ("SYST:ADV -1", DATA_OUT_OF_RANGE, "-1 s"),
    ("SYST:ADV 3600.5", DATA_OUT_OF_RANGE, "above the maximum 3600 s"),
    ("SYST:CLOCK:RATE 0", DATA_OUT_OF_RANGE, "0 < x <= 10000"),
    ("SYST:CLOCK:RATE 2e4", DATA_OUT_OF_RANGE, "2e4"),
    ("SYST:CLOCK FAST", DATA_TYPE_ERROR, "LOCKSTEP, REALTIME"),
    ("MOT MAYBE", DATA_TYPE_ERROR, "'MAYBE'"),
    ("MODE XYZ", DATA_TYPE_ERROR, "CSS, CSR"),
    ("MEAS:TORQ? 1", SYNTAX_ERROR, "takes no parameter"),
    ("*IDN? now", SYNTAX_ERROR, "'now'"),
    ("*RST 1", SYNTAX_ERROR, "takes no parameter"),
    ("SYST:SEED 1.5", DATA_TYPE_ERROR, "'1.5'"),
    ("SYST:SEED 1e3", DATA_TYPE_ERROR, "'1e3'"),
    ("SYST:SEED -3", DATA_OUT_OF_RANGE, "-3"),
    ("TRAC:PER 0", DATA_OUT_OF_RANGE, "0.001"),
    ("TRAC:PER 101", DATA_OUT_OF_RANGE, "100 s"),
    ("MEAS:AVER -1", DATA_OUT_OF_RANGE, "-1 s"),
    ("MEAS:AVER 601", DATA_OUT_OF_RANGE, "600 s"),
    ("TRAC:DATA? 0", DATA_OUT_OF_RANGE, "0"),
    ("TRAC:DATA? x", DATA_TYPE_ERROR, "'x'"),
    ("SCENE:LOAD no-such-scene", DATA_OUT_OF_RANGE, "no-such-scene"),
    ('SCENE:LOAD "blank', SYNTAX_ERROR, "unbalanced"),
]


def error_of(reply: Reply) -> tuple[int, str]:
    assert isinstance(reply, str)
    match = re.fullmatch(r'ERR (-?\d+),"(.*)"', reply, flags=re.S)
    assert match, reply
    return int(match.group(1)), match.group(2)


def prepared_bench() -> Bench:
    """A bench with non-default settings, so that a reset by mistake would show."""
    bench = Bench()
    bench.run([("MOT ON", "OK"), ("MODE CSR", "OK"), ("SPE 0.5", "OK"), ("TORQ 1e-6", "OK"),
               ("MEAS:AVER 2", "OK"), ("TRAC:PER 0.2", "OK"), ("SYST:CLOCK:RATE 7", "OK"),
               ("SYST:SEED 5", "OK"), ("SYST:ADV 3", "OK")])
    return bench


@pytest.fixture(scope="module")
def shared_bench() -> Bench:
    return prepared_bench()


@pytest.mark.parametrize(("request_line", "code", "fragment"), BAD_REQUESTS,
                         ids=[repr(r[0])[:30] for r in BAD_REQUESTS])
def test_bad_request(shared_bench: Bench, request_line: str | bytes, code: int,
                     fragment: str) -> None:
    bench = shared_bench
    bench.text("*CLS")
    before = bench.snapshot()
    reply = bench.ask(request_line)
    got_code, message = error_of(reply)
    assert got_code == code, reply
    assert fragment in message, reply
    assert bench.snapshot() == before, "a bad request changed the instrument"
    assert bench.text("SYST:ERR:COUN?") == "1"
    assert "ERR " + bench.text("SYST:ERR?") == reply


def test_advance_in_realtime_is_refused(bench: Bench) -> None:
    bench.text("SYST:CLOCK REALTIME")
    before = bench.snapshot()
    code, message = error_of(bench.ask("SYST:ADV 1"))
    assert code == SETTINGS_CONFLICT and "LOCKSTEP" in message
    after = bench.snapshot()
    assert after.pop("SYST:TIME?") == before.pop("SYST:TIME?")
    assert after.pop("MEAS?") == before.pop("MEAS?")
    assert after == before


def test_bad_scene_file_keeps_old_scene(bench: Bench, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nliquid:\n  viscosity_pa_s: -1\n")
    bench.text("SYST:ADV 1")
    before = bench.snapshot()
    code, message = error_of(bench.ask(f"SCENE:LOAD {bad}"))
    assert code == SCENE_ERROR and "viscosity_pa_s" in message
    assert bench.snapshot() == before
    garbled = tmp_path / "garbled.yaml"
    garbled.write_text("name: [unclosed\n")
    code, message = error_of(bench.ask(f"SCENE:LOAD {garbled}"))
    assert code == SCENE_ERROR and "YAML" in message
    assert bench.snapshot() == before


def test_unexpected_exception_is_200(bench: Bench, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken() -> str:
        raise RuntimeError("wire came loose")

    monkeypatch.setattr(bench.emulator, "identity", broken)
    reply = bench.ask("*IDN?")
    assert reply == 'ERR -200,"*IDN?: unexpected RuntimeError: wire came loose"'
    assert bench.text("SYST:ERR?") == f'{EXECUTION_ERROR},"*IDN?: unexpected RuntimeError: ' \
                                      'wire came loose"'
    assert bench.text("MOT?") == "OFF"


def test_quotes_in_messages_are_doubled(bench: Bench) -> None:
    reply = bench.ask('SCENE:LOAD a"b')
    code, message = error_of(reply)
    assert code == DATA_OUT_OF_RANGE and 'a""b' in message
    assert "ERR " + bench.text("SYST:ERR?") == reply


# --------------------------------------------------------------------------- error queue

def test_error_queue_fifo_and_overflow(bench: Bench) -> None:
    for i in range(40):
        bench.ask(f"SPE {1000 + i}")
    assert bench.text("SYST:ERR:COUN?") == "32"
    for i in range(31):
        code, message = bench.text("SYST:ERR?").split(",", 1)
        assert int(code) == DATA_OUT_OF_RANGE and f"{1000 + i} rad/s" in message
    assert bench.text("SYST:ERR?") == f'{QUEUE_OVERFLOW},"Queue overflow"'
    assert bench.text("SYST:ERR?") == '0,"No error"'
    assert bench.text("SYST:ERR:COUN?") == "0"


def test_cls_clears_the_queue(bench: Bench) -> None:
    bench.ask("FOO")
    bench.ask("BAR")
    bench.run([("SYST:ERR:COUN?", "2"), ("*CLS", "OK"), ("SYST:ERR:COUN?", "0"),
               ("SYST:ERR?", '0,"No error"')])
