"""The fitting engine: predictions, exact Jacobians, standard errors, identifiability."""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.common.errors import IdentifiabilityError
from odin_ocp.validation.fitting.effect_fitter import EffectFitter, bic, fitted_vehicle
from odin_ocp.validation.fitting.residuals import RunResiduals
from odin_ocp.validation.runs.synthetic import synthesize
from odin_ocp.model.vehicle import load_vehicle

RECTANGLE = "problems/rectangle_adhoc.yaml"


def test_prediction_matches_the_synthetic_truth():
    effects = {"current": {"cx": 0.02, "cy": -0.01}, "thruster_lag": {"tau": 0.4},
               "thruster_gain": {"g2": 0.9}, "buoyancy": {"delta": 1.0}}
    run, truth = synthesize(RECTANGLE, effects=effects, noise="none", seed=1)
    vehicle = load_vehicle().with_effects(effects)
    problem = RunResiduals([run], vehicle)
    theta = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])  # the true start: x, y, z, phi, theta, psi
    assert [name for _, name in problem.nuisance_names()] == ["initial.x", "initial.y", "initial.z", "initial.phi",
                                                               "initial.theta", "initial.psi"]
    _, _, poses = problem.evaluate([], theta, jacobian=False)
    # The prediction holds every state: the pose, and the body velocities and rates.
    error = np.abs(poses[0] - truth["true_states"])
    assert error[:, :3].max() < 1e-5  # m
    assert np.degrees(error[:, 3:6].max()) < 1e-4  # deg
    assert error[:, 6:9].max() < 1e-5  # m/s
    assert np.degrees(error[:, 9:].max()) < 1e-4  # deg/s


@pytest.mark.parametrize("names", [["drag.surge", "current.cx", "thruster_lag.tau"],
                                   ["thruster_gain.g3", "yaw_moment.n", "buoyancy.delta"]],
                         ids=["drag-current-lag", "gain-yaw-buoyancy"])
def test_jacobian_matches_finite_differences(names):
    run, _ = synthesize(RECTANGLE, effects={"current": {"cy": 0.02}}, seed=2)
    problem = RunResiduals([run], load_vehicle())
    theta = problem.start(names)
    theta[:len(names)] += [0.05, 0.01, 0.2][:len(names)] if names[0] == "drag.surge" else [0.03, 0.02, 0.5]
    res, jac, _ = problem.evaluate(names, theta)
    for j in range(len(theta)):
        step = 1e-6 * max(1.0, abs(theta[j]))
        shifted = theta.copy()
        shifted[j] += step
        problem.forget_plain()
        up, _, _ = problem.evaluate(names, shifted, jacobian=False)
        shifted[j] -= 2 * step
        down, _, _ = problem.evaluate(names, shifted, jacobian=False)
        numeric = (up - down) / (2 * step)
        scale = max(np.abs(numeric).max(), 1e-3)
        assert np.abs(jac[:, j] - numeric).max() / scale < 1e-4, (j, np.abs(jac[:, j] - numeric).max())


def test_standard_errors_match_the_scatter_of_the_estimates():
    """Across noise seeds, the fitted current scatters as its reported standard error says."""
    estimates, errors = [], []
    for seed in range(6):
        run, _ = synthesize("problems/surge_15N.yaml", effects={"current": {"cx": 0.02, "cy": 0.01}}, seed=100 + seed)
        problem = EffectFitter([run], load_vehicle())
        fit = problem.fit(["current"])
        estimates.append(fit.params["current"]["cx"])
        errors.append(fit.stderr["current"]["cx"])
    spread = np.std(estimates, ddof=1)
    assert 0.3 * np.mean(errors) < spread < 3.0 * np.mean(errors)
    assert abs(np.mean(estimates) - 0.02) < 4 * np.mean(errors) / np.sqrt(6) + 1e-4


def test_fit_reports_bic_and_rmse_consistently():
    run, _ = synthesize(RECTANGLE, effects={"yaw_moment": {"n": 0.05}}, seed=3)
    problem = EffectFitter([run], load_vehicle())
    nominal = problem.fit([])
    fit = problem.fit(["yaw_moment"], warm=nominal)
    assert fit.k == nominal.k + 1
    assert fit.bic == pytest.approx(bic(fit.rss, fit.n, fit.k))
    assert fit.params["yaw_moment"]["n"] == pytest.approx(0.05, abs=0.005)
    assert fit.rmse["psi"] < 0.25 < nominal.rmse["psi"]
    assert set(fit.rmse) == {"x", "y", "z", "phi", "theta", "psi"}


def test_only_excited_drag_axes_are_fitted():
    run, _ = synthesize(RECTANGLE, effects={"drag": {"surge": 1.3}}, seed=4)
    fit = EffectFitter([run], load_vehicle()).fit(["drag"])
    assert set(fit.params["drag"]) == {"surge", "sway"}  # a planar run without yaw
    assert set(fit.dropped["drag"]) == {"heave", "roll", "pitch", "yaw"}
    assert fit.params["drag"]["surge"] == pytest.approx(1.3, rel=0.05)


def test_run_without_x_y_cannot_identify_a_current():
    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.03}}, seed=5)
    del run.measured["x"], run.measured["y"]
    with pytest.raises(IdentifiabilityError, match="effect 'current' cannot be identified"):
        EffectFitter([run], load_vehicle()).fit(["current"])


def test_fitted_vehicle_records_values_and_stderr(tmp_path):
    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.02}}, seed=6)
    fit = EffectFitter([run], load_vehicle()).fit(["current"])
    vehicle = fitted_vehicle(load_vehicle(), fit)
    path = vehicle.save(tmp_path / "fitted.yaml")
    again = load_vehicle(path)
    assert again.effects["current"]["cx"] == pytest.approx(0.02, abs=0.002)
    record = again.document["fitted"][-1]
    assert record["stderr"]["current.cx"] > 0
    assert record["runs"] == [run.name]


@pytest.mark.parametrize("effects, hidden", [
    (["current", "drag"], {"current": {"cx": 0.02, "cy": 0.03}, "drag": {"surge": 1.3, "sway": 1.3}}),
    (["thruster_lag"], {"thruster_lag": {"tau": 0.5}}),
], ids=["current-drag", "lag"])
def test_fit_is_the_least_squares_optimum_scipy_finds(effects, hidden):
    """The Broyden fit ends within a tenth of a standard error of scipy's tightly converged one."""
    from scipy.optimize import least_squares

    run, _ = synthesize(RECTANGLE, effects=hidden, seed=31)
    fitter = EffectFitter([run], load_vehicle())
    fit = fitter.fit(effects)
    names = [n for n in fit.fitted_names if ":" not in n]
    residuals = fitter.residuals
    start = residuals.start(names)
    reference = least_squares(lambda th: residuals.evaluate(names, th, jacobian=False)[0], start,
                              jac=lambda th: residuals.evaluate(names, th)[1], method="trf",
                              xtol=1e-12, ftol=1e-12, gtol=1e-12)
    theta = np.array([fit.values()[n] for n in names])
    stderr = np.array([fit.stderr[n.split(".")[0]][n.split(".")[1]] for n in names])
    assert fit.success and fit.jacobian == "exact"
    assert np.all(np.abs(theta - reference.x[:len(names)]) < 0.1 * stderr)
    assert fit.rss == pytest.approx(2 * reference.cost, abs=0.05 * fit.rss / (fit.n - fit.k))
