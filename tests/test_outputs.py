"""--out on every command: a user's files are never lost, a failure leaves nothing behind."""

import os
from pathlib import Path

import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import OutputError
from odin_ocp.common.fileio import check_output_directory, staged_directory

from .conftest import PROBLEMS

SURGE = str(PROBLEMS / "surge_15N.yaml")
PROBLEM = str(PROBLEMS / "surge_pure_4m.yaml") if (PROBLEMS / "surge_pure_4m.yaml").exists() \
    else str(PROBLEMS / "heave_pure_2p3m.yaml")
RUN_TEXT = ("t,x,y,z,phi,theta,psi,thrust_1,thrust_2,thrust_3,thrust_4,thrust_5,thrust_6,thrust_7,thrust_8\n"
            + "".join(f"{0.1 * k:.1f},0,0,0,0,0,0,0,0,0,0,-1.64,-1.64,-1.64,-1.64\n" for k in range(40)))

#: Each command with arguments it would run with, given an input file INPUT.
COMMANDS = {
    "simulate": lambda i: ["simulate", i["schedule"]],
    "solve": lambda i: ["solve", i["problem"]],
    "export": lambda i: ["export", i["schedule"]],
    "compare": lambda i: ["compare", i["run"]],
    "synth": lambda i: ["synth", i["schedule"]],
    "diagnose": lambda i: ["diagnose", i["run"]],
    "fit": lambda i: ["fit", i["run"], "--effect", "drag"],
    "sensitivity": lambda i: ["sensitivity", i["problem"], "--local"],
    "calibrate": lambda i: ["calibrate", i["schedule"], "--param", "drag.surge", "--target", "x=4"],
    "demo": lambda i: ["demo", "--vehicle", i["vehicle"]],
}


def _inputs(tmp_path, broken=False):
    """Input files: the real ones, or files that every command refuses while reading."""
    run = tmp_path / "inputs" / "run.csv"
    run.parent.mkdir(exist_ok=True)
    if broken:
        for name in ("schedule.yaml", "problem.yaml", "vehicle.yaml"):
            (run.parent / name).write_text("arcs: [unclosed\n")
        run.write_text("t,x\n0,0\n")
        return {k: str(run.parent / f"{k}.yaml") for k in ("schedule", "problem", "vehicle")} | {"run": str(run)}
    run.write_text(RUN_TEXT)
    return {"schedule": SURGE, "problem": PROBLEM, "run": str(run), "vehicle": str(PROBLEMS / "odin.yaml")}


def _snapshot(directory):
    return {p.relative_to(directory).as_posix(): p.read_bytes() for p in directory.rglob("*") if p.is_file()}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_existing_out_with_a_users_file_is_refused_untouched(tmp_path, capsys, command):
    inputs = _inputs(tmp_path)
    out = tmp_path / "r"
    out.mkdir()
    (out / "pool_run_2007.csv").write_text("precious\n")
    (out / "notes").mkdir()
    before = _snapshot(out)
    assert main(COMMANDS[command](inputs) + ["--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (f"odin-ocp {command}: error: {out}: holds 'notes/', which this command does not write; "
                   "give a new or empty directory (nothing was changed)")
    assert _snapshot(out) == before and (out / "notes").is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["inputs", "r"]


@pytest.mark.parametrize("command", list(COMMANDS))
def test_out_that_is_a_file_is_refused_untouched(tmp_path, capsys, command):
    inputs = _inputs(tmp_path)
    out = tmp_path / "f.txt"
    out.write_text("mine\n")
    assert main(COMMANDS[command](inputs) + ["--out", str(out)]) == 1
    assert capsys.readouterr().err.strip().endswith(
        f"{out}: exists and is not a directory (--out names a directory)")
    assert out.read_text() == "mine\n"


@pytest.mark.parametrize("command", list(COMMANDS))
def test_failed_command_leaves_no_output(tmp_path, capsys, command):
    inputs = _inputs(tmp_path, broken=True)
    out = tmp_path / "new" / "result"
    assert main(COMMANDS[command](inputs) + ["--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"odin-ocp {command}: error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["inputs"]


def test_rerun_replaces_own_files_and_keeps_the_neighbours(tmp_path, capsys):
    out = tmp_path / "surge"
    assert main(["simulate", SURGE, "--out", str(out)]) == 0
    assert main(["export", SURGE, "--out", str(out)]) == 0
    (out / "states.png").write_bytes(b"old figure")
    exported = (out / "export.csv").read_bytes()
    # A second simulation without figures: its old figure goes, export's table stays.
    assert main(["simulate", SURGE, "--out", str(out), "--no-figures"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["export.csv", "trajectory.csv"]
    assert (out / "export.csv").read_bytes() == exported
    assert not [p for p in tmp_path.rglob(".*")]


def test_out_dot_works_in_an_empty_directory_and_is_refused_elsewhere(tmp_path, capsys, monkeypatch):
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    assert main(["simulate", SURGE, "--out", ".", "--no-figures"]) == 0
    assert main(["simulate", SURGE, "--out", ".", "--no-figures"]) == 0
    assert sorted(os.listdir(here)) == ["trajectory.csv"]
    assert sorted(os.listdir(tmp_path)) == ["here"]
    (here / "thesis.tex").write_text("x")
    assert main(["simulate", SURGE, "--out", "."]) == 1
    assert "holds 'thesis.tex'" in capsys.readouterr().err
    assert sorted(os.listdir(here)) == ["thesis.tex", "trajectory.csv"]


def test_unwritable_parent_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    parent = tmp_path / "locked"
    parent.mkdir()
    real_access = os.access
    monkeypatch.setattr("odin_ocp.common.fileio.os.access",
                        lambda path, mode: False if os.fspath(path) == str(parent) else real_access(path, mode))
    called = []
    monkeypatch.setattr("odin_ocp.model.simulate.simulate", lambda *a, **k: called.append(1))
    assert main(["simulate", SURGE, "--out", str(parent / "a" / "b")]) == 1
    assert capsys.readouterr().err.strip() == (f"odin-ocp simulate: error: {parent / 'a' / 'b'}: cannot create it, "
                                               f"{parent} is not writable")
    assert not called and not any(parent.iterdir())


def test_file_names_are_refused_as_directories(tmp_path):
    with pytest.raises(OutputError, match=r"run.csv: --out names a directory, not a file \(e.g. .*run\)"):
        check_output_directory(tmp_path / "run.csv", ["run.csv"])


def test_a_failure_inside_the_stage_changes_nothing(tmp_path):
    fresh, existing = tmp_path / "fresh", tmp_path / "existing"
    existing.mkdir()
    (existing / "a.csv").write_text("old")
    for target in (fresh, existing):
        with pytest.raises(RuntimeError):
            with staged_directory(target, ["a.csv", "b.png"]) as stage:
                (stage / "a.csv").write_text("new")
                raise RuntimeError("solver died")
    assert not fresh.exists()
    assert sorted(os.listdir(existing)) == ["a.csv"] and (existing / "a.csv").read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["existing"]


def test_nested_directories_of_ours_are_merged(tmp_path):
    out = tmp_path / "demo"
    (out / "compare").mkdir(parents=True)
    (out / "compare" / "xy.png").write_text("stale")
    with staged_directory(out, ["summary.json", "compare/compare.json", "compare/xy.png"]) as stage:
        (stage / "compare").mkdir()
        (stage / "compare" / "compare.json").write_text("{}")
        (stage / "summary.json").write_text("{}")
    assert _snapshot(out) == {"summary.json": b"{}", "compare/compare.json": b"{}"}
    (out / "compare" / "mine.txt").write_text("x")
    with pytest.raises(OutputError, match=r"holds 'compare/mine.txt'"):
        with staged_directory(out, ["summary.json", "compare/compare.json", "compare/xy.png"]):
            pass


def test_default_out_needs_a_writable_working_directory(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    real_access = os.access
    monkeypatch.setattr("odin_ocp.common.fileio.os.access",
                        lambda path, mode: False if Path(path).absolute() == tmp_path else real_access(path, mode))
    assert main(["simulate", SURGE]) == 1
    assert capsys.readouterr().err.strip() == "odin-ocp simulate: error: results: cannot create it, . is not writable"
    assert os.listdir(tmp_path) == []


def test_a_directory_the_system_refuses_is_one_line(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("odin_ocp.common.fileio.tempfile.mkdtemp", refuse)
    with pytest.raises(OutputError, match=r"new: cannot write in .* \(Permission denied\)"):
        with staged_directory(tmp_path / "new", ["a.csv"]):
            pass
    assert os.listdir(tmp_path) == []


def test_examples_refuses_a_directory_of_other_files(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("x")
    assert main(["examples", str(out)]) == 1
    assert "holds 'thesis.tex'" in capsys.readouterr().err
    assert os.listdir(out) == ["thesis.tex"]
    assert main(["examples", str(tmp_path / "f.txt")]) == 1
    assert not (tmp_path / "f.txt").exists()


def test_a_read_only_existing_directory_is_refused_not_replaced(tmp_path, capsys, monkeypatch):
    out = tmp_path / "ro"
    out.mkdir()
    (out / "trajectory.csv").write_text("earlier")
    real_access = os.access
    monkeypatch.setattr("odin_ocp.common.fileio.os.access",
                        lambda path, mode: False if Path(path) == out else real_access(path, mode))
    assert main(["simulate", SURGE, "--out", str(out)]) == 1
    assert capsys.readouterr().err.strip() == f"odin-ocp simulate: error: {out}: directory is not writable"
    assert (out / "trajectory.csv").read_text() == "earlier" and sorted(os.listdir(tmp_path)) == ["ro"]
