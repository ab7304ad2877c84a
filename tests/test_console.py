"""Library warnings that mean nothing to a user stay off the console; everything else reaches it."""

from pathlib import Path
import re
import sys

import casadi as ca

from odin_ocp.design.acceptance import solver_console


def _overconstrained_solver():
    # Two consistent equalities on one variable: what fixed end states look like to CasADi.
    x = ca.SX.sym("x")
    return ca.nlpsol("two_equalities", "ipopt", {"x": x, "f": x ** 2, "g": ca.vertcat(x - 1, 2 * x - 2)},
                     {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})


def test_overconstrained_warning_is_kept_off_stderr_and_other_lines_pass(capsys):
    solver = _overconstrained_solver()
    with solver_console():
        solver(x0=0, lbg=0, ubg=0)
        print("thruster 3 at its limit", file=sys.stderr)
        sys.stderr.write("an unfinished line")
    err = capsys.readouterr().err
    assert "overconstrained" not in err
    assert "thruster 3 at its limit\n" in err
    assert err.endswith("an unfinished line")


def test_the_warning_is_there_without_the_filter(capsys):
    # Guards the test above: CasADi does print it, so the filter is what removes it.
    _overconstrained_solver()(x0=0, lbg=0, ubg=0)
    assert "NLP is overconstrained" in capsys.readouterr().err


def test_solve_command_prints_no_overconstrained_warning(tmp_path, capsys):
    from odin_ocp.cli import main
    from tests.conftest import PROBLEMS

    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--out", str(tmp_path / "out"),
                 "--no-figures"]) == 0
    captured = capsys.readouterr()
    assert "overconstrained" not in captured.err + captured.out
    assert "T = 17.957813 s" in captured.out


def test_numpy_on_casadi_symbols_in_a_user_effect_gives_no_casadi_notice(tmp_path, capsys):
    """CasADi maps np.sin on a symbol and says so in a FutureWarning: noise on a user's console."""
    from odin_ocp.cli import main

    effect = tmp_path / "wobble.py"
    effect.write_text(
        "import numpy as np\nimport casadi as ca\nfrom odin_ocp import Effect, Parameter\n\n\n"
        "class Wobble(Effect):\n    \"\"\"A yaw moment that follows the roll angle.\"\"\"\n\n"
        "    name = \"wobble\"\n"
        "    parameters = {\"k\": Parameter(neutral=0.0, lower=-5.0, upper=5.0, unit=\"N m\")}\n\n"
        "    def wrench(self, x, thrust, p):\n"
        "        return ca.vertcat(0, 0, 0, 0, 0, p[\"k\"] * np.sin(x[3]))\n")
    problems = Path(__file__).resolve().parents[1] / "problems"
    assert main(["simulate", str(problems / "surge_15N.yaml"), "--effect-file", str(effect),
                 "--no-figures", "--out", str(tmp_path / "sim")]) == 0
    err = capsys.readouterr().err
    assert "numpy function" not in err and "FutureWarning" not in err


def test_numerical_libraries_warnings_stay_off_the_console_and_a_users_own_reach_it(tmp_path):
    """numpy's "Mean of empty slice" means nothing to a user (issue 27, item 11); a warning the
    user's own effect file gives is theirs, and shown."""
    effect = tmp_path / "noisy.py"
    effect.write_text(
        "import warnings\nimport numpy as np\nimport casadi as ca\nfrom odin_ocp import Effect, Parameter\n\n"
        "np.mean(np.zeros(0))\n"
        "warnings.warn(\"noisy: k is a guess\", UserWarning)\n\n\n"
        "class Noisy(Effect):\n    \"\"\"A constant yaw moment.\"\"\"\n\n"
        "    name = \"noisy\"\n"
        "    parameters = {\"k\": Parameter(neutral=0.0, lower=-5.0, upper=5.0, unit=\"N m\")}\n\n"
        "    def wrench(self, x, thrust, p):\n"
        "        return ca.vertcat(0, 0, 0, 0, 0, p[\"k\"])\n")
    import os
    import subprocess

    repo = Path(__file__).resolve().parents[1]
    # A process of its own: inside pytest every warning is pytest's to record, none reaches stderr.
    done = subprocess.run([sys.executable, "-m", "odin_ocp.cli", "simulate", str(repo / "problems" / "surge_15N.yaml"),
                           "--effect-file", str(effect), "--no-figures", "--out", str(tmp_path / "sim")],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(repo / "src")})
    assert done.returncode == 0, done.stderr
    assert "Mean of empty slice" not in done.stderr and "RuntimeWarning" not in done.stderr, done.stderr
    assert "noisy: k is a guess" in done.stderr


_ROOT_OF_MINUS = (
    "import casadi as ca\nfrom odin_ocp import Effect, Parameter\n\n\n"
    "class RootDrag(Effect):\n    \"\"\"A surge force that is NaN beyond x = 3 m (the root of a negative number).\"\"\"\n\n"
    "    name = \"root_drag\"\n"
    "    parameters = {\"k\": Parameter(neutral=0.0, lower=0.0, upper=2.0, unit=\"N\")}\n\n"
    "    def wrench(self, x, thrust, p):\n"
    "        return ca.vertcat(-p[\"k\"] * ca.sqrt(3.0 - x[0]), 0, 0, 0, 0, 0)\n")


def test_a_model_nan_where_the_solver_looks_is_one_line_without_casadis(tmp_path, capsys):
    """Issue 27 item 24: solve with an effect that is NaN beyond x = 3 m printed CasADi's
    'nlp_jac_g failed: NaN detected' and 'Failed to calculate multipliers' lines."""
    from odin_ocp.cli import main
    from tests.conftest import PROBLEMS

    (tmp_path / "root.py").write_text(_ROOT_OF_MINUS)
    vehicle = (PROBLEMS / "odin.yaml").read_text().replace(
        "effects: {}", "effects: {root_drag: {k: 1.0}}\neffect_files: [root.py]")
    assert "root_drag" in vehicle
    (tmp_path / "vehicle.yaml").write_text(vehicle)
    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--vehicle", str(tmp_path / "vehicle.yaml"),
                 "--out", str(tmp_path / "out"), "--no-figures"]) == 1
    err = capsys.readouterr().err
    assert "CasADi" not in err and "WARNING" not in err, err
    assert err.splitlines()[-1] == (
        "odin-ocp solve: error: problem 'surge_pure_4m': Ipopt did not converge (status Invalid_Number_Detected, "
        "0 iterations): the model gives NaN or infinity where the solver looked (an effect outside the states it "
        "is defined for?)")
    assert not (tmp_path / "out").exists()


class _Full:
    """A stream on a full device (``> /dev/full``)."""

    def write(self, text):
        import errno

        raise OSError(errno.ENOSPC, "No space left on device")

    def flush(self):
        self.write("")

    def isatty(self):
        return False


def test_a_full_stderr_loses_the_progress_lines_not_the_results(tmp_path, monkeypatch, capsys):
    """Issue 27 item 24: ``solve ... 2> /dev/full`` failed half-way, with no word."""
    from odin_ocp.cli import main
    from tests.conftest import PROBLEMS

    monkeypatch.setattr(sys, "stderr", _Full())
    assert main(["solve", str(PROBLEMS / "surge_pure_4m.yaml"), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    assert "T = 17.957813 s" in capsys.readouterr().out
    assert (tmp_path / "out" / "schedule.yaml").is_file()


def test_a_report_that_cannot_be_written_leaves_no_results(tmp_path, monkeypatch):
    """Issue 27 item 24: ``diagnose --json --out DIR > /dev/full`` failed with status 1 and left
    DIR behind, where the README says a failed command leaves nothing; a reader that stops
    early (``| head``) still gets the results."""
    import io

    from odin_ocp.cli import main
    from odin_ocp.validation.runs.run_file import write_run
    from odin_ocp.validation.runs.synthetic import synthesize
    from tests.conftest import PROBLEMS

    run, _ = synthesize(PROBLEMS / "surge_15N.yaml", seed=1)
    write_run(run, tmp_path / "run.csv")
    arguments = ["diagnose", str(tmp_path / "run.csv"), "--effects", "buoyancy", "--no-figures", "--json"]
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(sys, "stdout", _Full())
    assert main(arguments + ["--out", str(tmp_path / "full")]) == 1
    assert err.getvalue().strip().endswith("error: cannot write to stdout: No space left on device")
    assert not (tmp_path / "full").exists()

    class _GoneAfterAWord(io.StringIO):
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            raise OSError("no descriptor")

    monkeypatch.setattr(sys, "stdout", _GoneAfterAWord())
    assert main(arguments + ["--out", str(tmp_path / "piped")]) == 0
    assert (tmp_path / "piped" / "diagnosis.json").is_file()


def test_a_diagnosis_into_a_log_prints_progress_lines_not_a_bar(tmp_path, capsys, monkeypatch):
    """With stderr not a terminal (a log file, a notebook's ``!``), progress comes as whole lines,
    at most one every ``ProgressLines.interval`` s, and none of tqdm's carriage returns."""
    from odin_ocp.cli import main
    from odin_ocp.commands import diagnose
    from tests.conftest import PROBLEMS

    run = tmp_path / "run"
    assert main(["synth", str(PROBLEMS / "surge_15N.yaml"), "--effect", "drag:surge=1.3", "--seed", "1",
                 "--out", str(run)]) == 0
    monkeypatch.setattr(diagnose.ProgressLines, "interval", 0.0)
    capsys.readouterr()
    assert main(["diagnose", str(run / "run.csv"), "--effects", "drag,current", "--no-figures",
                 "--out", str(tmp_path / "d")]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err
    numbers = [int(m) for m in re.findall(r"^diagnose: fit (\d+) done \(.+\); \d+ s$", err, re.MULTILINE)]
    assert numbers[:2] == [1, 2] and numbers == sorted(numbers)
