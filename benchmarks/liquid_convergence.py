"""Grid-refinement table of the liquid model's blank torque, set-up and step cost.

Run: python benchmarks/liquid_convergence.py [--eig-max N]

Prints, for the paper's cell (R = 30 mm, e = 4.5 mm, h = 10 mm; bottom clearance 5 mm and a
zero-thickness wall are assumptions), the blank torque M_f / Omega on grids refined by 2, the
relative change and observed order, the eigendecomposition time and the cost of one modal step
(numba kernels); then the part of M_f that comes from the liquid under the cylinder (the
REFERENCE's 1.365e-6 N m s is the side-wall Couette value only) and the flow numbers.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

# one BLAS thread: on a shared 2-core machine a threaded dense eigh is often several times slower
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from instrument.physics.couette import (  # noqa: E402
    CRITICAL_TAYLOR_NUMBER,
    annulus_slowest_decay_rate_1_s,
    double_gap_couette_torque_per_speed_n_m_s,
    gap_reynolds_number,
    taylor_number,
)
from instrument.physics.liquid import (  # noqa: E402
    DoubleGapGeometry,
    LiquidFlow,
    LiquidGridSpec,
    modal_advance,
    modal_torque_n_m,
)

RHO_KG_M3 = 1050.0
ETA_PA_S = 1.8e-3


def time_per_step_s(flow: LiquidFlow, n_steps: int = 20000) -> float:
    """Wall time (s) of one modal_advance + modal_torque_n_m call pair."""
    modal = flow.modal()
    decay, drive = modal.step_coefficients(1e-3)
    a = modal.zero_amplitudes()
    beta, g = modal.coupling_beta, modal.wall_conductance_n_m_s
    modal_advance(a, decay, drive, 1.0)  # compile / load from cache
    modal_torque_n_m(a, beta, g, 1.0)
    start = time.perf_counter()
    for _ in range(n_steps):
        modal_advance(a, decay, drive, 1.0)
        modal_torque_n_m(a, beta, g, 1.0)
    return (time.perf_counter() - start) / n_steps


def convergence_table(geometry: DoubleGapGeometry, eig_max: int) -> list[float]:
    """Print the refinement table; return the torques per speed (N m s)."""
    base = LiquidGridSpec()
    print(
        f"default LiquidGridSpec: {base}\n"
        f"{'scale':>5} {'grid (gap,imm,bot)':>19} {'unknowns':>8} {'M_f/Omega N m s':>16} "
        f"{'rel. change':>11} {'order':>6} {'steady s':>8} {'eig s':>7} {'step us':>8}"
    )
    values: list[float] = []
    for factor in (0.5, 1.0, 2.0, 4.0, 8.0):
        spec = base.scaled(factor)
        t0 = time.perf_counter()
        flow = LiquidFlow.double_gap(geometry, RHO_KG_M3, ETA_PA_S, spec)
        torque = flow.steady_torque_per_speed_n_m_s()
        t_steady = time.perf_counter() - t0
        change = order = ""
        if values:
            change = f"{(torque - values[-1]) / torque:+.2e}"
        if len(values) >= 2:
            d_prev, d_now = values[-1] - values[-2], torque - values[-1]
            order = f"{math.log2(abs(d_prev / d_now)):.2f}"
        values.append(torque)
        eig = step = "-"
        if flow.n_unknowns <= eig_max:
            t0 = time.perf_counter()
            flow.modal()
            eig = f"{time.perf_counter() - t0:.3f}"
            step = f"{1e6 * time_per_step_s(flow):.2f}"
        grid = f"{spec.cells_per_gap},{spec.cells_immersion},{spec.cells_bottom}"
        print(
            f"{factor:>5} {grid:>19} {flow.n_unknowns:>8d} {torque:>16.6e} {change:>11} "
            f"{order:>6} {t_steady:>8.3f} {eig:>7} {step:>8}"
        )
    d1, d2 = values[-2] - values[-3], values[-1] - values[-2]
    ratio = d2 / d1
    extrapolated = values[-1] + d2 * ratio / (1.0 - ratio)
    print(f"extrapolated (geometric tail of the last two changes): {extrapolated:.6e} N m s")
    print(f"default grid error vs extrapolation: {(values[1] - extrapolated) / extrapolated:+.2e}")
    return values


def bottom_contribution(eig_max: int) -> None:
    """How much the liquid under the cylinder adds to the side-wall Couette torque."""
    print("\nblank torque by part (default grid), N m s per rad/s")
    print(
        f"{'c mm':>5} {'w mm':>5} {'total':>11} {'inner side':>11} {'outer side':>11} "
        f"{'bottom':>11} {'Couette':>11} {'end excess':>10} {'end length mm':>13}"
    )
    for c_m, w_m in ((1e-3, 0.0), (2e-3, 0.0), (5e-3, 0.0), (10e-3, 0.0), (5e-3, 1e-3)):
        geo = DoubleGapGeometry(30e-3, w_m, 4.5e-3, 4.5e-3, 10e-3, c_m)
        flow = LiquidFlow.double_gap(geo, RHO_KG_M3, ETA_PA_S)
        total = flow.steady_torque_per_speed_n_m_s()
        parts = flow.steady_torque_by_part()
        inner, outer = double_gap_couette_torque_per_speed_n_m_s(
            30e-3, w_m, 4.5e-3, 4.5e-3, 10e-3, ETA_PA_S
        )
        couette = inner + outer
        excess = total - couette
        end_length_mm = 1e3 * excess / (couette / 10e-3)
        print(
            f"{1e3 * c_m:>5.1f} {1e3 * w_m:>5.1f} {total:>11.4e} {parts['inner_side']:>11.4e} "
            f"{parts['outer_side']:>11.4e} {parts.get('bottom', 0.0):>11.4e} {couette:>11.4e} "
            f"{excess / couette:>+10.1%} {end_length_mm:>13.2f}"
        )
    print(
        "(end excess = (total - side-wall Couette) / Couette: what the liquid under the cylinder"
        "\n and the edge add; end length = excess expressed as extra immersion depth)"
    )


def flow_numbers() -> None:
    """Reynolds and Taylor numbers at the paper's speeds, and the viscous times."""
    r_m, e_m = 30e-3, 4.5e-3
    nu = ETA_PA_S / RHO_KG_M3
    print("\nflow numbers (outer gap: the turning wall is its inner wall, Taylor-unstable side)")
    for label, omega in (
        ("fig 1b, 54 mHz read as rad/s", 0.054),
        ("fig 1b, 54 mHz read as rev/s", 2.0 * math.pi * 0.054),
        ("fig 2a, R Omega = 17.5 mm/s", 17.5e-3 / r_m),
    ):
        re = gap_reynolds_number(r_m * omega, e_m, RHO_KG_M3, ETA_PA_S)
        ta = taylor_number(re, e_m, r_m)
        print(
            f"  {label:<30} Omega = {omega:.3f} rad/s  Re = {re:6.1f}  Ta = {ta:7.1f}"
            f"  (Ta_c ~ {CRITICAL_TAYLOR_NUMBER:.0f})"
        )
    rate = annulus_slowest_decay_rate_1_s(r_m, r_m + e_m, RHO_KG_M3, ETA_PA_S)
    flow = LiquidFlow.double_gap(DoubleGapGeometry.paper_cell(), RHO_KG_M3, ETA_PA_S)
    print(
        f"  viscous times: e^2/nu = {e_m**2 / nu:.2f} s; infinite-annulus slowest time "
        f"1/(nu alpha_1^2) = {1 / rate:.3f} s; double-gap cell slowest time "
        f"{flow.modal().slowest_time_s():.3f} s"
    )


def main() -> None:
    """Parse options and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--eig-max", type=int, default=2500, help="largest grid (unknowns) to eigendecompose"
    )
    args = parser.parse_args()
    geometry = DoubleGapGeometry.paper_cell()
    print(f"OPENBLAS_NUM_THREADS = {os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"geometry: {geometry}\nrho = {RHO_KG_M3} kg/m^3, eta = {ETA_PA_S} Pa s\n")
    convergence_table(geometry, args.eig_max)
    thick = DoubleGapGeometry.paper_cell(cylinder_wall_thickness_m=1e-3)
    print("\nsame, cylinder wall 1 mm thick (no slit edge: faster convergence)")
    convergence_table(thick, 0)
    bottom_contribution(args.eig_max)
    flow_numbers()
    print(f"\nnumpy {np.__version__}")


if __name__ == "__main__":
    main()
