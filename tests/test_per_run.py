"""Parameters fitted per run: net buoyancy and thrust scale by day (issue 25 item 3, docs/spec.md sections 6-7).

Three synthetic runs of two days with different hidden values: each run's values are recovered, a
day's value is the mean of its runs', and a run left out is predicted with its own day's value (a day
never seen: the mean of every day).
"""

from __future__ import annotations

import dataclasses

import pytest

from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.diagnosis.per_run import fit_per_run, values_for
from odin_ocp.validation.runs.synthetic import synthesize

SURGE = "problems/surge_15N.yaml"
#: Hidden values per day: (buoyancy.delta N, thrust_scale.k).
DAYS = {"2016-04-18": (-2.0, 1.0), "2016-05-25": (1.5, 0.85)}


def _run(day: str, seed: int, name: str):
    delta, k = DAYS[day]
    run, _ = synthesize(SURGE, seed=seed, name=name,
                        effects={"buoyancy": {"delta": delta}, "thrust_scale": {"k": k}})
    return dataclasses.replace(run, metadata={**run.metadata, "start_time": f"1 s Unix time ({day}T09:00:00Z)"})


@pytest.fixture(scope="module")
def per_run():
    vehicle = load_vehicle()
    runs = [_run("2016-04-18", 1, "a1"), _run("2016-04-18", 2, "a2"), _run("2016-05-25", 3, "b1")]
    found = fit_per_run(runs, {r.name: [r] for r in runs}, vehicle, {}, None, None, None, "l2")
    return {f.name: f for f in found}


def test_each_runs_buoyancy_and_thrust_scale_are_recovered(per_run):
    assert sorted(per_run) == ["buoyancy.delta", "thrust_scale.k"]
    for name, (day_values, tolerance) in (("buoyancy.delta", (0, 0.15)), ("thrust_scale.k", (1, 0.02))):
        found = per_run[name]
        for run, day in (("a1", "2016-04-18"), ("a2", "2016-04-18"), ("b1", "2016-05-25")):
            value, error = found.runs[run]
            truth = DAYS[day][day_values]
            assert value == pytest.approx(truth, abs=max(3 * error, tolerance)), (name, run, value, error)
            assert found.day_of[run] == day
        assert found.days["2016-05-25"] == pytest.approx(found.runs["b1"][0])
        low, high = sorted(v for v, _ in (found.runs["a1"], found.runs["a2"]))
        assert low <= found.days["2016-04-18"] <= high


def test_a_run_left_out_takes_its_days_value_and_a_new_day_the_mean(per_run):
    found = per_run["buoyancy.delta"]
    later = _run("2016-05-25", 9, "b2")
    assert found.value_for(later) == (found.days["2016-05-25"], "day 2016-05-25")
    unseen = dataclasses.replace(later, name="c1", metadata={**later.metadata,
                                                            "start_time": "1 s Unix time (2016-06-01T09:00:00Z)"})
    value, why = found.value_for(unseen)
    assert why == "mean of every day"
    assert value == pytest.approx((found.days["2016-04-18"] + found.days["2016-05-25"]) / 2)
    # values_for records what each run was predicted with, for the report.
    values = values_for(later, {"drag.surge": 1.2}, list(per_run.values()))
    assert values["drag.surge"] == 1.2 and values["buoyancy.delta"] == found.days["2016-05-25"]
    assert found.to_dict()["used"]["b2"]["from"] == "day 2016-05-25"


def test_a_yaw_moment_the_model_has_is_fitted_per_run_and_only_then():
    """A constant yaw moment that changes by day (a tether's pull): fitted per run when the chosen
    model has one (``values`` holds ``yaw_moment.n``), each run's value recovered; not otherwise."""
    vehicle = load_vehicle()
    moments = {"2016-04-18": 0.4, "2016-05-25": -0.3}
    runs = []
    for seed, (day, n) in enumerate([("2016-04-18", 0.4), ("2016-04-18", 0.4), ("2016-05-25", -0.3)], start=11):
        run, _ = synthesize(SURGE, seed=seed, name=f"y{seed}", effects={"yaw_moment": {"n": n}},
                            channels=("x", "y", "z", "phi", "theta", "psi", "p", "q", "r"))
        runs.append(dataclasses.replace(run, metadata={**run.metadata, "start_time": f"1 s Unix time ({day}T09:00:00Z)"}))
    parts = {r.name: [r] for r in runs}
    found = {f.name: f for f in fit_per_run(runs, parts, vehicle, {"yaw_moment.n": 0.0}, None, None, None, "l2")}
    assert "yaw_moment.n" in found
    for run in runs:
        value, error = found["yaw_moment.n"].runs[run.name]
        truth = moments[found["yaw_moment.n"].day_of[run.name]]
        assert value == pytest.approx(truth, abs=max(3 * error, 0.02)), (run.name, value, error)
    without = {f.name for f in fit_per_run(runs, parts, vehicle, {}, None, None, None, "l2")}
    assert "yaw_moment.n" not in without



def test_a_value_the_run_cannot_determine_is_held_and_the_others_still_fitted():
    """A yaw moment the run's yaw rate cannot fix (its noise 50 rad/s) is left at the model's value;
    the run's buoyancy is still its own (it used to lose every per-run value to its day's)."""
    vehicle = load_vehicle()
    run, _ = synthesize(SURGE, seed=21, name="noisy_r", effects={"buoyancy": {"delta": -2.0}}, channels=("z", "r"))
    found = {f.name: f for f in fit_per_run([run], {run.name: [run]}, vehicle, {"yaw_moment.n": 0.0},
                                            {"r": 50.0}, None, None, "l2")}
    assert "yaw_moment.n" not in found
    value, error = found["buoyancy.delta"].runs["noisy_r"]
    assert value == pytest.approx(-2.0, abs=max(3 * error, 0.15))

@pytest.mark.parametrize("cells, tau2, day_mean", [
    # Equal errors 1, values 0 and 2: Q = 2 on 1 degree of freedom, C = 2 - 2/2 = 1, tau^2 = 1.
    pytest.param([(0.0, 1.0), (2.0, 1.0)], 1.0, 1.0, id="equal-errors"),
    # Errors 0.1 and 1: w = 100, 1; mean 2/101; Q = 100 (2/101)^2 + (2 - 2/101)^2 = 3.9604,
    # C = 101 - 10001/101 = 1.9802, tau^2 = 2.9604 / 1.9802 = 1.4950; the day's mean then weighs
    # 1/(0.01 + 1.4950) and 1/(1 + 1.4950): 0.7525, not the precise run's 0.0198.
    pytest.param([(0.0, 0.1), (2.0, 1.0)], 1.4950, 0.7525, id="one-precise-run"),
    # Runs that agree within their errors: no scatter beyond them, inverse-variance weights.
    pytest.param([(1.0, 1.0), (1.5, 1.0)], 0.0, 1.25, id="within-errors"),
])
def test_a_days_value_weighs_its_runs_by_their_errors_and_their_scatter(cells, tau2, day_mean):
    from odin_ocp.validation.diagnosis.per_run import PerRunValues, _day_means, between_run_variance

    assert between_run_variance([cells, [(5.0, 0.2)]]) == pytest.approx(tau2, abs=1e-4)
    found = PerRunValues("buoyancy.delta", runs={f"r{i}": cell for i, cell in enumerate(cells)} | {"x": (5.0, 0.2)},
                         day_of={**{f"r{i}": "d1" for i in range(len(cells))}, "x": "d2"})
    days = _day_means(found)
    assert days["d1"] == pytest.approx(day_mean, abs=1e-4)
    assert days["d2"] == 5.0  # a day of one run: its value
