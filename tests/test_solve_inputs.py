"""Bad inputs to solve and sensitivity: one line naming the cause, before any work."""

import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError, ProblemFileError
from odin_ocp.design.problem import problem_from_dict
from odin_ocp.studies.sweep import parse_sweep

from .conftest import PROBLEMS

SURGE = {"kind": "problem", "pure": "surge", "final": {"x": 4}, "controls": {"type": "wrench", "box": {"F1": 15}}}


@pytest.mark.parametrize("change, message", [
    ({"final": {}}, r"field 'final': the final state equals the initial state, so there is nothing to move"),
    ({"pure": None, "controls": {"type": "thrusters"}, "final": {}}, r"nothing to move"),
    ({"controls": {"type": "wrench", "box": {"F1": [0.5, 15]}}},
     r"field 'controls.box.F1' = \[0.5, 15\] cannot both push and brake a rest-to-rest surge"),
    ({"controls": {"type": "wrench", "box": {"F1": [-500, 500]}}},
     r"field 'controls.box': F1 = -500 needs thruster \d at -176.8 N, beyond its 10 N reverse limit"),
    ({"pure": None, "controls": {"type": "wrench", "box": {"F1": 13, "F2": 30}}},
     r"field 'controls.box': F1 = -13, F2 = -30 needs thruster \d at"),
], ids=["final-empty", "final-empty-6dof", "box-cannot-brake", "box-beyond-thrusters", "box-corner-beyond"])
def test_problem_refused_before_solving(change, message):
    document = {k: v for k, v in {**SURGE, **change}.items() if v is not None}
    with pytest.raises(ProblemFileError, match=message):
        problem_from_dict(document, "p.yaml")


def test_problem_files_boxes_are_within_the_thrusters():
    # The shipped wrench boxes pass the same check (ODIN: 12 N forward, 10 N reverse).
    from odin_ocp.design.problem import load_problem

    for name in ("surge_pure_4m", "sway_pure_4m", "rectangle_5x4", "yaw_pure_90deg", "heave_pure_2p3m"):
        load_problem(PROBLEMS / f"{name}.yaml")


@pytest.mark.parametrize("value", ["-5", "0", "1", "x"])
def test_intervals_must_be_at_least_two(value, capsys):
    # main returns argparse's exit code (2) instead of raising SystemExit.
    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--intervals", value]) == 2
    assert "argument --intervals: must be an integer of at least 2" in capsys.readouterr().err


def test_far_target_is_warned_up_front(tmp_path, capsys):
    path = tmp_path / "far.yaml"
    path.write_text("kind: problem\nfinal: {x: 1000}\npure: surge\ncontrols: {type: wrench, box: {F1: 15}}\n")
    main(["solve", str(path), "--no-schedule", "--no-figures", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert "far: warning: the bang-bang guess takes 3168 s, 31.7 s per interval at N = 100" in err


@pytest.mark.parametrize("text, message", [
    ("drag.surge=-1:0", r"--sweep drag.surge=-1:0: drag.surge must not be negative \(non-physical\), got LOW = -1"),
    ("drag.linear.surge=-5:5", r"drag.linear.surge must not be negative"),
    ("mass=0:100", r"mass must be positive, got LOW = 0"),
    ("drag.surge", r"expected NAME=LOW:HIGH"),
    ("drag.surge=a:b", r"LOW and HIGH must be numbers"),
    ("drag.surge=1:0.5", r"need LOW < HIGH"),
], ids=["negative-factor", "negative-coefficient", "zero-mass", "no-range", "not-numbers", "reversed"])
def test_sweep_ranges_refused(text, message):
    with pytest.raises(OdinError, match=message):
        parse_sweep(text)


@pytest.mark.parametrize("option, message", [(["--chunk", "0"], "--chunk must be at least 1, got 0"),
                                             (["--workers", "0"], "--workers must be at least 1, got 0"),
                                             (["--samples", "-3"], "--samples must be at least 1, got -3")],
                         ids=["chunk", "workers", "samples"])
def test_sweep_options_refused(option, message, capsys, tmp_path):
    assert main(["sensitivity", str(PROBLEMS / "surge_pure_4m.yaml"), "--sweep", "drag.surge=0.5:1.5",
                 "--out", str(tmp_path / "s"), *option]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "s").exists()
