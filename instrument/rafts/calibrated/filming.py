"""The grains a calibrated raft's camera films: the outer gap's DEM sector, run only while the
camera acquires.

The calibrated raft's torque comes from its laws (cheap); what the camera films must be
grains. When the camera first asks for exposure instants, the outer gap's DEM sector of the
scene (the physics and the sector angle its table was measured with) is built,
its packing from the disk cache, and sheared by ``lead_in_strain`` strain units at the
rotor's present speed, so that the first frame shows a flowing raft and not a packing at
rest; so again whenever the rotor's speed has changed by more than SPEED_CHANGE since the
sector last ran (a new torque step: a new steady state). Then it runs through the camera's
instants at the rotor's speed of that moment, its disks dragged towards the Couette surface
flow (as in the calibration's runs). Instants
closer than ``max_gap_s`` are run through continuously (an exposure's samples, the two
frames of a PIV pair, a fast frame rate); over a longer gap the sector is not advanced: it
resumes where it stopped, so successive triggers sample the sheared raft instead of filming
it through time. The grains' motion within a trigger is the DEM's. A lead-in runs in pieces
of LEAD_IN_PIECE_S and stops between two when the advance is to end (ABOR, a server stop):
the instants due are then kept for the next advance, which starts the lead-in afresh.

Assumptions: the sector feels the rotor's speed at the end of each advance (the speed is
steady while the camera films a steady state); its drag acts towards the Couette flow, not
the liquid's own surface velocity; it exchanges no torque with the rotor (the laws do).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from granular_raft.instrument.errors import NUMERICAL_FAULT, InstrumentError
from granular_raft.instrument.flowcurve.spec import moving_wall_radius_m
from granular_raft.instrument.flowcurve.task import couette_flow
from granular_raft.instrument.rafts.base import RaftSnapshot
from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.errors import DemInstabilityError

MIN_SPEED_RAD_S = 1e-9
"""Below this the lead-in has no strain to run (a rotor at rest)."""
SPEED_CHANGE = 0.05
"""Relative change of the rotor's speed that makes the sector run a new lead-in."""
LEAD_IN_MAX_S = 0.2
"""Longest lead-in (s of sim time): a creeping rotor would ask for hours of DEM for one
strain unit, so a lead-in is cut here (at 1 rad/s a strain unit is 0.15 s; at 0.3 rad/s
the cut leaves 0.4 strain units). It runs inside one SYST:ADV: 0.2 s of a 1,000-disk sector
is about a minute of this host, inside a client's advance timeout."""
LEAD_IN_PIECE_S = 0.01
"""A lead-in's piece (s of sim time, about 3 s of wall time for 1,000 disks): how long an
ABOR waits for the filmed sector at most."""


def _never() -> bool:
    return False


class FilmedSector:
    """The outer sector of a calibrated raft, built on the camera's first request."""

    def __init__(self, cfg: DemConfig, seed: int, lead_in_strain: float,
                 max_gap_s: float) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.lead_in_strain = float(lead_in_strain)
        self.max_gap_s = float(max_gap_s)
        self.raft: Any = None
        """The DEM sector (None until the camera first asks for instants)."""
        self.clock_s: float | None = None
        """The sim time the sector stands for (None before the first instant)."""
        self.lead_in_s = 0.0
        """Sim time of all lead-in runs so far (s), for the record."""
        self.lead_ins = 0
        self._speed: float | None = None
        """The wall speed the sector last ran at (rad/s)."""
        self._wanted: list[float] = []
        self._taken: list[tuple[float, RaftSnapshot]] = []

    def schedule(self, times_s: Any) -> None:
        """Record the sector at these sim times as they are passed."""
        self._wanted = sorted(set(self._wanted) | {float(t) for t in times_s})

    def take(self) -> list[tuple[float, RaftSnapshot]]:
        """(requested time, snapshot) of every instant recorded since the last call."""
        taken, self._taken = self._taken, []
        return taken

    def film(self, now_s: float, wall_speed_rad_s: float,
             stop_requested: Callable[[], bool] | None = None) -> None:
        """Run through every wanted instant up to ``now_s`` at ``wall_speed_rad_s``; if
        ``stop_requested()`` turns true during a lead-in, stop there and keep the instants."""
        due = [t for t in self._wanted if t <= now_s + 1e-12]
        if not due:
            return
        omega = float(wall_speed_rad_s)
        flow = couette_flow(self.cfg, omega)
        try:
            if self.raft is None:
                self._build()
            if self._speed is None or abs(omega - self._speed) > SPEED_CHANGE * max(
                    abs(omega), abs(self._speed), MIN_SPEED_RAD_S):
                if not self._lead_in(omega, flow, stop_requested or _never):
                    self._speed = None  # cut short: the next advance leads in afresh
                    return
                self.clock_s = None  # the next instant starts a trigger
            self._wanted = [t for t in self._wanted if t > now_s + 1e-12]
            self._speed = omega
            for t in due:
                if self.clock_s is None or t - self.clock_s > self.max_gap_s:
                    self.clock_s = t  # a new trigger: resume where the sector stopped
                elif t > self.clock_s:
                    self.raft.advance(t - self.clock_s, omega, flow)
                    self.clock_s = t
                self._taken.append((t, self._snapshot(t)))
        except (DemInstabilityError, ValueError) as exc:
            raise InstrumentError(NUMERICAL_FAULT, f"DEM instability in the filmed sector: "
                                  f"{exc}") from exc

    def _build(self) -> None:
        from granular_raft.instrument.rafts.dem.model import build_sector, sector_seed

        self.raft, _ = build_sector(self.cfg, sector_seed(self.seed, "outer"))
        self.raft.threads = 1

    def _lead_in(self, omega: float, flow: Any, stop_requested: Callable[[], bool]) -> bool:
        """Shear lead_in_strain strain units at ``omega`` (nothing at rest), in pieces;
        False if ``stop_requested`` cut it short."""
        rate = moving_wall_radius_m(self.cfg) * abs(omega) / self.cfg.gap_width_m
        if self.lead_in_strain <= 0 or abs(omega) <= MIN_SPEED_RAD_S:
            return True
        left = min(self.lead_in_strain / rate, LEAD_IN_MAX_S)
        while left > 1e-12:  # float dust of the pieces' sum runs no empty piece
            if stop_requested():
                return False
            piece = min(LEAD_IN_PIECE_S, left)
            self.raft.advance(piece, omega, flow)
            self.lead_in_s += piece
            left -= piece
        self.lead_ins += 1
        return True

    def _snapshot(self, time_s: float) -> RaftSnapshot:
        state = self.raft.state()
        return RaftSnapshot(time_s, extra={"sectors": {"outer": state},
                                           "sector_angle_rad": {"outer": self.raft.sector}})

    @property
    def disks(self) -> int:
        return 0 if self.raft is None else int(self.raft.n_mobile)

    def describe(self) -> str:
        if self.raft is None:
            return "filmed sector: not built (the camera has not acquired)"
        return (f"filmed sector: {self.disks} disks in {self.raft.sector:.3g} rad, "
                f"{self.lead_ins} lead-in(s) of {self.lead_in_strain:g} strain "
                f"({self.lead_in_s:.3g} s in all)")
