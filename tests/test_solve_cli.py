"""odin-ocp solve end to end: report (docs/spec.md section 8), files, failures, every problem file."""

import json
from pathlib import Path

import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.design.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

SPEC_KEYS = {"problem", "status", "direct", "schedule"}
DIRECT_KEYS = {"final_time", "ipopt_status", "iterations", "solve_seconds", "resim_final_error"}
SCHEDULE_KEYS = {"final_time", "arcs", "switchings", "resim_final_error"}
ERROR_KEYS = {"position", "attitude", "velocity"}


def _check_report(report, n_thrusters=8):
    assert set(report) >= SPEC_KEYS
    assert set(report["direct"]) >= DIRECT_KEYS and set(report["schedule"]) >= SCHEDULE_KEYS
    assert set(report["direct"]["resim_final_error"]) >= ERROR_KEYS
    assert set(report["schedule"]["resim_final_error"]) >= ERROR_KEYS
    assert len(report["schedule"]["switchings"]) == n_thrusters      # one count per thruster


def test_solve_surge_pure_writes_the_results(tmp_path, capsys):
    out = tmp_path / "surge"
    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    _check_report(report)
    assert report["problem"] == "surge_pure_4m" and report["status"] == "solved"
    assert report["direct"]["ipopt_status"] == "Solve_Succeeded"
    assert report["schedule"]["final_time"] == pytest.approx(17.957813, rel=1e-6)
    assert report["schedule"]["arcs"] == 2
    for name in ("nodes.csv", "schedule.yaml", "states.png", "thrusts.png", "xy.png"):
        assert (out / name).stat().st_size > 0
    header = (out / "nodes.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x", "y", "z"] and "thrust_8" in header and "tau3" in header
    schedule = yaml.safe_load((out / "schedule.yaml").read_text())
    assert len(schedule["arcs"]) == 2
    assert "schedule: T = 17.957813 s" in capsys.readouterr().out


def test_bad_problem_file_exits_one_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: problem\nfinal: {x: 4}\ncontrols: {type: wrench, box: {F1: [3, -3]}}\n")
    assert main(["solve", str(bad), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "field 'controls.box.F1' needs low < high" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_missing_vehicle_file_exits_one(tmp_path, capsys):
    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--vehicle", str(tmp_path / "none.yaml"),
                 "--out", str(tmp_path / "out")]) == 1
    assert "none.yaml" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_infeasible_problem_exits_one_with_ipopt_status(tmp_path, capsys):
    infeasible = tmp_path / "cannot_hold.yaml"
    infeasible.write_text("kind: problem\nfinal: {x: 1}\npure: surge\n"
                          "controls: {type: thrusters, limit: 1}\ntranscription: {intervals: 20}\n")
    assert main(["solve", str(infeasible), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "Ipopt did not converge (status" in err
    assert not (tmp_path / "out").exists()


def test_miss_beyond_tolerance_writes_a_failed_report(tmp_path):
    tight = tmp_path / "tight.yaml"
    tight.write_text("kind: problem\nname: tight\nfinal: {x: 4}\npure: surge\n"
                     "controls: {type: wrench, box: {F1: 15}}\ntranscription: {intervals: 6}\n"
                     "tolerance: {position: 1.0e-12, attitude: 1.0e-12, velocity: 1.0e-12}\n")
    assert main(["solve", str(tight), "--out", str(tmp_path / "out"), "--no-figures"]) == 1
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["status"] == "failed" and "misses the target" in report["failure"]


SOLVABLE = sorted(p for p in PROBLEMS.glob("*.yaml")
                  if yaml.safe_load(p.read_text()).get("kind") == "problem")
FAST = {"surge_pure_4m.yaml", "rectangle_5x4.yaml"}   # one pure motion, one concatenated motion
SIX_DOF_FAST = "bench_surge_6dof.yaml"                # one 6-DOF problem with the eight thrusters


@pytest.mark.parametrize("path", [
    pytest.param(p, id=p.stem, marks=() if p.name in FAST else pytest.mark.slow) for p in SOLVABLE])
def test_every_problem_file_solves_end_to_end(path, tmp_path):
    out = tmp_path / path.stem
    assert main(["solve", str(path), "--out", str(out), "--no-figures"]) == 0
    report = json.loads((out / "report.json").read_text())
    _check_report(report, load_problem(path).vehicle.n_thrusters)
    assert report["status"] == "solved"
    assert report["schedule"]["resim_final_error"]["position"] < 0.01
    assert report["direct"]["resim_final_error"]["position"] < 0.01


def test_six_dof_direct_stage_in_default_run(tmp_path):
    """The 6-DOF kind in the default run: the benchmark problem, direct stage only."""
    out = tmp_path / "bench"
    assert main(["solve", str(PROBLEMS / SIX_DOF_FAST), "--out", str(out), "--no-figures", "--no-schedule"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "solved" and report["direct"]["resim_final_error"]["position"] < 0.01
    assert report["direct"]["final_time"] < 17.30
