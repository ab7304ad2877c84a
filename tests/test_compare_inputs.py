"""``compare`` of runs that measure few channels, or have a column without samples (issue 27, items 11,
16, 22): no internal error, no numpy warning, and evidence read off the channels the run measures."""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.comparison.compare import compare_run
from odin_ocp.validation.runs.run_file import read_run, write_run
from odin_ocp.validation.runs.synthetic import synthesize

RECTANGLE = "problems/rectangle_adhoc.yaml"


def _steady_yaw_rate(vehicle, moment: float) -> float:
    """deg/s at which the yaw damping d r + d2 r |r| balances a constant yaw moment."""
    d, d2 = vehicle.values["drag.linear.yaw"], vehicle.values["drag.quadratic.yaw"]
    return math.degrees((-d + math.sqrt(d * d + 4 * d2 * moment)) / (2 * d2))


def _compare_quietly(run, vehicle):
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # a numpy "mean of empty slice" would reach the console
        return compare_run(run, vehicle)


@pytest.mark.parametrize("channels", [["r"], ["p", "q", "r"]], ids=["r", "pqr"])
def test_yaw_moment_on_a_rate_run_reads_the_drift_off_the_yaw_rate(channels):
    vehicle = load_vehicle()
    run, _ = synthesize(RECTANGLE, vehicle, effects={"yaw_moment": {"n": 0.2}}, seed=3, channels=channels,
                        rates={c: 10 for c in channels})
    comparison = _compare_quietly(run, vehicle)
    fired = {s.effect: s.evidence for s in comparison.signatures}
    assert "yaw_moment" in fired, fired
    rate = float(re.search(r"the yaw rate runs ([0-9.]+) deg/s above the model", fired["yaw_moment"]).group(1))
    # ODIN's yaw damping turns 0.2 N m into a steady 0.666 deg/s; the run's first seconds spin up to it.
    assert rate == pytest.approx(_steady_yaw_rate(vehicle, 0.2), rel=0.08)
    assert "nan" not in fired["yaw_moment"]


def test_a_depth_only_run_says_which_channel_shows_an_attitude_effect():
    vehicle = load_vehicle()
    run, _ = synthesize(RECTANGLE, vehicle, effects={"buoyancy": {"delta": 2.0}, "trim": {"x": 0.01}}, seed=3,
                        channels=["z"], rates={"z": 10})
    comparison = _compare_quietly(run, vehicle)
    fired = {s.effect: s.evidence for s in comparison.signatures}
    assert set(fired) >= {"buoyancy", "trim"}, fired
    assert all("nan" not in words for words in fired.values()), fired
    assert fired["trim"].startswith("the attitude is not measured: the tilt shows in the z residual")


def _with_blank(tmp_path, channel: str, keep_rows: int):
    run, _ = synthesize(RECTANGLE, seed=4, name="blank")
    column = run.measured[channel].copy()
    finite = np.flatnonzero(np.isfinite(column))
    column[finite[keep_rows:]] = np.nan
    run.measured[channel] = column
    return write_run(run, tmp_path / "blank.csv")


@pytest.mark.parametrize("keep_rows", [0, 1, 2], ids=["no-sample", "one-sample", "two-samples"])
def test_a_measured_column_with_next_to_no_samples_is_compared_without_it(keep_rows, tmp_path, capsys):
    path = _with_blank(tmp_path, "phi", keep_rows)
    assert main(["compare", str(path), "--no-figures", "--out", str(tmp_path / "c")]) == 0
    captured = capsys.readouterr()
    assert "internal error" not in captured.err and "Warning" not in captured.err, captured.err
    report = json.loads((tmp_path / "c" / "compare.json").read_text())
    compared = set(report["post"]["rmse"])
    assert {"x", "y", "z", "theta", "psi"} <= compared
    run = read_run(path)
    _compare_quietly(run, load_vehicle())
    if keep_rows == 0:
        assert "phi" not in run.channels   # a column of blanks is no channel
