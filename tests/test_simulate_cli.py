"""`odin-ocp simulate`: files written, summary printed, bad input refused cleanly."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from odin_ocp.cli import main

from .conftest import PROBLEMS


def test_simulate_writes_trajectory_and_figures(tmp_path, capsys):
    out = tmp_path / "rect"
    assert main(["simulate", str(PROBLEMS / "rectangle_adhoc.yaml"), "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"trajectory.csv", "states.png", "xy.png"}
    with open(out / "trajectory.csv") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == "t x y z phi theta psi u v w p q r".split()
    final = np.array(rows[-1], float)
    assert final[0] == pytest.approx(66.0)
    assert final[1:3] == pytest.approx([0.0351, 0.7138], abs=1e-3)
    printed = capsys.readouterr().out
    assert "66 s" in printed and "x = 0.0351 m" in printed


def test_simulate_reports_angles_in_degrees(tmp_path):
    schedule = tmp_path / "yaw.yaml"
    schedule.write_text("name: yaw\narcs:\n  - {duration: 20, wrench: {tau3: 2, F3: 6.5445}}\n")
    assert main(["simulate", str(schedule), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    last = (tmp_path / "o" / "trajectory.csv").read_text().strip().splitlines()[-1].split(",")
    assert float(last[6]) == pytest.approx(113.0354, abs=0.01)


def test_simulate_beyond_limits_fails_without_writing(tmp_path, capsys):
    schedule = tmp_path / "dive.yaml"
    schedule.write_text("name: dive\narcs:\n  - {duration: 5, wrench: {F3: 60}}\n")
    out = tmp_path / "never"
    assert main(["simulate", str(schedule), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "error: schedule 'dive': arc 1: thruster 5 asked for -15.000 N" in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_vehicle_file_is_one_line_and_nonzero(tmp_path):
    vehicle = tmp_path / "v.yaml"
    vehicle.write_text("name: broken\nmass: heavy\n")
    result = subprocess.run([sys.executable, "-m", "odin_ocp.cli", "simulate",
                             str(PROBLEMS / "surge_15N.yaml"), "--vehicle", str(vehicle),
                             "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert result.returncode == 1
    assert result.stderr.strip() == (f"odin-ocp simulate: error: {vehicle}: field 'mass' must be a finite number, "
                                     "got 'heavy'")
    assert result.stdout == ""


def test_every_command_has_help():
    from odin_ocp.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert "simulate" in commands
    for name, sub in commands.items():
        assert sub.format_help().startswith("usage: odin-ocp " + name)
