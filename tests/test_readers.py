"""What every file reader shares: numbers as users write them, unknown keys, encodings."""

import ast
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from odin_ocp.common.checks import as_number, finite_number
from odin_ocp.common.errors import ProblemFileError, RunFileError, ScheduleError, VehicleFileError
from odin_ocp.common.fileio import plain_data, write_json
from odin_ocp.design.problem import load_problem
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.vehicle import default_vehicle_path, load_vehicle
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS

SRC = Path(__file__).resolve().parents[1] / "src" / "odin_ocp"


@pytest.mark.parametrize("text, value", [
    ("1e5", 1e5), ("1.0e-9", 1e-9), ("-2E+3", -2000.0), (".5", 0.5), ("7", 7.0), ("3.", 3.0),
], ids=["1e5", "1.0e-9", "-2E+3", ".5", "7", "3."])
def test_yaml_1_1_exponent_strings_are_numbers(text, value):
    # PyYAML leaves the exponent forms (no dot, or unsigned exponent) as strings.
    parsed = yaml.safe_load(f"v: {text}")["v"]
    assert as_number(parsed) == value


@pytest.mark.parametrize("value", [
    yaml.safe_load("v: .nan")["v"], yaml.safe_load("v: -.inf")["v"], "nan", "inf", "1_000", "0x10", "ten",
    "", True, None, [1.0], 1e400 * 10,
], ids=["yaml-nan", "yaml-inf", "text-nan", "text-inf", "text-underscore", "text-hex", "word", "empty",
        "bool", "null", "list", "overflow"])
def test_non_numbers_are_refused_naming_the_field(value):
    with pytest.raises(ProblemFileError, match=r"^f.yaml: field 'a.b' must be a finite number, got "):
        finite_number(value, ProblemFileError, "f.yaml: field 'a.b'")


def _vehicle_text(edit=lambda text: text):
    return edit(default_vehicle_path().read_text())


def test_vehicle_accepts_exponent_numbers(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text(_vehicle_text(lambda t: t.replace("mass: 126.55", "mass: 1.2655e2")
                                  .replace("buoyancy_force: 1248.0", "buoyancy_force: 1248e0")))
    vehicle = load_vehicle(path)
    assert vehicle.values["mass"] == 126.55 and vehicle.values["buoyancy_force"] == 1248.0


def test_problem_and_schedule_accept_exponent_numbers(tmp_path):
    problem = tmp_path / "p.yaml"
    problem.write_text("kind: problem\nfinal: {x: 4e0}\ntolerance: {position: 1e-3}\n")
    loaded = load_problem(problem)
    assert loaded.final[0] == 4.0 and loaded.tolerance.position == 1e-3
    schedule = tmp_path / "s.yaml"
    schedule.write_text("arcs:\n  - {duration: 1.5e1, wrench: {F1: 15, F3: 6.5445e0}}\n")
    arc = load_schedule(schedule).arcs[0]
    assert arc.duration == 15.0 and arc.wrench[2] == 6.5445


@pytest.mark.parametrize("edit, message", [
    (lambda t: t + "colour: red\n", r"v.yaml: unknown field 'colour' \(known: name, "),
    (lambda t: t.replace("mass: 126.55", "mas: 126.55\nmass: 126.55"), r"unknown field 'mas'"),
    (lambda t: t.replace("cb_offset: {z: -0.01}", "cb_offset: {z: -0.01, x: 0.02}"),
     r"unknown field 'cb_offset.x' \(known: z\)"),
    (lambda t: t.replace("inertia: {roll: 5.46,", "inertia: {rol: 1, roll: 5.46,"),
     r"unknown field 'inertia.rol' \(known: roll, pitch, yaw\)"),
], ids=["top-level", "misspelt-mass", "cb-offset-x", "inertia"])
def test_vehicle_unknown_keys_are_refused(tmp_path, edit, message):
    path = tmp_path / "v.yaml"
    path.write_text(_vehicle_text(edit))
    with pytest.raises(VehicleFileError, match=message):
        load_vehicle(path)


@pytest.mark.parametrize("text, message", [
    ("name: s\nowner: me\narcs:\n  - {duration: 1, wrench: {F1: 1}}\n", r"s.yaml: unknown field 'owner'"),
    ("arcs:\n  - {duration: 1, wrench: {F1: 1}, colour: red}\n", r"unknown field 'arcs\[1\].colour'"),
    ("kind: problem\narcs:\n  - {duration: 1, wrench: {F1: 1}}\n", r"field 'kind' must be 'schedule'"),
], ids=["top-level", "arc", "kind"])
def test_schedule_unknown_keys_are_refused(tmp_path, text, message):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(ScheduleError, match=message):
        load_schedule(path)


def test_solver_provenance_stays_readable(tmp_path):
    text = (PROBLEMS / "surge_15N.yaml").read_text()
    path = tmp_path / "s.yaml"
    path.write_text(text + "problem: surge\nsource: switching-time optimisation\ndirect_final_time: 12.5\n")
    assert load_schedule(path).metadata["direct_final_time"] == 12.5


def test_schedule_csv_nan_cell_names_file_line_and_column(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("arc,start,duration,F1,F2,F3,tau1,tau2,tau3\n1,0,5,15,0,6.5,0,0,0\n2,5,5,nan,0,6.5,0,0,0\n")
    with pytest.raises(ScheduleError, match=r"s.csv: line 3, column 'F1': not a finite number \('nan'\)"):
        load_schedule(path)


BOM = b"\xef\xbb\xbf"


def test_bom_is_accepted_in_every_reader(tmp_path):
    run = tmp_path / "run.csv"
    run.write_bytes(BOM + b"t,x,thrust_1,thrust_2,thrust_3,thrust_4,thrust_5,thrust_6,thrust_7,thrust_8\r\n"
                    b"0,0,1,1,1,1,0,0,0,0\r\n0.1,0.01,1,1,1,1,0,0,0,0\r\n0.2,0.02,1,1,1,1,0,0,0,0\r\n")
    assert read_run(run).measured["x"][2] == 0.02
    vehicle = tmp_path / "v.yaml"
    vehicle.write_bytes(BOM + default_vehicle_path().read_bytes())
    assert load_vehicle(vehicle).values["mass"] == 126.55
    schedule = tmp_path / "s.csv"
    schedule.write_bytes(BOM + b"arc,start,duration,F1\n1,0,2,3\n")
    assert load_schedule(schedule).arcs[0].wrench[0] == 3.0


GARBAGE = bytes(range(128, 256)) * 4 + b"\x00\x01"


@pytest.mark.parametrize("reader, error, name", [
    (load_vehicle, VehicleFileError, "g.yaml"),
    (load_problem, ProblemFileError, "g.yaml"),
    (load_schedule, ScheduleError, "g.yaml"),
    (load_schedule, ScheduleError, "g.csv"),
    (read_run, RunFileError, "g.csv"),
], ids=["vehicle", "problem", "schedule-yaml", "schedule-csv", "run"])
def test_binary_garbage_is_one_line(tmp_path, reader, error, name):
    path = tmp_path / name
    path.write_bytes(GARBAGE)
    with pytest.raises(error, match=rf"{name}: not a text file \(byte 1 is not UTF-8\)") as caught:
        reader(path)
    assert "\n" not in str(caught.value)


def test_json_has_no_nan_and_plain_data_has_no_numpy(tmp_path):
    data = {"a": np.float64(np.nan), "b": np.arange(2), "c": (np.int64(3), Path("x")), "d": math.inf}
    text = write_json(tmp_path / "r.json", data).read_text()
    assert json.loads(text) == {"a": None, "b": [0, 1], "c": [3, "x"], "d": None}
    plain = plain_data(data)
    assert type(plain["b"][0]) is int and math.isnan(plain["a"]) and plain["c"][1] == "x"


def test_matplotlib_is_configured_in_one_place():
    configured = []
    for module in SRC.rglob("*.py"):
        tree = ast.parse(module.read_text())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "use" and getattr(node.func.value, "id", "") == "matplotlib"):
                configured.append(module.relative_to(SRC).as_posix())
            if isinstance(node, ast.Import) and any(a.name == "matplotlib.pyplot" for a in node.names):
                configured.append(module.relative_to(SRC).as_posix())
    assert configured == ["common/plots.py", "common/plots.py"]


def test_a_schedule_never_carries_a_field_its_reader_refuses(tmp_path):
    from odin_ocp.model.schedule import Schedule

    with pytest.raises(ScheduleError, match=r"metadata field 'owner' is not a schedule field"):
        Schedule.from_wrenches([1.0], [[1, 0, 6.5, 0, 0, 0]], name="s", metadata={"owner": "me"})
    kept = Schedule.from_wrenches([1.0], [[1, 0, 6.5, 0, 0, 0]], name="s",
                                  metadata={"problem": "p", "source": "switching-time optimisation", "rest": 2})
    assert load_schedule(kept.save(tmp_path / "s.yaml")).metadata == kept.metadata
