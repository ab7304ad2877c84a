"""``odin-ocp demo``: the redesigned schedule closes the loop (issue 6)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from odin_ocp.cli import main


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    return out


def test_redesign_misses_the_target_at_least_five_times_less(demo_dir):
    summary = json.loads((demo_dir / "summary.json").read_text())
    before, after = summary["original"]["miss_m"], summary["redesigned"]["miss_m"]
    assert before > 0.3  # the hidden current and drag make the nominal design fall short
    assert after * 5 <= before
    assert after < 0.05
    # The fitted effects are the hidden ones, within issue 6's tolerances.
    assert summary["fitted"]["current.cx"] == pytest.approx(-0.03, abs=0.005)
    assert summary["fitted"]["drag.surge"] == pytest.approx(1.3, rel=0.1)
    assert summary["redesigned"]["final_time"] > summary["original"]["final_time"]
    assert summary["seconds"] < 120


def test_demo_writes_every_stage(demo_dir):
    for name in ("original_schedule.yaml", "original_upload.csv", "pool_run.csv", "pool_run.truth.json",
                 "compare/compare.json", "diagnosis/diagnosis.json", "diagnosis/rmse_steps.png",
                 "fitted_vehicle.yaml", "redesigned_schedule.yaml", "redesigned_upload.csv",
                 "summary.png", "summary.txt"):
        assert (demo_dir / name).exists(), name
    # The hidden truth is kept apart, not in the run file's metadata.
    metadata = [line for line in (demo_dir / "pool_run.csv").read_text().splitlines() if line.startswith("#")]
    assert metadata and not any("current" in line or "drag" in line for line in metadata)
    assert "current" in (demo_dir / "pool_run.truth.json").read_text()
    diagnosis = json.loads((demo_dir / "diagnosis" / "diagnosis.json").read_text())
    assert sorted(s["effect"] for s in diagnosis["selected"]) == ["current", "drag"]


def test_fitted_vehicle_from_the_demo_is_accepted_by_other_commands(demo_dir, tmp_path):
    code = main(["simulate", str(demo_dir / "redesigned_schedule.yaml"), "--vehicle",
                 str(demo_dir / "fitted_vehicle.yaml"), "--no-figures", "--out", str(tmp_path / "sim")])
    assert code == 0


def test_simulate_of_the_redesigned_schedule_reproduces_its_design(demo_dir, tmp_path, capsys):
    """Issue 27 item 15: redesigned_schedule.yaml named the shipped ODIN file and not the moving
    start it was designed from: simulate gave 5.61 m without --vehicle, 4.106 m with the fitted
    vehicle. It records the fitted vehicle file beside it and its initial state (the fitted current)."""
    import hashlib

    from odin_ocp.model.schedule import load_schedule

    schedule = load_schedule(demo_dir / "redesigned_schedule.yaml")
    fitted = demo_dir / "fitted_vehicle.yaml"
    assert schedule.design["vehicle_file"] == str(fitted.resolve())
    assert schedule.design["vehicle_sha256"] == hashlib.sha256(fitted.read_bytes()).hexdigest()
    summary = json.loads((demo_dir / "summary.json").read_text())
    # The design starts moving with the fitted current, u = cx (m/s).
    assert schedule.design["initial"]["u"] == pytest.approx(summary["fitted"]["current.cx"], abs=1e-12)
    capsys.readouterr()
    assert main(["simulate", str(demo_dir / "redesigned_schedule.yaml"), "--no-figures",
                 "--out", str(tmp_path / "sim")]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # the recorded vehicle, unchanged: no warning
    final_x = float(re.search(r"final state: x = ([-\d.]+) m", captured.out).group(1))
    assert final_x == pytest.approx(4.0, abs=0.0005)  # the target of the design, 4 m


# ---------------------------------------------------------------- the tutorial against the program
TUTORIAL = "docs/tutorial.md"


def _tutorial() -> str:
    return Path(TUTORIAL).read_text()


def test_the_tutorials_numbers_are_the_demos(demo_dir):
    text = _tutorial()
    summary = json.loads((demo_dir / "summary.json").read_text())
    for value in (summary["original"]["final_time"], summary["redesigned"]["final_time"]):
        assert f"{value:.3f} s" in text
    assert f"| {summary['original']['miss_m']:.3f} m |" in text
    assert f"| {summary['redesigned']['miss_m']:.3f} m |" in text
    assert f"{summary['miss_ratio']:.0f} times less" in text
    fitted = summary["fitted"]
    assert f"current cx = {fitted['current.cx']:.4f}" in text and f"drag surge = {fitted['drag.surge']:.3f}" in text
    compare = json.loads((demo_dir / "compare" / "compare.json").read_text())
    (current,) = [s["evidence"] for s in compare["signatures"] if s["effect"] == "current"]
    quoted = re.search(r"drifts at [0-9.]+ cm/s towards -?\d+ deg", current).group(0)
    assert quoted in text  # "towards 180 deg", as compare prints it
    # verdict.txt: the headline, then the verdict's details, then the summary table; the tutorial
    # quotes the first two.
    verdict = " ".join(" ".join((demo_dir / "diagnosis" / "verdict.txt").read_text().split("\n\n")[:2]).split())
    quote = " ".join(line.lstrip(">").strip() for line in text.split("The verdict (`diagnosis/verdict.txt`):")[1]
                     .split("\n\n")[1].splitlines())
    assert " ".join(quote.split()) == verdict


def test_the_tutorials_synth_command_makes_the_demos_pool_run(demo_dir, tmp_path):
    import shlex

    from odin_ocp.validation.runs.run_file import read_run

    command = re.search(r"    odin-ocp (synth results/demo/pool_schedule\.yaml .*?)\s+#", _tutorial().replace("\\\n", " "),
                        re.S).group(1)
    args = shlex.split(command.replace("results/demo", str(demo_dir)).replace("results/pool_run",
                                                                                str(tmp_path / "pool_run")))
    assert main(args) == 0
    made, demo = read_run(tmp_path / "pool_run" / "run.csv"), read_run(demo_dir / "pool_run.csv")
    assert np.array_equal(made.time, demo.time) and np.array_equal(made.thrusts, demo.thrusts)
    for channel in demo.channels:
        assert np.array_equal(made.measured[channel], demo.measured[channel], equal_nan=True), channel


def test_the_tutorials_fit_and_solve_give_its_numbers(demo_dir, tmp_path, capsys):
    import yaml

    text = _tutorial()
    assert main(["fit", str(demo_dir / "pool_run.csv"), "--effect", "current", "--effect", "drag",
                 "--out", str(tmp_path / "fit")]) == 0
    fitted = yaml.safe_load((tmp_path / "fit" / "fitted_vehicle.yaml").read_text())["effects"]
    assert f"current cx = {fitted['current']['cx']:.4f}" in text
    assert main(["solve", "problems/surge_pure_4m.yaml", "--vehicle", str(tmp_path / "fit" / "fitted_vehicle.yaml"),
                 "--no-figures", "--out", str(tmp_path / "surge_fitted")]) == 0
    schedule = yaml.safe_load((tmp_path / "surge_fitted" / "schedule.yaml").read_text())
    durations = [arc["duration"] for arc in schedule["arcs"]]
    assert f"forward for {durations[0]:.3f} s, reverse for {durations[1]:.3f} s, T = {sum(durations):.3f} s" in text


# ---------------------------------------------------------------- chapter 2: a user effect
@pytest.fixture(scope="module")
def user_effect_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo2") / "demo_user_effect"
    assert main(["demo", "--chapter", "user-effect", "--out", str(out)]) == 0
    return out


def test_the_user_effect_chapter_closes_the_loop(user_effect_dir):
    summary = json.loads((user_effect_dir / "summary.json").read_text())
    # The built-in effects do not explain the run, and say where.
    builtin = summary["builtin"]
    assert builtin["explained"] is False
    assert [u["channel"] for u in builtin["unexplained"]] == ["z"]
    assert "does not explain" in builtin["verdict"] and "The model is missing" not in builtin["verdict"]
    # With the effect file: found, within 3 standard errors of the hidden 3 N/m, explained.
    found = summary["with_effect"]
    assert found["explained"] is True and found["selected"] == ["compressible_hull"]
    k, se = found["fitted"]["compressible_hull.k"], found["stderr"]["compressible_hull.k"]
    assert abs(k - 3.0) <= 3 * se
    assert found["z_rmse"]["user"] < 1.1 * found["z_rmse"]["noise"] < found["z_rmse"]["builtin"]
    # The redesign with the fitted vehicle stops far closer through the hidden truth.
    assert summary["redesigned"]["miss_m"] * 20 <= summary["original"]["miss_m"]
    fitted = (user_effect_dir / "fitted_vehicle.yaml").read_text()
    assert "compressible_hull.py" in fitted  # the vehicle records its effect file


def test_the_tutorials_second_chapter_gives_the_demos_numbers(user_effect_dir):
    text = _tutorial().split("# Chapter 2")[1]
    summary = json.loads((user_effect_dir / "summary.json").read_text())
    for key in ("original", "redesigned"):
        assert f"T = {summary[key]['final_time']:.3f} s" in text
    assert f"stops\n{summary['original']['miss_m']:.3f} m" in text or \
        f"stops {summary['original']['miss_m']:.3f} m" in text.replace("\n", " ")
    assert f"{summary['miss_ratio']:.0f} times closer" in text
    found = summary["with_effect"]
    assert f"k = {found['fitted']['compressible_hull.k']:.4g} N/m" in text.replace("\n> ", " ")
    flat = " ".join(line.lstrip("> ").strip() for line in text.splitlines())
    builtin = summary["builtin"]["verdict"]
    assert builtin.split(": neither")[0] in flat
    assert builtin.split("Of the candidate effects, ")[1].split(", but that")[0] in flat
    assert found["verdict"] in flat
    assert (user_effect_dir / "compressible_hull.py").read_text().split('"""', 2)[2].strip() in \
        (Path("problems") / "compressible_hull.py").read_text()
    code = text.split("```python\n")[1].split("```")[0].strip()
    assert code in (user_effect_dir / "compressible_hull.py").read_text()
    assert len(code.splitlines()) <= 15


def test_the_second_chapters_diagnose_commands_give_the_demos_verdicts(user_effect_dir, tmp_path, capsys):
    run = str(user_effect_dir / "pool_run.csv")
    summary = json.loads((user_effect_dir / "summary.json").read_text())
    assert main(["diagnose", run, "--no-figures", "--out", str(tmp_path / "a")]) == 0
    assert summary["builtin"]["verdict"] in capsys.readouterr().out
    assert main(["diagnose", run, "--effect-file", str(user_effect_dir / "compressible_hull.py"), "--no-figures",
                 "--out", str(tmp_path / "b")]) == 0
    assert summary["with_effect"]["verdict"] in capsys.readouterr().out
