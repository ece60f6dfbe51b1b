"""Constitutive (Bingham) raft: a yield-stress surface material across both gaps.

Model (assumptions):

- The raft is a 2-D material on the free surface, tau = tau_0 + eta_s gamma_dot above the yield
  stress tau_0 and rigid below it (tau in N/m, the stress integrated over the raft's
  thickness; eta_s in N s/m). Surface shear rate gamma_dot = r |d omega / d r|. The march also
  takes the Herschel-Bulkley law tau = tau_0 + K gamma_dot^n (flow index n, consistency K in
  N s^n / m, passed where eta_s is; n = 1 is the Bingham law, bit for bit) and a
  piecewise-linear law through knots (gamma_k, tau_k): rigid below tau_0 = tau_1, linear
  between knots, the last segment extended beyond the last knot. Its rate jumps from 0 to
  gamma_1 at tau_1 (a stress plateau below the first knot's rate), which the march takes
  without regularisation: only the layer where tau > tau_1 flows. A law is one row of
  ``law_row`` (the layout of the L_* constants).
- Flow is azimuthal and steady on the raft's own time scale: its inertia (areal density
  ~0.07 kg/m^2) relaxes in microseconds against its viscosity, so the raft is solved
  quasi-statically at every raft update, not integrated in time.
- No slip at the roughened walls: omega = Omega at the measuring cylinder, 0 at the fixed walls.
- Torque balance of the ring between r and r + dr: the torque T(r) carried through the circle of
  radius r (stress tau = T / (2 pi r^2), so it falls as 1/r^2 where the liquid does not pull)
  changes by what the liquid exerts on the ring's underside:
  dT = -G (omega_raft - omega_liquid), with G the liquid's surface conductance (N m s).
- There is no regularisation of the yield: unyielded zones are exactly rigid. The problem for
  one gap is solved by shooting on the wall torque T_0 (the end angular velocity is monotone in
  T_0, so a bracketing root finder converges unconditionally). Where a plug forms it is
  attached to the fixed wall. The stick of the whole raft at Omega = 0 is handled by the rotor
  (Karnopp): below the static yield torque the cylinder does not move.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

L_TAU0 = 0      # yield stress (N/m)
L_ETA = 1       # surface viscosity (N s/m), or Herschel-Bulkley consistency (N s^n/m)
L_INDEX = 2     # flow index n (1: Bingham)
L_NKNOTS = 3    # number of knots of a piecewise-linear law (0: the closed form above)
L_KNOTS = 4     # knot stresses (N/m), then at L_KNOTS + MAX_KNOTS the knot rates (1/s)
MAX_KNOTS = 12
N_LAW = L_KNOTS + 2 * MAX_KNOTS
SUBSTEPS = 8
"""Midpoint sub-steps per half cell in the march (resolves where yielding stops)."""
REL_TOL = 1e-10
"""Default shooting tolerance of the wall torque, relative to its scale."""


def march_tables(faces_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Precomputed geometry of a march across one gap.

    ``faces_m`` runs from the moving wall to the fixed wall (n + 1 faces, n bins). Returns the
    bin centres and, per segment (wall to first centre, centre to centre, last centre to wall)
    and midpoint sub-step, 1 / (2 pi r^2) (1/m^2) and |dr| / r (dimensionless).
    """
    faces = np.asarray(faces_m, dtype=np.float64)
    centres = 0.5 * (faces[1:] + faces[:-1])
    ends = np.concatenate([[faces[0]], centres, [faces[-1]]])
    k = (np.arange(SUBSTEPS) + 0.5) / SUBSTEPS
    r_mid = ends[:-1, None] + k[None, :] * (ends[1:] - ends[:-1])[:, None]
    inv_area = 1.0 / (2.0 * np.pi * r_mid**2)
    len_over_r = (np.abs(ends[1:] - ends[:-1]) / SUBSTEPS)[:, None] / r_mid
    return centres, np.ascontiguousarray(inv_area), np.ascontiguousarray(len_over_r)


def law_row(yield_stress_n_m: float, consistency: float, flow_index: float = 1.0,
            knot_stress_n_m: tuple[float, ...] = (),
            knot_rate_1_s: tuple[float, ...] = ()) -> np.ndarray:
    """A law as the march reads it (N_LAW floats). Closed form: tau_0, K (eta_s for n = 1),
    n. Piecewise-linear: knots by increasing rate, 2 to MAX_KNOTS of them, stresses and rates
    strictly increasing and the first rate > 0; tau_0 must be the first knot's stress."""
    row = np.zeros(N_LAW)
    row[L_TAU0], row[L_ETA], row[L_INDEX] = yield_stress_n_m, consistency, flow_index
    if len(knot_stress_n_m) or len(knot_rate_1_s):
        stress = np.asarray(knot_stress_n_m, dtype=float)
        rate = np.asarray(knot_rate_1_s, dtype=float)
        if not (stress.shape == rate.shape and 2 <= stress.size <= MAX_KNOTS):
            raise ValueError(f"a piecewise-linear law needs 2 to {MAX_KNOTS} knots of a stress "
                             f"and a rate each; got {stress.size} stresses, {rate.size} rates")
        if not (np.all(np.isfinite(stress)) and np.all(np.diff(stress) > 0) and stress[0] >= 0
                and np.all(np.isfinite(rate)) and np.all(np.diff(rate) > 0) and rate[0] > 0):
            raise ValueError(f"knots must rise in stress ({stress.tolist()} N/m, >= 0) and in "
                             f"rate ({rate.tolist()} 1/s, > 0)")
        if stress[0] != yield_stress_n_m:
            raise ValueError(f"a piecewise-linear law yields at its first knot's stress "
                             f"{stress[0]!r} N/m, not {yield_stress_n_m!r}")
        row[L_NKNOTS] = stress.size
        row[L_KNOTS:L_KNOTS + stress.size] = stress
        row[L_KNOTS + MAX_KNOTS:L_KNOTS + MAX_KNOTS + rate.size] = rate
    return row


@njit(cache=True)
def _knot_rate(stress: float, law: np.ndarray, n_knots: int) -> float:
    """Rate (1/s) of a piecewise-linear law at a stress at or above its first knot's."""
    k = 0
    while k < n_knots - 2 and stress >= law[L_KNOTS + k + 1]:
        k += 1
    t0, t1 = law[L_KNOTS + k], law[L_KNOTS + k + 1]
    g0, g1 = law[L_KNOTS + MAX_KNOTS + k], law[L_KNOTS + MAX_KNOTS + k + 1]
    return g0 + (stress - t0) * (g1 - g0) / (t1 - t0)


@njit(cache=True)
def _march(
    torque0: float, omega_wall: float, inv_area: np.ndarray, len_over_r: np.ndarray,
    law: np.ndarray, conductance: np.ndarray, omega_liquid: np.ndarray,
    omega_out: np.ndarray,
) -> float:
    """March from the moving wall to the fixed wall; return omega at the fixed wall.

    Per segment the stress tau = T / (2 pi r^2) at sub-step midpoints gives the shear rate
    where it yields (((|tau| - tau_0) / eta_s)^(1/n), or the knots' interpolation), and
    d omega = -rate dr / r. At each bin centre the torque carried on loses what the bin gives
    to the liquid, G (omega - omega_liquid). ``omega_out`` receives the raft's angular
    velocity at the n bin centres.
    """
    n = conductance.shape[0]
    torque = torque0
    omega = omega_wall
    tau0 = law[L_TAU0]
    inv_eta = 1.0 / law[L_ETA]
    inv_index = 1.0 / law[L_INDEX]
    n_knots = int(law[L_NKNOTS])
    linear = law[L_INDEX] == 1.0  # the Bingham law skips the power (same bits, less work)
    for j in range(n + 1):
        for k in range(SUBSTEPS):
            tau = torque * inv_area[j, k]
            excess = abs(tau) - tau0
            if excess > 0.0:
                if n_knots > 0:
                    rate = _knot_rate(abs(tau), law, n_knots)
                elif linear:
                    rate = excess * inv_eta
                else:
                    rate = (excess * inv_eta) ** inv_index
                omega -= math.copysign(rate * len_over_r[j, k], tau)
        if j < n:
            omega_out[j] = omega
            torque -= conductance[j] * (omega - omega_liquid[j])
    return omega


@njit(cache=True)
def solve_gap(
    omega_wall: float, inv_area: np.ndarray, len_over_r: np.ndarray, law: np.ndarray,
    conductance: np.ndarray, omega_liquid: np.ndarray, omega_out: np.ndarray,
    guess_n_m: float, info: np.ndarray, rel_tol: float = REL_TOL,
) -> float:
    """Wall torque (N m) that the raft in one gap exerts against a wall turning at omega_wall.

    Shooting on the torque at the moving wall until the raft meets the fixed wall at rest: the
    end speed is monotone in the torque, so a bracket is grown from ``guess_n_m`` and closed by
    the Illinois variant of regula falsi (robust like bisection, superlinear near the root).
    ``omega_out`` receives the raft's angular velocity profile; ``info[0]`` the sensitivity
    dT/dOmega (N m s) from the first bracket, ``info[1]`` the number of marches. ``law`` is a
    row of :func:`law_row`.
    """
    speed = abs(omega_wall)
    tau0, eta_s, flow_index = law[L_TAU0], law[L_ETA], law[L_INDEX]
    viscous = eta_s * (speed if flow_index == 1.0 else speed**flow_index)
    scale = abs(tau0 / inv_area[0, 0]) + abs(viscous / inv_area[0, 0])
    for j in range(conductance.shape[0]):
        scale += conductance[j] * (abs(omega_wall) + abs(omega_liquid[j]))
    scale = max(scale, 1e-30)
    step = max(1e-3 * abs(guess_n_m), 1e-6 * scale)
    calls = 1
    low = guess_n_m
    f_low = _march(low, omega_wall, inv_area, len_over_r, law, conductance,
                   omega_liquid, omega_out)
    high, f_high = low, f_low
    if f_low > 0.0:  # torque too small: grow upward
        while f_high > 0.0:
            low, f_low = high, f_high
            high = low + step
            step *= 4.0
            f_high = _march(high, omega_wall, inv_area, len_over_r, law, conductance,
                            omega_liquid, omega_out)
            calls += 1
    else:
        while f_low <= 0.0:
            high, f_high = low, f_low
            low = high - step
            step *= 4.0
            f_low = _march(low, omega_wall, inv_area, len_over_r, law, conductance,
                           omega_liquid, omega_out)
            calls += 1
    # sensitivity from the expansion bracket (a finite difference over ~1e-3 of the torque;
    # the final bracket is too narrow for one)
    slope = (f_high - f_low) / (high - low) if high > low else 0.0
    side = 0
    root = high
    for _ in range(200):
        root = (low * f_high - high * f_low) / (f_high - f_low)
        if not (low < root < high):
            root = 0.5 * (low + high)
        f_root = _march(root, omega_wall, inv_area, len_over_r, law, conductance,
                        omega_liquid, omega_out)
        calls += 1
        if f_root > 0.0:
            low, f_low = root, f_root
            if side == -1:
                f_high *= 0.5
            side = -1
        else:
            high, f_high = root, f_root
            if side == 1:
                f_low *= 0.5
            side = 1
        if high - low <= rel_tol * scale or f_root == 0.0:
            break
    _march(root, omega_wall, inv_area, len_over_r, law, conductance, omega_liquid, omega_out)
    info[0] = -1.0 / slope if slope < 0.0 else 0.0
    info[1] = calls + 1
    return root


def uniform_faces(r_moving_m: float, r_fixed_m: float, n_bins: int) -> np.ndarray:
    """Uniform bin faces across a gap, from the moving wall to the fixed wall."""
    return np.linspace(r_moving_m, r_fixed_m, n_bins + 1)
