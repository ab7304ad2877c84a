"""The adequacy verdict: does the final model explain each run down to its noise? (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.validation.diagnosis.adequacy import estimate_noise, input_correlation, ljung_box
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.runs.synthetic import synthesize

RECTANGLE = "problems/rectangle_adhoc.yaml"
SURGE = "problems/surge_15N.yaml"


def test_ljung_box_passes_white_noise_and_rejects_a_correlated_residual():
    rng = np.random.default_rng(1)
    white = rng.standard_normal(600)
    _, p_white = ljung_box(white, 20)
    assert p_white > 0.01
    correlated = np.empty(600)
    correlated[0] = white[0]
    for k in range(1, 600):  # AR(1) with coefficient 0.5: rho_1 = 0.5
        correlated[k] = 0.5 * correlated[k - 1] + white[k]
    q, p = ljung_box(correlated, 20)
    assert p < 1e-10
    # The statistic is n (n + 2) sum rho_k^2 / (n - k): about 600 * 0.25 / (1 - 0.25) = 200 for AR(1).
    assert 120 < q < 300


def test_noise_estimated_from_a_residual_with_a_smooth_model_error():
    rng = np.random.default_rng(2)
    t = np.arange(0, 66, 0.1)
    residual = 0.05 * np.sin(0.3 * t) + 0.01 * t / 66 + 0.01 * rng.standard_normal(len(t))
    assert estimate_noise(residual) == pytest.approx(0.01, rel=0.1)


def test_the_input_a_residual_follows_is_found_with_its_lag():
    rng = np.random.default_rng(3)
    n = 400
    inputs = np.zeros((n, 3))
    inputs[:, 0] = 1.0  # constant: no information
    inputs[:, 1] = np.repeat(rng.choice([-1.0, 1.0], n // 20), 20)
    inputs[:, 2] = rng.standard_normal(n)
    residual = np.r_[np.zeros(3), -0.8 * inputs[:-3, 1]] + 0.1 * rng.standard_normal(n)
    which, rho = input_correlation(residual, inputs, lags=10)
    assert which == 1 and rho < -0.9


def test_a_run_whose_effect_is_not_a_candidate_is_not_explained_and_says_where():
    # The yaw moment is left out of the candidates: the heading is what the rest cannot explain.
    run, _ = synthesize(RECTANGLE, effects={"yaw_moment": {"n": 0.08}}, seed=16, name="yawing")
    diagnosis = diagnose([run], effects=["drag", "current", "buoyancy"])
    report = diagnosis.report()
    assert report["explained"] is False
    channels = [u["channel"] for u in report["unexplained"]]
    assert channels[0] == "psi"
    first = report["unexplained"][0]
    assert set(first) == {"run", "channel", "rmse", "noise", "windows"}
    assert first["run"] == "yawing" and first["rmse"] > 10 * first["noise"]
    assert 0.15 < first["noise"] < 0.25  # deg: the 0.2 deg sensor noise, estimated from the run
    assert all(0 <= a < b <= run.duration + 1e-9 for a, b in first["windows"])
    verdict = diagnosis.details()
    assert verdict.startswith("The model does not explain the run down to the sensor noise: heading psi at")
    assert "The model is missing" not in verdict
    assert "not the whole answer" in verdict or "None of the candidate effects explains it" in verdict


def test_a_drifting_residual_is_described_as_a_drift():
    # Extra buoyancy with buoyancy not a candidate: the vehicle rises away from the model.
    run, _ = synthesize(SURGE, effects={"buoyancy": {"delta": 2.5}}, seed=15)
    diagnosis = diagnose([run], effects=["current", "yaw_moment"])
    (depth,) = diagnosis.adequacy.unexplained
    assert depth.channel == "z" and depth.ratio > 5
    words = depth.words()
    assert "a drift of -0.0" in words and "follows" not in words
    assert f"depth z at {depth.ratio:.1f} times its noise" in diagnosis.verdict()
    assert "None of the candidate effects explains it" in diagnosis.verdict()
