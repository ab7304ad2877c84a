"""Residual signatures of the new built-in effects (trim, reverse_gain, added_mass,
thruster_delay): each fires alone, with its size, on runs that hold it, and a delay is
told from a lag on a run with fast (yaw) steps. Runs made here from seeds."""

import re

import numpy as np
import pytest

from odin_ocp.model.schedule import Schedule
from odin_ocp.validation.comparison.compare import compare_run
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import PROBLEMS, wrench

RECTANGLE = PROBLEMS / "rectangle_adhoc.yaml"
SURGE = PROBLEMS / "surge_15N.yaml"


def yaw_steps(vehicle, torque=2.5, force=10.0):
    """Holds between yaw-torque and surge steps: the yaw motion (time constant 0.34 s) shows
    the shape of the thrust's rise, where a lag and a delay differ."""
    h = vehicle.hold_force
    rest = wrench(F3=h)
    return Schedule.from_wrenches(
        [3, 4, 3, 4, 3, 4, 3, 4, 3],
        [rest, wrench(F3=h, tau3=torque), rest, wrench(F3=h, tau3=-torque), rest, wrench(F3=h, F1=force), rest,
         wrench(F3=h, F1=-force), rest], name="yaw_steps")


def _fired(vehicle, schedule, effects, seed, feedback=()):
    run, _ = synthesize(schedule, vehicle, effects=effects, seed=seed, feedback=feedback)
    return {s.effect: s for s in compare_run(run, vehicle).signatures}


CASES = [
    # effect, hidden parameters, schedule, seed, {short name: tolerance}
    ("trim", {"x": 0.001}, RECTANGLE, 3, {"x": 2e-5}),
    ("trim", {"y": -0.0007}, RECTANGLE, 4, {"y": 2e-5}),
    ("trim", {"x": -0.0004}, SURGE, 5, {"x": 2e-5}),
    ("reverse_gain", {"r": 0.7}, RECTANGLE, 3, {"r": 0.01}),
    ("reverse_gain", {"r": 0.85}, SURGE, 6, {"r": 0.01}),
    ("added_mass", {"surge": 1.6}, SURGE, 3, {"surge": 0.1}),
    ("added_mass", {"surge": 1.5, "sway": 1.5}, RECTANGLE, 7, {"surge": 0.1, "sway": 0.1}),
]


@pytest.mark.parametrize("effect, params, schedule, seed, tolerance", CASES,
                         ids=[f"{c[0]}-{c[2].stem}-{c[3]}" for c in CASES])
def test_new_effect_fires_alone_with_its_size(vehicle, effect, params, schedule, seed, tolerance):
    fired = _fired(vehicle, schedule, {effect: params}, seed)
    assert set(fired) == {effect}, {e: s.evidence for e, s in fired.items()}
    for name, tol in tolerance.items():
        assert fired[effect].params[name] == pytest.approx(params[name], abs=tol)
    assert fired[effect].explained > 0.8 and fired[effect].evidence


def test_trim_evidence_names_the_offset_and_its_side(vehicle):
    evidence = _fired(vehicle, RECTANGLE, {"trim": {"x": 0.001}}, 8)["trim"].evidence
    offset = float(re.search(r"steady offset of ([-+0-9.]+) deg", evidence).group(1))
    assert offset == pytest.approx(np.degrees(np.arctan(-0.001 * 126.55 * 9.81 / 12.48)), abs=0.3)
    assert "1.00 mm forward of the centre of buoyancy" in evidence


@pytest.mark.parametrize("seed", [11, 12])
@pytest.mark.parametrize("effect, params, key", [("thruster_delay", {"d": 0.4}, "d"),
                                                 ("thruster_lag", {"tau": 0.5}, "tau"),
                                                 ("thruster_delay", {"d": 0.25}, "d"),
                                                 ("thruster_lag", {"tau": 0.3}, "tau")],
                         ids=["delay0.4", "lag0.5", "delay0.25", "lag0.3"])
def test_delay_and_lag_are_told_apart_on_yaw_steps(vehicle, effect, params, key, seed):
    fired = _fired(vehicle, yaw_steps(vehicle), {effect: params}, seed)
    assert set(fired) == {effect}, {e: s.evidence for e, s in fired.items()}
    assert fired[effect].params[key] == pytest.approx(params[key], abs=0.03)
    assert "cannot tell" not in fired[effect].evidence


@pytest.mark.parametrize("seed", [13, 14])
def test_nominal_step_run_fires_nothing(vehicle, seed):
    assert _fired(vehicle, yaw_steps(vehicle), {}, seed) == {}
