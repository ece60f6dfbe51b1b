"""Per-grain tracking (protocols/analysis/imaging/ptv.py) on rendered frames of known motion."""

from __future__ import annotations

import numpy as np
import pytest
from test_imaging_render import annulus_scene

from granular_raft.protocols.analysis.imaging.ptv import (
    bead_diameter_px,
    bead_noise_variance,
    bead_profile,
    track_pair,
)

DT_S = 1e-3


@pytest.fixture(scope="module")
def scene():  # the tests' own renderer (test_imaging_render.py)
    return annulus_scene(np.random.default_rng(11), extra_theta=0.08)


def _pair(scene, rng, dtheta):
    a = scene.frame(rng, 0.0)
    b = scene.frame(rng, dtheta)
    return a, b, scene.meta(0.0, 0), scene.meta(DT_S, 1)


def test_the_diameter_is_the_odd_pixel_count_of_a_bead(scene) -> None:
    assert bead_diameter_px(scene.meta(0.0, 0)) == 5  # 140 um at 30 um per pixel: 4.7 px


def _rigid(scene, refine: bool):
    """Tracks of a rigid turn of 1.3 px at mid-gap, and the noise floors at rest and of a
    turn of 0.48 px (m^2)."""
    rng = np.random.default_rng(5)
    r_mid = scene.radius_m + scene.gap_m / 2
    turn = 1.3 * scene.pixel_m / r_mid  # rad
    tracks = [track_pair(*_pair(scene, rng, turn), refine=refine) for _ in range(3)]
    at_rest = bead_noise_variance([track_pair(*_pair(scene, rng, 0.0), refine=refine)
                                   for _ in range(2)])
    moving = bead_noise_variance([track_pair(*_pair(scene, rng, 0.37 * turn), refine=refine)
                                  for _ in range(2)])
    return turn, tracks, at_rest, moving


@pytest.fixture(scope="module")
def refined(scene):
    return _rigid(scene, refine=True)


def test_a_rigid_turn_is_tracked_bead_by_bead_within_a_hundredth_of_a_pixel(scene,
                                                                          refined) -> None:
    """The raft turned rigidly by 1.3 px at mid-gap: every bin's mean azimuthal displacement
    within 0.01 px of the imposed one (measured: 0.0009 to 0.0059 px, the largest in the bin
    at the moving wall's edge); the image match has no pixel locking, so the floor of beads
    that move (a turn of 0.48 px) is that of a raft at rest within 30 % (measured 0.035 and
    0.030 px rms), a small fraction of a pixel.
    (On the DEM raft's frames, with a localised profile, benchmarks/imaging_accuracy.py
    compares the tracked profile with the grains' own.)"""
    turn, tracks, at_rest, moving = refined
    assert 0.0 < np.sqrt(at_rest) < 0.05 * scene.pixel_m
    assert abs(np.sqrt(moving / at_rest) - 1.0) < 0.3
    edges = np.linspace(0.0, 1.0, 6)
    profile = bead_profile(tracks, edges, noise_m2=moving)
    r = scene.radius_m + profile.s * scene.gap_m
    expected_px = turn * r / scene.pixel_m
    got_px = profile.v_theta_m_s * DT_S / scene.pixel_m
    assert np.all(profile.counts > 150)
    assert np.abs(got_px - expected_px).max() < 0.01, got_px - expected_px
    # a rigid turn has no fluctuations: T stays below the floor in every bin
    assert np.all(np.abs(profile.t_m2_s2) < profile.noise_m2_s2)


def test_matching_the_image_beats_the_centroids_by_a_factor_five(scene, refined) -> None:
    """Without the refinement the displacement is the difference of trackpy's centroids,
    whose pixel locking makes the floor of moving beads several times that of the image
    match (measured 0.28 px rms against 0.035)."""
    _, _, _, centroids = _rigid(scene, refine=False)
    assert np.sqrt(centroids) > 5.0 * np.sqrt(refined[3])


def test_a_pair_in_the_wrong_order_is_refused(scene) -> None:
    a, b, meta_a, meta_b = _pair(scene, np.random.default_rng(1), 0.0)
    with pytest.raises(ValueError, match="must follow"):
        track_pair(b, a, meta_b, meta_a)


def test_a_search_radius_that_is_not_a_positive_number_is_refused(scene) -> None:
    a, b, meta_a, meta_b = _pair(scene, np.random.default_rng(2), 0.0)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="max_displacement_px"):
            track_pair(a, b, meta_a, meta_b, max_displacement_px=bad)


def test_a_wild_guess_loses_the_beads_it_misleads_and_no_more(scene) -> None:
    """A guess far outside the frame (a wild PIV vector) is cut at the frame's size: the
    search then finds nothing near it, the refinement drops those beads, the others (guessed
    well) are tracked as before."""
    a, b, meta_a, meta_b = _pair(scene, np.random.default_rng(3), 0.0)

    def wild(col, row):
        far = np.where(col < np.median(col), 1e9, 0.0)
        return far, np.zeros_like(row)

    honest = track_pair(a, b, meta_a, meta_b)
    misled = track_pair(a, b, meta_a, meta_b, guess=wild)
    assert 0 < misled.col.size < honest.col.size
    assert np.all(np.abs(misled.dcol) < 0.3) and np.all(np.abs(misled.drow) < 0.3)
