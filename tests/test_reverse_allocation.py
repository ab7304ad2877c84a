"""Thrust maps in the allocation: commands that deliver the designed wrench.

With ``reverse_gain`` r a thruster delivers r x its command in reverse, with
``thruster_gain`` g_i g_i x its command. A wrench control is the wrench the body receives,
so its commands invert those maps (d / g, d / (g r) in reverse) and the thrusters' limits
apply to the commands. With thrusters as controls the limits are on the commands, so a
weaker reverse makes the optimum slower: on ODIN's surge two of the four horizontal
thrusters push in reverse in both directions, and the largest surge force that holds
sway and yaw at zero is 0.707 (2 F + 2 r R) (F = 12 N forward, R = 10 N reverse).
"""

import numpy as np
import pytest

from odin_ocp.common.errors import ProblemFileError
from odin_ocp.design.acceptance import final_error
from odin_ocp.design.pipeline import solve_single
from odin_ocp.design.problem import load_problem
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.simulate import simulate
from odin_ocp.model.thrusters import allocation_matrix, wrench_to_commands, wrench_to_thrusts

from .conftest import PROBLEMS
from .test_effects_physics import _rest_to_rest_time

MASS = 196.55               # m + M_uf of ODIN's surge (docs/spec.md section 2)
T_STAR = 17.957813          # docs/spec.md section 4: 4 m of surge with |F1| <= 15 N


def _solve(name, vehicle):
    problem = load_problem(PROBLEMS / f"{name}.yaml", vehicle)
    model = OdinModel(problem.vehicle)
    report, _, switching = solve_single(problem, model)
    return problem, model, report, switching


@pytest.mark.parametrize("effects", [{"reverse_gain": {"r": 0.7}},
                                     {"thruster_gain": {"g1": 0.8, "g6": 1.3}},
                                     {"thruster_gain": {"g3": 0.6}, "reverse_gain": {"r": 1.2}}],
                         ids=["reverse", "gains", "both"])
def test_commands_deliver_the_wrench(vehicle, effects):
    mapped = vehicle.with_effects(effects)
    model = OdinModel(mapped)
    rng = np.random.default_rng(3)
    for wrench in rng.normal(0.0, 8.0, size=(20, 6)):
        commands = wrench_to_commands(mapped, wrench)
        delivered = np.array(model.deliver(commands, model.p_nominal)).ravel()
        np.testing.assert_allclose(allocation_matrix(mapped) @ delivered, wrench, atol=1e-9)
    plain = np.array([12.0, -3.0, 6.5445, 0.4, -0.2, 1.0])
    np.testing.assert_array_equal(wrench_to_commands(vehicle, plain), wrench_to_thrusts(vehicle, plain))


def test_wrench_box_with_weaker_reverse_lands_in_the_same_time(vehicle):
    """The box bounds the delivered surge force, within the thrusters' reach at r = 0.8:
    the optimum is the nominal one, flown with 1/r times the reverse commands."""
    weak = vehicle.with_effects({"reverse_gain": {"r": 0.8}})
    problem, model, report, switching = _solve("surge_pure_4m", weak)
    assert report["status"] == "solved"
    assert switching.final_time == pytest.approx(T_STAR, abs=1e-6)
    assert switching.resim_final_error["position"] < 0.01
    first = switching.schedule.arcs[0]
    assert first.kind == "thrusts"   # the commands: a wrench arc would be allocated without the maps
    nominal = wrench_to_thrusts(vehicle, np.array([15.0, 0, vehicle.hold_force, 0, 0, 0]))
    np.testing.assert_allclose(first.thrusts, np.where(nominal < 0, nominal / 0.8, nominal), rtol=1e-6)
    # The nominal wrench schedule flown by the weak thrusters misses (its depth hold weakens).
    plain = _solve("surge_pure_4m", vehicle)[3].schedule
    assert plain.arcs[0].kind == "wrench"
    assert final_error(problem, simulate(model, plain).final_state)["position"] > 0.1


def test_thruster_controls_with_weaker_reverse_are_slower_by_the_closed_form(vehicle):
    weak = vehicle.with_effects({"reverse_gain": {"r": 0.8}})
    _, _, report, switching = _solve("surge_pure_4m_thrusters", weak)
    assert report["status"] == "solved" and switching.resim_final_error["position"] < 0.01
    expected = _rest_to_rest_time(MASS, force=0.707 * (2 * 12.0 + 2 * 0.8 * 10.0))
    nominal = _rest_to_rest_time(MASS, force=0.707 * (2 * 12.0 + 2 * 10.0))
    assert expected > nominal + 0.5
    assert switching.final_time == pytest.approx(expected, rel=1e-6)


def test_a_box_the_weak_thrusters_cannot_deliver_is_refused(vehicle):
    weak = vehicle.with_effects({"reverse_gain": {"r": 0.5}})
    with pytest.raises(ProblemFileError, match=r"F1 = -15 needs thruster 2 at -10\.61 N, beyond its 10 N reverse "
                                               r"limit \(the command that delivers it with reverse_gain\.r = 0\.5\)"):
        load_problem(PROBLEMS / "surge_pure_4m.yaml", weak)


def test_rectangle_with_weaker_reverse_and_a_delay(vehicle):
    """Both effects at once on the concatenated legs: every corner met. (The box corner
    F1 = F2 = -13 N needs 9.19 N of reverse on thruster 2: r = 0.95 asks 9.68 N of its 10 N.)"""
    from odin_ocp.design.legs import solve_legs

    both = vehicle.with_effects({"reverse_gain": {"r": 0.95}, "thruster_delay": {"d": 0.3}})
    problem = load_problem(PROBLEMS / "rectangle_5x4.yaml", both)
    legs = solve_legs(problem, OdinModel(problem.vehicle))
    assert legs.success
    assert max(e["position"] for e in legs.corner_errors) < 0.01
    assert all(arc.kind == "thrusts" for arc in legs.schedule.arcs)


def test_sensitivity_to_the_reverse_gain(vehicle):
    """Thrusters as controls: dT/dr of the schedule is the closed form's; a wrench box within
    reach: the delivered wrench does not depend on r, nor does T."""
    from odin_ocp.studies.sensitivity import local_sensitivity

    weak = vehicle.with_effects({"reverse_gain": {"r": 0.8}})
    study = local_sensitivity(load_problem(PROBLEMS / "surge_pure_4m_thrusters.yaml", weak),
                              parameters=["reverse_gain.r"])
    step = 1e-4
    closed = [_rest_to_rest_time(MASS, force=0.707 * (2 * 12.0 + 2 * r * 10.0)) for r in (0.8 - step, 0.8 + step)]
    assert study.schedule_d_final_time[0] == pytest.approx((closed[1] - closed[0]) / (2 * step), rel=1e-5)
    boxed = local_sensitivity(load_problem(PROBLEMS / "surge_pure_4m.yaml", weak), parameters=["reverse_gain.r"])
    assert abs(boxed.spec_report()["d_final_time"]["reverse_gain.r"]) < 1e-12   # round-off of map and inverse
