"""Physical sanity of the model and the effect that each effect has (docs/spec.md sections 2 and 6)."""

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import Schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.model.thrusters import allocation_matrix, wrench_to_thrusts

from .conftest import wrench

D1_HEAVE, D2_HEAVE = 31.1602, 34.8251
B_TIMES_H = 1248.0 * 0.01  # restoring moment per unit sin(angle), N m


def terminal_speed(force, d1, d2):
    """Speed where linear + quadratic drag balance a constant force."""
    return (-d1 + np.sqrt(d1 ** 2 + 4 * d2 * force)) / (2 * d2)


def test_free_vehicle_rises_to_buoyancy_terminal_velocity(model, vehicle):
    trajectory = simulate(model, Schedule.from_wrenches([80], [wrench()]))
    expected = terminal_speed(-vehicle.net_weight, D1_HEAVE, D2_HEAVE)
    assert trajectory.final_state[8] == pytest.approx(-expected, rel=1e-6)
    # docs/spec.md section 4: after 10 s it still climbs towards that speed (0.1535 m/s).
    assert 0.1535 < expected < 0.18


@pytest.mark.parametrize("axis, column", [("tau1", 3), ("tau2", 4)], ids=["roll", "pitch"])
def test_constant_torque_settles_at_restoring_angle(model, hold_force, axis, column):
    torque = 1.5
    trajectory = simulate(model, Schedule.from_wrenches([60], [wrench(F3=hold_force, **{axis: torque})]))
    assert trajectory.final_state[column] == pytest.approx(np.arcsin(torque / B_TIMES_H), abs=1e-7)
    assert np.degrees(np.arcsin(torque / B_TIMES_H)) == pytest.approx(6.9032, abs=1e-3)


def test_energy_is_dissipated_when_thrust_is_off(vehicle):
    # Neutral buoyancy, so that the only potential is the CB-above-CG restoring moment.
    neutral = vehicle.with_effects({"buoyancy": {"delta": vehicle.net_weight}})
    model = OdinModel(neutral)
    x0 = np.array([0, 0, 0, 0.2, -0.1, 0.3, 0.4, -0.3, 0.2, 0.3, -0.2, 0.5])
    trajectory = simulate(model, Schedule.from_wrenches([30], [wrench()]), x0=x0, dt=0.1)
    s = trajectory.states
    m = vehicle.values["mass"] + 70.0
    inertia = np.array([5.46, 5.29, 5.72])
    kinetic = 0.5 * m * np.sum(s[:, 6:9] ** 2, axis=1) + 0.5 * np.sum(inertia * s[:, 9:12] ** 2, axis=1)
    potential = B_TIMES_H * (1 - np.cos(s[:, 3]) * np.cos(s[:, 4]))
    energy = kinetic + potential
    assert np.all(np.diff(energy) <= 1e-12)
    assert energy[-1] < 1e-3 * energy[0]


def test_model_is_at_rest_in_equilibrium(model, hold_force):
    xdot = model.evaluate(np.zeros(12), wrench_to_thrusts(model.vehicle, wrench(F3=hold_force)))
    np.testing.assert_allclose(xdot, 0.0, atol=1e-12)


# ----------------------------------------------------------------------------- effects

def _with(vehicle, **effects):
    return OdinModel(vehicle.with_effects(effects))


def test_current_carries_vehicle_until_it_drifts_with_the_water(vehicle, hold_force):
    cx, cy = 0.03, -0.02
    model = _with(vehicle, current={"cx": cx, "cy": cy})
    trajectory = simulate(model, Schedule.from_wrenches([300], [wrench(F3=hold_force)]))
    ground_velocity = np.gradient(trajectory.states[:, :2], trajectory.time, axis=0)[-5]
    np.testing.assert_allclose(ground_velocity, [cx, cy], atol=1e-6)
    np.testing.assert_allclose(trajectory.final_state[6:8], [cx, cy], atol=1e-6)  # heading stays 0


def test_current_drift_is_fixed_in_the_earth_frame(vehicle, hold_force):
    """Turned by 90 deg, the vehicle still drifts along the earth-frame current."""
    model = _with(vehicle, current={"cx": 0.04, "cy": 0.0})
    x0 = np.zeros(12)
    x0[5] = np.pi / 2
    trajectory = simulate(model, Schedule.from_wrenches([300], [wrench(F3=hold_force)]), x0=x0)
    velocity = np.gradient(trajectory.states[:, :2], trajectory.time, axis=0)[-5]
    np.testing.assert_allclose(velocity, [0.04, 0.0], atol=1e-6)
    np.testing.assert_allclose(trajectory.final_state[6:8], [0.0, -0.04], atol=1e-6)  # body frame


def test_weak_horizontal_thruster_creates_a_yaw_moment(vehicle, model, hold_force):
    command = wrench(F1=10, F3=hold_force)
    weak = _with(vehicle, thruster_gain={"g1": 0.8})
    turned = simulate(weak, Schedule.from_wrenches([10], [command]))
    # The same motion from the wrench the weakened thrusters really deliver.
    thrusts = wrench_to_thrusts(vehicle, command)
    thrusts[0] *= 0.8
    delivered = allocation_matrix(vehicle) @ thrusts
    assert delivered[5] > 0.3  # a yaw moment of about 0.34 N m
    reference = simulate(model, Schedule.from_wrenches([10], [delivered]))
    np.testing.assert_allclose(turned.final_state, reference.final_state, atol=1e-8)
    assert np.degrees(turned.final_state[5]) > 5.0


def test_thruster_lag_delays_the_response_like_a_first_order_filter(vehicle, model, hold_force):
    tau = 0.5
    lagged = _with(vehicle, thruster_lag={"tau": tau})
    schedule = Schedule.from_wrenches([2, 6], [wrench(F3=hold_force), wrench(F1=15, F3=hold_force)])
    result = simulate(lagged, schedule)
    # Reference: the exponential approach to 15 N as a fine staircase of exact arc midpoints.
    edges = np.linspace(0, 6, 1201)
    mids = 0.5 * (edges[1:] + edges[:-1])
    f1 = 15 * (1 - np.exp(-mids / tau))
    staircase = Schedule.from_wrenches(
        np.concatenate([[2], np.diff(edges)]),
        np.vstack([wrench(F3=hold_force), np.column_stack([f1, 0 * f1, hold_force + 0 * f1, 0 * f1, 0 * f1, 0 * f1])]))
    reference = simulate(model, staircase)
    assert result.final_state[0] == pytest.approx(reference.final_state[0], abs=1e-5)
    no_lag = simulate(model, schedule)
    assert no_lag.final_state[0] - result.final_state[0] > 0.05
    # The run starts in equilibrium: the first command is already delivered at t = 0.
    assert abs(result.arc_end_states[0][2]) < 1e-9


def test_buoyancy_offset_changes_the_free_rise(vehicle):
    delta = 2.0
    model = _with(vehicle, buoyancy={"delta": delta})
    trajectory = simulate(model, Schedule.from_wrenches([80], [wrench()]))
    expected = terminal_speed(-vehicle.net_weight + delta, D1_HEAVE, D2_HEAVE)
    assert trajectory.final_state[8] == pytest.approx(-expected, rel=1e-6)
    neutral = _with(vehicle, buoyancy={"delta": vehicle.net_weight})
    assert np.abs(simulate(neutral, Schedule.from_wrenches([10], [wrench()])).final_state).max() < 1e-12


def test_yaw_moment_acts_like_a_constant_tau3(vehicle, model, hold_force):
    with_moment = simulate(_with(vehicle, yaw_moment={"n": 0.5}),
                           Schedule.from_wrenches([20], [wrench(F3=hold_force)]))
    reference = simulate(model, Schedule.from_wrenches([20], [wrench(F3=hold_force, tau3=0.5)]))
    np.testing.assert_allclose(with_moment.final_state, reference.final_state, atol=1e-9)


def test_drag_factor_scales_both_coefficients_of_its_axis(vehicle, model, hold_force):
    schedule = Schedule.from_wrenches([15, 15], [wrench(F1=15, F3=hold_force), wrench(F3=hold_force)])
    scaled = simulate(_with(vehicle, drag={"surge": 1.5}), schedule).final_state
    p = model.parameters({"drag.linear.surge": 35.789 * 1.5, "drag.quadratic.surge": 36.836 * 1.5})
    reference = simulate(model, schedule, p=p).final_state
    np.testing.assert_allclose(scaled, reference, atol=1e-9)
    assert scaled[0] < 4.9863 - 0.5  # more drag: the vehicle stops shorter


def test_parameters_are_symbolic_so_they_can_be_differentiated(model):
    import casadi as ca

    p = ca.SX.sym("p", model.n_params)
    x = ca.DM([0, 0, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0])
    xdot = model.rhs(x, ca.DM.zeros(8), p)
    jac = ca.Function("j", [p], [ca.jacobian(xdot, p)])(model.p_nominal)
    from odin_ocp.model.parameters import INDEX

    # du/dt = -(D1 + D2 |u|) u / (m + Mu): derivative wrt D1 is -u / (m + Mu).
    assert float(jac[6, INDEX["drag.linear.surge"]]) == pytest.approx(-0.5 / 196.55)
    assert float(jac[6, INDEX["drag.quadratic.surge"]]) == pytest.approx(-0.25 / 196.55)


def test_station_keeping_wrench_holds_against_current_and_yaw_moment(vehicle):
    from odin_ocp.model.dynamics import station_keeping_wrench

    disturbed = vehicle.with_effects({"current": {"cx": 0.03, "cy": -0.02}, "yaw_moment": {"n": 0.1},
                                      "buoyancy": {"delta": 1.0}})
    hold = np.array(station_keeping_wrench(disturbed.parameter_vector())).ravel()
    # Linear + quadratic drag of the water passing at 3 cm/s: (D1 + D2 |c|) c.
    assert hold[0] == pytest.approx(-(35.789 + 36.836 * 0.03) * 0.03)
    assert hold[2] == pytest.approx(6.5445 + 1.0)  # more buoyant: pushed down harder
    assert hold[5] == pytest.approx(-0.1)
    trajectory = simulate(OdinModel(disturbed), Schedule.from_wrenches([60], [hold]))
    assert np.abs(trajectory.states).max() < 1e-9
