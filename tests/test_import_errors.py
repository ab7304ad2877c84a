"""odin-ocp import refuses every log it cannot make a run of: one line naming the log and the
topic or message, exit 1, and no output directory."""

from __future__ import annotations

import shutil
import struct
import sys

import numpy as np
import pytest

from odin_ocp.cli import main

from .log_fixtures import (MS, POOL_MAP, T0, mavlink, pool_bag, pool_messages, pool_tlog, typestores,
                           write_ros1_bag, write_rostopic_csv, write_tlog)

pytest.importorskip("rosbags")
pytest.importorskip("pymavlink")


@pytest.fixture
def map_file(tmp_path):
    path = tmp_path / "pool_map.yaml"
    path.write_text(POOL_MAP)
    return path


def refused(capsys, tmp_path, *args) -> str:
    """Run ``odin-ocp import ARGS --out DIR``: it must fail in one line and write nothing."""
    out = tmp_path / "out" / "run"
    code = main(["import", *map(str, args), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 1, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("odin-ocp import: error: "), err
    assert not (tmp_path / "out").exists()
    return err[len("odin-ocp import: error: "):]


# ---------------------------------------------------------------------- unreadable files
def test_truncated_ros1_bag(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag")
    bag.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    assert refused(capsys, tmp_path, bag, "--map", map_file).startswith(
        f"{bag}: cannot read the ROS 1 bag, truncated or damaged (")


def test_truncated_tlog_and_allow_truncated(tmp_path, capsys):
    tlog = pool_tlog(tmp_path / "pool.tlog")
    size = tlog.stat().st_size
    tlog.write_bytes(tlog.read_bytes()[:-5])
    message = refused(capsys, tmp_path, tlog)
    assert message.startswith(f"{tlog}: truncated: the last frame (at byte ")
    assert message.endswith("bytes (--allow-truncated imports the complete ones)")
    # The frame is cut 5 bytes short of its end.
    present, whole = (int(n) for n in message.split("stops after ")[1].split(" bytes")[0].split(" of its "))
    assert whole - present == 5 and size - whole == int(message.split("at byte ")[1].split(")")[0])
    assert main(["import", str(tlog), "--allow-truncated", "--out", str(tmp_path / "kept")]) == 0
    assert "# truncated: the last frame" in (tmp_path / "kept" / "run.csv").read_text()


def test_truncated_rostopic_csv(tmp_path, capsys, map_file):
    path = write_rostopic_csv(tmp_path / "state.csv", [T0, T0 + MS], {"data0": [1.0, 2.0], "data1": [3.0, 4.0]})
    path.write_text(path.read_text()[:-5])
    assert refused(capsys, tmp_path, path, "--map", map_file) == \
        f"{path}: truncated: the last line holds 2 of the header's 3 cells"


def test_truncated_dataflash_log(tmp_path, capsys, shared_data):
    source = shared_data / "ardusub-logs" / "small.BIN"
    cut = tmp_path / "cut.BIN"
    cut.write_bytes(source.read_bytes()[:150_001])
    message = refused(capsys, tmp_path, cut)
    assert message.startswith(f"{cut}: truncated: the last record (") and "stops after" in message
    assert main(["import", str(cut), "--allow-truncated", "--out", str(tmp_path / "kept")]) == 0


@pytest.mark.parametrize("name, content, expected", [
    pytest.param("x.bag", "tlog", "not a ROS bag (looks like a telemetry log)", id="tlog-as-bag"),
    pytest.param("x.BIN", "bag", "not a dataflash log (looks like a ROS 1 bag)", id="bag-as-BIN"),
    pytest.param("x.tlog", "csv", "not a telemetry log (looks like a rostopic echo -p CSV file)", id="csv-as-tlog"),
    pytest.param("x.csv", "bag", "not a rostopic echo -p CSV file (looks like a ROS 1 bag)", id="bag-as-csv"),
    pytest.param("x.bag", "text", "not a ROS bag (its content matches none of the formats read: ", id="text-as-bag"),
    pytest.param("x.log", "text", "not a log odin-ocp import reads (its content matches none", id="unknown"),
])
def test_another_format_under_a_logs_extension(tmp_path, capsys, map_file, name, content, expected):
    if content == "tlog":
        source = pool_tlog(tmp_path / "source.tlog")
    elif content == "bag":
        source = pool_bag(tmp_path / "source.bag")
    elif content == "csv":
        source = write_rostopic_csv(tmp_path / "source.csv", [T0], {"data": [1.0]})
    else:
        source = tmp_path / "notes.txt"
        source.write_text("pool run 3, ok\n")
    log = tmp_path / name
    shutil.copyfile(source, log)
    assert refused(capsys, tmp_path, log, "--map", map_file).startswith(f"{log}: {expected}")


@pytest.mark.parametrize("name", ["empty.bag", "empty.BIN", "empty.tlog", "empty.csv", "empty"])
def test_an_empty_file(tmp_path, capsys, name):
    log = tmp_path / name
    log.write_bytes(b"")
    assert refused(capsys, tmp_path, log) == f"{log}: empty file (0 bytes), not a log"


def test_a_folder_that_is_no_ros2_bag_and_a_missing_log(tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    assert refused(capsys, tmp_path, tmp_path / "folder") == f"{tmp_path / 'folder'}: a folder without " \
                                                           "metadata.yaml, not a ROS 2 bag"
    assert refused(capsys, tmp_path, tmp_path / "nowhere.bag") == f"{tmp_path / 'nowhere.bag'}: no such file or folder"


def test_a_damaged_tlog_names_the_byte(tmp_path, capsys):
    tlog = pool_tlog(tmp_path / "pool.tlog")
    data = bytearray(tlog.read_bytes())
    first = 8 + data[9] + 8  # the second stamp: after the first frame (MAVLink 1: 8 + payload bytes)
    data[first + 8] = 0x00
    tlog.write_bytes(bytes(data))
    assert refused(capsys, tmp_path, tlog) == (f"{tlog}: damaged telemetry log: no MAVLink frame starts at byte "
                                               f"{first + 8} (byte 0x00)")


# ---------------------------------------------------------------------- logs the map does not fit
def test_a_missing_topic_names_the_topics_the_bag_has(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag")
    map_file.write_text(POOL_MAP.replace("/pressure", "/water_pressure"))
    assert refused(capsys, tmp_path, bag, "--map", map_file) == (
        f"{bag}: no topic /water_pressure in the log; it holds /state (150), /pressure (15), /thrusters (3)")


def test_a_missing_message_in_a_tlog(tmp_path, capsys):
    tlog = pool_tlog(tmp_path / "pool.tlog")
    (tmp_path / "m.yaml").write_text("columns:\n  pwm_1: {message: RC_CHANNELS, field: chan1_raw}\n"
                                     "  phi: {message: ATTITUDE, field: roll, unit: rad}\n")
    message = refused(capsys, tmp_path, tlog, "--map", tmp_path / "m.yaml")
    assert message.startswith(f"{tlog}: no message RC_CHANNELS in the log; it holds ATTITUDE (30), ")


def test_no_command_samples(tmp_path, capsys, map_file):
    ros1, _ = typestores()
    bag = write_ros1_bag(tmp_path / "quiet.bag", pool_messages(ros1, commands=False))
    assert refused(capsys, tmp_path, bag, "--map", map_file) == \
        f"{bag}: /thrusters: no command samples (the map takes pwm_1 from it)"


def test_no_command_samples_in_the_window(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag")
    assert refused(capsys, tmp_path, bag, "--map", map_file, "--end", "0.03") == (
        f"{bag}: /thrusters: no command samples in the window 0.000-0.030 s (the first is at 0.050 s of the log)")


def test_time_running_backwards_in_a_tlog(tmp_path, capsys):
    # The vehicle rebooted after 20 attitude samples (4 servo messages): its clock starts again.
    boots = [100_000 + 100 * k for k in range(20)] + [500 + 100 * k for k in range(10)]
    tlog = pool_tlog(tmp_path / "reboot.tlog", boot_times=boots)
    assert refused(capsys, tmp_path, tlog).startswith(
        f"{tlog}: SERVO_OUTPUT_RAW: time runs backwards at message 5, ")


def test_time_running_backwards_in_a_rostopic_csv(tmp_path, capsys):
    states = write_rostopic_csv(tmp_path / "state.csv", [T0, T0 + 20 * MS, T0 + 10 * MS, T0 + 30 * MS],
                                {"data0": [0.0] * 4})
    thrusters = write_rostopic_csv(tmp_path / "thrusters.csv", [T0], {"data0": [1500]})
    (tmp_path / "m.yaml").write_text("columns:\n  pwm_1: {topic: /thrusters, field: data, index: 0}\n"
                                     "  phi: {topic: /state, field: data, index: 0, unit: rad}\n")
    assert refused(capsys, tmp_path, states, thrusters, "--map", tmp_path / "m.yaml") == (
        f"{states}: /state: time runs backwards at message 3, 0.010000 s of the log after 0.020000 s "
        "(a reboot, or a clock reset?)")


def test_duplicated_stamps(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag", duplicate_at=40)
    assert refused(capsys, tmp_path, bag, "--map", map_file) == (
        f"{bag}: /state: messages 41 and 42 share the stamp 0.400000 s of the log (1 duplicated stamp)")


def test_nan_values(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag", nan_at=30)
    assert refused(capsys, tmp_path, bag, "--map", map_file) == (
        f"{bag}: /state: data[0] is nan at 0.300000 s of the log (1 such sample): not a measurement")


def test_an_array_shorter_than_the_maps_index(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag", states_length=6)
    assert refused(capsys, tmp_path, bag, "--map", map_file) == (
        f"{bag}: /state: data holds 6 values at 0.000000 s of the log, shorter than the map's index 9")


def test_a_bag_needs_a_map_and_a_map_must_fit_the_vehicle(tmp_path, capsys, map_file):
    from .conftest import PROBLEMS

    bag = pool_bag(tmp_path / "pool.bag")
    assert refused(capsys, tmp_path, bag) == (
        f"{bag}: a ROS 1 bag needs --map MAP.yaml naming each run column's topic (the built-in map is for "
        "ArduSub logs); see docs/import.md")
    assert refused(capsys, tmp_path, bag, "--map", map_file, "--vehicle", PROBLEMS / "odin.yaml") == (
        f"{map_file}: field 'columns': gives pwm_1..pwm_6, but vehicle ODIN has 8 thrusters")


def test_a_window_beyond_the_log(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag")
    assert refused(capsys, tmp_path, bag, "--map", map_file, "--start", "5") == \
        f"{bag}: --start 5 s is at or beyond the log's end (1.490 s)"
    assert refused(capsys, tmp_path, bag, "--map", map_file, "--start", "1", "--end", "0.5") == \
        f"{bag}: --end 0.5 s is not after --start 1 s"


# ---------------------------------------------------------------------- malformed maps
@pytest.mark.parametrize("text, expected", [
    pytest.param("columns: [unclosed\n", "not valid YAML at line 2", id="yaml"),
    pytest.param("- a\n", "a log map is a mapping with 'columns' (docs/import.md)", id="not-a-mapping"),
    pytest.param("colums: {}\n", "unknown field 'colums' (expected kind, name, description, topics, columns)", id="top-key"),
    pytest.param("kind: vehicle\ncolumns: {}\n", "field 'kind' is 'vehicle', a log map has kind: log_map", id="kind"),
    pytest.param("columns: {}\n", "field 'columns' must map run columns to their sources", id="no-columns"),
    pytest.param("columns:\n  phi: {topic: /s, field: data, idx: 0}\n",
                 "columns.phi: unknown key 'idx' (expected topic, message, field, index, unit,", id="column-key"),
    pytest.param("columns:\n  phi: {field: data}\n", "columns.phi: give its source as topic (a bag or CSV) or "
                 "message (a MAVLink log), one of them", id="no-source"),
    pytest.param("columns:\n  phi: {topic: /s, field: 3}\n", "columns.phi.field: must be a field name", id="field"),
    pytest.param("columns:\n  phi: {topic: /s, field: data, index: -1}\n",
                 "columns.phi.index: must be a whole number >= 0, got -1", id="index"),
    pytest.param("columns:\n  phi: {topic: /s, field: data, unit: furlong}\n",
                 "columns.phi.unit: unknown unit 'furlong' (known: ", id="unit"),
    pytest.param("columns:\n  phi: {topic: /s, field: data, unit: m/s}\n",
                 "columns.phi.unit: 'm/s' is not a unit of phi, which is in deg", id="unit-of-another-quantity"),
    pytest.param("columns:\n  z: {topic: /s, field: data, unit: Pa, rho: 1000}\n",
                 "columns.z.g: a pressure in Pa needs rho (kg/m^3) and g (m/s^2) above zero", id="pressure"),
    pytest.param("columns:\n  z: {topic: /s, field: data, scale: big}\n",
                 "columns.z.scale: must be a finite number, got 'big'", id="scale"),
    pytest.param("columns:\n  t: {topic: /s, field: data}\n", "columns.t: t is the run's time", id="t"),
    pytest.param("columns:\n  pwm_1: {topic: /c, field: data, index: 0}\n  pwm_3: {topic: /c, field: data, index: 2}\n"
                 "  phi: {topic: /s, field: data, index: 0, unit: rad}\n",
                 "field 'columns': pwm_2 is missing (the map gives pwm_1..pwm_3 but not all of them)", id="gap"),
    pytest.param("columns:\n  phi: {topic: /s, field: data, index: 0, unit: rad}\n", "field 'columns': no input column",
                 id="no-input"),
    pytest.param("columns:\n  pwm_1: {topic: /c, field: data, index: 0}\n", "field 'columns': no measured column",
                 id="no-measurement"),
])
def test_a_malformed_map_names_the_field(tmp_path, capsys, text, expected):
    bag = pool_bag(tmp_path / "pool.bag")
    bad = tmp_path / "bad_map.yaml"
    bad.write_text(text)
    assert refused(capsys, tmp_path, bag, "--map", bad).startswith(f"{bad}: {expected}")


# ---------------------------------------------------------------------- the optional libraries
@pytest.mark.parametrize("module, log, package", [
    pytest.param("rosbags.highlevel", "bag", "rosbags", id="rosbags"),
    pytest.param("pymavlink.dialects.v20.ardupilotmega", "tlog", "pymavlink", id="pymavlink"),
])
def test_a_missing_log_library_names_the_extra(tmp_path, capsys, monkeypatch, map_file, module, log, package):
    path = pool_bag(tmp_path / "pool.bag") if log == "bag" else pool_tlog(tmp_path / "pool.tlog")
    monkeypatch.setitem(sys.modules, module, None)  # import now raises ImportError, as when not installed
    kind = "a ROS 1 bag" if log == "bag" else "a telemetry log"
    assert refused(capsys, tmp_path, path, "--map", map_file) == (
        f'{path}: reading {kind} needs the {package} package, which is not installed: pip install "odin_ocp[logs]"')


def test_stamps_of_a_tlog_fixture_are_big_endian_microseconds(tmp_path):
    """The fixture writes tlogs as ground stations do (8-byte big-endian µs before each frame)."""
    dialect, packer = mavlink()
    tlog = write_tlog(tmp_path / "one.tlog", [(1_700_000_000_123_456, dialect.MAVLink_heartbeat_message(
        12, 3, 0, 0, 4, 3).pack(packer))])
    assert struct.unpack(">Q", tlog.read_bytes()[:8])[0] == 1_700_000_000_123_456
    assert np.uint8(tlog.read_bytes()[8]) in (0xFE, 0xFD)


def test_an_out_directory_holding_a_users_file_is_refused_before_reading(tmp_path, capsys, map_file):
    bag = pool_bag(tmp_path / "pool.bag")
    out = tmp_path / "r"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    assert main(["import", str(bag), "--map", str(map_file), "--out", str(out)]) == 1
    assert capsys.readouterr().err.strip() == (f"odin-ocp import: error: {out}: holds 'notes.txt', which this command "
                                               "does not write; give a new or empty directory (nothing was changed)")
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    # A directory holding only an earlier import is replaced.
    (out / "notes.txt").unlink()
    assert main(["import", str(bag), "--map", str(map_file), "--out", str(out)]) == 0
    first = (out / "run.csv").read_text()
    assert main(["import", str(bag), "--map", str(map_file), "--out", str(out), "--start", "1"]) == 0
    assert (out / "run.csv").read_text() != first and sorted(p.name for p in out.iterdir()) == ["run.csv"]
