"""Concatenated motions: the 5 m x 4 m rectangle with rests at the corners."""

from pathlib import Path

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.design.legs import solve_legs, write_legs_results
from odin_ocp.design.problem import load_problem

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.fixture(scope="module")
def rectangle():
    problem = load_problem(PROBLEMS / "rectangle_5x4.yaml")
    return solve_legs(problem, OdinModel(problem.vehicle))


def test_rectangle_passes_every_corner(rectangle):
    corners = np.array([[5, 0], [5, 4], [0, 4], [0, 0]])
    for k, i in enumerate(rectangle.leg_end_arcs):
        end = rectangle.resim.arc_end_states[i]
        assert np.hypot(*(end[:2] - corners[k])) < 0.02
        assert np.linalg.norm(end[6:9]) < 0.01                 # at rest at the corner
    # The path stays on the rectangle's sides (pure motions): within 2 cm everywhere.
    x, y = rectangle.resim.states[:, 0], rectangle.resim.states[:, 1]
    off_side = np.minimum.reduce([np.abs(x), np.abs(x - 5), np.abs(y), np.abs(y - 4)])
    assert off_side.max() < 0.02
    report = rectangle.report
    assert report["status"] == "solved"
    assert report["schedule"]["final_time"] == pytest.approx(rectangle.schedule.total_duration)
    # Each leg is a minimum-time bang-bang: two arcs, plus three rests.
    assert len(rectangle.schedule.arcs) == 4 * 2 + 3


def test_rectangle_results_and_figure(rectangle, tmp_path):
    write_legs_results(tmp_path, rectangle, figures=True)
    for name in ("report.json", "schedule.yaml", "trajectory.csv", "xy.png", "states.png", "thrusts.png"):
        assert (tmp_path / name).stat().st_size > 0
