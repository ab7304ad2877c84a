"""odin-ocp import on the real logs in ../shared/data: the six 2016 BlueROV bags with the shipped
map, the two ArduSub logs with the built-in map. What is checked comes from the data's own
notes (../shared/notes/bluerov-2016.md, ../shared/data/ardusub-logs/README.md)."""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.validation.runs.logs import import_log

from .conftest import PROBLEMS

pytest.importorskip("rosbags")
pytest.importorskip("pymavlink")

BAGS = ["all_3_2016-04-18-15-04-50", "all_4_2016-04-18-15-06-06", "pitch_roll_1_2016-04-18-13-11-33",
        "pitch_roll_2_2016-04-18-13-25-02", "yaw_1_2016-04-18-13-44-26", "yaw_2_2016-04-18-13-46-47"]
MAP = PROBLEMS / "bluerov_2016_map.yaml"


def measured(run, column):
    values = run.columns[column]
    return values[~np.isnan(values)]


@pytest.mark.parametrize("stem", BAGS)
def test_every_2016_bluerov_bag_imports_with_the_map(stem, shared_data, tmp_path):
    bag = shared_data / "bluerov-2016" / f"{stem}.bag"
    out = tmp_path / stem
    assert main(["import", str(bag), "--map", str(MAP), "--out", str(out)]) == 0
    run = import_log([bag], MAP)
    assert list(run.columns) == ["z", "phi", "theta", "psi", "p", "q", "r", *(f"pwm_{i}" for i in range(1, 7)),
                                 "depth_pressure"]
    # PWM commands as sent to the ESCs: within the T200's 1100-1900 us, on every row.
    pwm = np.column_stack([run.columns[f"pwm_{i}"] for i in range(1, 7)])
    assert np.all((pwm >= 1100) & (pwm <= 1900))
    # The fused states come at about 210 Hz, the pressure at about 11 Hz, the commands about 4.5 a second.
    rates = {c.column: c.rate for c in run.channels}
    assert 200 < rates["phi"] < 220 and rates["phi"] == rates["r"] == rates["z"]
    assert 9 < rates["depth_pressure"] < 13 and 3.5 < rates["pwm_1"] < 6
    # Each measurement only at its own times: no row holds both a state and a pressure sample.
    assert not np.any(~np.isnan(run.columns["phi"]) & ~np.isnan(run.columns["depth_pressure"]))
    # The fused depth (down) and the pressure sensor's agree within a decimetre: they differ by a
    # lever arm of about 0.15 m along the body x axis, which pitch turns into depth.
    assert abs(np.median(measured(run, "z")) - np.median(measured(run, "depth_pressure"))) < 0.10
    assert (out / "run.csv").read_text().startswith(f"# name: {stem}\n# imported_by: odin-ocp import")


@pytest.mark.parametrize("stem, edge", [
    pytest.param("yaw_2_2016-04-18-13-46-47", 170, id="yaw_2"),
    # Tumbling through pitch 87 deg the heading turns 42 deg between two samples at one wrap.
    pytest.param("pitch_roll_2_2016-04-18-13-25-02", 130, id="pitch_roll_2"),
])
def test_psi_wraps_through_180_deg_and_stays_so(stem, edge, shared_data):
    run = import_log([shared_data / "bluerov-2016" / f"{stem}.bag"], MAP)
    psi = measured(run, "psi")
    jumps = np.flatnonzero(np.abs(np.diff(psi)) > 300)
    assert len(jumps)  # a wrap: written as the log has it, not unwrapped
    assert np.all(np.abs(psi[jumps]) > edge) and np.all(np.abs(psi[jumps + 1]) > edge)
    assert psi.min() >= -180 and psi.max() <= 180


def test_dataflash_log_imports_with_the_builtin_map(shared_data, tmp_path, capsys):
    log = shared_data / "ardusub-logs" / "small.BIN"
    assert main(["import", str(log), "--out", str(tmp_path / "bin")]) == 0
    listing = capsys.readouterr().out
    listed = [line.split()[0] for line in listing.splitlines() if line.startswith("  ")]
    # Six thrusters (a BlueROV2), attitude, gyro rates, depth, battery voltage.
    assert listed == ["z", "phi", "theta", "psi", "p", "q", "r", "voltage", *(f"pwm_{i}" for i in range(1, 7))]
    run = import_log([log])
    # On the bench: RCOU stays within 1492-1508 us; the log is 23.6 s long.
    pwm = np.column_stack([run.columns[f"pwm_{i}"] for i in range(1, 7)])
    assert pwm.min() >= 1492 and pwm.max() <= 1508
    assert run.time[-1] == pytest.approx(23.6, abs=0.15)
    assert run.metadata["depth_source"] == "BARO Alt of sensor 1 (BARO_PRIMARY), negated"
    assert 10 < measured(run, "voltage").mean() < 25  # a 4S battery, V


def test_telemetry_log_imports_with_the_builtin_map(shared_data, tmp_path, capsys):
    log = shared_data / "ardusub-logs" / "small.tlog"
    assert main(["import", str(log), "--out", str(tmp_path / "tlog")]) == 0
    listed = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.startswith("  ")]
    # Eight thrusters (a BlueROV2 Heavy), the EKF's position and earth-frame velocity.
    assert listed == ["x", "y", "z", "phi", "theta", "psi", "p", "q", "r", "voltage",
                      *(f"pwm_{i}" for i in range(1, 9)), "vx", "vy", "vz"]
    run = import_log([log])
    rates = {c.column: c.rate for c in run.channels}
    # SERVO_OUTPUT_RAW at 2 Hz, ATTITUDE at 20 Hz, LOCAL_POSITION_NED at 3 Hz; a 263 s log at the surface.
    assert rates["pwm_1"] == pytest.approx(2.0, rel=0.02)
    assert rates["phi"] == pytest.approx(20.0, rel=0.02)
    assert rates["x"] == pytest.approx(3.0, rel=0.02)
    assert run.time[-1] == pytest.approx(263, abs=1.5)
    assert np.all(np.abs(measured(run, "z")) < 0.5)
