"""The step kinds a procedure is made of, and the schema each one is checked against.

A step in the YAML file is a mapping with one key, the kind (``reset``, ``configure``, ``motor``,
``hold``, ``sweep``), whose value holds its settings. The runner turns each into an action on
the instrument; this module only describes and validates them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from protocols.schema import (
    Key,
    Where,
    choice,
    integer,
    mapping,
    number,
    on_off,
    optional,
)
from protocols.steady import METHODS, SteadyCriterion

MAX_AVERAGING_S = 600.0
"""Longest averaging time accepted for MEAS:AVER and for a measuring point (s)."""


@dataclass(frozen=True)
class Reset:
    """``*RST`` and ``*CLS``: motor off, setpoints zero, mode CSS, error queue empty."""


@dataclass(frozen=True)
class Configure:
    """Settings sent as they are; ``None`` leaves a setting unchanged."""

    mode: str | None = None
    speed_rad_s: float | None = None
    torque_n_m: float | None = None
    averaging_s: float | None = None
    trace_period_s: float | None = None


@dataclass(frozen=True)
class Motor:
    """Motor on or off."""

    on: bool


@dataclass(frozen=True)
class Hold:
    """Let the instrument run for ``duration_s`` with the current settings (e.g. pre-shear)."""

    duration_s: float


@dataclass(frozen=True)
class Sweep:
    """A measuring point per setpoint; each waits for a steady response, then averages.

    ``control`` ``speed`` sets SPE in CSR and watches the torque; ``torque`` sets TORQ in CSS
    and watches the speed. ``averaging_s`` is the measuring-point duration after steadiness
    (0: the point's value is the mean over the steady window itself).
    """

    control: str
    start: float
    stop: float
    points: int
    spacing: str
    settle: SteadyCriterion
    averaging_s: float

    @property
    def mode(self) -> str:
        """The control mode the sweep needs."""
        return "CSR" if self.control == "speed" else "CSS"

    def setpoints(self) -> np.ndarray:
        """The setpoints in order (log or linear spacing, ``stop`` included)."""
        if self.points == 1:
            return np.array([self.start])
        if self.spacing == "log":
            return np.geomspace(self.start, self.stop, self.points)
        return np.linspace(self.start, self.stop, self.points)


Step = Reset | Configure | Motor | Hold | Sweep

_SETTLE = mapping(
    {
        "tolerance": Key(number(0, 1, low_open=True), doc="relative drift allowed, e.g. 0.005"),
        "window_s": Key(number(0, low_open=True, unit="s"), doc="length of the judged window"),
        "timeout_s": Key(number(0, low_open=True, unit="s"), doc="longest wait per point"),
        "min_time_s": Key(number(0, unit="s"), 0.0),
        "method": Key(choice(*METHODS), "slope"),
        "abs_tolerance": Key(number(0), 0.0, doc="absolute drift always accepted (signal units)"),
    }
)

_SCHEMAS = {
    "reset": mapping({}),
    "configure": mapping(
        {
            "mode": Key(optional(choice("CSS", "CSR")), None),
            "speed_rad_s": Key(optional(number(unit="rad/s")), None),
            "torque_n_m": Key(optional(number(unit="N·m")), None),
            "averaging_s": Key(optional(number(0, MAX_AVERAGING_S, low_open=True, unit="s")), None),
            "trace_period_s": Key(optional(number(0, low_open=True, unit="s")), None),
        }
    ),
    "hold": mapping({"duration_s": Key(number(0, low_open=True, unit="s"), doc="hold time")}),
    "sweep": mapping(
        {
            "control": Key(choice("speed", "torque"), doc="speed (CSR) or torque (CSS)"),
            "start": Key(number(), doc="first setpoint (rad/s or N·m)"),
            "stop": Key(number(), doc="last setpoint (rad/s or N·m)"),
            "points": Key(integer(1, 10_000), doc="number of setpoints"),
            "spacing": Key(choice("log", "linear"), "log"),
            "settle": Key(_SETTLE, doc="steady-state criterion"),
            "averaging_s": Key(number(0, MAX_AVERAGING_S, unit="s"), 0.0),
        }
    ),
}
KINDS = (*_SCHEMAS, "motor")


def _settle(values: dict[str, Any], where: Where) -> SteadyCriterion:
    if values["timeout_s"] < max(values["window_s"], values["min_time_s"]):
        raise where.key("timeout_s").fail(
            values["timeout_s"],
            f"must be >= window_s ({values['window_s']:g}) and >= min_time_s "
            f"({values['min_time_s']:g}), or no point could ever be steady",
        )
    return SteadyCriterion(**values)


def _sweep(values: dict[str, Any], where: Where) -> Sweep:
    if values["spacing"] == "log":
        for end in ("start", "stop"):
            if values[end] <= 0:
                raise where.key(end).fail(
                    values[end], "must be > 0 with spacing: log (use spacing: linear for 0)"
                )
    settle = _settle(values.pop("settle"), where.key("settle"))
    return Sweep(settle=settle, **values)


def parse_step(raw: Any, where: Where) -> Step:
    """One validated step from its YAML form ``{kind: settings}``."""
    if not isinstance(raw, dict) or len(raw) != 1:
        raise where.fail(raw, "a step: a mapping with exactly one key, one of " + ", ".join(KINDS))
    ((kind, body),) = raw.items()
    at = where.key(str(kind))
    if kind == "motor":
        return Motor(on_off()(body, at))
    if kind not in _SCHEMAS:
        raise at.fail(body, "unknown step kind; allowed: " + ", ".join(KINDS))
    values = _SCHEMAS[kind](body, at)
    if kind == "reset":
        return Reset()
    if kind == "configure":
        return Configure(**values)
    if kind == "hold":
        return Hold(**values)
    return _sweep(values, at)
