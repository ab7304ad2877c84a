"""The 2016 BlueROV's real runs fitted and validated (issue 21, docs/validation.md "Real runs").

Fitted on the estimation runs yaw_1, pitch_roll_1 and all_3 (diagnose with no option; fit with the
thesis's structure named), the model must predict the three validation runs it never saw (yaw_2, pitch_roll_2,
all_4) better than the published model does: on each of the six excited validation channels above
the better of the thesis's two parameter sets, and on average 10 points above it. The published
numbers are the independent reproduction of the real-logs issue (issue 20), not our output.
"""

from __future__ import annotations

import json
import re

import pytest

from odin_ocp.cli import main

from .conftest import PROBLEMS

pytest.importorskip("rosbags")

BAGS = {"yaw_1": "yaw_1_2016-04-18-13-44-26", "pitch_roll_1": "pitch_roll_1_2016-04-18-13-11-33",
        "all_3": "all_3_2016-04-18-15-04-50", "yaw_2": "yaw_2_2016-04-18-13-46-47",
        "pitch_roll_2": "pitch_roll_2_2016-04-18-13-25-02", "all_4": "all_4_2016-04-18-15-06-06"}
ESTIMATION = ["yaw_1", "pitch_roll_1", "all_3"]
VALIDATION = ["yaw_2", "pitch_roll_2", "all_4"]
#: The published models' fit % on the validation runs (issue 20's reproduction): final, PEM.
PUBLISHED = {("yaw_2", "r"): (49.5, 63.2), ("pitch_roll_2", "p"): (54.4, 48.9), ("pitch_roll_2", "q"): (56.2, 60.6),
             ("all_4", "p"): (52.0, 50.0), ("all_4", "q"): (57.9, 63.3), ("all_4", "r"): (37.2, 51.9)}
#: The recommended options for real runs of a vehicle whose fused attitude is not trusted
#: (docs/validation.md, "Real runs").
OPTIONS = ["--segments", "3", "--loss", "huber", "--channels", "p,q,r"]
VEHICLE = str(PROBLEMS / "bluerov_2016.yaml")


@pytest.fixture(scope="module")
def imported(shared_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("bluerov_2016")
    paths = {}
    for name, stem in BAGS.items():
        out = root / name
        assert main(["import", str(shared_data / "bluerov-2016" / f"{stem}.bag"), "--map",
                     str(PROBLEMS / "bluerov_2016_map.yaml"), "--out", str(out)]) == 0
        paths[name] = str(out / "run.csv")
    return paths


def _check_beats_published(fit_percent):
    gains = []
    for (run, channel), published in PUBLISHED.items():
        ours = fit_percent[run][channel]
        assert ours > max(published), (run, channel, ours, published)
        gains.append(ours - max(published))
    assert sum(gains) / len(gains) >= 10.0, gains


@pytest.mark.slow
def test_diagnose_predicts_the_validation_runs_better_than_the_published_model(imported, tmp_path, capsys):
    out = tmp_path / "diagnose"
    # No option but the vehicle: the diagnosis chooses its method for logged runs (issue 25).
    assert main(["diagnose", *(imported[n] for n in ESTIMATION), "--validate", *(imported[n] for n in VALIDATION),
                 "--vehicle", VEHICLE, "--no-figures", "--json", "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    fit_percent = {e["run"]: e["final"]["fit_percent"] for e in report["validation"]}
    assert sorted(fit_percent) == sorted(VALIDATION)
    _check_beats_published(fit_percent)
    # Far above the noise: never called explained.
    assert not any(e["explained"] for e in report["validation"])
    assert "NOT explained" in (out / "verdict.txt").read_text()


@pytest.mark.slow
def test_fit_predicts_the_validation_runs_better_than_the_published_model(imported, tmp_path, capsys):
    out = tmp_path / "fit"
    assert main(["fit", *(imported[n] for n in ESTIMATION), "--validate", *(imported[n] for n in VALIDATION),
                 "--vehicle", VEHICLE, "--grey-box", "--effect", "thruster_delay,reverse_gain", *OPTIONS,
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    table = text.split("validation runs left out of the fit (nominal -> fitted):")[1].splitlines()[1:4]
    fit_percent = {}
    for line in table:
        cells = re.findall(r"(\w+)\s+(-?[\d.]+)\s+->\s+(-?[\d.]+)", line.split("fit %")[1])
        fit_percent[line.split()[0]] = {channel: float(after) for channel, _, after in cells}
    _check_beats_published(fit_percent)
    # The fitted vehicle file works in compare: fit % per channel on a validation run.
    assert main(["compare", imported["yaw_2"], "--vehicle", str(out / "fitted_vehicle.yaml"), "--out",
                 str(tmp_path / "compare")]) == 0
    report = json.loads((tmp_path / "compare" / "compare.json").read_text())
    assert report["post"]["fit_percent"]["r"] > max(PUBLISHED[("yaw_2", "r")])
