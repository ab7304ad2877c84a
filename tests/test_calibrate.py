"""Calibration: the seed's surge question and the inverse problem in general."""

import json
import math

import numpy as np
import pytest

from odin_ocp.studies.calibrate import calibrate, truncate_schedule
from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.simulate import simulate

from .conftest import PROBLEMS

SURGE = PROBLEMS / "surge_15N.yaml"


def _bisect(f, lo, hi, tol):
    f_lo = f(lo)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        if np.sign(f_mid) == np.sign(f_lo):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@pytest.fixture(scope="module")
def surge_answer(model):
    return calibrate(model, load_schedule(SURGE), {"x": 4.0}, ["drag.surge"])


def test_seed_surge_drag_scale_matches_independent_bisection(model, surge_answer):
    """F1 = 15 N for 15 s then 15 s coasting ends at x = 4 m for one drag.surge value.

    Checked against plain bisection on the fixed-step RK4 simulator (another method,
    no sensitivities, no Brent) to 1e-6.
    """
    schedule = load_schedule(SURGE)

    def miss(scale):
        p = model.parameters({"drag.surge": scale})
        return simulate(model, schedule, p=p, method="rk4", rk4_step_size=0.02, dt=30.0).final_state[0] - 4.0

    independent = _bisect(miss, 1.0, 2.0, 1e-7)
    assert surge_answer.success
    assert surge_answer.value == pytest.approx(independent, abs=1e-6)
    # The nominal model says about 5 m (docs/spec.md section 4), the calibrated one 4 m.
    assert surge_answer.nominal_achieved["x"] == pytest.approx(4.9863, abs=1e-4)
    assert surge_answer.achieved["x"] == pytest.approx(4.0, abs=1e-9)
    # Re-simulating with the accurate simulator at the answer lands on 4 m.
    p = model.parameters({"drag.surge": surge_answer.value})
    assert simulate(model, schedule, p=p).final_state[0] == pytest.approx(4.0, abs=1e-8)


def test_derivative_at_answer_matches_finite_difference(model, surge_answer):
    schedule = load_schedule(SURGE)
    h = 1e-4
    x = [simulate(model, schedule, p=model.parameters({"drag.surge": surge_answer.value + s}), dt=30.0)
         .final_state[0] for s in (h, -h)]
    assert surge_answer.jacobian[0, 0] == pytest.approx((x[0] - x[1]) / (2 * h), rel=1e-5)
    # 1 / slope: how far the answer moves per metre of observation error.
    assert surge_answer.observation_sensitivity()["x"] == pytest.approx(1 / surge_answer.jacobian[0, 0])


def test_linear_drag_calibration_hits_the_target(model):
    result = calibrate(model, load_schedule(SURGE), {"x": 4.0}, ["drag.linear.surge"])
    assert result.success
    p = model.parameters({"drag.linear.surge": result.value})
    assert simulate(model, load_schedule(SURGE), p=p, dt=30.0).final_state[0] == pytest.approx(4.0, abs=1e-8)
    # Only the linear term is free: it must grow by much more than the shared factor.
    assert result.value / 35.789 > 1.29


def test_observation_time_truncates_schedule(model):
    """x at t = 15 s (end of thrust) matched instead of the final x."""
    schedule = load_schedule(SURGE)
    hidden = model.parameters({"drag.surge": 1.4})
    observed = simulate(model, truncate_schedule(schedule, 15.0), p=hidden, dt=15.0).final_state[0]
    result = calibrate(model, schedule, {"x": observed}, ["drag.surge"], end_time=15.0)
    assert result.end_time == pytest.approx(15.0)
    assert result.value == pytest.approx(1.4, abs=1e-8)


def test_two_parameters_from_two_observations(model):
    """Surge and yaw drag factors from the final x and psi of one schedule (least squares)."""
    from odin_ocp.model.schedule import Schedule

    from .conftest import wrench
    schedule = Schedule.from_wrenches([10, 10], [wrench(F1=12, tau3=1.0, F3=6.5445), wrench(F3=6.5445)])
    hidden = model.parameters({"drag.surge": 1.3, "drag.yaw": 0.8})
    final = simulate(model, schedule, p=hidden, dt=20.0).final_state
    result = calibrate(model, schedule, {"x": final[0], "psi": final[5]}, ["drag.surge", "drag.yaw"])
    assert result.method == "least_squares"
    np.testing.assert_allclose(result.values, [1.3, 0.8], atol=1e-6)


@pytest.mark.parametrize("kwargs, message", [
    ({"targets": {"x": 4.0}, "parameters": ["drag.sure"]}, "unknown parameter 'drag.sure'"),
    ({"targets": {"xx": 4.0}, "parameters": ["drag.surge"]}, "unknown target state 'xx'"),
    ({"targets": {"x": 4.0}, "parameters": ["drag.surge", "drag.sway"]}, "2 parameters cannot be found from 1"),
    ({"targets": {"x": 4.0}, "parameters": ["drag.surge"], "bracket": (2.0, 3.0)}, r"no drag.surge in \[2, 3\]"),
    ({"targets": {"x": 40.0}, "parameters": ["drag.surge"]}, "could not bracket"),
], ids=["unknown-parameter", "unknown-state", "underdetermined", "bad-bracket", "unreachable"])
def test_bad_calibrations_are_reported(model, kwargs, message):
    with pytest.raises(OdinError, match=message):
        calibrate(model, load_schedule(SURGE), **kwargs)


def test_calibrate_command_prints_answer(model, capsys):
    assert main(["calibrate", str(SURGE), "--param", "drag.surge", "--target", "x=4", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    scale = report["parameters"]["drag.surge"]
    assert report["success"] is True
    # The answer is checked by the simulator itself: with it the run ends at x = 4 m.
    end = simulate(model, load_schedule(SURGE), p=model.parameters({"drag.surge": scale}), dt=30.0)
    assert end.final_state[0] == pytest.approx(4.0, abs=1e-6)
    assert main(["calibrate", str(SURGE), "--param", "drag.surge", "--target", "x=4"]) == 0
    assert f"drag.surge = {scale:.4f}" in capsys.readouterr().out


def test_calibrate_command_angle_target_in_degrees(tmp_path, model, capsys):
    """A yaw target is given in degrees on the command line (tau3 = 2 N m for 20 s: 113 deg nominal)."""
    schedule_file = tmp_path / "yaw.yaml"
    schedule_file.write_text("name: yaw\narcs:\n  - {duration: 20, wrench: {tau3: 2, F3: 6.5445}}\n")
    assert main(["calibrate", str(schedule_file), "--param", "drag.yaw", "--target", "psi=100", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["nominal_achieved"]["psi"] == pytest.approx(113.0354, abs=1e-3)
    scale = report["parameters"]["drag.yaw"]
    psi = simulate(model, load_schedule(schedule_file), p=model.parameters({"drag.yaw": scale}), dt=20.0)
    assert math.degrees(psi.final_state[5]) == pytest.approx(100.0, abs=1e-5)


def test_calibrate_command_bad_target_exits_1(capsys):
    assert main(["calibrate", str(SURGE), "--param", "drag.surge", "--target", "x=four"]) == 1
    assert "'four' is not a number" in capsys.readouterr().err


def _write_run(path, model, scale):
    """A synthetic run file (docs/spec.md section 5): thrusts commanded, x measured at 10 Hz."""
    schedule = load_schedule(SURGE)
    trajectory = simulate(model, schedule, p=model.parameters({"drag.surge": scale}), dt=0.1)
    thrusts = trajectory.thrusts
    lines = ["# vehicle: ODIN", "t,x,y," + ",".join(f"thrust_{i}" for i in range(1, 9))]
    for t, state, th in zip(trajectory.time, trajectory.states, thrusts):
        lines.append(",".join(f"{v:.10g}" for v in (t, state[0], state[1], *th)))
    path.write_text("\n".join(lines) + "\n")


def test_calibrate_from_run_file(tmp_path, model, capsys):
    run_file = tmp_path / "surge_run.csv"
    _write_run(run_file, model, 1.25)
    assert main(["calibrate", str(run_file), "--param", "drag.surge", "--target", "x", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["parameters"]["drag.surge"] == pytest.approx(1.25, abs=1e-4)
    assert math.isclose(report["end_time"], 30.0, abs_tol=1e-6)
