"""The published model of the 2016 BlueROV on its real pool runs: fit % as an independent reproduction gives.

Each validation bag is imported with the shipped map and compared (free run from the measured
initial state) with the thesis's final parameters and with its prediction-error set. The
numbers are those of an independent reproduction of the published model (quaternion
attitude, issue 20); odin_ocp must agree within 3 fit-% points, also on the tumbling
pitch-roll run.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from odin_ocp.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
BAGS = {"yaw_2": "yaw_2_2016-04-18-13-46-47.bag", "pitch_roll_2": "pitch_roll_2_2016-04-18-13-25-02.bag",
        "all_4": "all_4_2016-04-18-15-06-06.bag"}
#: run -> vehicle file -> channel -> fit % of the independent reproduction.
REPRODUCTION = {
    "yaw_2": {"bluerov_2016": {"r": 49.5}, "bluerov_2016_pem": {"r": 63.2}},
    "pitch_roll_2": {"bluerov_2016": {"p": 54.4, "q": 56.2}, "bluerov_2016_pem": {"p": 48.9, "q": 60.6}},
    "all_4": {"bluerov_2016": {"p": 52.0, "q": 57.9, "r": 37.2},
              "bluerov_2016_pem": {"p": 50.0, "q": 63.3, "r": 51.9}},
}


@pytest.fixture(scope="module")
def imported(shared_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("bluerov_2016")
    for run, bag in BAGS.items():
        assert main(["import", str(shared_data / "bluerov-2016" / bag), "--map",
                     str(PROBLEMS / "bluerov_2016_map.yaml"), "--out", str(root / run)]) == 0
    return root


@pytest.mark.parametrize("run, vehicle", [pytest.param(r, v, id=f"{r}-{v}") for r in REPRODUCTION
                                          for v in REPRODUCTION[r]])
def test_published_model_fit_percent_agrees_with_the_reproduction(imported, tmp_path, capsys, run, vehicle):
    out = tmp_path / "compare"
    assert main(["compare", str(imported / run / "run.csv"), "--vehicle", str(PROBLEMS / f"{vehicle}.yaml"),
                 "--no-figures", "--no-signatures", "--out", str(out)]) == 0
    capsys.readouterr()
    report = json.loads((out / "compare.json").read_text())
    fit = report["post"]["fit_percent"]
    assert set(fit) == {"z", "phi", "theta", "psi", "p", "q", "r"}  # the channels the bag holds
    for channel, expected in REPRODUCTION[run][vehicle].items():
        assert fit[channel] == pytest.approx(expected, abs=3.0), (run, vehicle, channel)
