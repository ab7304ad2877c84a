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


def _switch_times(start, duration, thrusts):
    """Times where the rows' thrusts change, read off the rows alone."""
    change = np.flatnonzero(np.any(np.abs(np.diff(thrusts, axis=0)) > 1e-12, axis=1))
    return start[change + 1]


def test_per_tick_export_moves_each_switch_to_the_nearest_tick():
    table = export_schedule(SURGE, VEHICLE, rate=10)
    assert table.kind == "tick" and len(table.start) == 180
    assert table.duration.sum() == pytest.approx(SURGE.total_duration)
    # The switch at 15.030366 s lands on the tick at 15.0 s (not 15.1 s, a whole tick late).
    assert table.wrench[149, 0] == pytest.approx(15) and table.wrench[150, 0] == pytest.approx(-15)
    switches = _switch_times(table.start, table.duration, table.thrusts)
    assert switches == pytest.approx([15.0])
    # The reported offset is the switch's real move, measured on the rows written.
    assert table.max_boundary_offset == pytest.approx(abs(switches[0] - 15.030366), abs=1e-9)
    assert table.max_boundary_offset == pytest.approx(0.030366, abs=1e-6)
    assert "tick,start,duration,F1" in table.to_csv()


@pytest.mark.parametrize("rate", [3.0, 7.0, 10.0, 13.7])
def test_reported_offset_is_the_largest_real_move_and_at_most_half_a_tick(rate):
    durations = [1.23, 0.91, 2.047, 0.66, 1.5]
    thrusts = [[k, -k, k, -k, 1, 1, 1, 1] for k in range(1, 6)]
    schedule = Schedule.from_thrusts(durations, thrusts, name="steps")
    table = export_schedule(schedule, VEHICLE, rate=rate)
    boundaries = np.cumsum(durations)[:-1]
    switches = _switch_times(table.start, table.duration, table.thrusts)
    assert len(switches) == len(boundaries)
    moves = np.abs(switches - boundaries)
    assert table.max_boundary_offset == pytest.approx(moves.max(), abs=1e-12)
    assert table.max_boundary_offset <= 0.5 / rate + 1e-12
    assert table.dropped_arcs == []


def test_an_arc_shorter_than_half_a_tick_is_reported_dropped(tmp_path, capsys):
    from odin_ocp.cli import main

    short = Schedule.from_thrusts([1.0, 0.05, 1.0], [[1] * 8, [3] * 8, [0] * 8], name="blip")
    table = export_schedule(short, VEHICLE, rate=10)
    assert table.dropped_arcs == [(2, pytest.approx(0.05))]
    assert not np.any(table.thrusts == 3)
    assert "# dropped_arcs: 2 (0.05 s)" in table.to_csv()
    source = tmp_path / "blip.yaml"
    short.save(source)
    assert main(["export", str(source), "--rate", "10", "--out", str(tmp_path / "blip")]) == 0
    assert "warning: arc 2 (0.05 s) is shorter than half a tick at 10 Hz" in capsys.readouterr().err
    # At 100 Hz the arc is kept, and its switches move by at most half a tick.
    fine = export_schedule(short, VEHICLE, rate=100)
    assert fine.dropped_arcs == [] and np.sum(np.all(fine.thrusts == 3, axis=1)) == 5


@pytest.mark.parametrize("rate, match", [(0, "positive number of Hz"), (float("nan"), "positive number"),
                                         (1e9, "at most 1,000,000")], ids=["zero", "nan", "huge"])
def test_refuses_a_bad_rate(rate, match):
    with pytest.raises(ScheduleError, match=match):
        export_schedule(SURGE, VEHICLE, rate=rate)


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
