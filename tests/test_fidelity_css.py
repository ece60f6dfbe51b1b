"""The fidelity ladder's CSS audit: steps from rest summarised, kept, and compared."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from granular_raft.instrument.fidelity.audits import (
    Audit,
    AuditError,
    AuditPoint,
    CssAuditPoint,
    read_audit,
    read_audits,
    write_audit,
)
from granular_raft.instrument.fidelity.cli import bench_fidelity
from granular_raft.instrument.fidelity.css import css_from_rest, css_summary
from granular_raft.instrument.fidelity.ladder import format_table, parse_rung, rung_row

SCENE = "raft-bingham-0.76"
SECONDS = 0.1


def test_the_summary_is_the_last_fifths_block_mean_and_the_final_angle() -> None:
    """Omega = 2 t on 100 samples of 0.01 s: the last fifth (t = 0.81 .. 1.0) has mean 1.81;
    its five block means rise by 0.08 each, so the SE is 0.08 sqrt(2.5) / sqrt(5)."""
    t = np.arange(1, 101) * 0.01
    summary = css_summary(2 * t, t**2)
    assert summary["last_fifth_omega_rad_s"] == pytest.approx(1.81)
    assert summary["last_fifth_omega_se_rad_s"] == pytest.approx(
        0.08 * math.sqrt(2.5) / math.sqrt(5), rel=1e-9)
    assert summary["final_angle_rad"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="at least 5 samples"):
        css_summary(t[:10], t[:10])


def _results_file(path: Path, scene: str, run: dict) -> Path:
    """A CSS benchmark's results file around one run (its own form)."""
    data = {"command": f"python benchmarks/dem_rheometer.py css --scene {scene} --torques "
                       f"{run['torque_n_m']} --seconds {run['seconds']}",
            "date": "2026-12-24T00:00:00+00:00", "machine": {}, "figures": {"runs": [run]}}
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_css_steps_are_read_from_results_kept_and_grouped_by_scene(tmp_path: Path) -> None:
    run = css_from_rest(SCENE, 6e-6, SECONDS)
    results = _results_file(tmp_path / "css.json", SCENE, run)
    point = AuditPoint(1.0, 3e-6, 1e-7, 1.0, 2000.0, 4.0, "2026-12-17", "cmd")
    csr = write_audit(Audit("raft-dem-0.75", (point,)), tmp_path / "csr.json")
    audits = read_audits([csr, results])
    assert [a.scene for a in audits] == [SCENE, "raft-dem-0.75"]  # by name
    assert audits[0].points == () and audits[1].css_points == ()
    css = audits[0].css_points[0]
    assert (css.torque_n_m, css.seconds) == (6e-6, SECONDS)
    assert css.last_fifth_omega_rad_s == run["last_fifth_omega_rad_s"] > 0
    assert css.final_angle_rad == run["final_angle_rad"]
    kept = read_audit([write_audit(audits[0], tmp_path / "kept.json")])
    assert kept == audits[0]
    with pytest.raises(AuditError, match="different scenes"):
        read_audit([csr, results])


def test_a_rung_stepped_against_itself_has_no_css_error_and_a_stiffer_one_is_slower(
        tmp_path: Path) -> None:
    """Deterministic runs: the scene's own step is its audit point exactly. Twice the yield
    stress holds the rotor back over the step (a slower speed the row must show)."""
    torque = 6e-6
    run = css_from_rest(SCENE, torque, SECONDS)
    summary = {k: run[k] for k in ("last_fifth_omega_rad_s", "last_fifth_omega_se_rad_s",
                                   "final_angle_rad")}
    audit = Audit(SCENE, (), (CssAuditPoint(torque, SECONDS, **summary, sim_s=SECONDS,
                                            wall_s=1.0, measured="now", command="test"),))
    same = rung_row(parse_rung(f"same={SCENE}"), audit)
    assert same["max_rel_speed_error_css"] == 0.0 and same["max_rel_torque_error"] is None
    assert same["css_audit"][0]["angle_rel_error"] == 0.0
    stiffer = rung_row(parse_rung(f"stiffer={SCENE}?yield_stress_over_sigma=0.16"), audit)
    assert stiffer["css_audit"][0]["omega_rel_error"] < -0.05
    assert stiffer["css_audit"][0]["angle_rel_error"] < -0.05
    assert "CSS 6e-06 N m" in format_table([same, stiffer])

    kept = write_audit(audit, tmp_path / "audit.json")
    result = CliRunner().invoke(bench_fidelity, ["--json", "--no-ramp", "--face-value",
                                                 str(kept), "--rung", f"same={SCENE}"])
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert [(r["rung"], r["audited_scene"]) for r in rows] == [("dem", SCENE), ("same", SCENE)]
    assert rows[1]["max_rel_speed_error_css"] == 0.0
