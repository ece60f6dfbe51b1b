"""HDF5 run file, written point by point and flushed after each so a killed run keeps its data.

Layout (docs/data.md, "Run files")::

    /                      attrs: file_format, file_format_version, status, identity, seed, ...
    /metadata/procedure_yaml, scene_yaml, instrument_versions, client_versions   (text)
    /results               the reduced table: 1-D compound dataset, one row per point
    /points/NNNN/trace     raw samples of point NNNN (n x 4); /points has columns and units

Between points nothing is written, so at any moment the file is the one flushed after the last
completed point (plus, at worst, the point being written in that very millisecond).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from drivers.records import TRACE_COLUMNS
from protocols.metadata import utc_now
from protocols.results import COLUMNS, PointResult

FILE_FORMAT = "rheo-run"
FILE_FORMAT_VERSION = 1
TEXTS = ("procedure_yaml", "scene_yaml", "instrument_versions", "client_versions")
UNITS = {"t_s": "s", "torque_n_m": "N·m", "speed_rad_s": "rad/s", "angle_rad": "rad"}


STATUS_BYTES = 16


def table_dtype() -> np.dtype:
    """Row type of /results (status as fixed-length UTF-8, so a row is written in one go)."""
    return np.dtype(
        [
            (name, h5py.string_dtype("utf-8", STATUS_BYTES) if kind == "str" else np.dtype(kind))
            for name, kind, _ in COLUMNS
        ]
    )


class RunStore:
    """An open run file; create with :meth:`create`, add points, then :meth:`finish`."""

    def __init__(self, path: Path, file: h5py.File, fsync_interval_s: float = 1.0) -> None:
        self.path = path
        self.file = file
        self.n_points = 0
        self.fsync_interval_s = fsync_interval_s
        self._last_fsync = -math.inf
        self._row_dtype = table_dtype()  # asking h5py for a compound dtype is slow

    @classmethod
    def create(
        cls, path: str | Path, info: dict[str, Any], fsync_interval_s: float = 1.0
    ) -> RunStore:
        """Write a new run file with the metadata of ``info`` (see protocols.metadata)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        file = h5py.File(path, "w")
        store = cls(path, file, fsync_interval_s)
        file.attrs["file_format"] = FILE_FORMAT
        file.attrs["file_format_version"] = FILE_FORMAT_VERSION
        file.attrs["status"] = "running"
        meta = file.create_group("metadata")
        for key, value in info.items():
            if key in TEXTS:
                meta.create_dataset(key, data=str(value), dtype=h5py.string_dtype("utf-8"))
            else:
                file.attrs[key] = value
        results = file.create_dataset(
            "results", shape=(0,), maxshape=(None,), chunks=(64,), dtype=table_dtype()
        )
        results.attrs["n_points"] = 0
        results.attrs["columns"] = [name for name, _, _ in COLUMNS]
        results.attrs["units"] = [unit for _, _, unit in COLUMNS]
        points = file.create_group("points")
        points.attrs["columns"] = list(TRACE_COLUMNS)
        points.attrs["units"] = [UNITS[name] for name in TRACE_COLUMNS]
        store.flush(force_disk=True)
        return store

    def add_point(self, point: PointResult) -> None:
        """Append a point (raw series and table row) and flush it to disk."""
        group = self.file["points"].create_group(f"{point.index:04d}")
        group.create_dataset(
            "trace",
            data=np.asarray(point.raw, dtype="<f8"),
            compression="gzip",
            compression_opts=4,
            shuffle=True,
        )
        for name in ("index", "setpoint", "status", "control"):
            group.attrs[name] = getattr(point, name)
        group.attrs["events"] = json.dumps(point.events)
        row = np.zeros((), dtype=self._row_dtype)
        for name, value in point.row().items():
            row[name] = value.encode("utf-8") if isinstance(value, str) else value
        results = self.file["results"]
        results.resize((self.n_points + 1,))
        results[self.n_points] = row
        self.n_points += 1
        results.attrs["n_points"] = self.n_points
        self.file.attrs["points_completed"] = self.n_points
        self.flush()

    def set_attrs(self, **attrs: Any) -> None:
        """Set root attributes (e.g. status) and flush."""
        for key, value in attrs.items():
            self.file.attrs[key] = value
        self.flush()

    def flush(self, force_disk: bool = False) -> None:
        """Hand everything to the operating system (enough to survive a killed process).

        Forcing it onto the disk as well (``fsync``, against a power loss or a kernel crash)
        costs milliseconds, so that happens at most every ``fsync_interval_s`` of wall time,
        and always at the start and the end of a run.
        """
        self.file.flush()
        now = time.monotonic()
        if not force_disk and now - self._last_fsync < self.fsync_interval_s:
            return
        self._last_fsync = now
        try:
            os.fsync(self.file.id.get_vfd_handle())
        except (OSError, TypeError, ValueError, AttributeError):
            pass  # a driver without a file descriptor: the flush above still holds

    def finish(self, status: str, error: str | None = None) -> None:
        """Record how the run ended and close the file."""
        if not self.file.id.valid:
            return
        self.file.attrs["status"] = status
        self.file.attrs["finished_utc"] = utc_now()
        if error:
            self.file.attrs["error"] = error
        self.flush(force_disk=True)
        self.file.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.finish("completed")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.finish("interrupted")
        else:
            self.finish("failed", f"{exc_type.__name__}: {exc}")


def read_results(path: str | Path) -> dict[str, np.ndarray]:
    """The reduced table of a run file as a dict of columns (``status`` as ``str``)."""
    with h5py.File(path, "r") as file:
        results = file["results"]
        rows = results[: int(results.attrs["n_points"])]
    table = {name: rows[name] for name in rows.dtype.names or ()}
    table["status"] = np.array([s.decode("utf-8") for s in table["status"]], dtype=object)
    return table
