"""Wrench-commanded runs with their own time sources (issue 26 items 1-2, docs/spec.md section 13):
the Tartan AUV logs (../shared/data/tauv-2022) with one map for every run, the navigation
messages' own stamps, the 50 Hz wrench re-timed onto its rate, and the test day's vehicle."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.common.errors import LogFileError, MapFileError, RunFileError
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.thrusters import allocation_matrix
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.runs.logs import import_log
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS
from .log_fixtures import MS, T0, write_rostopic_csv

MAP = PROBLEMS / "tauv_2022_map.yaml"
VEHICLE = PROBLEMS / "tauv_2022.yaml"
RUNS = (0, 2, 4, 6, 8, 10, 12, 14)


def files(root, n):
    return [root / "tauv-2022" / f"wrench_{n}.csv", root / "tauv-2022" / f"navigation_state_{n}.csv"]


def late(metadata) -> float:
    """The latest arrival after its tick, s, from the run's ``# time.wrench:`` line."""
    return float(metadata["time.wrench"].split(" after their ticks")[0].split(" to ")[-1].split()[0])


# ---------------------------------------------------------------------- the real logs
@pytest.mark.parametrize("n", RUNS)
def test_every_tauv_run_imports_with_the_one_map(n, shared_data, tmp_path):
    out = tmp_path / f"run_{n}"
    assert main(["import", *map(str, files(shared_data, n)), "--map", str(MAP), "--vehicle", str(VEHICLE),
                 "--out", str(out)]) == 0
    run = read_run(out / "run.csv")
    metadata = run.metadata
    assert metadata["command"] == "wrench" and metadata["vehicle"] == "TAUV Kingfisher 2022"
    assert run.commanded_by_wrench and run.plan is None and run.applied_input == "commanded wrench"
    assert 59 < run.time[-1] < 61.5
    # The 50 Hz timer's messages on a regular grid: the rows without a measurement are its ticks,
    # a whole number of periods apart (one, but where a navigation stamp falls between).
    rate = float(metadata["time.wrench"].split("a regular ")[1].split(" Hz")[0])
    assert abs(rate - 50) < 0.1
    only = np.all([np.isnan(run.measured[c]) for c in run.measured], axis=0)
    steps = np.diff(run.time[only]) * rate
    assert np.max(np.abs(steps - np.round(steps))) < 1e-3 and np.median(steps) == pytest.approx(1, abs=1e-3)
    assert 0.6 < late(metadata) < 1.4  # the bursts: up to 1.3 s late (issue 26)
    # The velocity only where the DVL gave a new one (about six times a second), the
    # estimator's pose at its own 8-16 Hz.
    rates = {c: np.count_nonzero(~np.isnan(run.measured[c])) / run.time[-1] for c in ("u", "x")}
    assert 5 < rates["u"] < 6.5 and 6 < rates["x"] < 17
    # The commanded wrench through the team's allocation (TAM.yaml) gives the wrench back.
    vehicle = load_vehicle(VEHICLE)
    np.testing.assert_allclose(run.applied_thrusts(vehicle) @ allocation_matrix(vehicle).T, run.wrench, atol=1e-9)


def test_the_bursts_reach_1_3_s_and_the_navigation_keeps_its_stamps(shared_data):
    worst = max(late(import_log(files(shared_data, n), MAP).metadata) for n in RUNS)
    assert 1.30 < worst < 1.34
    run = import_log(files(shared_data, 2), MAP)
    with open(files(shared_data, 2)[1]) as handle:
        rows = list(csv.DictReader(handle))
    stamps = np.array([int(r["field.header.stamp"]) for r in rows], np.int64)
    depth = np.array([float(r["field.position.z"]) for r in rows])
    t0 = float(run.metadata["start_time"].split()[0])
    inside = (stamps - t0 * 1e9) / 1e9
    z = ~np.isnan(run.columns["z"])
    keep = (inside >= -1e-6) & (inside <= run.time[-1] + 1e-6)
    # Each depth sample at its message's stamp (not its receive time, 0.02-1 s later).
    np.testing.assert_allclose(run.time[z], inside[keep], atol=2e-6)
    np.testing.assert_array_equal(run.columns["z"][z], depth[keep])
    assert "received 0.024 to 0.989 s after it" in run.metadata["time.navigation_state"]


def test_files_of_two_runs_are_refused(shared_data):
    wrench, _ = files(shared_data, 2)
    _, navigation = files(shared_data, 4)
    with pytest.raises(LogFileError, match=r"run 4, but wrench_2\.csv is of run 2: give the files of one run"):
        import_log([wrench, navigation], MAP)


def test_the_test_day_vehicle(shared_data):
    vehicle = load_vehicle(VEHICLE)
    # The test day's set (README table, controller.yaml @ 43787b56): 30 kg, -9.81 N, 10 / 10.
    values = vehicle.values
    assert values["mass"] == 30.0 and abs(vehicle.net_weight + 9.81) < 1e-9
    assert [values[f"added_mass.{a}"] for a in ("surge", "sway", "heave")] == [10.0] * 3
    assert [values[f"drag.linear.{a}"] for a in ("surge", "sway", "heave")] == [10.0] * 3
    tam = yaml.safe_load((shared_data / "tauv-2022" / "config" / "TAM.yaml").read_text())["tam"]
    np.testing.assert_array_equal(allocation_matrix(vehicle), np.array(tam))
    assert vehicle.n_thrusters == 8


def test_a_vehicle_with_nothing_righting_it_has_no_rest_attitude_to_find():
    # The test day's set puts the centre of buoyancy at the centre of gravity: roll and pitch
    # are neutral, the Jacobian of their accelerations singular.
    # Under a roll moment no attitude is a rest: the given one is kept.
    from odin_ocp.model.thrusters import wrench_to_thrusts

    vehicle = load_vehicle(VEHICLE)
    model = OdinModel(vehicle)
    state = np.zeros(12)
    state[3:5] = 0.1, -0.2
    thrust = wrench_to_thrusts(vehicle, np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]))
    np.testing.assert_array_equal(model.rest_attitude(thrust, state=state), [0.1, -0.2])


# ---------------------------------------------------------------------- small logs with known times
def bursty(tmp_path, rate=50.0, seconds=6.0, seed=3):
    """A 50 Hz wrench whose messages arrive 2 ms after their tick, or held up to 1.3 s and sent in a
    burst; and a 10 Hz state with its own stamp, received 30-80 ms later."""
    generator = np.random.default_rng(seed)
    n = int(seconds * rate)
    ticks = T0 + 7 * MS + np.round(np.arange(n) * 1e9 / rate).astype(np.int64)
    arrival = ticks + 2 * MS
    for start in (40, 160):  # two stalls: everything from the tick until 1.3 s later arrives at once
        stalled = (ticks >= ticks[start]) & (ticks < ticks[start] + 1300 * MS)
        arrival[stalled] = ticks[start] + 1300 * MS + np.arange(stalled.sum()) * 10_000
    arrival = np.maximum.accumulate(arrival) + np.arange(n)  # strictly increasing receive times
    force = np.round(np.sin(np.arange(n) / 25.0) * 20, 6)
    write_rostopic_csv(tmp_path / "wrench_3.csv", arrival, {
        "force.x": force.tolist(), "force.y": [0.0] * n, "force.z": [1.0] * n,
        "torque.x": [0.0] * n, "torque.y": [0.0] * n, "torque.z": [0.5] * n})
    stamps = T0 + 20 * MS + np.arange(int(seconds * 10)) * 100 * MS
    received = stamps + (30 + generator.integers(0, 50, len(stamps))) * MS
    write_rostopic_csv(tmp_path / "navigation_state_3.csv", received, {
        "header.stamp": stamps.tolist(), "velocity.x": (0.01 * np.arange(len(stamps))).tolist(),
        "orientation.z": [0.2] * len(stamps)})
    (tmp_path / "m.yaml").write_text("""kind: log_map
topics:
  navigation_state: {time: header.stamp}
  wrench: {rate: 50}
columns:
  F1: {topic: wrench, field: force.x, unit: N}
  F2: {topic: wrench, field: force.y, unit: N}
  F3: {topic: wrench, field: force.z, unit: N}
  tau1: {topic: wrench, field: torque.x, unit: N m}
  tau2: {topic: wrench, field: torque.y, unit: N m}
  tau3: {topic: wrench, field: torque.z, unit: N m}
  u: {topic: navigation_state, field: velocity.x, unit: m/s}
  psi: {topic: navigation_state, field: orientation.z, unit: rad}
""")
    return [tmp_path / "wrench_3.csv", tmp_path / "navigation_state_3.csv"], tmp_path / "m.yaml", ticks, stamps


def test_a_bursty_fixed_rate_stream_is_put_back_on_its_ticks(tmp_path):
    paths, map_path, ticks, stamps = bursty(tmp_path)
    run = import_log(paths, map_path)
    commands = ~np.isnan(run.columns["F1"]) & np.r_[True, np.diff(run.columns["F1"]) != 0]
    # Every tick back where it was sent, up to the transport's smallest delay (2 ms), which the
    # log cannot tell: the receive times were off by up to 1.3 s.
    t0 = ticks[0] + 2 * MS
    start = float(run.metadata["start_time"].split()[0]) * 1e9
    assert abs(start - t0) < 2_000  # ns: t = 0 at the first (re-timed) command
    ticked = run.time[commands]
    np.testing.assert_allclose(np.diff(ticked)[:50], 0.02, atol=1e-6)
    assert late(run.metadata) > 1.29
    # The state at its stamps, not at its receive times.
    u = ~np.isnan(run.columns["u"])
    np.testing.assert_allclose(run.time[u] + start / 1e9, (stamps[stamps >= t0]) / 1e9, atol=2e-6)
    assert run.metadata["time_source"].endswith("; per topic as below")


def test_stamps_that_were_never_set_or_on_another_clock_are_refused(tmp_path):
    paths, map_path, _, stamps = bursty(tmp_path)
    text = paths[1].read_text().splitlines()
    header = text[0].split(",")
    k = header.index("field.header.stamp")
    for bad, expected in ((lambda s: "0", r"header\.stamp is 0 in 60 of 60 messages \(the publisher never set it\)"),
                          (lambda s: str(int(s) - 3600 * 10 ** 9),
                           r"header\.stamp lies 3600\.\d s before the receive times \(median\): not the log's clock")):
        rows = [text[0]] + [",".join(c if j != k else bad(c) for j, c in enumerate(line.split(",")))
                            for line in text[1:]]
        paths[1].write_text("\n".join(rows) + "\n")
        with pytest.raises(LogFileError, match=expected):
            import_log(paths, map_path)


def test_a_stream_at_another_rate_than_the_map_says_is_refused(tmp_path):
    paths, map_path, _, _ = bursty(tmp_path)
    map_path.write_text(map_path.read_text().replace("rate: 50", "rate: 40"))
    with pytest.raises(LogFileError, match=r"wrench: the earliest arrivals of its 300 messages come at 50\.0\d\d Hz, "
                                           r"not the map's 40 Hz"):
        import_log(paths, map_path)


@pytest.mark.parametrize("topics, expected", [
    pytest.param("wrench: {rate: 0}", r"topics\.wrench\.rate: must be the source's rate in Hz, above 0", id="rate"),
    pytest.param("wrench: {time: header.stamp, rate: 50}", r"topics\.wrench: give time: header\.stamp or rate: 50, "
                 "not both", id="both"),
    pytest.param("imu: {rate: 50}", r"topics\.imu: no column of the map reads this topic", id="unread"),
    pytest.param("wrench: {clock: x}", r"topics\.wrench: unknown key 'clock' \(expected time, rate\)", id="key"),
])
def test_a_malformed_topics_entry(tmp_path, topics, expected):
    _, map_path, _, _ = bursty(tmp_path)
    text = map_path.read_text().split("topics:\n")[1].split("columns:\n")[1]
    map_path.write_text(f"topics:\n  {topics}\ncolumns:\n{text}")
    from odin_ocp.validation.runs.logs.maps import load_map

    with pytest.raises(MapFileError, match=expected):
        load_map(map_path)


def test_a_run_file_that_says_command_wrench_must_hold_only_the_wrench(tmp_path):
    paths, map_path, _, _ = bursty(tmp_path)
    run = import_log(paths, map_path)
    run.write(tmp_path / "r" / "run.csv")
    text = (tmp_path / "r" / "run.csv").read_text()
    assert read_run(tmp_path / "r" / "run.csv").commanded_by_wrench
    (tmp_path / "r" / "run.csv").write_text(text.replace("# command: wrench", "# command: thrusts"))
    with pytest.raises(RunFileError, match=r"metadata '# command: thrusts': the one command a run file names is "
                                           r"'wrench'"):
        read_run(tmp_path / "r" / "run.csv")
    lines = text.replace("# command: wrench", "# command: wrench").splitlines()
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    lines[header] += ",pwm_1"
    for i in range(header + 1, len(lines)):
        lines[i] += ",1500"
    (tmp_path / "r" / "run.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(RunFileError, match=r"'# command: wrench' needs the wrench columns F1\.\.tau3 and no thruster "
                                           r"columns \(found pwm_1\.\.\)"):
        read_run(tmp_path / "r" / "run.csv")
