"""Camera acquisitions in a run file: frame pairs' metadata, PIV fields, tracked beads, frames.

An ``acquire`` step (protocols/steps/acquire.py) is a sweep that films the raft at the
steady state of each setpoint; its group is a sweep's (``results``, ``points``) plus
``acquisitions/<name>``, one group per acquisition (``NNNN``: the point of that index;
``rest``: the raft at rest before the first setpoint, the PIV noise floor). Layout
(docs/data.md, "Camera acquisitions")::

    acquisitions/NNNN        attrs: point, setpoint, static, omega_rad_s, pair_interval_s, ...
      trace                  (n, 4) the rheometer's trace during the acquisition
      frame_table            one row per frame: frame_id, sim_time_s, pair_id, pair_index
      frame_metadata         one JSON text per frame (the camera's header)
      frames                 (n_frames, h, w) pixels, one chunk per frame (keep_frames only)
      piv/col, piv/row       (ny, nx) full-sensor pixel of the window centres (one grid)
      piv/dcol, drow, quality, peak_ratio, coverage, valid   (n_pairs, ny, nx), a chunk a pair
      piv/dt_s, time_s, passes, frame_ids, metadata          per pair
      ptv/col, row, dcol, drow   (n_beads,) float64 px: every pair's tracked beads, end to end
      ptv/pair                   (n_beads,) int64: the index of each bead's pair
      ptv/dt_s, time_s, found_a, found_b, metadata           per pair (tracking only)

Every dataset is gzip-compressed (shuffle, level 4) with a Fletcher-32 checksum. Reading
gives the PIV fields back as :class:`~protocols.analysis.imaging.piv.VectorField` s and the
tracked beads as :class:`~protocols.analysis.imaging.ptv.BeadTracks` (one per pair), so that
the report reduces stored data with the same functions as fresh ones. An acquisition without
a ``ptv`` group (tracking off, files from before) has no tracks.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from granular_raft.drivers.records import TRACE_COLUMNS
from granular_raft.protocols.storage.store import UNITS

if TYPE_CHECKING:  # scipy: imported only when fields are read back
    from granular_raft.protocols.analysis.imaging.piv import VectorField
    from granular_raft.protocols.analysis.imaging.ptv import BeadTracks

ACQUISITIONS = "acquisitions"
"""The group of a step's acquisitions."""
REST = "rest"
"""The name of the acquisition at rest (the noise floor)."""
_TEXT = h5py.string_dtype("utf-8")
_FRAME_ROW = np.dtype([("frame_id", "<i8"), ("sim_time_s", "<f8"), ("pair_id", "<i8"),
                       ("pair_index", "<i8")])
_PER_PAIR = ("dcol", "drow", "quality", "peak_ratio", "coverage")
_PER_BEAD = ("col", "row", "dcol", "drow")


def _dataset(group: h5py.Group, name: str, data: np.ndarray,
             chunks: tuple[int, ...] | bool = True) -> h5py.Dataset:
    """A compressed, checksummed dataset (empty arrays are stored without a filter)."""
    data = np.asarray(data)
    if data.size == 0:
        return group.create_dataset(name, data=data)
    return group.create_dataset(name, data=data, chunks=chunks, compression="gzip",
                                compression_opts=4, shuffle=True, fletcher32=True)


def _per_item_chunks(shape: tuple[int, ...]) -> tuple[int, ...]:
    """One chunk per frame or pair: (1, rest of the shape)."""
    return (1, *(max(int(n), 1) for n in shape[1:]))


def _frame_rows(metas: Sequence[Mapping[str, Any]]) -> np.ndarray:
    rows = np.zeros(len(metas), dtype=_FRAME_ROW)
    for k, meta in enumerate(metas):
        pair = meta.get("pair") or {}
        rows[k] = (int(meta.get("frame_id", -1)), float(meta.get("sim_time_s", np.nan)),
                   int(pair.get("pair_id", -1)), int(pair.get("index", -1)))
    return rows


def write_acquisition(parent: h5py.Group, name: str, attrs: Mapping[str, Any],
                      metas: Sequence[Mapping[str, Any]], fields: Sequence[VectorField],
                      trace: np.ndarray, frames: np.ndarray | None = None,
                      tracks: Sequence[BeadTracks] | None = None) -> h5py.Group:
    """Write one acquisition below ``parent/acquisitions`` (replacing one of that name).

    ``metas``: every frame's header, in the order taken; ``fields``: the PIV field of each
    complete pair (one grid); ``trace``: (n, 4) trace rows during the acquisition;
    ``frames``: the (n_frames, h, w) pixels to keep, or None; ``tracks``: the beads tracked
    in each pair (ptv.track_pair, the pairs in the order of ``fields``), or None (no group).
    """
    home = parent.require_group(ACQUISITIONS)
    if name in home:
        del home[name]
    group = home.create_group(name)
    for key, value in attrs.items():
        group.attrs[key] = value
    group.attrs["n_frames"] = len(metas)
    group.attrs["n_pairs"] = len(fields)
    group.attrs["frames_kept"] = frames is not None
    group.attrs["n_tracked_pairs"] = 0 if tracks is None else len(tracks)
    rows = np.asarray(trace, dtype="<f8").reshape(-1, len(TRACE_COLUMNS))
    ds = _dataset(group, "trace", rows)
    ds.attrs["columns"] = list(TRACE_COLUMNS)
    ds.attrs["units"] = [UNITS[column] for column in TRACE_COLUMNS]
    table = _dataset(group, "frame_table", _frame_rows(metas))
    table.attrs["units"] = ["", "s", "", ""]
    group.create_dataset("frame_metadata", data=[json.dumps(dict(m)) for m in metas],
                         dtype=_TEXT)
    if frames is not None:
        pixels = np.asarray(frames)
        _dataset(group, "frames", pixels, _per_item_chunks(pixels.shape))
    if fields:
        _write_fields(group.create_group("piv"), fields)
    if tracks is not None:
        _write_tracks(group.create_group("ptv"), tracks)
    return group


def _write_fields(piv: h5py.Group, fields: Sequence[VectorField]) -> None:
    first = fields[0]
    for fld in fields[1:]:
        if fld.shape != first.shape or not np.array_equal(fld.col, first.col) \
                or not np.array_equal(fld.row, first.row):
            raise ValueError("the PIV fields of one acquisition must share one grid")
    _dataset(piv, "col", first.col)
    _dataset(piv, "row", first.row)
    for key in _PER_PAIR:
        stack = np.stack([getattr(fld, key) for fld in fields]).astype("<f8")
        _dataset(piv, key, stack, _per_item_chunks(stack.shape))
    valid = np.stack([fld.valid for fld in fields])
    _dataset(piv, "valid", valid, _per_item_chunks(valid.shape))
    _dataset(piv, "dt_s", np.array([fld.dt_s for fld in fields]))
    _dataset(piv, "time_s", np.array([fld.time_s for fld in fields]))
    _dataset(piv, "passes", np.array([fld.passes for fld in fields], dtype="<i8"))
    ids = [[-1 if i is None else int(i) for i in fld.frame_ids] for fld in fields]
    _dataset(piv, "frame_ids", np.array(ids, dtype="<i8").reshape(-1, 2))
    piv.create_dataset("metadata", data=[json.dumps(dict(fld.metadata)) for fld in fields],
                       dtype=_TEXT)
    piv.attrs["window"] = int(first.window)
    piv.attrs["step"] = int(first.step)
    units = {"col": "px", "row": "px", "dcol": "px", "drow": "px", "dt_s": "s", "time_s": "s"}
    for key, unit in units.items():
        piv[key].attrs["unit"] = unit


def _geometry_header(tracks: BeadTracks) -> str:
    """The pair's geometry as the frame-header keys that frame_geometry reads (JSON)."""
    geom = tracks.geometry
    return json.dumps({"roi": list(geom.roi), "shape": list(geom.shape),
                       "cell_from_pixel": [list(row) for row in geom.matrix],
                       "moving_wall_radius_m": geom.moving_wall_radius_m,
                       "fixed_wall_radius_m": geom.fixed_wall_radius_m})


def _write_tracks(ptv: h5py.Group, tracks: Sequence[BeadTracks]) -> None:
    for key in _PER_BEAD:
        parts = [np.asarray(getattr(t, key), dtype="<f8").ravel() for t in tracks]
        _dataset(ptv, key, np.concatenate(parts) if parts else np.zeros(0))
    pair = [np.full(np.asarray(t.col).size, k, dtype="<i8") for k, t in enumerate(tracks)]
    _dataset(ptv, "pair", np.concatenate(pair) if pair else np.zeros(0, dtype="<i8"))
    _dataset(ptv, "dt_s", np.array([t.dt_s for t in tracks], dtype="<f8"))
    _dataset(ptv, "time_s", np.array([t.time_s for t in tracks], dtype="<f8"))
    _dataset(ptv, "found_a", np.array([t.found[0] for t in tracks], dtype="<i8"))
    _dataset(ptv, "found_b", np.array([t.found[1] for t in tracks], dtype="<i8"))
    ptv.create_dataset("metadata", data=[_geometry_header(t) for t in tracks], dtype=_TEXT)
    units = {"col": "px", "row": "px", "dcol": "px", "drow": "px", "dt_s": "s", "time_s": "s"}
    for key, unit in units.items():
        ptv[key].attrs["unit"] = unit


@dataclass(frozen=True)
class StoredAcquisition:
    """One acquisition as stored: its attributes, frames' metadata, trace, PIV fields and
    tracked beads (empty without tracking)."""

    path: str
    name: str
    attrs: dict[str, Any]
    metas: list[dict[str, Any]]
    trace: np.ndarray
    fields: list[VectorField]
    tracks: list[BeadTracks] = field(default_factory=list)

    @property
    def static(self) -> bool:
        """The raft at rest: pairs for the PIV noise floor."""
        return bool(self.attrs.get("static", False))

    @property
    def point(self) -> int:
        """The index of the point it filmed (-1: at rest)."""
        return int(self.attrs.get("point", -1))


def _attrs(node: h5py.HLObject) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in node.attrs.items():
        if isinstance(value, bytes):
            value = value.decode("utf-8")
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    return out


def _read_fields(piv: h5py.Group) -> list[VectorField]:
    from granular_raft.protocols.analysis.imaging.piv import VectorField

    col, row = piv["col"][()], piv["row"][()]
    stacks = {key: piv[key][()] for key in _PER_PAIR}
    valid = piv["valid"][()].astype(bool)
    dt, times, passes = piv["dt_s"][()], piv["time_s"][()], piv["passes"][()]
    ids = piv["frame_ids"][()]
    metas = [json.loads(text) for text in piv["metadata"].asstr()[()]]
    window, step = int(piv.attrs["window"]), int(piv.attrs["step"])
    fields = []
    for k in range(len(dt)):
        frame_ids = tuple(None if i < 0 else int(i) for i in ids[k])
        fields.append(VectorField(
            col=col, row=row, dcol=stacks["dcol"][k], drow=stacks["drow"][k],
            quality=stacks["quality"][k], peak_ratio=stacks["peak_ratio"][k],
            coverage=stacks["coverage"][k], valid=valid[k], window=window, step=step,
            passes=int(passes[k]), dt_s=float(dt[k]), time_s=float(times[k]),
            frame_ids=frame_ids, metadata=metas[k]))  # type: ignore[arg-type]
    return fields


def _read_tracks(ptv: h5py.Group) -> list[BeadTracks]:
    from granular_raft.protocols.analysis.imaging.geometry import frame_geometry
    from granular_raft.protocols.analysis.imaging.ptv import BeadTracks

    beads = {key: np.asarray(ptv[key][()], dtype=float) for key in _PER_BEAD}
    pair = np.asarray(ptv["pair"][()], dtype=np.int64)
    dt, times = ptv["dt_s"][()], ptv["time_s"][()]
    found_a, found_b = ptv["found_a"][()], ptv["found_b"][()]
    headers = [json.loads(text) for text in ptv["metadata"].asstr()[()]]
    order = np.argsort(pair, kind="stable")
    bounds = np.searchsorted(pair[order], np.arange(len(dt) + 1))
    tracks = []
    for k in range(len(dt)):
        mine = order[bounds[k]:bounds[k + 1]]
        tracks.append(BeadTracks(
            col=beads["col"][mine], row=beads["row"][mine], dcol=beads["dcol"][mine],
            drow=beads["drow"][mine], dt_s=float(dt[k]), time_s=float(times[k]),
            geometry=frame_geometry(headers[k]), found=(int(found_a[k]), int(found_b[k]))))
    return tracks


def read_acquisition(group: h5py.Group) -> StoredAcquisition:
    """One stored acquisition (without its frames: :func:`read_frames`)."""
    metas = [json.loads(text) for text in group["frame_metadata"].asstr()[()]] \
        if "frame_metadata" in group else []
    trace = np.asarray(group["trace"][()], dtype=float).reshape(-1, len(TRACE_COLUMNS)) \
        if "trace" in group else np.empty((0, len(TRACE_COLUMNS)))
    fields = _read_fields(group["piv"]) if "piv" in group else []
    tracks = _read_tracks(group["ptv"]) if "ptv" in group else []
    return StoredAcquisition(group.name, group.name.rsplit("/", 1)[-1], _attrs(group), metas,
                             trace, fields, tracks)


def read_frames(group: h5py.Group) -> np.ndarray | None:
    """The stored pixels (n_frames, h, w) of an acquisition, None if they were not kept."""
    return group["frames"][()] if "frames" in group else None


def acquisitions(step_group: h5py.Group) -> list[StoredAcquisition]:
    """Every acquisition of a step group, the one at rest first, then by point index."""
    home = step_group.get(ACQUISITIONS)
    if not isinstance(home, h5py.Group):
        return []
    found = [read_acquisition(home[name]) for name in home
             if isinstance(home[name], h5py.Group)]
    return sorted(found, key=lambda acq: (not acq.static, acq.point, acq.name))


def imaging_steps(file: h5py.File) -> list[str]:
    """Paths of the groups that hold acquisitions, in file order (samples' steps included)."""
    paths: list[str] = []

    def visit(name: str, node: h5py.HLObject) -> None:
        if isinstance(node, h5py.Group) and name.rsplit("/", 1)[-1] == ACQUISITIONS:
            paths.append(node.parent.name)

    file.visititems(visit)
    return paths
