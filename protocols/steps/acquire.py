"""``acquire:``: a sweep that films the raft at the steady state of every setpoint.

Each setpoint is measured as in ``sweep`` (steady, then averaged; the same results table and
raw series); then, the setpoint still applied, the under-raft camera takes ``pairs`` frame
pairs (double-frame mode, the interval chosen to move the raft at the moving wall by
``target_px``) while instrument time goes on, the PIV field of every pair is computed
(protocols/analysis/imaging/piv.py), with ``tracking`` its beads are tracked too
(protocols/analysis/imaging/ptv.py, the pair's PIV field as the guess of their motion:
guess.py), and the acquisition is stored in the step's group (protocols/storage/frames.py;
docs/data.md, "Camera acquisitions"): the frames' headers, the PIV fields, the tracked beads
and, with ``keep_frames``, the frames themselves. With ``rest_pairs`` the raft is first
brought to rest (setpoint 0, steady) and filmed: static pairs, the noise floor (PIV and
tracking) that the fluctuations T(s) are corrected by.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from granular_raft.drivers.camera import Camera
from granular_raft.drivers.schema import (
    Key,
    boolean,
    integer,
    mapping,
    number,
    number_list,
    optional,
)
from granular_raft.protocols.measure.acquisition import Acquisition, acquire_pairs, pair_interval
from granular_raft.protocols.measure.point import measure_point
from granular_raft.protocols.measure.results import PointResult
from granular_raft.protocols.measure.scene_info import DEFAULT_RADIUS_M
from granular_raft.protocols.steps.base import register
from granular_raft.protocols.steps.context import RunContext, StepError
from granular_raft.protocols.steps.sweep import SWEEP_KEYS, Sweep, ramp_first
from granular_raft.protocols.storage.frames import REST, write_acquisition
from granular_raft.protocols.storage.store import PointTable

if TYPE_CHECKING:  # scipy: imported only when frames are taken
    from granular_raft.protocols.analysis.imaging.piv import PivSettings, VectorField
    from granular_raft.protocols.analysis.imaging.ptv import BeadTracks

T, TORQUE, SPEED = 0, 1, 2
TRACK_MAX_DISPLACEMENT_PX = 3.0
"""Search radius of the tracking (px) about the PIV field's motion: above the PIV's error
next to a DEM raft's moving wall (up to 2.3 px at target_px = 3), under a bead (4.7 px)."""

ACQUIRE_KEYS: dict[str, Key] = {
    **SWEEP_KEYS,
    "pairs": Key(integer(1, 10_000), 16, doc="frame pairs per setpoint"),
    "rest_pairs": Key(integer(0, 10_000), 0,
                      doc="frame pairs of the raft at rest before the first setpoint (0: none)"),
    "target_px": Key(number(0, 16, low_open=True, unit="px"), 3.0,
                     doc="displacement of the raft at the moving wall between a pair's frames"),
    "max_interval_s": Key(number(0, 1, low_open=True, unit="s"), 1.0,
                          doc="longest pair interval (slow flows, the raft at rest)"),
    "frame_rate_hz": Key(number(0.01, 1000, unit="Hz"), 10.0, doc="pairs per second"),
    "exposure_s": Key(optional(number(1e-6, 1, unit="s")), None,
                      doc="exposure; default the camera's"),
    "keep_frames": Key(boolean(), False, doc="store the frames too, not only the PIV fields"),
    "tracking": Key(boolean(), True,
                    doc="track the beads of every pair too (per-grain v_theta(s), T(s))"),
    "piv_windows": Key(number_list(integer(8, 256)), (64, 32, 32),
                       doc="PIV window side of each pass (px)"),
}


def _mean_std(values: np.ndarray) -> tuple[float, float]:
    if not values.size:
        return float("nan"), float("nan")
    return float(values.mean()), float(values.std())


@register
@dataclass(frozen=True)
class Acquire(Sweep):
    """A sweep with a camera acquisition at the steady state of every point (module doc)."""

    pairs: int = 16
    rest_pairs: int = 0
    target_px: float = 3.0
    max_interval_s: float = 1.0
    frame_rate_hz: float = 10.0
    exposure_s: float | None = None
    keep_frames: bool = False
    tracking: bool = True
    piv_windows: tuple[int, ...] = (64, 32, 32)

    kind = "acquire"
    schema = ramp_first(mapping(ACQUIRE_KEYS))

    @property
    def piv_settings(self) -> PivSettings:
        from granular_raft.protocols.analysis.imaging.piv import PivSettings

        return PivSettings(windows=tuple(int(w) for w in self.piv_windows))

    # -- the sweep's hooks -----------------------------------------------------------------

    def before_points(self, ctx: RunContext, name: str, table: PointTable | None) -> None:
        if table is not None:
            # laid out as a sweep's group (read so by any reader), plus its acquisitions
            table.group.attrs["kind"] = "sweep"
            table.group.attrs["step_kind"] = self.kind
        if self.rest_pairs <= 0:
            return
        label = ctx.label(name)

        def tick(sim_time_s: float) -> None:
            ctx.report(sim_time_s, f"{label}/rest", self.control, 0.0)

        point = measure_point(ctx.rheo, ctx.sampler, self, -1, 0.0, tick)
        ctx.collect_events(point)
        self._acquire(ctx, name, table, point, REST, self.rest_pairs, static=True)

    def after_point(self, ctx: RunContext, name: str, point: PointResult,
                    table: PointTable | None) -> None:
        self._acquire(ctx, name, table, point, f"{point.index:04d}", self.pairs, static=False)

    # -- one acquisition -------------------------------------------------------------------

    def _geometry(self, ctx: RunContext, cam: Camera) -> tuple[float, float]:
        """(R, pixel size): R from the scene text (else the paper's 30 mm), the pixel from
        CAM?."""
        sensor = cam.sensor
        if sensor is None:
            raise StepError("acquire needs a camera; the instrument's scene has none "
                            "(CAM? answers NONE): load a scene with a camera: section")
        try:
            radius = ctx.scene_info().radius_m
        except StepError:
            radius = DEFAULT_RADIUS_M
        return radius, sensor.pixel_size_m

    def _acquire(self, ctx: RunContext, name: str, table: PointTable | None,
                 point: PointResult, key: str, n_pairs: int, *, static: bool) -> None:
        # scipy (PIV) only once frames are taken, so that `rheo run` starts fast
        from granular_raft.protocols.analysis.imaging.piv import piv_pair

        cam = Camera(ctx.rheo.backend)          # shares the run's connection: never closed
        radius, pixel = self._geometry(ctx, cam)
        omega = 0.0 if static else point.omega_rad_s
        exposure = self.exposure_s if self.exposure_s is not None else cam.exposure_s
        interval = pair_interval(omega, radius, pixel, self.target_px, exposure,
                                 self.max_interval_s)
        label = ctx.label(name)

        def tick(sim_time_s: float) -> None:
            ctx.report(sim_time_s, f"{label}/camera", self.control, point.setpoint)

        acq = acquire_pairs(cam, ctx.sampler, n_pairs, interval, self.frame_rate_hz,
                            self.exposure_s, tick)
        events = [f"{e.code},{e.message}" for e in ctx.rheo.drain_errors()] \
            if ctx.rheo.error_count else []
        settings = self.piv_settings
        fields = [piv_pair(acq.frames[a], acq.frames[b], acq.metas[a], acq.metas[b], settings)
                  for a, b in acq.pairs]
        tracks = self._track(acq, fields) if self.tracking else None
        if ctx.store is None:
            return
        parent = table.group if table is not None else ctx.store.file   # top level: /
        attrs = self._attrs(point, acq, omega, radius, pixel, static, events)
        attrs["piv_settings"] = json.dumps(asdict(settings))
        if tracks is not None:
            attrs["ptv_settings"] = json.dumps(
                {"max_displacement_px": TRACK_MAX_DISPLACEMENT_PX, "guess": "piv"})
        frames = np.stack(acq.frames) if self.keep_frames else None
        # disk room first (protocols/storage/room.py): the frames, the trace, the beads,
        # ~1 MiB of PIV
        beads = sum(t.col.size for t in tracks) if tracks else 0
        size = (0 if frames is None else frames.nbytes) + np.asarray(acq.trace).nbytes \
            + 5 * 8 * beads + 2**20
        with ctx.store.writing(f"acquisition {key} of {parent.name}", size):
            write_acquisition(parent, key, attrs, acq.metas, fields, acq.trace, frames,
                              tracks)
            ctx.store.flush()

    @staticmethod
    def _track(acq: Acquisition, fields: list[VectorField]) -> list[BeadTracks]:
        """The beads of every pair, searched for from the pair's PIV motion (ptv.track_pair)."""
        from granular_raft.protocols.analysis.imaging.guess import field_guess
        from granular_raft.protocols.analysis.imaging.ptv import track_pair

        return [track_pair(acq.frames[a], acq.frames[b], acq.metas[a], acq.metas[b],
                           max_displacement_px=TRACK_MAX_DISPLACEMENT_PX,
                           guess=field_guess(fld))
                for (a, b), fld in zip(acq.pairs, fields, strict=True)]

    def _attrs(self, point: PointResult, acq: Acquisition, omega: float, radius: float,
               pixel: float, static: bool, events: list[str]) -> dict[str, object]:
        speed = acq.trace[:, SPEED] if len(acq.trace) else np.empty(0)
        torque = acq.trace[:, TORQUE] if len(acq.trace) else np.empty(0)
        omega_mean, omega_std = _mean_std(speed)
        torque_mean, torque_std = _mean_std(torque)
        return {
            "point": -1 if static else int(point.index),
            "static": static,
            "control": self.control,
            "setpoint": float(point.setpoint),
            "point_status": point.status,
            "point_omega_rad_s": float(point.omega_rad_s),
            "point_torque_n_m": float(point.torque_n_m),
            "omega_rad_s": omega_mean,
            "omega_std": omega_std,
            "torque_n_m": torque_mean,
            "torque_std": torque_std,
            "t_start_s": acq.t_start_s,
            "t_end_s": acq.t_end_s,
            "pair_interval_s": acq.interval_s,
            "exposure_s": acq.exposure_s,
            "frame_rate_hz": acq.frame_rate_hz,
            "target_px": float(self.target_px),
            "expected_wall_px": abs(omega) * radius * acq.interval_s / pixel,
            "radius_m": radius,
            "pixel_size_m": pixel,
            "lost_frames": acq.lost_frames,
            "events": json.dumps(events),
        }
