"""The calibration tables the project ships: each is readable, belongs to a built-in scene,
and one of its points comes out again, within its error bar, from a brief fresh DEM run."""

from __future__ import annotations

import dataclasses
import math

import pytest

from granular_raft.instrument.flowcurve.combine import summarise
from granular_raft.instrument.flowcurve.spec import (
    FlowCurveSpec,
    Task,
    capillary_time_s,
    fixed_wall_radius_m,
    moving_wall_radius_m,
)
from granular_raft.instrument.flowcurve.task import run_task
from granular_raft.instrument.rafts.calibrated.table import SHIPPED, physics_key, read_table
from granular_raft.instrument.scenes.load import load_scene

SHIPPED_SCENES = {f"raft-dem-calibrated-{phi}" for phi in
                  ("0.71", "0.74", "0.75", "0.76", "0.77", "0.79")}
"""Built-in calibrated scenes whose table ships: every one."""
RECHECK_SEED_OFFSET = 100
"""A seed far from the table's, so that the re-run is an independent packing."""


def shipped_tables():
    return sorted(SHIPPED.glob("*.json"))


def test_every_shipped_table_is_readable_and_named_by_its_key() -> None:
    assert shipped_tables(), "no shipped calibration table"
    for path in shipped_tables():
        table = read_table(path)
        assert table.key == path.stem
        for gap, curve in table.gaps.items():
            assert len(curve.points) >= 2, (path.name, gap)
            assert all(p.tau_n_m > 0 and p.tau_n_m_se > 0 for p in curve.points)


@pytest.mark.parametrize("name", sorted(SHIPPED_SCENES))
def test_a_shipped_scene_loads_with_its_table_and_a_finite_law(name: str) -> None:
    raft = load_scene(name).raft
    assert physics_key(raft.sectors) in {p.stem for p in shipped_tables()}
    assert math.isfinite(raft.fit.tau_0_n_m) and raft.fit.tau_0_n_m >= 0.0
    assert math.isfinite(raft.fit.eta_s_n_s_m) and raft.fit.eta_s_n_s_m > 0.0


def test_a_table_point_comes_out_again_from_a_brief_fresh_run() -> None:
    """The outer gap's fastest point (the cheapest), one fresh seed, 1 + 1 strain units:
    within 3 combined standard errors of the table."""
    raft = load_scene("raft-dem-calibrated-0.75").raft
    table = raft.table
    point = table.gaps["outer"].points[-1]
    cfg = dataclasses.replace(raft.sectors["outer"],
                              sector_angle_rad=table.run["sector_angle_rad"]["outer"])
    spec = FlowCurveSpec(scene="recheck", gap="outer", sector_angle_rad=cfg.sector_angle_rad,
                         strain=1.0, settle_strain=1.0,
                         samples_per_strain=int(table.run["samples_per_strain"]),
                         bins=int(table.run["bins"]), surface_flow=table.run["surface_flow"])
    seed = int(table.run["first_seed"]["outer"]) + RECHECK_SEED_OFFSET
    res = run_task(cfg, spec, Task(point.rate_gamma_m_t_c, seed))
    fresh = summarise([res], 4, moving_wall_radius_m(cfg), fixed_wall_radius_m(cfg),
                      cfg.sigma_n_m, capillary_time_s(cfg))
    tau, se = float(fresh["tau_n_m"][0]), float(fresh["tau_n_m_se"][0])
    assert abs(tau - point.tau_n_m) < 3.0 * math.hypot(se, point.tau_n_m_se), (tau, se, point)
