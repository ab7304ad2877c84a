"""Inputs of a fit or a diagnosis that used to give a silently wrong answer (issue 27, items 3-6, 12):
runs left out that are not (another vehicle, a copy or a piece of a fitted run, 47 ms long), a
candidate list the refined effects empty, and segments shorter than a segment's own start."""

from __future__ import annotations

import re

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.runs.checks import run_part, split_into_segments
from odin_ocp.validation.runs.run_file import write_run

from .conftest import PROBLEMS, hidden_truth_runs

BLUEROV = PROBLEMS / "bluerov_2016.yaml"
STEPS = {"name": "roll_yaw_steps", "arcs": [
    {"duration": 1, "wrench": {"tau1": 0}}, {"duration": 2, "wrench": {"tau1": 2.0}},
    {"duration": 2, "wrench": {"tau1": -2.0}}, {"duration": 2, "wrench": {"tau3": 3.0}},
    {"duration": 1, "wrench": {"tau1": 0}}]}
HIDDEN = {"drag.linear.roll": 0.8842 * 1.4}


@pytest.fixture(scope="module")
def steps_runs(bluerov, tmp_path_factory):
    """Two 8 s runs (seeds 1, 2) of roll and yaw steps: rates at 200 Hz, attitude and depth at 10 Hz."""
    return hidden_truth_runs(STEPS, bluerov, HIDDEN, tmp_path_factory.mktemp("steps"), "steps")


def _left_out(kind: str, runs, tmp_path):
    """A run given as left out that is no independent check, or not one of this vehicle."""
    fitted, other = runs
    if kind == "another vehicle":
        run = run_part(other, np.arange(len(other.time)), "other")
        run.metadata = {"vehicle": "ODIN"}
        return run, "run 'other' was made with the vehicle 'ODIN', not 'BlueROV 2016'"
    if kind == "the fitted run":
        return fitted, "run 'steps_1' left out .*holds the same samples as the fitted run 'steps_1'"
    if kind == "a renamed copy":
        return (run_part(fitted, np.arange(len(fitted.time)), "copy"),
                "run 'copy' left out .*holds the same samples as the fitted run 'steps_1'")
    if kind == "a piece of a fitted run":
        piece = run_part(fitted, np.arange(1000, 1600), "piece")
        piece.time = piece.time - piece.time[0]
        return piece, "run 'piece' left out shares 100 % of its samples with the fitted run 'steps_1'"
    if kind == "47 ms":
        return (run_part(other, np.arange(12), "blink"),
                r"run 'blink' left out lasts 0\.055 s \(12 samples\): too short to judge a model on")
    if kind == "seven thrusters":
        run = run_part(other, np.arange(len(other.time)), "seven")
        run.thrusts = np.hstack([run.thrusts, run.thrusts[:, :1]])
        return run, "run 'seven': columns thrust_1..thrust_7 name 7 thrusters, but vehicle BlueROV 2016 has 6"
    if kind == "kilometres":
        run = run_part(other, np.arange(len(other.time)), "km")
        run.measured["z"] = run.measured["z"] * 1000.0
        return run, "run 'km': z reaches .* m, not a pool run in metres"
    raise AssertionError(kind)


KINDS = ["another vehicle", "the fitted run", "a renamed copy", "a piece of a fitted run", "47 ms",
         "seven thrusters", "kilometres"]


@pytest.mark.parametrize("kind", KINDS)
def test_left_out_runs_are_checked_as_fitted_runs_before_any_fit(kind, bluerov, steps_runs, tmp_path):
    runs, _ = steps_runs
    left_out, match = _left_out(kind, runs, tmp_path)
    from odin_ocp.validation.runs.checks import check_left_out

    with pytest.raises(OdinError, match=match):
        check_left_out(runs[:1], [left_out], bluerov)
    ticks = []
    with pytest.raises(OdinError, match=match):
        diagnose(runs[:1], bluerov, effects=["yaw_moment"], validate=[left_out], progress=ticks.append)
    assert ticks == []  # refused before the first fit


@pytest.mark.parametrize("command", ["fit", "diagnose"])
@pytest.mark.parametrize("kind", ["another vehicle", "a renamed copy", "47 ms"])
def test_cli_refuses_a_left_out_run_in_one_line_before_fitting(command, kind, bluerov, steps_runs, tmp_path,
                                                               capsys):
    runs, paths = steps_runs
    left_out, match = _left_out(kind, runs, tmp_path)
    path = write_run(left_out, tmp_path / f"{left_out.name}.csv")
    what = ["--param", "drag.linear.roll"] if command == "fit" else ["--effects", "yaw_moment"]
    code = main([command, str(paths[0]), "--vehicle", str(BLUEROV), *what, "--validate", str(path),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code != 0
    assert len(err.strip().splitlines()) == 1 and "fitting" not in err, err
    assert re.search(match, err), err
    assert not (tmp_path / "out").exists()


def test_a_different_run_of_the_same_schedule_is_left_out(bluerov, steps_runs):
    from odin_ocp.validation.runs.checks import check_left_out

    runs, _ = steps_runs
    check_left_out(runs[:1], runs[1:], bluerov)   # another seed: other samples, accepted


def test_effects_all_refined_leave_no_candidate_and_are_refused(bluerov, steps_runs, tmp_path, capsys):
    runs, paths = steps_runs
    ticks = []
    with pytest.raises(OdinError, match="every candidate of --effects is refined"):
        diagnose(runs[:1], bluerov, effects=["drag.linear.roll"], refine=["drag.linear.roll"],
                 progress=ticks.append)
    assert ticks == []
    code = main(["diagnose", str(paths[0]), "--vehicle", str(BLUEROV), "--effects", "drag.linear.roll",
                 "--refine", "drag.linear.roll", "--no-figures", "--out", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert code != 0 and "every candidate of --effects is refined (drag.linear.roll)" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("seconds, fine", [(0.001, False), (0.3, False), (1.6, True), (3.0, True)],
                         ids=["1ms", "0.3s", "1.6s", "3s"])
def test_segments_must_outlast_their_own_start_estimate(seconds, fine, steps_runs):
    """Attitude and depth at 10 Hz: a segment starts from their first five samples (0.4 s), so
    segments under 4 x 0.4 s = 1.6 s spend a quarter or more of their length on their own start."""
    runs, _ = steps_runs
    if fine:
        assert len(split_into_segments(runs[:1], seconds)) == round(8 / seconds)
        return
    with pytest.raises(OdinError, match=rf"--segments {seconds:g}: run 'steps_1' starts each segment from "
                                        r"its first 0\.4 s of samples .*give --segments 1\.6 or more"):
        split_into_segments(runs[:1], seconds)


def test_fit_with_segments_far_below_the_start_estimate_is_refused(steps_runs, tmp_path, capsys):
    _, paths = steps_runs
    code = main(["fit", str(paths[0]), "--vehicle", str(BLUEROV), "--param", "drag.linear.roll",
                 "--segments", "0.001", "--out", str(tmp_path / "f")])
    err = capsys.readouterr().err
    assert code != 0 and "--segments 0.001: run 'steps_1' starts each segment" in err
    assert not (tmp_path / "f").exists()
