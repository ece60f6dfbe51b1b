"""Face-value audit points: the DEM raft's share of the torque in CSR, measured once, kept.

A face-value point costs about an hour of a 2-core machine, so the points are measured by
``python benchmarks/dem_rheometer.py face-value --save`` and kept as data; the cheaper rungs
are compared with them. Two file forms are read: that benchmark's results files (figures ->
speeds -> instrument_minus_blank_n_m) and the audit file written from them
(:func:`write_audit`), of which the project ships one per audited scene in ``audits/``::

    {"format": "granular-raft-fidelity-audit", "version": 1, "scene": "raft-dem-0.75",
     "points": [{"speed_rad_s", "raft_share_n_m", "raft_share_se_n_m", "sim_s", "wall_s",
                 "strain", "measured", "command"}, ...]}
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

FORMAT = "granular-raft-fidelity-audit"
VERSION = 1


class AuditError(ValueError):
    """An audit file that cannot be read; the message names the file and what is wrong."""


@dataclass(frozen=True)
class AuditPoint:
    """One face-value point: CSR at speed_rad_s, the raft's share (N m) with its SE."""

    speed_rad_s: float
    raft_share_n_m: float
    raft_share_se_n_m: float
    sim_s: float
    wall_s: float
    strain: float
    measured: str
    """When (ISO date) it was measured."""
    command: str


@dataclass(frozen=True)
class Audit:
    """The face-value points of one scene, by speed."""

    scene: str
    points: tuple[AuditPoint, ...]

    @property
    def instrument_s_per_wall_s(self) -> float:
        """Face value's own speed: the points' sim time over their wall time."""
        return sum(p.sim_s for p in self.points) / sum(p.wall_s for p in self.points)


def shipped_audits() -> list[Path]:
    """The audit files that ship with the package."""
    folder = resources.files("granular_raft.instrument.fidelity").joinpath("audits")
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".json"))


def _scene_of(command: str) -> str | None:
    return command.split("--scene ")[1].split()[0] if "--scene " in command else None


def _from_results(path: Path, data: dict) -> tuple[str | None, list[AuditPoint]]:
    command = str(data.get("command", ""))
    points = []
    for p in data["figures"]["speeds"]:
        if "instrument_minus_blank_n_m" not in p:
            continue  # an older file, compared with the steady blank
        mean, se = p["instrument_minus_blank_n_m"]
        points.append(AuditPoint(float(p["speed_rad_s"]), float(mean), float(se),
                                 float(p["instrument"]["sim_s"]),
                                 float(p["instrument"]["wall_s"]),
                                 float(p["instrument"]["strain"]), str(data.get("date", "")),
                                 command))
    return _scene_of(command) or "raft-dem-0.75", points


def read_audit(paths: list[Path]) -> Audit:
    """The audit of one scene from audit files and/or benchmark results files; the file read
    last wins for a speed given twice (pass them oldest first)."""
    by_speed: dict[float, AuditPoint] = {}
    scenes = set()
    for path in paths:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            if data.get("format") == FORMAT:
                scene = str(data["scene"])
                points = [AuditPoint(**p) for p in data["points"]]
            else:
                scene, points = _from_results(Path(path), data)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise AuditError(f"{path}: not a face-value audit or results file ({exc})") from None
        if points:
            scenes.add(scene)
        for p in points:
            by_speed[p.speed_rad_s] = p
    if not by_speed:
        raise AuditError("no face-value points with paired blank blocks in "
                         f"{', '.join(map(str, paths)) or 'no files'}; measure them with "
                         "`python benchmarks/dem_rheometer.py face-value --speeds 1,3 --save`")
    if len(scenes) > 1:
        raise AuditError(f"the files audit different scenes ({', '.join(sorted(scenes))}); "
                         "give the files of one scene")
    return Audit(scenes.pop(), tuple(by_speed[s] for s in sorted(by_speed)))


def write_audit(audit: Audit, path: Path) -> Path:
    """Write ``audit`` as an audit file."""
    data = {"format": FORMAT, "version": VERSION, "scene": audit.scene,
            "points": [asdict(p) for p in audit.points]}
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return path
