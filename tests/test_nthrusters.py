"""Vehicles with any number of thrusters, single measured thrust curves and the 2016 BlueROV.

Reference numbers come from the thesis as ../shared/notes/bluerov-2016.md summarises it
(Ekelund and Aili, Linköping University, 2016) and from independent 1-DOF computations
(scipy) in this file, never from the program's own output.
"""

import json
import math

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from odin_ocp.cli import main
from odin_ocp.common.errors import ProblemFileError, ScheduleError, ThrusterTableError, VehicleFileError
from odin_ocp.design.export import export_schedule
from odin_ocp.design.problem import load_problem
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import Schedule, load_schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.model.thrusters import (allocation_matrix, pwm_to_thrust, thrust_names, thrust_to_pwm,
                                      wrench_to_thrusts)
from odin_ocp.model.vehicle import load_vehicle

from .conftest import PROBLEMS

BLUEROV = PROBLEMS / "bluerov_2016.yaml"
BLUEROV_PEM = PROBLEMS / "bluerov_2016_pem.yaml"
YAW = PROBLEMS / "bluerov_2016_yaw_180.yaml"

# The notes' lever arms (m) and parameter sets.
LX1 = LX2 = 0.19
LY1 = LY2 = LY3 = LY4 = 0.11
LX5, LZ6 = 0.17, 0.0
FINAL = {"z_B": -0.042, "inertia": (0.8337, 0.7987, 1.1250), "linear": (0.8842, 0.8547, 1.0280),
         "quadratic": (0.6682, 0.3354, 1.0249)}
PEM = {"z_B": -0.0294, "inertia": (0.7186, 0.6112, 1.0981), "linear": (2.5940, 2.0425, 2.9364),
       "quadratic": (0.3092, 0.0071, 2.1843)}


def thesis_wrench(f):
    """The thesis's allocation equations (notes): body wrench (X Y Z K M N) of thrusts f1..f6."""
    f1, f2, f3, f4, f5, f6 = f
    return np.array([f3 + f4, -f6, -(f1 + f2 + f5), LY1 * f1 - LY2 * f2 + LZ6 * f6,
                     LX1 * f1 + LX2 * f2 - LX5 * f5, LY3 * f3 - LY4 * f4])


# ------------------------------------------------------------------ the vehicle files
@pytest.mark.parametrize("path, expected", [(BLUEROV, FINAL), (BLUEROV_PEM, PEM)], ids=["final", "pem"])
def test_bluerov_2016_files_carry_the_thesis_parameters(path, expected):
    vehicle = load_vehicle(path)
    v = vehicle.values
    assert vehicle.n_thrusters == 6
    assert v["mass"] == 6.621
    # Neutrally buoyant at odin_ocp's g = 9.81 (the file documents the thesis's 9.82).
    assert vehicle.net_weight == pytest.approx(0.0, abs=1e-3)
    assert v["cb_offset.z"] == expected["z_B"]
    for k, dof in enumerate(("roll", "pitch", "yaw")):
        assert v[f"inertia.{dof}"] + v[f"added_inertia.{dof}"] == expected["inertia"][k]
        assert v[f"drag.linear.{dof}"] == expected["linear"][k]
        assert v[f"drag.quadratic.{dof}"] == expected["quadratic"][k]
    header = path.read_text()
    assert "Ekelund and Aili" in header and "MrEkelund/ExjobbROV" in header and "3c48eba7" in header
    assert "ASSUMPTION" in header


@pytest.mark.parametrize("thruster", range(1, 7), ids=[f"f{i}" for i in range(1, 7)])
def test_allocation_matrix_equals_the_thesis_equations_column_by_column(bluerov, thruster):
    unit = np.zeros(6)
    unit[thruster - 1] = 1.0
    np.testing.assert_allclose(allocation_matrix(bluerov)[:, thruster - 1], thesis_wrench(unit), atol=1e-15)


def test_minimum_norm_allocation_of_six_thrusters_gives_the_wrench(bluerov):
    wrench = np.array([10.0, -3.0, 5.0, 0.4, -0.7, 1.1])
    thrusts = wrench_to_thrusts(bluerov, wrench)
    np.testing.assert_allclose(thesis_wrench(thrusts), wrench, atol=1e-12)
    # Pure yaw: the horizontal pair alone, equal and opposite (f3 = -f4 = N / (2 * 0.11)).
    np.testing.assert_allclose(wrench_to_thrusts(bluerov, [0, 0, 0, 0, 0, 2.2]), [0, 0, 10, -10, 0, 0],
                               atol=1e-12)


def test_embedded_thrust_curve_is_measuredthrust_txt(bluerov, shared_data):
    rows = [line.split() for line in (shared_data / "bluerov-2016" / "measuredthrust.txt").read_text().splitlines()[1:]
            if line.strip()]
    thrust, u = np.array(rows, float).T
    assert len(u) == 81
    table = bluerov.command_tables[0]
    np.testing.assert_allclose(table.pwm[0], 1500 + 400 * u, atol=1e-9)
    np.testing.assert_allclose(table.thrust[0], thrust, atol=1e-9)


# ------------------------------------------------------------------ the measured curve
@pytest.mark.parametrize("pwm, thrust", [(1900, 49.95), (1100, -40.08)], ids=["u=+1", "u=-1"])
def test_thrust_at_full_command(bluerov, pwm, thrust):
    assert pwm_to_thrust(bluerov, np.full(6, pwm))[0] == pytest.approx(thrust, abs=0.005)


@pytest.mark.parametrize("u", [-0.05, -0.03, 0.0, 0.02, 0.05], ids=lambda u: f"u={u}")
def test_dead_band_gives_exactly_zero(bluerov, u):
    assert np.all(pwm_to_thrust(bluerov, np.full(6, 1500 + 400 * u)) == 0.0)


def test_pwm_of_a_thrust_on_the_side_of_its_sign(bluerov):
    # 40.078 N lies between u = 0.850 (39.2776 N) and 0.875 (41.1458 N) of the table; the
    # reverse 40.078 N between u = -0.950 (40.0337 N) and -0.975 (40.0788 N).
    forward = 1500 + 400 * (0.85 + 0.025 * (40.078 - 39.2776) / (41.1458 - 39.2776))
    reverse = 1500 + 400 * (-0.95 - 0.025 * (40.078 - 40.0337) / (40.0788 - 40.0337))
    pwm = thrust_to_pwm(bluerov, [40.078, -40.078, 0.0, 1e-3, -1e-3, 0.0])
    np.testing.assert_allclose(pwm[:2], [forward, reverse], atol=1e-9)
    assert pwm[2] == 1500.0
    assert 1520 < pwm[3] < 1530 and 1470 < pwm[4] < 1480    # just beyond the dead band's edges


def test_single_curve_without_a_voltage_refuses_one(bluerov):
    with pytest.raises(ThrusterTableError, match=r"thruster 1: 14.8 V: the command table is a single curve "
                                                 r"measured at no stated supply voltage; give no voltage"):
        thrust_to_pwm(bluerov, np.zeros(6) + 1.0, 14.8)
    with pytest.raises(ThrusterTableError, match=r"BlueROV 2016: thruster 1: 14.8 V: .*single curve"):
        bluerov.at_voltage(14.8)


def _vehicle_text(**thruster_fields) -> str:
    document = yaml.safe_load(BLUEROV.read_text())
    document["thrusters"].update(thruster_fields)
    return yaml.safe_dump(document, sort_keys=False)


def test_single_curve_with_a_stated_voltage(tmp_path, bluerov):
    path = tmp_path / "v.yaml"
    commands = yaml.safe_load(BLUEROV.read_text())["thrusters"]["commands"]
    path.write_text(_vehicle_text(commands={"voltage": 12, **commands}))
    vehicle = load_vehicle(path)
    np.testing.assert_array_equal(thrust_to_pwm(vehicle, np.full(6, 20.0), 12),
                                  thrust_to_pwm(bluerov, np.full(6, 20.0)))
    with pytest.raises(ThrusterTableError, match=r"14.8 V: the command table is a single curve measured at 12 V; "
                                                 r"give 12 V or no voltage"):
        thrust_to_pwm(vehicle, np.full(6, 20.0), 14.8)


CURVE = [[-1, -40], [0, 0], [1, 50]]
BAD_CURVES = [
    ("decreasing", {"command": "normalised", "curve": [[-1, -40], [0.5, 0], [0.2, 10]]},
     r"thrusters.commands.tables\[1\].curve\[3\]': the commands must increase strictly"),
    ("no_neutral", {"command": "normalised", "curve": [[0.1, 1], [1, 50]]},
     r"thrusters.commands.tables\[1\].curve' must span the neutral command \(u = 0\)"),
    ("bad_scale", {"command": "percent", "curve": CURVE},
     r"thrusters.commands.tables\[1\].command' must be 'normalised'"),
    ("not_pairs", {"curve": [[-1, -40, 3], [1, 50]]},
     r"thrusters.commands.tables\[1\].curve\[1\]' must be a pair \[command, thrust N\]"),
    ("text", {"curve": [[-1, "lots"], [1, 50]]}, r"curve\[1\]': 'lots' is not a finite number"),
    ("short_of_limits", {"curve": [[-1, -40], [0, 0], [1, 45]]},
     r"thruster 1's limits \(-40.078 N .. 49.953 N\) exceed its command table \(its measured curve\)"),
]


@pytest.mark.parametrize("table, message", [b[1:] for b in BAD_CURVES], ids=[b[0] for b in BAD_CURVES])
def test_bad_measured_curve_is_one_line_naming_the_field(tmp_path, table, message):
    path = tmp_path / "v.yaml"
    path.write_text(_vehicle_text(commands={"tables": [table] * 6}))
    with pytest.raises(VehicleFileError, match=message):
        load_vehicle(path)


def test_curve_beside_voltage_tables_is_refused(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text(_vehicle_text(commands={"voltage": 16, "tables": [{"curve": CURVE}] + [{"dataset": "t200"}] * 5}))
    with pytest.raises(VehicleFileError, match=r"tables\[2\]': a single measured curve beside tables at several "):
        load_vehicle(path)


# ------------------------------------------------------------------ any n
def test_thruster_gain_runs_g1_to_gn(bluerov):
    gains = [n for n in bluerov.parameter_names if n.startswith("thruster_gain.")]
    assert gains == [f"thruster_gain.g{i}" for i in range(1, 7)]
    assert bluerov.with_effects({"thruster_gain": {"g6": 0.9}}).effects["thruster_gain"] == {"g6": 0.9}
    with pytest.raises(VehicleFileError, match=r"'effects.thruster_gain.g7' is not a parameter of thruster_gain"):
        bluerov.with_effects({"thruster_gain": {"g7": 0.9}})


def test_schedule_of_six_thrusts_round_trips_through_csv(tmp_path, bluerov):
    schedule = Schedule.from_thrusts([1.0, 0.5], [[1, 2, 3, 4, 5, 6], [0, 0, -1, 1, 0, 0]], name="six")
    again = load_schedule(schedule.save(tmp_path / "six.csv"))
    assert (tmp_path / "six.csv").read_text().splitlines()[1].endswith(",".join(thrust_names(6)))
    np.testing.assert_array_equal(again.thrusts(bluerov), schedule.thrusts(bluerov))


def test_problem_limits_count_the_vehicle_thrusters(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(f"kind: problem\nvehicle: {BLUEROV}\nfinal: {{psi: 10}}\npure: yaw\n"
                    "controls: {type: thrusters, forward: [30, 30, 30, 30, 30, 30, 30, 30]}\n")
    with pytest.raises(ProblemFileError, match=r"'controls.forward' must be one number or 6 numbers"):
        load_problem(path)


def test_one_thruster_vehicle_simulates_and_refuses_wrenches_it_cannot_make(tmp_path):
    """n = 1: a single surge thruster at the centre of gravity."""
    document = yaml.safe_load(BLUEROV.read_text())
    document["thrusters"] = {"geometry": [{"position": [0, 0, 0], "direction": [1, 0, 0]}],
                             "limits": {"forward": [10], "reverse": [10], "assumption": "test"}}
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(document))
    vehicle = load_vehicle(path)
    assert vehicle.n_thrusters == 1
    # 10 N for 2 s from rest: m_total u' = 10 - 8.52 u - 87.69 u|u| (the file's surge drag).
    m = vehicle.values["mass"] + vehicle.values["added_mass.surge"]
    exact = solve_ivp(lambda t, y: [y[1], (10 - 8.52 * y[1] - 87.69 * y[1] * abs(y[1])) / m], [0, 2], [0, 0],
                      rtol=1e-11, atol=1e-12).y[:, -1]
    trajectory = simulate(OdinModel(vehicle), Schedule.from_thrusts([2.0], [[10.0]]), dt=0.1)
    np.testing.assert_allclose(trajectory.final_state[[0, 6]], exact, rtol=1e-6)
    with pytest.raises(ScheduleError, match=r"its 1 thrusters \(configuration rank 1 < 6\) cannot produce the "
                                            r"wrench F2 = 3"):
        wrench_to_thrusts(vehicle, [0, 3, 0, 0, 0, 0])


@pytest.mark.parametrize("pure", [True, False], ids=["pure surge", "every state"])
def test_one_thruster_vehicle_solves_a_thruster_controls_problem(tmp_path, capsys, pure):
    """docs/vehicle.md: give a vehicle of rank below 6 `controls: {type: thrusters}` problems. They
    failed: the initial guess's wrench was refused as one the thrusters cannot make, and a pure
    motion held components no thruster acts on (0 = 0: Not_Enough_Degrees_Of_Freedom; issue 27 item 27)."""
    document = yaml.safe_load(BLUEROV.read_text())
    document["thrusters"] = {"geometry": [{"position": [0, 0, 0], "direction": [1, 0, 0]}],
                             "limits": {"forward": [10], "reverse": [10], "assumption": "test"}}
    if not pure:  # every state fixed at the end: z too, which a sinking vehicle cannot hold
        document["buoyancy_force"] = document["mass"] * 9.81
    (tmp_path / "one.yaml").write_text(yaml.safe_dump(document))
    problem = tmp_path / "surge.yaml"
    problem.write_text("kind: problem\nname: one_surge\nvehicle: one.yaml\nfinal: {x: 2}\n"
                       + ("pure: surge\n" if pure else "") + "controls: {type: thrusters}\ntranscription: {intervals: 40}\n")
    assert main(["solve", str(problem), "--out", str(tmp_path / "out"), "--no-figures", "--serial"]) == 0, \
        capsys.readouterr().err
    vehicle = load_vehicle(tmp_path / "one.yaml")
    # 10 N forward, then 10 N back: m_total u' = +-10 - 8.52 u - 87.69 u|u|, rest to rest over 2 m.
    switch, total = yaw_bang_bang(vehicle.values["mass"] + vehicle.values["added_mass.surge"], 8.52, 87.69, 10.0,
                                  angle=2.0)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["schedule"]["final_time"] == pytest.approx(total, rel=1e-4)
    arcs = [a for a in load_schedule(tmp_path / "out" / "schedule.yaml").arcs if a.duration > 1e-3]
    assert arcs[0].duration == pytest.approx(switch, rel=1e-3)


def test_a_pure_motion_that_needs_a_hold_no_thruster_gives_is_one_line(tmp_path, capsys):
    document = yaml.safe_load(BLUEROV.read_text())
    document["thrusters"] = {"geometry": [{"position": [0, 0, 0], "direction": [1, 0, 0]}],
                             "limits": {"forward": [10], "reverse": [10], "assumption": "test"}}
    document["buoyancy_force"] = 60.0  # 5 N heavy: only a vertical thruster could hold the depth
    (tmp_path / "heavy.yaml").write_text(yaml.safe_dump(document))
    problem = tmp_path / "surge.yaml"
    problem.write_text("kind: problem\nname: sinking\nvehicle: heavy.yaml\nfinal: {x: 2}\npure: surge\n"
                       "controls: {type: thrusters}\ntranscription: {intervals: 20}\n")
    assert main(["solve", str(problem), "--out", str(tmp_path / "out"), "--no-figures", "--serial"]) == 1
    assert capsys.readouterr().err.splitlines()[-1] == (
        "odin-ocp solve: error: problem 'sinking': pure surge: no thruster of vehicle BlueROV 2016 acts on F3, "
        "which must hold -4.952 N (the net buoyancy) to keep the other degrees of freedom at rest")


# ------------------------------------------------------------------ 1-DOF yaw reference
def yaw_bang_bang(inertia, linear, quadratic, moment, angle=math.pi):
    """(switch time, final time) of the rest-to-rest bang-bang turn by ``angle`` of
    I r' = +-moment - linear r - quadratic r|r|: a root search on the switch time."""
    def rate(t, y, sign):
        return [y[1], (sign * moment - linear * y[1] - quadratic * y[1] * abs(y[1])) / inertia]

    def stopped(t, y, sign):
        return y[1]
    stopped.terminal, stopped.direction = True, -1

    def overshoot(t1):
        push = solve_ivp(rate, [0, t1], [0, 0], args=(1,), rtol=1e-12, atol=1e-12).y[:, -1]
        brake = solve_ivp(rate, [0, 20], push, args=(-1,), events=stopped, rtol=1e-12, atol=1e-12)
        return brake.y_events[0][0][0] - angle, t1 + brake.t_events[0][0]

    t1 = brentq(lambda t: overshoot(t)[0], 1e-3, 20, xtol=1e-13)
    return t1, overshoot(t1)[1]


# Pure yaw without surge needs f3 = -f4: the reverse limit bounds both (notes' ly3 = ly4).
YAW_MOMENT = (LY3 + LY4) * 40.078


@pytest.fixture(scope="module")
def yaw_solution(tmp_path_factory):
    out = tmp_path_factory.mktemp("yaw") / "solve"
    assert main(["solve", str(YAW), "--out", str(out), "--serial"]) == 0
    return out


def test_pure_yaw_solve_matches_the_1dof_bang_bang(yaw_solution):
    t1, total = yaw_bang_bang(1.1250, 1.0280, 1.0249, YAW_MOMENT)
    report = json.loads((yaw_solution / "report.json").read_text())
    assert report["schedule"]["final_time"] == pytest.approx(total, rel=1e-5)
    schedule = load_schedule(yaw_solution / "schedule.yaml")
    long_arcs = [a for a in schedule.arcs if a.duration > 1e-3]
    assert long_arcs[0].duration == pytest.approx(t1, rel=1e-5)
    np.testing.assert_allclose(long_arcs[0].thrusts[2:4], [40.078, -40.078], atol=1e-5)
    assert (yaw_solution / "thrusts.png").is_file()


# ------------------------------------------------------------------ every command, six thrusters
def test_simulate_cli_flies_the_schedule_as_the_bluerov(yaw_solution, tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", str(yaw_solution / "schedule.yaml"), "--out", str(out), "--no-figures"]) == 0
    assert "vehicle BlueROV 2016" in capsys.readouterr().out
    final = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)[-1]
    assert final[6] == pytest.approx(180.0, abs=0.01)       # psi, deg
    assert final[12] == pytest.approx(0.0, abs=0.01)        # r, deg/s


def test_export_cli_writes_thrust_and_pwm_columns_1_to_6(yaw_solution, tmp_path):
    out = tmp_path / "exp"
    assert main(["export", str(yaw_solution / "schedule.yaml"), "--out", str(out)]) == 0
    text = (out / "export.csv").read_text()
    header = next(line for line in text.splitlines() if line.startswith("arc,"))
    assert header.split(",")[9:] == [*thrust_names(6), *(f"pwm_{i}" for i in range(1, 7))]
    rows = np.array([line.split(",") for line in text.splitlines() if line[:1].isdigit()], float)
    first = rows[0]
    # Thruster 3 at +40.078 N and 4 at -40.078 N (see test_pwm_of_a_thrust_on_the_side_of_its_sign).
    assert first[15 + 3 - 1] == pytest.approx(1500 + 400 * (0.85 + 0.025 * 0.8004 / 1.8682), abs=1e-3)
    assert first[15 + 4 - 1] == pytest.approx(1500 + 400 * (-0.95 - 0.025 * 0.0443 / 0.0451), abs=1e-3)


def test_export_cli_refuses_a_voltage_for_curves_that_state_none(yaw_solution, tmp_path, capsys):
    assert main(["export", str(yaw_solution / "schedule.yaml"), "--voltage", "12", "--out", str(tmp_path / "e")]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "single measured curves at no stated supply voltage: export without --voltage" in err
    assert not (tmp_path / "e").exists()


def test_sensitivity_cli_matches_the_1dof_derivative(tmp_path, capsys):
    assert main(["sensitivity", str(YAW), "--local", "--json", "--out", str(tmp_path / "s")]) == 0
    report = json.loads(capsys.readouterr().out)
    step = 1e-4
    derivative = (yaw_bang_bang(1.125, 1.028 + step, 1.0249, YAW_MOMENT)[1]
                  - yaw_bang_bang(1.125, 1.028 - step, 1.0249, YAW_MOMENT)[1]) / (2 * step)
    quadratic = (yaw_bang_bang(1.125, 1.028, 1.0249 + step, YAW_MOMENT)[1]
                 - yaw_bang_bang(1.125, 1.028, 1.0249 - step, YAW_MOMENT)[1]) / (2 * step)
    assert report["schedule"]["d_final_time"]["drag.linear.yaw"] == pytest.approx(derivative, rel=1e-3)
    assert report["schedule"]["d_final_time"]["drag.quadratic.yaw"] == pytest.approx(quadratic, rel=1e-3)
    assert report["d_final_time"]["drag.linear.roll"] == pytest.approx(0.0, abs=1e-9)


def test_calibrate_cli_matches_the_1dof_drag_factor(yaw_solution, tmp_path, capsys):
    schedule = load_schedule(yaw_solution / "schedule.yaml")
    assert main(["calibrate", str(yaw_solution / "schedule.yaml"), "--vehicle", str(BLUEROV),
                 "--param", "drag.yaw", "--target", "psi=170", "--json", "--no-figures"]) == 0
    report = json.loads(capsys.readouterr().out)
    moments = [(LY3 * a.thrusts[2] - LY4 * a.thrusts[3], a.duration) for a in schedule.arcs]

    def final_psi(factor):
        y = np.zeros(2)
        for moment, duration in moments:
            y = solve_ivp(lambda t, s: [s[1], (moment - factor * (1.028 * s[1] + 1.0249 * s[1] * abs(s[1]))) / 1.125],
                          [0, duration], y, rtol=1e-12, atol=1e-12).y[:, -1]
        return math.degrees(y[0])

    factor = brentq(lambda k: final_psi(k) - 170.0, 0.5, 3.0, xtol=1e-12)
    assert report["parameters"]["drag.yaw"] == pytest.approx(factor, rel=1e-5)


def test_export_library_of_six_thrusters_names_arc_and_thruster_beyond_the_curve(bluerov):
    schedule = Schedule.from_thrusts([1.0], [[0, 0, 0, 0, 0, 49.96]], name="over")
    with pytest.raises(ScheduleError, match=r"arc 1: thruster 6 asked for 49.960 N, beyond its forward limit"):
        export_schedule(schedule, bluerov)
