"""Vehicle files, schedules, allocation and the thruster model: good and bad input."""

import numpy as np
import pytest
import yaml

from odin_ocp.common.errors import ScheduleError, ThrusterTableError, VehicleFileError
from odin_ocp.model.schedule import Schedule, load_schedule
from odin_ocp.model.thrusters import (allocation_matrix, allocation_pseudoinverse, thrust_to_volts,
                                thrusts_to_wrench, volts_to_thrust, wrench_to_thrusts)
from odin_ocp.model.vehicle import default_vehicle_path, load_vehicle

from .conftest import PROBLEMS, wrench


def test_shipped_vehicle_holds_table_1(vehicle):
    v = vehicle.values
    assert v["mass"] == 126.55 and v["buoyancy_force"] == 1248.0
    assert v["drag.linear.heave"] == 31.1602 and v["drag.quadratic.pitch"] == 34.4235
    assert v["cb_offset.z"] == -0.01
    assert vehicle.hold_force == pytest.approx(6.5445, abs=1e-9)
    assert (PROBLEMS / "odin.yaml").read_text() == default_vehicle_path().read_text()


def test_limits_make_the_seed_experiments_feasible(vehicle):
    heave = wrench_to_thrusts(vehicle, wrench(F3=30))
    surge = wrench_to_thrusts(vehicle, wrench(F1=15, F3=6.5445))
    for thrusts in (heave, surge):
        assert np.all(thrusts <= vehicle.thrust_forward) and np.all(thrusts >= -vehicle.thrust_reverse)


def test_allocation_is_minimum_norm_and_exact(vehicle):
    b, a = allocation_matrix(vehicle), allocation_pseudoinverse(vehicle)
    np.testing.assert_allclose(b @ a, np.eye(6), atol=1e-12)
    target = np.array([3.0, -2.0, 10.0, 0.4, -0.3, 0.8])
    thrusts = wrench_to_thrusts(vehicle, target)
    np.testing.assert_allclose(thrusts_to_wrench(vehicle, thrusts), target, atol=1e-12)
    # Adding any null-space direction only makes the thrust vector longer.
    null = np.linalg.svd(b)[2][-2:]
    for direction in null:
        assert np.linalg.norm(thrusts + 0.1 * direction) > np.linalg.norm(thrusts)


def test_thruster_model_round_trip_and_table_bounds(vehicle):
    thrust = np.linspace(-9.9, 11.9, 8)
    np.testing.assert_allclose(volts_to_thrust(vehicle, thrust_to_volts(vehicle, thrust)), thrust, atol=1e-12)
    assert volts_to_thrust(vehicle, np.full(8, 2.0))[0] == pytest.approx(3.2)
    with pytest.raises(ThrusterTableError, match=r"thruster 3: 13 N is outside its table"):
        thrust_to_volts(vehicle, np.array([0, 0, 13.0, 0, 0, 0, 0, 0]))
    with pytest.raises(ThrusterTableError, match=r"thruster 1: 7 V is outside"):
        volts_to_thrust(vehicle, np.array([7.0, 0, 0, 0, 0, 0, 0, 0]))


def _write_vehicle(tmp_path, edit):
    document = yaml.safe_load(default_vehicle_path().read_text())
    edit(document)
    path = tmp_path / "bad_vehicle.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


BAD_VEHICLES = [
    ("missing_mass", lambda d: d.pop("mass"), r"bad_vehicle.yaml: field 'mass' is missing"),
    ("text_drag", lambda d: d["drag"]["linear"].update(surge="a lot"),
     r"field 'drag.linear.surge' must be a finite number, got 'a lot'"),
    ("negative_inertia", lambda d: d["inertia"].update(yaw=-1),
     r"field 'inertia.yaw' must be positive"),
    ("short_limits", lambda d: d["thrusters"]["limits"].update(forward=[12] * 7),
     r"field 'thrusters.limits.forward' needs 8 entries, got 7"),
    ("bad_configuration", lambda d: d["thrusters"].update(configuration=[[1, 2], [3, 4]]),
     r"field 'thrusters.configuration' must be a 6 x n \(rows F1 F2 F3 tau1 tau2 tau3\) matrix"),
    ("two_configurations", lambda d: d["thrusters"].update(tcm_vertical=[[1, 2], [3, 4]]),
     r"field 'thrusters' needs exactly one of 'configuration'"),
    ("unknown_effect", lambda d: d.update(effects={"magic": {"k": 1}}),
     r"field 'effects.magic' is not a known effect"),
    ("unknown_effect_param", lambda d: d.update(effects={"current": {"speed": 1}}),
     r"field 'effects.current.speed' is not a parameter of current"),
    ("table_not_monotone", lambda d: d["thrusters"]["model"]["tables"].__setitem__(2, dict(
        d["thrusters"]["model"]["tables"][2], thrust=[-10, -7.6, -5.1, -2.7, -0.8, -0.1, 0, 0.1, 0.9, 3.2, 6.2, 5, 12])),
     r"field 'thrusters.model.tables\[3\]' must be strictly increasing"),
]


@pytest.mark.parametrize("edit, message", [b[1:] for b in BAD_VEHICLES], ids=[b[0] for b in BAD_VEHICLES])
def test_bad_vehicle_file_names_file_and_field(tmp_path, edit, message):
    with pytest.raises(VehicleFileError, match=message):
        load_vehicle(_write_vehicle(tmp_path, edit))


def test_vehicle_file_that_is_not_yaml(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("mass: [126.55\n")
    with pytest.raises(VehicleFileError, match=r"broken.yaml: not valid YAML at line"):
        load_vehicle(path)


def test_vehicle_with_effects_round_trips(tmp_path, vehicle):
    fitted = vehicle.with_effects({"current": {"cx": 0.02, "cy": -0.01}}, fitted={"stderr": {"current.cx": 0.001}})
    path = fitted.save(tmp_path / "fitted.yaml")
    again = load_vehicle(path)
    assert again.effects == {"current": {"cx": 0.02, "cy": -0.01}}
    assert again.parameter_vector()[list(again.parameter_names).index("thruster_delay.d")] == 0.0
    np.testing.assert_allclose(again.parameter_vector(), fitted.parameter_vector())
    assert yaml.safe_load(path.read_text())["fitted"]["stderr"]["current.cx"] == 0.001


def test_schedule_yaml_and_csv_round_trip(tmp_path, vehicle):
    schedule = load_schedule(PROBLEMS / "rectangle_adhoc.yaml")
    for suffix in ("yaml", "csv"):
        again = load_schedule(schedule.save(tmp_path / f"s.{suffix}"))
        np.testing.assert_array_equal(again.durations, schedule.durations)
        np.testing.assert_allclose(again.wrenches(vehicle), schedule.wrenches(vehicle))
    thrust_schedule = schedule.as_thrusts(vehicle)
    again = load_schedule(thrust_schedule.save(tmp_path / "t.csv"))
    np.testing.assert_allclose(again.thrusts(vehicle), schedule.thrusts(vehicle), atol=1e-12)


BAD_SCHEDULES = [
    ("negative_duration", "arcs:\n  - {duration: -2, wrench: {F1: 1}}\n",
     r"arc 1: field 'duration' must not be negative, got -2"),
    ("both_commands", "arcs:\n  - {duration: 2, wrench: {F1: 1}, thrusts: [0,0,0,0,0,0,0,0]}\n",
     r"arc 1: needs exactly one of 'wrench' or 'thrusts'"),
    ("unknown_component", "arcs:\n  - {duration: 1}\n  - {duration: 2, wrench: {F4: 1}}\n",
     r"arc 1: needs exactly one|arc 2: field 'wrench.F4'"),
    ("uneven_thrusts", "arcs:\n  - {duration: 2, thrusts: [0,0,0,0,0,0,0,0]}\n  - {duration: 1, thrusts: [0,0,0,0,0,0,0]}\n",
     r"arc 2: field 'thrusts' lists 7 numbers, an earlier arc 8"),
    ("empty_thrusts", "arcs:\n  - {duration: 2, thrusts: []}\n",
     r"arc 1: field 'thrusts' must list one number per thruster"),
    ("text_duration", "arcs:\n  - {duration: soon, wrench: {F1: 1}}\n",
     r"arc 1: field 'duration' must be a finite number, got 'soon'"),
    ("no_arcs", "name: empty\n", r"a schedule file needs an 'arcs' list"),
]


@pytest.mark.parametrize("text, message", [b[1:] for b in BAD_SCHEDULES], ids=[b[0] for b in BAD_SCHEDULES])
def test_bad_schedule_file(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScheduleError, match=message):
        load_schedule(path)


def test_seven_thrusts_refused_on_an_eight_thruster_vehicle(tmp_path, vehicle):
    path = tmp_path / "seven.yaml"
    path.write_text("arcs:\n  - {duration: 2, thrusts: [0,0,0,0,0,0,0]}\n")
    schedule = load_schedule(path)
    with pytest.raises(ScheduleError, match=r"gives 7 thrusts per arc; vehicle ODIN has 8 thrusters"):
        schedule.check_limits(vehicle)


def test_schedule_csv_with_text_cell(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("arc,start,duration,F1,F2,F3,tau1,tau2,tau3\n1,0,5,ten,0,0,0,0,0\n")
    with pytest.raises(ScheduleError, match=r"bad.csv: line 2, column 'F1': not a finite number \('ten'\)"):
        load_schedule(path)


def test_thrust_beyond_limits_names_arc_and_thruster(vehicle):
    schedule = Schedule.from_wrenches([5, 5], [wrench(F3=30), wrench(F3=45)], name="dive")
    with pytest.raises(ScheduleError, match=r"schedule 'dive': arc 2: thruster 5 asked for -11.250 N, "
                                            r"beyond its reverse limit of -10 N"):
        schedule.check_limits(vehicle)
