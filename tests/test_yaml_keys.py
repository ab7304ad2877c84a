"""A key given twice in one YAML mapping is refused in every file the tool reads (issue 22, item 5).

PyYAML keeps the last of two equal keys, so ``mass: 13.5`` followed by ``mass: 99`` read 99
without a word. Every reader goes through ``odin_ocp.common.fileio.read_yaml``.
"""

import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError, ProblemFileError, ScheduleError, VehicleFileError
from odin_ocp.common.fileio import DuplicateKeyError, parse_yaml
from odin_ocp.design.problem import load_problem
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.runs.synthetic import read_truth

from .conftest import PROBLEMS


def _vehicle_with_a_second_mass(tmp_path):
    text = (PROBLEMS / "odin.yaml").read_text()
    path = tmp_path / "vehicle.yaml"
    path.write_text(text + "mass: 99\n")
    first = next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith("mass:"))
    return path, first, len(text.splitlines()) + 1


def test_vehicle_file_with_two_masses_is_refused(tmp_path):
    path, first, second = _vehicle_with_a_second_mass(tmp_path)
    with pytest.raises(VehicleFileError, match=rf"^{path}: key 'mass' appears twice in one mapping "
                                               rf"\(lines {first} and {second}\); keep one$"):
        load_vehicle(path)


def test_flow_mapping_with_two_equal_keys_in_a_schedule(tmp_path):
    path = tmp_path / "schedule.yaml"
    path.write_text("name: s\narcs:\n  - {duration: 5, wrench: {F1: 15, F1: -15}}\n")
    with pytest.raises(ScheduleError, match=r"schedule.yaml: key 'F1' appears twice in one mapping \(lines 3 and 3\)"):
        load_schedule(path)


def test_problem_file_with_two_finals(tmp_path):
    text = (PROBLEMS / "surge_pure_4m.yaml").read_text()
    path = tmp_path / "problem.yaml"
    path.write_text(text.replace("final: {x: 4}\n", "final: {x: 4}\nfinal: {x: 3}\n"))
    line = text.splitlines().index("final: {x: 4}") + 1
    with pytest.raises(ProblemFileError, match=rf"problem.yaml: key 'final' appears twice in one mapping "
                                               rf"\(lines {line} and {line + 1}\)"):
        load_problem(path)


def test_a_synthetic_truth_with_a_repeated_effect(tmp_path):
    (tmp_path / "run.truth.yaml").write_text("effects:\n  drag: {surge: 1.4}\n  drag: {surge: 1.1}\nseed: 0\n")
    with pytest.raises(OdinError, match=r"run.truth.yaml: key 'drag' appears twice in one mapping \(lines 2 and 3\)"):
        read_truth(tmp_path / "run.csv")


def test_a_fitted_vehicle_edited_by_hand(tmp_path, vehicle):
    saved = vehicle.with_effects({"drag": {"surge": 1.3}}).save(tmp_path / "fitted.yaml")
    text = saved.read_text()
    assert "surge: 1.3" in text
    saved.write_text(text.replace("surge: 1.3", "surge: 1.3\n    surge: 1.6"))
    with pytest.raises(VehicleFileError, match=r"fitted.yaml: key 'surge' appears twice"):
        load_vehicle(saved)


def test_merge_keys_may_still_be_overridden():
    document = parse_yaml("base: &b {F1: 1, F3: 6.5}\narc:\n  <<: *b\n  F1: 15\n")
    assert document["arc"] == {"F1": 15, "F3": 6.5}
    with pytest.raises(DuplicateKeyError):
        parse_yaml("arc:\n  <<: {F3: 1}\n  F1: 15\n  F1: 16\n")


def test_on_the_command_line_one_line_and_nothing_written(tmp_path, capsys):
    path, first, second = _vehicle_with_a_second_mass(tmp_path)
    out = tmp_path / "out"
    code = main(["simulate", str(PROBLEMS / "surge_15N.yaml"), "--vehicle", str(path), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 1 and err == (f"odin-ocp simulate: error: {path}: key 'mass' appears twice in one mapping "
                                 f"(lines {first} and {second}); keep one")
    assert not out.exists()
