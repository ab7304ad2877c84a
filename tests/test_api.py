"""The Python API (issue 29, docs/api.md): the same numbers as the commands, results as users expect.

Every check compares an API result with the command of the same name (its stdout, its files), or
with a number known beforehand: the SPEC's T* of the 4 m surge, a pool log's analytic roll, the
hidden effects of a synthetic run. The runs are small (a 30 s synthetic surge, a 1.5 s bag).
"""

from __future__ import annotations

import inspect
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import odin_ocp
from odin_ocp.cli import main

from .log_fixtures import POOL_MAP, pool_bag

ROOT = Path(__file__).resolve().parents[1]
SURGE = ROOT / "problems" / "surge_pure_4m.yaml"
HIDDEN = {"current": {"cx": -0.03}, "drag": {"surge": 1.3}}


@pytest.fixture(scope="module")
def solution():
    return odin_ocp.solve(SURGE)


@pytest.fixture(scope="module")
def pool_runs(solution, tmp_path_factory):
    """Two synthetic pool runs of the surge schedule with a rest after it (what tells a current from
    drag), through the same hidden current and drag, different noise; also written as run files."""
    from odin_ocp.demo import pool_schedule

    pool = pool_schedule(solution.schedule, odin_ocp.load_vehicle())
    directory = tmp_path_factory.mktemp("api_runs")
    runs = []
    for seed, name in ((2007, "pool_a"), (2008, "pool_b")):
        run = odin_ocp.synthesize(pool, effects=HIDDEN, seed=seed, name=name)
        from odin_ocp.validation.runs.run_file import write_run

        write_run(run, directory / f"{name}.csv")
        runs.append(directory / f"{name}.csv")
    return runs


def test_solve_gives_the_spec_optimum_and_prints_what_the_command_prints(solution, tmp_path, capsys):
    assert round(solution.final_time, 6) == 17.957813  # SPEC section 4: the exact optimum
    assert solution.success and len(solution.schedule.arcs) == 2
    assert solution.trajectory["x"][-1] == pytest.approx(4.0, abs=1e-4)
    assert main(["solve", str(SURGE), "--out", str(tmp_path / "s"), "--no-figures", "--serial"]) == 0
    printed = capsys.readouterr().out
    ours = solution.summary().splitlines()
    # The solve time differs from run to run; everything else is the same text.
    drop_time = re.compile(r", [\d.]+ s\)")
    assert [drop_time.sub("", line) for line in ours] == [drop_time.sub("", line) for line in printed.splitlines()[:2]]
    written = json.loads((tmp_path / "s" / "report.json").read_text())
    assert written["schedule"]["final_time"] == solution.to_dict()["schedule"]["final_time"]


def test_simulate_is_the_command_and_the_trajectory_indexes_by_column(solution, tmp_path, capsys):
    solution.schedule.save(tmp_path / "schedule.yaml")
    trajectory = odin_ocp.simulate(tmp_path / "schedule.yaml")
    assert main(["simulate", str(tmp_path / "schedule.yaml"), "--out", str(tmp_path / "sim"), "--no-figures"]) == 0
    assert capsys.readouterr().out.startswith(trajectory.summary() + "\n")
    assert (tmp_path / "sim" / "trajectory.csv").read_text() == trajectory.to_csv()
    assert trajectory["x"][-1] == pytest.approx(4.0, abs=1e-4) and trajectory["t"][-1] == pytest.approx(17.957813)
    assert np.array_equal(trajectory["psi"], np.degrees(trajectory.state("psi")))
    frame = trajectory.to_pandas()
    assert list(frame.columns[:13]) == ["t", *odin_ocp.STATE_NAMES] and len(frame) == len(trajectory.time)
    with pytest.raises(KeyError, match="not a column"):
        trajectory["speed"]


def test_a_run_indexes_by_channel_in_run_file_units(pool_runs):
    run = odin_ocp.read_run(pool_runs[0])
    assert np.array_equal(run["psi"], np.degrees(run.measured["psi"]), equal_nan=True)
    assert np.array_equal(run["x"], run.measured["x"], equal_nan=True)
    frame = run.to_pandas()
    assert frame["t"].tolist() == run.time.tolist() and "thrust_1" in frame and "F1" in frame
    document = json.loads(json.dumps(run.to_dict()))  # JSON as it is: NaN written as null
    assert document["columns"]["x"][1] is None and document["name"] == "pool_a"


def test_import_log_is_the_command_and_its_run_holds_the_logged_roll(tmp_path, capsys):
    bag = pool_bag(tmp_path / "pool.bag")
    (tmp_path / "map.yaml").write_text(POOL_MAP)
    run = odin_ocp.import_log(bag, map=tmp_path / "map.yaml", end=100, progress=False)
    # The fixture's roll is 0.1 rad/s from the log's start, the first command 50 ms in (t = 0).
    valid = np.isfinite(run["phi"])
    assert np.allclose(run["phi"][valid], np.degrees(0.1 * (run.time[valid] + 0.05)), atol=1e-6)
    assert main(["import", str(bag), "--map", str(tmp_path / "map.yaml"), "--end", "100",
                 "--out", str(tmp_path / "pool")]) == 0
    assert capsys.readouterr().out == run.summary() + f"\nwrote {tmp_path / 'pool' / 'run.csv'}\n"
    assert (tmp_path / "pool" / "run.csv").read_text() == run.source_log.text()


def test_compare_writes_what_the_command_writes(pool_runs, tmp_path, capsys):
    comparison = odin_ocp.compare(pool_runs[0])
    assert main(["compare", str(pool_runs[0]), "--out", str(tmp_path / "c"), "--no-figures"]) in (0, 1)
    assert capsys.readouterr().out.startswith(comparison.summary() + "\n")
    assert json.loads((tmp_path / "c" / "compare.json").read_text()) == json.loads(json.dumps(comparison.to_dict()))
    frame = comparison.to_pandas()
    post_x = frame[(frame.model == "post") & (frame.channel == "x")]
    assert post_x.rmse.item() == comparison.rmse("post")["x"] > 0.1  # the hidden drag and current show


def test_diagnose_with_validation_finds_the_hidden_effects_as_the_command(pool_runs, tmp_path, capsys):
    diagnosis = odin_ocp.diagnose(pool_runs[0], validate=[pool_runs[1]])
    assert sorted(diagnosis.selected) == ["current", "drag"]
    assert diagnosis.final.params["current"]["cx"] == pytest.approx(-0.03, abs=0.006)
    assert diagnosis.final.params["drag"]["surge"] == pytest.approx(1.3, abs=0.08)
    assert [entry["run"] for entry in diagnosis.validation] == ["pool_b"]
    assert 1 <= len(diagnosis.headline()) <= 10 and diagnosis.method.loss == "l2"
    assert main(["diagnose", str(pool_runs[0]), "--validate", str(pool_runs[1]), "--no-figures",
                 "--out", str(tmp_path / "d")]) == 0
    assert "\n".join(diagnosis.summary_lines()) in capsys.readouterr().out
    report = json.loads((tmp_path / "d" / "diagnosis.json").read_text())
    assert report["selected"] == diagnosis.to_dict()["selected"]
    frame = diagnosis.to_pandas()
    assert (frame.rmse_fitted < frame.rmse_nominal).any() and set(frame.run) == {"pool_a"}
    _plots(diagnosis)


def test_fit_recovers_the_hidden_effects_prints_as_the_command_and_saves_its_vehicle(pool_runs, tmp_path, capsys):
    result = odin_ocp.fit(pool_runs[0], effects=["current", "drag"], validate=[pool_runs[1]])
    assert result.params["current"]["cx"] == pytest.approx(-0.03, abs=0.006)
    assert result.params["drag"]["surge"] == pytest.approx(1.3, abs=0.08)
    assert result.stderr["drag"]["surge"] > 0
    k = result.fitted_names.index("drag.surge") if "drag.surge" in result.fitted_names else None
    if k is not None:
        assert result.covariance[k, k] == pytest.approx(result.stderr["drag"]["surge"] ** 2, rel=1e-6)
    assert main(["fit", str(pool_runs[0]), "--effect", "current", "--effect", "drag", "--validate",
                 str(pool_runs[1]), "--out", str(tmp_path / "f")]) == 0
    assert capsys.readouterr().out == result.summary() + f"\nwrote {tmp_path / 'f' / 'fitted_vehicle.yaml'}\n"
    saved = odin_ocp.load_vehicle(result.save(tmp_path / "fitted.yaml"))
    assert saved.effects["drag"]["surge"] == pytest.approx(result.params["drag"]["surge"], rel=1e-6)
    frame = result.to_pandas()
    assert frame.set_index("name").value["drag.surge"] == result.params["drag"]["surge"]
    json.dumps(result.to_dict())
    _plots(result)


def _plots(*results) -> None:
    """Each result's ``plot()`` returns a figure, and ``plot(ax=ax)`` the figure of ``ax``."""
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    for result in results:
        assert isinstance(result.plot(), Figure)
        fig, ax = plt.subplots()
        assert result.plot(ax=ax) is fig
    plt.close("all")


def test_results_plot_and_return_their_figure(solution, pool_runs):
    run = odin_ocp.read_run(pool_runs[0])
    _plots(solution, solution.trajectory, run, odin_ocp.compare(run),
           odin_ocp.calibrate(ROOT / "problems" / "surge_15N.yaml", ["drag.surge"], {"x": 4.0}))


def test_to_pandas_without_pandas_says_how_to_get_it(solution, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas then raises ImportError
    with pytest.raises(odin_ocp.OdinError, match="needs pandas.*pip install pandas"):
        solution.trajectory.to_pandas()


def test_import_odin_ocp_imports_neither_the_api_nor_pandas_nor_matplotlib():
    code = ("import sys, odin_ocp; print(sorted(m for m in ('odin_ocp.api', 'pandas', 'matplotlib') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"}).stdout
    assert out.strip() == "[]"


def test_every_public_name_has_a_docstring():
    missing = [name for name in odin_ocp.__all__ if not inspect.getdoc(getattr(odin_ocp, name))]
    assert missing == []
    for name in odin_ocp.__all__:
        value = getattr(odin_ocp, name)
        if inspect.isclass(value):
            methods = [m for m, f in vars(value).items()
                       if not m.startswith("_") and (callable(f) or isinstance(f, property))]
            undocumented = [m for m in methods if not inspect.getdoc(getattr(value, m))]
            assert undocumented == [], f"{name}: {undocumented}"


API_FUNCTIONS = ["solve", "simulate", "import_log", "read_run", "synthesize", "compare", "diagnose", "fit",
                 "calibrate"]


@pytest.mark.parametrize("name", API_FUNCTIONS)
def test_help_documents_every_argument(name):
    function = getattr(odin_ocp, name)
    doc = inspect.getdoc(function)
    section = doc.split("Parameters\n----------\n")[1].split("\n\n")[0] if "Parameters" in doc else ""
    documented = {line.split(" : ")[0].strip() for line in section.splitlines() if " : " in line and
                  not line.startswith(" ")}
    documented = {n.strip() for entry in documented for n in entry.split(",")}
    missing = [p for p in inspect.signature(function).parameters if p not in documented]
    assert missing == [], f"odin_ocp.{name}: arguments without a description: {missing}"
    assert "Returns\n-------" in doc


def test_warnings_are_odin_warnings_and_the_command_prints_them_as_before(solution, tmp_path, capsys):
    """Without the rest after the push a current cannot be told from drag: the fit warns, in a
    notebook as an OdinWarning, on the command line as ``odin-ocp fit: warning: ...``."""
    from odin_ocp.common.errors import OdinWarning
    from odin_ocp.validation.runs.run_file import write_run

    run = odin_ocp.synthesize(solution.schedule, effects=HIDDEN, seed=3, name="no_rest")
    write_run(run, tmp_path / "no_rest.csv")
    with pytest.warns(OdinWarning, match="the runs do not support current") as caught:
        result = odin_ocp.fit(run, effects=["current", "drag"])
    assert result.warnings == [str(w.message) for w in caught] and "current" not in result.params
    assert main(["fit", str(tmp_path / "no_rest.csv"), "--effect", "current", "--effect", "drag",
                 "--out", str(tmp_path / "f")]) == 0
    printed = capsys.readouterr()
    assert f"odin-ocp fit: warning: {result.warnings[0]}" in printed.err.splitlines()
    assert printed.out == result.summary() + f"\nwrote {tmp_path / 'f' / 'fitted_vehicle.yaml'}\n"


def test_calibrate_is_the_command(tmp_path, capsys):
    """The seed's surge question: which surge drag makes the 15 N push end at x = 4 m."""
    schedule = ROOT / "problems" / "surge_15N.yaml"
    calibration = odin_ocp.calibrate(schedule, ["drag.surge"], {"x": 4.0})
    assert calibration.result.achieved["x"] == pytest.approx(4.0, abs=1e-6)
    assert main(["calibrate", str(schedule), "--param", "drag.surge", "--target", "x=4"]) == 0
    assert capsys.readouterr().out == calibration.summary() + "\n"
    assert calibration.to_pandas().value.item() == pytest.approx(calibration.values["drag.surge"])
