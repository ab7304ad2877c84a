"""Diagnosis on synthetic pool runs with hidden effects (issue 6).

Each run is generated inside the test (own seed, sensor noise on) by
:func:`odin_ocp.validation.runs.synthetic.synthesize`; the hidden truth is known only to the test.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.common.errors import IdentifiabilityError
from odin_ocp.validation.runs.synthetic import synthesize
from odin_ocp.model.vehicle import load_vehicle

RECTANGLE = "problems/rectangle_adhoc.yaml"
SURGE = "problems/surge_15N.yaml"
HEAVE = "problems/heave_30N.yaml"


def yaw_steps():
    """Yaw moment of +-3 N m switching every 2 s, then rest: sharp steps in a channel measured at
    10 Hz to 0.2 deg, where a thruster delay and a lag differ (on smooth runs they fit alike)."""
    from odin_ocp.model.schedule import Schedule

    hold = load_vehicle().hold_force
    wrenches = [[0, 0, hold, 0, 0, 3.0 if k % 2 == 0 else -3.0] for k in range(6)] + [[0, 0, hold, 0, 0, 0]]
    return Schedule.from_wrenches([2.0] * 6 + [6.0], np.array(wrenches), name="yaw_steps")

#: (hidden effects, schedule, seed) per case; sizes as the seed reports them.
HIDDEN = {
    "drag": ({"drag": {"surge": 1.4, "sway": 1.4}}, RECTANGLE, 11),
    "current": ({"current": {"cx": 0.02, "cy": 0.03}}, RECTANGLE, 12),
    "thruster_gain": ({"thruster_gain": {"g3": 0.82}}, RECTANGLE, 13),
    "thruster_lag": ({"thruster_lag": {"tau": 0.5}}, RECTANGLE, 14),
    "buoyancy": ({"buoyancy": {"delta": 2.5}}, HEAVE, 15),
    "yaw_moment": ({"yaw_moment": {"n": 0.08}}, RECTANGLE, 16),
    "trim": ({"trim": {"x": 0.001}}, RECTANGLE, 17),
    "reverse_gain": ({"reverse_gain": {"r": 0.8}}, RECTANGLE, 18),
    "added_mass": ({"added_mass": {"surge": 1.4, "sway": 1.4}}, RECTANGLE, 19),
    "thruster_delay": ({"thruster_delay": {"d": 0.3}}, "yaw_steps", 20),
}


def within_tolerance(effect: str, name: str, fitted: float, true: float) -> bool:
    """Issue 6's tolerances: 10 %, or 0.5 cm/s (current), 0.05 (gain), 0.1 s (lag), 0.5 N (buoyancy);
    for the newer built-ins 0.2 mm (trim), 0.05 (reverse gain), 0.1 s (delay)."""
    if effect == "current":
        return abs(fitted - true) <= 0.005
    if effect in ("thruster_gain", "reverse_gain"):
        return abs(fitted - true) <= 0.05
    if effect in ("thruster_lag", "thruster_delay"):
        return abs(fitted - true) <= 0.1
    if effect == "trim":
        return abs(fitted - true) <= 0.0002
    if effect == "buoyancy":
        return abs(fitted - true) <= 0.5
    return abs(fitted - true) <= 0.1 * abs(true)


def model_position_error(fit, run, truth) -> float:
    """RMS 3-D distance between the fitted model's positions and the true (noise-free) ones."""
    predicted = fit.predictions[run.name][:, :3]
    true = truth["true_states"][:, :3]
    return float(np.sqrt(np.mean(np.sum((predicted - true) ** 2, axis=1))))


def check_recovered(diagnosis, effects: dict) -> None:
    final = diagnosis.final
    for effect, params in effects.items():
        assert effect in diagnosis.selected
        for name, true in params.items():
            fitted = final.params[effect][name]
            assert within_tolerance(effect, name, fitted, true), (effect, name, fitted, true)
        # Parameters not hidden stay at neutral within the same tolerances.
        settings = diagnosis.settings
        for name, fitted in final.params[effect].items():
            if name not in params:
                neutral = settings.neutral(settings.full_name(effect, name))
                assert within_tolerance(effect, name, fitted, neutral), (name, fitted)


@pytest.mark.parametrize("effect", list(HIDDEN), ids=[f"hidden-{e}" for e in HIDDEN])
def test_hidden_effect_ranks_first_is_recovered_and_error_falls(effect):
    effects, schedule, seed = HIDDEN[effect]
    run, truth = synthesize(yaw_steps() if schedule == "yaw_steps" else schedule, effects=effects, seed=seed)
    diagnosis = diagnose([run])
    assert diagnosis.candidates[0].effect == effect
    assert diagnosis.candidates[0].significant
    assert diagnosis.selected == [effect]
    check_recovered(diagnosis, effects)
    if schedule == "yaw_steps":  # the heading carries it: 0.2 deg of noise
        assert diagnosis.baseline.rmse["psi"] >= 3 * diagnosis.final.rmse["psi"]
        assert diagnosis.final.rmse["psi"] < 0.25
    else:
        before = model_position_error(diagnosis.baseline, run, truth)
        after = model_position_error(diagnosis.final, run, truth)
        assert after * 5 <= before, (before, after)
        # Against the measurements the error falls to the sensor noise (3 cm x, y; 1 cm z).
        assert diagnosis.final.position_rmse <= 0.05
        assert diagnosis.baseline.position_rmse >= 1.5 * diagnosis.final.position_rmse
    report = diagnosis.report()
    assert report["selected"][0]["effect"] == effect
    assert report["explained"] is True and report["unexplained"] == []
    assert "explains the run down to the sensor noise" in diagnosis.verdict()


def test_nominal_run_selects_nothing():
    run, _ = synthesize(RECTANGLE, seed=21)
    diagnosis = diagnose([run])
    assert diagnosis.selected == []
    assert not any(c.significant for c in diagnosis.candidates)
    assert diagnosis.report()["selected"] == []
    assert "explains" in diagnosis.verdict()
    assert diagnosis.final.position_rmse < 0.05
    assert diagnosis.explained and diagnosis.report()["unexplained"] == []


@pytest.mark.parametrize("exhaustive", [False, True], ids=["significant-refit", "exhaustive-refit"])
def test_drag_and_current_are_both_selected(exhaustive):
    effects = {"drag": {"surge": 1.35, "sway": 1.35}, "current": {"cx": -0.025, "cy": 0.015}}
    run, truth = synthesize(RECTANGLE, effects=effects, seed=22)
    diagnosis = diagnose([run], exhaustive=exhaustive)
    assert len(diagnosis.rounds) >= 2  # one effect, then the other on top
    assert sorted(diagnosis.selected) == ["current", "drag"]
    check_recovered(diagnosis, effects)
    verdict = diagnosis.verdict()
    assert "water current of 2.9 cm/s" in verdict and "35 % more drag" in verdict
    assert diagnosis.explained
    assert model_position_error(diagnosis.final, run, truth) * 5 <= model_position_error(diagnosis.baseline, run, truth)


def test_a_candidate_deferred_by_its_score_is_tried_in_the_next_round(monkeypatch):
    """Without ``exhaustive`` a round refits only the candidates still significant; one whose
    score test put it under half of a drop already reached is deferred, not refuted: the next
    round tries it again (here the current, its score made a hundredth of what it is)."""
    import importlib

    module = importlib.import_module("odin_ocp.validation.diagnosis.diagnose")
    screen = module.score_screen

    def weak_current(residuals, remaining, reference):
        scores = screen(residuals, remaining, reference)
        return {e: v / 100 if e == "current" else v for e, v in scores.items()}

    monkeypatch.setattr(module, "score_screen", weak_current)
    effects = {"drag": {"surge": 1.35, "sway": 1.35}, "current": {"cx": -0.025, "cy": 0.015},
               "buoyancy": {"delta": 1.5}}
    run, _ = synthesize(RECTANGLE, effects=effects, seed=23)
    diagnosis = diagnose([run], effects=["drag", "current", "buoyancy", "thruster_gain"], exhaustive=False)
    # Deferred in some round (round j + 2 is deferred[j]), the current is still selected, in a
    # later round; before the fix the path ended without it. Both hidden effects are found.
    rounds_deferred = [j for j, d in enumerate(diagnosis.deferred) if "current" in d]
    assert rounds_deferred, diagnosis.deferred
    first = rounds_deferred[0]
    assert {"drag", "current"} <= set(diagnosis.selected)
    assert diagnosis.selected.index("current") >= first + 2


def test_feedback_run_is_diagnosed_from_the_applied_thrusts():
    # The depth loop hides extra buoyancy from the depth channel: the commanded
    # thrusts carry the correction, and the diagnosis reads them.
    run, _ = synthesize(RECTANGLE, effects={"buoyancy": {"delta": 2.0}}, seed=29, feedback=("yaw", "depth"))
    diagnosis = diagnose([run])
    assert diagnosis.selected == ["buoyancy"]
    assert diagnosis.final.params["buoyancy"]["delta"] == pytest.approx(2.0, abs=0.5)


def test_run_with_only_the_planned_wrench():
    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.02}}, seed=30)
    run.thrusts = None  # only the plan: thrusts by minimum-norm allocation of the wrench
    diagnosis = diagnose([run], effects=["current", "drag"])
    assert diagnosis.selected == ["current"]
    assert diagnosis.final.params["current"]["cx"] == pytest.approx(0.02, abs=0.005)


def test_two_runs_check_on_held_out_run():
    effects = {"current": {"cx": 0.03, "cy": -0.01}}
    first, _ = synthesize(RECTANGLE, effects=effects, seed=23, name="rectangle_run")
    second, _ = synthesize(SURGE, effects=effects, seed=24, name="surge_run")
    diagnosis = diagnose([first, second], effects=["current", "drag", "buoyancy"])
    assert diagnosis.selected == ["current"]
    assert diagnosis.holdout is not None and diagnosis.holdout["run"] == "surge_run"
    assert diagnosis.holdout["confirmed"]
    assert diagnosis.holdout["after"] * 3 <= diagnosis.holdout["before"]
    assert "which the fit did not use" in diagnosis.verdict()


def test_lag_on_a_run_without_command_steps_cannot_be_identified():
    from odin_ocp.model.schedule import Schedule

    # One constant command: a run starts in equilibrium, so a lag never shows.
    steady = Schedule.from_wrenches([20.0], np.array([[6.0, 0, 6.5445, 0, 0, 0]]), name="steady_surge")
    run, _ = synthesize(steady, effects={"thruster_lag": {"tau": 0.5}}, seed=25)
    with pytest.raises(IdentifiabilityError, match="effect 'thruster_lag' cannot be identified from run"):
        diagnose([run], effects=["thruster_lag"])
    # Among all candidates the lag is reported as not identifiable, the others are fitted.
    diagnosis = diagnose([run])
    assert "thruster_lag" in diagnosis.not_identifiable
    assert "thruster_lag" not in [c.effect for c in diagnosis.candidates]
    assert diagnosis.selected == []


def test_horizontal_gains_cannot_be_identified_from_a_heave_run():
    from odin_ocp.validation.fitting.effect_fitter import EffectFitter

    run, _ = synthesize(HEAVE, seed=28)
    with pytest.raises(IdentifiabilityError, match="effect 'thruster_gain' cannot be identified"):
        EffectFitter([run], load_vehicle()).fit(["thruster_gain"],
                                                parameters={"thruster_gain": ["g1", "g2", "g3", "g4"]})


def test_too_short_run_cannot_identify_a_current():
    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.02}}, seed=26)
    keep = run.time <= 1.0
    short = type(run)(name="short", time=run.time[keep],
                      measured={c: v[keep] for c, v in run.measured.items()},
                      thrusts=run.thrusts[keep], wrench=run.wrench[keep])
    with pytest.raises(IdentifiabilityError, match="effect 'current' cannot be identified from run"):
        diagnose([short], effects=["current"])


def test_diagnose_json_is_exactly_the_report(tmp_path, capsys):
    from odin_ocp.cli import main
    from odin_ocp.validation.runs.run_file import write_run

    run, _ = synthesize(SURGE, effects={"buoyancy": {"delta": -2.0}}, seed=27, name="surge_buoyancy")
    path = write_run(run, tmp_path / "surge_buoyancy.csv")
    code = main(["diagnose", str(path), "--json", "--effects", "buoyancy,current,yaw_moment",
                 "--out", str(tmp_path / "out")])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"runs", "baseline", "candidates", "selected", "final", "explained", "unexplained",
                           "sensor_checks", "estimation", "method", "headline"}
    assert report["explained"] is True and report["unexplained"] == []
    # A pose run measures no rate: nothing to check the attitude against, every channel fitted.
    assert report["sensor_checks"][0]["checks"] == [] and report["sensor_checks"][0]["distrusted"] == []
    assert report["runs"] == ["surge_buoyancy"]
    assert set(report["baseline"]["rmse"]) == {"x", "y", "z", "phi", "theta", "psi"}
    first = report["candidates"][0]
    assert set(first) == {"effect", "params", "stderr", "rmse", "bic", "significant", "plausible"}
    assert first["plausible"] is True
    assert first["effect"] == "buoyancy" and first["significant"] is True
    assert abs(first["params"]["delta"] + 2.0) <= 0.5
    assert [s["effect"] for s in report["selected"]] == ["buoyancy"]
    assert report["final"]["rmse"]["z"] < 0.015
    for name in ("diagnosis.json", "verdict.txt", "rmse_steps.png", "trajectories_surge_buoyancy.png"):
        assert (tmp_path / "out" / name).exists()


# ---------------------------------------------------------------- slow study
# Every docs/spec.md section 6 effect on several schedules, sizes and noise seeds
# (``pytest -m slow tests/test_diagnose.py``); the default run keeps one case per effect above.
CASES = [
    ("drag", {"drag": {"surge": 1.3, "sway": 1.5}}, RECTANGLE),
    ("drag", {"drag": {"surge": 1.5}}, SURGE),
    ("drag", {"drag": {"heave": 1.4}}, HEAVE),
    ("current", {"current": {"cx": -0.03, "cy": 0.01}}, RECTANGLE),
    ("current", {"current": {"cx": 0.02, "cy": -0.02}}, SURGE),
    ("current", {"current": {"cx": 0.03, "cy": 0.03}}, HEAVE),
    ("thruster_gain", {"thruster_gain": {"g1": 0.85}}, RECTANGLE),
    ("thruster_gain", {"thruster_gain": {"g4": 1.15}}, SURGE),
    ("thruster_gain", {"thruster_gain": {"g6": 0.8}}, HEAVE),
    ("thruster_lag", {"thruster_lag": {"tau": 0.4}}, RECTANGLE),
    ("thruster_lag", {"thruster_lag": {"tau": 0.8}}, SURGE),
    ("thruster_lag", {"thruster_lag": {"tau": 0.5}}, HEAVE),
    ("buoyancy", {"buoyancy": {"delta": 1.5}}, RECTANGLE),
    ("buoyancy", {"buoyancy": {"delta": -2.0}}, SURGE),
    ("buoyancy", {"buoyancy": {"delta": 3.0}}, HEAVE),
    ("yaw_moment", {"yaw_moment": {"n": 0.1}}, RECTANGLE),
    ("yaw_moment", {"yaw_moment": {"n": 0.1}}, SURGE),
    ("yaw_moment", {"yaw_moment": {"n": -0.08}}, HEAVE),
]


def _id(case, seed):
    effect, effects, schedule = case
    values = ",".join(f"{k}={v:g}" for params in effects.values() for k, v in params.items())
    return f"{effect}[{values}]-{schedule.split('/')[-1].split('.')[0]}-seed{seed}"


PARAMS = [(case, seed) for case in CASES for seed in (101, 202)]


@pytest.mark.slow
@pytest.mark.parametrize("case,seed", PARAMS, ids=[_id(c, s) for c, s in PARAMS])
def test_hidden_effect_matrix(case, seed):
    effect, effects, schedule = case
    run, truth = synthesize(schedule, effects=effects, seed=seed)
    diagnosis = diagnose([run])
    if effect == "thruster_lag" and diagnosis.selected == ["thruster_delay"]:
        # Smooth commands: a delay fits as well, and the verdict says the runs cannot tell.
        assert "cannot tell a thruster delay" in diagnosis.verdict() and "thruster lag of" in diagnosis.verdict()
        return
    assert diagnosis.candidates[0].effect == effect, [c.effect for c in diagnosis.candidates]
    assert diagnosis.selected == [effect]
    check_recovered(diagnosis, effects)
    assert diagnosis.explained, diagnosis.verdict()
    before = model_position_error(diagnosis.baseline, run, truth)
    after = model_position_error(diagnosis.final, run, truth)
    assert after * 5 <= before or before < 0.01, (before, after)


@pytest.mark.slow
@pytest.mark.parametrize("schedule", [RECTANGLE, SURGE, HEAVE], ids=["rectangle", "surge", "heave"])
@pytest.mark.parametrize("seed", [301, 302, 303])
def test_nominal_runs_select_nothing(schedule, seed):
    run, _ = synthesize(schedule, seed=seed)
    diagnosis = diagnose([run])
    assert diagnosis.selected == [] and diagnosis.explained, diagnosis.verdict()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [401, 402])
def test_drag_and_current_on_a_surge_and_a_rectangle_run(seed):
    # One straight surge alone cannot tell a current along x from surge drag (nor
    # either from a thruster-gain pattern); with a rectangle run as well it can.
    effects = {"drag": {"surge": 1.4}, "current": {"cx": 0.02, "cy": 0.01}}
    surge, _ = synthesize(SURGE, effects=effects, seed=seed, name="surge")
    rectangle, _ = synthesize(RECTANGLE, effects=effects, seed=seed + 1, name="rectangle")
    diagnosis = diagnose([surge, rectangle])
    assert sorted(diagnosis.selected) == ["current", "drag"]
    check_recovered(diagnosis, effects)
    assert diagnosis.holdout["confirmed"]


@pytest.mark.parametrize("seed", [1, 2], ids=["seed-1", "seed-2"])
def test_effect_masked_by_another_is_still_found(seed):
    """Under a yaw loop a weak thruster dominates the heading residual and a current is
    not significant on its own; once the gain is in, the current is the next effect."""
    effects = {"thruster_gain": {"g2": 0.85}, "current": {"cx": 0.02, "cy": 0.01}}
    run, truth = synthesize(RECTANGLE, effects=effects, seed=seed, feedback=("yaw",))
    diagnosis = diagnose([run])
    assert sorted(diagnosis.selected) == ["current", "thruster_gain"]
    check_recovered(diagnosis, effects)
    assert diagnosis.explained, diagnosis.verdict()
    assert model_position_error(diagnosis.final, run, truth) * 5 <= model_position_error(diagnosis.baseline, run, truth)


@pytest.mark.parametrize("seed", [41, 42, 43])
def test_candidates_the_score_test_screens_out_would_not_have_been_significant(seed):
    """Rao's score test skips refits in the stepwise rounds: refitting them confirms the skip."""
    from odin_ocp.validation.fitting.effect_fitter import EffectFitter
    from odin_ocp.validation.diagnosis.significance import assess

    effects = {"drag": {"surge": 1.3, "sway": 1.3}, "current": {"cx": 0.015, "cy": -0.02}}
    run, _ = synthesize(RECTANGLE, effects=effects, seed=seed)
    diagnosis = diagnose([run])
    assert sorted(diagnosis.selected) == ["current", "drag"]
    assert diagnosis.screened and all(v <= 0 for s in diagnosis.screened for v in s.values())
    problem = EffectFitter([run], load_vehicle())
    for round_index, screened in enumerate(diagnosis.screened):
        reference = diagnosis.steps[round_index]
        selected = diagnosis.selected[:round_index + 1]
        for effect in screened:
            try:
                fit = problem.fit(selected + [effect], warm=reference)
            except IdentifiabilityError:
                continue
            assert not assess(effect, fit, reference, problem.settings).significant, (round_index, effect)


def test_a_delay_and_a_lag_are_told_apart_on_sharp_steps():
    for hidden, other in (({"thruster_delay": {"d": 0.3}}, "thruster_lag"), ({"thruster_lag": {"tau": 0.3}}, "thruster_delay")):
        run, _ = synthesize(yaw_steps(), effects=hidden, seed=51)
        diagnosis = diagnose([run])
        (effect,) = hidden
        assert diagnosis.selected == [effect] and diagnosis.explained
        bic = {c.effect: c.fit.bic for c in diagnosis.candidates}
        assert bic[other] - bic[effect] > 100  # not a close call
        assert "cannot tell" not in diagnosis.verdict()


def test_a_delay_on_smooth_commands_is_named_beside_the_lag_it_looks_like():
    run, _ = synthesize(RECTANGLE, effects={"thruster_delay": {"d": 0.3}}, seed=52)
    diagnosis = diagnose([run])
    assert diagnosis.selected[0] in ("thruster_lag", "thruster_delay")
    assert "These runs cannot tell a thruster" in diagnosis.verdict()
    assert "thruster lag of 0.3" in diagnosis.verdict() and "thruster delay of 0.3" in diagnosis.verdict()


# ---------------------------------------------------------------- the newer built-ins, slow study
NEW_CASES = [
    ("trim", {"trim": {"x": 0.001}}, RECTANGLE),
    ("trim", {"trim": {"x": -0.0008, "y": 0.0005}}, SURGE),
    ("trim", {"trim": {"y": 0.001}}, HEAVE),
    ("reverse_gain", {"reverse_gain": {"r": 0.8}}, RECTANGLE),
    ("reverse_gain", {"reverse_gain": {"r": 0.75}}, SURGE),
    ("reverse_gain", {"reverse_gain": {"r": 0.8}}, HEAVE),
    ("added_mass", {"added_mass": {"surge": 1.4, "sway": 1.4}}, RECTANGLE),
    ("added_mass", {"added_mass": {"heave": 1.5}}, HEAVE),
    ("thruster_delay", {"thruster_delay": {"d": 0.3}}, "yaw_steps"),
    ("thruster_delay", {"thruster_delay": {"d": 0.5}}, "yaw_steps"),
]
NEW_PARAMS = [(case, seed) for case in NEW_CASES for seed in (101, 202, 303)]


@pytest.mark.slow
@pytest.mark.parametrize("case,seed", NEW_PARAMS, ids=[_id(c, s) for c, s in NEW_PARAMS])
def test_newer_builtin_matrix(case, seed):
    effect, effects, schedule = case
    run, _ = synthesize(yaw_steps() if schedule == "yaw_steps" else schedule, effects=effects, seed=seed)
    diagnosis = diagnose([run])
    assert diagnosis.selected == [effect], diagnosis.verdict()
    check_recovered(diagnosis, effects)
    assert diagnosis.explained, diagnosis.verdict()


#: Pairs of effects, old and new, each on a schedule that separates them.
PAIRS = [
    ({"trim": {"x": 0.001}, "current": {"cx": 0.02, "cy": -0.01}}, RECTANGLE),
    ({"trim": {"y": 0.0008}, "thruster_gain": {"g2": 0.85}}, RECTANGLE),
    ({"added_mass": {"surge": 1.4, "sway": 1.4}, "current": {"cx": 0.02, "cy": 0.02}}, RECTANGLE),
    ({"thruster_lag": {"tau": 0.4}, "buoyancy": {"delta": 1.5}}, HEAVE),
    ({"thruster_delay": {"d": 0.3}, "yaw_moment": {"n": 0.05}}, "yaw_steps"),
    ({"reverse_gain": {"r": 0.8}, "thruster_delay": {"d": 0.3}}, "yaw_steps"),
]
PAIR_PARAMS = [(pair, seed) for pair in PAIRS for seed in (1, 2)]


def _pair_id(pair, seed):
    effects, schedule = pair
    return f"{'+'.join(effects)}-{schedule.split('/')[-1].split('.')[0]}-seed{seed}"


@pytest.mark.slow
@pytest.mark.parametrize("pair,seed", PAIR_PARAMS, ids=[_pair_id(p, s) for p, s in PAIR_PARAMS])
def test_pairs_of_effects(pair, seed):
    effects, schedule = pair
    run, _ = synthesize(yaw_steps() if schedule == "yaw_steps" else schedule, effects=effects, seed=seed)
    diagnosis = diagnose([run])
    assert sorted(diagnosis.selected) == sorted(effects), diagnosis.verdict()
    check_recovered(diagnosis, effects)
    assert diagnosis.explained, diagnosis.verdict()
