"""What ``fit`` writes: only converged, supported fits, and the whole history (issue 22 items 7, 8).

A fit that overflows or stops writes nothing and exits 1 in one line; bounds of +-1e300 on a
user parameter fit like any others. A refitted vehicle keeps every earlier fit's record
(values, errors, runs, date) under ``fitted:``, and an effect the runs do not support is
not written.
"""

from __future__ import annotations

import warnings

import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.fitting import least_squares
from odin_ocp.validation.runs.run_file import write_run
from odin_ocp.validation.runs.synthetic import synthesize

RECTANGLE = "problems/rectangle_adhoc.yaml"

HUGE = '''
import casadi as ca
from odin_ocp import Effect, Parameter


class Leak(Effect):
    """A yaw moment of k times 1 N s of sway speed, with bounds no fit could step across."""
    name = "leak"
    parameters = {"k": Parameter(neutral=0.0, lower=-1e300, upper=1e300, unit="1")}

    def wrench(self, x, thrust, p):
        return ca.vertcat(0, 0, 0, 0, 0, p["k"] * x[7])
'''


def test_huge_bounds_fit_the_truth_without_a_numpy_warning(tmp_path, capsys):
    effect = tmp_path / "leak.py"
    effect.write_text(HUGE)
    vehicle = load_vehicle().with_effect_files([effect])
    run, _ = synthesize(RECTANGLE, vehicle=vehicle, effects={"leak": {"k": 0.5}}, seed=61, name="leak_run")
    path = write_run(run, tmp_path / "leak_run.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning becomes an internal error (exit 2)
        code = main(["fit", str(path), "--effect-file", str(effect), "--effect", "leak", "--out", str(tmp_path / "f")])
    assert code == 0, capsys.readouterr().err
    assert "Warning" not in capsys.readouterr().err
    written = load_vehicle(tmp_path / "f" / "fitted_vehicle.yaml")
    record = written.document["fitted"][-1]
    k, error = written.effects["leak"]["k"], record["stderr"]["leak.k"]
    assert 0 < error < 0.05 and abs(k - 0.5) <= 3 * error + 0.005, (k, error)


def test_a_stopped_fit_writes_nothing(tmp_path, capsys, monkeypatch):
    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.02}}, seed=62, name="stop_run")
    path = write_run(run, tmp_path / "stop_run.csv")
    solve = least_squares.solve

    def one_step(*args, **kwargs):
        return solve(*args, **{**kwargs, "max_iterations": 1})

    monkeypatch.setattr(least_squares, "solve", one_step)
    assert main(["fit", str(path), "--effect", "current", "--out", str(tmp_path / "f")]) == 1
    err = capsys.readouterr().err.strip()
    assert "the fit of current did not converge: iteration limit reached; nothing written" in err
    assert len(err.splitlines()) == 2, err  # "fitting ..." and the error
    assert not (tmp_path / "f").exists()


def test_a_non_finite_result_is_refused(monkeypatch):
    from odin_ocp.common.errors import SolverError
    from odin_ocp.validation.fitting.effect_fitter import EffectFitter, checked_fit

    run, _ = synthesize(RECTANGLE, effects={"current": {"cx": 0.02}}, seed=63)
    fit = EffectFitter([run], load_vehicle()).fit(["current"])
    assert checked_fit(fit) is fit
    fit.stderr["current"]["cx"] = float("nan")
    with pytest.raises(SolverError, match=r"gives current\.cx = 0\.0\d+ \+- nan, not a number: nothing written"):
        checked_fit(fit)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    directory = tmp_path_factory.mktemp("history")
    current = {"current": {"cx": 0.02, "cy": -0.015}}
    first, _ = synthesize(RECTANGLE, effects=current, seed=64, name="first_run")
    second, _ = synthesize(RECTANGLE, effects={**current, "drag": {"surge": 1.3, "sway": 1.3}}, seed=65,
                           name="second_run")
    return write_run(first, directory / "first_run.csv"), write_run(second, directory / "second_run.csv"), directory


def test_refitting_a_fitted_vehicle_keeps_the_first_fits_record(two_runs, capsys):
    first, second, directory = two_runs
    assert main(["fit", str(first), "--effect", "current", "--out", str(directory / "a")]) == 0
    a = directory / "a" / "fitted_vehicle.yaml"
    assert main(["fit", str(second), "--effect", "drag", "--vehicle", str(a), "--out", str(directory / "b")]) == 0
    capsys.readouterr()
    b = load_vehicle(directory / "b" / "fitted_vehicle.yaml")
    history = b.document["fitted"]
    assert [h["runs"] for h in history] == [["first_run"], ["second_run"]]
    assert [h["effects"] for h in history] == [["current"], ["drag"]]
    first_record = yaml.safe_load(a.read_text())["fitted"][0]
    assert history[0] == first_record  # values, errors, runs and date as the first fit wrote them
    assert set(history[0]["values"]) == {"current.cx", "current.cy"}
    assert all(set(h) >= {"date", "values", "stderr", "runs"} for h in history)
    assert history[0]["date"] <= history[1]["date"]
    # Both fits' effects are in the model: the current of the first, the drag of the second.
    values = history[0]["values"]
    assert b.effects["current"] == pytest.approx({"cx": values["current.cx"], "cy": values["current.cy"]})
    assert b.effects["drag"]["surge"] == pytest.approx(1.3, rel=0.1)


def test_an_effect_the_runs_do_not_support_is_not_written(two_runs, capsys):
    first, _, directory = two_runs
    out = directory / "unsupported"
    assert main(["fit", str(first), "--effect", "current", "--effect", "buoyancy", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "the runs do not support buoyancy" in err and "not written" in err
    written = load_vehicle(out / "fitted_vehicle.yaml")
    assert "buoyancy" not in written.effects and "current" in written.effects
    assert written.document["fitted"][-1]["effects"] == ["current"]
    assert not any(n.startswith("buoyancy") for n in written.document["fitted"][-1]["values"])


def test_a_fit_the_runs_do_not_support_at_all_writes_nothing(two_runs, capsys):
    first, _, directory = two_runs
    out = directory / "nothing"
    assert main(["fit", str(first), "--effect", "buoyancy", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert "do not support buoyancy" in err[-1] and "nothing to write" in err[-1]
    assert not out.exists()
