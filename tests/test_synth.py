"""Synthetic pool runs: sensors, hidden truth kept apart, feedback loops."""

import numpy as np
import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError
from odin_ocp.validation.runs.run_file import read_run
from odin_ocp.validation.runs.synthetic import parse_effect, read_truth, synthesize

from .conftest import PROBLEMS


def test_noiseless_nominal_run_is_the_model(vehicle):
    """No effect, no noise: the truth is the docs/spec.md section 4 surge reference (from 1.5 m depth)."""
    run, truth = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, noise="none")
    assert run.time[-1] == 30.0 and len(run.time) == 301
    assert run.measured["x"][-1] == pytest.approx(4.9863, abs=2e-4)
    assert run.measured["z"][-1] == pytest.approx(1.5, abs=1e-6)
    assert truth["effects"] == {} and truth["noise"] == "none"


def test_sensor_rates_and_noise_levels(vehicle):
    run, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, seed=11)
    clean, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, noise="none")
    # Video x, y at 2 Hz; depth and attitude at 10 Hz.
    x_times = run.time[np.isfinite(run.measured["x"])]
    np.testing.assert_allclose(np.diff(x_times), 0.5)
    assert np.all(np.isfinite(run.measured["z"])) and np.all(np.isfinite(run.measured["psi"]))
    for channel, sigma in (("x", 0.03), ("y", 0.03), ("z", 0.01), ("psi", np.radians(0.2)), ("phi", np.radians(0.2))):
        error = run.measured[channel] - clean.measured[channel]
        assert np.nanstd(error) == pytest.approx(sigma, rel=0.2), channel
    # Thrusts recorded at 10 Hz with the plan: 30 N of heave for 5 s, then the hold force.
    np.testing.assert_allclose(run.wrench[0, 2], 30.0)
    np.testing.assert_allclose(run.wrench[-1, 2], vehicle.hold_force)
    np.testing.assert_allclose(run.thrusts[10, 4:], -7.5)


def test_hidden_effects_change_the_truth_and_seeds_repeat(vehicle):
    nominal, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, noise="none")
    dragged, truth = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, effects={"drag": {"surge": 1.4}},
                                noise="none")
    assert truth["effects"] == {"drag": {"surge": 1.4}}
    # 40 % more surge drag: the vehicle covers about a quarter less ground.
    assert dragged.measured["x"][-1] == pytest.approx(0.75 * nominal.measured["x"][-1], rel=0.05)
    a, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, seed=5)
    b, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, seed=5)
    np.testing.assert_array_equal(a.measured["psi"], b.measured["psi"])


def test_current_run_starts_drifting_with_the_water(vehicle):
    run, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, effects={"current": {"cx": 0.02, "cy": -0.01}},
                        noise="none")
    # No horizontal thrust at all: the vehicle moves with the water from t = 0.
    assert run.measured["x"][-1] == pytest.approx(0.02 * 25, rel=1e-3)
    assert run.measured["y"][-1] == pytest.approx(-0.01 * 25, rel=1e-3)


def test_yaw_loop_holds_heading_and_its_corrections_are_recorded(vehicle):
    effects = {"yaw_moment": {"n": 0.3}}
    open_loop, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, effects=effects, noise="none")
    closed, truth = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, effects=effects, noise="none",
                               feedback=["yaw"])
    assert abs(np.degrees(open_loop.measured["psi"][-1])) > 20
    assert abs(np.degrees(closed.measured["psi"][-1])) < 1.0
    assert truth["feedback"] == ["yaw"] and "yaw" in truth["feedback_gains"]
    # The recorded thrusts hold the loop's yaw moment (-0.3 N m at the end) but not the plan.
    from odin_ocp.model.thrusters import thrusts_to_wrench

    recorded = thrusts_to_wrench(vehicle, closed.thrusts)
    assert recorded[-1, 5] == pytest.approx(-0.3, abs=0.02)
    np.testing.assert_allclose(closed.wrench[:, 5], 0.0)


def test_depth_loop_holds_the_planned_dive_against_extra_buoyancy(vehicle):
    effects = {"buoyancy": {"delta": 3.0}}
    plan, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, noise="none")
    open_loop, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, effects=effects, noise="none")
    closed, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, effects=effects, noise="none",
                           feedback=["depth"])
    open_error = abs(open_loop.measured["z"][-1] - plan.measured["z"][-1])
    closed_error = abs(closed.measured["z"][-1] - plan.measured["z"][-1])
    assert open_error > 0.5 and closed_error < 0.1


def test_cli_writes_run_and_truth_apart(tmp_path, capsys):
    out = tmp_path / "pool" / "run.csv"
    code = main(["synth", str(PROBLEMS / "surge_15N.yaml"), "--effect", "drag:surge=1.37",
                 "--effect", "current:cx=0.021", "--seed", "4", "--feedback", "yaw", "--out", str(out.parent)])
    assert code == 0
    text = out.read_text()
    # Nothing of the hidden truth in the run file.
    for secret in ("1.37", "0.021", "drag", "current"):
        assert secret not in "\n".join(l for l in text.splitlines() if l.startswith("#")), secret
    truth = read_truth(out)
    assert truth["effects"] == {"drag": {"surge": 1.37}, "current": {"cx": 0.021}}
    assert truth["seed"] == 4 and truth["feedback"] == ["yaw"]
    assert yaml.safe_load((tmp_path / "pool" / "run.truth.yaml").read_text())["schedule"] == "surge_15N"
    run = read_run(out)
    assert run.name == "pool" and run.thrusts.shape == (301, 8) and run.wrench is not None


@pytest.mark.parametrize("text, message", [
    ("drag", r"expected NAME:param=value"),
    ("wind:speed=3", r"unknown effect 'wind'"),
    ("drag:speed=3", r"effect 'drag' has no parameter 'speed'"),
    ("current:cx=fast", r"value of 'cx' is not a number"),
], ids=["no_params", "unknown_effect", "unknown_param", "not_a_number"])
def test_effect_option_errors(text, message):
    with pytest.raises(OdinError, match=message):
        parse_effect(text)


def test_unknown_feedback_loop_is_refused(vehicle):
    with pytest.raises(OdinError, match="unknown feedback loop 'pitch'"):
        synthesize(PROBLEMS / "surge_15N.yaml", vehicle, feedback=["pitch"])
