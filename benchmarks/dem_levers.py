"""Levers of the fidelity ladder, one at a time, measured on the DEM sector's own flow curve.

Each value of one lever is a `rheo sim flow-curve` run of the scene with that one setting
changed (the user's own tool, so the figures are what a user would get); the steady stress
tau / sigma with its block-average standard error, the wall slip and the CPU cost per strain
unit are printed beside the reference value (the scene's own setting: face value), with the
difference in standard errors and in per cent. Asserts nothing. Subcommands::

    python benchmarks/dem_levers.py stiffness --values 1e3,3e3,1e4,3e4 [--save]
    python benchmarks/dem_levers.py rate --values 3e-3,1e-2,3e-2 [--save]
    python benchmarks/dem_levers.py sector --values 0.075,0.15,0.3 [--save]
    python benchmarks/dem_levers.py drag --values 0,0.0217,0.5 [--save]
    python benchmarks/dem_levers.py lubrication --values 0,0.5,1 [--normal-only] [--save]
    python benchmarks/dem_levers.py restitution --values 0.1,0.6,0.9 [--save]

Common options: --scene (raft-dem-0.76), --rate (gamma_m t_c, 3e-3: the cheapest rate of the
paper's range), --sector (0.15 rad, about 1,000 disks), --seeds 2, --strain 3, --settle-strain
1, --blocks 4, --workdir (flow-curve files are kept there, so a rerun resumes and a value
already run costs nothing). stiffness: raft.stiffness_number (k_n / sigma; the contact time
and so the DEM step go as k_n^-1/2). rate: gamma_m t_c itself, at the scene's stiffness (the
reference is the lowest rate given). sector: the sector's angle (rad; reference: the scene's).
drag: raft.drag_factor (the disks' translational drag towards the surface flow, in units of
3 pi eta d; reference: the scene's). lubrication: raft.lubrication_factor f with the
tangential term on (raft.lubrication_tangential; --normal-only: the squeeze film alone; f = 0
is lubrication off; reference: the scene's, off in the built-in scenes). restitution:
raft.restitution, the contact dashpot's (reference: the scene's). Drag, lubrication and
restitution are physics, not levers of cost; they are swept here with the same machinery.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import click
import h5py
import yaml

sys.path.insert(0, os.path.dirname(__file__))
from results_io import save_result  # noqa: E402

from granular_raft.instrument.cache_dirs import cache_dir  # noqa: E402

DEFAULT_WORKDIR = cache_dir("levers")
RAFT_KEYS = {"stiffness": "stiffness_number", "drag": "drag_factor",
             "restitution": "restitution"}
"""Levers that are one key of the scene's raft section."""
FIELDS = ("tau_over_sigma", "tau_over_sigma_se", "slip", "slip_se", "torque_balance",
          "drift_z_max", "cpu_s", "cpu_s_per_strain")


def scene_copy(folder: Path, base: str, raft: dict) -> Path:
    """The built-in scene ``base`` with raft keys overridden, written to ``folder``."""
    from granular_raft.instrument.scenes.load import load_scene

    data = yaml.safe_load(load_scene(base).yaml_text)
    # a value equal to the scene's own is no override: the run is shared with other sweeps
    raft = {k: v for k, v in raft.items() if float(data["raft"].get(k, "nan")) != v}
    data["raft"].update(raft)
    tag = "-".join(f"{k}={v:g}" for k, v in sorted(raft.items())) or "as-built"
    data["name"] = f"{base}-{tag}"
    path = folder / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def flow_point(scene: Path, rate: float, sector: float, run: dict, out: Path) -> dict:
    """One rate of ``rheo sim flow-curve`` on ``scene`` (resumed from ``out``)."""
    command = ["rheo", "sim", "flow-curve", str(scene), "--rates", f"{rate:g}",
               "--sector", f"{sector:g}", "--seeds", str(run["seeds"]), "--strain",
               f"{run['strain']:g}", "--settle-strain", f"{run['settle_strain']:g}",
               "--blocks", str(run["blocks"]), "--workers", "2", "--out", str(out)]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    with h5py.File(out, "r") as f:
        g = f["flow_curve"]
        row = list(g["rate_gamma_m_t_c"][()]).index(rate)
        point = {k: float(g[k][row]) for k in FIELDS}
        point["n_mobile"] = int(next(iter(f["tasks"].values())).attrs["n_mobile"])
        point["dt_s"] = float(next(iter(f["tasks"].values())).attrs["dt_s"])
    return point


def compare(points: list[dict], reference: dict) -> None:
    """Difference of each point from the reference, in SEs and per cent (in place)."""
    for p in points:
        diff = p["tau_over_sigma"] - reference["tau_over_sigma"]
        se = math.hypot(p["tau_over_sigma_se"], reference["tau_over_sigma_se"])
        p["difference_sigma"] = diff / se if se > 0 else 0.0
        p["difference_percent"] = 100.0 * diff / reference["tau_over_sigma"]


def lever_keys(lever: str, value: float, tangential: bool) -> dict:
    """The raft keys one value of ``lever`` sets (none for rate and sector)."""
    if lever == "lubrication":
        keys: dict = {"lubrication_factor": value}
        if value > 0 and tangential:
            keys["lubrication_tangential"] = True
        return keys
    return {RAFT_KEYS[lever]: value} if lever in RAFT_KEYS else {}


def sweep(lever: str, values: list[float], reference_value: float, scene: str, rate: float,
          sector: float, run: dict, workdir: Path, keep: bool, tangential: bool = False) -> None:
    workdir.mkdir(parents=True, exist_ok=True)
    points = []
    for value in values:
        raft = lever_keys(lever, value, tangential)
        path = scene_copy(workdir, scene, raft)
        at_rate = value if lever == "rate" else rate
        at_sector = value if lever == "sector" else sector
        out = workdir / (f"{path.stem}-rate{at_rate:g}-sector{at_sector:g}-s{run['seeds']}"
                         f"-e{run['strain']:g}+{run['settle_strain']:g}.h5")
        click.echo(f"{lever} = {value:g}: {out.name}", err=True)
        point = flow_point(path, at_rate, at_sector, run, out)
        point[lever] = value
        points.append(point)
    reference = min(points, key=lambda p: abs(p[lever] - reference_value))
    compare(points, reference)
    click.echo(f"{lever:>10} {'disks':>6} {'dt (s)':>9} {'tau/sigma':>18} {'vs ref':>16} "
               f"{'slip':>14} {'CPU s/strain':>12}")
    for p in points:
        mark = " (ref)" if p is reference else ""
        click.echo(f"{p[lever]:>10.3g} {p['n_mobile']:>6d} {p['dt_s']:>9.3g} "
                   f"{p['tau_over_sigma']:>9.4f} +- {p['tau_over_sigma_se']:.4f} "
                   f"{p['difference_percent']:>+6.1f} % {p['difference_sigma']:>+5.1f} sig "
                   f"{p['slip']:>6.3f} +- {p['slip_se']:.3f} {p['cpu_s_per_strain']:>12.0f}"
                   f"{mark}")
    if keep:
        if lever == "lubrication":
            run = {**run, "lubrication_tangential": tangential}
        figures = {"lever": lever, "scene": scene, "reference_value": reference[lever],
                   "rate_gamma_m_t_c": rate, "sector_angle_rad": sector, **run,
                   "points": points}
        note = (f"{lever} swept alone on {scene}'s outer sector; tau/sigma from block means "
                f"({run['blocks']} blocks a seed, {run['seeds']} seeds pooled), difference to "
                f"the reference {lever} = {reference[lever]:g}.")
        click.echo(f"wrote {save_result(f'dem-lever-{lever}', figures, note)}", err=True)


def common(func):
    options = [
        click.option("--values", required=True, help="comma-separated values of the lever"),
        click.option("--scene", default="raft-dem-0.76", show_default=True),
        click.option("--rate", default=3e-3, show_default=True, help="gamma_m t_c"),
        click.option("--sector", default=0.15, show_default=True, help="rad"),
        click.option("--seeds", default=2, show_default=True),
        click.option("--strain", default=3.0, show_default=True),
        click.option("--settle-strain", default=1.0, show_default=True),
        click.option("--blocks", default=4, show_default=True),
        click.option("--workdir", type=click.Path(file_okay=False, path_type=Path),
                     default=DEFAULT_WORKDIR, show_default=True),
        click.option("--save/--no-save", "keep", default=False)]
    for option in reversed(options):
        func = option(func)
    return func


def _run(lever: str, reference_value, values: str, scene: str, rate: float, sector: float,
         seeds: int, strain: float, settle_strain: float, blocks: int, workdir: Path,
         keep: bool, tangential: bool = False) -> None:
    from granular_raft.instrument.scenes.load import load_scene

    numbers = [float(v) for v in values.split(",")]
    raft = yaml.safe_load(load_scene(scene).yaml_text)["raft"]
    # float(): PyYAML reads "1.0e4" (no sign in the exponent) as a string
    ref = float({"stiffness": raft.get("stiffness_number", 1e4), "rate": min(numbers),
                 "sector": raft["sector_angle_rad"], "drag": raft.get("drag_factor", 0.5),
                 "lubrication": raft.get("lubrication_factor", 0.0),
                 "restitution": raft.get("restitution", 0.6)}[lever]
                ) if reference_value is None else reference_value
    run = {"seeds": seeds, "strain": strain, "settle_strain": settle_strain, "blocks": blocks}
    sweep(lever, numbers, ref, scene, rate, sector, run, workdir, keep, tangential)


@click.group()
def main() -> None:
    """Levers of the fidelity ladder on the DEM flow curve."""


@main.command()
@common
def stiffness(**kw) -> None:
    """Contact stiffness number k_n / sigma (reference: the scene's)."""
    _run("stiffness", None, **kw)


@main.command()
@common
def rate(**kw) -> None:
    """gamma_m t_c (reference: the lowest given)."""
    _run("rate", None, **kw)


@main.command()
@common
def sector(**kw) -> None:
    """Sector angle in rad (reference: the scene's)."""
    _run("sector", None, **kw)


@main.command()
@common
def drag(**kw) -> None:
    """Translational drag factor (drag = factor * 3 pi eta d; reference: the scene's)."""
    _run("drag", None, **kw)


@main.command()
@common
def restitution(**kw) -> None:
    """Restitution of the contact dashpot (reference: the scene's)."""
    _run("restitution", None, **kw)


@main.command()
@common
@click.option("--normal-only", is_flag=True, help="the squeeze film alone (no tangential term)")
def lubrication(normal_only: bool, **kw) -> None:
    """Lubrication factor f, tangential term on unless --normal-only (reference: the scene's)."""
    _run("lubrication", None, tangential=not normal_only, **kw)


if __name__ == "__main__":
    main()
