"""A thruster delay in `solve` and `sensitivity`: the upload is advanced by the delay.

A pure transport delay d does not change what the thrusters can do, only when they do it:
the minimum time is that of the vehicle without the delay (docs/spec.md section 4:
17.957813 s for surge_pure_4m), and the schedule to upload sends every command d s early.
Re-simulated *with* the delay that upload lands on the target; the same arcs sent on time
miss it by about 9 cm.
"""

import json

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import ScheduleError
from odin_ocp.design.acceptance import final_error
from odin_ocp.design.pipeline import solve_single
from odin_ocp.design.problem import load_problem
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import Schedule, load_schedule
from odin_ocp.model.vehicle import default_vehicle_path
from odin_ocp.model.schedule import delay_compensated, delay_pieces
from odin_ocp.model.simulate import simulate

from .conftest import PROBLEMS

DELAY = 0.3
T_STAR = 17.957813          # docs/spec.md section 4: 4 m of surge with 15 N
SWITCH = 15.030366


@pytest.fixture(scope="module")
def delayed(vehicle):
    return vehicle.with_effects({"thruster_delay": {"d": DELAY}})


@pytest.fixture(scope="module")
def surge(delayed):
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml", delayed)
    model = OdinModel(problem.vehicle)
    report, direct, switching = solve_single(problem, model)
    return problem, model, report, direct, switching


def test_compensated_upload_delivers_the_schedule():
    """Every arc of the upload arrives d s late, exactly where the original one starts."""
    schedule = Schedule.from_wrenches([2.0, 1.5, 0.7], np.diag([10.0, -4.0, 3.0, 0, 0, 0])[:3])
    upload = delay_compensated(schedule, 0.4)
    np.testing.assert_allclose(upload.durations, [1.6, 1.5, 1.1])
    assert upload.total_duration == pytest.approx(schedule.total_duration)
    received = [(q.command, q.start, q.end) for q in delay_pieces(upload.durations, 0.4)]
    # The thrusters receive arc 1 on [0, 2], arc 2 on [2, 3.5], arc 3 on [3.5, 4.2].
    joined = {}
    for command, start, end in received:
        lo, hi = joined.get(command, (start, end))
        joined[command] = (min(lo, start), max(hi, end))
    assert sorted(joined) == [0, 1, 2]
    for command, span in {0: (0.0, 2.0), 1: (2.0, 3.5), 2: (3.5, 4.2)}.items():
        assert joined[command] == pytest.approx(span)
    assert upload.compensated_delay == pytest.approx(0.4)


def test_a_first_arc_shorter_than_the_delay_is_refused():
    schedule = Schedule.from_wrenches([0.2, 3.0], np.array([[5.0, 0, 0, 0, 0, 0], [-5.0, 0, 0, 0, 0, 0]]))
    with pytest.raises(ScheduleError, match=r"first arc lasts 0\.2 s, less than the thruster delay of 0\.3 s"):
        delay_compensated(schedule, 0.3)


def test_delayed_surge_takes_the_delay_free_time_and_lands(surge):
    problem, model, report, direct, switching = surge
    assert report["status"] == "solved"
    assert switching.final_time == pytest.approx(T_STAR, abs=1e-6)
    # The thrusters receive the delay-free optimum: a switch at 15.030366 s ...
    assert switching.delivered_schedule.durations[0] == pytest.approx(SWITCH, abs=1e-6)
    # ... which the upload sends d s early, the total unchanged.
    np.testing.assert_allclose(switching.schedule.durations,
                               switching.delivered_schedule.durations + [-DELAY, DELAY], atol=1e-12)
    assert switching.resim_final_error["position"] < 0.01
    on_time = simulate(model, switching.delivered_schedule)     # the same arcs, not advanced
    assert final_error(problem, on_time.final_state)["position"] > 0.05
    block = report["schedule"]["thruster_delay"]
    assert block["d"] == DELAY and block["first_arc_shortened_by"] == DELAY
    assert report["direct"]["thruster_delay"]["d"] == DELAY   # the grid is checked without it


def _short_surge(tmp_path):
    text = (PROBLEMS / "surge_pure_4m.yaml").read_text().replace("final: {x: 4}", "final: {x: 0.2}")
    path = tmp_path / "short_surge.yaml"
    path.write_text(text.replace("name: surge_pure_4m", "name: short_surge"))
    return path


def _held_first_arc_time(hold, distance=0.2, brake=15.0, mass=196.55, d1=35.789, d2=36.836):
    """Minimum time of the 1-DOF surge whose first ``hold`` s keep one force: the level that,
    followed at once by full braking, comes to rest on the target (shooting on the level)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def rhs(force):
        return lambda t, s: [s[1], (force - d1 * s[1] - d2 * s[1] * abs(s[1])) / mass]

    def stop(t, s):
        return s[1]
    stop.terminal, stop.direction = True, -1

    def landing(level):
        first = solve_ivp(rhs(level), (0, hold), [0.0, 0.0], rtol=1e-12, atol=1e-13)
        second = solve_ivp(rhs(-brake), (0, 30), first.y[:, -1], events=stop, rtol=1e-12, atol=1e-13)
        return second.y_events[0][0][0] - distance, hold + second.t_events[0][0]

    return landing(brentq(lambda f: landing(f)[0], 1.0, brake, xtol=1e-13))[1]


def test_a_delay_longer_than_the_first_arc_holds_it_and_costs_time(vehicle, tmp_path):
    """0.2 m of surge accelerates for 1.89 s; with d = 2 s nothing sent arrives before t = 2 s,
    so the first arc is held 2 s at a lower force (the upload's first arc is empty)."""
    path = _short_surge(tmp_path)
    times, rates = [], []
    for delay in (1.99, 2.0, 2.01):
        problem = load_problem(path, vehicle.with_effects({"thruster_delay": {"d": delay}}))
        model = OdinModel(problem.vehicle)
        report, _, switching = solve_single(problem, model)
        assert report["status"] == "solved" and switching.resim_final_error["position"] < 0.01
        assert switching.delivered_schedule.durations[0] == pytest.approx(delay, abs=1e-9)
        assert report["schedule"]["thruster_delay"]["first_arc_held_at_delay"]
        times.append(switching.final_time)
        rates.append(switching.time_sensitivity[model.index["thruster_delay.d"]])
    assert times[1] == pytest.approx(_held_first_arc_time(2.0), abs=1e-6)
    assert rates[1] == pytest.approx((times[2] - times[0]) / 0.02, rel=1e-3)
    assert rates[1] > 0.5


def test_solve_command_records_the_compensation_and_simulate_lands(tmp_path, delayed, capsys):
    vehicle_file = delayed.save(tmp_path / "delayed.yaml")
    out = tmp_path / "solved"
    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--vehicle", str(vehicle_file),
                 "--out", str(out), "--no-figures"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["schedule"]["final_time"] == pytest.approx(T_STAR, abs=1e-6)
    schedule = load_schedule(out / "schedule.yaml")
    assert schedule.compensated_delay == pytest.approx(DELAY)
    sim = tmp_path / "sim"
    assert main(["simulate", str(out / "schedule.yaml"), "--vehicle", str(vehicle_file), "--out", str(sim),
                 "--no-figures"]) == 0
    assert "warning" not in capsys.readouterr().err
    final = np.loadtxt(sim / "trajectory.csv", delimiter=",", skiprows=1)[-1]
    assert abs(final[1] - 4.0) < 0.01 and abs(final[7]) < 0.01
    # Without --vehicle the recorded (delayed) vehicle flies it: no warning.
    assert main(["simulate", str(out / "schedule.yaml"), "--out", str(tmp_path / "sim1"), "--no-figures"]) == 0
    assert "warning" not in capsys.readouterr().err
    # The vehicle without the delay, asked for on purpose, gets the thrust 0.3 s early, and is told so.
    assert main(["simulate", str(out / "schedule.yaml"), "--vehicle", str(default_vehicle_path()),
                 "--out", str(tmp_path / "sim0"), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "advanced for a thruster delay of 0.3 s, vehicle ODIN has 0 s" in err
    assert "was designed for vehicle ODIN (" in err and "as asked" in err


def test_exported_rows_land_with_the_delay(surge, tmp_path):
    from odin_ocp.design.export import export_schedule, read_export

    problem, model, _, _, switching = surge
    path = export_schedule(switching.schedule, problem.vehicle).save(tmp_path / "upload.csv")
    assert "# delay_compensation: every command sent 0.3 s early" in path.read_text()
    rows = read_export(path)
    uploaded = Schedule.from_thrusts(rows["duration"], rows["thrusts"])
    assert final_error(problem, simulate(model, uploaded).final_state)["position"] < 0.01


def test_delayed_rectangle_meets_every_corner(delayed):
    """The joined legs are advanced as one: each corner is met d s after its leg's upload ends."""
    from odin_ocp.design.legs import solve_legs

    problem = load_problem(PROBLEMS / "rectangle_5x4.yaml", delayed)
    legs = solve_legs(problem, OdinModel(problem.vehicle))
    assert legs.success
    assert max(e["position"] for e in legs.corner_errors) < 0.01
    assert legs.schedule.compensated_delay == pytest.approx(DELAY)
    plain = solve_legs(load_problem(PROBLEMS / "rectangle_5x4.yaml"), OdinModel())
    assert legs.schedule.total_duration == pytest.approx(plain.schedule.total_duration, abs=1e-6)


def test_local_sensitivity_to_the_delay_is_zero(surge):
    from odin_ocp.studies.sensitivity import local_sensitivity

    problem, model, *_ = surge
    names = ["thruster_delay.d", "drag.surge"]
    study = local_sensitivity(problem, model, parameters=names)
    report = study.spec_report()
    assert report["d_final_time"]["thruster_delay.d"] == 0.0
    assert report["schedule"]["d_final_time"]["thruster_delay.d"] == 0.0
    plain = local_sensitivity(load_problem(PROBLEMS / "surge_pure_4m.yaml"), parameters=names)
    assert report["d_final_time"]["drag.surge"] == pytest.approx(plain.spec_report()["d_final_time"]["drag.surge"],
                                                                 rel=1e-6)
    # The designed schedule, though, lands only with the delay it was advanced for.
    step = 1e-4
    p_plus, p_minus = model.p_nominal.copy(), model.p_nominal.copy()
    p_plus[model.index["thruster_delay.d"]] += step
    p_minus[model.index["thruster_delay.d"]] -= step
    central = (simulate(model, study.schedule, p=p_plus).final_state[0]
               - simulate(model, study.schedule, p=p_minus).final_state[0]) / (2 * step)
    assert study.final_state.derivative("x", "thruster_delay.d") == pytest.approx(central, rel=1e-4)


def test_sweep_over_the_delay_keeps_the_time_and_shows_the_miss(delayed, tmp_path):
    from odin_ocp.studies.sweep import SweepAxis, run_sweep

    vehicle_file = delayed.save(tmp_path / "delayed.yaml")
    values = np.array([[0.1], [DELAY], [0.5]])
    result = run_sweep(PROBLEMS / "surge_pure_4m.yaml", [SweepAxis("thruster_delay.d", 0.1, 0.5)], values,
                       vehicle_path=str(vehicle_file), workers=1, progress=False)
    assert all(r["status"] == "solved" for r in result.rows)
    np.testing.assert_allclose(result.final_time, result.nominal_time, rtol=1e-9)
    miss = result.miss_position
    assert miss[1] < 1e-3 and miss[0] > 0.02 and miss[2] > 0.02


def test_calibrate_recovers_a_hidden_delay(vehicle):
    """The final state is differentiable in the delay: calibrate finds it from the end point,
    and a target only a negative delay would reach is refused."""
    from odin_ocp.common.errors import OdinError
    from odin_ocp.studies.calibrate import calibrate

    schedule = load_schedule(PROBLEMS / "surge_15N.yaml")
    hidden = OdinModel(vehicle.with_effects({"thruster_delay": {"d": 0.2}}))
    observed = simulate(hidden, schedule).final_state[0]
    result = calibrate(OdinModel(vehicle), schedule, {"x": observed}, ["thruster_delay.d"])
    assert result.value == pytest.approx(0.2, abs=1e-7)
    with pytest.raises(OdinError, match="no thruster_delay.d makes x reach 4.9 m"):
        calibrate(OdinModel(vehicle), schedule, {"x": 4.9}, ["thruster_delay.d"])


@pytest.mark.slow
def test_delayed_six_dof_surge_keeps_its_time(delayed):
    plain_problem = load_problem(PROBLEMS / "surge_6dof_4m.yaml")
    _, _, plain = solve_single(plain_problem, OdinModel(plain_problem.vehicle))
    problem = load_problem(PROBLEMS / "surge_6dof_4m.yaml", delayed)
    model = OdinModel(problem.vehicle)
    report, _, switching = solve_single(problem, model)
    assert report["status"] == "solved"
    assert switching.final_time == pytest.approx(plain.final_time, abs=1e-6)
    assert switching.resim_final_error["position"] < 0.01
    on_time = final_error(problem, simulate(model, switching.delivered_schedule).final_state)
    assert on_time["position"] > 0.03


@pytest.mark.parametrize("entry, match", [("0.3", "must map 'thruster_delay' to the delay"),
                                          ("{thruster_delay: -1}", "must not be negative")],
                         ids=["not-a-mapping", "negative"])
def test_a_bad_delay_compensation_field_is_one_line(tmp_path, entry, match):
    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\ndelay_compensation: {entry}\narcs:\n  - {{duration: 1, wrench: {{F1: 1}}}}\n")
    with pytest.raises(ScheduleError, match=match):
        load_schedule(path)
