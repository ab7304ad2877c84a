"""Export of schedules: per-arc and per-tick tables, refusals, round trip through the thrusters."""

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.common.errors import ScheduleError, ThrusterTableError
from odin_ocp.design.export import export_schedule, read_export
from odin_ocp.model.schedule import Schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.model.thrusters import volts_to_thrust
from odin_ocp.model.vehicle import load_vehicle

VEHICLE = load_vehicle()
# The switching-time schedule of surge_pure_4m (docs/spec.md section 4 optimum).
SURGE = Schedule.from_wrenches([15.030366, 2.927447], [[15, 0, 6.5445, 0, 0, 0], [-15, 0, 6.5445, 0, 0, 0]],
                               name="surge_schedule")
MIXED = Schedule.from_thrusts([3.0, 2.5, 4.0], [[-5, 5, 5, -5, -3, -1, -1, -3],
                                                [4, 0.3, -2, 7, -1.6, -1.6, -1.6, -1.6],
                                                [0, 0, 0, 0, 2, -4, 2, -4]], name="mixed")


@pytest.mark.parametrize("schedule", [SURGE, MIXED], ids=["surge-wrench", "mixed-thrusts"])
@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_round_trip_through_the_thruster_model(schedule, fmt, tmp_path):
    path = export_schedule(schedule, VEHICLE).save(tmp_path / f"export.{fmt}")
    back = read_export(path)
    thrusts = volts_to_thrust(VEHICLE, back["volts"])           # what the vehicle will deliver
    assert thrusts == pytest.approx(back["thrusts"], abs=1e-9)
    replay = Schedule.from_thrusts(back["duration"], thrusts, name="replay")
    model = OdinModel(VEHICLE)
    original = simulate(model, schedule, dt=0.05)
    replayed = simulate(model, replay, dt=0.05)
    assert np.max(np.abs(original.states[:, :3] - replayed.states[:, :3])) < 1e-3
    assert np.max(np.abs(original.final_state[:3] - replayed.final_state[:3])) < 1e-3
    assert back["start"] == pytest.approx(schedule.start_times)


def test_per_tick_export_holds_the_command():
    table = export_schedule(SURGE, VEHICLE, rate=10)
    assert table.kind == "tick" and len(table.start) == 180
    assert table.duration.sum() == pytest.approx(SURGE.total_duration)
    assert table.wrench[150, 0] == pytest.approx(15) and table.wrench[151, 0] == pytest.approx(-15)
    assert table.max_boundary_offset == pytest.approx(0.030366, abs=1e-6)
    assert "tick,start,duration,F1" in table.to_csv()


def test_refuses_a_thruster_beyond_its_limit():
    too_much = Schedule.from_thrusts([1, 1], [[0] * 8, [0, 0, 13, 0, 0, 0, 0, 0]], name="hot")
    with pytest.raises(ScheduleError, match=r"schedule 'hot': arc 2: thruster 3 asked for 13.000 N, beyond its forward"):
        export_schedule(too_much, VEHICLE)


def test_refuses_a_thrust_outside_the_table():
    import dataclasses

    from odin_ocp.model.vehicle import ThrusterTable

    short = ThrusterTable(np.array([-2.0, 0.0, 2.0]), np.array([-3.0, 0.0, 3.2]))
    vehicle = dataclasses.replace(VEHICLE, thruster_tables=(VEHICLE.thruster_tables[0],) * 6
                                  + (short, VEHICLE.thruster_tables[0]))
    schedule = Schedule.from_thrusts([1, 1], [[0] * 8, [0, 0, 0, 0, 0, 0, 5, 0]], name="deep")
    with pytest.raises(ThrusterTableError, match=r"schedule 'deep': arc 2: thruster 7: 5 N is outside its table"):
        export_schedule(schedule, vehicle)


def test_export_command(tmp_path, capsys):
    from odin_ocp.cli import main

    source = tmp_path / "surge.yaml"
    SURGE.save(source)
    assert main(["export", str(source), "--format", "json", "--rate", "5", "--out", str(tmp_path / "x")]) == 0
    assert read_export(tmp_path / "x" / "export.json")["thrusts"].shape == (90, 8)
    hot = tmp_path / "hot.yaml"
    Schedule.from_wrenches([1], [[60, 0, 0, 0, 0, 0]], name="hot").save(hot)
    assert main(["export", str(hot), "--out", str(tmp_path / "hot")]) == 1
    assert "arc 1: thruster 1" in capsys.readouterr().err
    assert not (tmp_path / "hot").exists()
