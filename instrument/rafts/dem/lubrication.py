"""Lubrication between neighbouring disks, compiled in only when a scene asks for it.

The squeeze film between two spheres of radii a_i, a_j at surface gap h resists their normal
relative velocity v_n with xi(h) = f 6 pi eta a_r^2 / h, a_r = a_i a_j / (a_i + a_j), the
leading term of the two-sphere resistance at small gaps (Jeffrey & Onishi 1984; Kim & Karrila
1991), f the scene's lubrication_factor. Optionally (lubrication_tangential) the shearing
film resists their sliding velocity at the gap's mid-point, v_t, with the leading
logarithmic term xi_t(h) = f 6 pi eta g(a_i, a_j) ln((a_i + a_j) / (2 h)),
g = 4 a_i a_j (2 a_i^2 + a_i a_j + 2 a_j^2) / (15 (a_i + a_j)^3) (a / 6 for equal spheres).
Both act for h below lambda_l (a_i + a_j) and are held at h_min = epsilon (a_i + a_j) below
h_min and in overlap (docs/dem-lubrication.md).

The kernels take the lubrication constants as one argument, ``lub``: None when it is off,
else the tuple (f 6 pi eta in Pa s, lambda_l, epsilon, f_t 6 pi eta in Pa s; f_t = f with the
tangential term, 0 without) made by :func:`lubrication_args`.
The helpers below are numba overloads chosen by the type of ``lub``: for None they are
constants (no lubrication, the branches fold away at compile time), so that a scene without
lubrication runs the same machine code as the engine before it existed (a run-time test
on the coefficient slowed the pair loop by ~6 %, measured on the benchmark scene).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from granular_raft.instrument.rafts.dem.layout import LUB_C, LUB_MIN, LUB_RANGE, LUB_T


def lubrication_args(prm: np.ndarray) -> tuple[float, float, float, float] | None:
    """The kernels' ``lub`` for a parameter vector: None when lubrication is off, else
    (f 6 pi eta in Pa s, range, smallest gap, both as fractions of a_i + a_j, and the
    tangential coefficient in Pa s, 0 when that term is off)."""
    if not prm[LUB_C] > 0.0:
        return None
    return float(prm[LUB_C]), float(prm[LUB_RANGE]), float(prm[LUB_MIN]), float(prm[LUB_T])


# gap_force is called only where lubrication_on holds, for pairs apart, so it is left as a
# call (numba's IR inliner warns on its branches when it inlines them into pair_contact);
# contact_xi, branch-free and evaluated for every contact, is inlined
_ON_OPTIONS = {"error_model": "numpy"}


def _off(lub) -> bool:
    """Whether the numba type of ``lub`` means lubrication off (None, or omitted)."""
    return isinstance(lub, (types.NoneType, types.Omitted))


@njit(cache=True, error_model="numpy", inline="always")
def lubrication_xi(ri, rj, rsum, gap, lubc, lubmin):
    """Normal resistance xi (kg/s) of a pair at surface gap ``gap`` (m):
    lubc a_r^2 / max(gap, h_min), a_r = R_i R_j / (R_i + R_j), h_min = lubmin (R_i + R_j);
    lubc = f 6 pi eta (Pa s)."""
    ar = ri * rj / rsum
    return lubc * ar * ar / max(gap, lubmin * rsum)


@njit(cache=True, error_model="numpy", inline="always")
def tangential_xi(ri, rj, rsum, gap, lubt, lubmin):
    """Sliding resistance xi_t (kg/s) of a pair at surface gap ``gap`` (m):
    lubt g ln(rsum / (2 max(gap, h_min))), g = 4 R_i R_j (2 R_i^2 + R_i R_j + 2 R_j^2) /
    (15 rsum^3), h_min = lubmin rsum; lubt = f 6 pi eta (Pa s). The logarithm is >= 0 for
    gaps up to rsum / 2, above the largest range allowed."""
    h = max(gap, lubmin * rsum)
    g = 4.0 * ri * rj * (2.0 * ri * ri + ri * rj + 2.0 * rj * rj) / (15.0 * rsum * rsum * rsum)
    return lubt * g * math.log(rsum / (2.0 * h))


def lubrication_on(lub) -> bool:
    """True when ``lub`` switches lubrication on (Python reference of the overload)."""
    return lub is not None and lub[0] > 0.0


@overload(lubrication_on, inline="always")
def _lubrication_on(lub):
    if _off(lub):
        return lambda lub: False
    return lambda lub: lub[0] > 0.0


def lubrication_range(lub) -> float:
    """The lubrication range (fraction of a_i + a_j; 0 when off)."""
    return 0.0 if lub is None else lub[1]


@overload(lubrication_range, inline="always")
def _lubrication_range(lub):
    if _off(lub):
        return lambda lub: 0.0
    return lambda lub: lub[1]


def gap_force(lub, delta, rsum, ri, rj, vn, cohf, cohr):
    """Force along n on i (N, > 0 towards j) of a pair apart by the gap -delta (m) with
    lubrication on: capillary attraction (cohf N/m, range cohr) within its range,
    lubrication -xi v_n within its; 0 beyond both."""
    return _gap_force_on(lub, delta, rsum, ri, rj, vn, cohf, cohr)


@njit(cache=True, error_model="numpy", inline="always")
def _gap_force_on(lub, delta, rsum, ri, rj, vn, cohf, cohr):
    gap = -delta
    attract = (cohf * rsum + delta * (cohf / cohr) if cohf > 0.0 and gap < cohr * rsum
               else 0.0)
    xi = lubrication_xi(ri, rj, rsum, gap, lub[0], lub[2]) if gap < lub[1] * rsum else 0.0
    return attract - xi * vn


@overload(gap_force, jit_options=_ON_OPTIONS)
def _gap_force(lub, delta, rsum, ri, rj, vn, cohf, cohr):
    if _off(lub):
        return lambda lub, delta, rsum, ri, rj, vn, cohf, cohr: 0.0

    def on(lub, delta, rsum, ri, rj, vn, cohf, cohr):
        return _gap_force_on(lub, delta, rsum, ri, rj, vn, cohf, cohr)

    return on


def gap_tangential(lub, delta, rsum, ri, rj, vt):
    """Tangential force on i (N, along t) of a pair apart by the gap -delta (m) sliding at
    ``vt`` (m/s, i against j at the gap's mid-point) with lubrication on: -xi_t v_t within
    the lubrication range, 0 beyond it or without the tangential term."""
    return _gap_tangential_on(lub, delta, rsum, ri, rj, vt)


@njit(cache=True, error_model="numpy", inline="always")
def _gap_tangential_on(lub, delta, rsum, ri, rj, vt):
    gap = -delta
    if lub[3] > 0.0 and gap < lub[1] * rsum:
        return -tangential_xi(ri, rj, rsum, gap, lub[3], lub[2]) * vt
    return 0.0


@overload(gap_tangential, jit_options=_ON_OPTIONS)
def _gap_tangential(lub, delta, rsum, ri, rj, vt):
    if _off(lub):
        return lambda lub, delta, rsum, ri, rj, vt: 0.0

    def on(lub, delta, rsum, ri, rj, vt):
        return _gap_tangential_on(lub, delta, rsum, ri, rj, vt)

    return on


def contact_tangential_xi(lub, ri, rj, rsum) -> float:
    """Sliding resistance (kg/s) of a pair in overlap: xi_t at the smallest gap (0 without
    the tangential term)."""
    return _contact_tangential_xi_on(lub, ri, rj, rsum)


def _contact_tangential_xi_on(lub, ri, rj, rsum):
    if lub[3] > 0.0:
        return tangential_xi(ri, rj, rsum, 0.0, lub[3], lub[2])
    return 0.0


@overload(contact_tangential_xi, inline="always")
def _contact_tangential_xi(lub, ri, rj, rsum):
    if _off(lub):
        return lambda lub, ri, rj, rsum: 0.0
    return _contact_tangential_xi_on


def contact_xi(lub, ri, rj, rsum) -> float:
    """Resistance (kg/s) of a pair in overlap: xi at the smallest gap."""
    return _contact_xi_on(lub, ri, rj, rsum)


def _contact_xi_on(lub, ri, rj, rsum):
    return lubrication_xi(ri, rj, rsum, 0.0, lub[0], lub[2])


@overload(contact_xi, inline="always")
def _contact_xi(lub, ri, rj, rsum):
    if _off(lub):
        return lambda lub, ri, rj, rsum: 0.0
    return _contact_xi_on
