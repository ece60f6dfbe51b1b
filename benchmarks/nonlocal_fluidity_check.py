"""Could a nonlocal fluidity explain why the DEM's two gaps are not one local law?

The calibrated rung needs one Bingham law per gap (docs/calibrated-raft.md, "Two gaps, two
laws"): at the same wall speed a local law gives the outer gap a wall stress 1.3 to 1.4 times
the inner gap's, the DEM's sectors differ by 3 to 10 %, and at gamma_m t_c 1e-3 a local law in
the outer gap flows in a thin layer where the DEM flows across the gap. This script asks
whether the cooperative (nonlocal) flow of the granular-fluidity models could close that:
gamma_dot = g tau with g - xi^2 lap(g) = g_loc(tau), g_loc the local Bingham fluidity
(tau - tau_0) / (eta_s tau) above tau_0, zero flux of g through the walls (Bocquet, Colin and
Ajdari 2009; Kamrin and Koval 2012), no liquid, tau = T / (2 pi r^2). It prints the wall
torque's change against the local law in both gaps of the paper's cell for a constant xi (3,
10 and 30 grain diameters; the gap is 32) and for Kamrin and Koval's xi = A d / sqrt(|tau /
tau_0 - 1|) (A = 0.5, 1, 3), at wall speeds from 0.01 to 3 rad/s, with tau_0 and eta_s of the
raft-dem-calibrated-0.76 outer gap's Bingham law. Finite volumes on 160 cells (a tridiagonal
solve per torque); with xi = 0 it is the local march (checked: within 3e-6). Asserts
nothing::

    python benchmarks/nonlocal_fluidity_check.py [--save]
"""

from __future__ import annotations

import math
import os
import sys

import click
import numpy as np
from scipy.linalg import solve_banded
from scipy.optimize import brentq

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

CYLINDER_M, GAP_M, DIAMETER_M = 0.030, 0.0045, 1.4e-4
TAU_0_N_M, ETA_S_N_S_M = 2.99e-4, 7.97e-6
SPEEDS_RAD_S = (0.01, 0.05, 0.5, 3.0)
CELLS = 160


class Gap:
    """Finite volumes across one gap; the fluidity operator with zero flux at the walls."""

    def __init__(self, r_moving_m: float, r_fixed_m: float) -> None:
        low, high = sorted((r_moving_m, r_fixed_m))
        self.faces = np.linspace(low, high, CELLS + 1)
        self.r = 0.5 * (self.faces[1:] + self.faces[:-1])
        self.h = float(self.faces[1] - self.faces[0])
        self.r_min = low

    def speed(self, torque: float, xi2) -> float:
        """|Omega| at a wall torque; xi2(tau) gives xi^2 (m^2) per cell (None: local)."""
        tau = torque / (2 * math.pi * self.r**2)
        g_loc = np.maximum(tau - TAU_0_N_M, 0.0) / (ETA_S_N_S_M * tau)
        g = g_loc
        if xi2 is not None:
            x2 = xi2(tau)
            flux = self.faces[1:-1] / self.h**2
            ab = np.zeros((3, CELLS))
            ab[1] = 1.0
            ab[1, :-1] += x2[:-1] * flux / self.r[:-1]
            ab[1, 1:] += x2[1:] * flux / self.r[1:]
            ab[0, 1:] = -x2[:-1] * flux / self.r[:-1]
            ab[2, :-1] = -x2[1:] * flux / self.r[1:]
            g = solve_banded((1, 1), ab, g_loc)
        return float(np.sum(g * tau / self.r) * self.h)

    def torque(self, speed: float, xi2) -> float:
        low = 2 * math.pi * self.r_min**2 * TAU_0_N_M
        high = 2 * low
        while self.speed(high, xi2) < speed:
            high *= 2
        return brentq(lambda t: self.speed(t, xi2) - speed, low, high, rtol=1e-12)


def constant_xi(xi_m: float):
    return lambda tau: np.full_like(tau, xi_m**2)


def kamrin_koval_xi(amplitude: float):
    return lambda tau: (amplitude * DIAMETER_M)**2 / np.maximum(np.abs(tau / TAU_0_N_M - 1), 1e-6)


@click.command()
@click.option("--save/--no-save", "keep", default=False)
def main(keep: bool) -> None:
    gaps = {"outer": Gap(CYLINDER_M, CYLINDER_M + GAP_M),
            "inner": Gap(CYLINDER_M, CYLINDER_M - GAP_M)}
    variants = {f"xi = {n} d": constant_xi(n * DIAMETER_M) for n in (3, 10, 30)}
    variants.update({f"Kamrin-Koval A = {a}": kamrin_koval_xi(a) for a in (0.5, 1, 3)})
    rows = []
    click.echo("relative change of the wall torque against the local Bingham law, at Omega = "
               + ", ".join(f"{w:g}" for w in SPEEDS_RAD_S) + " rad/s")
    for name, xi2 in variants.items():
        for gap_name, gap in gaps.items():
            change = [gap.torque(w, xi2) / gap.torque(w, None) - 1 for w in SPEEDS_RAD_S]
            rows.append({"variant": name, "gap": gap_name, "relative_change": change})
            click.echo(f"{name:<22} {gap_name:<6} "
                       + "  ".join(f"{100 * c:+6.2f} %" for c in change))
    largest = max(abs(c) for r in rows for c in r["relative_change"])
    click.echo(f"largest |change|: {100 * largest:.2f} % (the DEM's gaps differ from one local "
               "law by 10 to 19 %)")
    if keep:
        figures = {"tau_0_n_m": TAU_0_N_M, "eta_s_n_s_m": ETA_S_N_S_M, "cells": CELLS,
                   "speeds_rad_s": list(SPEEDS_RAD_S), "rows": rows,
                   "largest_relative_change": largest}
        note = ("Nonlocal fluidity (zero-flux walls) against the local Bingham law in both gaps "
                "of the paper's cell, no liquid.")
        click.echo(f"wrote {save_result('nonlocal-fluidity-check', figures, note)}", err=True)


if __name__ == "__main__":
    main()
