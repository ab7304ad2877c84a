"""Runs whose physics is in no library (issue 12): the diagnosis says it does not know, and where;
with the matching user effect file it finds the effect, recovers it and explains the run.

The truth is ODIN with a user effect of ``problems/`` (docs/spec.md section 11) and a
hidden size; the diagnosis is run first with the shipped vehicle (every built-in
candidate, none of which has that physics), then with the effect file loaded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from odin_ocp.model.schedule import Schedule
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.runs.synthetic import synthesize

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
HULL = PROBLEMS / "compressible_hull.py"
COUPLING = PROBLEMS / "sway_yaw_coupling.py"


def dive_and_return():
    """Down 30 N for 4 s, hold, up for 3 s, hold: the depth changes both ways."""
    hold = load_vehicle().hold_force
    wrenches = np.array([[0, 0, 30.0, 0, 0, 0], [0, 0, hold, 0, 0, 0], [0, 0, -20.0, 0, 0, 0],
                         [0, 0, hold, 0, 0, 0]])
    return Schedule.from_wrenches([4.0, 8.0, 3.0, 10.0], wrenches, name="dive_and_return")


def sway_legs():
    """Sway right, stop, sway left, stop: the sway speed changes sign."""
    hold = load_vehicle().hold_force
    wrenches = np.array([[0, 12.0, hold, 0, 0, 0], [0, -12.0, hold, 0, 0, 0], [0, 0, hold, 0, 0, 0],
                         [0, -12.0, hold, 0, 0, 0], [0, 12.0, hold, 0, 0, 0], [0, 0, hold, 0, 0, 0]])
    return Schedule.from_wrenches([6.0, 3.0, 6.0, 6.0, 3.0, 6.0], wrenches, name="sway_legs")


#: (effect file, effect name, hidden parameters, schedule, channel the residual must name)
CASES = {
    "hull-heave": (HULL, "compressible_hull", {"k": 4.0}, "problems/heave_30N.yaml", "z"),
    "hull-dive": (HULL, "compressible_hull", {"k": -3.0}, dive_and_return, "z"),
    "coupling-rectangle": (COUPLING, "sway_yaw_coupling", {"c": 0.5}, "problems/rectangle_adhoc.yaml", "psi"),
    "coupling-sway": (COUPLING, "sway_yaw_coupling", {"c": -0.4}, sway_legs, "psi"),
}


def check_case(case: str, seed: int) -> None:
    path, name, hidden, schedule, channel = CASES[case]
    schedule = schedule() if callable(schedule) else schedule
    shipped = load_vehicle()
    with_file = shipped.with_effect_files([path])
    run, _ = synthesize(schedule, vehicle=with_file, effects={name: hidden}, seed=seed, name=f"{case}-{seed}")

    # Out of the library: not explained, the channel named, never "missing" as the whole answer.
    blind = diagnose([run], shipped)
    report = blind.report()
    assert report["explained"] is False, blind.verdict()
    named = [u["channel"] for u in report["unexplained"]]
    assert channel in named, (named, blind.verdict())
    assert any("fitted is NOT explained down to its noise" in line for line in blind.headline()), blind.headline()
    verdict = blind.details()
    assert verdict.startswith("The model does not explain the run down to the sensor noise")
    assert "The model is missing" not in verdict

    # With the effect file: found, recovered within 3 standard errors, explained. (Standard
    # errors fall to 0.05 % of the value here; 0.2 % is left for the fixed-step integration,
    # which differs between the truth and the fit.)
    seeing = diagnose([run], with_file)
    assert name in seeing.selected, seeing.verdict()
    fitted, stderr = seeing.final.params[name], seeing.final.stderr[name]
    for param, true in hidden.items():
        allowed = 3 * stderr[param] + 0.002 * abs(true)
        assert abs(fitted[param] - true) <= allowed, (param, fitted[param], true, stderr[param])
    assert seeing.report()["explained"] is True, seeing.verdict()
    assert name in [c["effect"] for c in seeing.report()["candidates"]]


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_physics_outside_every_library_is_not_explained_and_the_user_effect_finds_it(case):
    check_case(case, seed=7)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12, 13])
@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_out_of_library_study(case, seed):
    check_case(case, seed)
