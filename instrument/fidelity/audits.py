"""Face-value audit points, measured once and kept: the DEM raft's share of the torque in
CSR, and the rotor's start in CSS.

A face-value point costs a quarter of an hour to an hour of a 2-core machine, so the points
are measured by ``python benchmarks/dem_rheometer.py face-value --save`` (CSR) and
``... css --save`` (CSS steps from rest, css.py) and kept as data; the cheaper rungs are
compared with them. Two file forms are read: those benchmarks' results files (figures ->
speeds -> instrument_minus_blank_n_m; figures -> runs -> the CSS traces) and the audit file
written from them (:func:`write_audit`), of which the project ships one per audited scene in
``audits/``::

    {"format": "granular-raft-fidelity-audit", "version": 2, "scene": "raft-dem-0.75",
     "points": [{"speed_rad_s", "raft_share_n_m", "raft_share_se_n_m", "sim_s", "wall_s",
                 "strain", "measured", "command"}, ...],
     "css_points": [{"torque_n_m", "seconds", "last_fifth_omega_rad_s",
                     "last_fifth_omega_se_rad_s", "final_angle_rad", "sim_s", "wall_s",
                     "measured", "command"}, ...]}

(version 1 has no ``css_points``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

from granular_raft.instrument.fidelity.css import css_summary

FORMAT = "granular-raft-fidelity-audit"
VERSION = 2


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
class CssAuditPoint:
    """One face-value CSS step from rest at torque_n_m for ``seconds``: the rotor's speed over
    the last fifth (rad/s, with its SE) and its final angle (rad); css.py."""

    torque_n_m: float
    seconds: float
    last_fifth_omega_rad_s: float
    last_fifth_omega_se_rad_s: float
    final_angle_rad: float
    sim_s: float
    wall_s: float
    measured: str
    command: str


@dataclass(frozen=True)
class Audit:
    """The face-value points of one scene: CSR by speed, CSS by torque."""

    scene: str
    points: tuple[AuditPoint, ...]
    css_points: tuple[CssAuditPoint, ...] = ()

    @property
    def instrument_s_per_wall_s(self) -> float:
        """Face value's own speed: the points' sim time over their wall time."""
        every = self.points + self.css_points
        return sum(p.sim_s for p in every) / sum(p.wall_s for p in every)


def shipped_audits() -> list[Path]:
    """The audit files that ship with the package."""
    folder = resources.files("granular_raft.instrument.fidelity").joinpath("audits")
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".json"))


def _scene_of(command: str) -> str | None:
    return command.split("--scene ")[1].split()[0] if "--scene " in command else None


def _from_results(data: dict) -> tuple[str, list[AuditPoint], list[CssAuditPoint]]:
    command = str(data.get("command", ""))
    points, css_points = [], []
    for run in data["figures"].get("runs", ()):  # a CSS results file
        seconds = float(command.split("--seconds ")[1].split()[0])
        css_points.append(CssAuditPoint(
            float(run["torque_n_m"]), seconds,
            **css_summary(run["omega_rad_s"], run["angle_rad"]),
            sim_s=float(run["time_s"][-1]), wall_s=float(run["wall_s"]),
            measured=str(data.get("date", "")), command=command))
    for p in data["figures"].get("speeds", ()):
        if "instrument_minus_blank_n_m" not in p:
            continue  # an older file, compared with the steady blank
        mean, se = p["instrument_minus_blank_n_m"]
        points.append(AuditPoint(float(p["speed_rad_s"]), float(mean), float(se),
                                 float(p["instrument"]["sim_s"]),
                                 float(p["instrument"]["wall_s"]),
                                 float(p["instrument"]["strain"]), str(data.get("date", "")),
                                 command))
    return _scene_of(command) or "raft-dem-0.75", points, css_points


def read_audits(paths: list[Path]) -> list[Audit]:
    """The audits in audit files and/or benchmark results files, one per scene (by name);
    the file read last wins for a speed or torque given twice (pass them oldest first)."""
    csr: dict[str, dict[float, AuditPoint]] = {}
    css: dict[str, dict[float, CssAuditPoint]] = {}
    for path in paths:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            if data.get("format") == FORMAT:
                scene = str(data["scene"])
                points = [AuditPoint(**p) for p in data["points"]]
                css_points = [CssAuditPoint(**p) for p in data.get("css_points", ())]
            else:
                scene, points, css_points = _from_results(data)
        except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
            raise AuditError(f"{path}: not a face-value audit or results file ({exc})") from None
        for p in points:
            csr.setdefault(scene, {})[p.speed_rad_s] = p
        for p in css_points:
            css.setdefault(scene, {})[p.torque_n_m] = p
    scenes = sorted(set(csr) | set(css))
    if not scenes:
        raise AuditError("no face-value points (CSR with paired blank blocks, or CSS steps) in "
                         f"{', '.join(map(str, paths)) or 'no files'}; measure them with "
                         "`python benchmarks/dem_rheometer.py face-value --speeds 1,3 --save` "
                         "or `... css --torques 2e-6,6e-6 --save`")
    return [Audit(scene, tuple(v for _, v in sorted(csr.get(scene, {}).items())),
                  tuple(v for _, v in sorted(css.get(scene, {}).items())))
            for scene in scenes]


def read_audit(paths: list[Path]) -> Audit:
    """The audit of one scene (:func:`read_audits`); files of several scenes are refused."""
    audits = read_audits(paths)
    if len(audits) > 1:
        raise AuditError(f"the files audit different scenes "
                         f"({', '.join(a.scene for a in audits)}); give the files of one scene")
    return audits[0]


def write_audit(audit: Audit, path: Path) -> Path:
    """Write ``audit`` as an audit file."""
    data = {"format": FORMAT, "version": VERSION, "scene": audit.scene,
            "points": [asdict(p) for p in audit.points],
            "css_points": [asdict(p) for p in audit.css_points]}
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return path
