"""Lubrication between neighbouring disks: the force law, an approach against its exact
solution, the time-step limit, validation, and bit-identity when it is off."""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numba
import numpy as np
import pytest

from granular_raft.instrument.rafts.calibrated.table import physics_key
from granular_raft.instrument.rafts.dem import layout as L
from granular_raft.instrument.rafts.dem.contact import contact_coeffs, damping_ratio, pair_contact
from granular_raft.instrument.rafts.dem.engine import DemRaft
from granular_raft.instrument.rafts.dem.lubrication import lubrication_args
from granular_raft.instrument.rafts.dem.sizes import sphere_mass_kg
from granular_raft.instrument.rafts.dem.timestep import DEFAULT_LIMIT_FRACTION, Z_MAX
from granular_raft.instrument.scenes.load import load_scene
from granular_raft.instrument.validation import ConfigError

from .conftest import make_cfg, mid_radius

R = 70e-6
ETA = 1.8e-3  # Pa s, conftest.LIQUID
QUIET = dict(friction=0.0, cohesion_force_factor=0.0, drag_factor=0.0,
             rotational_drag_factor=0.0)


def one_disk_raft(**raft: object) -> DemRaft:
    """A raft of one disk at mid-gap (for its parameter vector and time step)."""
    cfg = make_cfg(**raft)
    rm = mid_radius(cfg)
    th = 0.5 * cfg.sector_angle_rad
    return DemRaft.from_disks(cfg, [[rm * math.cos(th), rm * math.sin(th)]], [R])


def coeffs(**raft: object) -> tuple:
    """(contact constants, lubrication argument) of a scene's pair kernel."""
    prm = one_disk_raft(**raft).prm
    return tuple(contact_coeffs(prm)), lubrication_args(prm)


def force_x(c: tuple, ri: float, rj: float, gap: float, v_rel_x: float, v_rel_y: float = 0.0
            ) -> tuple[float, float, bool]:
    """(fx, fy, touch) on i of a pair along x at surface gap ``gap`` (m, < 0: overlap);
    ``c`` from coeffs."""
    dx = ri + rj + gap
    fx, fy, _, _, _, _, _, touch = pair_contact(dx, 0.0, dx * dx, ri, rj, v_rel_x, v_rel_y,
                                                0.0, 0.0, 1e9, 0.0, 0.0, 1e-7, c[0], c[1])
    return fx, fy, touch


@pytest.mark.parametrize("gap_frac", [0.002, 0.01, 0.03, 0.049])
@pytest.mark.parametrize("speed", [1e-3, -2e-3])
def test_force_is_the_two_sphere_squeeze_film_law(gap_frac: float, speed: float) -> None:
    """F = 6 pi eta a_r^2 v / h against approach (and separation), factor 1."""
    c = coeffs(lubrication_factor=1.0, **QUIET)
    ri, rj = R, 0.7 * R
    gap = gap_frac * (ri + rj)
    ar = ri * rj / (ri + rj)
    fx, fy, touch = force_x(c, ri, rj, gap, speed)
    expected = -6.0 * math.pi * ETA * ar * ar * speed / gap
    assert fx == pytest.approx(expected, rel=1e-9)
    assert fy == 0.0 and not touch


def test_force_is_normal_cut_off_and_regularised() -> None:
    c = coeffs(lubrication_factor=0.5, lubrication_min_gap_frac=0.002, **QUIET)
    ri = rj = R
    xi_min = 0.5 * 6.0 * math.pi * ETA * (0.5 * R) ** 2 / (0.002 * 2 * R)
    # sliding past each other: no lubrication force (normal term only)
    assert force_x(c, ri, rj, 0.01 * 2 * R, 0.0, 1e-3)[:2] == (0.0, 0.0)
    # beyond the range: nothing
    assert force_x(c, ri, rj, 0.051 * 2 * R, 1e-3)[:2] == (0.0, 0.0)
    # below the smallest gap: xi(h_min)
    assert force_x(c, ri, rj, 0.0005 * 2 * R, 1e-3)[0] == pytest.approx(-xi_min * 1e-3,
                                                                          rel=1e-9)
    # in overlap: the spring-dashpot of the same pair without lubrication, plus xi(h_min) v
    dry = coeffs(**QUIET)
    overlap = -1e-3 * 2 * R
    wet_fx, _, touch = force_x(c, ri, rj, overlap, 1e-3)
    dry_fx, _, _ = force_x(dry, ri, rj, overlap, 1e-3)
    assert touch and wet_fx - dry_fx == pytest.approx(-xi_min * 1e-3, rel=1e-9)


def sliding(c: tuple, ri: float, rj: float, gap: float, v_t: float, wi: float = 0.0,
            wj: float = 0.0) -> tuple[float, float, float, float, bool]:
    """(fx, fy, ti, tj, touch) of a pair along x (t = +y) at surface gap ``gap`` (m), i
    sliding at ``v_t`` (m/s) along +y relative to j, spins wi, wj (rad/s)."""
    dx = ri + rj + gap
    fx, fy, ti, tj, _, _, _, touch = pair_contact(dx, 0.0, dx * dx, ri, rj, 0.0, v_t, wi, wj,
                                                  1e9, 0.0, 0.0, 1e-7, c[0], c[1])
    return fx, fy, ti, tj, touch


def xi_t(factor: float, ri: float, rj: float, h: float) -> float:
    """Jeffrey & Onishi's leading sliding resistance, written from the paper's form
    6 pi eta a_i 4 l (2 + l + 2 l^2) / (15 (1 + l)^3) ln(1 / xi), l = a_j / a_i,
    xi = 2 h / (a_i + a_j)."""
    lam = rj / ri
    y_a = 4.0 * lam * (2.0 + lam + 2.0 * lam * lam) / (15.0 * (1.0 + lam) ** 3)
    return factor * 6.0 * math.pi * ETA * ri * y_a * math.log((ri + rj) / (2.0 * h))


@pytest.mark.parametrize("gap_frac", [0.002, 0.02, 0.049])
@pytest.mark.parametrize("ratio", [1.0, 0.7])
def test_sliding_pair_feels_the_two_sphere_shearing_film(gap_frac: float, ratio: float) -> None:
    """F_t = -xi_t v_t along t on i (the opposite on j), torques l_i F_t and l_j F_t at the
    gap's mid-point; for equal spheres xi_t = f 6 pi eta (a / 6) ln(a / h)."""
    c = coeffs(lubrication_factor=0.5, lubrication_tangential=True, **QUIET)
    ri, rj = R, ratio * R
    gap = gap_frac * (ri + rj)
    fx, fy, ti, tj, touch = sliding(c, ri, rj, gap, 2e-3)
    expected = -xi_t(0.5, ri, rj, gap) * 2e-3
    if ratio == 1.0:
        assert expected == pytest.approx(-0.5 * 6 * math.pi * ETA * R / 6 * math.log(R / gap)
                                         * 2e-3, rel=1e-12)
    assert fy == pytest.approx(expected, rel=1e-9) and fx == 0.0 and not touch
    assert ti == pytest.approx((ri + 0.5 * gap) * expected, rel=1e-9)
    assert tj == pytest.approx((rj + 0.5 * gap) * expected, rel=1e-9)
    # the sliding velocity includes the spins: rolling on each other without sliding
    # (w_i l_i + w_j l_j = -v_t) feels no shearing film
    li, lj = ri + 0.5 * gap, rj + 0.5 * gap
    assert sliding(c, ri, rj, gap, 2e-3, -1e-3 / li, -1e-3 / lj)[1] == pytest.approx(
        0.0, abs=1e-12 * abs(expected))
    # beyond the range nothing; without the switch no tangential force at all
    assert sliding(c, ri, rj, 0.051 * (ri + rj), 2e-3)[:4] == (0.0, 0.0, 0.0, 0.0)
    normal_only = coeffs(lubrication_factor=0.5, **QUIET)
    assert sliding(normal_only, ri, rj, gap, 2e-3)[:4] == (0.0, 0.0, 0.0, 0.0)


def test_shearing_film_in_overlap_adds_to_friction_outside_its_cap() -> None:
    """In overlap xi_t(h_min) v_t acts on top of the Coulomb-capped friction."""
    fr = dict(QUIET, friction=0.1)
    wet = coeffs(lubrication_factor=0.5, lubrication_tangential=True, **fr)
    dry = coeffs(**fr)
    overlap = -1e-3 * 2 * R
    w_fx, w_fy, w_ti, _, w_touch = sliding(wet, R, R, overlap, 0.05)
    d_fx, d_fy, d_ti, _, d_touch = sliding(dry, R, R, overlap, 0.05)
    assert w_touch and d_touch
    film = -xi_t(0.5, R, R, 1e-3 * 2 * R) * 0.05
    assert w_fy - d_fy == pytest.approx(film, rel=1e-9)
    assert abs(d_fy) == pytest.approx(0.1 * abs(d_fx), rel=1e-9)  # friction at its cap
    assert abs(w_fy) > abs(d_fy) and w_ti - d_ti == pytest.approx((R - 0.5 * overlap) * film,
                                                                  rel=1e-9)


def test_sliding_pair_loses_energy_and_keeps_its_momenta() -> None:
    """Two free disks passing each other at a small gap: the film turns sliding into spin
    and heat; kinetic energy only falls, linear and angular momentum (orbit + spin,
    I = 0.4 m a^2) are conserved to rounding."""
    cfg = make_cfg(lubrication_factor=1.0, lubrication_tangential=True, **QUIET)
    rm = mid_radius(cfg)
    th = 0.5 * cfg.sector_angle_rad
    e_r = np.array([math.cos(th), math.sin(th)])
    e_t = np.array([-e_r[1], e_r[0]])
    gap0 = 0.01 * 2 * R
    xy = np.array([(rm - R - gap0 / 2) * e_r, (rm + R + gap0 / 2) * e_r])
    vel = np.array([0.5e-3 * e_t, -0.5e-3 * e_t])
    raft = DemRaft.from_disks(cfg, xy, [R, R], velocities=vel)
    m = sphere_mass_kg(np.array([2 * R]), 1050.0)[0]

    def momenta() -> tuple[np.ndarray, float, float]:
        s = raft.state()
        p = m * s.velocities_m_s.sum(axis=0)
        x, v = s.positions_m, s.velocities_m_s
        orbit = m * float(np.sum(x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]))
        spin = 0.4 * m * R * R * float(np.sum(s.spins_rad_s))
        return p, orbit + spin, float(np.sum(s.spins_rad_s ** 2))

    p0, l0, _ = momenta()
    res = raft.run(400, raft.dt_s, 0.0, sample_every=1)
    p1, l1, spins2 = momenta()
    ke = res.samples[:, L.S_KE]
    assert np.all(np.diff(ke) <= 1e-12 * ke[0]) and ke[-1] < 0.999 * ke[0]
    assert spins2 > 0.0  # the film spun them up
    assert np.allclose(p1, p0, atol=1e-9 * m * 1e-3)
    assert l1 == pytest.approx(l0, rel=1e-9)


def test_attraction_does_not_turn_repulsive_beyond_its_range() -> None:
    """Lubrication reaching further than the capillary attraction: between the two ranges
    only lubrication acts (no extrapolated negative attraction)."""
    c = coeffs(lubrication_factor=1.0, lubrication_range_frac=0.2, friction=0.0,
               cohesion_force_factor=0.05, cohesion_range_frac=0.05)
    gap = 0.1 * 2 * R
    assert force_x(c, R, R, gap, 0.0)[0] == 0.0
    assert force_x(c, R, R, gap, 1e-3)[0] == pytest.approx(
        -6.0 * math.pi * ETA * (0.5 * R) ** 2 * 1e-3 / gap, rel=1e-9)
    # within the capillary range the attraction is as without lubrication
    near = 0.02 * 2 * R
    dry = coeffs(friction=0.0, cohesion_force_factor=0.05, cohesion_range_frac=0.05)
    assert force_x(c, R, R, near, 0.0)[0] == force_x(dry, R, R, near, 0.0)[0] > 0.0


def head_on_pair(cfg, speed: float, gap0: float) -> DemRaft:
    """Two equal disks of ``cfg`` at gap ``gap0`` (m), closing at ``speed`` (m/s)."""
    rm = mid_radius(cfg)
    th = 0.5 * cfg.sector_angle_rad
    e_r = np.array([math.cos(th), math.sin(th)])
    xy = np.array([(rm - R - gap0 / 2) * e_r, (rm + R + gap0 / 2) * e_r])
    vel = np.array([0.5 * speed * e_r, -0.5 * speed * e_r])
    return DemRaft.from_disks(cfg, xy, [R, R], velocities=vel)


def approach(factor: float, speed: float, gap0: float, steps: int):
    """Two equal disks launched head-on at relative speed ``speed`` from gap ``gap0``."""
    cfg = make_cfg(lubrication_factor=factor, restitution=0.6, **QUIET)
    th = 0.5 * cfg.sector_angle_rad
    e_r = np.array([math.cos(th), math.sin(th)])
    raft = head_on_pair(cfg, speed, gap0)
    gaps, speeds = [], []
    res = None
    for _ in range(steps):
        res = raft.run(1, raft.dt_s, 0.0, sample_every=1)
        s = raft.state()
        gaps.append(float(np.linalg.norm(s.positions_m[1] - s.positions_m[0]) - 2 * R))
        speeds.append(float((s.velocities_m_s[0] - s.velocities_m_s[1]) @ e_r))
    return np.array(gaps), np.array(speeds), raft, res


def test_approach_follows_the_exact_solution_and_never_touches() -> None:
    """m_eff dv/dt = -(C / h) v with dh/dt = -v gives v(h) = v0 + (C / m_eff) ln(h / h0):
    the pair stops at h0 exp(-m_eff v0 / C) (exact while h > h_min, no drag). The
    integrator's resistance acts on the half-step velocity, a first-order lag: the stopping
    gap is 0.8 % long at the default dt (0.4 % at dt / 2, 0.25 % at dt / 4)."""
    m_eff = 0.5 * sphere_mass_kg(np.array([2 * R]), 1050.0)[0]
    coef = 6.0 * math.pi * ETA * (0.5 * R) ** 2
    gap0 = 0.04 * 2 * R
    speed = 2.0 * coef / m_eff  # stops at gap0 / e^2, well above h_min = 0.001 (2 R)
    gaps, speeds, raft, _ = approach(1.0, speed, gap0, 700)
    h_stop = gap0 * math.exp(-m_eff * speed / coef)
    assert gaps.min() > h_stop
    assert gaps[-1] == pytest.approx(h_stop, rel=0.015)
    moving = speeds > 0.05 * speed
    predicted = speed + coef / m_eff * np.log(gaps[moving] / gap0)
    assert np.max(np.abs(speeds[moving] - predicted)) < 0.01 * speed
    assert np.all(speeds >= 0.0)  # never separates: lubrication only dissipates


def test_without_lubrication_the_same_launch_collides() -> None:
    m_eff = 0.5 * sphere_mass_kg(np.array([2 * R]), 1050.0)[0]
    coef = 6.0 * math.pi * ETA * (0.5 * R) ** 2
    gaps, speeds, _, _ = approach(0.0, 2.0 * coef / m_eff, 0.04 * 2 * R, 400)
    assert gaps.min() < 0.0 and speeds[-1] < 0.0  # touched and bounced off


def launch(factor: float, speed: float, gap0: float, steps: int):
    """Samples of one run of two equal disks launched head-on (relative speed, gap in SI)."""
    cfg = make_cfg(lubrication_factor=factor, **QUIET)
    raft = head_on_pair(cfg, speed, gap0)
    return raft.run(steps, raft.dt_s, 0.0, sample_every=1).samples


def test_kinetic_energy_of_a_free_approaching_pair_only_decreases() -> None:
    m_eff = 0.5 * sphere_mass_kg(np.array([2 * R]), 1050.0)[0]
    coef = 0.5 * 6.0 * math.pi * ETA * (0.5 * R) ** 2  # factor 0.5
    samples = launch(0.5, 3.0 * coef / m_eff, 0.04 * 2 * R, 700)
    ke = samples[:, L.S_KE]
    assert not np.any(samples[:, L.S_CONTACTS] > 0)
    assert np.all(np.diff(ke) <= 0.0)
    assert ke[-1] < 1e-3 * ke[0]


def test_a_lubricated_collision_keeps_less_energy_than_a_dry_one() -> None:
    """Launched fast enough to reach the spring (past h_min), the pair leaves the contact
    with less kinetic energy than the dry pair (restitution 0.6) does."""
    m_eff = 0.5 * sphere_mass_kg(np.array([2 * R]), 1050.0)[0]
    coef = 0.5 * 6.0 * math.pi * ETA * (0.5 * R) ** 2
    wet = launch(0.5, 12.0 * coef / m_eff, 0.04 * 2 * R, 600)
    dry = launch(0.0, 12.0 * coef / m_eff, 0.04 * 2 * R, 600)
    assert np.any(wet[:, L.S_CONTACTS] > 0) and np.any(dry[:, L.S_CONTACTS] > 0)
    assert dry[-1, L.S_KE] == pytest.approx(0.36 * dry[0, L.S_KE], rel=0.02)
    assert wet[-1, L.S_KE] < 0.5 * dry[-1, L.S_KE]


def test_time_step_is_lowered_where_lubrication_dominates() -> None:
    """Factor 2 at h_min = 1e-5 (a_i + a_j): the lubrication rate sets the limit and the
    default dt drops to DEFAULT_LIMIT_FRACTION of it, below t_c / dt_safety_factor."""
    dry = one_disk_raft(**QUIET)
    wet = one_disk_raft(lubrication_factor=2.0, lubrication_min_gap_frac=1e-5, **QUIET)
    m = dry.m_min_kg
    k = dry.cfg.stiffness_n_m
    gn = 2.0 * damping_ratio(dry.cfg.restitution) * math.sqrt(k * 0.5 * m)
    xi = 2.0 * 6.0 * math.pi * ETA * (4.0 / 27.0) * R / 1e-5
    lam_k = Z_MAX * 2.0 * k / m
    lam_c = Z_MAX * 2.0 * (gn + xi) / m
    limit = (math.sqrt(lam_c**2 + 4.0 * lam_k) - lam_c) / lam_k
    assert wet.dt_limit_s == pytest.approx(limit, rel=1e-12)
    assert wet.dt_s == pytest.approx(DEFAULT_LIMIT_FRACTION * limit, rel=1e-12)
    assert dry.dt_s == pytest.approx(dry.contact_time_s / 50.0, rel=1e-12)
    assert wet.dt_s < 0.1 * dry.dt_s
    with pytest.raises(ValueError, match="stability limit"):
        one_disk_raft(lubrication_factor=2.0, lubrication_min_gap_frac=1e-5, dt_s=dry.dt_s,
                      **QUIET)


def test_lowered_time_step_is_stable_at_the_smallest_gap() -> None:
    """Two disks inside h_min, at the strongest lubrication: the relative speed decays
    without overshoot (an unstable step would flip its sign)."""
    cfg = make_cfg(lubrication_factor=2.0, lubrication_min_gap_frac=1e-4, **QUIET)
    rm = mid_radius(cfg)
    th = 0.5 * cfg.sector_angle_rad
    e_r = np.array([math.cos(th), math.sin(th)])
    gap0 = 0.5e-4 * 2 * R
    xy = np.array([(rm - R - gap0 / 2) * e_r, (rm + R + gap0 / 2) * e_r])
    vel = np.array([-1e-4 * e_r, 1e-4 * e_r])  # separating slowly: stays inside h_min
    raft = DemRaft.from_disks(cfg, xy, [R, R], velocities=vel)
    res = raft.run(200, raft.dt_s, 0.0, sample_every=1)
    ke = res.samples[:, L.S_KE]
    v = raft.state().velocities_m_s
    assert np.all(np.isfinite(ke)) and np.all(np.diff(ke) <= 1e-12 * ke[0])
    assert float((v[1] - v[0]) @ e_r) > 0.0 and ke[-1] < 1e-3 * ke[0]


@pytest.mark.parametrize("key, value, allowed", [
    ("lubrication_factor", -0.1, ">= 0 and <= 2"),
    ("lubrication_factor", 2.5, ">= 0 and <= 2"),
    ("lubrication_range_frac", 0.0, "> 0 and <= 0.5"),
    ("lubrication_range_frac", 0.6, "> 0 and <= 0.5"),
    ("lubrication_min_gap_frac", 0.2, ">= 1e-05 and <= 0.1"),
    ("lubrication_min_gap_frac", 0.0, ">= 1e-05 and <= 0.1"),
])
def test_bad_values_name_the_field_and_the_range(key: str, value: float, allowed: str) -> None:
    with pytest.raises(ConfigError) as err:
        make_cfg(**{key: value})
    assert f"raft.{key} = {value}" in str(err.value) and allowed in str(err.value)


def test_smallest_gap_must_be_below_the_range() -> None:
    with pytest.raises(ConfigError) as err:
        make_cfg(lubrication_factor=0.5, lubrication_range_frac=0.01,
                 lubrication_min_gap_frac=0.02)
    assert "raft.lubrication_min_gap_frac" in str(err.value)
    assert "below lubrication_range_frac (0.01)" in str(err.value)
    # switched off, the pair of fields is not checked (they are not used)
    assert make_cfg(lubrication_range_frac=0.01, lubrication_min_gap_frac=0.02)


def fingerprint(**raft: object) -> str:
    """sha256 of the state and samples of a short sheared run of a packed sector, seed 7."""
    cfg = make_cfg(**raft)
    dem = DemRaft.from_config(cfg, 7)
    res = dem.advance(1500 * dem.dt_s, 1.0, lambda r: 0.03 * (0.0345 - r) / 0.0045,
                      sample_every=100)
    s = dem.state()
    digest = hashlib.sha256()
    for a in (s.positions_m, s.velocities_m_s, s.spins_rad_s, res.samples):
        digest.update(np.ascontiguousarray(a).tobytes())
    return digest.hexdigest()


def test_switched_off_its_fields_change_no_bit() -> None:
    """Off (factor 0) the mechanism is compiled out: the fields at their defaults, given
    explicitly, or set to other values change nothing. (That the off path equals the engine
    before lubrication was checked once, by hashes from both builds on one machine; hashes
    are not portable across CPUs and compilers, so they are not a test.)"""
    cohesive = dict(surface_fraction=0.76, cohesion_force_factor=0.5, rolling_friction=0.05)
    plain = dict(surface_fraction=0.74, cohesion_force_factor=0.0)
    explicit = dict(lubrication_factor=0.0, lubrication_range_frac=0.05,
                    lubrication_min_gap_frac=1e-3)
    reference = fingerprint(**cohesive)
    assert fingerprint(**cohesive, **explicit) == reference
    assert fingerprint(**plain, lubrication_range_frac=0.3,
                       lubrication_min_gap_frac=0.05) == fingerprint(**plain)
    # and the check can fail: switched on, the same run differs
    assert fingerprint(**cohesive, lubrication_factor=0.5) != reference


def test_physics_key_ignores_lubrication_while_it_is_off() -> None:
    sectors = load_scene("raft-dem-0.76").raft.sectors
    assert physics_key(sectors) == "4c047e07273e9e627dd87b77d4d00451"

    def changed(**fields: float) -> str:
        return physics_key({g: dataclasses.replace(c, **fields) for g, c in sectors.items()})

    assert changed(lubrication_range_frac=0.2, lubrication_min_gap_frac=0.01) == (
        "4c047e07273e9e627dd87b77d4d00451")
    on = changed(lubrication_factor=0.5)
    assert on != "4c047e07273e9e627dd87b77d4d00451"
    assert changed(lubrication_factor=0.5, lubrication_min_gap_frac=0.01) != on
    # the tangential term is part of the mechanism: ignored while it is off, keyed when on
    assert changed(lubrication_tangential=True) == "4c047e07273e9e627dd87b77d4d00451"
    assert changed(lubrication_factor=0.5, lubrication_tangential=True) != on


def test_lubricated_run_is_bit_identical_on_one_or_two_threads() -> None:
    """A cohesive sheared sector with lubrication reaching beyond the capillary range."""
    states = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        cfg = make_cfg(surface_fraction=0.76, lubrication_factor=0.5,
                       lubrication_range_frac=0.1)
        dem = DemRaft.from_config(cfg, 7)
        res = dem.advance(1500 * dem.dt_s, 1.0, lambda r: 0.03 * (0.0345 - r) / 0.0045,
                          sample_every=100)
        states.append((dem.state(), res))
    (s1, r1), (s2, r2) = states
    assert np.array_equal(s1.positions_m, s2.positions_m)
    assert np.array_equal(s1.velocities_m_s, s2.velocities_m_s)
    assert np.array_equal(r1.samples, r2.samples)
