"""``odin-ocp demo``: the redesigned schedule closes the loop (issue 6)."""

from __future__ import annotations

import json

import pytest

from odin_ocp.cli import main


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    return out


def test_redesign_misses_the_target_at_least_five_times_less(demo_dir):
    summary = json.loads((demo_dir / "summary.json").read_text())
    before, after = summary["original"]["miss_m"], summary["redesigned"]["miss_m"]
    assert before > 0.3  # the hidden current and drag make the nominal design fall short
    assert after * 5 <= before
    assert after < 0.05
    # The fitted effects are the hidden ones, within issue 6's tolerances.
    assert summary["fitted"]["current.cx"] == pytest.approx(-0.03, abs=0.005)
    assert summary["fitted"]["drag.surge"] == pytest.approx(1.3, rel=0.1)
    assert summary["redesigned"]["final_time"] > summary["original"]["final_time"]
    assert summary["seconds"] < 120


def test_demo_writes_every_stage(demo_dir):
    for name in ("original_schedule.yaml", "original_upload.csv", "pool_run.csv", "pool_run.truth.json",
                 "compare/compare.json", "diagnosis/diagnosis.json", "diagnosis/rmse_steps.png",
                 "fitted_vehicle.yaml", "redesigned_schedule.yaml", "redesigned_upload.csv",
                 "summary.png", "summary.txt"):
        assert (demo_dir / name).exists(), name
    # The hidden truth is kept apart, not in the run file's metadata.
    metadata = [line for line in (demo_dir / "pool_run.csv").read_text().splitlines() if line.startswith("#")]
    assert metadata and not any("current" in line or "drag" in line for line in metadata)
    assert "current" in (demo_dir / "pool_run.truth.json").read_text()
    diagnosis = json.loads((demo_dir / "diagnosis" / "diagnosis.json").read_text())
    assert sorted(s["effect"] for s in diagnosis["selected"]) == ["current", "drag"]


def test_fitted_vehicle_from_the_demo_is_accepted_by_other_commands(demo_dir, tmp_path):
    code = main(["simulate", str(demo_dir / "redesigned_schedule.yaml"), "--vehicle",
                 str(demo_dir / "fitted_vehicle.yaml"), "--no-figures", "--out", str(tmp_path / "sim")])
    assert code == 0
