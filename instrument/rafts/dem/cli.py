"""Click commands ``rheo sim dem`` (run the engine alone to HDF5) and ``rheo bench dem``."""

from __future__ import annotations

import json
import math
import sys

import click

from granular_raft.instrument.validation import ConfigError

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C, as every ``rheo`` command (128 + SIGINT)."""


def _set_threads(threads: int) -> None:
    """numba's thread count for this process, or a usage error naming the range."""
    import numba

    limit = numba.config.NUMBA_NUM_THREADS
    if not 1 <= threads <= limit:
        raise click.BadParameter(f"{threads} is not in 1 to {limit} (numba's thread limit "
                                 "on this machine, NUMBA_NUM_THREADS)",
                                 param_hint="'--threads'")
    numba.set_num_threads(threads)


@click.command("dem")
@click.argument("scene")
@click.option("--time", "time_s", type=float, required=True, help="simulated time (s)")
@click.option("--wall-speed", "wall_speed", type=float, required=True,
              help="angular velocity of the measuring cylinder's wall (rad/s)")
@click.option("--out", "out", type=click.Path(dir_okay=False), required=True,
              help="HDF5 file to write")
@click.option("--snapshots", type=int, default=20, show_default=True,
              help="particle snapshots written, evenly spaced (plus the initial state)")
@click.option("--samples", type=int, default=2000, show_default=True,
              help="time-series samples over the run")
@click.option("--surface-flow", type=click.Choice(["couette", "rest"]), default="couette",
              show_default=True,
              help="liquid surface velocity for the drag: linear between the walls, or at rest")
@click.option("--threads", type=int, default=1, show_default=True,
              help="threads stepping the raft, 1 to numba's limit (this machine's cores)")
@click.option("--seed", type=int, default=None, help="override the scene's seed")
def sim_dem(scene: str, time_s: float, wall_speed: float, out: str, snapshots: int,
            samples: int, surface_flow: str, threads: int, seed: int | None) -> None:
    """Run the DEM raft of SCENE alone for --time seconds and write snapshots and series."""
    from tqdm import tqdm

    from granular_raft.instrument.rafts.dem.bench import couette_flow
    from granular_raft.instrument.rafts.dem.engine import DemInstabilityError, DemRaft
    from granular_raft.instrument.rafts.dem.output import RunWriter
    from granular_raft.instrument.rafts.dem.packing import PackingError
    from granular_raft.instrument.rafts.dem.scene_io import load_dem_scene

    if not (time_s > 0 and math.isfinite(time_s)):
        raise click.BadParameter("must be a positive time in s", param_hint="--time")
    if not math.isfinite(wall_speed):
        raise click.BadParameter("must be finite (rad/s)", param_hint="--wall-speed")
    _set_threads(threads)
    try:
        cfg, scene_seed, name = load_dem_scene(scene)
        run_seed = scene_seed if seed is None else seed
        click.echo(f"packing {name} (seed {run_seed}) ...", err=True)
        raft = DemRaft.from_config(cfg, run_seed)
    except (ConfigError, PackingError, ValueError) as err:
        raise click.ClickException(str(err)) from err
    flow = couette_flow(cfg, wall_speed) if surface_flow == "couette" else None
    total = max(1, math.ceil(time_s / raft.dt_s))
    snap_every = max(1, math.ceil(total / max(1, snapshots)))
    sample_every = max(1, total // max(1, samples))
    chunk = max(1, min(snap_every, 20000))
    meta = {"scene": name, "seed": run_seed, "wall_speed_rad_s": wall_speed,
            "surface_flow": surface_flow, "time_requested_s": time_s}
    writer = RunWriter(out, raft, meta)
    writer.snapshot(raft.state())
    done = 0
    try:
        with tqdm(total=total, unit="step", file=sys.stderr, desc="dem") as bar:
            while done < total:
                n = min(chunk, total - done, snap_every - done % snap_every)
                res = raft.run(n, raft.dt_s, wall_speed, flow, sample_every=sample_every)
                writer.series(res.samples)
                done += n
                if done % snap_every == 0 or done == total:
                    writer.snapshot(raft.state())
                bar.update(n)
                bar.set_postfix(torque=f"{res.wall_torque_n_m:.3g}",
                                overlap=f"{res.max_overlap_frac:.2g}")
    except KeyboardInterrupt:
        writer.abandon()
        stopped = click.ClickException(f"interrupted after {done} of {total} steps; "
                                       "no output written")
        stopped.exit_code = EXIT_INTERRUPTED
        raise stopped from None
    except DemInstabilityError as err:
        writer.abandon()
        raise click.ClickException(f"{err}; no output written") from err
    writer.finish()
    click.echo(f"wrote {out}: {raft.n_mobile} disks, phi {raft.surface_fraction():.4f}, "
               f"{done} steps of {raft.dt_s:.4g} s", err=True)


@click.command("dem")
@click.option("--particles", type=int, default=2000, show_default=True)
@click.option("--phi", type=float, default=0.75, show_default=True)
@click.option("--steps", type=int, default=20000, show_default=True)
@click.option("--threads", type=int, default=1, show_default=True,
              help="threads stepping the raft, 1 to numba's limit (this machine's cores)")
@click.option("--cohesion", is_flag=True, help="switch the capillary attraction on")
@click.option("--rolling", is_flag=True, help="switch rolling resistance on (mu_r = 0.1)")
@click.option("--lubrication", type=click.FloatRange(0.0, 2.0), default=0.0, show_default=True,
              help="lubrication_factor of the scene (0: off; 0.5: half-immersed spheres)")
@click.option("--settle-steps", type=int, default=2000, show_default=True,
              help="steps run after packing before timing (the sheared raft builds contacts "
                   "over ~10 ms: 75,000 steps give the steady cost)")
@click.option("--curve", type=str, default=None,
              help="comma-separated particle counts: print the rate for each (cost vs N)")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
def bench_dem(particles: int, phi: float, steps: int, threads: int, cohesion: bool,
              rolling: bool, lubrication: float, settle_steps: int, curve: str | None,
              as_json: bool) -> None:
    """Benchmark the DEM engine on the benchmark scene (prints figures, asserts nothing)."""
    from granular_raft.instrument.rafts.dem.bench import run_bench
    from granular_raft.instrument.rafts.dem.packing import PackingError

    _set_threads(threads)

    try:
        result = run_bench(particles, phi, steps, threads, cohesion, rolling,
                           settle_steps=settle_steps, lubrication=lubrication)
        if curve:
            points = []
            for n in (int(v) for v in curve.split(",") if v.strip()):
                r = run_bench(n, phi, steps, threads, cohesion, rolling,
                              settle_steps=settle_steps, lubrication=lubrication)
                points.append({k: r[k] for k in ("particles", "particle_steps_per_s",
                                                  "us_per_step", "max_overlap_frac",
                                                  "peak_rss_mb", "gap_m", "sector_angle_rad",
                                                  "load_average_1min")})
            result["curve"] = points
    except (ConfigError, PackingError, ValueError) as err:
        raise click.ClickException(str(err)) from err
    if as_json:
        click.echo(json.dumps(result))
        return
    for key, value in result.items():
        if key != "curve":
            click.echo(f"{key:24s} {value}")
    for p in result.get("curve", []):
        click.echo(f"N = {p['particles']:7d}: {p['particle_steps_per_s']:.3g} particle-steps/s "
                   f"({p['us_per_step']:.1f} us/step)")
