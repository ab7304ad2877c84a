"""A first-order thruster lag in `solve` and `sensitivity`: the switching-time NLP models it.

Within a constant-command arc the delivered thrust is c + (start - c) exp(-s / tau), the
start carried over from the arc before and, at t = 0, the first command (a run starts in
equilibrium, docs/spec.md section 6). On surge_pure_4m (1 DOF, two arcs) the lagged
optimum of that structure is found here independently of the NLP: the lagged dynamics
integrated with scipy's DOP853 for a switch time, the end where the speed first returns
to 0, and the switch by a root search on the distance. The thrust needs time to reverse,
so the lag costs time, to second order in tau (a lag is a delay of tau to first order, and
the schedule can be advanced by that): tau -> 0 recovers 17.957813 s (docs/spec.md section 4).
"""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from odin_ocp.cli import main
from odin_ocp.design.direct.transcription import DirectTranscription
from odin_ocp.design.pipeline import solve_single
from odin_ocp.design.problem import load_problem
from odin_ocp.design.switching.schedule import switching_schedule
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.simulate import simulate
from odin_ocp.studies.sensitivity import local_sensitivity

from .conftest import PROBLEMS

TAU = 0.3
T_STAR = 17.957813          # docs/spec.md section 4: 4 m of surge with 15 N, no lag
MASS, D1, D2, LIMIT, DISTANCE = 126.55 + 70.0, 35.789, 36.836, 15.0, 4.0


def _land(switch: float, tau: float) -> tuple[float, float]:
    """(time, position) where the speed first returns to 0 after full thrust until ``switch``
    and full reverse command after it, the force lagging with ``tau``."""
    def accel(t, y):
        force = LIMIT if t < switch else -LIMIT + 2 * LIMIT * np.exp(-(t - switch) / tau)
        return [y[1], (force - D1 * y[1] - D2 * y[1] * abs(y[1])) / MASS]

    first = solve_ivp(accel, (0, switch), [0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-14)
    stop = lambda t, y: y[1]  # noqa: E731
    stop.terminal, stop.direction = True, -1
    second = solve_ivp(accel, (switch, switch + 30), first.y[:, -1], method="DOP853", rtol=1e-13,
                       atol=1e-14, events=stop)
    return float(second.t_events[0][0]), float(second.y_events[0][0][0])


def lagged_min_time(tau: float) -> tuple[float, float]:
    """(T, switch) of the two-arc rest-to-rest surge with a lag, by a root search on the switch."""
    switch = brentq(lambda s: _land(s, tau)[1] - DISTANCE, 10.0, 17.0, xtol=1e-13)
    return _land(switch, tau)[0], switch


def _lagged(vehicle, tau, **more):
    return vehicle.with_effects({"thruster_lag": {"tau": tau}, **more})


@pytest.fixture(scope="module")
def surge(vehicle):
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", _lagged(vehicle, TAU))
    model = OdinModel(problem.vehicle)
    # The two-arc optimum the root search gives: handed over on its braking arc.
    report, direct, switching = solve_single(problem, model, settle=False)
    return problem, model, report, direct, switching


def test_lagged_surge_matches_an_independent_root_search(surge):
    _, _, report, _, switching = surge
    total, switch = lagged_min_time(TAU)
    assert report["status"] == "solved"
    assert switching.final_time == pytest.approx(total, rel=1e-6)
    assert switching.schedule.start_times[1] == pytest.approx(switch, rel=1e-6)
    # The lag costs time: the thrust needs time to reverse.
    assert switching.final_time > T_STAR + 0.02


def test_lagged_schedule_lands_and_the_lag_free_one_misses(surge):
    problem, model, report, direct, switching = surge
    assert switching.resim_final_error["position"] <= 0.01
    assert switching.resim_final_error["position"] < 1e-5
    # The lag-free optimum (switch at 15.030366 s, docs/spec.md section 4) overshoots with the lag.
    lag_free = direct.schedule()
    missed = simulate(model, lag_free, p=direct.p, dt=0.05).final_state
    assert missed[0] - DISTANCE > 0.05


def test_report_gives_the_thrust_still_lagging_at_the_end(surge):
    """The last arc brakes with F1 = -15 N for seconds (>> tau): each of ODIN's four horizontal
    thrusters, at 45 deg, still delivers 15 / (4 cos 45 deg) N off its hold command of 0."""
    _, _, report, _, _ = surge
    block = report["schedule"]["thruster_lag"]
    assert block["end_thrust_off_hold"] == pytest.approx(15 / (4 * np.cos(np.radians(45))), abs=1e-3)
    assert "moves the vehicle on" in block["note"]


def test_direct_stage_is_checked_without_the_lag_and_says_so(surge):
    _, _, report, direct, _ = surge
    block = report["direct"]
    assert block["success"] and block["resim_final_error"]["position"] < 1e-5
    assert block["thruster_lag"]["tau"] == TAU and block["thruster_lag"]["modelled"] is False
    assert report["schedule"]["thruster_lag"]["tau"] == TAU and report["schedule"]["thruster_lag"]["modelled"]
    assert "warnings" not in report


@pytest.mark.parametrize("tau", [0.02, 1.0], ids=["tau=20ms(shorter than a step)", "tau=1s"])
def test_lagged_time_against_the_root_search_for_short_and_long_lags(vehicle, tau):
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", _lagged(vehicle, tau))
    report, _, switching = solve_single(problem, OdinModel(problem.vehicle), settle=False)
    assert report["status"] == "solved"
    assert switching.final_time == pytest.approx(lagged_min_time(tau)[0], rel=1e-6)
    assert switching.resim_final_error["position"] < 1e-5


def test_a_vanishing_lag_recovers_the_lag_free_optimum(vehicle):
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", _lagged(vehicle, 0.001))
    _, _, switching = solve_single(problem, OdinModel(problem.vehicle), settle=False)
    assert switching.final_time == pytest.approx(T_STAR, abs=2e-6)
    assert switching.final_time == pytest.approx(lagged_min_time(0.001)[0], rel=1e-6)
    # Second order in tau: the root search's cost of 0.1 s of lag is tau^2 / 4 to 2 %.
    cost = lagged_min_time(0.1)[0] - T_STAR
    assert cost == pytest.approx(0.1 ** 2 / 4, rel=0.02)


def test_lag_and_delay_together(vehicle):
    """The delay is compensated on the lagged arcs: a first arc far longer than d costs nothing."""
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", _lagged(vehicle, TAU, thruster_delay={"d": 0.3}))
    report, _, switching = solve_single(problem, OdinModel(problem.vehicle), settle=False)
    assert report["status"] == "solved"
    assert switching.final_time == pytest.approx(lagged_min_time(TAU)[0], rel=1e-6)
    assert switching.schedule.compensated_delay == pytest.approx(0.3)
    assert switching.resim_final_error["position"] < 1e-5


def test_dT_dtau_from_the_multipliers_matches_resolves_and_the_root_search(surge):
    problem, model, _, _, _ = surge
    transcription = DirectTranscription(problem, model)
    study = local_sensitivity(problem, parameters=["thruster_lag.tau", "drag.surge"], transcription=transcription)
    j = study.parameters.index("thruster_lag.tau")
    derivative = study.schedule_d_final_time[j]
    assert study.d_final_time[j] == 0.0      # the direct stage does not model the lag
    assert "thruster_lag" in study.info
    # Central differences of re-solved schedules (same structure, warm from the direct result).
    step = 1e-3
    times = []
    for sign in (1.0, -1.0):
        p = study.direct.p.copy()
        p[model.index["thruster_lag.tau"]] += sign * step
        times.append(switching_schedule(transcription, study.direct, p=p).final_time)
    resolved = (times[0] - times[1]) / (2 * step)
    assert derivative == pytest.approx(resolved, rel=1e-4)
    reference = (lagged_min_time(TAU + step)[0] - lagged_min_time(TAU - step)[0]) / (2 * step)
    assert derivative == pytest.approx(reference, rel=1e-4)
    assert "schedule dT/dp" in study.table()


def test_no_schedule_says_the_direct_stage_does_not_model_the_lag(tmp_path, capsys):
    vehicle = tmp_path / "odin_lag.yaml"
    text = (PROBLEMS / "odin.yaml").read_text()
    assert "effects: {}" in text
    vehicle.write_text(text.replace("effects: {}", f"effects: {{thruster_lag: {{tau: {TAU}}}}}"))
    out = tmp_path / "out"
    main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--vehicle", str(vehicle), "--no-schedule",
          "--no-figures", "--out", str(out)])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "does not model the thruster lag" in line]
    assert len(lines) == 1 and "tau = 0.3 s" in lines[0]
    assert json.loads((out / "report.json").read_text())["warnings"] == [lines[0].split("warning: ", 1)[1]]


def test_failure_text_names_the_schedule_first(vehicle, tmp_path):
    """When both stages miss, the schedule (the upload) is named, the direct solution after it."""
    tight = tmp_path / "tight.yaml"
    tight.write_text("kind: problem\nname: tight\nfinal: {x: 4}\npure: surge\n"
                     "controls: {type: wrench, box: {F1: 15}}\ntranscription: {intervals: 6}\n"
                     "tolerance: {position: 1.0e-12, attitude: 1.0e-12, velocity: 1.0e-12}\n")
    problem = load_problem(tight, _lagged(vehicle, TAU))
    report, _, _ = solve_single(problem, OdinModel(problem.vehicle))
    assert report["status"] == "failed"
    assert report["failure"].startswith("schedule re-simulated misses the target: ")
    assert "; the direct solution misses it too: " in report["failure"]


def test_six_dof_surge_with_a_lag_lands_and_costs_time(vehicle):
    """surge_6dof_4m's schedule from one direct optimum (the lag-free NLP's), with and without the lag."""
    problem = load_problem(PROBLEMS / "surge_6dof_4m.yaml", _lagged(vehicle, TAU))
    model = OdinModel(problem.vehicle)
    direct = DirectTranscription(problem, model)
    result = direct.solve_quasi_newton_first(initial_guess=direct.bang_bang_guess())
    assert result.success       # checked without the lag
    lagged = switching_schedule(direct, result)
    assert lagged.success
    assert lagged.resim_final_error["position"] <= 0.01
    assert lagged.resim_final_error["attitude"] <= problem.tolerance.attitude
    lag_free = result.p.copy()
    lag_free[model.index["thruster_lag.tau"]] = 0.0
    plain = switching_schedule(direct, result, p=lag_free)
    assert lagged.final_time > plain.final_time + 0.01
    # The lag-free schedule re-simulated with the lag misses.
    missed = simulate(model, plain.schedule, p=result.p, dt=0.05).final_state
    assert np.linalg.norm(missed[:3] - [4.0, 0, 0]) > 0.02
    # dT/dtau from the arc NLP's multipliers against re-solves at tau +- 1 ms (same structure).
    step, times = 1e-3, []
    for sign in (1.0, -1.0):
        p = result.p.copy()
        p[model.index["thruster_lag.tau"]] += sign * step
        times.append(switching_schedule(direct, result, p=p).final_time)
    derivative = lagged.time_sensitivity[model.index["thruster_lag.tau"]]
    assert derivative > 0
    assert derivative == pytest.approx((times[0] - times[1]) / (2 * step), rel=1e-4)


def test_rectangle_legs_settle_on_the_hold_and_meet_every_corner(vehicle):
    """A leg that a rest follows ends with a settling arc: after full braking (F1 or F2 =
    -13 N for seconds >> tau) a full reverse command crosses zero thrust after tau ln 2 s."""
    from odin_ocp.design.legs import solve_legs

    problem = load_problem(PROBLEMS / "rectangle_5x4.yaml", _lagged(vehicle, TAU))
    legs = solve_legs(problem, OdinModel(problem.vehicle))
    assert legs.success
    assert max(e["position"] for e in legs.corner_errors) < 1e-5
    # Every leg, the last one too (its end is handed over to the hold as well).
    for report in legs.reports:
        switches = report["schedule"]["switch_times"]
        assert report["schedule"]["arcs"] == 3
        assert report["schedule"]["final_time"] - switches[-1] == pytest.approx(TAU * np.log(2), abs=1e-4)
        assert report["schedule"]["thruster_lag"]["end_thrust_off_hold"] < 1e-6


# ------------------------------------------------------------------ the hand-over (issue 22 item 22)
@pytest.fixture(scope="module")
def settled(vehicle):
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", _lagged(vehicle, TAU))
    model = OdinModel(problem.vehicle)
    report, _, switching = solve_single(problem, model)
    return model, report, switching


def _drift_after_hand_over(model, schedule, seconds=3.0):
    """x and u after ``seconds`` of the hold commands (F1 = 0, F3 against the net weight)."""
    from odin_ocp.model.schedule import Arc, Schedule

    hold = np.array([0, 0, 6.5445, 0, 0, 0])
    handed = Schedule(tuple(schedule.arcs) + (Arc(seconds, wrench=hold),), name="handed over")
    trajectory = simulate(model, handed, dt=0.05, method="cvodes")
    return trajectory.final_state[0], trajectory.final_state[6]


def test_a_rest_to_rest_schedule_with_a_lag_ends_with_a_settling_arc(settled):
    """After seconds of full braking (>> tau) the delivered thrust is -15 N; a full forward
    command brings it to the hold (0) in tau ln 2, as the legs' settling arcs."""
    _, report, switching = settled
    arcs = switching.schedule.arcs
    assert report["status"] == "solved" and len(arcs) == 3
    assert [a.wrench[0] for a in arcs] == [15, -15, 15]
    assert arcs[-1].duration == pytest.approx(TAU * np.log(2), rel=1e-4)
    block = report["schedule"]["thruster_lag"]
    assert block["end_thrust_off_hold"] < 1e-6 and "stays at the target" in block["note"]
    # Settling costs time over the two-arc hand-over (17.981053 s), less than the arc itself.
    assert lagged_min_time(TAU)[0] < switching.final_time < lagged_min_time(TAU)[0] + TAU * np.log(2)


def test_handed_over_to_the_hold_the_settled_vehicle_stays_at_the_target(settled, surge):
    model, _, switching = settled
    x, u = _drift_after_hand_over(model, switching.schedule)
    assert abs(x - DISTANCE) < 1e-5 and abs(u) < 1e-5
    # Without the settling arc the lagging brake pulls it back by centimetres.
    x_unsettled, _ = _drift_after_hand_over(surge[1], surge[4].schedule)
    assert DISTANCE - x_unsettled > 0.03


def test_a_lag_sweep_gives_the_lagged_schedules_time(settled):
    """The direct NLP does not model the lag: its T* stays 17.9595 s whatever tau. A sweep of
    tau gives each sample's switching-time schedule, as `solve` designs it (settled)."""
    from odin_ocp.studies.sweep import SweepAxis, run_sweep

    _, _, switching = settled
    axes = [SweepAxis("thruster_lag.tau", 0.1, TAU)]
    result = run_sweep(PROBLEMS / "surge_pure_4m.yaml", axes, np.array([[0.1], [TAU]]), workers=1,
                       progress=False)
    direct = [row["direct_final_time"] for row in result.rows]
    assert direct[0] == pytest.approx(direct[1], abs=1e-6)       # the lag-free optimum twice
    assert [row["time_source"] for row in result.rows] == ["lagged schedule"] * 2
    assert result.final_time[1] == pytest.approx(switching.final_time, rel=1e-6)
    assert result.final_time[0] < result.final_time[1] - 0.05      # more lag, more time
    assert result.final_time[0] > direct[0] + 0.02


@pytest.mark.parametrize("reverse", [0.8, 1.3], ids=["weaker-in-reverse", "stronger-in-reverse"])
def test_a_lag_through_a_reverse_gain_settles_on_the_surge_force(vehicle, reverse):
    """With a reverse gain the commands of a wrench arc are not proportional to its wrench
    (the reversed thrusters get F / r): under a lag the thrusters then settle at different
    rates, and no settling arc of the one surge channel brings all eight to the hold at once
    (the schedule failed: 51.5 s and a 13 cm miss, or no structure at all). The settling arc
    ends on the hold's surge force instead; the time stays within the lag-free maps' bound."""
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", _lagged(vehicle, TAU, reverse_gain={"r": reverse}))
    model = OdinModel(problem.vehicle)
    report, _, switching = solve_single(problem, model)
    assert report["status"] == "solved", report.get("failure")
    assert switching.resim_final_error["position"] < 1e-4
    assert lagged_min_time(TAU)[0] < switching.final_time < lagged_min_time(TAU)[0] + TAU * np.log(2)
    # Handed over, the thrusters still move towards the hold (they end up to a newton off
    # it): the vehicle stays within the problem's tolerance.
    block = report["schedule"]["thruster_lag"]
    assert 0.1 < block["end_thrust_off_hold"] < 1.0 and "moves the vehicle on" in block["note"]
    x, u = _drift_after_hand_over(model, switching.schedule)
    assert abs(x - DISTANCE) < problem.tolerance.position and abs(u) < problem.tolerance.velocity
