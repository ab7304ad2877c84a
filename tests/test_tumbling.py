"""A vehicle that tumbles: pitch through +-90 deg and roll through +-180 deg (docs/spec.md section 5).

Every simulator (the run simulator, the accurate one, the synthetic truth) is checked
against an independent DOP853 integration (rtol 1e-11) of docs/spec.md section 2 written
here on a rotation-matrix state, R' = R S(Omega), which no attitude singularity touches.
Rotation matrices and body rates are compared at every sample: Euler angles near pitch
+-90 deg say little on their own (phi and psi are ill-defined there).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from odin_ocp.model import attitude
from odin_ocp.model.dynamics import rk4_step
from odin_ocp.model.schedule import Schedule
from odin_ocp.model.simulate import interpolate_states, simulate
from odin_ocp.model.thrusters import wrench_to_thrusts
from odin_ocp.validation.comparison.simulation import integration_grid, march, simulate_run
from odin_ocp.validation.runs.run_file import Run
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import wrench

# docs/spec.md section 2, Table 1 (SI), typed in from the contract rather than read from the code.
MASS, RHO_G_V, G = 126.55, 1248.0, 9.81
M_TOTAL = MASS + 70.0
INERTIA = np.array([5.46, 5.29, 5.72])
D1 = np.array([35.789, 35.7953, 31.1602, 18.9379, 18.9379, 16.8545])
D2 = np.array([36.836, 36.8312, 34.8251, 35.4235, 34.4235, 31.5264])
R_B = np.array([0.0, 0.0, -0.01])
HOLD = 6.5445

#: Hold level for 1 s, then a torque far above the 12.5 N m restoring moment.
HOLD_TIME, SPIN_TIME = 1.0, 19.0
CASES = {
    # 30 N m of pitch torque spins the vehicle about 2 turns in pitch; the small roll torque
    # takes the attitude off the plane where Euler kinematics happen to stay regular.
    "pitch_through_90": wrench(F3=HOLD, tau1=0.5, tau2=30.0),
    # Two turns of roll, with some pitch and yaw: phi passes +-180 deg four times.
    "roll_through_180": wrench(F3=HOLD, tau1=30.0, tau2=2.0, tau3=1.0),
    # Everything at once, with surge: the vehicle loops while it moves.
    "loop_while_surging": wrench(F1=10.0, F3=HOLD, tau1=-3.0, tau2=35.0, tau3=1.5),
}


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _reference_rhs(t, y, body_wrench):
    """docs/spec.md section 2 on (position, R row-major, nu, Omega)."""
    rot = y[3:12].reshape(3, 3)
    nu, omega = y[12:15], y[15:18]
    k_body = rot.T @ np.array([0.0, 0.0, 1.0])
    nu_dot = (M_TOTAL * np.cross(nu, omega) - (D1[:3] + D2[:3] * np.abs(nu)) * nu
              + (MASS * G - RHO_G_V) * k_body + body_wrench[:3]) / M_TOTAL
    omega_dot = (np.cross(INERTIA * omega, omega) + np.cross(M_TOTAL * nu, nu)
                 - (D1[3:] + D2[3:] * np.abs(omega)) * omega - np.cross(R_B, RHO_G_V * k_body)
                 + body_wrench[3:]) / INERTIA
    return np.concatenate([rot @ nu, (rot @ _skew(omega)).ravel(), nu_dot, omega_dot])


_REFERENCES: dict = {}
#: The reference is integrated once per case on this grid (s); every check samples it.
FINE = 0.01


def reference(spin, times, start=(0.0, 0.0, 0.0)):
    """Position (n, 3), R (n, 3, 3) and body rates (n, 3) at ``times`` (multiples of
    :data:`FINE`) of hold-then-``spin``, starting at rest at ``start``."""
    key = np.asarray(spin).tobytes()
    if key not in _REFERENCES:
        grid = np.arange(int(round((HOLD_TIME + SPIN_TIME) / FINE)) + 1) * FINE
        _REFERENCES[key] = _integrate(spin, grid)
    position, rot, rates = _REFERENCES[key]
    index = np.rint(np.asarray(times) / FINE).astype(int)
    np.testing.assert_allclose(index * FINE, times, atol=1e-9)
    return position[index] + np.asarray(start, float), rot[index], rates[index]


def _integrate(spin, times):
    start = np.zeros(3)
    y = np.concatenate([start, np.eye(3).ravel(), np.zeros(6)])
    end = HOLD_TIME + SPIN_TIME
    rows = []
    for t0, t1, body_wrench in ((0.0, HOLD_TIME, wrench(F3=HOLD)), (HOLD_TIME, end, spin)):
        inside = times[(times >= t0) & ((times < t1) | (t1 == end))]
        solution = solve_ivp(_reference_rhs, (t0, t1), y, method="DOP853", rtol=1e-11, atol=1e-12,
                             t_eval=np.unique(np.append(inside, t1)), args=(body_wrench,))
        assert solution.success
        rows.append(solution.y.T[:len(inside)])
        y = solution.y[:, -1]
    states = np.vstack(rows)
    return states[:, :3], states[:, 3:12].reshape(-1, 3, 3), states[:, 15:18]


def schedule_of(spin):
    return Schedule.from_wrenches([HOLD_TIME, SPIN_TIME], np.vstack([wrench(F3=HOLD), spin]), name="tumble")


def held_thrusts(vehicle, spin, times):
    """Commanded thrusts at ``times`` (held until the next), the hold before ``HOLD_TIME``."""
    hold, spinning = wrench_to_thrusts(vehicle, wrench(F3=HOLD)), wrench_to_thrusts(vehicle, spin)
    return np.where((times < HOLD_TIME - 1e-9)[:, None], hold, spinning)


def run_of(vehicle, spin, dt):
    times = np.round(np.arange(int(round((HOLD_TIME + SPIN_TIME) / dt)) + 1) * dt, 12)
    return Run(name="tumble", time=times, measured={"theta": np.zeros(len(times))},
               thrusts=held_thrusts(vehicle, spin, times))


def errors(states, times, spin, start=(0.0, 0.0, 0.0)):
    """Largest differences from :func:`reference`: (R entries, body rates rad/s, position m)."""
    position, rot, rates = reference(spin, times, start)
    model_rot = attitude.rotation_from_euler_np(states[:, 3:6])
    return (float(np.max(np.abs(model_rot - rot))), float(np.max(np.abs(states[:, 9:12] - rates))),
            float(np.max(np.abs(states[:, :3] - position))))


def representation_ok(states):
    """theta within [-90, 90] deg, and phi, psi continuous except where the pitch passes +-90 deg."""
    theta = states[:, 4]
    assert np.all(np.abs(theta) <= np.pi / 2 + 1e-12)
    steps = np.abs(np.diff(states[:, [3, 5]], axis=0))
    near_lock = (np.cos(theta[1:]) < 0.2) | (np.cos(theta[:-1]) < 0.2)
    assert np.all(steps[~near_lock] < 0.5)


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def case(request):
    return request.param, CASES[request.param]


def test_cases_tumble(case, vehicle):
    """The cases do what they are named for (in the independent integration)."""
    name, spin = case
    times = np.arange(0, 20.0001, 0.05)
    _, rot, _ = reference(spin, times)
    angles = attitude.euler_from_rotation_np(rot)
    if name == "roll_through_180":
        crossings = np.sum(np.abs(np.diff(angles[:, 0])) > np.pi)
        assert crossings >= 2 and np.max(np.abs(angles[:, 1])) < np.radians(60)
    else:
        # The body x axis comes within 2.6 deg of straight up or down (|r31| = |sin theta|).
        upright = np.abs(rot[:, 2, 0])
        passes = np.sum((upright[1:] > 0.999) & (upright[:-1] <= 0.999))
        assert passes >= (2 if name == "pitch_through_90" else 1)


def test_run_simulator_follows_the_tumble(case, vehicle, model):
    """simulate_run(method="rk4"), the comparison's and the fits' path, at 20 Hz (one RK4 step
    a sample); at 100 Hz the error falls by RK4's order (4: 625x in theory)."""
    _, spin = case
    coarse = run_of(vehicle, spin, 0.05)
    states = simulate_run(coarse, vehicle, method="rk4", model=model)
    rot_error, rate_error, position_error = errors(states, coarse.time, spin)
    representation_ok(states)
    assert rot_error < 5e-5 and rate_error < 5e-4 and position_error < 2e-5
    fine = run_of(vehicle, spin, 0.01)
    fine_errors = errors(simulate_run(fine, vehicle, method="rk4", model=model), fine.time, spin)
    assert fine_errors[0] < rot_error / 200 and fine_errors[1] < rate_error / 200
    assert fine_errors[0] < 2e-7 and fine_errors[1] < 2e-6


def test_run_simulator_cvodes_follows_the_tumble(case, vehicle, model):
    """simulate_run(method="cvodes") (compare --method cvodes: rtol 1e-8)."""
    _, spin = case
    run = run_of(vehicle, spin, 0.05)
    states = simulate_run(run, vehicle, method="cvodes", model=model)
    representation_ok(states)
    rot_error, rate_error, position_error = errors(states, run.time, spin)
    assert rot_error < 3e-6 and rate_error < 1e-6 and position_error < 1e-6


def test_accurate_simulator_follows_the_tumble(case, model):
    """simulate() at its default tolerance (1e-10) agrees with DOP853 to about that."""
    _, spin = case
    trajectory = simulate(model, schedule_of(spin), dt=0.05)
    representation_ok(trajectory.states)
    rot_error, rate_error, position_error = errors(trajectory.states, trajectory.time, spin)
    assert rot_error < 2e-8 and rate_error < 2e-8 and position_error < 1e-7


def test_interpolation_between_samples_follows_the_rotation(case, model):
    """Trajectory.at between samples 0.1 s apart: within the interpolation error of the
    motion, also where neighbouring Euler angles jump by 180 deg at pitch +-90 deg (there
    a column-wise interpolation of the angles is off by up to a half turn)."""
    name, spin = case
    trajectory = simulate(model, schedule_of(spin), dt=0.1)
    between = np.arange(0.05, 19.9, 0.1)
    _, rot, _ = reference(spin, between)
    interpolated = attitude.rotation_from_euler_np(trajectory.at(between)[:, 3:6])
    # Midway between samples h apart a blend strays by h^2 / 8 |R''|, and |R''| <= |Omega|^2 +
    # |Omega'| reaches about 6 / s^2 here: 7.5e-3.
    error = np.max(np.abs(interpolated - rot))
    assert error < 1e-2
    if name == "pitch_through_90":
        # Near pitch 90 deg phi and psi swing by a half turn within a few samples.
        columns = np.column_stack([np.interp(between, trajectory.time, trajectory.states[:, i]) for i in (3, 4, 5)])
        assert np.max(np.abs(attitude.rotation_from_euler_np(columns) - rot)) > 3 * error
    exact = interpolate_states(trajectory.time, trajectory.time, trajectory.states)
    np.testing.assert_array_equal(exact, trajectory.states)  # the samples themselves, exactly


def test_synthetic_truth_follows_the_tumble(case, vehicle):
    """The synthetic truth (10 Hz ticks, two RK4 steps each) from 1.5 m depth."""
    _, spin = case
    _, truth = synthesize(schedule_of(spin), vehicle, noise="none")
    states = truth["true_states"]
    times = np.arange(len(states)) * 0.1
    representation_ok(states)
    rot_error, rate_error, position_error = errors(states, times, spin, start=(0.0, 0.0, 1.5))
    assert rot_error < 5e-5 and rate_error < 5e-4 and position_error < 2e-5


def test_euler_integration_fails_past_90_degrees(vehicle, model):
    """The old step (Euler rates T(phi, theta) Omega) on the same check: a visible miss."""
    spin = CASES["pitch_through_90"]
    run = run_of(vehicle, spin, 0.05)
    step = rk4_step(model, 1, lagged=True, attitude="euler")
    thrusts = run.inputs(vehicle, "thrusts")
    x, states = np.zeros(12), [np.zeros(12)]
    for k in range(len(run.time) - 1):
        x = np.array(step(x, thrusts[k], thrusts[k], 0.0, model.p_nominal, 0.05)).ravel()
        states.append(x)
    states = np.array(states)
    rot_error = errors(states, run.time, spin)[0] if np.all(np.isfinite(states)) else np.inf
    assert rot_error > 1e-2
    # ... and the quaternion step, marched the same way, does not.
    step = rk4_step(model, 1, lagged=True, attitude="quaternion")
    x, states = np.zeros(12), [np.zeros(12)]
    for k in range(len(run.time) - 1):
        x = np.array(step(x, thrusts[k], thrusts[k], 0.0, model.p_nominal, 0.05)).ravel()
        states.append(x)
    assert errors(np.array(states), run.time, spin)[0] < 5e-5


@pytest.mark.parametrize("attitude_form", ["euler", "quaternion"])
def test_small_angles_quaternion_step_matches_euler_step(model, attitude_form):
    """Level runs: the quaternion step and the Euler step are two discretisations of one ODE
    and agree to RK4's error; the reference row "F2 = 8 N, tau1 = 1.5 N m, tau3 = 0.5 N m for
    20 s" (docs/spec.md section 4) comes out as the contract says with either."""
    thrust = wrench_to_thrusts(model.vehicle, wrench(F2=8.0, F3=HOLD, tau1=1.5, tau3=0.5))
    step = rk4_step(model, 4, attitude=attitude_form)
    x = np.zeros(12)
    for _ in range(200):
        x = np.array(step(x, thrust, model.p_nominal, 0.1)).ravel()
    expected = [-0.5786, 2.6100, 0.3006, np.radians(6.8902), np.radians(-0.2979), np.radians(31.9656)]
    np.testing.assert_allclose(x[:6], expected, atol=5e-5)


def test_default_step_is_the_euler_one(model):
    """The direct transcription's step (the default) is the Euler form, unchanged."""
    default, euler = rk4_step(model, 2), rk4_step(model, 2, attitude="euler")
    assert default.serialize() == euler.serialize()
    with pytest.raises(ValueError, match="quaternion"):
        rk4_step(model, 1, attitude="rodrigues")


# ---------------------------------------------------------------- attitude conversions
@pytest.mark.parametrize("angles_deg", [(0, 0, 0), (10, -20, 30), (179, 45, -179), (-120, 89.9999999, 60),
                                         (30, -89.99999, -150), (0, 90, 0), (45, -90, 0)],
                         ids=["level", "moderate", "near_wrap", "near_pitch_up", "near_pitch_down",
                              "pitch_up", "pitch_down"])
def test_euler_quaternion_round_trip_keeps_the_rotation(angles_deg):
    """R(Euler(q(angles))) is R(angles) to rounding, also at pitch +-90 deg, where the Euler
    angles themselves are not unique; theta comes back within [-90, 90] deg."""
    angles = np.radians(angles_deg)
    q = attitude.quaternion_from_euler_np(angles)
    assert abs(np.linalg.norm(q) - 1) < 1e-15
    rot = attitude.rotation_from_euler_np(angles)
    np.testing.assert_allclose(attitude.rotation_from_quaternion_np(q), rot, atol=1e-15)
    back = attitude.euler_from_quaternion_np(q)
    assert abs(back[1]) <= np.pi / 2
    np.testing.assert_allclose(attitude.rotation_from_euler_np(back), rot, atol=4e-16)
    if abs(angles_deg[1]) < 89:
        np.testing.assert_allclose(back, angles, atol=1e-14)


def test_quaternion_of_a_half_turn_in_pitch():
    """Analytic values: 90 deg of pitch is (cos 45, 0, sin 45, 0); R maps body x to earth -z."""
    q = attitude.quaternion_from_euler_np(np.radians([0.0, 90.0, 0.0]))
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, np.sqrt(0.5), 0], atol=1e-16)
    np.testing.assert_allclose(attitude.rotation_from_quaternion_np(q) @ [1, 0, 0], [0, 0, -1], atol=1e-15)


def test_casadi_and_numpy_twins_agree():
    import casadi as ca

    rng = np.random.default_rng(3)
    for angles in rng.uniform(-np.pi, np.pi, (20, 3)) * [1, 0.5, 1]:
        q = attitude.quaternion_from_euler_np(angles)
        np.testing.assert_allclose(np.array(attitude.quaternion_from_euler(*angles)).ravel(), q, atol=1e-15)
        np.testing.assert_allclose(np.array(attitude.euler_from_quaternion(ca.DM(q))).ravel(),
                                   attitude.euler_from_quaternion_np(q), atol=1e-14)
    assert float(attitude.nearest_branch(-3.1, 3.1)) == pytest.approx(-3.1 + 2 * np.pi)
    assert attitude.nearest_branch_np(0.2, 4 * np.pi) == pytest.approx(0.2 + 4 * np.pi)


# ---------------------------------------------------------------- sensitivities
SENSITIVITY_PARAMETERS = ("drag.linear.pitch", "inertia.pitch", "cb_offset.z", "buoyancy.delta", "trim.x")


def test_forward_sensitivities_through_the_tumble(vehicle, model):
    """The fits' forward sensitivities (march with parameter directions: the compiled
    quaternion step) equal central differences of the same simulation on the pitch tumble."""
    spin = CASES["pitch_through_90"]
    time = np.round(np.arange(0, 8.0001, 0.05), 12)
    thrusts = held_thrusts(vehicle, spin, time)
    grid = integration_grid(time, thrusts, 0.05)
    p0 = model.p_nominal.copy()
    # Away from neutral values where the response has a kink (the quadratic drag's |q| q at
    # q = 0: a central difference there is off by O(delta)).
    p0[model.index["buoyancy.delta"]] = 2.0
    p0[model.index["trim.x"]] = 0.002
    z0 = np.concatenate([np.zeros(12), thrusts[0]])
    n_aug = len(z0)
    block = len(SENSITIVITY_PARAMETERS) + 1  # a padded block of 6
    pdir = np.zeros((block, model.n_params))
    for j, name in enumerate(SENSITIVITY_PARAMETERS):
        pdir[j, model.index[name]] = 1.0
    a0 = np.concatenate([z0, np.zeros(n_aug * block)])
    out = march(model, grid, a0, p0, pdir)[grid.sample_step]
    states = out[:, :12]
    assert np.max(np.abs(states[:, 4])) > np.radians(85)
    sens = out[:, n_aug:].reshape(len(out), block, n_aug)[:, :, :12]
    for j, name in enumerate(SENSITIVITY_PARAMETERS):
        delta = 1e-6 * max(abs(p0[model.index[name]]), 1.0)
        up, down = p0.copy(), p0.copy()
        up[model.index[name]] += delta
        down[model.index[name]] -= delta
        plus = march(model, grid, z0, up)[grid.sample_step, :12]
        minus = march(model, grid, z0, down)[grid.sample_step, :12]
        central = (plus - minus) / (2 * delta)
        # Euler angles are well conditioned away from pitch +-90 deg; elsewhere compare
        # positions, velocities and rates, which are smooth everywhere.
        usable = np.ones_like(central, bool)
        usable[:, 3:6] = (np.cos(states[:, 4]) > 0.1)[:, None]
        # Relative to each state's largest sensitivity (states a parameter does not move,
        # such as the attitude under buoyancy.delta, relative to the largest of all).
        scale = np.maximum(np.max(np.abs(central), axis=0), 1e-3 * np.max(np.abs(central)))
        misfit = np.abs(sens[:, j] - central) / scale
        assert np.max(misfit[usable]) < 1e-5, (name, np.max(misfit[usable]))
        assert np.max(np.abs(central)) > 1e-3, name  # the parameter does move the vehicle
