"""The rungs of the ladder against face value: each rung's speed and its torque error at the
audit points (docs/fidelity.md).

A rung is a scene, optionally with raft keys overridden (``NAME=SCENE?key=value&key=value``,
values read as YAML), so that one calibrated scene stands for several rungs (its law's form,
one law or one per gap). Face value itself is the first row: its speed from the audit points'
own sim time over wall time, its error 0.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from itertools import groupby
from pathlib import Path
from typing import Any

import yaml

from granular_raft.instrument.fidelity.audits import Audit, CssAuditPoint
from granular_raft.instrument.fidelity.csr import lockstep_speed, raft_share
from granular_raft.instrument.fidelity.css import css_from_rest
from granular_raft.instrument.fidelity.ramp import RampError, ramp_row

DEFAULT_STRAIN = 4.0
"""Strain window of the audit points (``dem_rheometer.py face-value``'s default)."""
LOCKSTEP_SPEED_RAD_S = 1.0
"""Speed of the lock-step timing for an audit without CSR points."""


class RungError(ValueError):
    """A rung that cannot be built from its spec; the message says what is allowed."""


@dataclass(frozen=True)
class Rung:
    """A named scene with raft overrides."""

    name: str
    scene: str
    overrides: dict[str, Any]

    @property
    def label(self) -> str:
        extra = "&".join(f"{k}={v}" for k, v in self.overrides.items())
        return f"{self.scene}?{extra}" if extra else self.scene


def parse_rung(spec: str) -> Rung:
    """``NAME=SCENE`` or ``NAME=SCENE?key=value&...`` (raft keys; values as YAML)."""
    name, sep, rest = spec.partition("=")
    if not sep or not name or not rest:
        raise RungError(f"rung {spec!r}: allowed: NAME=SCENE or NAME=SCENE?key=value&key=value")
    scene, _, query = rest.partition("?")
    overrides: dict[str, Any] = {}
    for item in filter(None, query.split("&")):
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise RungError(f"rung {spec!r}: {item!r} is not key=value")
        overrides[key] = yaml.safe_load(value)
    return Rung(name, scene, overrides)


def default_rungs(audit: Audit) -> list[Rung]:
    """The calibrated twin of the audited scene, with each law the calibrated raft offers."""
    twin = audit.scene.replace("raft-dem-", "raft-dem-calibrated-", 1)
    return [Rung("dem-calibrated", twin, {}),
            Rung("dem-calibrated-hb-per-gap", twin, {"law": "herschel-bulkley"}),
            Rung("dem-calibrated-knots-per-gap", twin, {"law": "piecewise-linear"}),
            Rung("dem-calibrated-disk-drag", twin, {"drag": "dem"}),
            Rung("dem-calibrated-one-law", twin, {"law_per_gap": False}),
            Rung("dem-calibrated-one-hb", twin, {"law": "herschel-bulkley",
                                                 "law_per_gap": False})]


def scene_path(rung: Rung, folder: Path) -> Path | str:
    """The rung's scene: its name, or a scene file in ``folder`` with the overrides."""
    if not rung.overrides:
        return rung.scene
    from granular_raft.instrument.scenes.load import load_scene

    data = yaml.safe_load(load_scene(rung.scene).yaml_text)
    data.setdefault("raft", {}).update(rung.overrides)
    data["name"] = f"{rung.scene}-{rung.name}"
    path = folder / f"{rung.name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def face_value_row(audit: Audit) -> dict:
    """Face value's row: its own speed, error 0."""
    return {"rung": "dem", "scene": audit.scene, "audited_scene": audit.scene,
            "instrument_s_per_wall_s": audit.instrument_s_per_wall_s,
            "max_rel_torque_error": 0.0,
            "max_rel_speed_error_css": 0.0 if audit.css_points else None,
            "audit": [{"speed_rad_s": p.speed_rad_s, "face_value_n_m": p.raft_share_n_m,
                       "face_value_se_n_m": p.raft_share_se_n_m, "rung_n_m": p.raft_share_n_m,
                       "rung_se_n_m": p.raft_share_se_n_m, "rel_error": 0.0,
                       "difference_sigma": 0.0} for p in audit.points],
            "css_audit": [{"torque_n_m": p.torque_n_m, "seconds": p.seconds,
                           "face_value_omega_rad_s": p.last_fifth_omega_rad_s,
                           "face_value_omega_se_rad_s": p.last_fifth_omega_se_rad_s,
                           "rung_omega_rad_s": p.last_fifth_omega_rad_s,
                           "rung_omega_se_rad_s": p.last_fifth_omega_se_rad_s,
                           "omega_rel_error": 0.0, "omega_difference_sigma": 0.0,
                           "face_value_angle_rad": p.final_angle_rad,
                           "rung_angle_rad": p.final_angle_rad, "angle_rel_error": 0.0}
                          for p in audit.css_points],
            "ramp": None}


def ladder_rows(audits: list[Audit], rungs: list[Rung] | None = None,
                strain: float = DEFAULT_STRAIN, ramp: bool = True,
                on_point: Callable[[str], None] | None = None) -> list[dict]:
    """Every audit's face-value row and its rungs' rows (``rungs``, or each audit's
    :func:`default_rungs`)."""
    rows = []
    for audit in audits:
        rows.append(face_value_row(audit))
        rows += [rung_row(r, audit, strain, on_point=on_point, ramp=ramp)
                 for r in (rungs or default_rungs(audit))]
    return rows


def _check_css(scene: Path | str, p: CssAuditPoint) -> dict:
    """A rung's CSS step against a face-value one: speed over the last fifth and final
    angle, relative errors; the speed's difference in combined SEs."""
    run = css_from_rest(scene, p.torque_n_m, p.seconds)
    omega, omega_se = run["last_fifth_omega_rad_s"], run["last_fifth_omega_se_rad_s"]
    diff = omega - p.last_fifth_omega_rad_s
    spread = math.hypot(omega_se, p.last_fifth_omega_se_rad_s)
    return {"torque_n_m": p.torque_n_m, "seconds": p.seconds,
            "face_value_omega_rad_s": p.last_fifth_omega_rad_s,
            "face_value_omega_se_rad_s": p.last_fifth_omega_se_rad_s,
            "rung_omega_rad_s": omega, "rung_omega_se_rad_s": omega_se,
            "omega_rel_error": _relative(diff, p.last_fifth_omega_rad_s),
            "omega_difference_sigma": diff / spread if spread > 0 else math.inf,
            "face_value_angle_rad": p.final_angle_rad, "rung_angle_rad": run["final_angle_rad"],
            "angle_rel_error": _relative(run["final_angle_rad"] - p.final_angle_rad,
                                         p.final_angle_rad)}


def _relative(difference: float, reference: float) -> float:
    """difference / reference; a face value at rest gives 0 if the rung is too, else inf."""
    if reference != 0.0:
        return difference / reference
    return 0.0 if difference == 0.0 else math.copysign(math.inf, difference)


def rung_row(rung: Rung, audit: Audit, strain: float = DEFAULT_STRAIN,
             on_point: Callable[[str], None] | None = None, ramp: bool = True) -> dict:
    """A rung's row: its speed in lock-step, its raft share at every CSR audit speed, its
    CSS steps at every CSS audit torque and, for a rung with a calibration table (and
    ``ramp``), its torque ramp's tau_0 and eta_s against face value's (ramp.py; None
    otherwise). ``max_rel_torque_error`` covers the CSR points (None without any),
    ``max_rel_speed_error_css`` the CSS steps' speeds (None without any)."""
    def say(what: str) -> None:
        if on_point:
            on_point(f"{rung.name}{what}")

    with tempfile.TemporaryDirectory() as folder:
        scene = scene_path(rung, Path(folder))
        checked = []
        for p in audit.points:
            say(f" at {p.speed_rad_s:g} rad/s")
            mean, se = raft_share(scene, p.speed_rad_s, strain)
            diff = mean - p.raft_share_n_m
            checked.append({"speed_rad_s": p.speed_rad_s, "face_value_n_m": p.raft_share_n_m,
                            "face_value_se_n_m": p.raft_share_se_n_m, "rung_n_m": mean,
                            "rung_se_n_m": se, "rel_error": diff / p.raft_share_n_m,
                            "difference_sigma": diff / math.hypot(se, p.raft_share_se_n_m)})
        stepped = []
        for p in audit.css_points:
            say(f" in CSS at {p.torque_n_m:g} N m")
            stepped.append(_check_css(scene, p))
        say(": speed")
        speed = lockstep_speed(scene, audit.points[0].speed_rad_s if audit.points
                               else LOCKSTEP_SPEED_RAD_S)
        ramped = None
        if ramp:
            say(": torque ramp")
            ramped = _ramp(scene)
    return {"rung": rung.name, "scene": rung.label, "audited_scene": audit.scene,
            "instrument_s_per_wall_s": speed,
            "max_rel_torque_error": (max(abs(c["rel_error"]) for c in checked)
                                     if checked else None),
            "max_rel_speed_error_css": (max(abs(c["omega_rel_error"]) for c in stepped)
                                        if stepped else None),
            "audit": checked, "css_audit": stepped, "ramp": ramped}


def _ramp(scene: Path | str) -> dict | None:
    """The rung's ramp row, or None for a raft without a calibration table."""
    from granular_raft.instrument.scenes.load import load_scene

    loaded = load_scene(scene)
    table = getattr(loaded.raft, "table", None)
    if table is None:
        return None
    try:
        return ramp_row(scene, table, loaded.geometry["cylinder_radius_m"],
                        loaded.geometry["outer_gap_m"])
    except RampError as exc:  # the rest of the row stands; the ramp says why it has no line
        return {"error": str(exc)}


def _percent(value: float | None, width: int) -> str:
    return f"{'-':>{width}}" if value is None else f"{100 * value:>{width - 2}.1f} %"


def _ramp_columns(ramp: dict | None) -> str:
    if not ramp or "error" in ramp:
        return f"{'error' if ramp else '-':>10} {'-':>10}"
    return f"{100 * ramp['tau_0_rel_error']:>+9.1f}% {100 * ramp['eta_s_rel_error']:>+9.1f}%"


def _points(row: dict) -> str:
    csr = [f"{c['speed_rad_s']:g} rad/s: {c['rung_n_m']:.4e} vs {c['face_value_n_m']:.4e} N m "
           f"({100 * c['rel_error']:+.1f} %, {c['difference_sigma']:+.1f} SE)"
           for c in row["audit"]]
    css = [f"CSS {c['torque_n_m']:g} N m: Omega {c['rung_omega_rad_s']:.3e} vs "
           f"{c['face_value_omega_rad_s']:.3e} rad/s ({100 * c['omega_rel_error']:+.0f} %), "
           f"angle {100 * c['angle_rel_error']:+.0f} %" for c in row.get("css_audit", ())]
    return "; ".join(csr + css)


def _table(rows: list[dict]) -> list[str]:
    face = rows[0]["instrument_s_per_wall_s"]
    lines = [f"audited scene {rows[0]['audited_scene']}",
             f"{'rung':<28} {'inst s / wall s':>15} {'speed-up':>9} {'max |error|':>11} "
             f"{'CSS |dOmega|':>12} {'ramp tau_0':>10} {'ramp eta_s':>10}   "
             "audit points (rung vs face value)"]
    for row in rows:
        lines.append(f"{row['rung']:<28} {row['instrument_s_per_wall_s']:>15.3g} "
                     f"{row['instrument_s_per_wall_s'] / face:>9.3g} "
                     f"{_percent(row['max_rel_torque_error'], 11)} "
                     f"{_percent(row.get('max_rel_speed_error_css'), 12)} "
                     f"{_ramp_columns(row.get('ramp'))}   {_points(row)}")
    lines.append("scenes: " + "; ".join(f"{r['rung']} = {r['scene']}" for r in rows))
    ramped = [r["ramp"] for r in rows if r.get("ramp") and "error" not in r["ramp"]]
    if ramped:
        line = ramped[0]["face_value"]
        lines.append(f"ramp errors against face value's line from table {ramped[0]['table']}: "
                     f"tau_0 = {line['tau_0_n_m']:.4e} +- {line['tau_0_se_n_m']:.1e} N/m, "
                     f"eta_s = {line['eta_s_n_s_m']:.4e} +- {line['eta_s_se_n_s_m']:.1e} N s/m "
                     "(the paper's reduction; docs/fidelity.md)")
    lines += [f"{r['rung']}: ramp error: {r['ramp']['error']}" for r in rows
              if r.get("ramp") and "error" in r["ramp"]]
    return lines


def format_table(rows: list[dict]) -> str:
    """The rows (:func:`ladder_rows`) as plain-text tables, one per audited scene, each led
    by its face-value row."""
    tables = [list(group) for _, group in groupby(rows, key=lambda r: r["audited_scene"])]
    return "\n\n".join("\n".join(_table(t)) for t in tables)
