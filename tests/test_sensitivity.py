"""Forward sensitivities of a schedule's final state, and the exact 1-DOF optimum."""

import numpy as np
import pytest

from odin_ocp.common.errors import OdinError
from odin_ocp.model.schedule import Schedule, load_schedule
from odin_ocp.studies.sensitivity import DRAG_COEFFICIENTS, ScheduleSensitivity, one_dof_min_time
from odin_ocp.model.simulate import simulate

from .conftest import PROBLEMS, wrench

H = 6.5445
# A 3-D schedule that moves every degree of freedom, so every drag coefficient matters.
TUMBLE = Schedule.from_wrenches(
    [6, 4, 5], [wrench(F1=10, F2=-4, F3=12, tau1=1.0, tau2=-0.8, tau3=1.5),
                wrench(F2=8, F3=H, tau1=-0.5, tau3=-1.0), wrench(F3=H)], name="tumble")


def _central_difference(model, schedule, name, value, step):
    finals = []
    for v in (value + step, value - step):
        p = model.parameters({name: v})
        finals.append(simulate(model, schedule, p=p, dt=schedule.total_duration, rtol=1e-12, atol=1e-12)
                      .final_state)
    return (finals[0] - finals[1]) / (2 * step)


@pytest.mark.parametrize("name", ["drag.surge", "drag.linear.surge", "drag.quadratic.surge", "current.cx",
                                  "added_mass.surge"])
def test_surge_final_state_derivative_matches_central_difference(model, name):
    schedule = load_schedule(PROBLEMS / "surge_15N.yaml")
    sens = ScheduleSensitivity(model, schedule, [name]).evaluate()
    value = sens.values[0]
    step = 1e-4 * max(1.0, abs(value))
    fd = _central_difference(model, schedule, name, value, step)
    np.testing.assert_allclose(sens.jacobian[:, 0], fd, rtol=1e-5, atol=1e-7)
    assert sens.final_state[0] == pytest.approx(4.9863, abs=1e-4)


def test_every_drag_coefficient_on_a_6dof_schedule(model):
    sens = ScheduleSensitivity(model, TUMBLE, DRAG_COEFFICIENTS).evaluate()
    assert sens.jacobian.shape == (12, 12)
    for j, name in enumerate(DRAG_COEFFICIENTS):
        value = sens.values[j]
        fd = _central_difference(model, TUMBLE, name, value, 1e-4 * value)
        np.testing.assert_allclose(sens.jacobian[:, j], fd, rtol=1e-4, atol=1e-7, err_msg=name)
        # Every drag coefficient slows something down on this schedule.
        assert np.max(np.abs(sens.jacobian[:, j])) > 1e-5, name


def test_thruster_lag_is_carried_across_arcs(model):
    schedule = load_schedule(PROBLEMS / "surge_15N.yaml")
    base = model.parameters({"thruster_lag.tau": 0.5})
    sens = ScheduleSensitivity(model, schedule, ["thruster_lag.tau"], p=base).evaluate()
    finals = [simulate(model, schedule, p=model.parameters({"thruster_lag.tau": t}), dt=30.0,
                       rtol=1e-12, atol=1e-12).final_state for t in (0.5 + 1e-4, 0.5 - 1e-4)]
    np.testing.assert_allclose(sens.jacobian[:, 0], (finals[0] - finals[1]) / 2e-4, rtol=1e-5, atol=1e-7)
    # The run starts in equilibrium (thrust already on), so the lag only stretches the
    # end of the push: the vehicle coasts further than the lag-free 4.9863 m.
    assert sens.final_state[0] > 4.9863 + 0.1


def test_final_state_matches_simulator(model):
    sens = ScheduleSensitivity(model, TUMBLE, ["drag.yaw"])
    np.testing.assert_allclose(sens.final_state(), simulate(model, TUMBLE).final_state, atol=1e-6)


def test_unknown_parameter_is_named(model):
    with pytest.raises(OdinError, match="unknown parameter 'drag.lineer.surge'"):
        ScheduleSensitivity(model, TUMBLE, ["drag.lineer.surge"])


@pytest.mark.parametrize("distance, limit, time, switch", [
    (4.0, 15.0, 17.957813, 15.030366), (3.0, 13.0, 16.084565, None)], ids=["4m-15N", "3m-13N"])
def test_exact_one_dof_optimum_matches_spec(distance, limit, time, switch):
    total, t_switch = one_dof_min_time(196.55, 35.789, 36.836, limit, distance)
    assert total == pytest.approx(time, abs=1e-6)
    if switch is not None:
        assert t_switch == pytest.approx(switch, abs=1e-6)
