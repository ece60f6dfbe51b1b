"""``rheo calibrate SCENE``: measure the calibration table of a DEM scene's two sectors.

Tasks (gap, rate, seed) run on dask (run.py); each finished one is stored at once in its
gap's working file, ``cache_dir()/<key>-<gap>.h5`` (a flow-curve file), so that a rerun of a
killed calibration skips what is stored. At the end each gap's tasks are combined
(flowcurve.combine) and the table is written to ``cache_dir()/<key>.json`` or, with --ship,
to the package's shipped tables (docs/calibrate.md).
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import click

from granular_raft.instrument.flowcurve.options import checked_task_counts, task_length_options

EXIT_INTERRUPTED = 130
DEFAULT_RATES = "3e-3,1e-2,3e-2"


def _g(value: float) -> str:
    return f"{value:.12g}"


def _command_line(scene: str, rates, seeds: int, strain: float, settle: float, blocks: int,
                  sector: float, workers: int, scheduler: str | None, ship: bool,
                  force: bool, adopt: Sequence[str] = ()) -> str:
    return (f"rheo calibrate {scene} --rates {','.join(_g(r) for r in rates)} --seeds {seeds} "
            f"--strain {_g(strain)} --settle-strain {_g(settle)} --blocks {blocks} "
            f"--sector {_g(sector)}"
            + (f" --scheduler {scheduler}" if scheduler else f" --workers {workers}")
            + "".join(f" --adopt {path}" for path in adopt)
            + (" --ship" if ship else "") + (" --force" if force else ""))


@click.command("calibrate")
@click.argument("scene")
@click.option("--rates", default=DEFAULT_RATES, show_default=True,
              help="gamma_m t_c, comma-separated (as rheo sim flow-curve: gamma_m = R Omega / e, "
                   "t_c = d sqrt(rho d / sigma))")
@click.option("--seeds", type=int, default=2, show_default=True,
              help="seeds per gap and rate: the gap's sector seed, +1, ...")
@task_length_options(strain_default=3.0)
@click.option("--sector", type=float, default=0.15, show_default=True,
              help="outer sector angle (rad); the inner one is scaled by the same factor "
                   "from the scene's angles")
@click.option("--workers", type=int, default=2, show_default=True,
              help="processes of the local dask cluster, one single-threaded task each")
@click.option("--scheduler", default=None,
              help="address of a running dask scheduler (tcp://HOST:8786) to use instead of "
                   "a local cluster")
@click.option("--ship", is_flag=True,
              help="write the table into the package's shipped tables, not this machine's cache")
@click.option("--adopt", "adopt", multiple=True, type=click.Path(exists=True, dir_okay=False),
              help="a flow-curve file (rheo sim flow-curve) of this scene's sector with the "
                   "calibration's settings: its tasks count as measured (repeatable)")
@click.option("--force", is_flag=True,
              help="measure even if the table covers the settings, and replace working files "
                   "of other settings")
def calibrate(scene: str, rates: str, seeds: int, strain: float, settle_strain: float,
              blocks: int, sector: float, workers: int, scheduler: str | None, ship: bool,
              force: bool, adopt: tuple[str, ...]) -> None:
    """Measure the calibration table of SCENE's DEM sectors (both gaps' flow curves) on dask.

    Rates are gamma_m t_c; each (gap, rate, seed) is one task; stored tasks are skipped, so
    rerunning a killed calibration resumes it (docs/calibrate.md).
    """
    from granular_raft.instrument.calibrate import plan as P
    from granular_raft.instrument.rafts.calibrated.table import (
        SHIPPED,
        TableError,
        cache_dir,
        read_table,
    )
    from granular_raft.instrument.validation import ConfigError

    rate_list = checked_task_counts(rates, seeds, blocks, workers)
    try:
        plan = P.make_plan(P.load_sectors(scene), sector, strain, settle_strain, blocks)
    except FileNotFoundError as err:
        raise click.BadParameter(str(err), param_hint="SCENE") from None
    except ConfigError as err:
        raise click.BadParameter(str(err), param_hint="SCENE") from None
    except P.PlanError as err:
        raise click.BadParameter(str(err), param_hint=err.param) from None
    target = (SHIPPED if ship else cache_dir()) / f"{plan.key}.json"
    kept = None
    if target.exists() and not force:
        try:
            old = read_table(target)
        except TableError as err:
            click.echo(f"{err}: it will be replaced", err=True)
        else:
            reason = P.shortfall(old, plan, rate_list, seeds)
            if reason is None:
                _print_table(old)
                click.echo(f"{target} already covers these settings (--force measures again)")
                return
            if P.other_settings(old, plan) is None:
                kept = old  # same settings: its points stand, only what it lacks is run
                click.echo(f"{target} does not cover these settings ({reason}): measuring "
                           "what it lacks and keeping its points", err=True)
            else:
                click.echo(f"{target} does not cover these settings ({reason}): measuring, "
                           "it will be replaced", err=True)
    command = _command_line(scene, rate_list, seeds, strain, settle_strain, blocks,
                            plan.cfgs["outer"].sector_angle_rad, workers, scheduler, ship,
                            force, adopt)
    try:
        stores, failed = _measure(plan, rate_list, seeds, workers, scheduler, force, command,
                                  kept, adopt)
        if failed:
            for name, err in failed:
                click.echo(f"task {name} failed: {err}", err=True)
            raise click.ClickException(f"{len(failed)} task(s) failed (above); the others are "
                                       f"stored in {cache_dir()}; no table written")
        table = _table(plan, stores, kept)
    except KeyboardInterrupt:
        kept = sum(len(_task_names(p)) for p in _working_paths(plan))
        stopped = click.ClickException(f"interrupted; {kept} finished task(s) kept in "
                                       f"{cache_dir()} (rerun the same command to resume)")
        stopped.exit_code = EXIT_INTERRUPTED
        raise stopped from None
    _check_and_write(table, target)
    _print_table(table)
    click.echo(f"wrote {target}")


def _working_paths(plan) -> list[Path]:
    from granular_raft.instrument.rafts.calibrated.table import GAPS, cache_dir

    return [cache_dir() / f"{plan.key}-{gap}.h5" for gap in GAPS]


def _task_names(path: Path) -> list[str]:
    import h5py

    if not path.exists():
        return []
    with h5py.File(path, "r") as f:
        return sorted(f["tasks"].keys()) if "tasks" in f else []


def _open_working(plan, force: bool, command: str) -> tuple[dict, dict]:
    """The working file of each gap (created, checked, or replaced with --force) and the
    names of its stored tasks."""
    from granular_raft.instrument.flowcurve.cli import flow_curve_attrs
    from granular_raft.instrument.flowcurve.store import FlowCurveFile, FlowCurveFileError
    from granular_raft.instrument.rafts.calibrated.table import GAPS

    stores, stored = {}, {}
    for gap, path in zip(GAPS, _working_paths(plan), strict=True):
        path.parent.mkdir(parents=True, exist_ok=True)
        store = FlowCurveFile(path)
        cfg, spec = plan.cfgs[gap], plan.specs[gap]
        if path.exists():
            try:
                store.check(spec, cfg)
            except FlowCurveFileError as err:
                if not force:
                    why = re.split(r": rerun|; give another", str(err))[0]
                    raise click.ClickException(
                        f"working file: {why}; rerun with its settings, or add --force to "
                        "discard its tasks and start again") from None
                click.echo(f"{path}: other settings, discarded (--force)", err=True)
                path.unlink()
        stored[gap] = set(store.open_or_create(spec, cfg, flow_curve_attrs(cfg, plan.scene),
                                               command))
        stores[gap] = store
    return stores, stored


def _adopt(plan, stores: dict, stored: dict, paths: Sequence[str]) -> None:
    """Copy into the working files the tasks of flow-curve files (``rheo sim flow-curve``)
    that measured what the plan asks: the same sector physics, sampling and seeds."""
    from granular_raft.instrument.flowcurve.store import FlowCurveFile, FlowCurveFileError
    from granular_raft.instrument.rafts.calibrated.table import GAPS

    for path in paths:
        source = FlowCurveFile(Path(path))
        try:
            gap = json.loads(source.attrs()["spec_json"])["gap"]
        except (OSError, KeyError, ValueError, TypeError) as err:
            raise click.BadParameter(f"{path}: not a flow-curve file ({err})",
                                     param_hint="--adopt") from None
        if gap not in GAPS:
            raise click.BadParameter(f"{path}: its gap is {gap!r}; allowed: "
                                     f"{', '.join(GAPS)}", param_hint="--adopt")
        try:
            source.check(plan.specs[gap], plan.cfgs[gap], ignore=("scene",))
        except FlowCurveFileError as err:
            why = re.split(r": rerun|; give another", str(err))[0]
            raise click.BadParameter(f"{why}: not this calibration's {gap} sector and "
                                     "settings", param_hint="--adopt") from None
        # seeds below the gap's first are not the plan's (its seeds count up from it)
        taken = [r for r in source.read_tasks() if r.task.name not in stored[gap]
                 and r.task.seed >= plan.base_seeds[gap]]
        for res in taken:
            stores[gap].store_task(res)
            stored[gap].add(res.task.name)
        click.echo(f"{path}: {len(taken)} task(s) adopted into the {gap} gap's working file",
                   err=True)


def _measure(plan, rates, seeds: int, workers: int, scheduler: str | None, force: bool,
             command: str, kept=None, adopt: Sequence[str] = ()) -> tuple[dict, list]:
    """Run the tasks neither stored nor held by ``kept`` (an earlier table of the same
    settings); returns the working files and the failed tasks."""
    from tqdm import tqdm

    from granular_raft.instrument import jit_cache
    from granular_raft.instrument.calibrate import plan as P
    from granular_raft.instrument.calibrate.run import (
        Job,
        SchedulerUnreachable,
        dask_client,
        run_jobs,
    )
    from granular_raft.instrument.flowcurve.store import FlowCurveFileError
    from granular_raft.instrument.rafts.calibrated.table import cache_dir

    try:
        stores, stored = _open_working(plan, force, command)
    except FlowCurveFileError as err:
        raise click.ClickException(str(err)) from err
    _adopt(plan, stores, stored, adopt)
    wanted = [(g, t) for g, t in plan.tasks(rates, seeds)
              if kept is None or not P.covers(kept, g, t.rate, seeds)]
    jobs = [Job(g, plan.cfgs[g], plan.specs[g], t) for g, t in wanted
            if t.name not in stored[g]]
    where = f"scheduler {scheduler}" if scheduler else f"{workers} local worker(s)"
    click.echo(f"{cache_dir()}: {len(wanted) - len(jobs)} of {len(wanted)} tasks stored, "
               f"{len(jobs)} to run on {where}", err=True)
    failed: list = []
    if not jobs:
        return stores, failed
    jit_cache.refresh()  # before any worker loads numba's cache
    # the bar counts work (strain x disks / rate, Job.cost), so its remaining time means time
    total = math.fsum(j.cost for j in jobs) * (1 + 1e-9)  # sums of the steps stay below
    bar_format = ("{desc}: {percentage:3.0f}%|{bar}| of the DEM work, " + f"{len(jobs)} tasks "
                  "[{elapsed}<{remaining}{postfix}]")
    try:
        with dask_client(workers, scheduler) as client, \
                tqdm(total=total, file=sys.stderr, desc="calibrate",
                     bar_format=bar_format) as bar:
            def done(job, res) -> None:
                stores[job.gap].store_task(res)
                bar.set_postfix_str(f"stored {job.name}, "
                                    f"{res.attrs['cpu_s_per_strain']:.0f} cpu_s/strain")

            run_jobs(client, jobs, done, lambda job, err: failed.append((job.name, err)),
                     lambda work: bar.update(min(work, bar.total - bar.n)))
    except SchedulerUnreachable as err:
        raise click.ClickException(f"--scheduler: {err}") from None
    return stores, failed


def _table(plan, stores, kept=None):
    """Combine each gap's stored tasks and build the table (with ``kept``'s points at the
    rates the working files lack)."""
    from granular_raft.instrument.calibrate import plan as P
    from granular_raft.instrument.flowcurve.cli import flow_curve_attrs, summarise_store
    from granular_raft.instrument.rafts.calibrated.table import GAPS

    summaries, disks, commands = {}, {}, []
    for gap in GAPS:
        store = stores[gap]
        results = store.read_tasks()
        if not results:  # every point of this gap is kept's
            summaries[gap] = None
            disks[gap] = int(kept.run["n_disks"][gap])
            continue
        disks[gap] = int(results[0].attrs["n_mobile"])
        summary = summarise_store(store, plan.blocks, flow_curve_attrs(plan.cfgs[gap], plan.scene),
                             None, plan.scene)
        summaries[gap] = summary
        commands.append(json.loads(store.attrs()["commands_json"]))
    return P.build_table(plan, summaries, disks, P.merge_commands(commands), kept)


def _check_and_write(table, target: Path) -> None:
    from granular_raft.instrument.rafts.calibrated.table import (
        TableError,
        table_from_json,
        write_table,
    )

    try:
        table_from_json(table.to_json(), str(target))
    except TableError as err:  # e.g. a slip of nan: no disk ever touched the moving wall
        raise click.ClickException(f"the table cannot be written: {err}") from None
    write_table(table, target)


def _print_table(table) -> None:
    click.echo(f"{table.scene}: key {table.key}, sigma {table.sigma_n_m:g} N/m, t_c "
               f"{table.capillary_time_s:.4g} s, disks "
               + ", ".join(f"{g} {n}" for g, n in table.run.get("n_disks", {}).items()))
    click.echo("gap    gamma_m_t_c  seeds  tau/sigma    +- SE      slip     +- SE     cpu_s")
    for gap, curve in table.gaps.items():
        for p in curve.points:
            click.echo(f"{gap:<6} {p.rate_gamma_m_t_c:<11.4g}  {p.n_seeds:5d}  "
                       f"{p.tau_n_m / table.sigma_n_m:<11.5g}  "
                       f"{p.tau_n_m_se / table.sigma_n_m:<9.2g}  {p.slip:<7.4f}  "
                       f"{p.slip_se:<8.2g}  {p.cpu_s:.4g}")
