"""Can one local law hold both gaps of a shipped table? With and without the disks' drag.

For each built-in calibrated scene, fits one Bingham law to both gaps' points of its shipped
table twice: with the fit's march as the rung's default (drag: liquid: no liquid under the
raft, the law carries the drag's share of the stress) and with the disks' drag towards the
tables' Couette surface flow in the march (drag: dem), and prints chi2 for the degrees of
freedom and the worst point. chi2/dof near 1 means one law holds both gaps within their
errors. Asserts nothing::

    python benchmarks/calibrated_one_law.py [--save]
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import click
import yaml

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

PHIS = ("0.71", "0.74", "0.75", "0.76", "0.77", "0.79")


@click.command()
@click.option("--save/--no-save", "keep", default=False)
def main(keep: bool) -> None:
    from granular_raft.instrument.scenes.load import load_scene, resolve_scene_text
    from granular_raft.instrument.validation import load_yaml

    rows = []
    click.echo("scene                       drag     chi2 / dof   tau_0/sigma  eta_s/(sigma t_c)"
               "   worst point")
    with tempfile.TemporaryDirectory() as folder:
        for phi in PHIS:
            name = f"raft-dem-calibrated-{phi}"
            data = load_yaml(resolve_scene_text(name)[1])
            for drag in ("liquid", "dem"):
                data["raft"].update(drag=drag, law_per_gap=False)
                path = Path(folder) / f"{name}-{drag}.yaml"
                path.write_text(yaml.safe_dump(data), encoding="utf-8")
                raft = load_scene(path).raft
                fit = raft.fit
                sigma, t_c = raft.sigma_n_m, raft.capillary_time_s
                worst = fit.worst
                row = {"scene": name, "drag": drag, "drag_n_s_m3": fit.drag_n_s_m3,
                       "chi2": fit.chi2, "dof": fit.dof,
                       "tau_0_over_sigma": fit.tau_0_n_m / sigma,
                       "eta_s_over_sigma_t_c": fit.eta_s_n_s_m / (sigma * t_c),
                       "worst": {"gap": worst.gap, "rate_gamma_m_t_c": worst.rate_gamma_m_t_c,
                                 "residual_se": worst.residual_se,
                                 "residual_percent": worst.residual_percent}}
                rows.append(row)
                click.echo(f"{name:<27} {drag:<7} {fit.chi2:6.1f} / {fit.dof}   "
                           f"{row['tau_0_over_sigma']:11.4f}  {row['eta_s_over_sigma_t_c']:17.3f}"
                           f"   {worst.gap} {worst.rate_gamma_m_t_c:g}: "
                           f"{worst.residual_se:+.2f} SE ({worst.residual_percent:+.1f} %)")
    if keep:
        note = ("One Bingham law fitted to both gaps of each shipped table, without and with "
                "the disks' drag towards the Couette surface flow in the fit's march.")
        click.echo(f"wrote {save_result('calibrated-one-law', {'rows': rows}, note)}", err=True)


if __name__ == "__main__":
    main()
