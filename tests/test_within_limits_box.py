"""Wrench-box problems on an ``allocation: within_limits`` vehicle (issue 22 item 22).

170 N of heave on the BlueROV2 Heavy: the minimum-norm allocation asks -42.5 N of thrusters
5 and 8, beyond their 39.9 N reverse limit; within the limits the same wrench is
-39.9, 45.1, 45.1, -39.9 N (docs/vehicle.md section 3.2). The optimiser works with the
wrench; what is sent (the nodes, the schedule, the upload) must be the within-limits
commands, and a box whose motion would depend on the allocation is refused.
"""

import csv

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import ProblemFileError
from odin_ocp.design.problem import load_problem

from .conftest import PROBLEMS

FORWARD, REVERSE = 51.43, 39.9


def _vehicle(tmp_path, effects: str = "{}") -> str:
    text = (PROBLEMS / "bluerov2_heavy.yaml").read_text()
    assert "allocation: minimum_norm" in text and "\neffects: {}" in text
    text = text.replace("allocation: minimum_norm", "allocation: within_limits")
    path = tmp_path / "within.yaml"
    path.write_text(text.replace("\neffects: {}", f"\neffects: {effects}"))
    return str(path)


def _problem(tmp_path, vehicle: str) -> str:
    path = tmp_path / "heave_box.yaml"
    path.write_text(f"kind: problem\nname: heave_box\nvehicle: {vehicle}\nfinal: {{z: 2.3}}\npure: heave\n"
                    "controls: {type: wrench, box: {F3: [-120, 170]}}\n"
                    "transcription: {intervals: 100, substeps: 1}\nschedule: {min_dwell: 0.05}\n")
    return str(path)


def _thrusts(path) -> np.ndarray:
    rows = [r for r in csv.reader(line for line in open(path) if not line.startswith("#"))]
    header, body = rows[0], rows[1:]
    columns = [header.index(f"thrust_{i}") for i in range(1, 9)]
    # Rows without thrusts (the final node, a table's last tick) have empty cells.
    return np.array([[float(r[c]) for c in columns] for r in body if r[columns[0]] != ""])


@pytest.mark.parametrize("effects", ["{}", "{reverse_gain: {r: 0.95}}"],
                         ids=["plain", "reverse-gain-0.95"])
def test_heave_box_is_sent_within_the_limits(tmp_path, effects):
    problem = _problem(tmp_path, _vehicle(tmp_path, effects))
    out = tmp_path / "out"
    assert main(["solve", problem, "--out", str(out), "--no-figures"]) == 0
    nodes = _thrusts(out / "nodes.csv")
    assert nodes.min() >= -REVERSE - 1e-6 and nodes.max() <= FORWARD + 1e-6
    # The pushing nodes' vertical commands: the within-limits ones, reverse ones at the limit.
    push = nodes[0, 4:]
    assert push[0] == pytest.approx(-REVERSE, abs=1e-6) and push[3] == pytest.approx(-REVERSE, abs=1e-6)
    if effects == "{}":
        np.testing.assert_allclose(push, [-39.9, 45.1, 45.1, -39.9], atol=1e-5)
    assert main(["export", str(out / "schedule.yaml"), "--vehicle", _vehicle(tmp_path, effects),
                 "--out", str(out)]) == 0
    sent = _thrusts(out / "export.csv")
    assert sent.min() >= -REVERSE - 1e-6 and sent.max() <= FORWARD + 1e-6


def test_heave_box_with_a_lag_before_a_reverse_gain_is_refused(tmp_path):
    vehicle = _vehicle(tmp_path, "{reverse_gain: {r: 0.95}, thruster_lag: {tau: 0.2}}")
    with pytest.raises(ProblemFileError, match=r"field 'controls.box': F3 = 170 keeps thruster 5 within its "
                                               r"limits only by allocation: within_limits, and a thruster lag "
                                               r"acts before its thrust maps"):
        load_problem(_problem(tmp_path, vehicle))


def test_heave_box_with_a_lag_and_neutral_maps_is_honoured(tmp_path):
    """A lag alone: every thruster lags alike, so the wrench does whatever the allocation."""
    problem = _problem(tmp_path, _vehicle(tmp_path, "{thruster_lag: {tau: 0.2}}"))
    out = tmp_path / "out"
    assert main(["solve", problem, "--out", str(out), "--no-figures"]) == 0
    assert _thrusts(out / "nodes.csv").min() >= -REVERSE - 1e-6
