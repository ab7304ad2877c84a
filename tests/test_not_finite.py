"""An effect that is NaN only in some states (issue 22, item 18): one line naming the time, the
state and the effect, instead of 156,066 CasADi and CVODES lines that name neither."""

import textwrap

import pytest

from odin_ocp.cli import main

from .conftest import PROBLEMS

SURGE = str(PROBLEMS / "surge_15N.yaml")

#: Finite wherever the load checks look (x up to 1 m); NaN beyond x = 2 m, which the surge passes.
CLIFF = '''
import casadi as ca
from odin_ocp import Effect, Parameter

class Cliff(Effect):
    name = "cliff"
    parameters = {"c": Parameter(0.0, -1.0, 1.0, "N")}

    def wrench(self, x, thrust, p):
        return ca.vertcat(p["c"] * ca.sqrt(2 - x[0]), 0, 0, 0, 0, 0)
'''


@pytest.mark.parametrize("command, start", [
    (["simulate", SURGE, "--no-figures"], "odin-ocp simulate: error: simulation of schedule 'surge_15N' stopped at "
                                          "t = 9.8"),
    (["simulate", SURGE, "--no-figures", "--method", "rk4"], "odin-ocp simulate: error: simulation of schedule "
                                                             "'surge_15N' stopped at t = 9.8"),
    (["synth", SURGE, "--effect", "cliff:c=0.5"], "odin-ocp synth: error: synthetic run of 'surge_15N' stopped at "
                                                  "t = 9."),
], ids=["simulate-cvodes", "simulate-rk4", "synth"])
def test_an_effect_that_is_nan_beyond_two_metres(tmp_path, capfd, command, start):
    path = tmp_path / "cliff.py"
    path.write_text(textwrap.dedent(CLIFF))
    out = tmp_path / "out"
    code = main(command + ["--effect-file", str(path), "--out", str(out)])
    err = capfd.readouterr().err  # the file descriptor: CVODES and CasADi write below Python
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1, err[:2000]
    assert lines[0].startswith(start), lines[0]
    assert "the model is not finite (NaN or infinite) in state x = 2" in lines[0]
    assert lines[0].endswith(f"effect 'cliff' ({path}): wrench() gives nan there")
    assert not out.exists()
