"""The new built-in effects of docs/spec.md section 6 against closed-form answers.

trim: the static pitch and roll of a weight off the centre (moment balance with the
CB above the CG); reverse_gain: terminal speeds of the reduced reverse thrust;
added_mass: the initial acceleration F / (m + f M_f); thruster_delay: the response
shifted by exactly d, in every simulator.
"""

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import Schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.model.thrusters import wrench_to_thrusts
from odin_ocp.validation.comparison.simulation import simulate_samples
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import wrench

MASS, GRAVITY = 126.55, 9.81
RESTORING = 1248.0 * 0.01  # rho g V |z_B|, N m per unit sine
ADDED = 70.0


def terminal_speed(force, d1, d2):
    """Speed where linear + quadratic drag balance a constant force."""
    return (-d1 + np.sqrt(d1 ** 2 + 4 * d2 * force)) / (2 * d2)


def _neutral(vehicle, **effects):
    """The vehicle made neutrally buoyant (so that it rests), with ``effects``."""
    return vehicle.with_effects({"buoyancy": {"delta": vehicle.net_weight}, **effects})


@pytest.mark.parametrize("offset", [0.0005, 0.001, -0.002], ids=["0.5mm", "1mm", "-2mm"])
def test_trim_x_offset_pitches_to_the_moment_balance(vehicle, offset):
    """Weight m g at (x, 0, 0), CB 1 cm above: -x m g cos(theta) = rho g V h sin(theta)."""
    model = OdinModel(_neutral(vehicle, trim={"x": offset}))
    trajectory = simulate(model, Schedule.from_wrenches([40], [wrench()]), dt=1.0)
    expected = np.arctan(-offset * MASS * GRAVITY / RESTORING)
    assert trajectory.final_state[4] == pytest.approx(expected, abs=1e-7)
    assert abs(trajectory.final_state[3]) < 1e-9  # no roll
    # 1 mm tilts ODIN by 5.7 deg: the restoring moment is small against m g.
    if offset == 0.001:
        assert np.degrees(expected) == pytest.approx(-5.68, abs=0.01)
    np.testing.assert_allclose(model.rest_attitude(np.zeros(8)), [0.0, expected], atol=1e-9)


@pytest.mark.parametrize("offset", [0.001, -0.0015], ids=["1mm", "-1.5mm"])
def test_trim_y_offset_rolls_to_the_moment_balance(vehicle, offset):
    model = OdinModel(_neutral(vehicle, trim={"y": offset}))
    trajectory = simulate(model, Schedule.from_wrenches([40], [wrench()]), dt=1.0)
    assert trajectory.final_state[3] == pytest.approx(np.arctan(offset * MASS * GRAVITY / RESTORING), abs=1e-7)
    assert abs(trajectory.final_state[4]) < 1e-9


def test_trim_hold_wrench_cancels_the_weight_moment(vehicle):
    """The station-keeping wrench holds a trimmed vehicle level: tau = -(y m g, -x m g, 0)."""
    model = OdinModel(vehicle.with_effects({"trim": {"x": 0.001, "y": -0.002}}))
    hold = np.array(model.hold(model.p_nominal)).ravel()
    np.testing.assert_allclose(hold[3:5], [0.002 * MASS * GRAVITY, 0.001 * MASS * GRAVITY], rtol=1e-12)
    trajectory = simulate(model, Schedule.from_wrenches([30], [hold]), dt=1.0)
    np.testing.assert_allclose(trajectory.final_state, 0.0, atol=1e-9)


@pytest.mark.parametrize("r", [0.5, 0.8])
@pytest.mark.parametrize("sign", [1, -1], ids=["forward", "reverse"])
def test_reverse_gain_surge_terminal_speed(vehicle, r, sign):
    """F1 = +-15 N runs two of thrusters 1-4 in reverse: F1 delivered = 15 (1 + r) / 2."""
    model = OdinModel(vehicle.with_effects({"reverse_gain": {"r": r}}))
    trajectory = simulate(model, Schedule.from_wrenches([60], [wrench(F1=sign * 15.0, F3=vehicle.hold_force)]),
                          dt=5.0)
    nominal = terminal_speed(15.0, 35.789, 36.836)
    expected = terminal_speed(15.0 * (1 + r) / 2, 35.789, 36.836)
    assert trajectory.final_state[6] == pytest.approx(sign * expected, rel=1e-6)
    assert expected < nominal


def test_reverse_gain_weakens_the_depth_hold(vehicle):
    """The vertical thrusters hold depth in reverse: with r = 0.5 only half the hold is delivered,
    and ODIN rises at the terminal speed of the missing 3.27 N."""
    model = OdinModel(vehicle.with_effects({"reverse_gain": {"r": 0.5}}))
    trajectory = simulate(model, Schedule.from_wrenches([80], [wrench(F3=vehicle.hold_force)]), dt=5.0)
    expected = terminal_speed(0.5 * vehicle.hold_force, 31.1602, 34.8251)
    assert trajectory.final_state[8] == pytest.approx(-expected, rel=1e-6)


def test_reverse_gain_changes_no_forward_thrust(model, vehicle):
    forward = vehicle.with_effects({"reverse_gain": {"r": 0.3}})
    command = np.array([5.0, -5.0, 2.0, -1.0, 0.0, -3.0, 1.0, 4.0])
    delivered = np.array(OdinModel(forward).deliver(command, forward.parameter_vector())).ravel()
    np.testing.assert_allclose(delivered, np.where(command < 0, 0.3 * command, command), rtol=1e-15)


@pytest.mark.parametrize("axis, column, force", [("surge", 6, "F1"), ("sway", 7, "F2"), ("heave", 8, "F3")])
@pytest.mark.parametrize("factor", [0.5, 1.6])
def test_added_mass_factor_scales_the_initial_acceleration(vehicle, axis, column, force, factor):
    """From rest with net force F: acceleration F / (m + f M_f)."""
    model = OdinModel(_neutral(vehicle, added_mass={axis: factor}))
    thrust = wrench_to_thrusts(vehicle, wrench(**{force: 12.0}))
    acceleration = model.evaluate(np.zeros(12), thrust)[column]
    assert acceleration == pytest.approx(12.0 / (MASS + factor * ADDED), rel=1e-12)
    # And the integrated response: u(t) ~ a t for small t.
    trajectory = simulate(model, Schedule.from_wrenches([0.002], [wrench(**{force: 12.0})]), dt=0.001)
    assert trajectory.final_state[column] / 0.002 == pytest.approx(12.0 / (MASS + factor * ADDED), rel=1e-3)


def test_added_mass_leaves_the_terminal_speed(vehicle):
    model = OdinModel(vehicle.with_effects({"added_mass": {"surge": 2.0}}))
    trajectory = simulate(model, Schedule.from_wrenches([80], [wrench(F1=15.0, F3=vehicle.hold_force)]), dt=5.0)
    assert trajectory.final_state[6] == pytest.approx(terminal_speed(15.0, 35.789, 36.836), rel=1e-6)


def _step_schedule(vehicle):
    hold = wrench(F3=vehicle.hold_force)
    return Schedule.from_wrenches([3.0, 8.0, 4.0, 6.0, 5.0],
                                  [hold, wrench(F1=15, F3=vehicle.hold_force, tau3=1.0), hold,
                                   wrench(F2=-10, F3=vehicle.hold_force, tau3=-1.5), hold])


@pytest.mark.parametrize("delay", [0.25, 0.4, 1.3])
def test_delay_shifts_the_response_by_exactly_d(vehicle, delay):
    """The schedule starts at rest holding depth, so the delayed run is the nominal one, late by d."""
    schedule = _step_schedule(vehicle)
    nominal = simulate(OdinModel(vehicle), schedule, dt=0.05)
    delayed = simulate(OdinModel(vehicle.with_effects({"thruster_delay": {"d": delay}})), schedule, dt=0.05)
    late = delayed.time >= delay
    np.testing.assert_allclose(delayed.states[late], nominal.at(delayed.time[late] - delay), atol=2e-6)
    np.testing.assert_allclose(delayed.states[~late], 0.0, atol=1e-12)
    assert len(delayed.arc_end_states) == len(schedule.arcs)


def test_delay_holds_the_first_command_until_d(vehicle):
    """Starting with a command: it is received before t = d (equilibrium), so its arc lasts d longer."""
    go, hold = wrench(F1=15, F3=vehicle.hold_force), wrench(F3=vehicle.hold_force)
    delayed = simulate(OdinModel(vehicle.with_effects({"thruster_delay": {"d": 0.5}})),
                       Schedule.from_wrenches([5.0, 10.0], [go, hold]), dt=0.05)
    stretched = simulate(OdinModel(vehicle), Schedule.from_wrenches([5.5, 9.5], [go, hold]), dt=0.05)
    np.testing.assert_allclose(delayed.final_state, stretched.final_state, atol=1e-7)


@pytest.mark.parametrize("delay", [0.0, 0.3, 0.37])
def test_run_simulation_and_synth_agree_with_cvodes_on_a_delay(vehicle, delay):
    """The fits' fixed-step simulation (step-averaged delay) and the synthetic truth (exact split
    ticks) against CVODES, with a lag as well (delay, then lag)."""
    truth = vehicle.with_effects({"thruster_delay": {"d": delay}, "thruster_lag": {"tau": 0.3}})
    model = OdinModel(truth)
    schedule = _step_schedule(vehicle)
    reference = simulate(model, schedule, dt=0.1)
    time = np.arange(len(reference.time)) * 0.1
    fast = simulate_samples(model, time, schedule.command_at(vehicle, time), np.zeros(12), model.p_nominal, 0.05)
    assert np.max(np.abs(fast[:, :3] - reference.states[:, :3])) < 2e-4
    run, hidden = synthesize(schedule, vehicle, effects={"thruster_delay": {"d": delay},
                                                         "thruster_lag": {"tau": 0.3}}, noise="none",
                             start=(0.0, 0.0, 0.0))
    states = hidden["true_states"]
    assert np.max(np.abs(states[:, :3] - reference.at(run.time)[:, :3])) < 2e-4


def test_delay_sensitivity_matches_finite_differences(vehicle):
    """d(state)/d(delay) from the fits' sensitivity step, against a central difference."""
    from odin_ocp.validation.comparison.simulation import integration_grid, march

    truth = vehicle.with_effects({"thruster_delay": {"d": 0.33}})
    model = OdinModel(truth)
    schedule = _step_schedule(vehicle)
    time = np.arange(0, 26.0, 0.1)
    grid = integration_grid(time, schedule.command_at(vehicle, time), 0.05)
    z0 = np.concatenate([np.zeros(12), schedule.command_at(vehicle, time[:1])[0]])
    block = 2
    pdir = np.zeros((block, model.n_params))
    pdir[0, model.index["thruster_delay.d"]] = 1.0
    a0 = np.concatenate([z0, np.zeros(20 * block)])
    out = march(model, grid, a0, model.p_nominal, pdir)
    sensitivity = out[-1, 20:40][:12]
    h = 1e-4
    plus, minus = model.p_nominal.copy(), model.p_nominal.copy()
    plus[model.index["thruster_delay.d"]] += h
    minus[model.index["thruster_delay.d"]] -= h
    difference = (march(model, grid, z0, plus)[-1, :12] - march(model, grid, z0, minus)[-1, :12]) / (2 * h)
    np.testing.assert_allclose(sensitivity, difference, atol=1e-6 + 1e-4 * np.max(np.abs(difference)))
    assert np.max(np.abs(sensitivity[:2])) > 0.05  # the delay moves the end position


def _rest_to_rest_time(mass, distance=4.0, force=15.0, d1=35.789, d2=36.836):
    """Bang-bang minimum time of the 1-DOF surge (docs/spec.md section 4), by shooting on the switch."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def rhs(sign):
        return lambda t, s: [s[1], (sign * force - d1 * s[1] - d2 * s[1] * abs(s[1])) / mass]

    def stop(t, s):
        return s[1]
    stop.terminal, stop.direction = True, -1

    def landing(switch):
        first = solve_ivp(rhs(1), (0, switch), [0.0, 0.0], rtol=1e-12, atol=1e-12)
        second = solve_ivp(rhs(-1), (0, 60), first.y[:, -1], events=stop, rtol=1e-12, atol=1e-12)
        return second.y_events[0][0][0] - distance, switch + second.t_events[0][0]

    switch = brentq(lambda s: landing(s)[0], 1.0, 40.0, xtol=1e-13)
    return landing(switch)[1]


def test_added_mass_sensitivity_of_the_minimum_time_is_the_closed_form_one(vehicle):
    """d T* / d(added_mass.factor.surge) = M_uf d T* / d m of the 1-DOF optimum."""
    from odin_ocp.design.problem import load_problem
    from odin_ocp.studies.sensitivity import local_sensitivity

    from .conftest import PROBLEMS

    assert _rest_to_rest_time(196.55) == pytest.approx(17.957813, abs=2e-6)  # docs/spec.md section 4
    slope = (_rest_to_rest_time(196.55 + 0.5) - _rest_to_rest_time(196.55 - 0.5)) / 1.0
    result = local_sensitivity(load_problem(PROBLEMS / "surge_pure_4m.yaml"),
                               parameters=["added_mass.factor.surge", "added_mass.surge"])
    names = list(result.parameters)
    derivative = result.d_final_time[names.index("added_mass.factor.surge")]
    assert derivative == pytest.approx(ADDED * slope, rel=0.01)
    assert derivative == pytest.approx(ADDED * result.d_final_time[names.index("added_mass.surge")], rel=1e-6)


@pytest.mark.parametrize("effects, mass", [({"added_mass": {"surge": 1.5}}, MASS + 1.5 * ADDED),
                                           ({"trim": {"x": 0.001}}, MASS + ADDED)], ids=["added_mass", "trim"])
def test_solve_with_a_new_effect_reaches_the_closed_form_optimum(tmp_path, vehicle, effects, mass):
    """Pure surge of 4 m: more added mass is a heavier 1-DOF problem; a trim is held by the
    vertical thrusters (the station-keeping wrench) and leaves the optimum."""
    import json

    from odin_ocp.cli import main

    from .conftest import PROBLEMS

    path = vehicle.with_effects(effects).save(tmp_path / "vehicle.yaml")
    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--vehicle", str(path), "--no-figures",
                 "--out", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["status"] == "solved"
    assert report["schedule"]["final_time"] == pytest.approx(_rest_to_rest_time(mass), abs=1e-5)
