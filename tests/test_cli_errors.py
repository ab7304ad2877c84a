"""Bad command-line input: one line, a non-zero exit, nothing written (issue 13's list)."""

import json
import math

import numpy as np
import pytest
import yaml

from odin_ocp.cli import main
from odin_ocp.common.errors import RunFileError, SizeError
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.studies.calibrate import calibrate
from odin_ocp.validation.runs import run_file as runs
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS

SURGE = str(PROBLEMS / "surge_15N.yaml")
THRUSTS = ",".join(f"thrust_{i}" for i in range(1, 9))


def _one_line(capsys, code, expected_code=1):
    assert code == expected_code
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "Traceback" not in captured.err
    return err.splitlines()[-1] if expected_code == 2 else err


@pytest.mark.parametrize("dt", ["0", "-1", "nan", "inf", "fast"])
def test_simulate_refuses_a_bad_dt(tmp_path, capsys, dt):
    code = main(["simulate", SURGE, "--dt", dt, "--out", str(tmp_path / "o")])
    assert _one_line(capsys, code, 2) == (f"odin-ocp simulate: error: argument --dt: must be a positive "
                                          f"number, got '{dt}'")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("seed, message", [("-1", "must lie between 0 and 4294967295, got -1"),
                                           ("4294967296", "must lie between 0 and 4294967295"),
                                           ("1.5", "must be a whole number, got '1.5'")],
                         ids=["negative", "too-big", "fraction"])
def test_synth_refuses_a_bad_seed(tmp_path, capsys, seed, message):
    code = main(["synth", SURGE, "--seed", seed, "--out", str(tmp_path / "o")])
    assert message in _one_line(capsys, code, 2)
    assert not (tmp_path / "o").exists()


def test_synth_names_the_effect_option_not_the_vehicle_file(tmp_path, capsys):
    code = main(["synth", SURGE, "--effect", "drag:surge=-1", "--out", str(tmp_path / "o")])
    assert _one_line(capsys, code) == ("odin-ocp synth: error: --effect: field 'effects.drag.surge' must not be "
                                       "negative, got -1")
    assert not (tmp_path / "o").exists()


def test_huge_schedules_and_steps_are_refused_before_allocating(tmp_path, capsys, model):
    huge = tmp_path / "huge.yaml"
    huge.write_text("arcs:\n  - {duration: 1.0e+9, wrench: {F3: 6.5445}}\n")
    code = main(["simulate", str(huge), "--out", str(tmp_path / "o")])
    assert _one_line(capsys, code) == (
        "odin-ocp simulate: error: simulating 1e+09 s at dt = 0.05 s makes 2e+10 samples, more than "
        "the 2,000,000 this tool holds; use a larger dt or a shorter schedule")
    code = main(["simulate", SURGE, "--dt", "1e-7", "--out", str(tmp_path / "o")])
    assert "simulating 30 s at dt = 1e-07 s makes 3e+08 samples" in _one_line(capsys, code)
    code = main(["synth", str(huge), "--out", str(tmp_path / "o")])
    assert "a run of 1e+09 s at 10 Hz makes 1e+10 samples" in _one_line(capsys, code)
    assert not (tmp_path / "o").exists()
    with pytest.raises(SizeError):
        simulate(model, load_schedule(huge))


def test_a_zero_length_schedule_is_not_simulated(tmp_path, capsys):
    empty = tmp_path / "empty.yaml"
    empty.write_text("arcs:\n  - {duration: 0, wrench: {F3: 6.5445}}\n")
    code = main(["simulate", str(empty), "--out", str(tmp_path / "o")])
    assert _one_line(capsys, code) == "odin-ocp simulate: error: schedule 'empty' lasts 0 s: nothing to simulate"


def _run_text(rows, scale=1.0):
    lines = [f"t,x,{THRUSTS}"]
    lines += [f"{0.1 * k:.1f},{0.01 * k * scale:.6g},1,1,1,1,-1.6,-1.6,-1.6,-1.6" for k in range(rows)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("rows", [1, 2])
def test_a_run_of_one_or_two_rows_is_too_short(tmp_path, capsys, rows):
    path = tmp_path / "tiny.csv"
    path.write_text(_run_text(rows))
    with pytest.raises(RunFileError, match=rf"tiny.csv: run too short: {rows} samples? \(at least 3"):
        read_run(path)
    code = main(["compare", str(path), "--out", str(tmp_path / "c")])
    assert "run too short" in _one_line(capsys, code)
    assert not (tmp_path / "c").exists()


def test_positions_beyond_any_pool_are_refused(tmp_path):
    path = tmp_path / "scaled.csv"
    path.write_text(_run_text(10, scale=1e12))
    with pytest.raises(RunFileError, match=r"scaled.csv: line 3, column 2 \('x'\): 1e\+10 m is beyond any "
                                           r"plausible value \(\|x\| <= 100000 m\); wrong unit\?"):
        read_run(path)
    # In centimetres, as the header says, the same numbers are fine.
    path.write_text(_run_text(10).replace("t,x,", "t,x [cm],"))
    assert read_run(path).measured["x"][9] == pytest.approx(0.0009)
    # phi is 720 deg on the first row, blank (an empty cell) on the others.
    path.write_text(_run_text(5).replace("t,x,", "t,x,phi,").replace(",1,1,1,1,", ",,1,1,1,1,")
                    .replace(",,1,1,1,1,", ",720,1,1,1,1,", 1))
    with pytest.raises(RunFileError, match=r"column 3 \('phi'\): 720 deg is beyond"):
        read_run(path)


def test_run_size_is_checked_before_parsing(tmp_path, monkeypatch):
    monkeypatch.setattr(runs, "MAX_RUN_SAMPLES", 50)
    path = tmp_path / "long.csv"
    path.write_text(_run_text(80))
    with pytest.raises(RunFileError, match=r"long.csv: 80 lines of samples; at most 50 are read"):
        read_run(path)


def test_a_long_run_reads_with_progress_and_the_same_numbers(tmp_path, monkeypatch):
    import tqdm

    path = tmp_path / "long.csv"
    path.write_text(_run_text(400))
    plain = read_run(path)
    bars = []

    class Recorder(tqdm.tqdm):
        def __init__(self, *args, **kwargs):
            bars.append(kwargs)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(runs, "_PROGRESS_ROWS", 100)
    monkeypatch.setattr(tqdm, "tqdm", Recorder)
    shown = read_run(path)
    assert [(b["total"], b["desc"]) for b in bars] == [(400, "reading long.csv")]
    np.testing.assert_array_equal(shown.measured["x"], plain.measured["x"])
    assert plain.measured["x"][399] == pytest.approx(3.99)


def test_calibrate_refuses_what_it_cannot_answer(tmp_path, capsys):
    base = ["calibrate", SURGE, "--param", "drag.surge"]
    cases = [
        (["--target", "x=4", "--at", "500"], "observation time 500 s is outside schedule 'surge_15N' "
                                             "(0 to 30 s): the model cannot extrapolate it"),
        (["--target", "x=nan"], "--target x=nan: 'nan' is not a finite number"),
        (["--target", "speed=1"], "--target speed=1: unknown state 'speed' (known: x y z phi theta psi u v w p q r)"),
        (["--target", "q=4"], "q does not depend on drag.surge on this schedule"),
    ]
    for extra, message in cases:
        err = _one_line(capsys, main(base + extra + ["--out", str(tmp_path / "c")]))
        assert err.startswith("odin-ocp calibrate: error: ") and message in err, err
    assert _one_line(capsys, main(base + ["--target", "x=4", "--at", "-3"]), 2).endswith(
        "argument --at: must be a positive number, got '-3'")
    assert not (tmp_path / "c").exists()


def test_calibrate_out_writes_its_report_and_figure(tmp_path, capsys, model):
    out = tmp_path / "cal"
    assert main(["calibrate", SURGE, "--param", "drag.surge", "--target", "x=4.2", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["calibration.json", "calibration.png"]
    report = json.loads((out / "calibration.json").read_text())
    value = report["parameters"]["drag.surge"]
    # The written answer, simulated independently, ends at the observation.
    p = model.p_nominal.copy()
    from odin_ocp.model.parameters import INDEX

    p[INDEX["drag.surge"]] = value
    assert simulate(model, load_schedule(SURGE), p=p).final_state[0] == pytest.approx(4.2, abs=1e-6)
    assert report["targets"] == {"x": 4.2} and report["success"] is True


def test_calibrate_library_refuses_non_finite_targets(model):
    with pytest.raises(Exception, match=r"target x = nan is not a finite number"):
        calibrate(model, load_schedule(SURGE), {"x": math.nan}, ["drag.surge"])


def test_an_unexpected_exception_is_one_line_with_exit_2(monkeypatch, capsys, tmp_path):
    import odin_ocp.commands.simulate as command

    def broken(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(command, "run", broken)
    code = main(["simulate", SURGE, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith("odin-ocp simulate: internal error: ZeroDivisionError: float division by zero (at ")
    assert "please report it" in err


def test_examples_copies_the_shipped_files_and_keeps_edited_ones(tmp_path, capsys):
    out = tmp_path / "mine"
    assert main(["examples", str(out)]) == 0
    shipped = sorted(p.name for p in PROBLEMS.iterdir() if p.suffix in (".yaml", ".py")
                     and not p.name.startswith(("bluerov_2016", "tauv_2022")))
    assert sorted(p.name for p in out.iterdir()) == shipped
    # The 2016 BlueROV files embed unlicensed measured data: repository only.
    assert (PROBLEMS / "bluerov_2016.yaml").is_file() and not (out / "bluerov_2016.yaml").exists()
    # The tutorial's user effect comes along, and loads from the copy.
    assert "compressible_hull.py" in shipped
    from odin_ocp.model.effect_files import load_effect_file

    assert [e.name for e in load_effect_file(out / "compressible_hull.py")] == ["compressible_hull"]
    for name in shipped:
        assert (out / name).read_bytes() == (PROBLEMS / name).read_bytes()
    # A copied problem finds its vehicle beside it.
    from odin_ocp.design.problem import load_problem

    assert load_problem(out / "surge_pure_4m.yaml").vehicle.name == "ODIN"
    edited = (out / "surge_15N.yaml").read_text().replace("F1: 15", "F1: 12")
    (out / "surge_15N.yaml").write_text(edited)
    assert main(["examples", str(out)]) == 0
    assert "kept your edited surge_15N.yaml" in capsys.readouterr().out
    assert (out / "surge_15N.yaml").read_text() == edited
    assert yaml.safe_load(edited)["arcs"][0]["wrench"]["F1"] == 12


def test_demo_takes_a_vehicle(tmp_path, capsys):
    broken = tmp_path / "v.yaml"
    broken.write_text("name: x\nmass: heavy\n")
    code = main(["demo", "--vehicle", str(broken), "--out", str(tmp_path / "d")])
    assert _one_line(capsys, code) == f"odin-ocp demo: error: {broken}: field 'mass' must be a finite number, got 'heavy'"
    assert not (tmp_path / "d").exists()



def test_installed_examples_are_found_in_the_namespace_package(tmp_path, monkeypatch):
    """After `pip install .` the examples are odin_ocp.examples, a folder without __init__.py."""
    from importlib.readers import MultiplexedPath

    from odin_ocp.common import outputs

    (tmp_path / "odin.yaml").write_text("name: x\n")
    (tmp_path / "notes.txt").write_text("not an example")
    monkeypatch.setattr(outputs.resources, "files", lambda package: MultiplexedPath(str(tmp_path)))
    assert outputs.example_files() == {"odin.yaml": tmp_path / "odin.yaml"}
