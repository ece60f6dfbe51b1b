"""The flow-curve file (HDF5; layout in docs/data.md, "DEM flow-curve files").

Every change is atomic: the file is copied to ``NAME.partial``, changed there and renamed over
the original, so that a kill at any moment leaves either the old file or the new one (the
file holds series and profiles, no snapshots: a copy costs milliseconds). A task is stored
as soon as it finishes; a rerun with the same file reads which tasks are there and skips
them. The file holds one spec and one sector configuration: a rerun with other settings is
refused, naming the first that differs (a field the file does not hold, because the engine
gained it later, counts at its default: its mechanism off, as when the file was written).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import MISSING, asdict, fields
from pathlib import Path

import h5py
import numpy as np

from granular_raft.instrument.flowcurve.spec import FlowCurveSpec, Task
from granular_raft.instrument.flowcurve.task import TaskResult
from granular_raft.instrument.rafts.dem.config import DemConfig

FORMAT = "rheo-dem-flow-curve/1"


class FlowCurveFileError(ValueError):
    """The file is not a flow-curve file, or holds other settings."""


def _config_dict(cfg: DemConfig) -> dict:
    return {k: v for k, v in asdict(cfg).items() if k != "source"}


def _later_defaults() -> dict:
    """DemConfig's fields that have a default, at that default (JSON-normalised). A field
    added to the engine later gets a default that reproduces the physics before it (its
    mechanism off), so a file written before the field existed holds that default."""
    return json.loads(json.dumps({f.name: f.default for f in fields(DemConfig)
                                  if f.default is not MISSING and f.name != "source"}))


class FlowCurveFile:
    """One flow-curve file on disk; opened briefly for each read or change."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")

    @contextmanager
    def _change(self) -> Iterator[h5py.File]:
        """An h5py file to change, on a copy that replaces the original when closed
        without error (on an error or an interrupt the copy is deleted)."""
        if self.path.exists():
            shutil.copyfile(self.path, self.partial)
            f = h5py.File(self.partial, "a")
        else:
            f = h5py.File(self.partial, "w")
        try:
            yield f
        except BaseException:
            f.close()
            self.partial.unlink(missing_ok=True)
            raise
        f.close()
        with open(self.partial, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(self.partial, self.path)

    def open_or_create(self, spec: FlowCurveSpec, cfg: DemConfig, attrs: dict,
                       command: str) -> list[str]:
        """Create the file, or check it holds ``spec`` and ``cfg``; record ``command``.
        Returns the names of the finished tasks."""
        self.partial.unlink(missing_ok=True)  # left by a kill during a change: not data
        spec_json = json.dumps(spec.as_dict(), sort_keys=True)
        cfg_json = json.dumps(_config_dict(cfg), sort_keys=True)
        if self.path.exists():
            self.check(spec, cfg)
        with self._change() as f:
            if "format" not in f.attrs:
                f.attrs["format"] = FORMAT
                f.attrs["spec_json"] = spec_json
                f.attrs["config_json"] = cfg_json
                for key, value in attrs.items():
                    f.attrs[key] = value
                f.attrs["commands_json"] = "[]"
                f.create_group("tasks")
            commands = json.loads(f.attrs["commands_json"])
            commands.append({"utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                             "command": command})
            f.attrs["commands_json"] = json.dumps(commands)
            return sorted(f["tasks"].keys())

    def check(self, spec: FlowCurveSpec, cfg: DemConfig, ignore: tuple[str, ...] = ()) -> None:
        """FlowCurveFileError unless the file holds ``spec`` and ``cfg`` (the spec's fields
        named in ``ignore`` apart, e.g. the scene's name of a file adopted by a calibration)."""
        try:
            with h5py.File(self.path, "r") as f:
                fmt = f.attrs.get("format")
                spec_old = json.loads(f.attrs["spec_json"]) if fmt == FORMAT else None
                cfg_old = json.loads(f.attrs["config_json"]) if fmt == FORMAT else None
        except (OSError, KeyError, ValueError) as err:
            raise FlowCurveFileError(f"{self.path} is not a readable flow-curve file "
                                     f"({err}); give another --out") from None
        if fmt != FORMAT:
            raise FlowCurveFileError(f"{self.path} is not a flow-curve file (format "
                                     f"{fmt!r}, expected {FORMAT!r}); give another --out")
        for key, value in spec.as_dict().items():
            if key not in ignore and spec_old.get(key) != value:
                raise FlowCurveFileError(
                    f"{self.path} holds a flow curve with {key} = {spec_old.get(key)!r}, "
                    f"asked {value!r}: rerun with the file's settings or give another --out")
        new = json.loads(json.dumps(_config_dict(cfg)))
        old = {**_later_defaults(), **cfg_old}
        for key, value in new.items():
            if old.get(key) != value:
                raise FlowCurveFileError(
                    f"{self.path} holds a flow curve of another sector ({key} = "
                    f"{old.get(key)!r}, scene gives {value!r}); give another --out")

    def store_task(self, res: TaskResult) -> None:
        """Add one finished task (replacing a stored one of the same name)."""
        with self._change() as f:
            tasks = f["tasks"]
            if res.task.name in tasks:
                del tasks[res.task.name]
            g = tasks.create_group(res.task.name)
            for key, value in res.attrs.items():
                g.attrs[key] = value
            for key, value in {**res.series, **res.profiles}.items():
                g.create_dataset(key, data=value)

    def read_tasks(self) -> list[TaskResult]:
        """Every stored task, sorted by rate then seed."""
        out = []
        with h5py.File(self.path, "r") as f:
            for g in f["tasks"].values():
                attrs = {k: (v.item() if isinstance(v, np.generic) else v)
                         for k, v in g.attrs.items()}
                task = Task(float(attrs["rate_gamma_m_t_c"]), int(attrs["seed"]))
                arrays = {k: g[k][()] for k in g}
                series = {k: v for k, v in arrays.items() if v.ndim == 1}
                profiles = {k: v for k, v in arrays.items() if v.ndim == 2}
                out.append(TaskResult(task, attrs, series, profiles))
        return sorted(out, key=lambda r: (r.task.rate, r.task.seed))

    def attrs(self) -> dict:
        with h5py.File(self.path, "r") as f:
            return {k: (v.item() if isinstance(v, np.generic) else v)
                    for k, v in f.attrs.items()}

    def write_summary(self, arrays: dict[str, np.ndarray], attrs: dict) -> None:
        """Replace ``/flow_curve`` with the combined points."""
        with self._change() as f:
            if "flow_curve" in f:
                del f["flow_curve"]
            g = f.create_group("flow_curve")
            for key, value in arrays.items():
                g.create_dataset(key, data=value)
            for key, value in attrs.items():
                g.attrs[key] = value
