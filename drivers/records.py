"""Plain value types returned by the driver (SI units, no behaviour)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

TRACE_COLUMNS: tuple[str, ...] = ("t_s", "torque_n_m", "speed_rad_s", "angle_rad")


class Mode(Enum):
    """Control mode: controlled stress (torque setpoint) or controlled rate (speed setpoint)."""

    CSS = "CSS"
    CSR = "CSR"


class Clock(Enum):
    """LOCKSTEP: time moves only on ``advance``; REALTIME: with the wall clock times the rate."""

    LOCKSTEP = "LOCKSTEP"
    REALTIME = "REALTIME"


@dataclass(frozen=True)
class Identity:
    """The four fields of ``*IDN?``."""

    maker: str
    model: str
    serial: str
    version: str

    def __str__(self) -> str:
        return f"{self.maker},{self.model},{self.serial},{self.version}"


@dataclass(frozen=True)
class Measurement:
    """One instantaneous (or averaged, see ``averaging_s``) reading of ``MEAS?``."""

    t_s: float
    torque_n_m: float
    speed_rad_s: float
    angle_rad: float


@dataclass(frozen=True)
class TraceBlock:
    """Samples of one ``TRAC:DATA?`` read: rows of :data:`TRACE_COLUMNS`.

    ``first_seq`` is the sequence number of the first row (``None`` if the instrument does not
    say); comparing it with the previous block's end tells whether samples were lost.
    """

    data: np.ndarray
    first_seq: int | None
    period_s: float | None

    @property
    def next_seq(self) -> int | None:
        """Sequence number the next block should start with."""
        return None if self.first_seq is None else self.first_seq + len(self.data)

    def __len__(self) -> int:
        return len(self.data)
