"""Effect values on the command line and in vehicle files (issue 22, item 11): a parameter given
twice is refused, a value far outside what a vehicle may have is warned about in one line."""

import warnings

import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError, OdinWarning
from odin_ocp.model.effects import builtin_effects
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.runs.synthetic import parse_effect

from .conftest import PROBLEMS

SURGE = str(PROBLEMS / "surge_15N.yaml")


def test_a_parameter_given_twice_in_one_effect_option():
    with pytest.raises(OdinError, match=r"^--effect 'drag:surge=1.2,surge=1.3': parameter 'surge' is given twice; "
                                        r"give each once$"):
        parse_effect("drag:surge=1.2,surge=1.3")


@pytest.mark.parametrize("options, message", [
    (["--effect", "drag:surge=1.2,surge=1.3"], "--effect 'drag:surge=1.2,surge=1.3': parameter 'surge' is given twice"),
    (["--effect", "drag:surge=1.2", "--effect", "drag:sway=1.1,surge=1.3"],
     "--effect 'drag:sway=1.1,surge=1.3': parameter 'surge' of effect 'drag' is already given by an earlier --effect"),
], ids=["one-option", "two-options"])
def test_synth_refuses_a_parameter_given_twice(tmp_path, capsys, options, message):
    out = tmp_path / "run"
    assert main(["synth", SURGE, *options, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"odin-ocp synth: error: {message}; give each once"
    assert not out.exists()


def test_calibrate_refuses_a_target_given_twice(tmp_path, capsys):
    assert main(["calibrate", SURGE, "--param", "drag.surge", "--target", "x=4", "--target", "x=4.5"]) == 1
    assert capsys.readouterr().err.strip() == ("odin-ocp calibrate: error: --target x=4.5: state 'x' is given twice; "
                                               "give each target once")


def test_every_builtin_parameter_has_a_plausible_range_around_its_bounds():
    for effect in builtin_effects():
        for name, parameter in effect.parameters.items():
            low, high = parameter.plausible
            assert low <= parameter.lower < parameter.upper <= high, (effect.name, name)


@pytest.mark.parametrize("effect, message", [
    ("thruster_delay:d=100", "field 'effects.thruster_delay.d' = 100 s is far outside its plausible range "
                                  "(0 to 5 s); check the value and its unit"),
    ("reverse_gain:r=5", "field 'effects.reverse_gain.r' = 5 is far outside its plausible range (0 to 2); "
                              "check the value and its unit"),
    ("current:cx=3", "field 'effects.current.cx' = 3 m/s is far outside its plausible range (-2 to 2 m/s); "
                           "check the value and its unit"),
], ids=["delay-100s", "reverse-gain-5", "current-3m/s"])
def test_an_implausible_effect_value_is_one_warning_line(tmp_path, capsys, effect, message):
    out = tmp_path / "run"
    assert main(["synth", SURGE, "--effect", effect, "--noise", "none", "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"odin-ocp synth: warning: --effect: {message}"]
    assert (out / "run.csv").exists()


def test_a_plausible_value_says_nothing(tmp_path, capsys):
    assert main(["synth", SURGE, "--effect", "thruster_delay:d=0.4", "--noise", "none",
                 "--out", str(tmp_path / "run")]) == 0
    assert capsys.readouterr().err == ""


def test_an_implausible_value_in_a_vehicle_file(tmp_path, capsys):
    document = yaml.safe_load((PROBLEMS / "odin.yaml").read_text())
    document["effects"] = {"drag": {"surge": 1.0e9}}
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.warns(OdinWarning, match=rf"^{path}: field 'effects.drag.surge' = 1e\+09 is far outside its "
                                         r"plausible range \(0.05 to 20\); check the value and its unit$"):
        vehicle = load_vehicle(path)
    assert vehicle.effects["drag"]["surge"] == 1.0e9  # taken as written: a warning, not an error
    # On the command line, once, however often the file is read.
    assert main(["export", SURGE, "--vehicle", str(path), "--out", str(tmp_path / "e")]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert lines == [f"odin-ocp export: warning: {path}: field 'effects.drag.surge' = 1e+09 is far outside its "
                     f"plausible range (0.05 to 20); check the value and its unit"]


def test_the_shipped_vehicles_warn_about_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error", OdinWarning)
        for name in ("odin.yaml", "bluerov2_heavy.yaml"):
            load_vehicle(PROBLEMS / name)
