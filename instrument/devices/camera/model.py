"""The under-raft camera: a device that exposes frames while simulated time advances.

Frames are exposed at the frame rate while acquisition is on, never on a query. An exposure
starting at t covers [t, t + exposure]; its frame is rendered once time has passed its end
(and, for a particle raft, once the raft has recorded its grains at the exposure's instants).
The rate in force is at most 1 / (exposure + readout), and 1 / (pair interval + exposure +
readout) in double-frame (PIV) mode, where each trigger exposes two frames ``pair_interval_s``
apart. Frames queue on the camera (``queue_frames``, the oldest dropped on overflow with event
111); the newest frame stays for CAM:GRAB?. Each frame keeps its ground truth (the beads in
view at each exposure instant) for tests and benchmarks (CAM:TRUTH?), never for the analysis.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from granular_raft.instrument.devices.base import BuildContext
from granular_raft.instrument.devices.camera.fields import BITS, PIXEL_FORMATS
from granular_raft.instrument.devices.camera.render import digitise, expose
from granular_raft.instrument.devices.camera.scenery import (
    Beads,
    SectorImages,
    SyntheticRaft,
    beads_of_sector,
)
from granular_raft.instrument.devices.camera.view import View
from granular_raft.instrument.errors import (
    CAMERA_OVERFLOW,
    DATA_OUT_OF_RANGE,
    SETTINGS_CONFLICT,
    InstrumentError,
)
from granular_raft.instrument.rafts.base import RaftSnapshot

DEPTH_NAMES = {"MONO8": "Mono8", "MONO12": "Mono12", "MONO16": "Mono16"}


@dataclass
class Frame:
    """One frame: its pixels and the metadata of the wire contract."""

    pixels: np.ndarray
    meta: dict[str, Any]
    truth: list[Beads] = field(default_factory=list, repr=False)


@dataclass
class _Exposure:
    frame_id: int
    start_s: float
    instants: np.ndarray
    pair: dict[str, Any] | None


def _finite(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InstrumentError(DATA_OUT_OF_RANGE, f"{name}: {value} {unit} is not a finite number")
    return value


class Camera:
    """An under-raft camera filming the outer gap (see the module docstring)."""

    def __init__(self, section: Mapping[str, Any], scene: Mapping[str, Any],
                 ctx: BuildContext) -> None:
        self._p = dict(section)
        self.view = View.of_scene(section, scene["geometry"])
        self.model = str(section["model"])
        self._rheometer = ctx.devices["rheometer"]
        self._raft = ctx.raft
        self._seed = int(ctx.seed)
        self._long_call = ctx.long_call
        self._stop_requested = ctx.stop_requested
        self.queue: deque[Frame] = deque()
        self.newest: Frame | None = None
        self._pending: list[_Exposure] = []
        self._events: list[tuple[int, str]] = []
        self._next_frame_id = 0
        self._dropped = 0
        self._synthetic: SyntheticRaft | None = None
        # a particle raft records its grains at the exposures' instants; a raft that can
        # film grains but is told not to (films_particles False) gets the synthetic raft
        self._scheduled = (hasattr(self._raft, "schedule_snapshots")
                           and bool(getattr(self._raft, "films_particles", True)))
        self._recorded: dict[float, RaftSnapshot] = {}
        self._images = SectorImages()  # bead ids that survive the sector's seam
        if self._raft is not None and not self._scheduled:
            phi = float(getattr(getattr(self._raft, "config", None), "phi", 0.75))
            diameter = float(getattr(getattr(self._raft, "config", None),
                                     "particle_diameter_m", 140e-6))
            self._synthetic = SyntheticRaft(self.view, phi, section["synthetic_seed_density"],
                                            np.random.default_rng(self._seed + 17), diameter)
        self.reset()

    # ------------------------------------------------------------------ settings
    def reset(self) -> None:
        """*RST: power-on settings; acquisition off; the frames taken stay."""
        p = self._p
        self.exposure_s = float(p["exposure_s"])
        self.frame_rate_hz = float(p["frame_rate_hz"])
        self.pixel_format = str(p["pixel_format"])
        self.roi = (0, 0, self.view.width_px, self.view.height_px)
        self.pair_mode = False
        self.pair_interval_s = float(p["pair_interval_s"])
        self.acquiring = False
        self._pending = []
        self._next_start_s: float | None = None

    def reseed(self, seed: int) -> None:
        self._seed = int(seed)

    @property
    def seed(self) -> int:
        return self._seed

    def _require_idle(self, name: str) -> None:
        if self.acquiring:
            raise InstrumentError(SETTINGS_CONFLICT, f"{name}: cannot change while acquiring; "
                                  "allowed after CAM:ACQ OFF")

    def set_exposure(self, seconds: float) -> None:
        value = _finite("CAM:EXP", seconds, "s")
        if not 1e-6 <= value <= 1.0:
            raise InstrumentError(DATA_OUT_OF_RANGE, f"CAM:EXP: {value:g} s is outside 1e-06 "
                                  "to 1 s")
        self._require_idle("CAM:EXP")
        self.exposure_s = value

    def set_rate(self, hz: float) -> None:
        value = _finite("CAM:RATE", hz, "Hz")
        if not 0.01 <= value <= 10000.0:
            raise InstrumentError(DATA_OUT_OF_RANGE, f"CAM:RATE: {value:g} Hz is outside 0.01 "
                                  "to 10000 Hz")
        self._require_idle("CAM:RATE")
        self.frame_rate_hz = value

    def set_roi(self, roi: tuple[int, int, int, int]) -> None:
        x, y, w, h = (int(v) for v in roi)
        width, height = self.view.width_px, self.view.height_px
        if w < 8 or h < 8 or x < 0 or y < 0 or x + w > width or y + h > height:
            raise InstrumentError(DATA_OUT_OF_RANGE, f"CAM:ROI: {x},{y},{w},{h} does not fit "
                                  f"the {width} x {height} sensor; allowed: x, y >= 0, w, h >= "
                                  f"8, x + w <= {width}, y + h <= {height}")
        self._require_idle("CAM:ROI")
        self.roi = (x, y, w, h)

    def set_pixel_format(self, name: str) -> None:
        upper = str(name).upper()
        if upper not in PIXEL_FORMATS:
            raise InstrumentError(DATA_OUT_OF_RANGE, f"CAM:PIX: {name!r}; allowed: "
                                  + ", ".join(PIXEL_FORMATS))
        self._require_idle("CAM:PIX")
        self.pixel_format = upper

    def set_pair_mode(self, on: bool) -> None:
        self._require_idle("CAM:PAIR")
        self.pair_mode = bool(on)

    def set_pair_interval(self, seconds: float) -> None:
        value = _finite("CAM:PAIR:INT", seconds, "s")
        if not max(self.exposure_s, 1e-6) <= value <= 1.0:
            raise InstrumentError(DATA_OUT_OF_RANGE, f"CAM:PAIR:INT: {value:g} s is outside "
                                  f"the exposure ({self.exposure_s:g} s) to 1 s")
        self._require_idle("CAM:PAIR:INT")
        self.pair_interval_s = value

    def rate_in_force_hz(self) -> float:
        """The frame (or pair) rate the sensor can keep with the exposure in force."""
        readout = float(self._p["readout_s"])
        busy = self.exposure_s + readout + (self.pair_interval_s if self.pair_mode else 0.0)
        return min(self.frame_rate_hz, 1.0 / busy)

    def set_acquisition(self, on: bool) -> None:
        """Start (exposures from the next control period on) or stop (exposures that have
        begun are finished) acquisition."""
        if on and not self.acquiring:
            self._next_start_s = self._rheometer.sim_time_s
        self.acquiring = bool(on)

    # ------------------------------------------------------------------ time
    def prepare(self, dt_s: float) -> None:
        """Plan the exposures that start in the coming advance; ask a particle raft to record
        its grains at their instants."""
        t0 = self._rheometer.sim_time_s
        t1 = t0 + max(0, round(dt_s / self._rheometer.control_period_s)) * (
            self._rheometer.control_period_s)
        fresh: list[_Exposure] = []
        while self.acquiring and self._next_start_s is not None and self._next_start_s < t1:
            start = self._next_start_s
            starts = [start, start + self.pair_interval_s] if self.pair_mode else [start]
            pair_id = self._next_frame_id
            for index, begin in enumerate(starts):
                samples = int(self._p["exposure_samples"])
                instants = begin + (np.arange(samples) + 0.5) / samples * self.exposure_s
                pair = ({"pair_id": pair_id, "index": index,
                         "interval_s": self.pair_interval_s} if self.pair_mode else None)
                fresh.append(_Exposure(self._next_frame_id, begin, instants, pair))
                self._next_frame_id += 1
            self._next_start_s = start + 1.0 / self.rate_in_force_hz()
        self._pending.extend(fresh)
        if self._synthetic is not None and self._pending:  # move at the field of now
            snap = self._raft.snapshot(t0)
            self._synthetic.follow(snap.bin_centres_m, snap.omega_rad_s, t0)
        if self._scheduled and fresh:
            self._raft.schedule_snapshots(np.concatenate([e.instants for e in fresh]))

    def process(self, dt_s: float) -> list[Frame]:
        """Render every exposure that has ended (and, for a particle raft, whose instants the
        raft has recorded); return the new frames, oldest first."""
        now = self._rheometer.sim_time_s
        if self._scheduled:
            film = getattr(self._raft, "film", None)
            if film is not None:  # grains run only for the camera (a calibrated raft)
                # the sector's run touches nothing a query reads: the server answers meanwhile,
                # and an ABOR cuts a long lead-in short
                speed = self._rheometer.true_speed_rad_s()
                self._long_call(lambda: film(now, speed, self._stop_requested))
            for instant, snap in self._raft.take_snapshots():
                self._recorded[float(instant)] = snap
        ready = [e for e in self._pending if self._ready(e, now)]
        frames = [self._render(e) for e in ready]
        self._pending = [e for e in self._pending if not self._ready(e, now)]
        if self._synthetic is not None and (self.acquiring or self._pending):
            snap = self._raft.snapshot(now)
            self._synthetic.follow(snap.bin_centres_m, snap.omega_rad_s, now)
        for frame in frames:
            self._keep(frame)
        return frames

    def _ready(self, exposure: _Exposure, now: float) -> bool:
        if exposure.instants[-1] > now + 1e-12:
            return False
        return not self._scheduled or all(float(t) in self._recorded
                                          for t in exposure.instants)

    def _beads(self, time_s: float) -> Beads:
        if self._raft is None:
            return Beads.none(time_s)
        if self._synthetic is not None:
            return self._synthetic.at(time_s)
        return beads_of_sector(self._recorded.pop(float(time_s)), self.view, self._images)

    def _render(self, exposure: _Exposure) -> Frame:
        x0, y0, w, h = self.roi
        truth = [self._beads(t) for t in exposure.instants]
        samples = []
        for beads in truth:
            u, v = self.view.to_pixels(beads.x, beads.y)
            samples.append((u - x0, v - y0, beads.radius / self.view.pixel_size_m))
        p = self._p
        irradiance = expose(samples, (h, w), int(p["supersample"]), float(p["psf_sigma_px"]),
                            float(p["background_fraction"]))
        bits = BITS[self.pixel_format]
        rng = np.random.default_rng([self._seed, exposure.frame_id])
        pixels = digitise(irradiance, float(p["illumination_photons_per_s"]) * self.exposure_s,
                          float(p["quantum_efficiency"]), float(p["read_noise_e"]),
                          float(p["full_well_e"]), float(p["gain_dn_per_e"]),
                          float(p["black_level_dn"]), bits, rng)
        meta = {
            "pixel_format": DEPTH_NAMES[self.pixel_format], "bit_depth": bits,
            "frame_id": exposure.frame_id, "sim_time_s": float(exposure.start_s),
            "exposure_s": self.exposure_s, "pixel_size_m": self.view.pixel_size_m,
            "roi": [x0, y0, w, h], "sensor": [self.view.width_px, self.view.height_px],
            "cell_from_pixel": self.view.cell_from_pixel(),
            "moving_wall_radius_m": self.view.moving_wall_radius_m,
            "fixed_wall_radius_m": self.view.fixed_wall_radius_m, "gap": "outer",
            "pair": exposure.pair, "frame_rate_hz": self.rate_in_force_hz(),
            "gain_dn_per_e": float(p["gain_dn_per_e"]) * 2.0 ** (bits - 8),
            "black_level_dn": float(p["black_level_dn"]) * 2.0 ** (bits - 8),
            "model": self.model,
        }
        return Frame(pixels, meta, truth)

    def _keep(self, frame: Frame) -> None:
        self.newest = frame
        self.queue.append(frame)
        limit = int(self._p["queue_frames"])
        if len(self.queue) > limit:
            dropped = len(self.queue) - limit
            for _ in range(dropped):
                self.queue.popleft()
            if self._dropped == 0:
                self._events.append((CAMERA_OVERFLOW, f"camera buffer overflow at t = "
                                     f"{frame.meta['sim_time_s']:.6g} s: more than {limit} "
                                     "frames waiting, the oldest were dropped; read CAM:DATA? "
                                     "more often or lower CAM:RATE"))
            self._dropped += dropped

    def take(self, count: int | None) -> list[Frame]:
        """The oldest frames waiting, at most ``count``, removed."""
        n = len(self.queue) if count is None else min(count, len(self.queue))
        self._dropped = 0
        return [self.queue.popleft() for _ in range(n)]

    def pop_events(self) -> list[tuple[int, str]]:
        events, self._events = self._events, []
        return events
