"""The DEM raft on the rheometer at face value: speed, load time, splitting error, face value.

Prints figures and, with --save, writes one JSON file per measurement to benchmarks/results/
(command, date, machine, figures). Asserts nothing. Subcommands::

    python benchmarks/dem_rheometer.py speed [--scene raft-dem-0.75] [--seconds 0.02]
    python benchmarks/dem_rheometer.py load [--scene raft-dem-0.75]
    python benchmarks/dem_rheometer.py splitting --speed 2 [--strain 4] [--sector 0.3]
    python benchmarks/dem_rheometer.py face-value --speeds 1,3 [--strain 4] [--sector 0.3]
    python benchmarks/dem_rheometer.py css --torques 0.5e-6,8e-6 [--seconds 0.3]

speed: instrument seconds per wall second in lock-step with the two sectors side by side (two
threads) and one after the other (one thread), and the cost of one coupling period split into
DEM, liquid and rotor. load: the scene's load time with an empty packing cache, then with the
packings cached. splitting: the steady torque in CSR at a coupling period of 2 ms and of 1 ms,
block averages. face-value: the instrument's steady torque in CSR against the two sectors run
alone at the same wall speed (``rheo sim dem``'s engine and packing) plus the blank's torque
over the same window of the same CSR start (the liquid spins up over ~10 s, far longer than a
DEM run: the blank's steady torque is printed beside it, not compared).
css: torque steps from rest in CSS, the rotor's speed and angle against time (creep and stop
below the raft's yield, flow above it).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import click
import numpy as np
import yaml
from results_io import save_result

from granular_raft.instrument.fidelity.csr import (  # the audit's own measurement
    AVERAGING_PERIOD_S,
    block_mean,
    steady_csr,
)
from granular_raft.instrument.fidelity.css import css_from_rest


def save(name: str, command: str, figures: dict, note: str = "") -> None:
    click.echo(f"wrote {save_result(name, figures, note, command)}")


def scene_file(folder: Path, base: str, **raft: float) -> Path:
    """A copy of a built-in DEM scene with raft keys overridden."""
    from granular_raft.instrument.scenes.load import load_scene

    data = yaml.safe_load(load_scene(base).yaml_text)
    data["raft"].update(raft)
    data["name"] = f"{base}-bench"
    path = folder / f"{base}-{abs(hash(tuple(sorted(raft.items()))))}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


@click.group()
def main() -> None:
    """DEM raft on the rheometer: figures."""
    from granular_raft.instrument import jit_cache

    jit_cache.refresh()


@main.command()
@click.option("--scene", default="raft-dem-0.75", show_default=True)
@click.option("--seconds", default=0.02, show_default=True, help="sim time timed per mode")
@click.option("--save/--no-save", "keep", default=False)
def speed(scene: str, seconds: float, keep: bool) -> None:
    """Instrument s per wall s, two threads and one, and the split of a coupling period."""
    from granular_raft.instrument.emulator import Emulator

    emu = Emulator(scene)
    rheo = emu.rheometer
    rheo.set_mode("CSR")
    rheo.set_motor(True)
    rheo.set_speed_setpoint(0.5)
    emu.process(0.01)  # compile and start the flow
    raft = emu.raft
    spent = {"dem": 0.0}
    real = raft.exchange

    def timed(*args):
        start = time.perf_counter()
        try:
            return real(*args)
        finally:
            spent["dem"] += time.perf_counter() - start

    raft.exchange = timed
    figures = {"scene": scene, "disks": raft.particle_count,
               "coupling_period_s": raft.coupling_period_s}
    for label, parallel in (("two_threads", True), ("one_thread", False)):
        raft.parallel = parallel
        spent["dem"] = 0.0
        start = time.perf_counter()
        emu.process(seconds)
        wall = time.perf_counter() - start
        figures[f"{label}_instrument_s_per_wall_s"] = seconds / wall
        figures[f"{label}_dem_share"] = spent["dem"] / wall
        click.echo(f"{label}: {seconds / wall:.3g} instrument s per wall s "
                   f"({wall / seconds * raft.coupling_period_s:.3g} s wall per coupling "
                   f"period; DEM {100 * spent['dem'] / wall:.1f} %)")
    # the rest of a period: rotor and liquid with the raft's exchange held (no DEM)
    raft.exchange = lambda *args: raft_last
    from granular_raft.instrument.rafts.base import RaftCoupling

    raft_last = RaftCoupling(torque_n_m=sum(raft.sector_torques_n_m.values()))
    start = time.perf_counter()
    emu.process(1.0)
    rotor_liquid = (time.perf_counter() - start) / (1.0 / raft.coupling_period_s)
    blank = Emulator("blank")
    blank.rheometer.set_mode("CSR")
    blank.rheometer.set_motor(True)
    blank.process(0.1)
    start = time.perf_counter()
    blank.process(1.0)
    rotor = (time.perf_counter() - start) / (1.0 / raft.coupling_period_s)
    per_period_dem = figures["two_threads_dem_share"] * raft.coupling_period_s / figures[
        "two_threads_instrument_s_per_wall_s"]
    figures.update(per_period_dem_s=per_period_dem, per_period_rotor_s=rotor,
                   per_period_liquid_s=max(0.0, rotor_liquid - rotor))
    click.echo(f"one coupling period ({raft.coupling_period_s * 1e3:g} ms of sim time): DEM "
               f"{per_period_dem:.3g} s, liquid under the raft {rotor_liquid - rotor:.2e} s, "
               f"rotor and clean-liquid loop {rotor:.2e} s of wall time")
    if keep:
        save("dem-rheometer-speed", f"python benchmarks/dem_rheometer.py speed --scene {scene}"
             f" --seconds {seconds}", figures)


@main.command()
@click.option("--scene", default="raft-dem-0.75", show_default=True)
@click.option("--save/--no-save", "keep", default=False)
def load(scene: str, keep: bool) -> None:
    """Load time with an empty packing cache, then with the packings cached."""
    import subprocess

    code = ("import time; t = time.perf_counter(); "
            "from granular_raft.instrument.emulator import Emulator; "
            f"e = Emulator({scene!r}); print(time.perf_counter() - t, e.raft.packings_cached)")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "GRANULAR_RAFT_CACHE": cache}
        times = []
        for label in ("empty cache", "cached"):
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True).stdout.split(maxsplit=1)
            times.append(float(out[0]))
            click.echo(f"{label}: {float(out[0]):.2f} s ({out[1].strip()})")
    if keep:
        save("dem-rheometer-load", f"python benchmarks/dem_rheometer.py load --scene {scene}",
             {"scene": scene, "load_empty_cache_s": times[0], "load_cached_s": times[1]},
             "each in a fresh interpreter: imports, liquid decomposition and the packing")


@main.command()
@click.option("--scene", default="raft-dem-0.75", show_default=True)
@click.option("--speed", "omega", default=2.0, show_default=True, help="rad/s")
@click.option("--strain", default=4.0, show_default=True, help="strain units averaged")
@click.option("--sector", default=None, type=float, help="outer sector angle (rad)")
@click.option("--save/--no-save", "keep", default=False)
def splitting(scene: str, omega: float, strain: float, sector: float | None,
              keep: bool) -> None:
    """Steady CSR torque at a coupling period of 2 ms and of 1 ms."""
    with tempfile.TemporaryDirectory() as folder:
        extra = {} if sector is None else {"sector_angle_rad": sector}
        runs = [steady_csr(scene_file(Path(folder), scene, coupling_period_s=p, **extra),
                           omega, strain) for p in (2e-3, 1e-3)]
    for run in runs:
        click.echo(f"coupling {run['coupling_period_s'] * 1e3:g} ms: torque "
                   f"{run['torque_n_m']:.5e} +- {run['torque_se_n_m']:.1e} N m "
                   f"({run['wall_s']:.0f} s wall)")
    diff = runs[1]["torque_n_m"] - runs[0]["torque_n_m"]
    se = math.hypot(runs[0]["torque_se_n_m"], runs[1]["torque_se_n_m"])
    click.echo(f"halving the coupling period changes the torque by {diff:.2e} N m; the "
               f"statistical error of the difference is {se:.2e} N m ({diff / se:+.2f} sigma)")
    if keep:
        save("dem-rheometer-splitting", f"python benchmarks/dem_rheometer.py splitting "
             f"--scene {scene} --speed {omega} --strain {strain}" +
             (f" --sector {sector}" if sector else ""),
             {"runs": runs, "difference_n_m": diff, "difference_se_n_m": se})


@main.command("face-value")
@click.option("--scene", default="raft-dem-0.75", show_default=True)
@click.option("--speeds", default="1,3", show_default=True, help="rad/s, comma-separated")
@click.option("--strain", default=4.0, show_default=True)
@click.option("--sector", default=None, type=float, help="outer sector angle (rad)")
@click.option("--save/--no-save", "keep", default=False)
def face_value(scene: str, speeds: str, strain: float, sector: float | None,
               keep: bool) -> None:
    """Instrument torque = both sectors alone (rheo sim dem's engine) + the blank over the
    same CSR window, in CSR."""
    from granular_raft.instrument.emulator import build_liquid
    from granular_raft.instrument.rafts.dem.bench import couette_flow
    from granular_raft.instrument.rafts.dem.engine import DemRaft
    from granular_raft.instrument.rafts.dem.model import sector_seed
    from granular_raft.instrument.scenes.load import load_scene

    results = []
    with tempfile.TemporaryDirectory() as folder:
        path = scene_file(Path(folder), scene, **({} if sector is None else
                                                  {"sector_angle_rad": sector}))
        loaded = load_scene(path)
        blank = load_scene("blank")
        blank_per_speed = build_liquid(blank).steady_torque_per_speed_n_m_s() + blank.rheometer[
            "bearing_friction_n_m_s"]
        for omega in (float(s) for s in speeds.split(",")):
            blank_window = steady_csr("blank", omega, strain,
                                      period_s=loaded.raft.coupling_period_s)
            coupled = steady_csr(path, omega, strain)
            alone = {}
            per_strain = loaded.geometry["outer_gap_m"] / (loaded.geometry[
                "cylinder_radius_m"] * omega)
            for gap, cfg in loaded.raft.sectors.items():
                raft = DemRaft.from_config(cfg, sector_seed(loaded.seed, gap))
                raft.threads = 1
                flow = couette_flow(cfg, omega)  # rheo sim dem's default surface flow
                raft.advance(per_strain, omega, flow)  # settle one strain unit
                period = loaded.raft.coupling_period_s
                torques = [-raft.advance(period, omega, flow).wall_torque_n_m
                           for _ in range(max(5, round(strain * per_strain / period)))]
                alone[gap] = block_mean(np.array(torques))
            # paired blocks: the liquid's spin-up is the same trend in both traces and
            # cancels in the block-wise difference, which leaves the raft's share and noise
            paired = (np.array(coupled["torque_block_means_n_m"])
                      - np.array(blank_window["torque_block_means_n_m"]))
            measured = float(paired.mean())
            measured_se = float(paired.std(ddof=1) / math.sqrt(paired.size))
            alone_sum = sum(m for m, _ in alone.values())
            alone_se = math.sqrt(sum(se**2 for _, se in alone.values()))
            expected = alone_sum + blank_window["torque_n_m"]
            se = math.hypot(measured_se, alone_se)
            sigma = (measured - alone_sum) / se
            click.echo(f"Omega {omega:g} rad/s: instrument {coupled['torque_n_m']:.5e} +- "
                       f"{coupled['torque_se_n_m']:.1e}; sectors alone + blank over the "
                       f"window {expected:.5e} N m (blank {blank_window['torque_n_m']:.4e}, "
                       f"steady {blank_per_speed * omega:.4e}); instrument - blank, paired "
                       f"blocks, {measured:.5e} +- {measured_se:.1e} against sectors alone "
                       f"{alone_sum:.5e} +- {alone_se:.1e}: {sigma:+.2f} sigma")
            results.append({"speed_rad_s": omega, "instrument": coupled,
                            "alone_n_m": {g: list(v) for g, v in alone.items()},
                            "blank_window": blank_window,
                            "blank_steady_n_m": blank_per_speed * omega,
                            "expected_total_n_m": expected,
                            "instrument_minus_blank_n_m": [measured, measured_se],
                            "sectors_alone_n_m": [alone_sum, alone_se],
                            "difference_sigma": sigma})
    if keep:
        save("dem-rheometer-face-value", f"python benchmarks/dem_rheometer.py face-value "
             f"--scene {scene} --speeds {speeds} --strain {strain}" +
             (f" --sector {sector}" if sector else ""), {"speeds": results})


@main.command()
@click.option("--scene", default="raft-dem-0.75", show_default=True)
@click.option("--save/--no-save", "keep", default=False)
def wire(scene: str, keep: bool) -> None:
    """The issue's check over the wire with plain pyzmq: load, CSR 0.5 rad/s, SYST:ADV 0.02,
    a torque above the blank's; a second client's SYST:TIME? latencies during a long advance,
    and its ABOR."""
    import subprocess

    import zmq

    from granular_raft.instrument.emulator import build_liquid
    from granular_raft.instrument.scenes.load import load_scene

    proc = subprocess.Popen([sys.executable, "-m", "granular_raft.instrument.server", "blank",
                             "--bind", "tcp://127.0.0.1:0", "--stream", "tcp://127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    endpoint = proc.stdout.readline().split()[1]
    context = zmq.Context()
    a, b = context.socket(zmq.REQ), context.socket(zmq.REQ)
    for sock in (a, b):
        sock.setsockopt(zmq.LINGER, 0)
        sock.connect(endpoint)

    def ask(sock: zmq.Socket, line: str) -> str:
        sock.send_string(line)
        return sock.recv_string()

    try:
        started = time.perf_counter()
        for line in (f"SCENE:LOAD {scene}", "MODE CSR", "MOT ON", "SPE 0.5"):
            assert ask(a, line) == "OK", line
        load_s = time.perf_counter() - started
        started = time.perf_counter()
        assert ask(a, "SYST:ADV 0.02") == "OK"
        adv_s = time.perf_counter() - started
        torque = float(ask(a, "MEAS:TORQ?"))
        blank = load_scene("blank")
        blank_torque = 0.5 * (build_liquid(blank).steady_torque_per_speed_n_m_s()
                              + blank.rheometer["bearing_friction_n_m_s"])
        a.send_string("SYST:ADV 1")
        latencies, times = [], []
        while len(latencies) < 40:
            t0 = time.perf_counter()
            times.append(float(ask(b, "SYST:TIME?")))
            latencies.append(time.perf_counter() - t0)
            time.sleep(0.05)
        t0 = time.perf_counter()
        assert ask(b, "ABOR") == "OK"
        reply = a.recv_string()
        abort_s = time.perf_counter() - t0
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        context.destroy(linger=0)
    lat = np.array(latencies)
    figures = {"scene": scene, "load_s": load_s, "advance_0.02_s_wall_s": adv_s,
               "torque_n_m": torque, "blank_torque_n_m": blank_torque,
               "time_latency_median_s": float(np.median(lat)),
               "time_latency_max_s": float(lat.max()), "times_seen_s": [times[0], times[-1]],
               "abort_to_reply_s": abort_s, "abort_reply": reply}
    click.echo(f"load {load_s:.2f} s; SYST:ADV 0.02 in {adv_s:.1f} s; MEAS:TORQ? {torque:.4e} "
               f"N m against the blank's {blank_torque:.4e} N m at 0.5 rad/s")
    click.echo(f"during SYST:ADV 1: {len(lat)} SYST:TIME? from a second client, latency median "
               f"{np.median(lat) * 1e3:.1f} ms, max {lat.max() * 1e3:.1f} ms; time {times[0]:.4f}"
               f" -> {times[-1]:.4f} s")
    click.echo(f"ABOR: the advancing client's reply {abort_s:.2f} s later: {reply}")
    if keep:
        save("dem-rheometer-wire", f"python benchmarks/dem_rheometer.py wire --scene {scene}",
             figures)


@main.command()
@click.option("--scene", default="raft-dem-0.75", show_default=True)
@click.option("--torques", default="0.5e-6,8e-6", show_default=True,
              help="N m, comma-separated; each from rest")
@click.option("--seconds", default=0.3, show_default=True, help="sim s per torque")
@click.option("--save/--no-save", "keep", default=False)
def css(scene: str, torques: str, seconds: float, keep: bool) -> None:
    """CSS from rest: Omega(t) and the angle, the raft's torque, per torque step (the
    fidelity ladder's CSS audit measurement, instrument/fidelity/css.py)."""
    runs = []
    for torque in (float(m) for m in torques.split(",")):
        run = css_from_rest(scene, torque, seconds, AVERAGING_PERIOD_S)
        runs.append(run)
        omega = np.array(run["omega_rad_s"])
        click.echo(f"M = {torque:.3g} N m: peak Omega {omega.max():.3e} rad/s, Omega over the "
                   f"last fifth {run['last_fifth_omega_rad_s']:.3e} +- "
                   f"{run['last_fifth_omega_se_rad_s']:.1e} rad/s, angle "
                   f"{run['final_angle_rad']:.3e} rad ({run['wall_s']:.0f} s wall)")
    if keep:
        save("dem-rheometer-css", f"python benchmarks/dem_rheometer.py css --scene {scene} "
             f"--torques {torques} --seconds {seconds}", {"runs": runs})


if __name__ == "__main__":
    main()
