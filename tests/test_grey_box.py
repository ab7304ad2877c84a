"""Grey-box parameters by name, multiple shooting over segments, the Huber loss and runs left out
(docs/validation.md, "Real runs"): on synthetic runs of the 2016 BlueROV shaped like its real ones
(body rates at 200 Hz, attitude and depth at 10 Hz, six thrusters), with hidden vehicle values."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.diagnosis.named_fits import fit_supported_effects
from odin_ocp.validation.fitting.effect_fitter import fitted_vehicle
from odin_ocp.validation.fitting.residuals import huber
from odin_ocp.validation.runs.checks import split_into_segments

from .conftest import PROBLEMS, hidden_truth_runs

BLUEROV = PROBLEMS / "bluerov_2016.yaml"
#: Steps of roll, pitch and yaw moment, held a few seconds each, as the 2016 pitch_roll and
#: all runs drive the vertical thrusters and the horizontal pair.
TUMBLE = {"name": "roll_pitch_yaw_steps", "arcs": [
    {"duration": 1, "wrench": {"tau1": 0}}, {"duration": 2, "wrench": {"tau1": 2.0}},
    {"duration": 2, "wrench": {"tau1": -2.0}}, {"duration": 2, "wrench": {"tau2": 2.5}},
    {"duration": 2, "wrench": {"tau2": -2.5}}, {"duration": 2, "wrench": {"tau3": 3.0}},
    {"duration": 2, "wrench": {"tau1": 1.5, "tau2": -1.5, "tau3": -3.0}}, {"duration": 2, "wrench": {"tau1": 0}}]}
#: The hidden truth: 40 % more linear roll damping, 20 % less pitch inertia than the file says.
HIDDEN = {"drag.linear.roll": 0.8842 * 1.4, "inertia.pitch": 0.7987 * 0.8}


@pytest.fixture(scope="module")
def tumble_runs(bluerov, tmp_path_factory):
    """Two runs of the schedule (seeds 1 and 2) on the vehicle with the hidden values, written as files."""
    return hidden_truth_runs(TUMBLE, bluerov, HIDDEN, tmp_path_factory.mktemp("tumble"), "tumble")


def test_fit_recovers_hidden_vehicle_values_by_name(bluerov, tumble_runs):
    runs, _ = tumble_runs
    nominal, fit, order, unsupported = fit_supported_effects(runs[:1], bluerov, list(HIDDEN))
    assert not unsupported and sorted(order) == sorted(HIDDEN)
    for name, truth in HIDDEN.items():
        value, error = fit.params[name]["value"], fit.stderr[name]["value"]
        assert abs(value - truth) <= 2 * error, (name, value, error, truth)
        # The file's value is far outside: the runs moved it.
        assert abs(bluerov.values[name] - truth) > 20 * error
    # The fitted vehicle holds the values in its own fields, and the record names them.
    fitted = fitted_vehicle(bluerov, fit, date="2026-01-01T00:00:00Z")
    document = yaml.safe_load(fitted.to_yaml())
    assert document["drag"]["linear"]["roll"] == pytest.approx(fit.params["drag.linear.roll"]["value"])
    assert document["inertia"]["pitch"] == pytest.approx(fit.params["inertia.pitch"]["value"])
    assert "drag.linear.roll" not in document["effects"]
    assert document["fitted"][-1]["parameters"] == sorted(HIDDEN)
    assert fitted.values["inertia.pitch"] == pytest.approx(fit.params["inertia.pitch"]["value"])


@pytest.mark.parametrize("loss", ["l2", "huber"])
def test_segments_restarted_from_the_measured_state_recover_them_too(bluerov, tumble_runs, loss):
    """Each 3 s segment starts from its own first samples (a line through them: it starts in
    motion); their noise is not in the standard errors, so the check is relative: within 3 %,
    where the file is 25 % and more off."""
    runs, _ = tumble_runs
    _, fit, _, _ = fit_supported_effects(runs[:1], bluerov, list(HIDDEN), segments=3.0, loss=loss,
                                         channels=("p", "q", "r"))
    for name, truth in HIDDEN.items():
        assert fit.params[name]["value"] == pytest.approx(truth, rel=0.03)
        assert abs(bluerov.values[name] - truth) > 0.2 * truth


def test_validation_run_left_out_is_predicted_from_its_own_start(bluerov, tumble_runs):
    runs, _ = tumble_runs
    diagnosis = diagnose(runs[:1], bluerov, effects=list(HIDDEN), channels=("p", "q", "r"), validate=runs[1:])
    assert sorted(diagnosis.selected) == sorted(HIDDEN)
    entry = diagnosis.report()["validation"][0]
    assert entry["run"] == "tumble_2"
    # The left-out run: the nominal model misses it, the fitted one reaches its noise.
    for channel in ("p", "q"):
        assert entry["baseline"]["fit_percent"][channel] < 85 < entry["final"]["fit_percent"][channel]
    assert entry["explained"] is True
    assert "validation runs are explained too" in diagnosis.verdict()
    # A model that cannot fix it (the wrong parameter) leaves the run far above its noise: never explained.
    wrong = diagnose(runs[:1], bluerov, effects=["drag.linear.yaw"], channels=("p", "q", "r"), validate=runs[1:])
    assert wrong.report()["validation"][0]["explained"] is False
    assert "The validation run 'tumble_2' is NOT explained down to the noise: run 'tumble_2': " in wrong.verdict()


def test_segments_cut_where_the_command_is_steady(tumble_runs):
    run = tumble_runs[0][0]
    parts = split_into_segments([run], 3.0)
    duration = run.time[-1] - run.time[0]
    assert len(parts) == round(duration / 3.0)
    assert [p.name for p in parts[:2]] == ["tumble_1_seg1", "tumble_1_seg2"]
    assert sum(len(p.time) for p in parts) == len(run.time)
    # Every cut lies where the command has been steady for a while (the arcs switch at 1, 3, 5 ... s):
    # the segment's thrusters start delivering what they had been told for long.
    for part in parts[1:]:
        start = part.time[0] - run.time[0]
        since = (start - 1.0) % 2.0
        assert since > 1.0, start
    assert split_into_segments([run], 0) == [run]


def test_huber_residuals_give_hubers_loss():
    r = np.array([0.5, -2.0, 4.0, -10.0])
    jac = np.ones((4, 1))
    out, j = huber(r, jac, k=3.0)
    rho = np.where(np.abs(r) <= 3, r ** 2, 2 * 3 * np.abs(r) - 9)
    np.testing.assert_allclose(out ** 2, rho)
    # d sqrt(rho)/dr = k / sqrt(rho) beyond k.
    np.testing.assert_allclose(j[:, 0], [1, 1, 3 / np.sqrt(15), 3 / np.sqrt(51)])
    # The caller's Jacobian is left alone unless it asks for the rows to be scaled in place.
    np.testing.assert_array_equal(jac, np.ones((4, 1)))
    _, same = huber(r, jac, k=3.0, overwrite=True)
    assert same is jac
    np.testing.assert_allclose(jac[:, 0], [1, 1, 3 / np.sqrt(15), 3 / np.sqrt(51)])


def test_cli_fit_with_param_and_validate_prints_the_table(tumble_runs, tmp_path, capsys):
    _, paths = tumble_runs
    out = tmp_path / "fit"
    assert main(["fit", str(paths[0]), "--vehicle", str(BLUEROV), "--param", "drag.linear.roll",
                 "--param", "inertia.pitch", "--segments", "3", "--channels", "p,q,r",
                 "--validate", str(paths[1]), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "validation runs left out of the fit" in text and "tumble_2" in text
    document = yaml.safe_load((out / "fitted_vehicle.yaml").read_text())
    assert abs(document["inertia"]["pitch"] - HIDDEN["inertia.pitch"]) < 0.05 * HIDDEN["inertia.pitch"]


@pytest.mark.parametrize("args, match", [
    (["--param", "drag.linear.spin"], "--param drag.linear.spin: not a vehicle parameter"),
    (["--channels", ","], "--channels ',' names no channel"),
])
def test_cli_fit_option_errors_are_one_line(tumble_runs, tmp_path, capsys, args, match):
    _, paths = tumble_runs
    code = main(["fit", str(paths[0]), "--vehicle", str(BLUEROV), "--effect", "drag", *args,
                 "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code != 0 and match in err and len(err.strip().splitlines()) == 1


def test_fit_needs_something_to_fit(tumble_runs, tmp_path, capsys):
    _, paths = tumble_runs
    assert main(["fit", str(paths[0]), "--vehicle", str(BLUEROV), "--out", str(tmp_path / "x")]) != 0
    assert "--effect NAME, --param NAME or --grey-box" in capsys.readouterr().err


def test_unknown_candidate_names_the_vehicle_parameters(bluerov, tumble_runs):
    with pytest.raises(OdinError, match="or a vehicle parameter of docs/spec.md section 10"):
        diagnose(tumble_runs[0][:1], bluerov, effects=["drag.linear.spin"])


def test_inertia_effect_divides_the_angular_acceleration(bluerov):
    """The inertia factor scales the total moment of inertia: from rest, p' = K / (f (I + J_f))."""
    from odin_ocp.model.dynamics import OdinModel

    x = np.zeros(12)
    thrust = np.array([5.0, -5.0, 0, 0, 0, 0])      # thrusters 1, 2: roll moment 0.11 * 10 = 1.1 N m
    for factor in (1.0, 2.5):
        model = OdinModel(bluerov.with_effects({"inertia": {"roll": factor}}))
        rates = model.evaluate(x, thrust)[9:12]
        assert rates[0] == pytest.approx(1.1 / (factor * 0.8337), rel=1e-9)
        assert rates[1] == pytest.approx(0.0, abs=1e-12) and rates[2] == pytest.approx(0.0, abs=1e-12)


def test_trim_z_lowers_the_cg_and_stiffens_roll(bluerov):
    """The CG z lower adds the restoring moment -z m g sin(phi) to the CB's (a tilted vehicle at rest)."""
    from odin_ocp.model.dynamics import OdinModel

    x = np.zeros(12)
    x[3] = np.radians(20)
    rest = OdinModel(bluerov).evaluate(x, np.zeros(6))[9]
    lower = OdinModel(bluerov.with_effects({"trim": {"z": 0.01}})).evaluate(x, np.zeros(6))[9]
    extra = -0.01 * 6.621 * 9.81 * np.sin(np.radians(20)) / 0.8337
    assert lower - rest == pytest.approx(extra, rel=1e-6)
    # Not fitted unless asked: trim's default fit parameters are x and y.
    from odin_ocp.validation.fitting.parameters import FitSettings

    assert FitSettings(OdinModel(bluerov)).fit_parameters("trim") == ("trim.x", "trim.y")


def test_refined_parameters_are_in_every_model_and_never_on_trial(bluerov, tumble_runs):
    runs, _ = tumble_runs
    diagnosis = diagnose(runs[:1], bluerov, effects=["yaw_moment"], refine=list(HIDDEN), channels=("p", "q", "r"))
    report = diagnosis.report()
    assert report["refined"] == list(HIDDEN)
    assert [s["effect"] for s in report["selected"]][:2] == list(HIDDEN)
    # The truth has no yaw moment: with the hidden values refined, nothing else is selected.
    assert diagnosis.selected == list(HIDDEN)
    assert [c.effect for c in diagnosis.candidates] == ["yaw_moment"] and not diagnosis.candidates[0].significant
    for name, truth in HIDDEN.items():
        assert diagnosis.final.params[name]["value"] == pytest.approx(truth, rel=0.01)
    assert "Refined in every model (not on trial): drag.linear.roll, inertia.pitch." in diagnosis.verdict()
