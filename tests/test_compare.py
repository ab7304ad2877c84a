"""Comparison of the model with runs: noise-level agreement, metrics, failing windows,
pre- against post-theoretical, the report and the command."""

import json

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.validation.comparison.compare import compare_run, estimate_initial_state
from odin_ocp.validation.comparison.metrics import channel_metrics
from odin_ocp.validation.runs.run_file import write_run
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import PROBLEMS


@pytest.mark.parametrize("schedule, seed", [("surge_15N", 0), ("rectangle_adhoc", 1), ("heave_30N", 2)],
                         ids=["surge_seed0", "rectangle_seed1", "heave_seed2"])
def test_run_without_hidden_effect_compares_at_noise_level(vehicle, schedule, seed):
    run, _ = synthesize(PROBLEMS / f"{schedule}.yaml", vehicle, seed=seed)
    comparison = compare_run(run, vehicle)
    for which in ("post", "pre"):
        rmse = comparison.rmse(which)
        assert max(rmse["x"], rmse["y"], rmse["z"]) < 0.05, rmse
        assert max(rmse["phi"], rmse["theta"], rmse["psi"]) < 0.5, rmse
    # Noise level: 3 cm video, 1 cm depth, 0.2 deg attitude.
    assert comparison.rmse()["z"] == pytest.approx(0.01, rel=0.25)
    assert comparison.rmse()["psi"] == pytest.approx(0.2, rel=0.25)
    assert comparison.windows == [] and comparison.signatures == []
    moving = "z" if schedule == "heave_30N" else "x"
    assert comparison.fit_percent()[moving] > 95


def test_initial_pose_is_estimated_from_the_noisy_first_samples(vehicle):
    run, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, seed=3, start=(2.0, -1.0, 1.2),
                        start_attitude=(0.0, 0.0, 30.0))
    x0 = estimate_initial_state(run, vehicle)
    # x, y: five video samples of 3 cm noise, while the vehicle already accelerates.
    assert x0[0] == pytest.approx(2.0, abs=0.04) and x0[1] == pytest.approx(-1.0, abs=0.04)
    assert x0[2] == pytest.approx(1.2, abs=0.01)
    assert np.degrees(x0[5]) == pytest.approx(30.0, abs=0.2)
    np.testing.assert_array_equal(x0[6:], 0.0)


def test_fit_percent_is_matlab_compare():
    t = np.arange(4.0)
    y, yhat = np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 1.0, 2.0, 2.0])
    m = channel_metrics(t, y, yhat, "x")
    assert m.fit_percent == pytest.approx(100 * (1 - 1 / np.sqrt(5)))
    assert m.rmse == pytest.approx(0.5) and m.max_error == 1.0 and m.max_error_time == 3.0
    assert m.final_error == 1.0
    angle = channel_metrics(t, np.radians(y), np.radians(yhat), "psi")
    assert angle.rmse == pytest.approx(0.5) and angle.max_error == pytest.approx(1.0)


def test_failing_window_in_plain_words(vehicle):
    run, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, effects={"drag": {"surge": 1.4}}, seed=0)
    comparison = compare_run(run, vehicle, signatures=False)
    (window,) = [w for w in comparison.windows if w.channel == "x"]
    assert window.reaches_end and 5 < window.start < 15
    assert "x: from" in window.words and "s on the model runs ahead of the vehicle" in window.words
    # 40 % more drag: the vehicle ends about 1.2 m short of the model.
    assert window.peak == pytest.approx(1.24, abs=0.1)
    assert comparison.metrics["post"]["x"].final_error == pytest.approx(-1.24, abs=0.1)
    assert not [w for w in comparison.windows if w.channel in ("y", "z", "phi", "theta", "psi")]


@pytest.mark.parametrize("schedule", ["rectangle_adhoc", "surge_15N"])
def test_post_theoretical_is_closer_than_pre_when_feedback_acts(vehicle, schedule):
    """The vehicle starts 20 deg off the planned heading and the yaw loop turns it back:
    the applied thrusts hold the turn, the plan does not."""
    run, _ = synthesize(PROBLEMS / f"{schedule}.yaml", vehicle, seed=4, feedback=["yaw"],
                        start_attitude=(0.0, 0.0, 20.0), effects={"drag": {"surge": 1.2, "sway": 1.2}})
    comparison = compare_run(run, vehicle, signatures=False)
    pre, post = comparison.rmse("pre"), comparison.rmse("post")
    assert post["psi"] < 1.0 < 10.0 < pre["psi"]
    assert np.hypot(post["x"], post["y"]) < 0.7 * np.hypot(pre["x"], pre["y"])
    assert comparison.fit_percent("post")["psi"] > comparison.fit_percent("pre")["psi"] + 50


def test_compare_command_writes_the_report(tmp_path, capsys, vehicle):
    run, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, effects={"buoyancy": {"delta": 3.0}}, seed=6,
                          name="dive")
    path = tmp_path / "dive.csv"
    write_run(run, path)
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "--out", str(out)]) == 0
    report = json.loads((out / "compare.json").read_text())
    assert report["run"] == "dive"
    for which in ("post", "pre"):
        assert set(report[which]["rmse"]) == {"x", "y", "z", "phi", "theta", "psi"}
        assert set(report[which]["fit_percent"]) == set(report[which]["rmse"])
    assert report["post"]["rmse"]["z"] > 0.3
    assert [s["effect"] for s in report["signatures"]] == ["buoyancy"]
    assert report["signatures"][0]["evidence"]
    for name in ("states.png", "inputs.png", "residuals.png", "xy.png", "metrics.csv", "residuals.csv"):
        assert (out / name).stat().st_size > 0, name
    metrics = (out / "metrics.csv").read_text().splitlines()
    assert metrics[0].startswith("trajectory,channel,unit,rmse,fit_percent")
    assert len(metrics) == 1 + 12
    printed = capsys.readouterr().out
    assert "buoyancy:" in printed and "post rmse" in printed


def test_volts_only_and_plan_only_runs(vehicle):
    """Post-theoretical from volts through the thruster tables; a run holding only the
    plan compares the plan (post = pre); no plan, no pre-theoretical report."""
    from odin_ocp.validation.runs.run_file import Run
    from odin_ocp.model.thrusters import thrust_to_volts

    run, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, seed=8)
    volts = Run("volts", run.time, run.measured, volts=thrust_to_volts(vehicle, run.thrusts))
    report = compare_run(volts, vehicle).to_dict()
    assert "pre" not in report and report["post"]["input"] == "applied volts"
    assert report["post"]["rmse"]["x"] < 0.05
    plan = Run("plan", run.time, run.measured, wrench=run.wrench)
    comparison = compare_run(plan, vehicle)
    assert comparison.post_source == "wrench"
    assert comparison.rmse("post") == pytest.approx(comparison.rmse("pre"))


def test_irregular_sample_times(vehicle):
    """A real log is not evenly sampled: the general simulator path is used."""
    from odin_ocp.validation.runs.run_file import Run

    run, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, seed=9, effects={"buoyancy": {"delta": 2.5}})
    keep = np.sort(np.random.default_rng(1).choice(np.arange(1, len(run.time)), 120, replace=False))
    # A log records the instant a command changes (here the end of the 30 N push at 5 s).
    changes = np.flatnonzero(np.any(np.diff(run.thrusts, axis=0) != 0, axis=1)) + 1
    keep = np.unique(np.concatenate([[0], keep, changes]))
    sparse = Run("sparse", run.time[keep], {k: m[keep] for k, m in run.measured.items()},
                 thrusts=run.thrusts[keep], wrench=run.wrench[keep])
    comparison = compare_run(sparse, vehicle)
    (signature,) = comparison.signatures
    assert signature.effect == "buoyancy" and signature.params["delta"] == pytest.approx(2.5, abs=0.4)


def test_report_is_strict_json_even_for_channels_that_never_move(vehicle):
    run, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, noise="none")
    report = compare_run(run, vehicle).to_dict()
    text = json.dumps(report, allow_nan=False)
    assert report["post"]["fit_percent"]["x"] == pytest.approx(100.0, abs=1e-3)
    assert report["post"]["fit_percent"]["y"] is None and report["post"]["rmse"]["y"] < 1e-6
    assert report["signatures"] == [] and '"run"' in text
