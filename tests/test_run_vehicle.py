"""A run's recorded vehicle is used, and a mismatch refused (issue 22 item 3).

``synth`` records the vehicle's name, file and SHA-256 in the run; ``compare``,
``diagnose``, ``fit`` and ``calibrate`` use that vehicle without ``--vehicle``, refuse a
``--vehicle`` that is another one in one line, and ``diagnose`` and ``fit`` refuse runs of
two vehicles.
"""

from __future__ import annotations

import json

import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import RunFileError
from odin_ocp.model.vehicle import default_vehicle_path, load_vehicle
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.runs.recorded_vehicle import file_sha256, run_vehicle
from odin_ocp.validation.runs.run_file import read_run, write_run
from odin_ocp.validation.runs.synthetic import synthesize

BLUEROV2 = "problems/bluerov2_heavy.yaml"
REFUSED = "was made with the vehicle 'BlueROV2 Heavy', not 'ODIN'"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A nominal BlueROV2 run made by synth, and an ODIN run."""
    directory = tmp_path_factory.mktemp("vehicles")
    assert main(["synth", "problems/bluerov2_rectangle.yaml", "--vehicle", BLUEROV2, "--seed", "4",
                 "--out", str(directory / "bluerov2")]) == 0
    odin, _ = synthesize("problems/rectangle_adhoc.yaml", seed=5, name="odin_run")
    return directory / "bluerov2" / "run.csv", write_run(odin, directory / "odin_run.csv"), directory


def test_synth_records_the_vehicle_name_file_and_hash(runs):
    metadata = read_run(runs[0]).metadata
    assert metadata["vehicle"] == "BlueROV2 Heavy"
    assert metadata["vehicle_sha256"] == file_sha256(BLUEROV2)
    assert load_vehicle(metadata["vehicle_file"]).name == "BlueROV2 Heavy"


def test_a_bluerov2_run_is_diagnosed_as_the_bluerov2_it_was_made_with(runs, capsys):
    bluerov2, _, directory = runs
    assert main(["diagnose", str(bluerov2), "--json", "--no-figures", "--out", str(directory / "d")]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    # A nominal run of the vehicle it was made with: nothing is missing (as ODIN, four wrong effects).
    assert report["selected"] == [] and report["explained"] is True, report["selected"]
    assert "using the vehicle BlueROV2 Heavy" in captured.err


def test_a_moved_vehicle_file_is_found_by_its_hash_and_an_unknown_one_refused(runs, tmp_path):
    run = read_run(runs[0])
    run.metadata["vehicle_file"] = str(tmp_path / "gone" / "bluerov2_heavy.yaml")
    assert run_vehicle([run]).name == "BlueROV2 Heavy"
    run.metadata["vehicle_sha256"] = "0" * 64
    assert run_vehicle([run]).name == "BlueROV2 Heavy"  # then by its name among the shipped vehicles
    run.metadata["vehicle"] = "Nautilus"
    with pytest.raises(RunFileError, match="made with the vehicle 'Nautilus'.*give its file with --vehicle"):
        run_vehicle([run])


@pytest.mark.parametrize("command", [
    ["compare", "{run}", "--no-figures"],
    ["diagnose", "{run}", "--no-figures"],
    ["fit", "{run}", "--effect", "drag"],
    ["calibrate", "{run}", "--param", "drag.surge", "--target", "x"],
], ids=["compare", "diagnose", "fit", "calibrate"])
def test_another_vehicle_given_is_refused_in_one_line(runs, capsys, command):
    bluerov2, _, directory = runs
    out = directory / f"refused_{command[0]}"
    args = [a.format(run=bluerov2) for a in command] + ["--vehicle", str(default_vehicle_path()), "--out", str(out)]
    assert main(args) == 1
    err = capsys.readouterr().err.strip()
    assert REFUSED in err and len(err.splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.parametrize("command", [["diagnose", "--no-figures"], ["fit", "--effect", "drag"]],
                         ids=["diagnose", "fit"])
def test_runs_of_two_vehicles_are_refused(runs, capsys, command):
    bluerov2, odin, directory = runs
    out = directory / f"two_{command[0]}"
    assert main([command[0], str(odin), str(bluerov2), *command[1:], "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert "runs of two vehicles" in err and len(err.splitlines()) == 1, err
    assert not out.exists()
    with pytest.raises(RunFileError, match="runs of two vehicles: 'odin_run' was made with ODIN"):
        diagnose([read_run(odin), read_run(bluerov2)])
