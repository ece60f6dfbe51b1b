"""The imaging analysis against the camera's ground truth on a DEM scene: error and speed.

Films the DEM raft with the emulator's camera in pair (PIV) mode and reduces the frames with
the analysis of protocols/analysis/imaging (which sees frames and metadata only). Three
comparisons with the ground truth (the beads at each exposure instant, CAM:TRUTH?):

- measurement error: each filmed frame's grains rendered again, once as they are and once
  moved rigidly by a known sub-pixel displacement, each with fresh noise (the analysis' bias
  and random error per frame pair on the raft's own images, against an exact truth);
- v_theta(s) of the real pairs against the grains' window-averaged displacements (each bead
  weighted by the part of it inside the window), relative to the wall's displacement;
- T(s) after the noise floor measured on static pairs (the same grains rendered twice)
  against the truth's window-averaged fluctuations.

Speed: frames rendered per second, pairs analysed per second. Prints figures; with --save
writes a JSON to benchmarks/results/. Asserts nothing::

    python benchmarks/imaging_accuracy.py [--scene raft-dem-0.75] [--pairs 12] [--speed 1]
"""

from __future__ import annotations

import math
import pickle
import time
from pathlib import Path

import click
import numpy as np
from results_io import save_result


def exposure_mean(truth) -> tuple[np.ndarray, ...]:
    """(ids, x, y, radius) of the beads in view at every instant of one exposure (one Beads
    per instant), their positions averaged over the instants (m)."""
    ids = truth[0].ids
    for beads in truth[1:]:
        ids = np.intersect1d(ids, beads.ids)
    xs, ys = [], []
    for beads in truth:
        order = np.argsort(beads.ids)
        at = order[np.searchsorted(beads.ids[order], ids)]
        xs.append(beads.x[at])
        ys.append(beads.y[at])
    return ids, np.mean(xs, axis=0), np.mean(ys, axis=0), beads.radius[at]


def truth_displacement(field, truth_a, truth_b, meta, window_px: int) -> np.ndarray:
    """The beads' displacement (px, col and row) averaged over each vector's window, each bead
    weighted by the part of it inside the window, matched by id between the two frames
    (positions: the mean over each exposure's instants); NaN where under 3 beads' worth."""
    from granular_raft.protocols.analysis.imaging import frame_geometry

    geom = frame_geometry(meta)
    ida, xa, ya, rad_a = exposure_mean(truth_a)
    idb, xb, yb, _ = exposure_mean(truth_b)
    common, ia, ib = np.intersect1d(ida, idb, return_indices=True)
    ca, ra = geom.cell_to_pixel(xa[ia], ya[ia])
    cb, rb = geom.cell_to_pixel(xb[ib], yb[ib])
    dc, dr = cb - ca, rb - ra
    ca, ra = 0.5 * (ca + cb), 0.5 * (ra + rb)  # the vectors sit at the pair's mid-time
    half = window_px / 2
    bead_px = (rad_a[ia] / float(geom.pixel_size_m))[None, :]  # each bead's radius (px)
    wc = _inside(ca[None, :], field.col.ravel()[:, None], half, bead_px)
    wr = _inside(ra[None, :], field.row.ravel()[:, None], half, bead_px)
    weight = wc * wr  # (windows, beads): the part of each bead inside each window
    total = weight.sum(axis=1)
    out = np.full((total.size, 2), np.nan)
    enough = total >= 3.0
    out[enough, 0] = (weight @ dc)[enough] / total[enough]
    out[enough, 1] = (weight @ dr)[enough] / total[enough]
    return out.reshape(field.col.shape + (2,))


def truth_tracks(truth_a, truth_b, meta_a, meta_b):
    """The ground truth as BeadTracks: every bead in view in both exposures, its mean position
    over each exposure, so that the beads' profile bins exactly as the tracked one does."""
    from granular_raft.protocols.analysis.imaging import frame_geometry
    from granular_raft.protocols.analysis.imaging.ptv import BeadTracks

    geom = frame_geometry(meta_a)
    ida, xa, ya, _ = exposure_mean(truth_a)
    idb, xb, yb, _ = exposure_mean(truth_b)
    ca, ra = geom.cell_to_pixel(xa, ya)
    cb, rb = geom.cell_to_pixel(xb, yb)
    _, ia, ib = np.intersect1d(ida, idb, return_indices=True)
    ca, ra, cb, rb = ca[ia], ra[ia], cb[ib], rb[ib]
    x0, y0, w, h = meta_a["roi"]
    mid_c, mid_r = 0.5 * (ca + cb), 0.5 * (ra + rb)
    seen = (mid_c >= x0) & (mid_c < x0 + w) & (mid_r >= y0) & (mid_r < y0 + h)
    dt = float(meta_b["sim_time_s"]) - float(meta_a["sim_time_s"])
    return BeadTracks(mid_c[seen], mid_r[seen], (cb - ca)[seen], (rb - ra)[seen], dt,
                      float(meta_a["sim_time_s"]) + dt / 2, geom, (int(seen.sum()),) * 2)


def _inside(centre: np.ndarray, window_centre: np.ndarray, half: float,
            bead_px: np.ndarray) -> np.ndarray:
    """Fraction of a bead's width (2 bead_px) inside a window's span, along one axis."""
    lo = np.maximum(centre - bead_px, window_centre - half)
    hi = np.minimum(centre + bead_px, window_centre + half)
    return np.clip(hi - lo, 0.0, None) / (2.0 * bead_px)


def render_again(camera, truth, shift_px: tuple[float, float], seed: list[int],
                 turn_rad: float = 0.0) -> np.ndarray:
    """A frame of the beads of ``truth`` (one Beads per exposure instant) turned rigidly by
    ``turn_rad`` about the cell's axis and moved by ``shift_px`` (col, row), with fresh noise;
    the camera's own optics and sensor."""
    from granular_raft.instrument.devices.camera.fields import BITS
    from granular_raft.instrument.devices.camera.render import digitise, expose

    p = camera._p
    x0, y0, w, h = camera.roi
    samples = []
    c, s = math.cos(turn_rad), math.sin(turn_rad)
    for beads in truth:
        u, v = camera.view.to_pixels(c * beads.x - s * beads.y, s * beads.x + c * beads.y)
        samples.append((u - x0 + shift_px[0], v - y0 + shift_px[1],
                        beads.radius / camera.view.pixel_size_m))
    irradiance = expose(samples, (h, w), int(p["supersample"]), float(p["psf_sigma_px"]),
                        float(p["background_fraction"]))
    return digitise(irradiance, float(p["illumination_photons_per_s"]) * camera.exposure_s,
                    float(p["quantum_efficiency"]), float(p["read_noise_e"]),
                    float(p["full_well_e"]), float(p["gain_dn_per_e"]),
                    float(p["black_level_dn"]), BITS[camera.pixel_format],
                    np.random.default_rng(seed))


def with_pixel_size(scene: str, pixel_size_m: float) -> str:
    """A scene file (in a temporary folder) of ``scene`` whose camera has ``pixel_size_m``
    and the same field of view (width and height in pixels scaled)."""
    import tempfile

    import yaml

    from granular_raft.instrument.scenes.load import resolve_scene_text

    data = yaml.safe_load(resolve_scene_text(scene)[1])
    cam = data["camera"]
    scale = float(cam["pixel_size_m"]) / pixel_size_m
    cam.update(pixel_size_m=pixel_size_m, width_px=int(round(cam["width_px"] * scale)),
               height_px=int(round(cam["height_px"] * scale)))
    path = Path(tempfile.mkdtemp()) / f"{Path(scene).stem}-px.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@click.command()
@click.option("--scene", default="raft-dem-0.75", show_default=True)
@click.option("--pairs", default=12, show_default=True, help="frame pairs filmed")
@click.option("--speed", "omega", default=1.0, show_default=True, help="rad/s, CSR")
@click.option("--interval", default=1e-3, show_default=True, help="pair interval (s)")
@click.option("--rate", default=100.0, show_default=True, help="pairs per second (Hz)")
@click.option("--settle", default=0.02, show_default=True, help="sim s before filming")
@click.option("--windows", default="64,32,32", show_default=True,
              help="PIV window sides (px) of each pass, comma-separated")
@click.option("--frames", "frames_file", type=click.Path(dir_okay=False), default=None,
              help="pickle of the filmed frames: read if it exists, else written (to vary "
                   "the analysis without filming again)")
@click.option("--pixel-size", "pixel_size_m", type=float, default=None,
              help="camera pixel size at the object (m) instead of the scene's, the field of "
                   "view kept (the error against pixels per bead)")
@click.option("--save/--no-save", "keep", default=False)
def main(scene: str, pairs: int, omega: float, interval: float, rate: float, settle: float,
         windows: str, frames_file: str | None, pixel_size_m: float | None, keep: bool) -> None:
    from granular_raft.instrument import jit_cache

    jit_cache.refresh()
    from granular_raft.instrument.emulator import Emulator
    from granular_raft.instrument.server.clock import Clock
    from granular_raft.instrument.server.commands import handle
    from granular_raft.instrument.server.state import ServerState
    from granular_raft.protocols.analysis.imaging import PivSettings, piv_pair
    from granular_raft.protocols.analysis.imaging.guess import field_guess
    from granular_raft.protocols.analysis.imaging.ptv import (
        bead_noise_variance,
        bead_profile,
        track_pair,
    )

    emu = Emulator(scene if pixel_size_m is None else with_pixel_size(scene, pixel_size_m))
    state, clock = ServerState(), Clock()

    def ask(line: str):
        reply = handle(emu, clock, line, state)
        assert not (isinstance(reply, str) and reply.startswith("ERR")), (line, reply)
        return reply

    cached = Path(frames_file) if frames_file else None
    film = cached is None or not cached.exists()
    for line in ("MODE CSR", "MOT ON", f"SPE {omega}", f"SYST:ADV {settle}", "CAM:PAIR ON",
                 f"CAM:PAIR:INT {interval}", f"CAM:RATE {rate}", "CAM:ACQ ON"):
        if film or not line.startswith("SYST:ADV"):  # cached frames: the camera's settings
            ask(line)
    camera = emu.devices["camera"]
    rendered = {"n": 0, "s": 0.0}
    real_render = camera._render

    def timed_render(exposure):
        start = time.perf_counter()
        try:
            return real_render(exposure)
        finally:
            rendered["n"] += 1
            rendered["s"] += time.perf_counter() - start

    camera._render = timed_render
    started = time.perf_counter()
    if not film:
        filmed = pickle.loads(cached.read_bytes())
        rendered = filmed["rendered"]
    else:
        ask(f"SYST:ADV {pairs / rate}")
        filmed = {"frames": list(camera.queue), "rendered": rendered}
        if cached is not None:
            cached.write_bytes(pickle.dumps(filmed))
    film_s = time.perf_counter() - started
    pairs_of: dict[int, list] = {}
    for frame in filmed["frames"]:
        pairs_of.setdefault(frame.meta["pair"]["pair_id"], []).append(frame)
    settings = PivSettings(windows=tuple(int(w) for w in windows.split(",")))
    window = settings.windows[-1]
    rng = np.random.default_rng(2212)
    shift_errors, piv_s, n_pairs = [], 0.0, 0
    v_piv, v_true, statics = [], [], []
    ptv_tracks, ptv_static, ptv_truth, ptv_s = [], [], [], 0.0
    for pair in pairs_of.values():
        if len(pair) != 2:
            continue
        a, b = pair
        start = time.perf_counter()
        field = piv_pair(a.pixels, b.pixels, a.meta, b.meta, settings)
        piv_s += time.perf_counter() - start
        n_pairs += 1
        v_piv.append(np.stack([field.dcol, field.drow], axis=-1))
        v_true.append(truth_displacement(field, a.truth, b.truth, a.meta, window))
        later = {**a.meta, "sim_time_s": a.meta["sim_time_s"] + interval}
        fid = int(a.meta["frame_id"])
        # the same grains rendered twice with fresh noise: the noise floor
        still = piv_pair(a.pixels, render_again(camera, a.truth, (0.0, 0.0), [7, fid]),
                         a.meta, later, settings)
        statics.append(np.stack([still.dcol, still.drow], axis=-1))
        # the grains moved rigidly by a known sub-pixel displacement: bias and random error
        shift = rng.uniform(-2.0, 2.0, 2)
        moved = piv_pair(render_again(camera, a.truth, (0.0, 0.0), [8, fid]),
                         render_again(camera, a.truth, tuple(shift), [9, fid]),
                         a.meta, later, settings)
        got = np.stack([moved.dcol, moved.drow], axis=-1)[moved.valid]
        shift_errors.append(got - shift[None, :])
        # per-grain tracking of the same pairs, its static pairs and the beads' own truth
        start = time.perf_counter()
        ptv_tracks.append(track_pair(a.pixels, b.pixels, a.meta, b.meta,
                                     guess=field_guess(field)))  # as the acquire step
        ptv_s += time.perf_counter() - start
        small_turn = 0.37 * camera.view.pixel_size_m / camera.view.centre_radius_m
        ptv_static.append(track_pair(a.pixels, render_again(camera, a.truth, (0.0, 0.0),
                                                            [10, fid], small_turn),
                                     a.meta, later))  # the floor of beads that move
        ptv_truth.append(truth_tracks(a.truth, b.truth, a.meta, b.meta))
    err = np.concatenate(shift_errors)
    bias = err.mean(axis=0)
    random_error = err.std(axis=0)
    wall_px = omega * camera.view.moving_wall_radius_m * interval / camera.view.pixel_size_m
    vp, vt = np.array(v_piv), np.array(v_true)
    both = np.isfinite(vp[..., 0]) & np.isfinite(vt[..., 0])
    vp_c = np.where(both, vp[..., 0], np.nan)
    vt_c = np.where(both, vt[..., 0], np.nan)
    profile_piv = np.nanmean(vp_c, axis=(0, 2))  # tangential (col) component by window row
    profile_true = np.nanmean(vt_c, axis=(0, 2))
    profile_error = np.nanmax(np.abs(profile_piv - profile_true)) / wall_px
    window_diff = (vp - vt)[both]
    noise = np.nanvar(np.array(statics)[..., 0], axis=(0, 2))
    t_piv = np.nanvar(vp_c, axis=(0, 2)) - noise
    t_true = np.nanvar(vt_c, axis=(0, 2))
    fluctuating = t_true > 4 * noise
    t_error = (np.nanmedian(np.abs(t_piv[fluctuating] / t_true[fluctuating] - 1))
               if fluctuating.any() else float("nan"))
    wall_m_s = omega * camera.view.moving_wall_radius_m
    noise_m2 = bead_noise_variance(ptv_static)
    tracked = bead_profile(ptv_tracks, noise_m2=noise_m2)
    beads_true = bead_profile(ptv_truth)
    ptv_profile_error = np.nanmax(np.abs(tracked.v_theta_m_s - beads_true.v_theta_m_s)) / wall_m_s
    moving = beads_true.t_m2_s2 > tracked.noise_m2_s2  # fluctuations above the floor
    ptv_t_error = (np.abs(tracked.t_m2_s2[moving] / beads_true.t_m2_s2[moving] - 1)
                   if moving.any() else np.array([np.nan]))
    found = np.array([t.found[0] for t in ptv_tracks])
    linked = np.array([t.col.size for t in ptv_tracks])
    figures_ptv = {
        "ptv_beads_located_per_frame": float(found.mean()),
        "ptv_beads_linked_per_pair": float(linked.mean()),
        "ptv_beads_in_truth_per_pair": float(np.mean([t.col.size for t in ptv_truth])),
        "ptv_profile_max_error_of_wall_speed": float(ptv_profile_error),
        "ptv_profile_m_s": tracked.v_theta_m_s.tolist(),
        "ptv_profile_truth_m_s": beads_true.v_theta_m_s.tolist(),
        "ptv_T_m2_s2": tracked.t_m2_s2.tolist(), "ptv_T_truth_m2_s2": beads_true.t_m2_s2.tolist(),
        "ptv_T_max_relative_error": float(np.max(ptv_t_error)),
        "ptv_T_bins_above_noise": int(moving.sum()),
        "ptv_noise_displacement_rms_px": math.sqrt(noise_m2) / camera.view.pixel_size_m,
        "ptv_pairs_per_s": n_pairs / ptv_s,
    }
    figures = {
        **figures_ptv,
        "scene": scene, "pairs": n_pairs, "speed_rad_s": omega, "interval_s": interval,
        "wall_displacement_px": wall_px, "shift_vectors": int(err.shape[0]),
        "bias_px": bias.tolist(), "random_error_px": random_error.tolist(),
        "flow_window_difference_mean_px": np.mean(window_diff, axis=0).tolist(),
        "flow_window_difference_std_px": np.std(window_diff, axis=0).tolist(),
        "profile_piv_px": profile_piv.tolist(), "profile_truth_px": profile_true.tolist(),
        "profile_max_error_of_wall_speed": float(profile_error),
        "T_median_relative_error": float(t_error), "T_rows_above_noise": int(fluctuating.sum()),
        "frames_rendered_per_s": rendered["n"] / rendered["s"],
        "pairs_analysed_per_s": n_pairs / piv_s, "film_wall_s": film_s,
    }
    click.echo(f"{n_pairs} pairs filmed; wall displacement {wall_px:.3f} px per pair")
    click.echo(f"known rigid shift, {err.shape[0]} vectors: bias {bias[0]:+.4f}, "
               f"{bias[1]:+.4f} px; random error {random_error[0]:.4f}, "
               f"{random_error[1]:.4f} px (col, row)")
    click.echo("flow pairs, PIV - window-averaged truth: mean "
               + ", ".join(f"{v:+.4f}" for v in figures["flow_window_difference_mean_px"])
               + " px; std " + ", ".join(f"{v:.4f}" for v in
                                          figures["flow_window_difference_std_px"]) + " px")
    click.echo(f"v_theta(s): largest error {100 * profile_error:.2f} % of the wall speed; by "
               "window row (PIV / truth, px): " + ", ".join(
                   f"{a:.3f}/{b:.3f}" for a, b in zip(profile_piv, profile_true, strict=True)))
    click.echo(f"T(s): median relative error {100 * t_error:.1f} % over {fluctuating.sum()} "
               "window rows above 4x the noise floor")
    click.echo(f"per-grain tracking: {found.mean():.0f} beads located per frame, "
               f"{linked.mean():.0f} tracked per pair (truth "
               f"{figures['ptv_beads_in_truth_per_pair']:.0f}); noise "
               f"{figures['ptv_noise_displacement_rms_px']:.4f} px rms")
    click.echo(f"  v_theta(s): largest error {100 * ptv_profile_error:.2f} % of the wall speed; "
               f"T(s): largest relative error {100 * float(np.max(ptv_t_error)):.1f} % over "
               f"{int(moving.sum())} bins above the noise floor; by bin (tracked / truth, "
               "m^2/s^2): " + ", ".join(f"{a:.2e}/{b:.2e}" for a, b in zip(
                   tracked.t_m2_s2, beads_true.t_m2_s2, strict=True)))
    click.echo(f"speed: {figures['frames_rendered_per_s']:.1f} frames rendered/s, "
               f"{figures['pairs_analysed_per_s']:.2f} pairs analysed/s (PIV), "
               f"{figures['ptv_pairs_per_s']:.2f} (tracking)")
    if keep:
        figures["pixel_size_m"] = camera.view.pixel_size_m
        figures["px_per_bead"] = 140e-6 / camera.view.pixel_size_m
        out = save_result(
            "imaging-accuracy", figures,
            "bias/random: a known rigid shift of the filmed grains; PIV profile and T: "
            "window-averaged bead displacements; tracking: the beads' own, binned alike",
            f"python benchmarks/imaging_accuracy.py --scene {scene} --pairs {pairs} "
            f"--speed {omega} --interval {interval} --rate {rate} --settle {settle} "
            f"--windows {windows}"
            + ("" if pixel_size_m is None else f" --pixel-size {pixel_size_m}"))
        click.echo(f"wrote {out}")


if __name__ == "__main__":
    main()
