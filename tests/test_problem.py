"""Problem files: parsing, defaults and one-line errors naming the field."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from odin_ocp.common.errors import ProblemFileError
from odin_ocp.design.problem import LegsProblem, Problem, load_problem, problem_from_dict

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def test_surge_pure_file_defaults():
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml")
    assert isinstance(problem, Problem)
    assert problem.pure == "surge"
    assert problem.final[0] == 4 and np.all(problem.final[1:] == 0)     # rest to rest
    assert np.all(problem.initial == 0)
    assert problem.controls.type == "wrench"
    assert problem.controls.lower[0] == -15 and problem.controls.upper[0] == 15
    assert problem.controls.upper[2] == pytest.approx(6.5445, abs=1e-4)  # F3 held at the net buoyancy
    assert (problem.intervals, problem.substeps) == (100, 1)
    assert problem.vehicle.name == "ODIN"


def test_angles_in_degrees_and_rad_strings():
    bench = load_problem(PROBLEMS / "bench_surge_6dof.yaml")
    assert bench.attitude_bounds == pytest.approx([1.2, 1.2])
    assert np.all(bench.controls.upper == 5) and np.all(bench.controls.lower == -5)
    yaw = load_problem(PROBLEMS / "yaw_pure_90deg.yaml")
    assert yaw.final[5] == pytest.approx(math.pi / 2)


def test_free_components_and_legs():
    doc = {"kind": "problem", "final": {"x": 3, "psi": "free"}, "controls": {"type": "thrusters"}}
    problem = problem_from_dict(doc, "free.yaml")
    assert np.isnan(problem.final[5]) and list(problem.fixed_final).count(False) == 1
    legs = load_problem(PROBLEMS / "rectangle_5x4.yaml")
    assert isinstance(legs, LegsProblem) and len(legs.legs) == 4 and legs.rest == 3
    assert legs.legs[1].initial[0] == 5 and legs.legs[1].final[1] == 4


BASE = {"kind": "problem", "final": {"x": 4}, "pure": "surge",
        "controls": {"type": "wrench", "box": {"F1": [-15, 15]}}}


def _with(**changes):
    doc = yaml.safe_load(yaml.safe_dump(BASE))
    for key, value in changes.items():
        if value is None:
            doc.pop(key, None)
        else:
            doc[key] = value
    return doc


@pytest.mark.parametrize("doc, match", [
    pytest.param(_with(kind="schedule"), r"field 'kind' must be 'problem'", id="kind"),
    pytest.param(_with(colour="red"), r"unknown field 'colour'", id="unknown-field"),
    pytest.param(_with(final={"q0": 1}), r"field 'final.q0' is not a state", id="bad-state"),
    pytest.param(_with(final={"x": "far"}), r"field 'final.x' must be a finite number", id="bad-number"),
    pytest.param(_with(pure="twirl"), r"field 'pure' must be one of", id="bad-pure"),
    pytest.param(_with(final={"x": 4, "y": 1}), r"field 'final.y': a pure surge motion holds", id="pure-conflict"),
    pytest.param(_with(controls={"type": "magic"}), r"field 'controls.type'", id="control-type"),
    pytest.param(_with(controls={"type": "wrench", "box": {"F9": 3}}), r"field 'controls.box.F9'", id="box-name"),
    pytest.param(_with(controls={"type": "wrench", "box": {"F1": [5, -5]}}), r"needs low < high", id="box-order"),
    pytest.param(_with(controls={"type": "wrench", "box": {"F2": 5}}), r"must bound F1", id="pure-unbounded"),
    pytest.param(_with(controls={"type": "wrench", "box": {"F1": 15, "F3": [-1, 1]}}),
                 r"excludes the value 6.5445 that holds", id="box-excludes-hold"),
    pytest.param(_with(controls={"type": "thrusters", "limit": 50}),
                 r"thruster 1 forward limit 50 N exceeds the vehicle's 12 N", id="thrust-beyond-vehicle"),
    pytest.param(_with(controls={"type": "thrusters", "forward": [1, 2]}),
                 r"field 'controls.forward' must be one number or 8", id="thrust-list"),
    pytest.param(_with(attitude_bounds={"phi": 95}), r"attitude_bounds.phi' must lie strictly between", id="attitude"),
    pytest.param(_with(attitude_bounds={"psi": 10}), r"only phi and theta", id="attitude-psi"),
    pytest.param(_with(objective="fuel"), r"field 'objective' must be 'time' or 'energy'", id="objective"),
    pytest.param(_with(objective="energy"), r"field 'duration' is needed", id="energy-duration"),
    pytest.param(_with(transcription={"intervals": 0}), r"field 'transcription.intervals' must be a positive",
                 id="intervals"),
    pytest.param(_with(transcription={"substeps": 1.5}), r"field 'transcription.substeps'", id="substeps"),
    pytest.param(_with(tolerance={"position": -1}), r"field 'tolerance.position' must be positive", id="tolerance"),
    pytest.param(_with(schedule={"max_arcs": 0}), r"field 'schedule.max_arcs'", id="max-arcs"),
    pytest.param(_with(vehicle="nowhere.yaml"), r"field 'vehicle': no file", id="vehicle"),
    pytest.param(_with(pure=None, legs=[{"final": {"x": 1, "y": "free"}}]), r"legs\[1\].final", id="leg-free"),
])
def test_bad_problem_fields(doc, match):
    with pytest.raises(ProblemFileError, match=match) as info:
        problem_from_dict(doc, "bad.yaml")
    assert "\n" not in str(info.value)
    assert str(info.value).startswith("bad.yaml: ")


def test_unreadable_and_invalid_yaml(tmp_path):
    with pytest.raises(ProblemFileError, match="cannot read problem file"):
        load_problem(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: problem\nfinal: {x: [\n")
    with pytest.raises(ProblemFileError, match=r"not valid YAML at line"):
        load_problem(bad)
