"""The fidelity ladder's measurement: audit files, rung specs, and the error of a rung."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from granular_raft.instrument.fidelity.audits import (
    Audit,
    AuditError,
    AuditPoint,
    read_audit,
    read_audits,
    shipped_audits,
    write_audit,
)
from granular_raft.instrument.fidelity.cli import bench_fidelity
from granular_raft.instrument.fidelity.csr import raft_share
from granular_raft.instrument.fidelity.ladder import RungError, parse_rung, rung_row

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
SCENE = "raft-bingham-0.76"


def test_rung_specs_parse_overrides_as_yaml_and_refuse_what_is_not_a_rung() -> None:
    rung = parse_rung("hb=raft-dem-calibrated-0.75?law=herschel-bulkley&law_per_gap=false")
    assert rung.scene == "raft-dem-calibrated-0.75"
    assert rung.overrides == {"law": "herschel-bulkley", "law_per_gap": False}
    assert parse_rung("plain=blank").overrides == {}
    for bad in ("noequals", "=scene", "name=scene?novalue"):
        with pytest.raises(RungError, match="NAME=SCENE|is not key=value"):
            parse_rung(bad)


def test_the_shipped_audits_are_the_face_value_benchmarks_figures() -> None:
    """Each shipped audit holds its scene's CSR and CSS results files' figures exactly."""
    results = read_audits(sorted(RESULTS.glob("*-dem-rheometer-face-value.json"))
                          + sorted(RESULTS.glob("*-dem-rheometer-css.json")))
    shipped = read_audits(shipped_audits())
    assert {a.scene for a in shipped} <= {a.scene for a in results}
    by_scene = {a.scene: a for a in results}
    for audit in shipped:
        assert audit == by_scene[audit.scene]
        assert 0 < audit.instrument_s_per_wall_s < 1e-2  # face value: far slower than real time
    first = next(a for a in shipped if a.scene == "raft-dem-0.75")
    assert [p.speed_rad_s for p in first.points] == [1.0, 3.0]
    assert [p.torque_n_m for p in first.css_points] == [5e-7, 8e-6]


def test_audit_files_of_two_scenes_or_of_no_points_are_refused(tmp_path: Path) -> None:
    point = AuditPoint(1.0, 3e-6, 1e-7, 1.0, 2000.0, 4.0, "2026-12-17", "cmd")
    one = write_audit(Audit("raft-dem-0.75", (point,)), tmp_path / "a.json")
    other = write_audit(Audit("raft-dem-0.76", (point,)), tmp_path / "b.json")
    with pytest.raises(AuditError, match="different scenes"):
        read_audit([one, other])
    empty = write_audit(Audit("raft-dem-0.75", ()), tmp_path / "c.json")
    with pytest.raises(AuditError, match="no face-value points"):
        read_audit([empty])
    broken = tmp_path / "d.json"
    broken.write_text("{", encoding="utf-8")
    with pytest.raises(AuditError, match=r"d\.json: not a face-value audit"):
        read_audit([broken])


def test_a_rung_audited_against_itself_has_no_error_and_a_stiffer_one_has(
        tmp_path: Path) -> None:
    """Runs are deterministic, so a scene's own raft share is its audit point exactly; ten times
    the yield stress gives a larger share (an error that the row must show)."""
    speed = 1.0
    mean, se = raft_share(SCENE, speed, 2.0)
    audit = Audit(SCENE, (AuditPoint(speed, mean, se, 1.0, 1.0, 2.0, "now", "test"),))
    same = rung_row(parse_rung(f"same={SCENE}"), audit, strain=2.0)
    assert same["max_rel_torque_error"] == 0.0 and same["audit"][0]["rung_n_m"] == mean
    stiffer = rung_row(parse_rung(f"stiffer={SCENE}?yield_stress_over_sigma=0.08"), audit,
                       strain=2.0)
    assert stiffer["audit"][0]["rel_error"] > 0.05
    assert stiffer["scene"] == f"{SCENE}?yield_stress_over_sigma=0.08"
    assert stiffer["instrument_s_per_wall_s"] > 1.0  # a constitutive rung: faster than real time

    write_audit(audit, tmp_path / "audit.json")
    result = CliRunner().invoke(bench_fidelity, ["--json", "--face-value",
                                                 str(tmp_path / "audit.json"), "--rung",
                                                 f"same={SCENE}", "--strain", "2"])
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r["rung"] for r in rows] == ["dem", "same"]
    for row in rows:
        assert {"rung", "instrument_s_per_wall_s", "max_rel_torque_error"} <= set(row)
    assert rows[1]["max_rel_torque_error"] == 0.0
