"""The error of a rung's tau_0 and eta_s from a torque ramp, against face value's.

Both lines come from the paper's reduction (arXiv 2212.03607, "Rheometry"): the raft's stress
tau = (M - M_f) / (4 pi R^2) and the mean shear rate gamma_m = R Omega / e, with a Bingham line
tau = tau_0 + eta_s gamma_m fitted to the points (R, e: the scene's cylinder radius and gap).

- Face value's line: a ramp cannot run at face value (about 10^7 times slower than real
  time), so its points are the rung's calibration table, the face-value DEM sectors of both
  gaps sheared at the same wall speeds: M - M_f = sum over the gaps of 2 pi R^2 tau_wall,
  weighted by the points' standard errors. That the face-value raft on the rheometer gives
  its sectors' torque is measured at the audit points (docs/dem.md).
- A rung's line: controlled stress on the rheometer at RAMP_POINTS torques, each face value's
  line at a speed between the table's slowest and fastest plus the blank's steady torque
  there; each step held until Omega is steady, then the blank measured in controlled rate
  at the Omega_inf reached (as the paper's procedure, which subtracts the clean cell's torque
  at each speed).

The difference is what the paper's analysis would report wrongly on the rung: the law's fit,
the raft's exchange with the liquid at steady state (the blank's liquid has a free surface,
the rung's moves with the raft) and the rung's steady state.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

RAMP_POINTS = 5
"""Torque steps of a rung's ramp (geometric in speed across the table's range)."""
HOLD_MIN_S = 60.0
"""Earliest steady time of a step (s): five viscous times of the liquid (~12 s)."""
HOLD_WINDOW_S = 20.0
"""A step is steady when the means of the two halves of this last window differ by less
than HOLD_TOLERANCE relative to their mean."""
HOLD_TOLERANCE = 1e-3
HOLD_TIMEOUT_S = 600.0
"""A step that is not steady by then is an error (the ramp's result would be a transient)."""
CHUNK_S = 1.0
"""Sim time advanced between two checks of the steady state (s)."""


class RampError(RuntimeError):
    """A ramp that cannot be measured: no table to compare with, or a step that never settles."""


@dataclass(frozen=True)
class BinghamLine:
    """tau = tau_0 + eta_s gamma_m, the paper's reduction, with standard errors."""

    tau_0_n_m: float
    tau_0_se_n_m: float
    eta_s_n_s_m: float
    eta_s_se_n_s_m: float

    def stress_n_m(self, rate_1_s: float) -> float:
        return self.tau_0_n_m + self.eta_s_n_s_m * rate_1_s


def fit_line(rate_1_s: np.ndarray, tau_n_m: np.ndarray,
             tau_se_n_m: np.ndarray | None = None) -> BinghamLine:
    """Least-squares line through (gamma_m, tau): weighted by the SEs if given (their
    covariance unscaled), otherwise scaled by the residuals (at least 4 points)."""
    x, y = np.asarray(rate_1_s, float), np.asarray(tau_n_m, float)
    if tau_se_n_m is None:
        if x.size < 4:
            raise RampError(f"an unweighted line needs at least 4 points; got {x.size}")
        coef, cov = np.polyfit(x, y, 1, cov=True)
    else:
        if x.size < 2:
            raise RampError(f"a line needs at least 2 points; got {x.size}")
        coef, cov = np.polyfit(x, y, 1, w=1.0 / np.asarray(tau_se_n_m, float), cov="unscaled")
    return BinghamLine(float(coef[1]), float(math.sqrt(cov[1, 1])), float(coef[0]),
                       float(math.sqrt(cov[0, 0])))


def face_value_line(table, radius_m: float, gap_m: float) -> tuple[BinghamLine, np.ndarray]:
    """Face value's line from a calibration table's points of both gaps at the same wall
    speeds, and those speeds (rad/s)."""
    gaps = list(table.gaps.values())
    speeds = [p.wall_speed_rad_s for p in gaps[0].points]
    shared = [s for s in speeds
              if all(any(math.isclose(p.wall_speed_rad_s, s, rel_tol=1e-9) for p in g.points)
                     for g in gaps[1:])]
    if len(shared) < 2:
        raise RampError(f"table {table.key}: fewer than 2 wall speeds with a point in every gap")
    torque, torque_se = [], []
    for s in shared:
        parts = [next(p for p in g.points if math.isclose(p.wall_speed_rad_s, s, rel_tol=1e-9))
                 for g in gaps]
        arms = [2.0 * math.pi * g.moving_wall_radius_m**2 for g in gaps]
        torque.append(sum(a * p.tau_n_m for a, p in zip(arms, parts, strict=True)))
        torque_se.append(math.sqrt(sum((a * p.tau_n_m_se) ** 2
                                       for a, p in zip(arms, parts, strict=True))))
    area = 4.0 * math.pi * radius_m**2
    speeds_arr = np.array(shared)
    line = fit_line(radius_m * speeds_arr / gap_m, np.array(torque) / area,
                    np.array(torque_se) / area)
    return line, speeds_arr


def _steady(emu, column: int, what: str) -> float:
    """Advance ``emu`` until trace column ``column`` is steady; its mean over the last half
    window."""
    rows: list[np.ndarray] = []
    held = 0.0
    while True:
        rows.append(emu.process(CHUNK_S)["rheometer"][:, column])
        held += CHUNK_S
        if held >= max(HOLD_MIN_S, HOLD_WINDOW_S):
            last = np.concatenate(rows[-round(HOLD_WINDOW_S / CHUNK_S):])
            first, second = np.array_split(last, 2)
            mean = float(second.mean())
            if abs(second.mean() - first.mean()) <= HOLD_TOLERANCE * abs(mean):
                return mean
        if held >= HOLD_TIMEOUT_S:
            raise RampError(f"{what}: not steady after {HOLD_TIMEOUT_S:g} s of sim time")


def steady_csr_torque(scene: Path | str, speed_rad_s: float) -> float:
    """Steady torque (N m) of ``scene`` in controlled rate at ``speed_rad_s``."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    rheo = emu.rheometer
    rheo.set_mode("CSR")
    rheo.set_motor(True)
    rheo.set_speed_setpoint(speed_rad_s)
    return _steady(emu, 1, f"{scene} at {speed_rad_s:g} rad/s")


def ramp_line(scene: Path | str, face_value: BinghamLine, speeds_rad_s: np.ndarray,
              radius_m: float, gap_m: float, blank: str = "blank") -> tuple[BinghamLine, list]:
    """A rung's line from a controlled-stress ramp up through RAMP_POINTS torques, and its
    steps (torque, Omega_inf, M_f)."""
    from granular_raft.instrument.emulator import Emulator

    targets = np.geomspace(speeds_rad_s.min(), speeds_rad_s.max(), RAMP_POINTS)
    area = 4.0 * math.pi * radius_m**2
    emu = Emulator(scene)
    rheo = emu.rheometer
    rheo.set_mode("CSS")
    rheo.set_motor(True)
    steps = []
    for target in targets:
        torque = (area * face_value.stress_n_m(radius_m * target / gap_m)
                  + steady_csr_torque(blank, float(target)))
        rheo.set_torque_setpoint(float(torque))
        omega = _steady(emu, 2, f"{scene} at {torque:.4g} N m")
        steps.append({"torque_n_m": float(torque), "omega_inf_rad_s": omega,
                      "blank_n_m": steady_csr_torque(blank, omega)})
    rates = np.array([radius_m * s["omega_inf_rad_s"] / gap_m for s in steps])
    stress = np.array([(s["torque_n_m"] - s["blank_n_m"]) / area for s in steps])
    return fit_line(rates, stress), steps


def compare(face: BinghamLine, rung: BinghamLine) -> dict:
    """The rung's tau_0 and eta_s against face value's: relative differences and differences
    in combined standard errors."""
    out = {}
    for short, name, se in (("tau_0", "tau_0_n_m", "tau_0_se_n_m"),
                            ("eta_s", "eta_s_n_s_m", "eta_s_se_n_s_m")):
        diff = getattr(rung, name) - getattr(face, name)
        out[f"{short}_rel_error"] = diff / getattr(face, name)
        out[f"{short}_difference_sigma"] = diff / math.hypot(getattr(face, se),
                                                             getattr(rung, se))
    return out


def ramp_row(scene: Path | str, table, radius_m: float, gap_m: float) -> dict:
    """A rung's ramp against face value's line from ``table``: both lines, the steps and the
    comparison."""
    face, speeds = face_value_line(table, radius_m, gap_m)
    rung, steps = ramp_line(scene, face, speeds, radius_m, gap_m)
    return {"table": table.key, "face_value": asdict(face), "rung": asdict(rung),
            "steps": steps, **compare(face, rung)}
