"""User effects (docs/spec.md section 11): the public Effect API, effect files on the command
line, broken files as one-line errors, and vehicle files that record their effect files."""

import textwrap

import numpy as np
import pytest
import yaml

from odin_ocp import Effect, Parameter, rotation
from odin_ocp.cli import main
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.effect_files import EffectFileError, load_effect_file
from odin_ocp.model.parameters import INDEX, PARAMETERS
from odin_ocp.model.schedule import Schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import PROBLEMS, wrench

SKEG = '''
import casadi as ca
from odin_ocp import Effect, Parameter, rotation

class Skeg(Effect):
    """A fin that pushes sideways in proportion to the surge speed."""
    name = "skeg"
    parameters = {"c": Parameter(neutral=0.0, lower=-10.0, upper=10.0, unit="N s/m")}

    def wrench(self, x, thrust, p):
        return ca.vertcat(0, p["c"] * x[6], 0, 0, 0, 0)
'''

DEPTH_BUOYANCY = '''
import casadi as ca
from odin_ocp import Effect, Parameter, rotation

class Compression(Effect):
    """Buoyancy that falls with depth as the hull compresses: k N less lift per metre of depth."""
    name = "compression"
    parameters = {"k": Parameter(0.0, -5.0, 5.0, "N/m")}

    def wrench(self, x, thrust, p):
        down = rotation(x[3], x[4], x[5]).T @ ca.vertcat(0, 0, p["k"] * x[2])
        return ca.vertcat(down, 0, 0, 0)


class DeadBand(Effect):
    """Thrusters that deliver nothing below 0.5 N: a thrust map."""
    name = "dead_band"
    parameters = {"width": Parameter(0.0, 0.0, 2.0, "N")}

    def thrust(self, command, p):
        return ca.if_else(ca.fabs(command) > p["width"], command, 0)
'''


def _write(tmp_path, text, name="effects.py"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_public_api_imports_and_builtins_use_it(model):
    assert issubclass(type(model.effect("trim")), Effect)
    assert all(isinstance(e, Effect) for e in model.effects)
    assert isinstance(model.effect("drag").parameters["surge"], Parameter)
    np.testing.assert_allclose(np.array(rotation(0, 0, np.pi / 2)), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    # The built-in vector: section 10 names first, then the effects in section 6 order.
    assert model.parameter_names == PARAMETERS
    assert PARAMETERS[-21:-11] == ("inertia.factor.yaw", "body_force.fx", "body_force.fy", "body_force.fz",
                                   *(f"sensor_offset.{s}.{a}" for s in ("depth", "dvl") for a in "xyz"))
    assert PARAMETERS[-11:] == (*(f"thruster_position.z{i}" for i in range(1, 9)), "thrust_scale.k",
                                "thrust_dead_zone.d", "supply_sag.c")
    assert INDEX["current.cx"] == model.index["current.cx"]
    assert model.parameter_name("added_mass", "surge") == "added_mass.factor.surge"
    assert model.bounds("trim.x") == (-0.01, 0.01)


def test_user_effect_extends_the_model_vector(tmp_path, vehicle):
    path = _write(tmp_path, SKEG)
    with_skeg = vehicle.with_effect_files([path]).with_effects({"skeg": {"c": 4.0}})
    model = OdinModel(with_skeg)
    assert model.parameter_names[:len(PARAMETERS)] == PARAMETERS
    assert model.parameter_names[-1] == "skeg.c" and model.n_params == len(PARAMETERS) + 1
    assert model.p_nominal[-1] == 4.0
    x = np.zeros(12)
    x[6] = 0.5
    # Sideways force c u on the mass plus sway added mass.
    assert model.evaluate(x, np.zeros(8))[7] == pytest.approx(4.0 * 0.5 / (126.55 + 70.0), rel=1e-12)
    # Neutral: the model is unchanged.
    plain = OdinModel(vehicle.with_effect_files([path]))
    np.testing.assert_allclose(plain.evaluate(x, np.ones(8)), OdinModel(vehicle).evaluate(x, np.ones(8)),
                               rtol=1e-15, atol=1e-15)


def test_thrust_map_and_depth_wrench(tmp_path, vehicle):
    path = _write(tmp_path, DEPTH_BUOYANCY)
    loaded = load_effect_file(path)
    assert [cls.name for cls in loaded] == ["compression", "dead_band"]
    model = OdinModel(vehicle.with_effect_files([path]).with_effects({"dead_band": {"width": 0.5},
                                                                    "compression": {"k": 2.0}}))
    command = np.array([0.3, -0.4, 0.6, -2.0, 0.0, 1.0, -0.49, 0.51])
    delivered = np.array(model.deliver(command, model.p_nominal)).ravel()
    np.testing.assert_allclose(delivered, np.where(np.abs(command) > 0.5, command, 0.0))
    # At 2 m depth, 4 N less lift than the nominal vehicle: it sinks at 4 / (m + M_w) more.
    x = np.zeros(12)
    x[2] = 2.0
    nominal = OdinModel(vehicle).evaluate(x, np.zeros(8))[8]
    assert model.evaluate(x, np.zeros(8))[8] - nominal == pytest.approx(4.0 / (126.55 + 70.0), rel=1e-12)


BROKEN = {
    "syntax": ("from odin_ocp import Effect\nclass A(Effect)\n    name = 'a'\n", r"effects\.py:2: cannot import: SyntaxError"),
    "import": ("import casadi\nimport no_such_module_for_odin\n", r"effects\.py:2: cannot import: ModuleNotFoundError"),
    "raises": ("x = 1\nraise ValueError('bad constant')\n", r"effects\.py:2: cannot import: ValueError: bad constant"),
    "empty": ("import casadi\nVALUE = 3\n", r"effects\.py: defines no effect"),
    "shape": ("import casadi as ca\nfrom odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'a'\n"
              "    parameters = {'c': Parameter(0.0, -1.0, 1.0)}\n    def wrench(self, x, thrust, p):\n"
              "        return ca.vertcat(0, p['c'], 0)\n", r"effects\.py:6: effect 'a': wrench\(\) returns shape 3x1, needs 6"),
    "thrust_shape": ("import casadi as ca\nfrom odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'a'\n"
                     "    parameters = {'c': Parameter(1.0, 0.0, 2.0)}\n    def thrust(self, command, p):\n"
                     "        return p['c'] * command[0:4]\n", r"effects\.py:6: .*thrust\(\).*returns shape 4x1, needs 8"),
    "nonfinite": ("import casadi as ca\nfrom odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'a'\n"
                  "    parameters = {'c': Parameter(0.0, -1.0, 1.0)}\n    def wrench(self, x, thrust, p):\n"
                  "        return ca.vertcat(0, 0, 0, 0, 0, p['c'] / x[6])\n",
                  r"effects\.py:6: effect 'a': wrench\(\) returns a non-finite value"),
    "unbounded": ("import casadi as ca\nfrom odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'a'\n"
                  "    parameters = {'c': Parameter(0.0)}\n    def wrench(self, x, thrust, p):\n"
                  "        return ca.vertcat(0, 0, 0, 0, 0, p['c'])\n",
                  r"effects\.py:3: effect 'a': parameter 'c' has no bounds"),
    "hook_error": ("import casadi as ca\nfrom odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'a'\n"
                   "    parameters = {'c': Parameter(0.0, -1.0, 1.0)}\n    def wrench(self, x, thrust, p):\n"
                   "        return ca.vertcat(0, 0, 0, 0, 0, p['d'])\n",
                   r"effects\.py:7: effect 'a': wrench\(\) fails on CasADi symbols: KeyError"),
    "not_neutral": ("import casadi as ca\nfrom odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'a'\n"
                    "    parameters = {'c': Parameter(0.0, -1.0, 1.0)}\n    def wrench(self, x, thrust, p):\n"
                    "        return ca.vertcat(1 + p['c'], 0, 0, 0, 0, 0)\n",
                    r"effects\.py:6: .*not zero at the neutral parameter values"),
    "builtin_name": ("import casadi as ca\nfrom odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'drag'\n"
                     "    parameters = {'c': Parameter(0.0, -1.0, 1.0)}\n    def wrench(self, x, thrust, p):\n"
                     "        return ca.vertcat(0, 0, 0, 0, 0, p['c'])\n", r"effects\.py:3: effect 'drag' has the name of a built-in"),
    "no_hook": ("from odin_ocp import Effect, Parameter\nclass A(Effect):\n    name = 'a'\n"
                "    parameters = {'c': Parameter(0.0, -1.0, 1.0)}\n", r"effects\.py:2: effect 'a' defines neither"),
}


@pytest.mark.parametrize("case", list(BROKEN), ids=list(BROKEN))
def test_broken_effect_file_is_a_one_line_error(tmp_path, case, capsys):
    text, pattern = BROKEN[case]
    path = _write(tmp_path, text)
    with pytest.raises(EffectFileError, match=pattern):
        load_effect_file(path)
    # On the command line: one line on stderr naming the file, exit 1, nothing written.
    out = tmp_path / "out"
    code = main(["simulate", str(PROBLEMS / "surge_15N.yaml"), "--effect-file", str(path), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and str(path) in err[0], err
    assert not out.exists()


def test_missing_effect_file(tmp_path, capsys):
    code = main(["synth", str(PROBLEMS / "surge_15N.yaml"), "--effect-file", str(tmp_path / "none.py"),
                 "--out", str(tmp_path / "run")])
    assert code == 1 and "none.py: effect file not found" in capsys.readouterr().err


def test_synth_with_a_user_effect_on_the_command_line(tmp_path, capsys):
    path = _write(tmp_path, SKEG)
    out = tmp_path / "run"
    assert main(["synth", str(PROBLEMS / "surge_15N.yaml"), "--effect-file", str(path), "--effect", "skeg:c=3",
                 "--noise", "none", "--out", str(out)]) == 0
    truth = yaml.safe_load((out / "run.truth.yaml").read_text())
    assert truth["effects"] == {"skeg": {"c": 3.0}} and truth["effect_files"] == [str(path)]
    # Without the file the effect is unknown, and the error says where to get it.
    assert main(["synth", str(PROBLEMS / "surge_15N.yaml"), "--effect", "skeg:c=3", "--out",
                 str(tmp_path / "other")]) == 1
    assert "unknown effect 'skeg'" in capsys.readouterr().err


def test_synthetic_truth_with_a_user_effect_is_the_simulated_truth(tmp_path, vehicle):
    """The skeg turns a surge into a sideways drift: synth's truth against CVODES of the same model."""
    path = _write(tmp_path, SKEG)
    with_file = vehicle.with_effect_files([path])
    run, truth = synthesize(PROBLEMS / "surge_15N.yaml", with_file, effects={"skeg": {"c": 5.0}}, noise="none",
                            start=(0.0, 0.0, 0.0))
    model = OdinModel(with_file.with_effects({"skeg": {"c": 5.0}}))
    reference = simulate(model, Schedule.from_wrenches([15, 15], [wrench(F1=15, F3=6.5445), wrench(F3=6.5445)]),
                         dt=0.1)
    np.testing.assert_allclose(truth["true_states"][:, :3], reference.at(run.time)[:, :3], atol=1e-4)
    assert reference.final_state[1] > 0.3  # a real sideways drift


def test_vehicle_file_records_effect_files_relative_to_itself(tmp_path, vehicle, capsys):
    effects_dir, vehicle_dir = tmp_path / "physics", tmp_path / "vehicles"
    effects_dir.mkdir()
    path = _write(effects_dir, SKEG, "skeg.py")
    fitted = vehicle.with_effect_files([path]).with_effects({"skeg": {"c": 5.0}})
    saved = fitted.save(vehicle_dir / "fitted.yaml") if vehicle_dir.mkdir() is None else None
    document = yaml.safe_load(saved.read_text())
    assert document["effect_files"] == ["../physics/skeg.py"]
    again = load_vehicle(saved)
    assert [c.name for c in again.user_effects] == ["skeg"] and again.effects["skeg"] == {"c": 5.0}
    # simulate with the fitted vehicle needs no --effect-file, and the skeg acts.
    out = tmp_path / "sim"
    schedule = tmp_path / "surge.yaml"
    schedule.write_text(yaml.safe_dump({"name": "surge", "kind": "schedule", "arcs": [
        {"duration": 15, "wrench": {"F1": 15, "F3": 6.5445}}]}))
    assert main(["simulate", str(schedule), "--vehicle", str(saved), "--out", str(out), "--no-figures"]) == 0
    final_y = float(capsys.readouterr().out.split("y = ")[1].split(" ")[0])
    reference = simulate(OdinModel(fitted), Schedule.from_wrenches([15], [wrench(F1=15, F3=6.5445)]))
    assert final_y == pytest.approx(reference.final_state[1], abs=1e-4) and final_y > 0.1
    # A recorded file that has gone is a one-line error naming the vehicle file.
    path.unlink()
    assert main(["simulate", str(schedule), "--vehicle", str(saved), "--out", str(tmp_path / "x")]) == 1
    assert "effect file ../physics/skeg.py not found" in capsys.readouterr().err
