"""The DEM raft against the paper, row by row (docs/calibration.md): measured, paper, verdict.

Reads a run of the paper's procedure on the DEM-calibrated scenes (``rheo run paper --set
'scene_template=raft-dem-calibrated-{phi}'``) and the calibration tables behind them, runs
the one CSS point of fig. 1b on ``raft-dem-calibrated-0.74``, and prints each row of the
comparison with the paper's number (../REFERENCE in the issue; the numbers are in
docs/reference.md). Asserts nothing::

    python benchmarks/calibration_rows.py RUN.h5 [--css-seconds 200] [--save]
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import click
import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

PAPER_PHI_C, PAPER_ETA_0 = 0.82, 1.22
ETA_PHIS = (0.71, 0.76, 0.79)
FACTOR = 1.5
PHI_C_TOLERANCE = 0.02
FIG1B_TORQUE_N_M, FIG1B_OMEGA_RAD_S, FIG1B_TOLERANCE = 1.5e-6, 0.054, 0.20


def paper_reduced_viscosity(phi: float) -> float:
    """eta_s / (sigma t_c) of the paper's law, eta_0 phi_c (phi_c - phi)^(-2 phi_c)."""
    return PAPER_ETA_0 * PAPER_PHI_C * (PAPER_PHI_C - phi) ** (-2 * PAPER_PHI_C)


def css_omega(scene: str, torque_n_m: float, seconds: float) -> tuple[float, float]:
    """Mean and spread of Omega (rad/s) over the last quarter of a CSS run from rest."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    rheo = emu.rheometer
    rheo.set_mode("CSS")
    rheo.set_motor(True)
    rheo.set_torque_setpoint(torque_n_m)
    trace = np.asarray(emu.process(seconds)["rheometer"])
    tail = trace[trace[:, 0] > 0.75 * seconds]
    return float(tail[:, 2].mean()), float(tail[:, 2].std())


def table_rows(phis: list[float]) -> list[dict]:
    """Per phi and gap: the table's slips and its per-gap Bingham law (capillary units)."""
    from granular_raft.instrument.scenes.load import load_scene
    from granular_raft.instrument.validation import ConfigError

    rows = []
    for phi in phis:
        try:
            raft = load_scene(f"raft-dem-calibrated-{phi:g}").raft
        except ConfigError:
            continue
        sigma, t_c = raft.sigma_n_m, raft.capillary_time_s
        for gap, curve in raft.table.gaps.items():
            fit = raft.fits[gap]
            rows.append({"phi": phi, "gap": gap, "tau_0_over_sigma": fit.tau_0_n_m / sigma,
                         "eta_over_sigma_tc": fit.consistency_n_sn_m / (sigma * t_c),
                         "slips": [p.slip for p in curve.points],
                         "slip_ses": [p.slip_se for p in curve.points],
                         "rates": [p.rate_gamma_m_t_c for p in curve.points]})
    return rows


@click.command()
@click.argument("run", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--css-seconds", default=200.0, show_default=True,
              help="sim time of the fig. 1b CSS run (s)")
@click.option("--save/--no-save", "keep", default=False)
def main(run: Path, css_seconds: float, keep: bool) -> None:
    from granular_raft.protocols.storage.analysis_file import read_analysis

    with h5py.File(run, "r") as file:
        analysis = read_analysis(file)
    if analysis is None:
        raise click.ClickException(f"{run} holds no analysis: run `rheo run paper` to its end")
    sigma, t_c = analysis.config.sigma_n_m, analysis.config.t_c_s
    curves = {round(c.phi, 4): c for c in analysis.curves if c.fit}
    rows: list[dict] = []
    for phi in ETA_PHIS:
        c = curves.get(phi)
        paper = paper_reduced_viscosity(phi)
        if c is None:
            rows.append({"row": f"eta_s/(sigma t_c) at phi {phi}", "paper": paper,
                         "verdict": "not measured (no fitted sample)"})
            continue
        value = c.fit.surface_viscosity_n_s_m / (sigma * t_c)
        err = c.fit.surface_viscosity_err_n_s_m / (sigma * t_c)
        ratio = value / paper
        rows.append({"row": f"eta_s/(sigma t_c) at phi {phi}", "value": value, "error": err,
                     "paper": paper, "ratio": ratio,
                     "verdict": "met" if 1 / FACTOR <= ratio <= FACTOR else
                     f"not met (a factor {1 / ratio:.3g} below)" if ratio < 1 else
                     f"not met (a factor {ratio:.3g} above)"})
    law = analysis.law
    if law is None or not math.isfinite(law.phi_c):
        rows.append({"row": "phi_c of the law across phi", "paper": PAPER_PHI_C,
                     "verdict": "not measured (the law fit needs 3 samples)"})
    else:
        off = law.phi_c - PAPER_PHI_C
        rows.append({"row": "phi_c of the law across phi", "value": law.phi_c,
                     "error": law.phi_c_err, "paper": PAPER_PHI_C,
                     "verdict": "met" if abs(off) <= PHI_C_TOLERANCE else
                     f"not met ({off:+.3f})"})
    order = sorted(curves)
    taus = [curves[p].fit.yield_stress_n_m / sigma for p in order]
    rising = all(b > a for a, b in zip(taus, taus[1:], strict=False))
    rows.append({"row": "tau_0/sigma rising with phi",
                 "value": dict(zip(map(str, order), taus, strict=True)),
                 "paper": "rising above phi* ~ 0.71",
                 "verdict": "met" if rising and len(taus) >= 3 else "not met"})
    from granular_raft.instrument.validation import ConfigError

    label = "Omega_inf at phi 0.74, M = 1.5 uN m (fig. 1b)"
    try:
        omega, spread = css_omega("raft-dem-calibrated-0.74", FIG1B_TORQUE_N_M, css_seconds)
    except ConfigError as exc:
        rows.append({"row": label, "paper": FIG1B_OMEGA_RAD_S,
                     "verdict": f"not measured ({str(exc)[:80]}...)"})
    else:
        off = omega / FIG1B_OMEGA_RAD_S - 1
        rows.append({"row": label, "value": omega, "error": spread, "paper": FIG1B_OMEGA_RAD_S,
                     "verdict": "met" if abs(off) <= FIG1B_TOLERANCE else
                     ("not met (the raft does not flow)" if omega < 1e-6 else
                      f"not met ({100 * off:+.0f} %)")})
    tables = table_rows(sorted({p for p in order}))
    for row in rows:
        value = row.get("value")
        shown = (", ".join(f"{k}: {v:.3g}" for k, v in value.items()) if isinstance(value, dict)
                 else "-" if value is None else f"{value:.4g} +- {row.get('error', 0):.2g}")
        paper = row["paper"]
        paper = f"{paper:.4g}" if isinstance(paper, float) else paper
        click.echo(f"{row['row']:<48} {shown:<40} paper {paper}  -> {row['verdict']}")
    for t in tables:
        slips = ", ".join(f"{s:.3f}+-{e:.3f}" for s, e in zip(t["slips"], t["slip_ses"],
                                                               strict=True))
        click.echo(f"table phi {t['phi']:g} {t['gap']:>5}: tau_0/sigma {t['tau_0_over_sigma']:.4f}"
                   f", eta_s/(sigma t_c) {t['eta_over_sigma_tc']:.3g}, slip at gamma_m t_c "
                   f"{t['rates']}: {slips}")
    if keep:
        note = (f"Run {run.name}; CSS {css_seconds:g} s on raft-dem-calibrated-0.74; tables: "
                "per-gap Bingham fits of the shipped calibration tables.")
        path = save_result("calibration-rows", {"rows": rows, "tables": tables}, note)
        click.echo(f"wrote {path}", err=True)


if __name__ == "__main__":
    main()
