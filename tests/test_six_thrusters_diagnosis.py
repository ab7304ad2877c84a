"""A six-thruster vehicle through synth and diagnose: a hidden thruster gain is found, as on ODIN.

The 2016 BlueROV (problems/bluerov_2016.yaml) flies a telegraph pattern on all six
thrusters, tumbling to pitch 85 deg; the synthetic run holds only what its real runs
hold (body rates at 100 Hz, attitude at 50 Hz, depth at 10 Hz, no x and y).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from odin_ocp.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
VEHICLE = PROBLEMS / "bluerov_2016.yaml"

TELEGRAPH = """\
name: bluerov_2016_telegraph
kind: schedule
description: all six thrusters in a telegraph pattern, like the 2016 BlueROV's all-thruster runs
arcs:
  - {duration: 1, thrusts: [0, 0, 0, 0, 0, 0]}
  - {duration: 2, thrusts: [4, 4, 0, 0, -3, 0]}
  - {duration: 2, thrusts: [-6, 8, 10, -8, 0, 5]}
  - {duration: 2, thrusts: [0, -6, -8, 10, 8, -5]}
  - {duration: 2, thrusts: [8, 0, 10, 10, -6, 5]}
  - {duration: 2, thrusts: [-6, -6, -8, -8, 8, -5]}
  - {duration: 2, thrusts: [8, -6, 10, -8, 0, 0]}
  - {duration: 2, thrusts: [0, 8, -8, 10, -6, 5]}
  - {duration: 2, thrusts: [0, 0, 0, 0, 0, 0]}
"""


@pytest.mark.parametrize("gain, value, seed", [
    pytest.param("g3", 0.8, 3, id="horizontal-thruster-3-weak"),
    pytest.param("g5", 1.25, 7, id="rear-vertical-thruster-5-strong"),
])
def test_a_hidden_thruster_gain_of_a_six_thruster_vehicle_is_recovered(tmp_path, capsys, gain, value, seed):
    schedule = tmp_path / "telegraph.yaml"
    schedule.write_text(TELEGRAPH)
    run = tmp_path / "run"
    assert main(["synth", str(schedule), "--vehicle", str(VEHICLE), "--effect", f"thruster_gain:{gain}={value}",
                 "--channels", "p,q,r,phi,theta,psi,z", "--rates", "p=100,q=100,r=100,phi=50,theta=50,psi=50,z=10",
                 "--seed", str(seed), "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["diagnose", str(run / "run.csv"), "--vehicle", str(VEHICLE), "--json", "--no-figures",
                 "--out", str(tmp_path / "diagnosis")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [s["effect"] for s in report["selected"]] == ["thruster_gain"]
    fitted, error = report["selected"][0]["params"], report["selected"][0]["stderr"]
    # Gains of this vehicle's six thrusters only (a candidate's params hold what was fitted).
    assert gain in fitted and set(fitted) <= {f"g{i}" for i in range(1, 7)}
    assert abs(fitted[gain] - value) < max(4 * error[gain], 2e-3)
    others = [g for g in fitted if g != gain]
    assert all(abs(fitted[g] - 1.0) < max(4 * error[g], 5e-3) for g in others)
    assert report["explained"] and not report["unexplained"]
    assert set(report["final"]["rmse"]) == {"p", "q", "r", "phi", "theta", "psi", "z"}
