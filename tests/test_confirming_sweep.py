"""The confirming sweep of issue 27 (about 500 inputs of the kinds its items name): each input here
was imported or compared silently wrong, or refused with a misleading message, before its fix."""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.api import import_log as api_import_log
from odin_ocp.common.errors import LogFileError, MapFileError
from odin_ocp.validation.runs.logs import import_log

from .conftest import PROBLEMS
from .log_fixtures import COMMANDS, MS, STATES, T0, write_rostopic_csv

pytest.importorskip("rosbags")

CSV_MAP = """columns:
  pwm_1: {topic: /thrusters, field: data, index: 0, unit: us}
  p: {topic: /state, field: data, index: 3, unit: rad/s}
  z: {topic: /state, field: data, index: 9, unit: m}
"""


def csv_files(tmp_path, map_text: str = CSV_MAP):
    """A state CSV with data0..data9 (element j = j + 0.001 k at message k) and a thruster CSV."""
    write_rostopic_csv(tmp_path / "state.csv", STATES, {f"data{j}": [j + 0.001 * k for k in range(150)]
                                                        for j in range(10)})
    write_rostopic_csv(tmp_path / "thrusters.csv", COMMANDS, {"data0": [1500 + k for k in range(3)]})
    (tmp_path / "m.yaml").write_text(map_text)
    return [tmp_path / "state.csv", tmp_path / "thrusters.csv"], tmp_path / "m.yaml"


# ---------------------------------------------------------------- a header naming one column twice
def test_a_rostopic_header_naming_a_column_twice_is_refused(tmp_path):
    files, map_path = csv_files(tmp_path)
    text = files[0].read_text()
    files[0].write_text(text.replace("field.data7", "field.data3", 1))
    # Before: p read one of the two columns (element 7's values as p) without a word.
    with pytest.raises(LogFileError, match=r"state\.csv: the header names field\.data3 twice \(columns 5, 9\): "
                                           r"which one holds the field is not known"):
        import_log(files, map_path)


# ---------------------------------------------------------------- a file cut in its last number
def test_a_rostopic_file_whose_last_line_has_no_line_end_is_refused(tmp_path):
    files, map_path = csv_files(tmp_path)
    text = files[0].read_text()
    files[0].write_text(text[:-4])  # the last row keeps all its cells, its last number cut ('9.149' -> '9.')
    with pytest.raises(LogFileError, match=r"state\.csv: truncated: the last line has no line end, so its last "
                                           r"cell '9\.' may be cut"):
        import_log(files, map_path)
    files[0].write_text(text)  # whole, with its line end: read
    assert np.nanmax(import_log(files, map_path, end=1.4).columns["z"]) == pytest.approx(9.14)


# ---------------------------------------------------------------- rate-timed messages out of order
def test_a_rate_timed_topic_whose_receive_times_run_backwards_is_refused(tmp_path):
    stamps = [T0 + k * 20 * MS for k in range(100)]
    stamps[40], stamps[41] = stamps[41], stamps[40]
    write_rostopic_csv(tmp_path / "wrench.csv", stamps, {f"{a}.{b}": [float(k) for k in range(100)]
                                                         for a in ("force", "torque") for b in "xyz"})
    write_rostopic_csv(tmp_path / "state.csv", STATES, {"z": [1.0 + 0.001 * k for k in range(150)]})
    columns = "".join(f"  {c}: {{topic: wrench, field: {f}, unit: {u}}}\n" for c, f, u in (
        ("F1", "force.x", "N"), ("F2", "force.y", "N"), ("F3", "force.z", "N"),
        ("tau1", "torque.x", "N m"), ("tau2", "torque.y", "N m"), ("tau3", "torque.z", "N m")))
    (tmp_path / "m.yaml").write_text("topics:\n  wrench: {rate: 50}\ncolumns:\n" + columns
                                     + "  z: {topic: state, field: z, unit: m}\n")
    # Before: the grid numbered the messages in the file's order and gave message 42 the tick of 41.
    with pytest.raises(LogFileError, match=r"wrench\.csv: wrench: receive time runs backwards at message 42, "
                                           r"0\.800000 s of the log after 0\.820000 s"):
        import_log([tmp_path / "wrench.csv", tmp_path / "state.csv"], tmp_path / "m.yaml")


# ---------------------------------------------------------------- a commanding wrench needs all six
def test_a_map_commanding_by_a_wrench_without_its_torques_is_refused(tmp_path):
    (tmp_path / "m.yaml").write_text("columns:\n  F1: {topic: w, field: force.x, unit: N}\n"
                                     "  F2: {topic: w, field: force.y, unit: N}\n"
                                     "  F3: {topic: w, field: force.z, unit: N}\n"
                                     "  z: {topic: s, field: z, unit: m}\n")
    # Before: the run was written '# command: wrench' with F1..F3 only, its torques taken as 0.
    from odin_ocp.validation.runs.logs.maps import load_map

    with pytest.raises(MapFileError, match=r"m\.yaml: field 'columns': tau1 is missing \(the map's only input is "
                                           r"the wrench, which then commands the run: give all of F1\.\.tau3"):
        load_map(tmp_path / "m.yaml")


# ---------------------------------------------------------------- errors name the log, not a temporary file
def test_a_value_beyond_any_float_in_the_runs_unit_names_the_log(tmp_path):
    files, map_path = csv_files(tmp_path)
    text = files[0].read_text().splitlines()
    cells = text[60].split(",")
    cells[4] = "-2.8e307"  # data3 (p, rad/s): finite, but -inf deg/s
    text[60] = ",".join(cells)
    files[0].write_text("\n".join(text) + "\n")
    # Before: "/tmp/odin_ocp_import_.../out.csv: line 4227, column 3 ('p'): not a finite number ('-inf')".
    with pytest.raises(LogFileError, match=r"state\.csv: /state: data\[3\] is -2\.8e\+307 at 0\.590000 s of the "
                                           r"log, -inf as p \(1 such sample\): not a measurement"):
        api_import_log(files, map_path)


def test_a_run_check_the_imported_run_fails_names_the_log_and_the_time(tmp_path):
    # The map takes pwm_1 from a state element (0.001 k): no servo pulse width.
    files, map_path = csv_files(tmp_path, CSV_MAP.replace("topic: /thrusters, field: data, index: 0",
                                                          "topic: /state, field: data, index: 0"))
    with pytest.raises(LogFileError) as caught:
        api_import_log(files, map_path)
    message = str(caught.value)
    assert "odin_ocp_import_" not in message and "line " not in message
    assert message.startswith(f"{files[0]}, {files[1]}: the imported run fails the run-file checks")
    assert "pwm_1 at t = 0 s of the run: 0 us is not a servo pulse width (500..2500 us); check the map" in message


def test_the_real_tauv_runs_still_import(shared_data):
    """The rate-timed wrench of every Tartan AUV run arrives in order (the new check refuses none)."""
    base = shared_data / "tauv-2022"
    for k in (0, 4, 14):
        run = import_log([base / f"wrench_{k}.csv", base / f"navigation_state_{k}.csv"],
                         PROBLEMS / "tauv_2022_map.yaml")
        assert np.count_nonzero(~np.isnan(run.columns["F1"])) > 2000


def test_a_file_given_twice_is_said_to_be(tmp_path):
    files, map_path = csv_files(tmp_path)
    # Before: "a second file for topic /state/... (also state.csv)", a topic no file names.
    with pytest.raises(LogFileError, match=r"state\.csv: given twice: give each file once"):
        import_log([files[0], *files], map_path)


def test_radians_under_a_maps_deg_are_refused_where_the_angle_wraps(shared_data, tmp_path):
    """Another day's map of the 2016 BlueROV (03-21: degrees) on a 04-04 bag (radians)."""
    bag = shared_data / "bluerov-2016-days" / "test1_all_2016-04-04-15-23-32.bag"
    # Before: imported, every angle and rate 57 times too small (the sensor check agreed to 0.8 deg).
    with pytest.raises(LogFileError, match=r"test1_all_2016-04-04-15-23-32\.bag: /sensor_fusion/states: phi: wraps "
                                           r"from -3\.134 to \+3\.113 deg at 3\.023 s of the log \(72 times\) and never "
                                           r"leaves \+-3\.1416 deg, as an angle in rad does: the map reads it as deg"):
        import_log([bag], PROBLEMS / "bluerov_2016_map_0321.yaml")
    run = import_log([bag], PROBLEMS / "bluerov_2016_map_0404.yaml")  # its own map: radians
    assert np.nanmax(np.abs(run.columns["phi"])) == pytest.approx(180, abs=0.5)
