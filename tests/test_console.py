"""Library warnings that mean nothing to a user stay off the console; everything else reaches it."""

from pathlib import Path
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
