"""Residual signatures: each hidden effect of docs/spec.md section 6, at a size the seed reports,
is seen well above noise and only its own signature fires (runs made here from seeds)."""

import re

import numpy as np
import pytest

from odin_ocp.validation.comparison.compare import compare_run
from odin_ocp.validation.comparison.signatures import EFFECT_ORDER
from odin_ocp.model.schedule import Schedule
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import PROBLEMS

# effect, its hidden parameters, the parameter checked and its tolerance, the channels that show it
CASES = [
    ("drag", {"surge": 1.4, "sway": 1.4, "heave": 1.4}, "surge", 0.05, ("x",)),
    ("current", {"cx": 0.02, "cy": -0.015}, "cx", 0.003, ("x", "y")),
    ("thruster_gain", {"g3": 0.82}, "g3", 0.03, ("psi",)),
    ("buoyancy", {"delta": 3.0}, "delta", 0.3, ("z",)),
    ("yaw_moment", {"n": 0.15}, "n", 0.015, ("psi",)),
    ("thruster_lag", {"tau": 0.5}, "tau", 0.06, ("x",)),
]
NOISE = {"x": 0.03, "y": 0.03, "z": 0.01, "phi": 0.2, "theta": 0.2, "psi": 0.2}


def _check(vehicle, schedule, effect, params, key, tolerance, channels, seed, feedback=()):
    run, truth = synthesize(schedule, vehicle, effects={effect: params}, seed=seed, feedback=feedback)
    comparison = compare_run(run, vehicle)
    rmse = comparison.rmse()
    # Well above noise in the channels that show the effect.
    assert max(rmse[c] / NOISE[c] for c in channels) > 2.5, rmse
    fired = {s.effect: s for s in comparison.signatures}
    if _lag_or_delay_unresolved(fired, effect):
        # A run that cannot tell a lag from a delay must say so and report both, each with its size.
        signature = fired[effect]
        assert signature.params[key] == pytest.approx(params[key], abs=tolerance)
        assert signature.explained > 0.6
        quiet = [s for s in comparison.checks if not s.fired]
        assert len(quiet) == len(EFFECT_ORDER) - 2 and all(s.evidence.startswith("quiet") for s in quiet)
        return signature
    assert set(fired) == {effect}, {e: s.evidence for e, s in fired.items()}
    signature = fired[effect]
    assert signature.params[key] == pytest.approx(params[key], abs=tolerance)
    assert signature.explained > 0.6 and signature.evidence
    quiet = [s for s in comparison.checks if not s.fired]
    assert len(quiet) == len(EFFECT_ORDER) - 1 and all(s.evidence.startswith("quiet") for s in quiet)
    return signature


def _lag_or_delay_unresolved(fired, effect):
    """Whether ``fired`` is the verdict "lag or delay, this run cannot tell" for a hidden lag or delay:
    both fired, nothing else, each naming the other and saying the run cannot tell them apart."""
    pair = {"thruster_lag", "thruster_delay"}
    if effect not in pair or set(fired) != pair:
        return False
    for name, other in (("thruster_lag", "thruster_delay"), ("thruster_delay", "thruster_lag")):
        assert "cannot tell a lag from a delay" in fired[name].evidence, fired[name].evidence
        assert f"but {other} " in fired[name].evidence
    return True


@pytest.mark.parametrize("effect, params, key, tolerance, channels", CASES, ids=[c[0] for c in CASES])
def test_each_effect_fires_alone_on_the_rectangle(vehicle, effect, params, key, tolerance, channels):
    _check(vehicle, PROBLEMS / "rectangle_adhoc.yaml", effect, params, key, tolerance, channels, seed=21)


SURGE_CASES = [c if c[0] != "drag" else ("drag", {"surge": 1.3}, "surge", 0.05, ("x",)) for c in CASES]


@pytest.mark.parametrize("effect, params, key, tolerance, channels", SURGE_CASES, ids=[c[0] for c in SURGE_CASES])
def test_each_effect_fires_alone_on_the_surge_run_with_yaw_loop(vehicle, effect, params, key, tolerance, channels):
    """The seed's surge run had its yaw loop on: the recorded thrusts hold its corrections."""
    _check(vehicle, PROBLEMS / "surge_15N.yaml", effect, params, key, tolerance, channels, seed=22,
           feedback=["yaw"])


@pytest.mark.parametrize("effect, params, key, tolerance, channels", [
    ("drag", {"heave": 1.35}, "heave", 0.05, ("z",)),
    ("buoyancy", {"delta": -2.0}, "delta", 0.3, ("z",)),
    ("thruster_gain", {"g6": 0.85}, "g6", 0.03, ("phi", "theta")),
    ("thruster_lag", {"tau": 0.5}, "tau", 0.05, ("z",)),
], ids=["drag_heave", "buoyancy_heavier", "weak_vertical_thruster", "lag"])
def test_dive_effects_fire_alone(vehicle, effect, params, key, tolerance, channels):
    _check(vehicle, PROBLEMS / "heave_30N.yaml", effect, params, key, tolerance, channels, seed=23)


def test_lag_shows_after_frequent_command_steps(vehicle):
    """A 0.5 s lag is subtle on slow open-loop runs; a schedule stepping every 2 s
    (surge and yaw moment alternating) makes it plain, mostly in the heading."""
    h = vehicle.hold_force
    zigzag = Schedule.from_wrenches([2.0] * 10, [[8 * (-1) ** k, 0, h, 0, 0, (-1) ** k] for k in range(10)],
                                    name="zigzag")
    signature = _check(vehicle, zigzag, "thruster_lag", {"tau": 0.5}, "tau", 0.03, ("psi",), seed=24)
    assert "command steps" in signature.evidence and "in the second after them" in signature.evidence


def test_two_effects_at_once_both_fire(vehicle):
    """Drag and a current together (the seed suspected both): both found, with their sizes."""
    run, _ = synthesize(PROBLEMS / "rectangle_adhoc.yaml", vehicle, seed=25, feedback=["yaw"],
                        effects={"drag": {"surge": 1.4, "sway": 1.4}, "current": {"cx": 0.02, "cy": 0.01}})
    fired = {s.effect: s for s in compare_run(run, vehicle).signatures}
    assert set(fired) == {"drag", "current"}
    assert fired["drag"].params["surge"] == pytest.approx(1.4, abs=0.05)
    assert fired["drag"].params["sway"] == pytest.approx(1.4, abs=0.05)
    assert fired["current"].params["cx"] == pytest.approx(0.02, abs=0.003)
    assert fired["current"].params["cy"] == pytest.approx(0.01, abs=0.003)


def test_evidence_speaks_in_plain_words(vehicle):
    run, _ = synthesize(PROBLEMS / "heave_30N.yaml", vehicle, seed=26, effects={"current": {"cx": 0.03}})
    (current,) = compare_run(run, vehicle).signatures
    assert re.search(r"drifts at (2\.[89]|3\.[0-2]) cm/s towards (35[7-9]|[0-3]) deg in the earth frame, linear in time",
                     current.evidence), current.evidence
    assert "with no horizontal thrust" in current.evidence
    run, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, seed=27, effects={"drag": {"surge": 1.4}})
    (drag,) = compare_run(run, vehicle).signatures
    assert "the model overshoots the distance" in drag.evidence
    run, _ = synthesize(PROBLEMS / "surge_15N.yaml", vehicle, seed=28, effects={"yaw_moment": {"n": 0.2}})
    (moment,) = compare_run(run, vehicle).signatures
    assert "with no yaw command in the plan" in moment.evidence


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(30, 36))
@pytest.mark.parametrize("schedule, feedback", [("rectangle_adhoc", ()), ("surge_15N", ("yaw",)),
                                                ("heave_30N", ("depth",))],
                         ids=["rectangle", "surge_yaw_loop", "heave_depth_loop"])
def test_signature_sweep_over_seeds(vehicle, schedule, feedback, seed):
    """Every effect and the clean run, six seeds, three schedules, with and without loops."""
    rng = np.random.default_rng(seed)
    cases = {
        None: {},
        "drag": {"drag": {d: rng.uniform(1.3, 1.5) for d in ("surge", "sway", "heave")}},
        "current": {"current": {"cx": rng.uniform(0.015, 0.04) * rng.choice([-1, 1]),
                                "cy": rng.uniform(-0.02, 0.02)}},
        "buoyancy": {"buoyancy": {"delta": rng.uniform(1.5, 4.0) * rng.choice([-1, 1])}},
        "yaw_moment": {"yaw_moment": {"n": rng.uniform(0.08, 0.3) * rng.choice([-1, 1])}},
        "thruster_lag": {"thruster_lag": {"tau": rng.uniform(0.4, 0.6)}},
    }
    if schedule != "heave_30N":
        cases["thruster_gain"] = {"thruster_gain": {f"g{rng.integers(1, 5)}": rng.uniform(0.8, 0.85)}}
    for expected, effects in cases.items():
        run, _ = synthesize(PROBLEMS / f"{schedule}.yaml", vehicle, effects=effects, seed=seed, feedback=feedback)
        signatures = {s.effect: s for s in compare_run(run, vehicle).signatures}
        if _lag_or_delay_unresolved(signatures, expected):
            # Smooth commands: a lag and a delay fit within noise of each other; both are
            # reported, and the lag's size is the hidden one.
            assert signatures[expected].params["tau"] == pytest.approx(effects[expected]["tau"], abs=0.1)
            continue
        fired = set(signatures)
        assert fired == ({expected} if expected else set()), (expected, effects, fired)


def test_three_effects_at_once_all_fire(vehicle):
    """Drag, one weak thruster and extra buoyancy on the open-loop rectangle."""
    effects = {"drag": {"surge": 1.3, "sway": 1.3}, "thruster_gain": {"g3": 0.85}, "buoyancy": {"delta": 2.0}}
    run, _ = synthesize(PROBLEMS / "rectangle_adhoc.yaml", vehicle, seed=5, effects=effects)
    fired = {s.effect: s.params for s in compare_run(run, vehicle).signatures}
    assert set(fired) == set(effects)
    assert fired["drag"]["surge"] == pytest.approx(1.3, abs=0.03)
    assert fired["drag"]["sway"] == pytest.approx(1.3, abs=0.03)
    assert fired["thruster_gain"] == {"g3": pytest.approx(0.85, abs=0.01)}
    assert fired["buoyancy"]["delta"] == pytest.approx(2.0, abs=0.1)
