"""docs/spec.md section 4: the accurate simulator reproduces every reference row."""

import numpy as np
import pytest

from odin_ocp.model.schedule import Schedule, load_schedule
from odin_ocp.model.simulate import simulate

from .conftest import PROBLEMS, wrench

H = 6.5445  # depth hold, N
MM, DEG, VEL = 1e-3, 0.01, 1e-4

# (id, durations, wrenches, {state: expected}) with positions m, angles deg, velocities m/s.
CASES = [
    ("heave_30N", [5, 20], [wrench(F3=30), wrench(F3=H)], {"z": 2.9807, "w": 0.0111}),
    ("surge_15N", [15, 15], [wrench(F1=15, F3=H), wrench(F3=H)], {"x": 4.9863, "u": 0.0156}),
    ("free_rise", [10], [wrench()], {"z": -0.9994, "w": -0.1535}),
    ("yaw_torque", [20], [wrench(tau3=2, F3=H)], {"psi": 113.0354}),
    ("surge_pitch", [20], [wrench(F1=10, tau2=1.5, F3=H)], {"x": 3.8169, "z": -0.3851, "theta": 6.9032}),
    ("sway_roll_yaw", [20], [wrench(F2=8, tau1=1.5, tau3=0.5, F3=H)],
     {"x": -0.5786, "y": 2.6100, "z": 0.3006, "phi": 6.8902, "theta": -0.2979, "psi": 31.9656}),
    ("adhoc_rectangle", [15, 3, 12, 3, 15, 3, 12, 3],
     [wrench(F1=13, F3=H), wrench(F3=H), wrench(F2=13, F3=H), wrench(F3=H),
      wrench(F1=-13, F3=H), wrench(F3=H), wrench(F2=-13, F3=H), wrench(F3=H)],
     {"x": 0.0351, "y": 0.7138}),
]
STATE = {n: i for i, n in enumerate("x y z phi theta psi u v w p q r".split())}
# The reference values are rounded to 4 decimals: allow that rounding on top of the tolerance.
ROUNDING = 5e-5


def _check(final_state, expected):
    for name, value in expected.items():
        got = final_state[STATE[name]]
        if name in ("phi", "theta", "psi"):
            assert np.degrees(got) == pytest.approx(value, abs=DEG), name
        elif name in ("u", "v", "w"):
            assert got == pytest.approx(value, abs=VEL + ROUNDING), name
        else:
            assert got == pytest.approx(value, abs=MM), name


@pytest.mark.parametrize("durations, wrenches, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_reference_final_state(model, durations, wrenches, expected):
    trajectory = simulate(model, Schedule.from_wrenches(durations, wrenches))
    assert trajectory.success
    _check(trajectory.final_state, expected)
    # The uniform output grid ends exactly on the final state.
    assert trajectory.time[-1] == pytest.approx(sum(durations))
    np.testing.assert_allclose(trajectory.states[-1], trajectory.final_state)


@pytest.mark.parametrize("name, case", [("heave_30N", 0), ("surge_15N", 1), ("rectangle_adhoc", 6)])
def test_shipped_schedule_files_match_reference(model, name, case):
    trajectory = simulate(model, load_schedule(PROBLEMS / f"{name}.yaml"))
    _check(trajectory.final_state, CASES[case][3])


def test_rk4_default_step_within_1mm_on_rectangle(model):
    schedule = load_schedule(PROBLEMS / "rectangle_adhoc.yaml")
    accurate = simulate(model, schedule)
    fast = simulate(model, schedule, method="rk4")
    np.testing.assert_array_equal(fast.time, accurate.time)
    position_error = np.max(np.linalg.norm(fast.states[:, :3] - accurate.states[:, :3], axis=1))
    assert position_error < 1e-3


def test_rk4_error_falls_at_fourth_order(model):
    schedule = load_schedule(PROBLEMS / "surge_15N.yaml")
    accurate = simulate(model, schedule, dt=0.5).final_state
    errors = [np.linalg.norm(simulate(model, schedule, dt=0.5, method="rk4",
                                      rk4_step_size=h).final_state[:3] - accurate[:3])
              for h in (0.5, 0.25)]
    order = np.log2(errors[0] / errors[1])
    assert 3.5 < order < 4.5


def test_uniform_grid_with_unaligned_arcs(model):
    """Arcs that do not end on the output grid still give the exact arc-end states."""
    schedule = Schedule.from_wrenches([0.37, 1.111, 2.5], [wrench(F1=10), wrench(F2=5), wrench(F3=H)])
    trajectory = simulate(model, schedule, dt=0.1)
    np.testing.assert_allclose(np.diff(trajectory.time[:-1]), 0.1, atol=1e-12)
    assert trajectory.time[-1] == pytest.approx(3.981)
    one_arc = simulate(model, Schedule.from_wrenches([0.37], [wrench(F1=10)]))
    np.testing.assert_allclose(trajectory.arc_end_states[0], one_arc.final_state, atol=1e-7)
    # Samples between the boundaries agree with a run on a different grid.
    fine = simulate(model, schedule, dt=0.01)
    np.testing.assert_allclose(trajectory.at([1.0, 2.0, 3.0]), fine.at([1.0, 2.0, 3.0]), atol=1e-8)


def test_accurate_simulator_default_tolerance_is_within_10_nm_of_a_tight_run(model):
    schedule = load_schedule(PROBLEMS / "rectangle_adhoc.yaml")
    tight = simulate(model, schedule, rtol=1e-13, atol=1e-13)
    default = simulate(model, schedule)
    assert np.max(np.abs(default.states - tight.states)) < 1e-8


def test_virtual_machine_right_hand_side_gives_the_same_trajectory(vehicle, monkeypatch):
    """Without a C compiler CVODES runs CasADi's own right-hand side: same answer."""
    from odin_ocp.model.dynamics import OdinModel

    schedule = load_schedule(PROBLEMS / "surge_15N.yaml")
    compiled = simulate(OdinModel(vehicle), schedule)
    monkeypatch.setenv("ODIN_OCP_NO_COMPILE", "1")
    interpreted = simulate(OdinModel(vehicle), schedule)
    np.testing.assert_allclose(interpreted.states, compiled.states, atol=1e-12)


def test_newton_iterations_take_over_when_fixed_point_iterations_fail(model, monkeypatch):
    import odin_ocp.model.simulate as simulate_module

    schedule = load_schedule(PROBLEMS / "surge_15N.yaml")
    reference = simulate(model, schedule)
    real_call = simulate_module._cvodes_call
    used = []

    def fixed_point_fails(model, n_out, rtol, atol, functional=True):
        used.append(functional)
        if functional:
            raise RuntimeError("CV_CONV_FAILURE")
        return real_call(model, n_out, rtol, atol, functional)

    monkeypatch.setattr(simulate_module, "_cvodes_call", fixed_point_fails)
    fallback = simulate(model, schedule)
    assert False in used
    np.testing.assert_allclose(fallback.states, reference.states, atol=1e-8)
