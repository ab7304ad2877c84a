"""odin-ocp import (docs/spec.md section 13): logs the tests write, read into run files.

Every number checked here follows from how the fixture was written (tests/log_fixtures.py):
stamps, held commands, unit conversions, the telemetry clock.
"""

from __future__ import annotations

import csv
import math
import os
import sys

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import LogFileError
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.runs.logs import import_log, load_map
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS
from .log_fixtures import (DELAY_MS, MS, POOL_MAP, T0, pool_bag, pool_messages, pool_tlog, typestores,
                           write_ros2_bag, write_rostopic_csv)

pytest.importorskip("rosbags")
pytest.importorskip("pymavlink")


def parse(path):
    """The metadata and the columns (strings, '' for a blank cell) of a run file, by the csv module."""
    lines = path.read_text().splitlines()
    metadata = {}
    while lines[0].startswith("#"):
        key, _, value = lines.pop(0)[1:].partition(":")
        metadata[key.strip()] = value.strip()
    rows = list(csv.reader(lines))
    header = rows[0]
    return metadata, {name: [row[j] for row in rows[1:]] for j, name in enumerate(header)}


@pytest.fixture
def map_file(tmp_path):
    path = tmp_path / "pool_map.yaml"
    path.write_text(POOL_MAP)
    return path


def test_ros1_bag_commands_are_held_and_measurements_keep_their_own_times(tmp_path, map_file):
    bag = pool_bag(tmp_path / "pool.bag")
    out = tmp_path / "run"
    # --end past the log: the measurements after the last command (1050 ms) stay in.
    assert main(["import", str(bag), "--map", str(map_file), "--end", "100", "--out", str(out)]) == 0
    metadata, columns = parse(out / "run.csv")
    assert list(columns) == ["t", "z", "phi", "p", "pwm_1", "pwm_2", "pwm_3", "pwm_4", "pwm_5", "pwm_6",
                             "depth_pressure"]
    t = np.array(columns["t"], float)
    # t = 0 at the first command (50 ms into the log); the 5 states and the pressure sample before it go.
    assert t[0] == 0.0 and metadata["dropped"].startswith("6 rows of measurements before the first command")
    # Rows: states every 10 ms from 50 ms to 1490 ms (145), pressures at 125, 225, ... 1425 ms (14, none on
    # a state's time); the commands at 550 and 1050 ms fall on states' times.
    assert len(t) == 145 + 14
    absolute = t + 0.050
    state = np.array([c != "" for c in columns["phi"]])
    np.testing.assert_allclose(absolute[state], 0.05 + 0.01 * np.arange(145), atol=1e-12)
    # phi = 0.1 t rad in degrees, p = 0.2 rad/s in deg/s, z = 1 + t / 10 m: only on the states' rows.
    phi = np.array([float(c) for c in columns["phi"] if c])
    np.testing.assert_allclose(phi, np.degrees(0.1 * absolute[state]), rtol=1e-9)
    np.testing.assert_allclose([float(c) for c in columns["p"] if c], math.degrees(0.2), rtol=1e-9)
    np.testing.assert_allclose([float(c) for c in columns["z"] if c], 1 + absolute[state] / 10, rtol=1e-9)
    # The pressure rows hold only the pressure depth: 9810 (1 + k/10) Pa / (1000 * 9.81) = 1 + k/10 m.
    pressure = np.array([c != "" for c in columns["depth_pressure"]])
    assert not np.any(pressure & state)
    np.testing.assert_allclose([float(c) for c in columns["depth_pressure"] if c], 1 + 0.1 * np.arange(1, 15),
                               rtol=1e-6)
    # Commands on every row, held from their message to the next: 1500 + 100 k + i.
    pwm_3 = np.array(columns["pwm_3"], float)
    expected = 1503 + 100 * ((absolute >= 0.55 - 1e-9).astype(int) + (absolute >= 1.05 - 1e-9).astype(int))
    np.testing.assert_array_equal(pwm_3, expected)
    assert metadata["source_log"] == "pool.bag" and metadata["source_format"] == "ROS 1 bag"
    assert metadata["time_source"] == "bag receive time (Unix time)"
    assert metadata["start_time"] == "1700000000.050000 s Unix time (2023-11-14T22:13:20.050000Z)"
    assert metadata["map"].startswith("pool_map.yaml (sha256 ")
    import hashlib

    assert metadata["source_sha256"] == hashlib.sha256(bag.read_bytes()).hexdigest()
    assert metadata["source.pwm_1"] == "/thrusters data[0] (no unit: taken as us), held between messages"


def test_without_end_the_run_ends_at_the_last_command(tmp_path, map_file):
    """After the last command message the log does not say what the thrusters did: the run stops there."""
    bag = pool_bag(tmp_path / "pool.bag")
    out = tmp_path / "run"
    assert main(["import", str(bag), "--map", str(map_file), "--out", str(out)]) == 0
    metadata, columns = parse(out / "run.csv")
    t = np.array(columns["t"], float)
    # Commands at 50, 550 and 1050 ms: t runs from 0 to 1.000 s; states every 10 ms (101 of them)
    # and the pressures at 125 .. 1025 ms (10) in between.
    assert t[-1] == pytest.approx(1.0, abs=1e-12) and len(t) == 101 + 10
    assert "(the last command)" in metadata["window"]


def test_cli_lists_each_channel_with_its_samples_and_rate(tmp_path, map_file, capsys):
    bag = pool_bag(tmp_path / "pool.bag")
    assert main(["import", str(bag), "--map", str(map_file), "--end", "100", "--out", str(tmp_path / "run")]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()[1:] if line.startswith("  ")}
    assert lines["phi"].split()[1:4] == ["145", "samples", "100.00"]
    assert lines["depth_pressure"].split()[1:4] == ["14", "samples", "10.00"]
    # The three command messages, 500 ms apart: 2 Hz, held.
    assert lines["pwm_6"].split()[1:4] == ["3", "samples", "2.00"] and "command, held" in lines["pwm_6"]


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bags_read_as_the_ros1_bag(tmp_path, map_file, storage):
    _, ros2 = typestores()
    bag = write_ros2_bag(tmp_path / "pool2", pool_messages(ros2), storage=storage)
    run = import_log([bag], map_file)
    reference = import_log([pool_bag(tmp_path / "pool.bag")], map_file)
    assert run.metadata["source_format"] == "ROS 2 bag"
    np.testing.assert_array_equal(run.time, reference.time)
    for column in reference.columns:
        np.testing.assert_array_equal(run.columns[column], reference.columns[column])
    # The database or the MCAP file alone (without metadata.yaml) reads too.
    single = next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
    np.testing.assert_array_equal(import_log([single], map_file).columns["phi"], reference.columns["phi"])


def test_ros2_bag_without_message_definitions_reads_with_the_standard_ones(tmp_path, map_file):
    import sqlite3

    _, ros2 = typestores()
    bag = write_ros2_bag(tmp_path / "old", pool_messages(ros2))
    # Recorders before ROS 2 Iron stored no definitions in the bag.
    with sqlite3.connect(next(bag.glob("*.db3"))) as database:
        database.execute("DELETE FROM message_definitions")
    run = import_log([bag], map_file)
    np.testing.assert_allclose(run.columns["pwm_6"][[0, -1]], [1506, 1706])


def test_multiarray_with_a_labelled_layout_reads_its_data(tmp_path):
    ros1, _ = typestores()
    types = ros1.types
    layout = types["std_msgs/msg/MultiArrayLayout"](
        dim=[types["std_msgs/msg/MultiArrayDimension"](label="thruster", size=6, stride=6)], data_offset=0)
    thrusters = [(T0 + k * 100 * MS, types["std_msgs/msg/UInt16MultiArray"](
        layout=layout, data=np.arange(1501, 1507, dtype=np.uint16) + k)) for k in range(4)]
    topics = {"/thrusters": ("std_msgs/msg/UInt16MultiArray", thrusters),
              "/state": pool_messages(ros1)["/state"]}
    from .log_fixtures import write_ros1_bag

    bag = write_ros1_bag(tmp_path / "labelled.bag", topics)
    (tmp_path / "m.yaml").write_text("columns:\n  pwm_1: {topic: /thrusters, field: data, index: 0}\n"
                                     "  pwm_2: {topic: /thrusters, field: data, index: 5}\n"
                                     "  phi: {topic: /state, field: data, index: 0, unit: rad}\n")
    run = import_log([bag], tmp_path / "m.yaml")
    at = [np.flatnonzero(np.isclose(run.time, 0.1 * k))[0] for k in range(4)]
    np.testing.assert_array_equal(run.columns["pwm_1"][at], [1501, 1502, 1503, 1504])
    np.testing.assert_array_equal(run.columns["pwm_2"][at], [1506, 1507, 1508, 1509])


def test_window_counts_from_the_log_start_and_holds_the_earlier_command(tmp_path, map_file):
    bag = pool_bag(tmp_path / "pool.bag")
    run = import_log([bag], map_file, start=0.6, end=1.2)
    # The log starts at T0: the window is T0 + 0.6 s .. T0 + 1.2 s; the command of 550 ms holds at its start.
    assert run.time[0] == 0.0 and run.time[-1] == pytest.approx(0.6, abs=1e-12)
    assert run.columns["pwm_1"][0] == 1601 and run.columns["pwm_1"][-1] == 1701
    assert run.metadata["start_time"].startswith("1700000000.600000 s Unix time")
    assert "dropped" not in run.metadata
    assert run.metadata["window"].startswith("0.600000 s (the window's start, t = 0) to 1.200000 s of the log")


def test_output_reads_back_with_read_run_where_it_has_thrust_columns(tmp_path):
    ros1, _ = typestores()
    topics = pool_messages(ros1)
    layout = ros1.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    topics["/thrust"] = ("std_msgs/msg/Float64MultiArray", [
        (T0 + 50 * MS, ros1.types["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.arange(1.0, 9.0)))])
    from .log_fixtures import write_ros1_bag

    bag = write_ros1_bag(tmp_path / "thrust.bag", topics)
    entries = "".join(f"  thrust_{i}: {{topic: /thrust, field: data, index: {i - 1}, unit: N}}\n" for i in range(1, 9))
    (tmp_path / "m.yaml").write_text("columns:\n" + entries
                                     + "  psi: {topic: /state, field: data, index: 0, unit: rad}\n"
                                     + "  z: {topic: /pressure, field: data, unit: Pa, rho: 1000, g: 9.81}\n")
    # One command message: held to --end (without it the import refuses: docs/import.md).
    assert main(["import", str(bag), "--map", str(tmp_path / "m.yaml"), "--end", "1.49", "--out",
                 str(tmp_path / "r")]) == 0
    run = read_run(tmp_path / "r" / "run.csv")
    assert run.name == "r"
    np.testing.assert_array_equal(run.thrusts[0], np.arange(1.0, 9.0))
    # psi in the file is degrees, the run holds radians again: 0.1 t rad.
    rows = ~np.isnan(run.measured["psi"])
    np.testing.assert_allclose(run.measured["psi"][rows], 0.1 * (run.time[rows] + 0.05), rtol=1e-9)
    # z only at the pressure's 14 times, blank (NaN) on the 145 state rows.
    assert np.count_nonzero(~np.isnan(run.measured["z"])) == 14


def test_rostopic_csv_files_read_as_the_bag(tmp_path, map_file):
    states = [T0 + k * 10 * MS for k in range(150)]
    write_rostopic_csv(tmp_path / "state.csv", states,
                       {f"data{j}": [0.1 * k * 0.01 if j == 0 else 0.2 if j == 3 else 1 + k * 0.001 if j == 9 else 0.0
                                     for k in range(150)] for j in range(10)})
    write_rostopic_csv(tmp_path / "thrusters.csv", [T0 + (50 + 500 * k) * MS for k in range(3)],
                       {f"data{j}": [1500 + 100 * k + j + 1 for k in range(3)] for j in range(6)})
    # The bag's pressure is a Float32: rostopic prints the float32 value.
    write_rostopic_csv(tmp_path / "pressure.csv", [T0 + (25 + 100 * k) * MS for k in range(15)],
                       {"data": [float(np.float32(9810.0 * (1 + 0.1 * k))) for k in range(15)]})
    run = import_log([tmp_path / "state.csv", tmp_path / "thrusters.csv", tmp_path / "pressure.csv"], map_file)
    reference = import_log([pool_bag(tmp_path / "pool.bag")], map_file)
    assert run.metadata["source_format"] == "rostopic echo -p CSV file"
    assert run.metadata["source_log"] == "state.csv, thrusters.csv, pressure.csv"
    np.testing.assert_array_equal(run.time, reference.time)
    for column in reference.columns:
        np.testing.assert_allclose(run.columns[column], reference.columns[column], rtol=1e-12)


def test_telemetry_log_uses_the_vehicle_clock_and_only_the_autopilot(tmp_path):
    tlog = pool_tlog(tmp_path / "pool.tlog")
    run = import_log([tlog], end=1000)
    assert run.metadata["map"] == "builtin-ardusub"
    assert run.metadata["mavlink_source"] == "system 1, component 1 (the autopilot's heartbeat)"
    assert run.metadata["thrusters"].startswith("6, motors 1 on output 1,")
    assert [c for c in run.columns if c.startswith("pwm")] == [f"pwm_{i}" for i in range(1, 7)]
    # t = 0 at the first SERVO_OUTPUT_RAW: vehicle time 100.002 s (its time_usec).
    assert run.metadata["start_time"] == "100.002000 s since the vehicle booted"
    phi = ~np.isnan(run.columns["phi"])
    # ATTITUDE at its time_boot_ms (100 ms apart, whatever its receive delay); the camera's 9 rad never.
    np.testing.assert_allclose(run.time[phi], 0.1 * np.arange(1, 30) - 0.002, atol=1e-9)
    np.testing.assert_allclose(run.columns["phi"][phi], np.degrees(0.01 * np.arange(1, 30)), rtol=1e-6)
    np.testing.assert_allclose(run.columns["p"][phi], math.degrees(0.05), rtol=1e-6)
    # SYS_STATUS has no vehicle time: its receive time less the smallest delay (DELAY_MS): the 7 ms it
    # came late stay. 65535 mV (not measured) is no sample.
    volts = ~np.isnan(run.columns["voltage"])
    np.testing.assert_allclose(run.time[volts], [0.5 + 0.001 + 0.007, 1.5 + 0.008], atol=1e-9)
    np.testing.assert_allclose(run.columns["voltage"][volts], [15.0, 15.001], rtol=1e-12)
    assert DELAY_MS == 20
    # Servo i of message j: 1500 + 10 j + i, held over the 500 ms to the next.
    assert run.columns["pwm_2"][0] == 1502 and run.columns["pwm_2"][-1] == 1552


def test_telemetry_mavlink2_frames_and_the_thruster_count_of_the_vehicle(tmp_path, capsys):
    tlog = pool_tlog(tmp_path / "pool.tlog", version=2, motors=8)
    run = import_log([tlog])
    assert [c for c in run.columns if c.startswith("pwm")] == [f"pwm_{i}" for i in range(1, 9)]
    heavy = load_vehicle(PROBLEMS / "bluerov2_heavy.yaml")
    assert import_log([tlog], vehicle=heavy).metadata["vehicle"] == "BlueROV2 Heavy"
    six = pool_tlog(tmp_path / "six.tlog", motors=6)
    with pytest.raises(LogFileError, match=r"six\.tlog: the vehicle has 8 thrusters but the log's SERVOn_FUNCTION "
                                        r"parameters assign motors 1\.\.6 only"):
        import_log([six], vehicle=heavy)


def test_without_parameters_the_leading_outputs_with_a_pulse_are_the_thrusters(tmp_path):
    run = import_log([pool_tlog(tmp_path / "bare.tlog", parameters=False)])
    # All eight fixture outputs carry a pulse; the ninth is 0 in every message.
    assert [c for c in run.columns if c.startswith("pwm")] == [f"pwm_{i}" for i in range(1, 9)]
    assert "leading outputs that carry a pulse" in run.metadata["thrusters"]


def test_map_units_scale_offset_and_where(tmp_path):
    (tmp_path / "m.yaml").write_text(
        "columns:\n"
        "  pwm_1: {message: SERVO_OUTPUT_RAW, field: servo1_raw, where: {port: 0}}\n"
        "  theta: {message: ATTITUDE, field: roll, unit: rad, scale: 2, offset: 1}\n"
        "  voltage: {message: SYS_STATUS, field: voltage_battery, unit: mV, missing: 65535}\n")
    run = import_log([pool_tlog(tmp_path / "pool.tlog")], tmp_path / "m.yaml", end=1000)
    theta = run.columns["theta"][~np.isnan(run.columns["theta"])]
    np.testing.assert_allclose(theta, 2 * np.degrees(0.01 * np.arange(1, 30)) + 1, rtol=1e-6)
    assert load_map(tmp_path / "m.yaml").columns["theta"].describe() == "ATTITUDE roll (rad -> deg, x 2, +1)"


def test_shipped_bluerov_2016_map_is_what_the_notes_describe():
    logmap = load_map(PROBLEMS / "bluerov_2016_map.yaml")
    assert [logmap.columns[f"pwm_{i}"].index for i in range(1, 7)] == list(range(6))
    assert {c: (m.source, m.index, m.unit) for c, m in logmap.columns.items() if m.source == "/sensor_fusion/states"} \
        == {"phi": ("/sensor_fusion/states", 0, "rad"), "theta": ("/sensor_fusion/states", 1, "rad"),
            "psi": ("/sensor_fusion/states", 2, "rad"), "p": ("/sensor_fusion/states", 3, "rad/s"),
            "q": ("/sensor_fusion/states", 4, "rad/s"), "r": ("/sensor_fusion/states", 5, "rad/s"),
            "z": ("/sensor_fusion/states", 9, "m")}
    # 1 m of water at the thesis's g is 9820 Pa of gauge pressure.
    assert logmap.columns["depth_pressure"].convert(np.array([9820.0]))[0] == pytest.approx(1.0, rel=1e-12)


def test_a_large_log_shows_progress_and_gives_the_same_numbers(tmp_path, map_file, monkeypatch):
    import tqdm

    from odin_ocp.validation.runs.logs import sources

    bag = pool_bag(tmp_path / "pool.bag")
    plain = import_log([bag], map_file)
    bars = []

    class Recorder(tqdm.tqdm):
        def __init__(self, *args, **kwargs):
            bars.append(dict(kwargs, on_stderr=os.path.sameopenfile(kwargs["file"].fileno(), sys.stderr.fileno())))
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(sources, "PROGRESS_MESSAGES", 100)
    monkeypatch.setattr(tqdm, "tqdm", Recorder)
    shown = import_log([bag], map_file)
    # The three mapped topics hold 150 + 3 + 15 messages.
    assert [(b["total"], b["desc"]) for b in bars] == [(168, "reading pool.bag")]
    # On stderr: a copy of its descriptor, which the silencing of the log libraries leaves alone.
    assert bars[0]["on_stderr"] and bars[0]["file"].closed  # closed with the bar
    for column in plain.columns:
        np.testing.assert_array_equal(shown.columns[column], plain.columns[column])
    assert import_log([bag], map_file, progress=False) and len(bars) == 1


def test_a_measurement_without_samples_is_left_out_and_said_so(tmp_path, capsys):
    (tmp_path / "m.yaml").write_text(
        "columns:\n"
        "  pwm_1: {message: SERVO_OUTPUT_RAW, field: servo1_raw}\n"
        "  phi: {message: ATTITUDE, field: roll, unit: rad}\n"
        "  theta: {message: ATTITUDE, field: pitch, unit: rad, where: {time_boot_ms: 1}}\n")
    tlog = pool_tlog(tmp_path / "pool.tlog")
    assert main(["import", str(tlog), "--map", str(tmp_path / "m.yaml"), "--out", str(tmp_path / "r")]) == 0
    assert "note: left out: theta: no sample in the window" in capsys.readouterr().out
    metadata, columns = parse(tmp_path / "r" / "run.csv")
    assert "theta" not in columns and metadata["left_out"] == "theta: no sample in the window"


def test_sensor_msgs_with_nested_fields_in_a_ros2_bag(tmp_path):
    _, ros2 = typestores()
    types = ros2.types

    def header(stamp):
        return types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=stamp // 10 ** 9,
                                                                                       nanosec=stamp % 10 ** 9),
                                            frame_id="base_link")

    vector = types["geometry_msgs/msg/Vector3"]
    imu = [(T0 + k * 20 * MS, types["sensor_msgs/msg/Imu"](
        header=header(T0 + k * 20 * MS), orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9), angular_velocity=vector(x=0.01 * k, y=0.0, z=-0.5),
        angular_velocity_covariance=np.zeros(9), linear_acceleration=vector(x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.zeros(9))) for k in range(50)]
    pressure = [(T0 + k * 100 * MS, types["sensor_msgs/msg/FluidPressure"](
        header=header(T0 + k * 100 * MS), fluid_pressure=101325.0 + 10_000.0 * k, variance=0.0)) for k in range(10)]
    thrust = ros2.types["std_msgs/msg/Float64MultiArray"](
        layout=types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0), data=np.array([2.0, -2.0]))
    bag = write_ros2_bag(tmp_path / "sensors", {
        "/imu": ("sensor_msgs/msg/Imu", imu), "/depth": ("sensor_msgs/msg/FluidPressure", pressure),
        "/thrust": ("std_msgs/msg/Float64MultiArray", [(T0, thrust)])})
    (tmp_path / "m.yaml").write_text(
        "columns:\n"
        "  thrust_1: {topic: /thrust, field: data, index: 0}\n"
        "  thrust_2: {topic: /thrust, field: data, index: 1}\n"
        "  p: {topic: /imu, field: angular_velocity.x, unit: rad/s}\n"
        "  r: {topic: /imu, field: angular_velocity.z, unit: rad/s}\n"
        "  z: {topic: /depth, field: fluid_pressure, unit: Pa, rho: 1025, g: 9.81, surface_pressure: 101325}\n")
    run = import_log([bag], tmp_path / "m.yaml", end=1.0)
    p = ~np.isnan(run.columns["p"])
    np.testing.assert_allclose(run.columns["p"][p], np.degrees(0.01 * np.arange(50)), rtol=1e-12)
    np.testing.assert_allclose(run.columns["r"][p], np.degrees(-0.5), rtol=1e-12)
    depth = run.columns["z"][~np.isnan(run.columns["z"])]
    np.testing.assert_allclose(depth, 10_000.0 * np.arange(10) / (1025 * 9.81), rtol=1e-12)
    assert run.columns["thrust_2"][-1] == -2.0
