"""``diagnose --json`` and ``fit`` give one answer (issue 22 item 1).

The selected effects' ``params`` and ``stderr`` in the report are the final model's (docs/spec.md
section 7): the values ``fit`` writes for the same runs and effects, and the ones the verdict
quotes; each step's ``rmse`` is the model's after that step.
"""

from __future__ import annotations

import json

import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.validation.runs.run_file import write_run
from odin_ocp.validation.runs.synthetic import synthesize

#: Three runs from different schedules and seeds, two hidden effects each.
RUNS = {
    "rectangle-drag-current": ("problems/rectangle_adhoc.yaml",
                               {"drag": {"surge": 1.35, "sway": 1.35}, "current": {"cx": -0.025, "cy": 0.015}}, 22),
    "rectangle-gain-current": ("problems/rectangle_adhoc.yaml",
                               {"thruster_gain": {"g3": 0.8}, "current": {"cx": 0.02, "cy": 0.02}}, 41),
    "heave-buoyancy-lag": ("problems/heave_30N.yaml",
                           {"buoyancy": {"delta": 2.0}, "thruster_lag": {"tau": 0.5}}, 43),
}


def diagnose_then_fit(tmp_path, capsys, schedule, effects, seed):
    run, _ = synthesize(schedule, effects=effects, seed=seed, name="pool")
    path = write_run(run, tmp_path / "pool.csv")
    assert main(["diagnose", str(path), "--json", "--no-figures", "--out", str(tmp_path / "d")]) == 0
    report = json.loads(capsys.readouterr().out)
    selected = [s["effect"] for s in report["selected"]]
    assert sorted(selected) == sorted(effects), report["selected"]
    fit_args = ["fit", str(path), "--out", str(tmp_path / "f")]
    for effect in selected:
        fit_args += ["--effect", effect]
    assert main(fit_args) == 0
    capsys.readouterr()
    written = yaml.safe_load((tmp_path / "f" / "fitted_vehicle.yaml").read_text())
    return report, written


@pytest.mark.parametrize("case", list(RUNS), ids=list(RUNS))
def test_diagnose_json_selected_values_are_the_ones_fit_writes(tmp_path, capsys, case):
    schedule, effects, seed = RUNS[case]
    report, written = diagnose_then_fit(tmp_path, capsys, schedule, effects, seed)
    record = written["fitted"][-1] if isinstance(written["fitted"], list) else written["fitted"]
    for step in report["selected"]:
        effect = step["effect"]
        assert step["params"], step
        assert set(step["stderr"]) == set(step["params"])
        for name, value in step["params"].items():
            assert value == pytest.approx(written["effects"][effect][name], rel=1e-6, abs=1e-12), (effect, name)
            assert value == pytest.approx(record["values"][f"{effect}.{name}"], rel=1e-6, abs=1e-12)
            assert step["stderr"][name] == pytest.approx(record["stderr"][f"{effect}.{name}"], rel=1e-6)
            assert step["stderr"][name] > 0
    # Each step's rmse is that step's: the first (one effect) above the final one.
    first, last = report["selected"][0]["rmse"], report["final"]["rmse"]
    assert report["selected"][-1]["rmse"] == last
    assert first["x"] > last["x"] or first["z"] > last["z"], (first, last)
