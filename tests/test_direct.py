"""Direct multiple shooting: exact optimum, convergence rate, sensitivities, failures."""

import time
from pathlib import Path

import numpy as np
import pytest

from odin_ocp.design.direct.transcription import DirectTranscription
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.common.errors import SolverError
from odin_ocp.design.direct.initial_guess import bang_bang_1dof
from odin_ocp.model.parameters import INDEX
from odin_ocp.design.problem import load_problem, problem_from_dict

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
T_STAR = 17.957813          # docs/spec.md section 4, 4 m with 15 N


@pytest.fixture(scope="module")
def surge():
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml")
    model = OdinModel(problem.vehicle)
    return problem, model, DirectTranscription(problem, model)


@pytest.fixture(scope="module")
def surge_result(surge):
    return surge[2].solve()


def test_exact_one_dof_reference():
    bb = bang_bang_1dof(196.55, 35.789, 36.836, 15.0, 15.0, 4.0)
    assert bb.final_time == pytest.approx(T_STAR, abs=1e-6)
    assert bb.switch_time == pytest.approx(15.030366, abs=1e-6)
    assert bang_bang_1dof(196.55, 35.789, 36.836, 13.0, 13.0, 3.0).final_time == pytest.approx(16.084565, abs=1e-6)


def test_surge_pure_matches_exact_optimum(surge_result):
    r = surge_result
    assert r.success and r.ipopt_status == "Solve_Succeeded"
    assert abs(r.final_time - T_STAR) / T_STAR < 2e-4           # within 0.02 % at N = 100
    assert r.final_time >= T_STAR - 1e-6                         # a restriction of the continuous problem
    assert r.iterations < 40                                     # the bang-bang guess is good
    assert r.resim_final_error["position"] < 1e-5 and r.resim_final_error["velocity"] < 1e-5
    assert np.max(np.abs(r.wrench[:, 0])) <= 15 + 1e-5
    assert r.wrench[:, 2] == pytest.approx(6.5445, abs=1e-4)     # depth held
    assert r.report["final_time"] == r.final_time and "resim_final_error" in r.report


def test_final_time_error_falls_as_h_squared(surge):
    """Convergence rate of the optimal time with N.

    Theory: piecewise-constant controls on a bang-bang optimum. Only the interval that
    holds the switch differs from the exact control: the best constant there (the mean
    force) gives the right velocity change but misplaces the impulse by
    ~ alpha (1 - alpha) h / 2 (alpha: where the switch falls in that interval), a
    position error of order alpha (1 - alpha) h^2. So T_N - T* = C alpha (1 - alpha) / N^2
    with one constant C: second order, modulated by the switch position (RK4 adds O(h^4)).
    Measured: the fitted order of (T_N - T*) / (alpha (1 - alpha)) and the spread of C.
    """
    problem, model, _ = surge
    exact = bang_bang_1dof(196.55, 35.789, 36.836, 15, 15, 4)
    ns = np.array([25, 50, 100, 200])
    errors = np.array([DirectTranscription(problem.with_intervals(int(n)), model).solve(resimulate=False).final_time
                       - exact.final_time for n in ns])
    alpha = (ns * exact.switch_time / exact.final_time) % 1.0
    assert np.all(errors > 0)                       # the discretised problem is a restriction
    normalised = errors / (alpha * (1 - alpha))
    order = -np.polyfit(np.log(ns), np.log(normalised), 1)[0]
    constants = normalised * ns ** 2
    print(f"N {ns}, errors {errors}, alpha {alpha}, order {order:.3f}, C {constants}")
    assert order == pytest.approx(2.0, abs=0.1)
    assert np.ptp(constants) / np.mean(constants) < 0.1
    # The raw errors fall at least as fast as first order overall.
    assert -np.polyfit(np.log(ns), np.log(errors), 1)[0] > 1.0


def test_parameter_is_an_nlp_parameter_with_sensitivity(surge, surge_result):
    problem, model, direct = surge
    name = "drag.linear.surge"
    delta = 0.5
    p = model.p_nominal.copy()
    p[INDEX[name]] += delta
    started = time.perf_counter()
    again = direct.solve(p=p, initial_guess=surge_result)         # same solver object, warm start
    assert time.perf_counter() - started < 5
    fd = (again.final_time - surge_result.final_time) / delta
    assert surge_result.time_sensitivity[INDEX[name]] == pytest.approx(fd, rel=0.05)
    assert fd > 0                                                   # more drag, slower


def test_infeasible_problem_raises_solver_error():
    # Thrusters limited to 1 N cannot hold depth (6.5445 N needs 1.64 N on each vertical one).
    doc = {"kind": "problem", "name": "cannot_hold", "final": {"x": 1}, "pure": "surge",
           "controls": {"type": "thrusters", "limit": 1}, "transcription": {"intervals": 20}}
    problem = problem_from_dict(doc, "cannot_hold.yaml")
    with pytest.raises(SolverError, match=r"problem 'cannot_hold': Ipopt did not converge \(status \w+"):
        DirectTranscription(problem).solve()


def test_miss_beyond_tolerance_is_failure(surge):
    """A coarse transcription re-simulated accurately misses a tight tolerance: not success."""
    problem, model, _ = surge
    from dataclasses import replace

    from odin_ocp.design.problem import Tolerance

    coarse = replace(problem.with_intervals(6, 1), tolerance=Tolerance(position=1e-9, attitude=1e-9, velocity=1e-9))
    r = DirectTranscription(coarse, model).solve()
    assert r.ipopt_status == "Solve_Succeeded" and not r.within_tolerance and not r.success


@pytest.mark.slow
def test_six_dof_surge_no_slower_than_pure_surge():
    six = load_problem(PROBLEMS / "surge_6dof_4m.yaml")
    pure = load_problem(PROBLEMS / "surge_pure_4m_thrusters.yaml")
    model = OdinModel(six.vehicle)
    r6 = DirectTranscription(six, model).solve()
    rp = DirectTranscription(pure, model).solve()
    gain = rp.final_time - r6.final_time
    print(f"6-DOF surge {r6.final_time:.4f} s, pure surge {rp.final_time:.4f} s: "
          f"{gain:.4f} s ({gain / rp.final_time * 100:.1f} %) faster")
    assert r6.success and rp.success
    assert r6.final_time <= rp.final_time + 1e-6


def test_energy_objective_at_fixed_duration(surge):
    """Minimum energy at a fixed 25 s (longer than the 17.96 s minimum time): the force
    no longer saturates, the duration is kept, and the target is met."""
    problem, model, _ = surge
    from dataclasses import replace

    energy = replace(problem.with_intervals(50), objective="energy", duration=25.0)
    r = DirectTranscription(energy, model).solve()
    assert r.success and r.final_time == pytest.approx(25.0)
    assert np.max(np.abs(r.wrench[:, 0])) < 14.0
    assert r.resim_final_error["position"] < 1e-4
    # The force is smooth: it starts pushing and ends braking.
    assert r.wrench[0, 0] > 0 > r.wrench[-1, 0]


def test_pure_surge_holds_the_other_axes_against_a_current():
    """A sideways current: the held sway force must balance its drag, or the vehicle drifts."""
    from odin_ocp.model.vehicle import load_vehicle

    vehicle = load_vehicle().with_effects({"current": {"cy": 0.02}})
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", vehicle=vehicle)
    result = DirectTranscription(problem, OdinModel(vehicle)).solve()
    assert result.success
    assert result.resim_final_error["position"] < 1e-3  # 2 cm/s for 18 s would drift 36 cm
    # Drag of the water passing at 2 cm/s: F2 = -(D1 + D2 |c|) c.
    assert result.wrench[:, 1] == pytest.approx(-(35.7953 + 36.8312 * 0.02) * 0.02, abs=1e-9)
