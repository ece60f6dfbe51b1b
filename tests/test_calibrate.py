"""``rheo calibrate``: the table on dask equals the tasks run directly, resume after an
interrupt, a scheduler address, bad options, dem-calibrated scenes, ordering and coverage.

Tiny settings: sectors of 0.045 rad (outer) and 0.052 rad (inner), about 300 disks each, one
seed at gamma_m t_c = 0.03, 0.05 + 0.1 strain: a task takes about a second once numba's
cache is warm. A LocalCluster starts in a few seconds.
"""

from __future__ import annotations

import logging
import re

import h5py
import numba
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from granular_raft.instrument.calibrate import plan as P
from granular_raft.instrument.calibrate.cli import calibrate
from granular_raft.instrument.calibrate.run import Job, longest_first
from granular_raft.instrument.flowcurve.combine import summarise
from granular_raft.instrument.flowcurve.spec import (
    Task,
    capillary_time_s,
    fixed_wall_radius_m,
    moving_wall_radius_m,
)
from granular_raft.instrument.flowcurve.store import FlowCurveFile
from granular_raft.instrument.flowcurve.task import run_task
from granular_raft.instrument.rafts.calibrated import table as table_module
from granular_raft.instrument.rafts.calibrated.table import (
    GAPS,
    CalibrationPoint,
    CalibrationTable,
    GapCurve,
    cache_dir,
    physics_key,
    read_table,
)
from granular_raft.instrument.scenes.load import load_scene
from granular_raft.instrument.validation import ConfigError

SCENE = "raft-dem-0.75"
OUTER_ANGLE = 0.045
RATE = 0.03
TINY = ["--rates", "3e-2", "--seeds", "1", "--strain", "0.1", "--settle-strain", "0.05",
        "--blocks", "3", "--sector", str(OUTER_ANGLE)]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """This machine's cache (tables, working files, packings) in a fresh folder, and no
    shipped tables (the project ships one for SCENE's physics)."""
    monkeypatch.setenv("GRANULAR_RAFT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(table_module, "SHIPPED", tmp_path / "shipped")
    return cache_dir()


@pytest.fixture(scope="module")
def plan():
    return P.make_plan(P.load_sectors(SCENE), OUTER_ANGLE, 0.1, 0.05, 3)


@pytest.fixture(scope="module")
def direct(plan, tmp_path_factory):
    """Each gap's task run in this process and combined: (TaskResult, summary) per gap."""
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GRANULAR_RAFT_CACHE", str(tmp_path_factory.mktemp("direct")))
        previous = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            for gap in GAPS:
                cfg = plan.cfgs[gap]
                res = run_task(cfg, plan.specs[gap], Task(RATE, plan.base_seeds[gap]))
                out[gap] = (res, summarise([res], 3, moving_wall_radius_m(cfg),
                                           fixed_wall_radius_m(cfg), cfg.sigma_n_m,
                                           capillary_time_s(cfg)))
        finally:
            numba.set_num_threads(previous)
    return out


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A LocalCluster of two single-threaded worker processes, started by the test."""
    from distributed import LocalCluster

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GRANULAR_RAFT_CACHE", str(tmp_path_factory.mktemp("workers")))
        mp.setenv("NUMBA_NUM_THREADS", "1")
        local = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                             dashboard_address=None, silence_logs=logging.ERROR)
    yield local
    local.close()


def invoke(*args: str):
    return CliRunner().invoke(calibrate, [SCENE, *TINY, *args])


def stored_tasks(cache, key: str) -> dict[str, dict[str, str]]:
    """gap -> {task name: finished_utc} of the working files."""
    out = {}
    for gap in GAPS:
        with h5py.File(cache / f"{key}-{gap}.h5", "r") as f:
            out[gap] = {n: str(g.attrs["finished_utc"]) for n, g in f["tasks"].items()}
    return out


def assert_table_matches_direct(table: CalibrationTable, plan, direct) -> None:
    for gap in GAPS:
        (point,) = table.gaps[gap].points
        res, summary = direct[gap]
        assert point.rate_gamma_m_t_c == RATE
        assert point.tau_n_m == pytest.approx(float(summary["tau_n_m"][0]), rel=1e-12, abs=0)
        assert point.tau_n_m_se == pytest.approx(float(summary["tau_n_m_se"][0]), rel=1e-12)
        assert point.slip == pytest.approx(float(summary["slip"][0]), rel=1e-12, abs=1e-15)
        assert (point.n_seeds, point.n_blocks) == (1, 3)
        assert table.gaps[gap].moving_wall_radius_m == moving_wall_radius_m(plan.cfgs[gap])
        assert table.gaps[gap].fixed_wall_radius_m == fixed_wall_radius_m(plan.cfgs[gap])
        assert table.run["n_disks"][gap] == res.attrs["n_mobile"]


@pytest.mark.timeout(600)
def test_table_on_a_local_cluster_equals_the_tasks_run_directly(cache, plan, direct):
    res = invoke("--workers", "2")
    assert res.exit_code == 0, res.output
    assert "0 of 2 tasks stored, 2 to run on 2 local worker(s)" in res.output
    key = physics_key(load_scene(SCENE).raft.sectors)
    assert key == plan.key
    path = cache / f"{key}.json"
    table = read_table(path)
    assert table.key == key and table.scene == SCENE
    assert_table_matches_direct(table, plan, direct)
    # the stored series are the direct run's, bit for bit
    for gap, (direct_res, _) in direct.items():
        (stored,) = FlowCurveFile(cache / f"{key}-{gap}.h5").read_tasks()
        assert np.array_equal(stored.series["wall_torque_n_m"],
                              direct_res.series["wall_torque_n_m"])
    angles = table.run["sector_angle_rad"]
    assert angles["outer"] == OUTER_ANGLE
    scene_sectors = load_scene(SCENE).raft.sectors
    ratio = scene_sectors["inner"].sector_angle_rad / scene_sectors["outer"].sector_angle_rad
    assert angles["inner"] == pytest.approx(OUTER_ANGLE * ratio, rel=1e-12)
    assert (table.run["strain"], table.run["settle_strain"], table.run["blocks"],
            table.run["seeds"]) == (0.1, 0.05, 3, 1)
    assert table.sigma_n_m == plan.cfgs["outer"].sigma_n_m
    assert table.capillary_time_s == pytest.approx(capillary_time_s(plan.cfgs["outer"]))
    (command,) = table.commands
    assert command["command"].startswith(f"rheo calibrate {SCENE} --rates 0.03 --seeds 1 ")
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", command["utc"])
    assert f"wrote {path}" in res.output
    printed = f"{table.gaps['outer'].points[0].tau_n_m / table.sigma_n_m:.5g}"
    assert re.search(rf"outer\s+0\.03\s+1\s+{re.escape(printed)}\s", res.output)
    # the same command again: the table covers it; nothing runs, nothing changes
    before = path.read_bytes()
    again = invoke("--workers", "2")
    assert again.exit_code == 0, again.output
    assert "already covers these settings" in again.output
    assert path.read_bytes() == before


@pytest.mark.timeout(600)
def test_an_interrupted_calibration_resumes_on_a_scheduler(cache, plan, direct, cluster,
                                                           monkeypatch):
    original = FlowCurveFile.store_task

    def store_then_interrupt(self, res):
        original(self, res)
        raise KeyboardInterrupt

    monkeypatch.setattr(FlowCurveFile, "store_task", store_then_interrupt)
    address = cluster.scheduler_address
    first = invoke("--scheduler", address)
    assert first.exit_code == 130, first.output
    assert "interrupted; 1 finished task(s) kept" in first.output
    assert "rerun the same command to resume" in first.output
    assert not (cache / f"{plan.key}.json").exists()
    kept = stored_tasks(cache, plan.key)
    assert sum(len(v) for v in kept.values()) == 1
    monkeypatch.setattr(FlowCurveFile, "store_task", original)
    second = invoke("--scheduler", address)
    assert second.exit_code == 0, second.output
    assert f"1 of 2 tasks stored, 1 to run on scheduler {address}" in second.output
    table = read_table(cache / f"{plan.key}.json")
    assert_table_matches_direct(table, plan, direct)
    stored = stored_tasks(cache, plan.key)
    for gap, names in kept.items():  # the kept task was not run again
        for name, finished in names.items():
            assert stored[gap][name] == finished
    # without the table, a rerun runs no task and rebuilds the same table
    (cache / f"{plan.key}.json").unlink()
    third = invoke("--scheduler", address)
    assert third.exit_code == 0, third.output
    assert "2 of 2 tasks stored, 0 to run" in third.output
    assert stored_tasks(cache, plan.key) == stored
    rebuilt = read_table(cache / f"{plan.key}.json")
    assert rebuilt.gaps == table.gaps and rebuilt.run == table.run
    assert len(rebuilt.commands) == 3
    # --ship writes the same table into the shipped folder (here a temporary one)
    shipped = cache.parent / "shipped"
    monkeypatch.setattr(table_module, "SHIPPED", shipped)
    ship = invoke("--ship")
    assert ship.exit_code == 0, ship.output
    assert read_table(shipped / f"{plan.key}.json").gaps == table.gaps
    # other settings on the same working files are refused, naming the setting
    other = invoke("--strain", "0.2")
    assert other.exit_code == 1, other.output
    assert "strain = 0.1, asked 0.2" in other.output and "--force" in other.output
    assert stored_tasks(cache, plan.key) == stored


@pytest.mark.parametrize("args, option, allowed", [
    (["--rates", "0"], "--rates", "positive"),
    (["--rates", "1e-3,-2e-3"], "--rates", "positive"),
    (["--seeds", "0"], "--seeds", "allowed 1 or more"),
    (["--blocks", "2"], "--blocks", "allowed 3 or more"),
    (["--blocks", "9"], "--blocks", "allowed: 3 to 5"),
    (["--strain", "0.02"], "--strain", "allowed: at least 0.06"),
    (["--strain", "-1"], "--strain", "allowed a positive"),
    (["--settle-strain", "-0.1"], "--settle-strain", "allowed >= 0"),
    (["--sector", "0.001"], "--sector", "outside"),
    (["--workers", "0"], "--workers", "allowed 1 or more"),
])
def test_bad_options_are_usage_errors_naming_the_option(cache, args, option, allowed):
    res = CliRunner().invoke(calibrate, [SCENE, *TINY, *args])
    assert res.exit_code == 2, res.output
    assert f"Invalid value for {option}:" in res.output and allowed in res.output
    assert not cache.exists()


@pytest.mark.parametrize("scene, allowed", [
    ("raft-bingham-0.76", "allowed: a scene with DEM sectors"),
    ("blank", "allowed: a scene with DEM sectors"),
    ("raft-dem-bench", "allowed: raft.gap both"),
    ("no-such-scene", "no such built-in scene"),
])
def test_a_scene_without_both_dem_sectors_is_a_usage_error(cache, scene, allowed):
    res = CliRunner().invoke(calibrate, [scene, *TINY])
    assert res.exit_code == 2, res.output
    assert "Invalid value for SCENE:" in res.output and allowed in res.output


def test_a_dem_calibrated_scene_without_a_table_gives_its_dem_sectors(cache, tmp_path):
    data = yaml.safe_load(load_scene(SCENE).yaml_text)
    data["name"] = "raft-dem-calibrated-test"
    data["raft"]["model"] = "dem-calibrated"
    data["raft"]["stick_speed_rad_s"] = 1e-6  # a key of the calibrated model, not of the DEM
    path = tmp_path / "calibrated.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="rheo calibrate"):
        load_scene(str(path))  # no table yet: the scene itself cannot be loaded
    got = P.load_sectors(str(path))
    dem = load_scene(SCENE).raft.sectors
    assert got.name == "raft-dem-calibrated-test" and got.seed == load_scene(SCENE).seed
    assert physics_key(got.sectors) == physics_key(dem)
    for gap in GAPS:
        assert got.sectors[gap].sector_angle_rad == pytest.approx(dem[gap].sector_angle_rad)
        assert (got.sectors[gap].r_in_m, got.sectors[gap].r_out_m) == (dem[gap].r_in_m,
                                                                        dem[gap].r_out_m)
    # and the command plans it (a bad option is checked after the scene is read)
    res = CliRunner().invoke(calibrate, [str(path), *TINY, "--blocks", "9"])
    assert res.exit_code == 2 and "Invalid value for --blocks" in res.output, res.output


def test_jobs_run_longest_first(plan):
    jobs = [Job(g, plan.cfgs[g], plan.specs[g], Task(r, plan.base_seeds[g]))
            for r in (3e-2, 3e-3, 1e-2) for g in GAPS]
    order = [(j.task.rate, j.gap) for j in longest_first(jobs)]
    assert [r for r, _ in order] == [3e-3, 3e-3, 1e-2, 1e-2, 3e-2, 3e-2]
    # cost goes as disks / rate: ten times the rate, a tenth of the cost
    outer = {j.task.rate: j.cost for j in jobs if j.gap == "outer"}
    assert outer[3e-3] / outer[3e-2] == pytest.approx(10.0)
    # both sectors hold about as many disks (the inner angle keeps the scene's ratio)
    inner = {j.task.rate: j.cost for j in jobs if j.gap == "inner"}
    assert inner[3e-3] / outer[3e-3] == pytest.approx(1.0, rel=1e-9)


def _table(plan, seeds: int) -> CalibrationTable:
    point = CalibrationPoint(RATE, 6.4, 2e-5, 1e-6, 0.1, 0.01, seeds, 3 * seeds, 1.0)
    gaps = {g: GapCurve(0.03, 0.0345, (point,)) for g in GAPS}
    run = {**plan.settings(), "first_seed": dict(plan.base_seeds)}
    return CalibrationTable(plan.key, SCENE, 5.9e-3, 7e-4, run, gaps)


def test_a_table_covers_only_the_settings_rates_and_seeds_it_holds(plan):
    table = _table(plan, seeds=1)
    assert P.shortfall(table, plan, [RATE], 1) is None
    assert "1 seed(s), asked 2" in P.shortfall(table, plan, [RATE], 2)
    assert "no inner-gap point at gamma_m t_c = 0.01" in P.shortfall(table, plan,
                                                                    [0.01, RATE], 1)
    longer = P.make_plan(P.load_sectors(SCENE), OUTER_ANGLE, 0.2, 0.05, 3)
    assert "strain is 0.1, asked 0.2" in P.shortfall(table, longer, [RATE], 1)
    wider = P.make_plan(P.load_sectors(SCENE), 0.06, 0.1, 0.05, 3)
    assert "sector_angle_rad" in P.shortfall(table, wider, [RATE], 1)
    # its points stand for the plan's only if they come from the plan's first seeds
    assert P.other_settings(table, plan) is None and P.covers(table, "inner", RATE, 1)
    assert not P.covers(table, "inner", RATE, 2) and not P.covers(table, "inner", 0.01, 1)
    shifted = CalibrationTable(plan.key, SCENE, 5.9e-3, 7e-4,
                               {**table.run, "first_seed": {"inner": 7, "outer": 1}}, table.gaps)
    assert "first_seed" in P.other_settings(shifted, plan)


def test_commands_of_both_working_files_are_merged_once_each():
    run = "rheo calibrate x --seeds 1"
    outer = [{"utc": "2026-01-01T10:00:00Z", "command": run},
             {"utc": "2026-01-01T11:00:00Z", "command": run + " --force"}]
    inner = [{"utc": "2026-01-01T10:00:01Z", "command": run},
             {"utc": "2026-01-01T11:00:01Z", "command": run + " --force"},
             {"utc": "2026-01-01T12:00:00Z", "command": run}]
    merged = P.merge_commands([outer, inner])
    assert [c["utc"] for c in merged] == ["2026-01-01T10:00:00Z", "2026-01-01T11:00:00Z",
                                          "2026-01-01T12:00:00Z"]
    assert [c["command"] for c in merged] == [run, run + " --force", run]
    # the same command run three times within a second is three invocations
    quick = [{"utc": f"2026-01-01T10:00:0{k}Z", "command": run} for k in (0, 0, 1)]
    assert len(P.merge_commands([quick, quick])) == 3


def _flow_curve_file(path, plan, gap: str, results) -> None:
    """A file as ``rheo sim flow-curve SCENE --gap GAP`` writes it, holding ``results``."""
    import dataclasses

    from granular_raft.instrument.flowcurve.cli import flow_curve_attrs

    store = FlowCurveFile(path)
    spec = dataclasses.replace(plan.specs[gap], scene=SCENE)
    store.open_or_create(spec, plan.cfgs[gap], flow_curve_attrs(plan.cfgs[gap], SCENE),
                         "rheo sim flow-curve ...")
    for res in results:
        store.store_task(res)


@pytest.mark.timeout(600)
def test_adopted_flow_curve_tasks_are_not_run_again_and_a_table_grows_by_rates(
        cache, plan, direct, tmp_path):
    # the outer task was measured by a flow curve of the same sector: only the inner one runs
    adopted = tmp_path / "outer-flow-curve.h5"
    _flow_curve_file(adopted, plan, "outer", [direct["outer"][0]])
    res = invoke("--workers", "2", "--adopt", str(adopted))
    assert res.exit_code == 0, res.output
    assert "1 task(s) adopted into the outer gap's working file" in res.output
    assert "1 of 2 tasks stored, 1 to run" in res.output
    path = cache / f"{plan.key}.json"
    first = read_table(path)
    assert_table_matches_direct(first, plan, direct)
    assert f"--adopt {adopted}" in first.commands[0]["command"]
    # a flow curve of other settings is refused, naming the option and what differs
    other = tmp_path / "other.h5"
    longer = P.make_plan(P.load_sectors(SCENE), OUTER_ANGLE, 0.2, 0.05, 3)
    _flow_curve_file(other, longer, "outer", [])
    refused = invoke("--workers", "2", "--rates", "3e-2,5e-2", "--adopt", str(other))
    assert refused.exit_code == 2
    assert "--adopt" in refused.output and "strain = 0.2, asked 0.1" in refused.output
    assert read_table(path) == first
    # the working files are gone (as for a shipped table): a new rate runs only that rate,
    # and the table keeps its earlier points
    for gap in GAPS:
        (cache / f"{plan.key}-{gap}.h5").unlink()
    grown = invoke("--workers", "2", "--rates", "3e-2,5e-2")
    assert grown.exit_code == 0, grown.output
    assert "measuring what it lacks and keeping its points" in grown.output
    assert "0 of 2 tasks stored, 2 to run" in grown.output
    table = read_table(path)
    for gap in GAPS:
        rates = [p.rate_gamma_m_t_c for p in table.gaps[gap].points]
        assert rates == [RATE, 0.05]
        assert table.gaps[gap].points[0] == first.gaps[gap].points[0]
        assert table.gaps[gap].points[1].tau_n_m > 0
    assert [c["command"] for c in table.commands][0] == first.commands[0]["command"]
    assert len(table.commands) == 2 and "--rates 0.03,0.05" in table.commands[1]["command"]
