"""Every reader, fed random bytes and random mutations of valid files: a valid object or a
one-line OdinError, never another exception."""

import copy
import math
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from odin_ocp.common.errors import OdinError
from odin_ocp.design.problem import load_problem
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.vehicle import default_vehicle_path, load_vehicle
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                derandomize=True)

VEHICLE = yaml.safe_load(default_vehicle_path().read_text())
PROBLEM = {"kind": "problem", "name": "p", "vehicle": str(PROBLEMS / "odin.yaml"),
           "final": {"x": 4.0}, "controls": {"type": "wrench", "box": {"F1": 15}}, "pure": "surge",
           "transcription": {"intervals": 20}, "tolerance": {"position": 1e-3}}
SCHEDULE = yaml.safe_load((PROBLEMS / "rectangle_adhoc.yaml").read_text())
RUN_CSV = ("# name: r\nt,x,y [cm],z,phi,theta,psi [deg]," + ",".join(f"thrust_{i}" for i in range(1, 9))
           + ",F1,F3,note\n"
           + "".join(f"{0.1 * k:.1f},{0.01 * k},{k},1.5,0.1,-0.2,{k % 7},1,2,3,4,-1.6,-1.6,-1.6,-1.6,15,6.5,ok\n"
                     for k in range(12)))
SCHEDULE_CSV = ("# name: s\narc,start,duration,F1,F2,F3,tau1,tau2,tau3\n"
                "1,0,5,15,0,6.5445,0,0,0\n2,5,5,-10,0,6.5445,0,0,0.5\n")

READERS = {"vehicle.yaml": load_vehicle, "problem.yaml": load_problem, "schedule.yaml": load_schedule,
           "schedule.csv": load_schedule, "run.csv": read_run}

leaves = st.one_of(
    st.none(), st.booleans(), st.integers(-10 ** 30, 10 ** 30),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["1e5", "1.0e-9", "nan", ".inf", "free", "-0", "0x10", "1_000", "12 rad", "wrench"]),
    st.lists(st.floats(-1e3, 1e3), max_size=9), st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def _check(reader, path):
    """The reader's verdict: an object, or a one-line OdinError naming the file."""
    try:
        return reader(path)
    except OdinError as exc:
        message = str(exc)
        assert "\n" not in message and message.strip(), repr(message)
        return None


def _read_bytes(name, data):
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / name
        path.write_bytes(data)
        _check(READERS[name], path)


@FAST
@given(name=st.sampled_from(sorted(READERS)), data=st.binary(max_size=400))
def test_random_bytes(name, data):
    _read_bytes(name, data)


@FAST
@given(name=st.sampled_from(sorted(READERS)), data=st.binary(max_size=60), where=st.floats(0, 1))
def test_valid_files_with_random_bytes_spliced_in(name, data, where):
    text = {"vehicle.yaml": yaml.safe_dump(VEHICLE), "problem.yaml": yaml.safe_dump(PROBLEM),
            "schedule.yaml": yaml.safe_dump(SCHEDULE), "schedule.csv": SCHEDULE_CSV, "run.csv": RUN_CSV}[name]
    raw = text.encode()
    cut = int(where * len(raw))
    _read_bytes(name, raw[:cut] + data + raw[cut:])


def _paths(node, prefix=()):
    """Every position in a nested document (mapping keys and list indices)."""
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _paths(value, prefix + (index,))


def _mutate(document, path, action, value):
    document = copy.deepcopy(document)
    if not path:
        return value if action == "replace" else document
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    if action == "replace":
        parent[last] = value
    elif action == "delete":
        del parent[last]
    elif isinstance(parent, dict):
        parent[f"extra_{last}"] = value
    else:
        parent.insert(last, value)
    return document


@FAST
@given(which=st.sampled_from(["vehicle.yaml", "problem.yaml", "schedule.yaml"]), data=st.data(),
       action=st.sampled_from(["replace", "delete", "insert"]), value=leaves)
def test_yaml_documents_with_a_random_field_changed(which, data, action, value):
    base = {"vehicle.yaml": VEHICLE, "problem.yaml": PROBLEM, "schedule.yaml": SCHEDULE}[which]
    path = data.draw(st.sampled_from(list(_paths(base))))
    mutated = _mutate(base, path, action, value)
    try:
        text = yaml.safe_dump(mutated, allow_unicode=True)
    except yaml.YAMLError:
        return
    with tempfile.TemporaryDirectory() as directory:
        target = Path(directory) / which
        target.write_text(text)
        result = _check(READERS[which], target)
    if result is not None and which == "vehicle.yaml":
        assert all(math.isfinite(v) for v in result.values.values())


cells = st.one_of(st.text(max_size=8), st.sampled_from(["", "nan", "inf", "1e400", "-", "1,2", '"', "1e12",
                                                          "\ufeff", " 3 ", "0x1"]),
                  st.floats(allow_nan=True).map(repr))


@FAST
@given(which=st.sampled_from(["run.csv", "schedule.csv"]), data=st.data(), value=cells,
       action=st.sampled_from(["cell", "drop_line", "duplicate_line", "truncate", "header"]))
def test_csv_files_with_a_random_cell_or_line_changed(which, data, value, action):
    lines = (RUN_CSV if which == "run.csv" else SCHEDULE_CSV).splitlines()
    row = data.draw(st.integers(0, len(lines) - 1))
    cells_of_row = lines[row].split(",")
    if action == "cell":
        cells_of_row[data.draw(st.integers(0, len(cells_of_row) - 1))] = value
        lines[row] = ",".join(cells_of_row)
    elif action == "drop_line":
        del lines[row]
    elif action == "duplicate_line":
        lines.insert(row, lines[row])
    elif action == "truncate":
        lines = lines[:row] + [lines[row][:data.draw(st.integers(0, len(lines[row])))]]
    else:
        header = 1 if lines[0].startswith("#") else 0
        names = lines[header].split(",")
        names[data.draw(st.integers(0, len(names) - 1))] = value
        lines[header] = ",".join(names)
    with tempfile.TemporaryDirectory() as directory:
        target = Path(directory) / which
        target.write_text("\n".join(lines) + "\n")
        result = _check(READERS[which], target)
    if result is not None and which == "run.csv":
        assert len(result.time) >= 3 and all(t > s for s, t in zip(result.time, result.time[1:]))
