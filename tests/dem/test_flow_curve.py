"""``rheo sim flow-curve``: block statistics, determinism, resuming, interrupts, physics.

Tiny sectors (0.04 rad, ~300 disks) at high rates (gamma_m t_c 0.03 to 0.05) and a fraction
of a strain unit, so that every task runs in about a second once the kernels are compiled.
"""

from __future__ import annotations

import json
from dataclasses import replace

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from granular_raft.instrument.flowcurve import pool
from granular_raft.instrument.flowcurve.cli import sim_flow_curve
from granular_raft.instrument.flowcurve.combine import rate_point
from granular_raft.instrument.flowcurve.spec import (
    FlowCurveSpec,
    Task,
    capillary_time_s,
    fixed_wall_radius_m,
    moving_wall_radius_m,
    parse_rates,
    wall_speed_rad_s,
)
from granular_raft.instrument.flowcurve.stats import (
    block_means,
    drift_z,
    mean_se,
    mser_truncation,
)
from granular_raft.instrument.flowcurve.task import run_task
from granular_raft.instrument.rafts.dem.scene_io import load_dem_scene

from .test_cli import small_scene

FAST = ["--rates", "0.05", "--strain", "0.15", "--settle-strain", "0.05",
        "--samples-per-strain", "20", "--blocks", "3", "--bins", "4", "--workers", "1"]


# block statistics --------------------------------------------------------------------------
def ar1(rng: np.random.Generator, n: int, rho: float, reps: int) -> np.ndarray:
    """reps AR(1) series x_t = rho x_{t-1} + e_t with unit stationary variance."""
    x = np.empty((reps, n))
    x[:, 0] = rng.standard_normal(reps)
    e = rng.standard_normal((reps, n)) * np.sqrt(1 - rho * rho)
    for t in range(1, n):
        x[:, t] = rho * x[:, t - 1] + e[:, t]
    return x


def test_block_se_matches_the_known_standard_error_of_a_correlated_series():
    rng = np.random.default_rng(3)
    n, rho, reps = 4000, 0.6, 300
    x = ar1(rng, n, rho, reps)
    # exact variance of the mean of n samples of a unit-variance AR(1)
    k = np.arange(1, n)
    var_mean = (1 + 2 * np.sum((1 - k / n) * rho**k)) / n
    se = np.array([mean_se(block_means(row, 8))[1] for row in x])
    assert np.sqrt(np.mean(se**2) / var_mean) == pytest.approx(1.0, abs=0.08)
    # the spread of the replicates' means is what the SE claims
    assert np.std(x.mean(axis=1)) / np.sqrt(var_mean) == pytest.approx(1.0, abs=0.1)
    # the naive SE of independent samples would be wrong by sqrt((1 - rho) / (1 + rho))
    naive = x.std(axis=1, ddof=1) / np.sqrt(n)
    assert np.mean(naive) / np.sqrt(var_mean) < 0.6


def test_block_means_drop_the_leftover_at_the_start_and_weight_profiles():
    x = np.arange(10.0)
    assert np.array_equal(block_means(x, 3), [2.0, 5.0, 8.0])  # 0 dropped
    sums = np.array([[2.0, 0.0], [4.0, 0.0], [3.0, 6.0], [1.0, 0.0]])
    counts = np.array([[1.0, 0.0], [2.0, 0.0], [1.0, 2.0], [1.0, 0.0]])
    got = block_means(sums, 2, weights=counts)
    assert np.allclose(got[0], [2.0, np.nan], equal_nan=True)
    assert np.allclose(got[1], [2.0, 3.0])
    with pytest.raises(ValueError, match="cannot make 3 blocks"):
        block_means(np.ones(2), 3)


def test_drift_and_mser_see_a_transient():
    rng = np.random.default_rng(5)
    flat = rng.standard_normal(8)
    assert abs(drift_z(flat)) < 3
    assert drift_z(np.arange(8.0) + 0.1 * flat) > 5
    t = np.arange(400)
    series = 5 * np.exp(-t / 30.0) + 0.1 * rng.standard_normal(400)
    start = mser_truncation(series)
    assert 50 <= start <= 200
    assert mser_truncation(0.1 * rng.standard_normal(400)) < 100


def test_rates_and_scales():
    assert parse_rates("3e-3, 2e-4,2e-4") == (2e-4, 3e-3)
    with pytest.raises(ValueError, match="positive"):
        parse_rates("1e-3,-1")
    cfg, _, _ = load_dem_scene("raft-dem-0.76")
    assert capillary_time_s(cfg) == pytest.approx(0.699e-3, rel=2e-3)  # docs/reference.md
    omega = wall_speed_rad_s(cfg, 1e-3)
    gamma = moving_wall_radius_m(cfg) * omega / cfg.gap_width_m
    assert gamma * capillary_time_s(cfg) == pytest.approx(1e-3, rel=1e-12)


# one task -----------------------------------------------------------------------------------
def tiny(phi: float = 0.76, **changes):
    cfg, seed, name = load_dem_scene("raft-dem-0.76")
    return replace(cfg, sector_angle_rad=0.04, surface_fraction=phi, **changes), seed, name


def spec_of(name: str, flow: str = "couette", strain: float = 0.15, settle: float = 0.05,
            bins: int = 4) -> FlowCurveSpec:
    return FlowCurveSpec(name, "outer", 0.04, strain, settle, 20, bins, flow)


def test_a_task_is_deterministic():
    cfg, seed, name = tiny()
    a = run_task(cfg, spec_of(name), Task(0.05, seed))
    b = run_task(cfg, spec_of(name), Task(0.05, seed))
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key], equal_nan=True), key
    for key in a.profiles:
        assert np.array_equal(a.profiles[key], b.profiles[key]), key
    c = run_task(cfg, spec_of(name), Task(0.05, seed + 1))
    assert not np.array_equal(a.series["wall_torque_n_m"], c.series["wall_torque_n_m"])


def test_dense_raft_sheared_by_the_wall_alone_resists_and_localises():
    """phi 0.82 (jammed), liquid at rest: the raft is driven by the moving wall only, so the
    stress must be positive, the torque reach the fixed wall, and the speed fall from the
    moving wall across the gap."""
    cfg, seed, name = tiny(0.82)
    res = run_task(cfg, spec_of(name, "rest", strain=0.3, settle=0.2, bins=8),
                   Task(0.03, seed))
    p = rate_point([res], 3, moving_wall_radius_m(cfg), fixed_wall_radius_m(cfg),
                   cfg.sigma_n_m)
    assert p["tau_n_m"] > 3 * p["tau_n_m_se"] > 0
    assert 0.5 < p["torque_balance"] < 1.3
    prof = p["omega_over_wall"]
    assert prof[0] > 0.2 and prof[0] > prof[-1] + 0.2
    assert np.all(np.abs(prof[-3:]) < 0.1)
    assert -0.1 < p["slip"] < 1.0


def test_dilute_raft_follows_the_liquid_couette_profile():
    """phi 0.5 without cohesion: disks barely touch and the drag makes them follow the
    linear surface flow, v / (R Omega) = 1 - s (up to the drag's lag and the walls' rows)."""
    cfg, seed, name = tiny(0.5, cohesion_force_factor=0.0)
    res = run_task(cfg, spec_of(name, "couette", strain=0.3, settle=0.2, bins=8),
                   Task(0.03, seed))
    p = rate_point([res], 3, moving_wall_radius_m(cfg), fixed_wall_radius_m(cfg),
                   cfg.sigma_n_m)
    s = (np.arange(8) + 0.5) / 8
    assert np.max(np.abs(p["v_over_wall_speed"] - (1 - s))) < 0.05
    assert abs(p["tau_over_sigma"]) < 0.01


# the command --------------------------------------------------------------------------------
def run_cli(args):
    return CliRunner().invoke(sim_flow_curve, args)


def test_rerun_skips_finished_tasks_and_adds_new_ones(tmp_path, monkeypatch):
    scene, out = str(small_scene(tmp_path)), tmp_path / "fc.h5"
    res = run_cli([scene, *FAST, "--seeds", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    with h5py.File(out) as f:
        assert sorted(f["tasks"]) == ["rate_0.05_seed_1", "rate_0.05_seed_2"]
        first = f["flow_curve/tau_n_m"][()]
        torque = f["tasks/rate_0.05_seed_1/wall_torque_n_m"][()]
        assert f["flow_curve/n_blocks"][0] == 6
    calls = []
    real = pool.run_task

    def counting(cfg, spec, task, progress=None):
        calls.append(task.name)
        return real(cfg, spec, task, progress)

    monkeypatch.setattr(pool, "run_task", counting)
    res = run_cli([scene, *FAST, "--seeds", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert calls == []
    rates = FAST.index("--rates") + 1
    more = FAST[:rates] + ["0.04,0.05"] + FAST[rates + 1:]
    res = run_cli([scene, *more, "--seeds", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert calls == ["rate_0.04_seed_1", "rate_0.04_seed_2"]
    with h5py.File(out) as f:
        assert np.array_equal(f["tasks/rate_0.05_seed_1/wall_torque_n_m"][()], torque)
        assert f["flow_curve/tau_n_m"][1] == first[0]
        assert np.all(f["tasks/rate_0.05_seed_1/profile_count"][()].sum(axis=1)
                      == f["tasks/rate_0.05_seed_1"].attrs["n_mobile"])
        commands = json.loads(f.attrs["commands_json"])
        assert len(commands) == 3 and commands[0]["command"].startswith("rheo sim flow-curve")
        assert f["tasks/rate_0.05_seed_1"].attrs["cpu_s"] > 0


def test_ctrl_c_exits_130_and_keeps_the_finished_tasks(tmp_path, monkeypatch):
    scene, out = str(small_scene(tmp_path)), tmp_path / "fc.h5"
    real = pool.run_task

    def second_interrupted(cfg, spec, task, progress=None):
        if task.seed == 2:
            raise KeyboardInterrupt
        return real(cfg, spec, task, progress)

    monkeypatch.setattr(pool, "run_task", second_interrupted)
    res = run_cli([scene, *FAST, "--seeds", "2", "--out", str(out)])
    assert res.exit_code == 130
    assert "interrupted; 1 finished task(s) kept" in res.output
    assert not (tmp_path / "fc.h5.partial").exists()
    with h5py.File(out) as f:
        assert list(f["tasks"]) == ["rate_0.05_seed_1"]
    (tmp_path / "fc.h5.partial").write_bytes(b"left by a kill")  # ignored and removed
    monkeypatch.setattr(pool, "run_task", real)
    res = run_cli([scene, *FAST, "--seeds", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "1 of 2 tasks stored, 1 to run" in res.output
    with h5py.File(out) as f:
        assert sorted(f["tasks"]) == ["rate_0.05_seed_1", "rate_0.05_seed_2"]
    assert not (tmp_path / "fc.h5.partial").exists()


def test_other_settings_on_the_same_file_are_refused(tmp_path):
    scene, out = str(small_scene(tmp_path)), tmp_path / "fc.h5"
    assert run_cli([scene, *FAST, "--seeds", "1", "--out", str(out)]).exit_code == 0
    strain = FAST.index("--strain") + 1
    other = FAST[:strain] + ["0.3"] + FAST[strain + 1:]
    res = run_cli([scene, *other, "--seeds", "1", "--out", str(out)])
    assert res.exit_code == 1
    assert "strain = 0.15, asked 0.3" in res.output


def test_a_file_from_before_a_field_existed_resumes_at_its_default(tmp_path):
    """A sector field the file does not hold (added to the engine later) counts at its
    default: the file is resumed while the scene keeps it there, refused otherwise."""
    scene, out = small_scene(tmp_path), tmp_path / "fc.h5"
    assert run_cli([str(scene), *FAST, "--seeds", "1", "--out", str(out)]).exit_code == 0
    with h5py.File(out, "r+") as f:
        cfg = json.loads(f.attrs["config_json"])
        del cfg["lubrication_tangential"], cfg["lubrication_factor"]
        f.attrs["config_json"] = json.dumps(cfg)
    res = run_cli([str(scene), *FAST, "--seeds", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "1 of 1 tasks stored, 0 to run" in res.output
    data = yaml.safe_load(scene.read_text())
    data["raft"]["lubrication_factor"] = 0.5
    wet = tmp_path / "wet.yaml"
    wet.write_text(yaml.safe_dump(data))
    res = run_cli([str(wet), *FAST, "--seeds", "1", "--out", str(out)])
    assert res.exit_code == 1
    assert "another sector (lubrication_factor = 0.0, scene gives 0.5)" in res.output


def test_pool_of_two_gives_the_bits_of_one_process(tmp_path):
    scene = str(small_scene(tmp_path))
    one, two = tmp_path / "one.h5", tmp_path / "two.h5"
    workers = FAST.index("--workers") + 1
    res = run_cli([scene, *FAST, "--seeds", "2", "--out", str(one)])
    assert res.exit_code == 0, res.output
    args = FAST[:workers] + ["2"] + FAST[workers + 1:]
    res = run_cli([scene, *args, "--seeds", "2", "--out", str(two), "--plot",
                   str(tmp_path / "fc.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "fc.png").stat().st_size > 0
    with h5py.File(one) as a, h5py.File(two) as b:
        for task in ("rate_0.05_seed_1", "rate_0.05_seed_2"):
            for key in a["tasks"][task]:
                assert np.array_equal(a["tasks"][task][key][()], b["tasks"][task][key][()],
                                      equal_nan=True), key


def test_a_failed_task_is_reported_and_the_others_kept(tmp_path, monkeypatch):
    import pickle

    from granular_raft.instrument.rafts.dem.errors import DemInstabilityError

    scene, out = str(small_scene(tmp_path)), tmp_path / "fc.h5"
    real = pool.run_task

    def unstable(cfg, spec, task, progress=None):
        if task.seed == 2:
            raise DemInstabilityError(12, 1e-6, "largest overlap", 0.5)
        return real(cfg, spec, task, progress)

    monkeypatch.setattr(pool, "run_task", unstable)
    res = run_cli([scene, *FAST, "--seeds", "2", "--out", str(out)])
    assert res.exit_code == 1
    assert "task rate_0.05_seed_2 failed: DEM run unstable at step 12" in res.output
    with h5py.File(out) as f:
        assert list(f["tasks"]) == ["rate_0.05_seed_1"] and "flow_curve" in f
    # in a worker the error crosses the process boundary as text (DemInstabilityError
    # itself cannot be unpickled)
    with pytest.raises(pool.TaskFailed) as caught:
        pool._work(None, None, Task(0.05, 2))
    again = pickle.loads(pickle.dumps(caught.value))
    assert "DemInstabilityError: DEM run unstable at step 12" in str(again)


def test_progress_counts_work_so_a_slow_rate_weighs_what_it_costs():
    """run_tasks reports each chunk's strain over its task's rate: over two tasks at rates
    0.05 and 0.025 the reports add up to (settle + strain)(1/0.05 + 1/0.025), the slower
    task's share two thirds (a bar of strain would give it half)."""
    cfg, seed, name = tiny()
    spec = spec_of(name)
    reports: list[tuple[float, float]] = []
    tasks = [Task(0.05, seed), Task(0.025, seed)]
    done: list = []

    def progress(work: float) -> None:
        reports.append((work, len(done)))

    pool.run_tasks(cfg, spec, tasks, 1, done.append, lambda t, e: pytest.fail(str(e)), progress)
    strain = spec.settle_strain + spec.strain
    total = sum(w for w, _ in reports)
    # whole steps: a task runs its strain to within one step (1e-5 of it here)
    assert total == pytest.approx(strain * (1 / 0.05 + 1 / 0.025), rel=1e-4)
    slow_first = sum(w for w, n in reports if n == 0)   # the lowest rate runs first
    assert slow_first == pytest.approx(total * 2 / 3, rel=1e-4)
