"""The DEM-calibrated raft: the fit of its table, its scene and its place on the rheometer.

Tables here are synthetic: each point's stress is a known law's exact march across that gap
(solve_gap, no liquid; the Bingham law of TAU_0_N_M and ETA_S_N_S_M unless a test gives
others), so that the fit has a known answer.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from granular_raft.instrument.emulator import Emulator
from granular_raft.instrument.flowcurve.spec import (
    capillary_time_s,
    fixed_wall_radius_m,
    moving_wall_radius_m,
    wall_speed_rad_s,
)
from granular_raft.instrument.rafts.bingham.model import BinghamRaft
from granular_raft.instrument.rafts.calibrated import table as table_module
from granular_raft.instrument.rafts.calibrated.fit import FitError, GapModel, fit_bingham, fit_law
from granular_raft.instrument.rafts.calibrated.model import (
    OWN_FIELDS,
    DemCalibratedRaft,
    calibrated_sectors,
)
from granular_raft.instrument.rafts.calibrated.table import (
    CalibrationPoint,
    CalibrationTable,
    GapCurve,
    TableError,
    physics_key,
    read_table,
    write_table,
)
from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.scenes.load import load_scene
from granular_raft.instrument.validation import ConfigError, load_yaml

SIGMA_N_M = 5.9e-3
T_C_S = 6.99e-4
TAU_0_N_M = 0.008 * SIGMA_N_M  # raft-bingham-0.76's assumption
ETA_S_N_S_M = 100.9 * SIGMA_N_M * T_C_S  # the paper's law at phi = 0.76
RATES = (2e-4, 1e-3, 3e-3)
FITS = 50
CYLINDER_M, GAP_M = 0.030, 0.0045
RADII = {"inner": (CYLINDER_M, CYLINDER_M - GAP_M), "outer": (CYLINDER_M, CYLINDER_M + GAP_M)}


BINGHAM = (TAU_0_N_M, ETA_S_N_S_M, 1.0)
"""(tau_0 N/m, K, n) of the synthetic tables' default law."""


def synthetic_table(radii: dict[str, tuple[float, float]] = RADII, sigma: float = SIGMA_N_M,
                    t_c: float = T_C_S, key: str = "k", rel_se: float = 0.02,
                    noise: np.random.Generator | None = None,
                    laws: dict[str, tuple[float, float, float]] | None = None,
                    rates: tuple[float, ...] = RATES) -> CalibrationTable:
    """Both gaps at ``rates``; stress exact (or plus Gaussian noise of the stated SE) for each
    gap's law (tau_0, K, n), BINGHAM by default."""
    gaps = {}
    for gap, (r_moving, r_fixed) in radii.items():
        model = GapModel(r_moving, r_fixed)
        tau_0, consistency, index = (laws or {}).get(gap, BINGHAM)
        points = []
        for rate in rates:
            omega = rate * abs(r_fixed - r_moving) / (t_c * r_moving)
            tau = model.stress_n_m(omega, tau_0, consistency, index)
            se = rel_se * tau
            if noise is not None:
                tau += se * noise.standard_normal()
            points.append(CalibrationPoint(rate, omega, tau, se, 0.1, 0.01, 2, 4, 1.0))
        gaps[gap] = GapCurve(r_moving, r_fixed, tuple(points))
    return CalibrationTable(key=key, scene="synthetic", sigma_n_m=sigma, capillary_time_s=t_c,
                            run={"seeds": 2}, gaps=gaps)


# -- the fit ----------------------------------------------------------------------------
def test_fit_recovers_the_law_of_an_exact_table() -> None:
    fit = fit_bingham(synthetic_table())
    assert fit.tau_0_n_m == pytest.approx(TAU_0_N_M, rel=1e-6)
    assert fit.eta_s_n_s_m == pytest.approx(ETA_S_N_S_M, rel=1e-6)
    assert fit.dof == 4 and fit.chi2 < 1e-8
    assert max(abs(p.residual_percent) for p in fit.residuals) < 1e-5
    assert fit.rate_range_gamma_m_t_c == (RATES[0], RATES[-1])
    assert {p.gap for p in fit.residuals} == {"inner", "outer"}


def test_the_model_stress_is_the_exact_bingham_couette_of_a_fully_yielded_gap() -> None:
    """No liquid, fully yielded: Omega = (T / (4 pi eta)) (1/R1^2 - 1/R2^2) - (tau_0 / eta)
    ln(R2 / R1) (R1 the smaller radius), checked for the outer gap at a high speed."""
    r1, r2 = RADII["outer"]
    omega = 1.0
    torque = (4 * math.pi * (ETA_S_N_S_M * omega + TAU_0_N_M * math.log(r2 / r1))
              / (1 / r1**2 - 1 / r2**2))
    model = GapModel(r1, r2)
    assert model.torque_n_m(omega, TAU_0_N_M, ETA_S_N_S_M) == pytest.approx(torque, rel=1e-6)


def test_fit_of_a_noisy_table_is_within_its_standard_errors() -> None:
    """Gaussian noise of the tables' SE: the estimates scatter by their SEs (computed from the
    Jacobian; here unscaled by chi2/dof, whose own scatter at 4 dof would widen the pulls to
    Student's t) and chi2/dof averages 1."""
    pulls, ratios = [], []
    rng = np.random.default_rng(20261217)
    for _ in range(FITS):
        fit = fit_bingham(synthetic_table(noise=rng, rel_se=0.02))
        known = math.sqrt(fit.chi2 / fit.dof)  # undo the scaling: the table's SEs alone
        pulls.append(((fit.tau_0_n_m - TAU_0_N_M) / (fit.tau_0_se_n_m / known),
                      (fit.eta_s_n_s_m - ETA_S_N_S_M) / (fit.eta_s_se_n_s_m / known)))
        ratios.append(fit.reduced_chi2)
    pulls_a = np.array(pulls)
    assert np.all(np.abs(pulls_a) < 3.0)
    assert np.all((0.7 < pulls_a.std(axis=0)) & (pulls_a.std(axis=0) < 1.3))  # SE of std: 0.1
    assert 0.8 < np.mean(ratios) < 1.2  # SE of the mean of chi2/dof over 50 fits: 0.1


def test_fit_is_deterministic() -> None:
    table = synthetic_table(noise=np.random.default_rng(3))
    assert fit_bingham(table) == fit_bingham(table)


def test_fit_needs_two_points() -> None:
    table = synthetic_table()
    one = dataclasses.replace(table, gaps={
        "inner": dataclasses.replace(table.gaps["inner"], points=table.gaps["inner"].points[:1]),
        "outer": dataclasses.replace(table.gaps["outer"], points=())})
    with pytest.raises(FitError, match="at least 2 points .* has 1"):
        fit_bingham(one)


def test_fit_refuses_a_point_without_a_standard_error() -> None:
    table = synthetic_table()
    points = list(table.gaps["outer"].points)
    points[1] = dataclasses.replace(points[1], tau_n_m_se=0.0)
    bad = dataclasses.replace(table, gaps={**table.gaps, "outer": dataclasses.replace(
        table.gaps["outer"], points=tuple(points))})
    with pytest.raises(FitError, match=r"gaps\.outer\.points\[1\]\.tau_n_m_se"):
        fit_bingham(bad)


# -- Herschel-Bulkley and one law per gap ------------------------------------------------
HB = (0.004 * SIGMA_N_M, 3.0 * SIGMA_N_M * T_C_S**0.6, 0.6)
"""A shear-thinning law (tau_0, K in N s^n/m, n) with a stress of the DEM tables' size."""
HB_RATES = (1e-3, 3e-3, 1e-2, 3e-2)


def test_the_march_of_a_power_law_gap_is_the_analytic_couette() -> None:
    """tau_0 = 0: Omega = (n / 2) (T / (2 pi K))^(1/n) (R1^(-2/n) - R2^(-2/n)), R1 < R2
    (integrate gamma_dot = (tau / K)^(1/n), tau = T / (2 pi r^2), over d omega = gamma dr / r)."""
    r1, r2 = RADII["outer"]
    _, k, n = HB
    torque = 3e-6
    omega = 0.5 * n * (torque / (2 * math.pi * k)) ** (1 / n) * (r1 ** (-2 / n) - r2 ** (-2 / n))
    model = GapModel(r1, r2)
    assert model.torque_n_m(omega, 0.0, k, flow_index=n) == pytest.approx(torque, rel=1e-6)
    # and the march with n = 1 is Bingham's, bit for bit
    assert model.torque_n_m(0.7, TAU_0_N_M, ETA_S_N_S_M, flow_index=1.0) == \
        model.torque_n_m(0.7, TAU_0_N_M, ETA_S_N_S_M)


def test_herschel_bulkley_fit_recovers_its_law_where_bingham_cannot() -> None:
    table = synthetic_table(laws={"inner": HB, "outer": HB}, rates=HB_RATES)
    fit = fit_law(table, "herschel-bulkley")
    assert (fit.tau_0_n_m, fit.consistency_n_sn_m, fit.flow_index) == pytest.approx(HB, rel=1e-5)
    assert fit.dof == 5 and fit.chi2 < 1e-8
    assert "Herschel-Bulkley" in fit.describe() and "n = 0.6" in fit.describe()
    with pytest.raises(ValueError, match="consistency K"):
        _ = fit.eta_s_n_s_m
    line = fit_bingham(table)
    assert line.reduced_chi2 > 20  # a straight line misses the curve by several SEs (2 %)


def test_herschel_bulkley_needs_three_rates() -> None:
    table = synthetic_table(laws={"inner": HB, "outer": HB}, rates=HB_RATES[:2])
    with pytest.raises(FitError, match="3 or more rates; the table has 2.*'bingham'"):
        fit_law(table, "herschel-bulkley")
    with pytest.raises(FitError, match="unknown law 'power'; allowed: herschel-bulkley, bingham"):
        fit_law(table, "power")


def test_a_law_per_gap_fits_gaps_that_one_local_law_cannot() -> None:
    """Two gaps of different laws (as the DEM's are, docs/calibrated-raft.md): each gap's own
    fit recovers its law; one law for both misses by many SEs."""
    inner = (1.3 * TAU_0_N_M, 1.4 * ETA_S_N_S_M, 1.0)
    table = synthetic_table(laws={"inner": inner}, rates=HB_RATES)
    for gap, law in (("inner", inner), ("outer", BINGHAM)):
        fit = fit_law(table, "bingham", gaps=(gap,))
        assert (fit.tau_0_n_m, fit.eta_s_n_s_m) == pytest.approx(law[:2], rel=1e-6)
        assert {p.gap for p in fit.residuals} == {gap} and fit.dof == 2
    assert fit_law(table, "bingham").reduced_chi2 > 10


# -- the scene --------------------------------------------------------------------------
def scene_data(phi: str = "0.76") -> dict:
    """raft-dem-calibrated-PHI without torque noise or ripple (two runs compare exactly)."""
    text = (Path(__file__).resolve().parents[1] / "instrument" / "scenes" / "builtin"
            / f"raft-dem-calibrated-{phi}.yaml").read_text(encoding="utf-8")
    data = load_yaml(text)
    data.setdefault("rheometer", {}).update(torque_noise_n_m=0.0, bearing_ripple_n_m=0.0)
    return data


def write_scene(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def sectors_of(tmp_path: Path, data: dict) -> dict[str, DemConfig]:
    """The DEM sectors of the same scene with model dem (its face-value twin)."""
    twin = json.loads(json.dumps(data))
    twin["raft"]["model"] = "dem"
    for own in OWN_FIELDS:  # the calibrated raft's own keys are no DEM physics
        twin["raft"].pop(own.name, None)
    return dict(load_scene(write_scene(tmp_path / "twin.yaml", twin)).raft.sectors)


def table_for(sectors: dict[str, DemConfig], key: str, **kwargs) -> CalibrationTable:
    cfg = sectors["outer"]
    radii = {gap: (moving_wall_radius_m(c), fixed_wall_radius_m(c)) for gap, c in sectors.items()}
    return synthetic_table(radii, cfg.sigma_n_m, capillary_time_s(cfg), key, **kwargs)


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty table cache, and no shipped tables (the tests make their own)."""
    monkeypatch.setenv("GRANULAR_RAFT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(table_module, "SHIPPED", tmp_path / "shipped")
    return tmp_path / "cache" / "calibration"


@pytest.mark.parametrize("phi", ["0.71", "0.74", "0.76", "0.77", "0.79"])
def test_calibrated_scenes_share_the_face_value_scenes_key(phi: str) -> None:
    face = load_scene(f"raft-dem-{phi}")
    data = scene_data(phi)
    assert data["raft"]["model"] == "dem-calibrated" and data["name"].endswith(phi)
    face_data = load_yaml(face.yaml_text)
    assert {k: v for k, v in data["raft"].items() if k != "model"} == {
        k: v for k, v in face_data["raft"].items() if k != "model"}
    assert all(data[k] == face_data[k] for k in ("seed", "geometry", "liquid", "camera"))
    sectors, own = calibrated_sectors(data["raft"], face.raw, "calibrated")
    assert physics_key(sectors) == physics_key(face.raft.sectors)
    assert own == {"stick_speed_rad_s": 1e-6, "law": "bingham", "drag": "liquid",
                   "law_per_gap": True, "film_grains": True, "film_lead_in_strain": 1.0,
                   "film_max_gap_s": 0.05}


def test_without_a_table_the_error_names_key_scene_and_command(tmp_path: Path,
                                                              cache: Path) -> None:
    data = scene_data()
    key = physics_key(sectors_of(tmp_path, data))
    path = write_scene(tmp_path / "calibrated.yaml", data)
    with pytest.raises(ConfigError) as err:
        load_scene(path)
    message = str(err.value)
    assert message.startswith(str(path)) and "raft.model" in message
    assert key in message and f"`rheo calibrate {path}`" in message
    assert str(cache) in message
    assert not isinstance(err.value, TableError)


@pytest.mark.parametrize("damage, field", [
    (lambda text: text[: len(text) // 2], "not JSON"),
    (lambda text: text.replace('"tau_n_m": ', '"tau_n_m": NaN, "was": ', 1),
     "fields must be"),
    (lambda text: json.dumps(_nan_tau(json.loads(text))), "points[0].tau_n_m: nan"),
    (lambda text: json.dumps(_outer(json.loads(text), 5)), "gaps.outer must be a mapping"),
])
def test_a_broken_table_names_file_and_field(tmp_path: Path, cache: Path, damage,
                                             field: str) -> None:
    data = scene_data()
    sectors = sectors_of(tmp_path, data)
    key = physics_key(sectors)
    table_file = write_table(table_for(sectors, key), cache / f"{key}.json")
    table_file.write_text(damage(table_file.read_text(encoding="utf-8")), encoding="utf-8")
    with pytest.raises(TableError) as direct:
        read_table(table_file)
    assert str(direct.value).startswith(str(table_file)) and field in str(direct.value)
    with pytest.raises(TableError) as err:  # through the scene: also a ConfigError
        load_scene(write_scene(tmp_path / "calibrated.yaml", data))
    assert isinstance(err.value, ConfigError)
    assert str(table_file) in str(err.value) and field in str(err.value)
    assert "rheo calibrate" in str(err.value)


def _outer(data: dict, value: object) -> dict:
    data["gaps"]["outer"] = value
    return data


def _nan_tau(data: dict) -> dict:
    data["gaps"]["inner"]["points"][0]["tau_n_m"] = math.nan
    return data


def test_a_table_of_other_radii_is_refused_naming_the_field(tmp_path: Path,
                                                            cache: Path) -> None:
    data = scene_data()
    sectors = sectors_of(tmp_path, data)
    key = physics_key(sectors)
    cfg = sectors["outer"]
    write_table(synthetic_table({"inner": (0.0301, 0.0255), "outer": RADII["outer"]},
                                cfg.sigma_n_m, capillary_time_s(cfg), key), cache / f"{key}.json")
    with pytest.raises(TableError, match=r"gaps\.inner\.moving_wall_radius_m = 0\.0301"):
        load_scene(write_scene(tmp_path / "calibrated.yaml", data))


def test_physics_key_follows_physics_not_the_sector_angle(tmp_path: Path) -> None:
    data = scene_data()
    base = physics_key(sectors_of(tmp_path, data))
    rougher = json.loads(json.dumps(data))
    rougher["raft"]["friction"] = 0.4
    wider = json.loads(json.dumps(data))
    wider["raft"]["sector_angle_rad"] = 0.5
    assert physics_key(sectors_of(tmp_path, rougher)) != base
    assert physics_key(sectors_of(tmp_path, wider)) == base


def test_only_both_gaps_are_accepted(tmp_path: Path, cache: Path) -> None:
    data = scene_data()
    data["raft"]["gap"] = "outer"
    with pytest.raises(ConfigError, match=r"raft\.gap = 'outer': allowed: 'both'"):
        load_scene(write_scene(tmp_path / "calibrated.yaml", data))


# -- on the rheometer -------------------------------------------------------------------
SECONDS = 40.0
"""CSR time compared: the liquid spins up over ~12 s; the raft is solved quasi-statically."""


def csr_torques(emu: Emulator, speed_rad_s: float, seconds: float) -> np.ndarray:
    rheo = emu.rheometer
    rheo.set_mode("CSR")
    rheo.set_motor(True)
    rheo.set_speed_setpoint(speed_rad_s)
    return np.asarray(emu.process(seconds)["rheometer"])[:, 1]


def test_calibrated_raft_on_the_rheometer_is_the_bingham_raft_of_its_fit(
        tmp_path: Path, cache: Path) -> None:
    data = scene_data()
    data["raft"]["law_per_gap"] = False  # one law: a bingham scene of it is the same raft
    sectors = sectors_of(tmp_path, data)
    key = physics_key(sectors)
    write_table(table_for(sectors, key), cache / f"{key}.json")
    calibrated = write_scene(tmp_path / "calibrated.yaml", data)

    scene = load_scene(calibrated)
    assert not scene.raft.per_gap
    fit = scene.raft.fit
    assert fit.tau_0_n_m == pytest.approx(TAU_0_N_M, rel=1e-6)
    assert fit.eta_s_n_s_m == pytest.approx(ETA_S_N_S_M, rel=1e-6)
    assert scene.raft.phi == 0.76 and scene.raft.sigma_n_m == SIGMA_N_M
    assert scene.raft.capillary_time_s == pytest.approx(capillary_time_s(sectors["outer"]))

    bingham = json.loads(json.dumps(data))
    bingham["name"] = "bingham-of-the-fit"
    bingham["raft"] = {"model": "bingham", "phi": 0.76, "yield_stress_n_m": fit.tau_0_n_m,
                       "surface_viscosity_n_s_m": fit.eta_s_n_s_m}
    reference = write_scene(tmp_path / "bingham.yaml", bingham)

    speed = wall_speed_rad_s(sectors["outer"], 1e-3)
    emu = Emulator(calibrated)
    assert isinstance(emu.raft, DemCalibratedRaft) and isinstance(emu.raft, BinghamRaft)
    assert emu.raft.compiled is not None  # the compiled fast path
    assert "tau_0 = " in emu.raft.describe() and key in emu.raft.describe()
    ours = csr_torques(emu, speed, SECONDS)
    emu.load_scene(reference)  # same cell and liquid: the liquid's decomposition is reused
    theirs = csr_torques(emu, speed, SECONDS)
    assert ours.shape == theirs.shape
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=0.0)
    blank = json.loads(json.dumps(data))
    del blank["raft"]
    emu.load_scene(write_scene(tmp_path / "blank.yaml", blank))
    clean = csr_torques(emu, speed, SECONDS)
    # the raft's share is a real part of the reading (not a comparison of two blanks)
    assert ours[-100:].mean() > 1.5 * clean[-100:].mean()


@pytest.mark.parametrize("law", ["bingham", "herschel-bulkley"])
def test_each_gap_runs_its_own_fitted_law_on_the_rheometer(tmp_path: Path, cache: Path,
                                                          law: str) -> None:
    """Gaps of different laws: the raft's torque on the compiled path (liquid drag off) is the
    sum of each gap's law marched alone (16 graded bins against 64 uniform: within 1e-5)."""
    data = scene_data()
    data["raft"]["law"] = law
    sectors = sectors_of(tmp_path, data)
    key = physics_key(sectors)
    laws = {"inner": (1.3 * HB[0], 1.4 * HB[1], HB[2]), "outer": HB} if law != "bingham" else \
        {"inner": (1.3 * TAU_0_N_M, 1.4 * ETA_S_N_S_M, 1.0), "outer": BINGHAM}
    write_table(table_for(sectors, key, laws=laws, rates=HB_RATES), cache / f"{key}.json")
    emu = Emulator(write_scene(tmp_path / "calibrated.yaml", data))
    raft = emu.raft
    assert raft.config.per_gap and raft.fits["inner"].law == law
    for gap in ("inner", "outer"):
        got = raft.config.law(gap)
        assert (got.yield_stress_n_m, got.consistency, got.flow_index) == pytest.approx(
            laws[gap], rel=1e-5)
    raft.tables.conductance[:] = 0.0
    speed = 0.8
    coupling = raft.exchange(2e-3, speed, speed, np.zeros(raft.cell.n_bins), 1.0)
    expected = 0.0
    for gap, cfg in sectors.items():
        tau_0, k, n = laws[gap]
        model = GapModel(moving_wall_radius_m(cfg), fixed_wall_radius_m(cfg))
        expected += model.torque_n_m(speed, tau_0, k, flow_index=n)
    assert coupling.torque_n_m == pytest.approx(expected, rel=1e-5)
    assert "inner gap: " in raft.describe() and "outer gap: " in raft.describe()


def test_a_piecewise_linear_law_runs_on_the_rheometer_as_its_fit_marches_it(
        tmp_path: Path, cache: Path) -> None:
    """law: piecewise-linear on the compiled path (liquid drag off): the raft's torque at a
    table point's speed is the sum of the gaps' tables there (the knots hold the points), and
    between points what the fitted knots march to."""
    data = scene_data()
    data["raft"]["law"] = "piecewise-linear"
    sectors = sectors_of(tmp_path, data)
    key = physics_key(sectors)
    laws = {"inner": (1.3 * HB[0], 1.4 * HB[1], HB[2]), "outer": HB}
    table = table_for(sectors, key, laws=laws, rates=HB_RATES)
    write_table(table, cache / f"{key}.json")
    raft = Emulator(write_scene(tmp_path / "calibrated.yaml", data)).raft
    assert raft.fits["outer"].law == "piecewise-linear"
    assert len(raft.config.law("inner").knot_rate_1_s) == len(HB_RATES)
    assert raft.static_yield_torque_n_m() > 0
    raft.tables.conductance[:] = 0.0
    models = {gap: GapModel(moving_wall_radius_m(c), fixed_wall_radius_m(c))
              for gap, c in sectors.items()}
    point_speed = table.gaps["outer"].points[1].wall_speed_rad_s
    assert table.gaps["inner"].points[1].wall_speed_rad_s == pytest.approx(point_speed)
    for speed in (point_speed, 1.7 * point_speed):
        got = raft.exchange(2e-3, speed, speed, np.zeros(raft.cell.n_bins), 1.0).torque_n_m
        fitted = sum(models[g].torque_of_law_n_m(speed, raft.fits[g].row()) for g in models)
        assert got == pytest.approx(fitted, rel=1e-4)  # 16 graded bins against 64 uniform
    tables_sum = sum(models[g].area_m2 * table.gaps[g].points[1].tau_n_m for g in models)
    got = raft.exchange(2e-3, point_speed, point_speed, np.zeros(raft.cell.n_bins), 1.0)
    assert got.torque_n_m == pytest.approx(tables_sum, rel=1e-3)


def test_an_unknown_law_is_refused_naming_the_allowed_ones(tmp_path: Path, cache: Path) -> None:
    data = scene_data()
    data["raft"]["law"] = "power-law"
    with pytest.raises(ConfigError, match=r"raft\.law = 'power-law'.*bingham"):
        load_scene(write_scene(tmp_path / "calibrated.yaml", data))


def test_with_the_disks_drag_the_raft_feels_it_and_the_liquid_keeps_its_own(
        tmp_path: Path, cache: Path) -> None:
    """drag: dem: the march's conductance per bin is the disks' drag c 2 pi r^3 dr (about 23
    times G_j with the defaults), a new array: the cell's G_j, the liquid's, is unchanged;
    the fitted law is the one whose march with that drag towards the Couette flow holds the
    table."""
    data = scene_data()
    data["raft"]["drag"] = "dem"
    sectors = sectors_of(tmp_path, data)
    key = physics_key(sectors)
    write_table(table_for(sectors, key, rates=HB_RATES), cache / f"{key}.json")
    emu = Emulator(write_scene(tmp_path / "calibrated.yaml", data))
    raft = emu.raft
    cfg = sectors["outer"]
    mean_area = 0.25 * math.pi * cfg.particle_diameter_m**2 * (1 + cfg.size_spread**2)
    drag = cfg.drag_factor * 3 * math.pi * cfg.viscosity_pa_s * cfg.particle_diameter_m \
        * cfg.surface_fraction / mean_area
    assert raft.config.drag_n_s_m3 == pytest.approx(drag, rel=1e-12)
    ratio = raft.tables.conductance / raft.cell.conductance_n_m_s
    assert raft.tables.conductance is not raft.cell.conductance_n_m_s
    assert np.all((20 < ratio) & (ratio < 26))
    faces, index = raft.cell.gaps["outer"]
    k = 3
    r = raft.cell.bin_centres_m[index[k]]
    assert raft.tables.conductance[index[k]] == pytest.approx(
        drag * 2 * math.pi * r**3 * abs(faces[k + 1] - faces[k]), rel=1e-12)
    plain = Emulator(write_scene(tmp_path / "plain.yaml", scene_data()))
    np.testing.assert_array_equal(plain.raft.cell.conductance_n_m_s, raft.cell.conductance_n_m_s)
    assert raft.fits["outer"].drag_n_s_m3 == raft.config.drag_n_s_m3
    assert raft.fits["outer"].tau_0_n_m != plain.raft.fits["outer"].tau_0_n_m
