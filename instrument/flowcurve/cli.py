"""``rheo sim flow-curve SCENE``: the DEM raft's own flow curve at face value.

One task per (rate, seed) on a pool of single-threaded workers; each finished task is stored
at once, a rerun with the same --out skips the finished ones (and recombines); Ctrl-C exits
130 keeping them. At the end the tasks in the file are combined per rate (combine.py) into
/flow_curve, printed, and plotted with --plot.
"""

from __future__ import annotations

import json
import math
import sys

import click

from granular_raft.instrument.flowcurve.options import checked_task_counts, task_length_options

EXIT_INTERRUPTED = 130
SUMMARY_METHOD = ("per task: settle strain discarded, measured samples cut into n equal "
                  "blocks; per rate: mean of the pooled block means of all seeds, SE = "
                  "std(pooled block means, ddof=1) / sqrt(number of blocks)")


def _float_list(text: str) -> str:
    return ",".join(f"{v:g}" for v in text)


@click.command("flow-curve")
@click.argument("scene")
@click.option("--rates", default="2e-4,5e-4,1e-3,3e-3", show_default=True,
              help="gamma_m t_c, comma-separated: gamma_m = R Omega / e the gap's mean shear "
                   "rate, t_c = d sqrt(rho d / sigma) the scene's capillary time (0.699 ms)")
@click.option("--seeds", type=int, default=2, show_default=True,
              help="seeds per rate: the scene's sector seed, +1, ... (walls and packing)")
@task_length_options(strain_default=4.0)
@click.option("--sector", "sector", type=float, default=None,
              help="sector angle (rad) instead of the scene's (fewer disks, cheaper)")
@click.option("--gap", type=click.Choice(["outer", "inner"]), default="outer",
              show_default=True, help="which gap's sector of the scene")
@click.option("--samples-per-strain", type=int, default=50, show_default=True,
              help="measurement chunks per strain unit")
@click.option("--bins", type=int, default=16, show_default=True,
              help="bins of s across the gap for the velocity profile")
@click.option("--surface-flow", type=click.Choice(["couette", "rest"]), default="couette",
              show_default=True, help="liquid surface velocity the drag acts towards")
@click.option("--out", "out", type=click.Path(dir_okay=False), default=None,
              help="HDF5 file (default flow-curve-SCENE.h5); an existing one is resumed")
@click.option("--workers", type=int, default=2, show_default=True,
              help="processes, one single-threaded task each")
@click.option("--plot", "plot", type=click.Path(dir_okay=False), default=None,
              help="write the figure (tau/sigma vs gamma_m t_c with the Bingham law, v(s))")
@click.option("--no-run", is_flag=True,
              help="run nothing: combine, print and plot what the file holds")
def sim_flow_curve(scene: str, rates: str, seeds: int, strain: float, settle_strain: float,
                   blocks: int, sector: float | None, gap: str, samples_per_strain: int,
                   bins: int, surface_flow: str, out: str | None, workers: int,
                   plot: str | None, no_run: bool) -> None:
    """Shear SCENE's DEM sector alone at fixed wall speeds: steady stress, profile and slip
    per rate, with block-average standard errors (docs/dem.md, "Flow curve")."""
    from granular_raft.instrument.flowcurve import spec as S
    from granular_raft.instrument.flowcurve.store import FlowCurveFile, FlowCurveFileError
    from granular_raft.instrument.rafts.dem.packing import PackingError
    from granular_raft.instrument.rafts.dem.scene_io import load_dem_scene
    from granular_raft.instrument.validation import ConfigError

    rate_list = checked_task_counts(rates, seeds, blocks, workers)
    try:
        cfg, base_seed, name = load_dem_scene(scene, gap)
        cfg = S.sector_config(cfg, sector)
        spec = S.FlowCurveSpec(scene=name, gap=cfg.gap, sector_angle_rad=cfg.sector_angle_rad,
                               strain=strain, settle_strain=settle_strain,
                               samples_per_strain=samples_per_strain, bins=bins,
                               surface_flow=surface_flow)
        S.check_spec(spec)
        if S.measured_samples(spec) < blocks:
            raise ValueError(f"--strain {strain:g} gives {S.measured_samples(spec)} samples: "
                             f"fewer than --blocks {blocks}")
    except (ConfigError, ValueError) as err:
        raise click.ClickException(str(err)) from err
    path = out or f"flow-curve-{name}.h5"
    command = (f"rheo sim flow-curve {scene} --rates {_float_list(rate_list)} --seeds {seeds} "
               f"--strain {strain:g} --settle-strain {settle_strain:g} --blocks {blocks} "
               f"--sector {cfg.sector_angle_rad:g} --gap {cfg.gap} --samples-per-strain "
               f"{samples_per_strain} --bins {bins} --surface-flow {surface_flow} --out "
               f"{path} --workers {workers}" + (f" --plot {plot}" if plot else "")
               + (" --no-run" if no_run else ""))
    store = FlowCurveFile(path)
    attrs = flow_curve_attrs(cfg, name)
    try:
        if no_run:
            if not store.path.exists():
                raise FlowCurveFileError(f"{path} does not exist (--no-run reads a file)")
            store.check(spec, cfg)
        else:
            finished = set(store.open_or_create(spec, cfg, attrs, command))
            tasks = [S.Task(r, base_seed + k) for r in rate_list for k in range(seeds)]
            todo = [t for t in tasks if t.name not in finished]
            click.echo(f"{path}: {len(tasks) - len(todo)} of {len(tasks)} tasks stored, "
                       f"{len(todo)} to run on {min(workers, max(1, len(todo)))} "
                       "worker(s)", err=True)
            failed = _run(cfg, spec, todo, workers, store)
            if failed:
                for task, err in failed:
                    click.echo(f"task {task.name} failed: {err}", err=True)
    except FlowCurveFileError as err:
        raise click.ClickException(str(err)) from err
    except (ConfigError, PackingError) as err:
        raise click.ClickException(str(err)) from err
    except KeyboardInterrupt:
        kept = len(store.read_tasks()) if store.path.exists() else 0
        stopped = click.ClickException(f"interrupted; {kept} finished task(s) kept in {path} "
                                       "(rerun the same command to go on)")
        stopped.exit_code = EXIT_INTERRUPTED
        raise stopped from None
    summary = summarise_store(store, blocks, attrs, plot, name)
    if summary is not None:
        _print(summary)
    if not no_run and failed:
        raise click.ClickException(f"{len(failed)} task(s) failed (above); the others are "
                                   f"stored in {path}")


def flow_curve_attrs(cfg, name: str) -> dict:
    """The root attributes of a flow-curve file of sector ``cfg`` of scene ``name``: scales,
    radii and the paper's law at its phi (also used by ``rheo calibrate``)."""
    from granular_raft.instrument.flowcurve import spec as S
    from granular_raft.instrument.flowcurve.law import bingham_law

    law = bingham_law(cfg.surface_fraction)
    return {"scene": name, "gap": cfg.gap, "sigma_n_m": cfg.sigma_n_m,
            "capillary_time_s": S.capillary_time_s(cfg),
            "moving_wall_radius_m": S.moving_wall_radius_m(cfg),
            "fixed_wall_radius_m": S.fixed_wall_radius_m(cfg), "gap_m": cfg.gap_width_m,
            "surface_fraction_nominal": cfg.surface_fraction,
            "law_yield_over_sigma": law.yield_over_sigma,
            "law_viscosity_over_sigma_t_c": law.viscosity_over_sigma_tc,
            "law_source": law.source}


def _run(cfg, spec, todo, workers, store) -> list:
    from tqdm import tqdm

    from granular_raft.instrument.flowcurve.pool import run_tasks, task_work

    failed: list = []
    if not todo:
        return failed
    # the bar counts work (strain / rate), so that its remaining time means time
    total = math.fsum(task_work(spec.settle_strain + spec.strain, t) for t in todo)
    with tqdm(total=total * (1 + 1e-9), file=sys.stderr, desc="flow curve",
              bar_format="{desc}: {percentage:3.0f}%|{bar}| of the DEM work, "
                         f"{len(todo)} tasks " "[{elapsed}<{remaining}{postfix}]") as bar:
        def done(res) -> None:
            store.store_task(res)
            bar.set_postfix_str(f"stored {res.task.name}, "
                                f"{res.attrs['cpu_s_per_strain']:.0f} cpu_s/strain")

        run_tasks(cfg, spec, todo, workers, done, lambda t, e: failed.append((t, e)),
                  lambda strain: bar.update(min(strain, bar.total - bar.n)))
    return failed


def summarise_store(store, blocks: int, attrs: dict, plot: str | None, name: str):
    """Combine a flow-curve file's finished tasks into its summary (None without any), and
    plot it if asked (also used by ``rheo calibrate``)."""
    from granular_raft.instrument.flowcurve.combine import summarise
    from granular_raft.instrument.flowcurve.law import BinghamLaw
    from granular_raft.instrument.flowcurve.plot import plot_flow_curve

    results = store.read_tasks()
    if not results:
        click.echo("no finished task in the file: nothing to combine", err=True)
        return None
    usable = [r for r in results if r.series["strain"].size - r.attrs["settle_samples"]
              >= blocks]
    summary = summarise(usable, blocks, attrs["moving_wall_radius_m"],
                        attrs["fixed_wall_radius_m"], attrs["sigma_n_m"],
                        attrs["capillary_time_s"])
    meta = {"n_blocks_per_task": blocks, "method": SUMMARY_METHOD,
            "cpu_s_total": float(summary["cpu_s"].sum()),
            "tasks": json.dumps([r.task.name for r in usable])}
    store.write_summary(summary, meta)
    if plot:
        law = BinghamLaw(attrs["surface_fraction_nominal"], attrs["law_yield_over_sigma"],
                         attrs["law_viscosity_over_sigma_t_c"], attrs["law_source"])
        first = usable[0].attrs
        plot_flow_curve(summary, law, f"{name}: {first['n_mobile']} disks, sector "
                        f"{first['sector_angle_rad']:.3g} rad, phi "
                        f"{first['surface_fraction']:.3f}; seeds per rate "
                        f"{','.join(str(int(n)) for n in summary['n_seeds'])}", plot)
        click.echo(f"wrote {plot}", err=True)
    return summary


def _print(summary) -> None:
    from granular_raft.instrument.flowcurve.stats import DRIFT_Z_LIMIT

    click.echo("gamma_m_t_c  seeds blocks  tau/sigma      SE         tau (N/m)   slip    SE"
               "      T_f/-T  drift_z  mser_strain  cpu_s/strain")
    for i, rate in enumerate(summary["rate_gamma_m_t_c"]):
        click.echo(f"{rate:<11.3g}  {summary['n_seeds'][i]:5d} {summary['n_blocks'][i]:6.0f}  "
                   f"{summary['tau_over_sigma'][i]:<13.5g}  {summary['tau_over_sigma_se'][i]:<9.2g}"
                   f"  {summary['tau_n_m'][i]:<10.4g}  {summary['slip'][i]:<6.3f}  "
                   f"{summary['slip_se'][i]:<6.2g}  {summary['torque_balance'][i]:<6.3f}  "
                   f"{summary['drift_z_max'][i]:<7.2f}  {summary['mser_strain_max'][i]:<11.3g}  "
                   f"{summary['cpu_s_per_strain'][i]:.4g}")
        if summary["mser_strain_max"][i] > summary["settle_strain"][i] + 1e-9:
            click.echo(f"  note: at {rate:.3g} the torque settles (MSER) at strain "
                       f"{summary['mser_strain_max'][i]:.3g}, after the settle strain "
                       f"{summary['settle_strain'][i]:.3g}: raise --settle-strain", err=True)
        if summary["drift_z_max"][i] > DRIFT_Z_LIMIT:
            click.echo(f"  note: at {rate:.3g} the block means drift (|z| = "
                       f"{summary['drift_z_max'][i]:.2f} > {DRIFT_Z_LIMIT}): not steady",
                       err=True)
    if not math.isfinite(float(summary["cpu_s"].sum())):
        return
    click.echo(f"CPU time of the stored tasks: {summary['cpu_s'].sum():.0f} s")
