"""The ``acquire`` step, the run file's acquisitions, the ``imaging`` procedure and its report.

On the Bingham scene (fast): the step stores what it should (frames, headers, PIV fields,
tracked beads, attributes), the profiles from the stored fields and from the stored beads
agree with the raft's own velocity field (the camera's ground truth, CAM:TRUTH?), the report
adds the per-grain tracking to fig. 2b, 4a and the summary, and ``rheo run imaging`` on a
short setting gives a file from which ``rheo report`` draws the six imaging figures with
finite data.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from granular_raft.drivers import Rheometer
from granular_raft.drivers.camera import Camera
from granular_raft.protocols.analysis import imaging as im
from granular_raft.protocols.analysis.imaging.geometry import frame_geometry
from granular_raft.protocols.analysis.imaging.piv import VectorField
from granular_raft.protocols.analysis.imaging.ptv import BeadTracks, bead_profile
from granular_raft.protocols.cli.main import main
from granular_raft.protocols.errors import ProcedureError
from granular_raft.protocols.measure.acquisition import pair_interval
from granular_raft.protocols.procedure.load import load_procedure, parse_procedure
from granular_raft.protocols.report import imaging_figures
from granular_raft.protocols.report.imaging import bead_edges, imaging_markdown, imaging_view
from granular_raft.protocols.run.launcher import EmbeddedEmulator
from granular_raft.protocols.run.runner import Runner
from granular_raft.protocols.steps.acquire import TRACK_MAX_DISPLACEMENT_PX
from granular_raft.protocols.storage import metadata
from granular_raft.protocols.storage.frames import (
    acquisitions,
    read_frames,
    write_acquisition,
)
from granular_raft.protocols.storage.store import RunStore

SCENE = "raft-bingham-0.74"
STEP = f"""
name: filmed-steps
scene: {SCENE}
steps:
  - reset:
  - configure: {{mode: CSS, trace_period_s: 0.1}}
  - motor: on
  - acquire:
      name: filmed
      control: torque
      values: [8.0]
      relative_to: yield
      settle: {{tolerance: 0.002, window_s: 10, timeout_s: 300, min_time_s: 40,
               abs_tolerance: 1.0e-6}}
      averaging_s: 2
      pairs: 3
      rest_pairs: 2
      keep_frames: true
"""
SHORT = {"torque_points": 2, "pairs": 2, "rest_pairs": 2, "preshear_rotations": 0.2,
         "min_time_s": 5.0, "window_s": 2.0, "averaging_s": 1.0, "timeout_s": 60.0,
         "tolerance": 0.01, "blank_min_time_s": 2.0, "blank_window_s": 2.0,
         "blank_averaging_s": 1.0, "blank_timeout_s": 60.0, "keep_frames": "false"}
FIGURES = ("fig2b_velocity_profiles", "fig4a_fluctuations",
           "fig4b_fluctuations_vs_inertial_number", "fig4c_delta_vs_stress",
           "fig4d_strain_pdfs", "fig4e_strain_pdfs_scaled")


def test_the_pair_interval_moves_the_wall_by_the_target_and_is_clipped() -> None:
    # R Omega = 30 mm * 0.1 rad/s = 3 mm/s = 100 px/s at 30 um: 3 px in 30 ms
    assert pair_interval(0.1, 0.03, 30e-6, 3.0, 5e-4, 1.0) == pytest.approx(0.03)
    assert pair_interval(-0.1, 0.03, 30e-6, 3.0, 5e-4, 1.0) == pytest.approx(0.03)
    assert pair_interval(100.0, 0.03, 30e-6, 3.0, 5e-4, 1.0) == 5e-4     # the exposure
    assert pair_interval(0.0, 0.03, 30e-6, 3.0, 5e-4, 0.5) == 0.5        # at rest: longest


def _field(k: int) -> VectorField:
    rng = np.random.default_rng(k)
    col, row = np.meshgrid(np.arange(3) * 16.0 + 40, np.arange(2) * 16.0 + 30)
    meta = {"frame_id": 2 * k, "roi": [0, 0, 256, 192], "cell_from_pixel": [[0, 3e-5, 0.03],
            [3e-5, 0, 0]], "moving_wall_radius_m": 0.03, "fixed_wall_radius_m": 0.0345}
    valid = rng.random((2, 3)) > 0.2
    return VectorField(col=col, row=row, dcol=np.where(valid, rng.normal(size=(2, 3)), np.nan),
                       drow=rng.normal(size=(2, 3)), quality=rng.random((2, 3)),
                       peak_ratio=rng.random((2, 3)) + 1, coverage=rng.random((2, 3)),
                       valid=valid, window=32, step=16, passes=5 + k, dt_s=0.01 * (k + 1),
                       time_s=1.0 + k, frame_ids=(2 * k, 2 * k + 1), metadata=meta)


def test_an_acquisition_reads_back_as_written(tmp_path: Path) -> None:
    fields = [_field(k) for k in range(3)]
    metas = [{"frame_id": i, "sim_time_s": 0.1 * i, "pair": {"pair_id": i // 2, "index": i % 2}}
             for i in range(6)]
    frames = np.arange(6 * 4 * 5, dtype=np.uint8).reshape(6, 4, 5)
    trace = np.arange(12.0).reshape(3, 4)
    with h5py.File(tmp_path / "a.h5", "w") as file:
        write_acquisition(file, "0003", {"point": 3, "static": False}, metas, fields, trace,
                          frames)
    with h5py.File(tmp_path / "a.h5", "r") as file:
        (acq,) = acquisitions(file)
        group = file["acquisitions/0003"]
        assert group["frames"].chunks == (1, 4, 5) and group["frames"].fletcher32
        assert group["piv/dcol"].chunks == (1, 2, 3) and group["piv/dcol"].compression == "gzip"
        np.testing.assert_array_equal(read_frames(group), frames)
        assert list(group["frame_table"]["pair_id"]) == [0, 0, 1, 1, 2, 2]
    assert acq.point == 3 and not acq.static and acq.metas == metas
    assert acq.attrs["n_pairs"] == 3 and acq.attrs["n_frames"] == 6
    np.testing.assert_array_equal(acq.trace, trace)
    for got, want in zip(acq.fields, fields, strict=True):
        for key in ("col", "row", "dcol", "drow", "quality", "peak_ratio", "coverage", "valid"):
            np.testing.assert_array_equal(getattr(got, key), getattr(want, key))
        assert (got.dt_s, got.time_s, got.passes, got.frame_ids) == \
            (want.dt_s, want.time_s, want.passes, want.frame_ids)
        assert got.metadata == want.metadata and got.window == 32 and got.step == 16
    assert acq.tracks == [] and acq.attrs["n_tracked_pairs"] == 0      # no ptv group


def _tracks(k: int, n: int) -> BeadTracks:
    rng = np.random.default_rng(100 + k)
    col, row, dcol, drow = (rng.normal(100, 30, n) for _ in range(4))
    meta = {"roi": [0, 0, 256, 192], "cell_from_pixel": [[0, 3e-5, 0.03 + 1e-6 * k],
            [3e-5, 0, 0]], "moving_wall_radius_m": 0.03, "fixed_wall_radius_m": 0.0345}
    return BeadTracks(col=col, row=row, dcol=dcol, drow=drow, dt_s=0.01 * (k + 1),
                      time_s=2.0 + k, geometry=frame_geometry(meta), found=(n + 3, n + k))


def test_tracked_beads_read_back_as_written(tmp_path: Path) -> None:
    """Every pair's beads (one pair without any) and its geometry, as written; per bead
    datasets end to end, gzip-compressed and checksummed."""
    fields = [_field(k) for k in range(3)]
    tracks = [_tracks(0, 40), _tracks(1, 0), _tracks(2, 25)]
    with h5py.File(tmp_path / "t.h5", "w") as file:
        write_acquisition(file, "0001", {"point": 1, "static": False}, [], fields,
                          np.zeros((0, 4)), tracks=tracks)
    with h5py.File(tmp_path / "t.h5", "r") as file:
        (acq,) = acquisitions(file)
        ptv = file["acquisitions/0001/ptv"]
        assert ptv["col"].shape == (65,) and ptv["col"].dtype == np.float64
        assert ptv["drow"].compression == "gzip" and ptv["drow"].fletcher32
        assert ptv["col"].attrs["unit"] == "px" and ptv["dt_s"].attrs["unit"] == "s"
        np.testing.assert_array_equal(ptv["pair"][()], [0] * 40 + [2] * 25)
    assert acq.attrs["n_tracked_pairs"] == 3 and len(acq.tracks) == 3
    for got, want in zip(acq.tracks, tracks, strict=True):
        for key in ("col", "row", "dcol", "drow"):
            np.testing.assert_array_equal(getattr(got, key), getattr(want, key))
        assert (got.dt_s, got.time_s, got.found) == (want.dt_s, want.time_s, want.found)
        assert got.geometry == want.geometry
    assert acq.tracks[1].col.size == 0 and acq.tracks[0].geometry != acq.tracks[2].geometry


def test_acquire_settings_are_checked() -> None:
    bad = STEP.replace("pairs: 3", "pairs: 0")
    with pytest.raises(ProcedureError, match=r"acquire\.pairs"):
        parse_procedure(bad, "bad.yaml")
    procedure = load_procedure("imaging", {"pairs": 5})
    assert procedure.total_points == 8 and "imaging" in procedure.text


@pytest.fixture(scope="module")
def filmed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, np.ndarray]]:
    """A run of STEP and the camera's ground truth of its last frame."""
    out = tmp_path_factory.mktemp("acquire") / "filmed.h5"
    procedure = parse_procedure(STEP, "filmed.yaml")
    with EmbeddedEmulator(SCENE) as emu, Rheometer(emu.control) as rheo:
        runner = Runner(rheo)
        runner.prepare(procedure, seed=5)
        with RunStore.create(out, metadata.collect(rheo, procedure)) as store:
            runner.run(procedure, store)
        truth, _ = Camera(rheo.backend).truth()      # the newest frame: the last pair's B
    yield out, truth


def test_the_step_stores_pairs_fields_and_each_frames_metadata(
        filmed: tuple[Path, np.ndarray]) -> None:
    out, _ = filmed
    with h5py.File(out, "r") as file:
        rest, moving = acquisitions(file)
        group = file["acquisitions/0000"]
        frames = group["frames"]
        assert frames.shape == (moving.attrs["n_frames"], 192, 256) and frames.dtype == np.uint8
        assert frames.chunks == (1, 192, 256) and frames.compression == "gzip"
        headers = [json.loads(t) for t in group["frame_metadata"].asstr()[()]]
        ny, nx = group["piv/col"].shape
        assert group["piv/dcol"].shape == (3, ny, nx) and group["piv/valid"].dtype == bool
        assert int(file["results"].attrs["n_points"]) == 1
    assert rest.static and rest.attrs["n_pairs"] == 2 and rest.attrs["omega_rad_s"] == 0.0
    assert moving.point == 0 and moving.attrs["n_pairs"] == 3 == len(moving.fields)
    assert moving.attrs["point_status"] == "steady" and moving.attrs["lost_frames"] == 0
    assert headers == moving.metas and {h["pair"]["index"] for h in headers} == {0, 1}
    assert all(h["pair"]["interval_s"] == pytest.approx(moving.attrs["pair_interval_s"])
               for h in headers)
    assert moving.attrs["expected_wall_px"] == pytest.approx(3.0, rel=1e-6)
    dt = [f.dt_s for f in moving.fields]
    assert np.allclose(dt, moving.attrs["pair_interval_s"], rtol=1e-9)
    assert all(f.n_vectors > 0.8 * f.valid.size for f in moving.fields)
    # the acquisition's trace: steady Omega throughout, the same as the point's
    assert moving.attrs["omega_rad_s"] == pytest.approx(moving.attrs["point_omega_rad_s"],
                                                        rel=2e-3)


def test_the_profile_from_the_stored_fields_is_the_rafts_own(
        filmed: tuple[Path, np.ndarray]) -> None:
    """v_theta(s) from the stored PIV fields against the raft's velocity at the beads.

    Tolerance 1 % of the wall speed R Omega in every bin: the PIV's bias (<= 0.003 px) and
    random error (0.005 px per vector, averaged over the vectors of a bin) are 0.1 % of the 3 px
    the wall moves per pair; what remains is the windows' averaging of the profile's
    curvature, largest in the windows cut by the walls (0.5 % of v_M for delta/e = 1,
    docs/imaging.md, Accuracy item 5; 0.7 % measured in the last bin here).
    """
    out, truth = filmed
    with h5py.File(out, "r") as file:
        moving = [a for a in acquisitions(file) if not a.static][0]
    profile = im.velocity_profile(moving.fields)
    radius, gap = profile.radius_m, profile.gap_m
    wall = radius * moving.attrs["omega_rad_s"]
    x, y, vx, vy = truth[:, 2], truth[:, 3], truth[:, 4], truth[:, 5]
    r = np.hypot(x, y)
    s, v_theta = (r - radius) / gap, (x * vy - y * vx) / r
    checked = 0
    for k, s_bin in enumerate(profile.s):
        if not np.isfinite(s_bin):
            continue
        near = np.abs(s - s_bin) < 0.05
        own = np.polyval(np.polyfit(s[near], v_theta[near], 1), s_bin)
        assert abs(profile.v_theta_m_s[k] - own) < 0.01 * wall, (s_bin, k)
        checked += 1
    assert checked >= 8
    v_m = im.wall_velocity(profile).v_m_s
    assert v_m == pytest.approx(wall, rel=0.01)          # the raft does not slip


def _own_velocity(truth: np.ndarray, radius: float,
                  gap: float) -> tuple[np.ndarray, np.ndarray]:
    """(s, v_theta) of the camera's ground-truth beads."""
    x, y, vx, vy = truth[:, 2], truth[:, 3], truth[:, 4], truth[:, 5]
    r = np.hypot(x, y)
    return (r - radius) / gap, (x * vy - y * vx) / r


def test_the_step_tracks_the_beads_of_every_pair_and_they_follow_the_raft(
        filmed: tuple[Path, np.ndarray]) -> None:
    """Tracking on (the default): each pair's beads are stored and bead_profile of the stored
    beads gives the raft's own v_theta(s) within 1 % of R Omega in every bin (0.25 % seen;
    each bin's standard error ~0.2 %). The PIV guess starts the search of each bead at 3 px
    per pair (3 px search radius): over 75 % of the located beads are tracked."""
    out, truth = filmed
    with h5py.File(out, "r") as file:
        rest, moving = acquisitions(file)
        ptv = file["acquisitions/0000/ptv"]
        assert ptv["pair"].shape == ptv["col"].shape and ptv["found_a"].shape == (3,)
        settings = json.loads(file["acquisitions/0000"].attrs["ptv_settings"])
    assert settings == {"max_displacement_px": TRACK_MAX_DISPLACEMENT_PX, "guess": "piv"}
    assert len(rest.tracks) == 2 and len(moving.tracks) == 3
    for tracks, fld in zip(moving.tracks, moving.fields, strict=True):
        assert tracks.col.size > 0.75 * tracks.found[0]
        assert (tracks.dt_s, tracks.time_s) == pytest.approx((fld.dt_s, fld.time_s))
        assert tracks.geometry == fld.geometry
    radius = moving.tracks[0].geometry.moving_wall_radius_m
    gap = moving.tracks[0].geometry.gap_m
    wall = radius * moving.attrs["omega_rad_s"]
    profile = bead_profile(moving.tracks, bead_edges(moving.tracks))
    s, v_theta = _own_velocity(truth, radius, gap)
    assert profile.counts.size == 16 and np.all(profile.counts > 50)
    for k, s_bin in enumerate(profile.s):
        near = np.abs(s - s_bin) < 0.05
        own = np.polyval(np.polyfit(s[near], v_theta[near], 1), s_bin)
        assert abs(profile.v_theta_m_s[k] - own) < 0.01 * wall, (s_bin, k)


def test_the_report_adds_the_per_grain_tracking(filmed: tuple[Path, np.ndarray]) -> None:
    """imaging_view reduces the stored beads (the rest pairs' tracking noise subtracted);
    the summary gets the tracking's table; fig. 2b and 4a draw it beside PIV."""
    out, _ = filmed
    with h5py.File(out, "r") as file:
        view = imaging_view(file, "/", None)
    (step,) = view.steps
    assert step.ptv is not None and view.ptv_noise_m2 is not None and view.ptv_noise_m2 > 0
    assert np.all(step.ptv.noise_m2_s2 > 0)
    np.testing.assert_allclose(step.ptv.t_m2_s2, step.ptv.raw_m2_s2 - step.ptv.noise_m2_s2)
    # every bead in view (~900) but those cut by the frame's edges or the walls
    assert 700 < step.beads_per_pair < 1000
    assert not any("tracked pairs of the raft at rest" in note for note in view.notes)
    text = imaging_markdown(view, [])
    assert "Per-grain tracking of the same pairs" in text
    section = text.split("Per-grain tracking of the same pairs")[1].split("Statistical")[0]
    header, _, row = [line for line in section.splitlines() if line.startswith("|")]
    cells = [cell.strip() for cell in row.split("|")[1:-1]]
    assert len(cells) == header.count("|") - 1 == 9
    assert all(cell not in ("", "-", "nan") for cell in cells), row
    v_1 = float(cells[4].split(" ± ")[0])             # v_1/(R Omega) next to the wall
    assert v_1 == pytest.approx(1.0 - float(cells[3]), abs=0.02)   # ~ linear profile
    for make in (imaging_figures.fig2b, imaging_figures.fig4a):
        fig = make(view)
        labels = [text.get_text() for text in fig.axes[0].get_legend().get_texts()]
        assert "PIV" in labels and "per-grain tracking" in labels, labels
        imaging_figures.plt.close(fig)
    fig = imaging_figures.fig4b(view)
    labels = [text.get_text() for text in fig.axes[0].get_legend().get_texts()]
    assert any(label.startswith("per-grain tracking") for label in labels), labels
    imaging_figures.plt.close(fig)
    # without the beads nothing of the tracking is said or drawn
    for plain in view.steps:
        plain.ptv = None
    assert "Per-grain tracking" not in imaging_markdown(view, [])
    fig = imaging_figures.fig2b(view)
    assert "per-grain tracking" not in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    imaging_figures.plt.close(fig)


def test_without_tracked_pairs_at_rest_the_tracking_floor_is_zero_and_said(
        filmed: tuple[Path, np.ndarray], tmp_path: Path) -> None:
    out, _ = filmed
    copy = tmp_path / "no-rest-tracks.h5"
    shutil.copyfile(out, copy)
    with h5py.File(copy, "r+") as file:
        del file["acquisitions/rest/ptv"]
        view = imaging_view(file, "/", None)
    (step,) = view.steps
    assert view.ptv_noise_m2 == 0.0 and step.ptv is not None
    assert np.all(step.ptv.noise_m2_s2 == 0.0)
    np.testing.assert_array_equal(step.ptv.t_m2_s2, step.ptv.raw_m2_s2)
    assert any("no tracked pairs of the raft at rest" in note for note in view.notes)
    text = imaging_markdown(view, [])
    assert "no noise floor subtracted" in text and "- no tracked pairs of the raft" in text


def test_the_imaging_procedure_runs_and_the_report_draws_its_six_figures(
        tmp_path: Path) -> None:
    out = tmp_path / "imaging.h5"
    sets = [arg for key, value in SHORT.items() for arg in ("--set", f"{key}={value}")]
    ran = CliRunner().invoke(main, ["run", "imaging", *sets, "--out", str(out), "--quiet",
                                    "--seed", "2"])
    assert ran.exit_code == 0, ran.output
    with h5py.File(out, "r") as file:
        found = acquisitions(file["samples/phi_0.74/torque-steps"])
        assert [a.name for a in found] == ["rest", "0000", "0001"]
        group = file["samples/phi_0.74/torque-steps"]
        assert group.attrs["kind"] == "sweep" and group.attrs["step_kind"] == "acquire"
        assert "frames" not in group["acquisitions/0001"]          # keep_frames: false
        assert not group["acquisitions/0001"].attrs["frames_kept"]
    folder = tmp_path / "report"
    reported = CliRunner().invoke(main, ["report", str(out), "--out", str(folder)])
    assert reported.exit_code == 0, reported.output
    for stem in FIGURES:
        assert (folder / f"{stem}.png").stat().st_size > 10_000
        assert (folder / f"{stem}.pdf").is_file()
    summary = (folder / "summary.md").read_text(encoding="utf-8")
    assert "## Imaging: phi_0.74/torque-steps" in summary
    assert "absent by construction" in summary and "bootstrap over pairs" in summary
    assert "I_c* = 2e-4" in summary and "beta = 1.25" in summary
    assert "Per-grain tracking of the same pairs" in summary      # tracking: on by default
    assert "no tracked pairs of the raft at rest" not in summary
    section = summary.split("## Imaging")[1]
    rows = [line for line in section.splitlines() if line.startswith(("| 0 |", "| 1 |"))]
    for row in rows[:2]:          # the table per torque: M, Omega, tau, pairs, ..., delta, A
        cells = [cell.strip() for cell in row.split("|")[1:11]]
        assert all(cell not in ("", "-", "nan") for cell in cells), row


def test_fig4b_takes_the_tracked_beads_inertial_number_from_their_own_profile() -> None:
    """A tracked profile v_theta = R Omega (1 - s): I_c = gamma_l t_c with
    gamma_l = -r d(v_theta/r)/dr = R Omega (1/e + (1 - s)/r), within 0.5 %; bins whose T is
    not above its floor are left out."""
    from types import SimpleNamespace

    radius, gap, omega, t_c = 0.030, 0.0045, 2.0, 7e-4
    s = (np.arange(16) + 0.5) / 16
    t_m2_s2 = np.full(16, 1e-8)
    t_m2_s2[3] = -1e-9
    profile = SimpleNamespace(s=s, v_theta_m_s=radius * omega * (1 - s), t_m2_s2=t_m2_s2)
    geometry = SimpleNamespace(moving_wall_radius_m=radius, gap_m=gap)
    step = SimpleNamespace(ptv=profile,
                           acquisition=SimpleNamespace(tracks=[SimpleNamespace(geometry=geometry)]))
    i_c, t = imaging_figures.bead_points(step, t_c)
    kept = np.delete(s, 3)
    expected = radius * omega * (1 / gap + (1 - kept) / (radius + gap * kept)) * t_c
    assert t.size == 15 and np.all(t == 1e-8)
    np.testing.assert_allclose(i_c, expected, rtol=5e-3)
