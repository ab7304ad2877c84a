"""Runs a diagnosis must not take at face value (issue 13): repeats, impossible inputs, wrong units,
too few samples; and ``fit`` agreeing with ``diagnose`` on the same effects."""

from __future__ import annotations

import re

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.diagnosis.named_fits import fit_named_effects
from odin_ocp.validation.runs.run_file import write_run
from odin_ocp.validation.runs.synthetic import synthesize

RECTANGLE = "problems/rectangle_adhoc.yaml"


def rmse_changes_agree_with_their_verbs(text: str) -> None:
    """Every "falls from A to B" has B < A, every "rises from A to B" B > A."""
    for verb, before, after in re.findall(r"(falls|rises) from ([0-9.]+) (?:m|deg) to ([0-9.]+)", text):
        assert (float(after) < float(before)) == (verb == "falls"), (verb, before, after, text)


def test_the_same_run_twice_is_used_once_and_is_no_independent_check(tmp_path, capsys):
    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.02, "cy": 0.01}}, seed=61, name="pool")
    diagnosis = diagnose([run, run], effects=["current", "drag"])
    assert diagnosis.runs == ["pool"] and diagnosis.holdout is None
    assert diagnosis.selected == ["current"]
    verdict = diagnosis.verdict()
    assert "Note: run 'pool' holds the same samples as run 'pool': used once." in verdict
    assert "No independent check: every run given is the same run." in verdict
    assert "which the fit did not use" not in verdict and "confirmed" not in verdict
    # Through the command line, with the file given twice.
    path = write_run(run, tmp_path / "pool.csv")
    assert main(["diagnose", str(path), str(path), "--effects", "current,drag", "--no-figures",
                 "--out", str(tmp_path / "d")]) == 0
    out = capsys.readouterr().out
    assert "No independent check" in out and "(confirmed)" not in out


def test_inputs_beyond_the_thruster_limits_are_warned_and_the_verdict_is_consistent(tmp_path, capsys):
    vehicle = load_vehicle()
    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.02}}, seed=62, name="overdriven")
    run.thrusts = run.thrusts.copy()
    run.thrusts[:, 0] = 500.0
    diagnosis = diagnose([run], vehicle)
    # The verdict opens with its headline; the details open with the warning.
    assert diagnosis.verdict().startswith("\n".join(diagnosis.headline()))
    verdict = diagnosis.details()
    limit = f"{vehicle.thrust_forward[0]:.3g} N forward limit"
    assert verdict.startswith(f"Warning: run 'overdriven' commands thruster 1 up to 500 N, beyond its {limit}")
    rmse_changes_agree_with_their_verbs(verdict)
    # The gain that soaks the 500 N up (at its bound) is flagged and not the answer.
    gain = next(c for c in diagnosis.candidates if c.effect == "thruster_gain")
    assert not gain.plausible and any("at its bound" in f for f in gain.flags)
    assert "thruster_gain" not in diagnosis.selected
    assert diagnosis.report()["explained"] is False
    # fit warns on stderr, names the flag, and still writes the file it was asked for.
    path = write_run(run, tmp_path / "overdriven.csv")
    assert main(["fit", str(path), "--effect", "thruster_gain", "--out", str(tmp_path / "v")]) == 0
    err = capsys.readouterr().err
    assert f"beyond its {limit}" in err
    assert re.search(r"not physics: thruster_gain\.g1 = 1\.7, at its bound", err), err


def test_the_verdict_says_rises_when_an_effect_trades_position_for_attitude():
    from odin_ocp.validation.diagnosis.verdict import Diagnosis

    run, _ = synthesize(RECTANGLE, effects={"thruster_gain": {"g3": 0.82}}, seed=13)
    diagnosis = diagnose([run], effects=["thruster_gain"])
    # Swap the fits: the "final" model is now worse in position than the baseline.
    worse = Diagnosis(runs=diagnosis.runs, baseline=diagnosis.final, candidates=diagnosis.candidates,
                      not_identifiable={}, steps=[diagnosis.baseline], selected=[],
                      adequacy=diagnosis.adequacy)
    worse.selected = []
    text = worse._change_words()
    assert text.startswith("the position RMSE rises from")
    rmse_changes_agree_with_their_verbs(text)


def test_positions_in_the_wrong_unit_are_refused(tmp_path, capsys):
    run, _ = synthesize(RECTANGLE, seed=63, name="scaled")
    run.measured["x"] = run.measured["x"] * 1e12
    with pytest.raises(OdinError, match=r"run 'scaled': x reaches \d\.\d+e\+12 m, not a pool run in metres"):
        diagnose([run])
    path = write_run(run, tmp_path / "scaled.csv")
    assert main(["diagnose", str(path), "--out", str(tmp_path / "d")]) == 1
    err = capsys.readouterr().err.strip()
    # The run reader refuses it first, naming the line and column.
    assert "column 2 ('x'): 1.80112e+10 m is beyond any plausible value" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "d").exists()


def test_compare_refuses_a_run_of_two_rows(tmp_path, capsys):
    run, _ = synthesize(RECTANGLE, seed=64, name="tiny")
    keep = slice(0, 2)
    tiny = type(run)(name="tiny", time=run.time[keep], measured={c: v[keep] for c, v in run.measured.items()},
                     thrusts=run.thrusts[keep], wrench=run.wrench[keep])
    path = write_run(tiny, tmp_path / "tiny.csv")
    assert main(["compare", str(path), "--out", str(tmp_path / "c")]) == 1
    err = capsys.readouterr().err.strip()
    assert "tiny.csv: run too short: 2 samples" in err  # the run reader refuses it first
    assert len(err.splitlines()) == 1 and not (tmp_path / "c").exists()


def test_fit_gives_the_numbers_diagnose_gives_on_the_same_effects(tmp_path, capsys):
    """The demo's run (surge, then rest): current and drag confound; fit once dropped current.cx."""
    from odin_ocp.demo import HIDDEN, SEED, pool_schedule
    from odin_ocp.model.schedule import Schedule

    vehicle = load_vehicle()
    # The demo's minimum-time surge: 15 N forward, then 15 N reverse (the analytic switch times).
    bang_bang = Schedule.from_wrenches([15.030366, 2.927447], np.array([[15.0, 0, vehicle.hold_force, 0, 0, 0],
                                                                       [-15.0, 0, vehicle.hold_force, 0, 0, 0]]),
                                       name="demo_surge")
    schedule = pool_schedule(bang_bang, vehicle)
    run, _ = synthesize(schedule, vehicle=vehicle, effects=HIDDEN, seed=SEED, name="pool_run")
    diagnosis = diagnose([run], vehicle)
    assert sorted(diagnosis.selected) == ["current", "drag"]
    _, fit, order = fit_named_effects([run], vehicle, ["drag", "current"])
    assert order == diagnosis.selected
    final = diagnosis.final
    for effect in ("current", "drag"):
        assert set(fit.params[effect]) == set(final.params[effect])
        for name, value in final.params[effect].items():
            assert abs(fit.params[effect][name] - value) <= 0.1 * final.stderr[effect][name], (effect, name)
    # The hidden truth within 3 standard errors.
    assert abs(fit.params["current"]["cx"] - HIDDEN["current"]["cx"]) <= 3 * fit.stderr["current"]["cx"]
    assert abs(fit.params["drag"]["surge"] - HIDDEN["drag"]["surge"]) <= 3 * fit.stderr["drag"]["surge"]
    path = write_run(run, tmp_path / "pool_run.csv")
    assert main(["fit", str(path), "--effect", "current", "--effect", "drag",
                 "--out", str(tmp_path / "fitted")]) == 0
    printed = capsys.readouterr().out
    assert f"cx = {fit.params['current']['cx']:.4g}" in printed
    assert f"surge = {fit.params['drag']['surge']:.4g}" in printed
