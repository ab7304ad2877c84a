"""Messages that misled (issue 22, item 19): each now says what happened, in one line."""

import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.common.errors import ProblemFileError
from odin_ocp.design.problem import load_problem
from odin_ocp.model.vehicle import load_vehicle

from .conftest import PROBLEMS

SURGE = str(PROBLEMS / "surge_15N.yaml")


def test_no_reverse_thrust_is_not_minus_infinity_newtons(tmp_path):
    document = yaml.safe_load((PROBLEMS / "odin.yaml").read_text())
    document["effects"] = {"reverse_gain": {"r": 0.0}}
    path = tmp_path / "one_way.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ProblemFileError, match=r"field 'controls.box': F1 = -15 needs thruster 2 to deliver reverse "
                                               r"thrust that no command gives \(with reverse_gain.r = 0\)$") as error:
        load_problem(PROBLEMS / "surge_pure_4m.yaml", load_vehicle(path))
    assert "inf" not in str(error.value)


def test_an_empty_effects_list_is_refused_not_taken_as_all(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["synth", SURGE, "--noise", "none", "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["diagnose", str(run / "run.csv"), "--effects", "", "--out", str(tmp_path / "d")]) == 1
    assert capsys.readouterr().err.strip() == (
        "odin-ocp diagnose: error: --effects '' names no effect; give a,b,... (known: drag, current, thruster_gain, "
        "thruster_lag, buoyancy, yaw_moment, trim, reverse_gain, added_mass, thruster_delay, inertia, body_force, "
        "sensor_offset, thruster_position, thrust_scale, thrust_dead_zone, supply_sag) or leave the option out for every effect")
    assert not (tmp_path / "d").exists()


def test_no_figures_does_not_say_figures(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["synth", SURGE, "--effect", "drag:surge=1.3", "--seed", "1", "--out", str(run)]) == 0
    capsys.readouterr()
    out = tmp_path / "d"
    assert main(["diagnose", str(run / "run.csv"), "--effects", "drag", "--no-figures", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"wrote {out}/diagnosis.json, verdict.txt, fitted_vehicle.yaml"
    assert sorted(p.name for p in out.iterdir()) == ["diagnosis.json", "fitted_vehicle.yaml", "verdict.txt"]


@pytest.mark.parametrize("bracket", [["--bracket", "-0.5:0.5"], ["--bracket=-0.5:0.5"]], ids=["space", "equals"])
def test_a_negative_bracket_needs_no_equals_sign(capsys, bracket):
    code = main(["calibrate", SURGE, "--param", "current.cx", "--target", "x=4.2", *bracket])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "current.cx = -0.0303" in captured.out


def test_an_empty_out_is_refused_not_taken_as_here(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", SURGE, "--no-figures", "--out", ""]) == 1
    assert capsys.readouterr().err.strip() == (
        "odin-ocp simulate: error: --out '': an empty directory name; give a directory (e.g. --out results/run, "
        "or --out . for this one)")
    assert list(tmp_path.iterdir()) == []


def test_feedback_none_is_the_word_the_summaries_print(tmp_path, capsys):
    """Every summary and run file says "feedback none"; the option takes the same word."""
    out = tmp_path / "run"
    assert main(["synth", SURGE,
                     "--feedback", "none", "--seed", "2", "--out", str(out)]) == 0
    assert "feedback none" in capsys.readouterr().out
    assert "# feedback: none" in (out / "run.csv").read_text()
    code = main(["synth", SURGE,
                     "--feedback", "none,yaw", "--out", str(tmp_path / "both")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and err == "odin-ocp synth: error: feedback 'none' cannot be combined with loops (yaw)"
