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


def _interleaved(run, offsets=(6.25e-5, 1.25e-4, 1.875e-4)):
    """The run as a dataflash log has its rows: each message its own row, microseconds apart
    (a median row spacing of 62.5 us), the extra rows holding no measurement."""
    from odin_ocp.validation.runs.run_file import Run

    n = len(run.time)
    time = (run.time[:, None] + np.array((0.0, *offsets))[None, :]).ravel()
    keep = np.zeros(len(time), bool)
    keep[::len(offsets) + 1] = True
    measured = {}
    for channel, column in run.measured.items():
        spread = np.full(len(time), np.nan)
        spread[keep] = column
        measured[channel] = spread
    thrusts = np.repeat(run.thrusts, len(offsets) + 1, axis=0)
    assert len(time) == n * (len(offsets) + 1)
    return Run("interleaved", time, measured, thrusts=thrusts)


def test_a_log_with_rows_microseconds_apart_is_simulated_on_the_models_step(monkeypatch):
    """Issue 27 item 25: the simulation step followed the median row spacing (62.5 us, 377,599
    steps a simulation of the 23.6 s small.BIN run, compare took 200 s). The step follows the
    model; the trajectory at the measured samples stays what the evenly sampled run gives."""
    from odin_ocp.validation.comparison import simulation

    vehicle = load_vehicle()
    run, _ = synthesize("problems/heave_30N.yaml", vehicle, seed=9)
    dense = _interleaved(run)
    assert np.median(np.diff(dense.time)) == pytest.approx(6.25e-5)
    grids, outputs = [], []
    samples, simulate = simulation.simulate_samples, simulation.simulate
    monkeypatch.setattr(simulation, "simulate_samples",
                        lambda model, time, *a: grids.append(len(time)) or samples(model, time, *a))
    monkeypatch.setattr(simulation, "simulate", lambda *a, dt, **k: outputs.append(dt) or simulate(*a, dt=dt, **k))
    fast = simulation.simulate_run(dense, vehicle, method="rk4")
    accurate = simulation.simulate_run(dense, vehicle)
    duration = float(dense.time[-1] - dense.time[0])
    changes = int(np.any(np.diff(run.thrusts, axis=0) != 0, axis=1).sum())
    assert grids == [pytest.approx(duration / simulation.RK4_MAX_STEP, abs=changes + 3)]  # was 320,000
    assert outputs == [simulation.MIN_OUTPUT_STEP]  # was 6.25e-5
    even = simulation.simulate_run(run, vehicle, method="rk4")
    rows = np.arange(0, len(dense.time), 4)
    # Position to 0.1 mm, attitude to 0.001 deg, velocities to 0.1 mm/s of the evenly sampled run's.
    for states in (fast, accurate):
        np.testing.assert_allclose(states[rows, :3], even[:, :3], atol=1e-4)
        np.testing.assert_allclose(np.degrees(states[rows, 3:6]), np.degrees(even[:, 3:6]), atol=1e-3)
        np.testing.assert_allclose(states[rows, 6:9], even[:, 6:9], atol=1e-4)


def test_legends_of_long_runs_are_not_placed_by_testing_every_point():
    """Issue 27 item 26: matplotlib's 'best' legend place tests every point (35 s for the
    figures of a 1,000,000-row run); beyond LEGEND_BEST_POINTS a legend goes upper right."""
    from odin_ocp.common.plots import LEGEND_BEST_POINTS, legend_location, plt

    fig, ax = plt.subplots()
    ax.plot(np.arange(100), np.arange(100))
    assert legend_location(ax) == "best"
    ax.plot(np.arange(LEGEND_BEST_POINTS), np.zeros(LEGEND_BEST_POINTS))
    assert legend_location(ax) == "upper right"
    plt.close(fig)
