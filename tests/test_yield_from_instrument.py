"""Torques relative to the yield torque of a raft whose scene text states no yield stress.

A DEM-calibrated raft's law is fitted when its scene loads, so its yield is known only to the
instrument: a procedure asks ``SCENE:RAFT?`` (an emulator extension). A real instrument that
does not know the query leaves the yield unknown, and a sweep relative to it fails clearly.
"""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import pytest
from test_raft_calibrated import (  # tests/test_raft_calibrated.py
    physics_key,
    scene_data,
    sectors_of,
    table_for,
    write_scene,
    write_table,
)

from granular_raft.drivers import Rheometer, ZmqBackend
from granular_raft.drivers.errors import InstrumentError
from granular_raft.protocols.measure.scene_info import SceneInfoError
from granular_raft.protocols.procedure.load import parse_procedure
from granular_raft.protocols.run.launcher import EmbeddedEmulator
from granular_raft.protocols.run.runner import Runner
from granular_raft.protocols.steps.context import RunContext
from granular_raft.protocols.storage import metadata
from granular_raft.protocols.storage.store import RunStore

CALIBRATED_TEXT = "name: fitted\nraft: {model: dem-calibrated, surface_fraction: 0.76}\n"


class StubRheometer:
    """The two queries scene_info makes, and clear(): counted."""

    def __init__(self, text: str, sample: dict | None) -> None:
        self.scene_yaml = text
        self._sample = sample
        self.asked = 0
        self.cleared = 0

    @property
    def raft_sample(self) -> dict:
        self.asked += 1
        if self._sample is None:
            raise InstrumentError(-113, "Undefined header; SCENE:RAFT?")
        return self._sample

    def clear(self) -> None:
        self.cleared += 1


def context(rheo: StubRheometer) -> RunContext:
    return RunContext(rheo=rheo, sampler=None, outcome=None)  # type: ignore[arg-type]


def test_the_instruments_stated_yield_torque_is_used_and_asked_once_per_load() -> None:
    rheo = StubRheometer(CALIBRATED_TEXT, {"model": "dem-calibrated",
                                           "static_yield_torque_n_m": 2.5e-6})
    ctx = context(rheo)
    assert ctx.scene_info().static_yield_torque_n_m == 2.5e-6
    assert ctx.scene_info().static_yield_torque_n_m == 2.5e-6
    assert rheo.asked == 1


def test_an_instrument_without_the_query_leaves_the_yield_unknown() -> None:
    rheo = StubRheometer(CALIBRATED_TEXT, None)
    info = context(rheo).scene_info()
    assert rheo.cleared == 1  # the -113 does not stay in the error queue
    with pytest.raises(SceneInfoError, match="has no raft with a yield stress"):
        _ = info.static_yield_torque_n_m


def test_a_model_without_a_closed_form_yield_states_none() -> None:
    rheo = StubRheometer(CALIBRATED_TEXT, {"model": "dem", "static_yield_torque_n_m": None})
    with pytest.raises(SceneInfoError):
        _ = context(rheo).scene_info().static_yield_torque_n_m


def test_a_scene_text_with_a_yield_stress_needs_no_query() -> None:
    text = "name: b\nraft: {model: bingham, yield_stress_n_m: 1.0e-4}\n"
    rheo = StubRheometer(text, {"static_yield_torque_n_m": 9.9})
    info = context(rheo).scene_info()
    expected = 2 * math.pi * 1.0e-4 * ((0.030 - 0.0045) ** 2 + 0.030**2)
    assert info.static_yield_torque_n_m == pytest.approx(expected, rel=1e-12)
    assert rheo.asked == 0


def test_a_torque_sweep_on_a_calibrated_raft_is_scaled_by_its_fitted_yield(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """End to end: a table in a fresh cache, the embedded emulator, a sweep at 1.5 x yield."""
    monkeypatch.setenv("GRANULAR_RAFT_CACHE", str(tmp_path / "cache"))
    data = scene_data()
    data["rheometer"]["torque_noise_n_m"] = 0.0
    sectors = sectors_of(tmp_path, data)
    key = physics_key(sectors)
    write_table(table_for(sectors, key), tmp_path / "cache" / "calibration" / f"{key}.json")
    scene = write_scene(tmp_path / "calibrated.yaml", data)
    text = f"""\
name: yield-scaled
steps:
  - load: {{scene: "{scene}"}}
  - configure: {{mode: CSS}}
  - motor: on
  - sweep: {{name: steps, control: torque, values: [1.5], relative_to: yield, averaging_s: 1.0,
            settle: {{tolerance: 0.01, window_s: 2, min_time_s: 2, timeout_s: 60}}}}
  - motor: off
"""
    procedure = parse_procedure(text, str(tmp_path / "p.yaml"))
    out = tmp_path / "run.h5"
    with EmbeddedEmulator("blank", scene_dirs=[str(tmp_path)]) as emu, \
            Rheometer(ZmqBackend(emu.control)) as rheo:
        with RunStore.create(out, metadata.collect(rheo, procedure), root_table=True) as store:
            outcome = Runner(rheo).run(procedure, store)
        stated = rheo.raft_sample["static_yield_torque_n_m"]
    assert stated > 0
    point = outcome.points[0]
    assert point.setpoint == pytest.approx(1.5 * stated, rel=1e-12)
    assert point.omega_rad_s > 0  # 1.5 x the static yield torque makes the raft flow
    with h5py.File(out, "r") as file:  # what was recorded is the torque sent
        assert file["results"]["setpoint"][0] == point.setpoint
