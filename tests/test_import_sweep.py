"""The import half of the second sweep (issue 27 items 1, 2, 7, 8, 9, 13, 14, 17, 18, 19, 21):
each input here was imported silently wrong, crashed or was misleading before its fix."""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import LogFileError, MapFileError, RunFileError
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.runs.logs import import_log
from odin_ocp.validation.runs.logs.maps import load_map
from odin_ocp.validation.runs.recorded_vehicle import run_vehicle
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS
from .log_fixtures import (COMMANDS, POOL_MAP, STATES, pool_bag, pool_tlog, typestores, write_ros1_bag,
                           write_rostopic_csv)

pytest.importorskip("rosbags")
pytest.importorskip("pymavlink")

CSV_MAP = """columns:
  pwm_1: {topic: /thrusters, field: data, index: 0, unit: us}
  p: {topic: /state, field: data, index: 3, unit: rad/s}
  q: {topic: /state, field: data, index: 4, unit: rad/s}
  z: {topic: /state, field: data, index: 9, unit: m}
"""


def csv_run(tmp_path, drop: str | None = None, map_text: str = CSV_MAP):
    """A state CSV with data0..data9 (element j = j + 0.001 k at message k), less ``drop``."""
    columns = {f"data{j}": [j + 0.001 * k for k in range(150)] for j in range(10)}
    columns.pop(drop, None)
    write_rostopic_csv(tmp_path / "state.csv", STATES, columns)
    write_rostopic_csv(tmp_path / "thrusters.csv", COMMANDS, {"data0": [1500 + k for k in range(3)]})
    (tmp_path / "m.yaml").write_text(map_text)
    return [tmp_path / "state.csv", tmp_path / "thrusters.csv"], tmp_path / "m.yaml"


def refused(capsys, *args) -> str:
    code = main(["import", *map(str, args)])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1, err
    return err


# ---------------------------------------------------------------- items 1 and 18: a missing array column
def test_a_missing_array_column_shifts_no_other_one(tmp_path):
    files, map_path = csv_run(tmp_path, drop="data2", map_text=CSV_MAP)
    run = import_log(files, map_path, end=1.4)
    q = run.columns["q"][~np.isnan(run.columns["q"])]
    # q is element 4 (4 + 0.001 k rad/s), not element 5 as the fifth column would have it.
    np.testing.assert_allclose(np.radians(q), 4 + 0.001 * np.arange(5, 141), rtol=1e-12)


def test_a_column_the_map_reads_is_named_when_missing(tmp_path):
    files, map_path = csv_run(tmp_path, drop="data3")
    with pytest.raises(LogFileError, match=r"state\.csv: /state: column field\.data3 missing \(the map reads "
                                           r"data\[3\]; the file has field\.data0\.\.field\.data2, "
                                           r"field\.data4\.\.field\.data9\)"):
        import_log(files, map_path)


# ---------------------------------------------------------------- item 2: a unit for angles and rates
def test_an_angle_or_rate_without_a_unit_is_refused_and_another_column_says_what_none_means(tmp_path):
    (tmp_path / "m.yaml").write_text("columns:\n  pwm_1: {topic: /t, field: data, index: 0}\n"
                                     "  r: {topic: /s, field: data, index: 5}\n")
    with pytest.raises(MapFileError, match=r"columns\.r\.unit: give the unit the log holds r in \(deg/s, rad/s"):
        load_map(tmp_path / "m.yaml")
    (tmp_path / "m.yaml").write_text("columns:\n  pwm_1: {topic: /t, field: data, index: 0}\n"
                                     "  z: {topic: /s, field: data, index: 9}\n")
    mapped = load_map(tmp_path / "m.yaml").columns
    assert mapped["z"].describe() == "/s data[9] (no unit: taken as m)"
    assert mapped["pwm_1"].describe() == "/t data[0] (no unit: taken as us)"


# ---------------------------------------------------------------- items 13 and 17: map numbers
def test_scale_zero_is_refused(tmp_path):
    (tmp_path / "m.yaml").write_text(CSV_MAP.replace("unit: m}", "unit: m, scale: 0}"))
    with pytest.raises(MapFileError, match=r"columns\.z\.scale: must not be 0 \(every sample of z would read 0\)"):
        load_map(tmp_path / "m.yaml")


def test_numbers_as_yaml_users_write_them(tmp_path):
    files, map_path = csv_run(tmp_path, map_text=CSV_MAP.replace("unit: m}", "unit: m, scale: 1e3, offset: -5e-1}"))
    run = import_log(files, map_path, end=1.4)
    z = run.columns["z"][~np.isnan(run.columns["z"])]
    np.testing.assert_allclose(z, 1e3 * (9 + 0.001 * np.arange(5, 141)) - 0.5, rtol=1e-12)
    (tmp_path / "p.yaml").write_text("columns:\n  pwm_1: {topic: /t, field: data, index: 0}\n"
                                     "  z: {topic: /p, field: data, unit: Pa, rho: 1e3, g: 9.81}\n")
    assert load_map(tmp_path / "p.yaml").columns["z"].rho == 1000.0


# ---------------------------------------------------------------- item 9: a column name is a CSV cell
def test_a_column_name_with_a_comma_is_refused(tmp_path):
    (tmp_path / "m.yaml").write_text(CSV_MAP + '  "depth,2": {topic: /state, field: data, index: 9, unit: m}\n')
    with pytest.raises(MapFileError, match=r"columns: 'depth,2' is not a run column name"):
        load_map(tmp_path / "m.yaml")


# ---------------------------------------------------------------- item 8: one command held for the run
def test_one_command_message_is_not_held_for_the_whole_run(tmp_path, capsys):
    ros1, _ = typestores()
    from .log_fixtures import pool_messages

    topics = pool_messages(ros1)
    msgtype, commands = topics["/thrusters"]
    topics["/thrusters"] = (msgtype, commands[:1])
    bag = write_ros1_bag(tmp_path / "one.bag", topics)
    (tmp_path / "m.yaml").write_text(POOL_MAP)
    err = refused(capsys, bag, "--map", tmp_path / "m.yaml", "--out", tmp_path / "r")
    assert "/thrusters: no command message after the one at 0.050 s of the log within the window" in err
    assert "give --end S to hold it to S" in err
    # --start after the last command of the normal bag: the same.
    normal = pool_bag(tmp_path / "pool.bag")
    err = refused(capsys, normal, "--map", tmp_path / "m.yaml", "--start", "1.2", "--out", tmp_path / "s")
    assert "no command message after the one at 1.050 s of the log" in err
    # With --end it is held, and the run says so.
    run = import_log([bag], tmp_path / "m.yaml", end=1.0)
    assert run.metadata["held"] == ("the last command of /thrusters (at 0.050 s of the log) is held for the last "
                                    "0.950 s, to --end: the log has no later command")


# ---------------------------------------------------------------- item 14: a sample no vehicle reaches
def test_a_flipped_depth_sample_is_left_out_and_named(tmp_path):
    ros1, _ = typestores()
    from .log_fixtures import multiarray, pool_messages

    topics = pool_messages(ros1)
    msgtype, states = topics["/state"]
    data = np.zeros(10)
    data[9] = 47.3
    states[70] = (states[70][0], multiarray(ros1, "Float64", data))
    bag = write_ros1_bag(tmp_path / "flip.bag", topics)
    (tmp_path / "m.yaml").write_text(POOL_MAP)
    run = import_log([bag], tmp_path / "m.yaml", end=1.4)
    z = run.columns["z"]
    assert np.nanmax(z) < 1.2 and np.count_nonzero(~np.isnan(z)) == 135  # 136 in the window, less the spike
    assert run.metadata["implausible"].startswith(
        "z: left out 1 sample the vehicle cannot have reached: 47.3 m at 0.700 s of the log (46.2 m from the "
        "samples beside it)")


# ---------------------------------------------------------------- item 7: more motors than thrusters
def test_an_ardusub_log_with_more_motors_than_the_vehicle_has_thrusters_is_refused(tmp_path):
    tlog = pool_tlog(tmp_path / "eight.tlog", motors=8)
    six = load_vehicle(PROBLEMS / "bluerov_2016.yaml")
    with pytest.raises(LogFileError, match=r"eight\.tlog: the log's SERVOn_FUNCTION parameters assign motors 1\.\.8 "
                                           r"but the vehicle has 6 thrusters: the run would drop motors 7\.\.8"):
        import_log([tlog], vehicle=six)


# ---------------------------------------------------------------- item 19: a damaged .BIN
def test_a_damaged_dataflash_log_is_one_line(tmp_path, capfd, shared_data):
    data = bytearray((shared_data / "ardusub-logs" / "small.BIN").read_bytes())
    for k in range(200_000, 200_400, 13):
        data[k] ^= 0xFF
    damaged = tmp_path / "damaged.BIN"
    damaged.write_bytes(bytes(data))
    code = main(["import", str(damaged), "--out", str(tmp_path / "r")])
    captured = capfd.readouterr()
    assert code == 1 and captured.out == ""
    assert captured.err.strip().splitlines() == [
        f"odin-ocp import: error: {damaged}: IMU: record 365 has TimeUS 18374686479951862113, no time since boot "
        "(a damaged record?)"]


def test_a_damaged_stretch_is_named_and_a_log_whose_records_stop_early_is_refused(tmp_path, capfd, shared_data):
    source = (shared_data / "ardusub-logs" / "small.BIN").read_bytes()
    # 100 bytes of zeros where records were: the reader skips them byte by byte, and the run says so.
    zeroed = tmp_path / "zeroed.BIN"
    zeroed.write_bytes(source[:200_017] + bytes(100) + source[200_117:])
    assert main(["import", str(zeroed), "--out", str(tmp_path / "z")]) == 0
    captured = capfd.readouterr()
    assert "bad header" not in captured.err + captured.out
    damaged = [line for line in (tmp_path / "z" / "run.csv").read_text().splitlines() if line.startswith("# damaged:")]
    assert damaged == ["# damaged: 122 bytes without a record header (bytes 200017..200138) skipped: the records "
                       "there are unreadable and left out"]
    # A record of an unknown type at byte 200017 (a flipped type byte): the reader stops there.
    stopped = tmp_path / "stopped.BIN"
    stopped.write_bytes(source[:200_019] + bytes([29]) + source[200_020:])
    assert main(["import", str(stopped), "--out", str(tmp_path / "s")]) == 1
    assert capfd.readouterr().err.strip().splitlines() == [
        f"odin-ocp import: error: {stopped}: damaged: the records stop at byte 200017 of 294039: the last 94022 bytes "
        "hold no record the reader can read (--allow-truncated imports the ones before)"]
    assert main(["import", str(stopped), "--allow-truncated", "--out", str(tmp_path / "t")]) == 0
    assert "# truncated: the records stop at byte 200017 of 294039" in (tmp_path / "t" / "run.csv").read_text()


# ---------------------------------------------------------------- item 21: vehicle names without case
def _recorded_as(tmp_path, vehicle: str):
    """An imported run whose file records ``# vehicle: VEHICLE``, read back."""
    files, map_path = csv_run(tmp_path)
    run = import_log(files, map_path, end=1.4)
    run.metadata["vehicle"] = vehicle
    path = tmp_path / vehicle.split()[0].lower() / "run.csv"
    run.write(path)
    return read_run(path)


def test_a_recorded_vehicle_name_matches_without_case_and_the_message_lists_the_shipped_ones(tmp_path):
    assert run_vehicle([_recorded_as(tmp_path, "odin")]).name == "ODIN"
    with pytest.raises(RunFileError, match=r"'Nautilus', which is not a shipped vehicle \(those are 'ODIN', .*"
                                           r"'BlueROV2 Heavy'.*\): give its file with --vehicle FILE"):
        run_vehicle([_recorded_as(tmp_path, "Nautilus")])


def test_a_run_imported_with_the_old_vehicle_line_still_finds_its_vehicle(tmp_path):
    # issue 25: import wrote "# vehicle: BlueROV 2016 (6 thrusters)", which no command accepted.
    assert run_vehicle([_recorded_as(tmp_path, "BlueROV2 Heavy (8 thrusters)")]).name == "BlueROV2 Heavy"
