"""User effects that would be silently wrong, or crash, are one-line errors (issue 22, items 6, 12, 14,
15 and 19): a parameter that changes nothing, a misspelt coefficient, a hook returning a dict or None,
prints that would corrupt ``--json``, ``sys.exit`` in the user's code, math on CasADi symbols."""

import json
import textwrap

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.effect_files import EffectFileError, load_effect_file
from odin_ocp.model.effects import Coefficients, UnknownCoefficientError

from .conftest import PROBLEMS

HEADER = "import math\nimport sys\nimport casadi as ca\nfrom odin_ocp import Effect, Parameter\n\n"
SURGE = str(PROBLEMS / "surge_15N.yaml")


def _write(tmp_path, body, name="effects.py"):
    path = tmp_path / name
    path.write_text(HEADER + textwrap.dedent(body))
    return path


def _effect(hook_lines, parameters="{'k': Parameter(0.0, -1.0, 1.0)}", signature="wrench(self, x, thrust, p)"):
    """An effect class 'a' on line 6 of the file; its hook is defined on line 10, its body on line 11."""
    return (f"class A(Effect):\n    name = 'a'\n    parameters = {parameters}\n\n    def {signature}:\n"
            + textwrap.indent(textwrap.dedent(hook_lines), " " * 8))


REFUSED = {
    "misspelt-coefficient": (
        _effect("c.drag_lineer = c.drag_linear * (1 + p['k'])\n", signature="coefficients(self, c, p)"),
        r"^\S*effects\.py:11: effect 'a': coefficients\(\) sets c\.drag_lineer, which is not a coefficient "
        r"\(the coefficients are mass, added_mass, inertia, drag_linear, drag_quadratic, buoyancy_force, cb, cg, "
        r"water_velocity\)$"),
    "coefficients-returns-a-dict": (
        _effect("return {'drag_linear': c.drag_linear * (1 + p['k'])}\n", signature="coefficients(self, c, p)"),
        r"effects\.py:10: effect 'a': coefficients\(\) returns a dict; it must change c in place "
        r"\(c\.drag_linear = c\.drag_linear \* \.\.\.\) and return None$"),
    "unused-parameter": (
        _effect("return ca.vertcat(0, p['c'] * x[6], 0, 0, 0, 0)\n",
                parameters="{'c': Parameter(0.0, -1.0, 1.0), 'k': Parameter(0.0, -1.0, 1.0)}"),
        r"effects\.py:6: effect 'a': parameter 'k' changes nothing: wrench\(\) give the same values with it at "
        r"-1, 0 and 1 on every probe state \(does the hook use p\['k'\]"),
    "parameter-times-zero": (
        _effect("return ca.vertcat(0, 0 * p['k'] * x[6], 0, 0, 0, 0)\n"),
        r"effects\.py:6: effect 'a': parameter 'k' changes nothing"),
    "coefficient-unchanged": (
        _effect("c.drag_linear = c.drag_linear * ca.fmax(p['k'], 1)\n", signature="coefficients(self, c, p)",
                parameters="{'k': Parameter(0.5, 0.2, 0.9)}"),
        r"effects\.py:6: effect 'a': parameter 'k' changes nothing: coefficients\(\) give the same values"),
    "wrench-returns-none": (
        _effect("p['k'] * x[6]\n"),
        r"effects\.py:10: effect 'a': wrench\(\) returns None; it must return 6 values \(F1, F2, F3, tau1, tau2, "
        r"tau3\)$"),
    "thrust-returns-none": (
        _effect("command * p['k']\n", parameters="{'k': Parameter(1.0, 0.5, 1.5)}", signature="thrust(self, command, p)"),
        r"effects\.py:10: effect 'a': thrust\(\) returns None; it must return one thrust per thruster$"),
    "math-on-a-symbol": (
        _effect("return ca.vertcat(0, 0, 0, 0, 0, p['k'] * math.sin(x[5]))\n"),
        r"effects\.py:11: effect 'a': wrench\(\) uses math or numpy on a CasADi symbol \(math\.sin\(x\[3\]\), "
        r"float\(p\['k'\]\), \.\.\.\), which gives NaN; use CasADi's functions \(ca\.sin, ca\.sqrt"),
    "float-of-a-parameter": (
        _effect("return ca.vertcat(0, 0, 0, 0, 0, float(p['k']))\n"),
        r"effects\.py:11: effect 'a': wrench\(\) uses math or numpy on a CasADi symbol"),
    "exit-at-import": (
        "sys.exit(0)\n",
        r"effects\.py:6: cannot import: it calls sys\.exit\(0\); an effect file only defines effects$"),
    "exit-in-wrench": (
        _effect("sys.exit(0)\n"),
        r"effects\.py:11: effect 'a': wrench\(\) calls sys\.exit\(0\)$"),
    "exit-in-init": (
        "class A(Effect):\n    name = 'a'\n    parameters = {'k': Parameter(0.0, -1.0, 1.0)}\n\n"
        "    def __init__(self):\n        sys.exit(3)\n\n    def wrench(self, x, thrust, p):\n"
        "        return ca.vertcat(p['k'], 0, 0, 0, 0, 0)\n",
        r"effects\.py:11: effect 'a': __init__\(\) calls sys\.exit\(3\)$"),
}


@pytest.mark.parametrize("case", list(REFUSED), ids=list(REFUSED))
def test_an_effect_that_would_be_silently_wrong_is_refused(tmp_path, case):
    body, pattern = REFUSED[case]
    with pytest.raises(EffectFileError, match=pattern):
        load_effect_file(_write(tmp_path, body))


@pytest.mark.parametrize("case", ["misspelt-coefficient", "unused-parameter", "exit-at-import", "exit-in-wrench"])
def test_synth_refuses_it_in_one_line_and_writes_nothing(tmp_path, capsys, case):
    path = _write(tmp_path, REFUSED[case][0])
    out = tmp_path / "run"
    code = main(["synth", SURGE, "--effect-file", str(path), "--effect", "a:k=0.5", "--out", str(out)])
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert code == 1 and len(err) == 1 and err[0].startswith(f"odin-ocp synth: error: {path}:"), err
    assert captured.out == "" and not out.exists()


ACCEPTED = {
    # The phase acts only through the amplitude (neutral 0): moved alone it changes nothing.
    "phase-through-an-amplitude": _effect(
        "return ca.vertcat(0, 0, 0, 0, 0, p['a'] * ca.sin(x[5] + p['phase']))\n",
        parameters="{'a': Parameter(0.0, -2.0, 2.0), 'phase': Parameter(0.0, -3.0, 3.0)}"),
    # Changes only thrusts below 0.3 N.
    "narrow-dead-band": _effect("return ca.if_else(ca.fabs(command) > p['w'], command, 0)\n",
                                parameters="{'w': Parameter(0.0, 0.0, 0.3)}", signature="thrust(self, command, p)"),
    "numpy-functions-casadi-maps": _effect("return ca.vertcat(0, 0, 0, 0, 0, p['k'] * np.sin(x[5]))\n"),
    "coefficients-in-place": _effect("c.drag_linear = c.drag_linear * p['k']\n",
                                     parameters="{'k': Parameter(1.0, 0.5, 2.0)}", signature="coefficients(self, c, p)"),
}


@pytest.mark.parametrize("case", list(ACCEPTED), ids=list(ACCEPTED))
def test_effects_that_act_are_accepted(tmp_path, case):
    assert [c.name for c in load_effect_file(_write(tmp_path, "import numpy as np\n" + ACCEPTED[case]))] == ["a"]


@pytest.mark.parametrize("returned", ["[0, p['c'] * x[6], 0, 0, 0, 0]", "(0, p['c'] * x[6], 0, 0, 0, 0)",
                                      "(0.0, p['c'] * x[6], ca.SX(0), 0, 0, 0)"],
                         ids=["list", "tuple", "tuple-of-casadi-scalars"])
def test_wrench_may_return_a_list_or_tuple(tmp_path, vehicle, returned):
    path = _write(tmp_path, _effect(f"return {returned}\n", parameters="{'c': Parameter(0.0, -10.0, 10.0)}"))
    model = OdinModel(vehicle.with_effect_files([path]).with_effects({"a": {"c": 4.0}}))
    x = np.zeros(12)
    x[6] = 0.5
    # Sideways force c u on the mass plus sway added mass, as the skeg of test_effect_files.
    assert model.evaluate(x, np.zeros(8))[7] == pytest.approx(4.0 * 0.5 / (126.55 + 70.0), rel=1e-12)


def test_coefficients_refuses_unknown_attributes():
    c = Coefficients(mass=1.0)
    c.mass = 2.0
    with pytest.raises(UnknownCoefficientError, match=r"sets c\.drag_lineer, which is not a coefficient"):
        c.drag_lineer = 3.0
    with pytest.raises(UnknownCoefficientError, match=r"reads c\.masss"):
        c.masss


PRINTING = '''
print("importing my effects")

class Skeg(Effect):
    name = "skeg"
    parameters = {"c": Parameter(0.0, -10.0, 10.0, "N s/m")}

    def __init__(self):
        print("a skeg is made")

    def wrench(self, x, thrust, p):
        print("building the wrench")
        return ca.vertcat(0, p["c"] * x[6], 0, 0, 0, 0)
'''


def test_prints_in_an_effect_file_go_to_stderr_not_into_the_json(tmp_path, capsys):
    path = _write(tmp_path, PRINTING)
    code = main(["calibrate", SURGE, "--param", "drag.surge", "--target", "x=4.2", "--json", "--effect-file",
                 str(path)])
    captured = capsys.readouterr()
    assert code == 0
    report = json.loads(captured.out)  # stdout is the report and nothing else
    assert report["targets"] == {"x": 4.2}
    assert "importing my effects" in captured.err and "building the wrench" in captured.err
    assert "a skeg is made" in captured.err
