"""A calibrated raft's camera films grains: the outer gap's DEM sector, run only while the
camera acquires, sheared at the rotor's speed (instrument/rafts/calibrated/filming.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_raft_calibrated import (  # tests/test_raft_calibrated.py
    physics_key,
    scene_data,
    sectors_of,
    table_for,
    write_scene,
    write_table,
)

from granular_raft.instrument.emulator import Emulator
from granular_raft.instrument.rafts.calibrated import table as table_module

SPEED_RAD_S = 2.0
SECTOR_RAD = 0.1
"""A small sector (about 650 disks) keeps the test short; the key ignores the angle."""


@pytest.fixture
def calibrated(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A calibrated scene with a synthetic table in a fresh cache; ``make(**raft)`` writes
    it with raft keys overridden."""
    monkeypatch.setenv("GRANULAR_RAFT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(table_module, "SHIPPED", tmp_path / "shipped")

    def make(**raft) -> Path:
        data = scene_data()
        data["raft"].update(sector_angle_rad=SECTOR_RAD, film_lead_in_strain=0.05, **raft)
        sectors = sectors_of(tmp_path, data)
        key = physics_key(sectors)
        write_table(table_for(sectors, key), tmp_path / "cache" / "calibration" / f"{key}.json")
        return write_scene(tmp_path / "calibrated.yaml", data)

    return make


def spin(emu: Emulator, seconds: float) -> None:
    rheo = emu.rheometer
    rheo.set_mode("CSR")
    rheo.set_motor(True)
    rheo.set_speed_setpoint(SPEED_RAD_S)
    emu.process(seconds)


def test_the_camera_films_grains_sheared_at_the_rotors_speed(calibrated) -> None:
    emu = Emulator(calibrated())
    spin(emu, 1.0)
    assert emu.raft.filmed.raft is None  # no acquisition, no grains: only the laws ran
    camera = emu.device("camera")
    camera.set_pair_mode(True)
    camera.set_acquisition(True)
    frames = emu.process(0.003)["camera"]
    assert emu.raft.filmed.disks > 500
    first, second = frames[0], frames[1]
    assert first.meta["pair"]["index"] == 0 and second.meta["pair"]["index"] == 1
    a, b = first.truth[0], second.truth[0]
    assert a.x.size > 500 and b.x.size > 500  # grains in view (images enter and leave it)
    common, ia, ib = np.intersect1d(a.ids, b.ids, return_indices=True)
    assert common.size > 300
    r = np.hypot(a.x[ia], a.y[ia])
    turned = np.angle(np.exp(1j * (np.arctan2(b.y[ib], b.x[ib]) - np.arctan2(a.y[ia], a.x[ia]))))
    interval = second.meta["sim_time_s"] - first.meta["sim_time_s"]
    omega = turned / interval
    moving, fixed = first.meta["moving_wall_radius_m"], first.meta["fixed_wall_radius_m"]
    s = (r - moving) / (fixed - moving)
    near_cylinder = omega[s < 0.15].mean()
    near_cup = omega[s > 0.85].mean()
    # the DEM's flow: grains at the turning cylinder follow it, those at the cup do not
    assert near_cylinder > 0.5 * SPEED_RAD_S
    assert near_cup < 0.5 * near_cylinder
    assert math.isfinite(float(first.pixels.mean())) and first.pixels.std() > 0


def test_a_scene_that_films_no_grains_gets_the_synthetic_raft(calibrated) -> None:
    emu = Emulator(calibrated(film_grains=False))
    spin(emu, 0.5)
    camera = emu.device("camera")
    camera.set_acquisition(True)
    frames = emu.process(0.05)["camera"]
    assert frames and frames[0].truth[0].x.size > 0  # the synthetic raft's beads
    assert emu.raft.filmed.raft is None


def test_a_lead_in_is_run_at_each_new_speed_and_cut_for_a_creeping_rotor(
        calibrated, monkeypatch: pytest.MonkeyPatch) -> None:
    from granular_raft.instrument.rafts.calibrated import filming

    monkeypatch.setattr(filming, "LEAD_IN_MAX_S", 2e-3)
    emu = Emulator(calibrated())
    sector = emu.raft.filmed
    sector.schedule([0.5])
    sector.film(0.5, 1e-6)  # one strain unit at 1e-6 rad/s would be 1.5e5 s of DEM
    assert sector.lead_ins == 1 and sector.lead_in_s == pytest.approx(2e-3)
    sector.schedule([0.6])
    sector.film(0.6, 1.02e-6)  # within 5 %: the same steady state, no new lead-in
    assert sector.lead_ins == 1
    sector.schedule([0.7])
    sector.film(0.7, 5.0)  # a new speed: a new lead-in, 0.05 strain at 5 rad/s (1.5 ms)
    assert sector.lead_ins == 2
    assert sector.lead_in_s == pytest.approx(2e-3 + 0.05 * 0.0045 / (0.030 * 5.0), rel=1e-6)
    assert [t for t, _ in sector.take()] == [0.5, 0.6, 0.7]


def test_an_abort_cuts_a_lead_in_short_and_keeps_the_instants_for_the_next_advance(
        calibrated, monkeypatch: pytest.MonkeyPatch) -> None:
    """An ABOR (stop_requested true) between two pieces of a lead-in ends the sector's run
    there: no snapshot is taken, the instants stay wanted, and the next call leads in afresh
    (in full) before it films them."""
    from granular_raft.instrument.rafts.calibrated import filming

    monkeypatch.setattr(filming, "LEAD_IN_MAX_S", 3e-3)
    monkeypatch.setattr(filming, "LEAD_IN_PIECE_S", 1e-3)
    emu = Emulator(calibrated())
    sector = emu.raft.filmed
    sector.schedule([0.5, 0.5001])
    asked = []

    def abort_after_two_pieces() -> bool:
        asked.append(True)
        return len(asked) > 2

    sector.film(0.6, 1e-3, abort_after_two_pieces)  # a creeping rotor: the cap, 3 pieces
    assert sector.lead_in_s == pytest.approx(2e-3) and sector.lead_ins == 0
    assert sector.take() == []
    sector.film(0.6, 1e-3)
    assert sector.lead_ins == 1 and sector.lead_in_s == pytest.approx(2e-3 + 3e-3)
    assert [t for t, _ in sector.take()] == [0.5, 0.5001]


def test_the_camera_hands_the_servers_abort_to_the_filmed_sector(calibrated) -> None:
    """The emulator's stop_requested (a server sets it to its ABOR flag) reaches the sector
    through the camera: with it set, an acquisition's first lead-in does not run."""
    emu = Emulator(calibrated())
    spin(emu, 0.2)
    emu.stop_requested = lambda: True
    camera = emu.device("camera")
    camera.set_pair_mode(True)
    camera.set_acquisition(True)
    assert emu.process(0.003)["camera"] == []   # no grains sheared yet: no frame
    assert emu.raft.filmed.lead_in_s == 0.0
    emu.stop_requested = lambda: False
    frames = emu.process(0.003)["camera"]
    assert frames and emu.raft.filmed.lead_ins == 1
