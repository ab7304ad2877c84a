"""The switching-time schedule's own sensitivities on surge_pure_4m against the closed-form optimum.

The exact minimum-time rest-to-rest surge of 4 m with |F1| <= 15 N is two arcs: full push
until the speed v1, full brake until rest. On each arc m v' = +-F - D1 v - D2 v^2 integrates
in closed form (a logarithm while pushing: real roots; an arctangent while braking: complex
roots), so T*(D1, D2) is one root find on v1, independent of any solver in the package.
"""

import json
import math

import pytest
from scipy.optimize import brentq

from odin_ocp.cli import main

from .conftest import PROBLEMS

PROBLEM = PROBLEMS / "surge_pure_4m.yaml"
MASS, D1, D2, LIMIT, DISTANCE = 126.55 + 70.0, 35.789, 36.836, 15.0, 4.0


def _push(v, m, d1, d2, f):
    """Time and distance to accelerate from rest to v under +f (roots v+ > 0 > v-)."""
    root = math.sqrt(d1 * d1 + 4 * d2 * f)
    vp, vm = (-d1 + root) / (2 * d2), (-d1 - root) / (2 * d2)
    gap = vp - vm
    t = m / (d2 * gap) * math.log(vp * (v - vm) / ((vp - v) * -vm))
    x = -m / (d2 * gap) * (vp * math.log((vp - v) / vp) - vm * math.log((v - vm) / -vm))
    return t, x


def _brake(v, m, d1, d2, f):
    """Time and distance to stop from v under -f (d2 (v + b)^2 + d2 c^2 = d2 v^2 + d1 v + f)."""
    b = d1 / (2 * d2)
    c = math.sqrt(f / d2 - b * b)
    angle = math.atan((v + b) / c) - math.atan(b / c)
    t = m / (d2 * c) * angle
    x = m / d2 * (0.5 * math.log(((v + b) ** 2 + c * c) / (b * b + c * c)) - b / c * angle)
    return t, x


def closed_form_time(m=MASS, d1=D1, d2=D2, f=LIMIT, distance=DISTANCE):
    """T* of the two-arc optimum: the switch speed v1 puts the stop exactly at ``distance``."""
    top = (-d1 + math.sqrt(d1 * d1 + 4 * d2 * f)) / (2 * d2)
    reach = lambda v: _push(v, m, d1, d2, f)[1] + _brake(v, m, d1, d2, f)[1] - distance  # noqa: E731
    v1 = brentq(reach, 1e-9, top * (1 - 1e-15), xtol=1e-15, rtol=1e-15)
    return _push(v1, m, d1, d2, f)[0] + _brake(v1, m, d1, d2, f)[0]


def test_closed_form_reproduces_the_reference_optimum():
    # docs/spec.md section 4: 4 m of surge with 15 N takes T* = 17.957813 s.
    assert closed_form_time() == pytest.approx(17.957813, abs=1e-6)


def test_schedule_sensitivities_are_exact(capsys, tmp_path):
    h = 1e-5
    exact_d1 = (closed_form_time(d1=D1 * (1 + h)) - closed_form_time(d1=D1 * (1 - h))) / (2 * h * D1)
    exact_d2 = (closed_form_time(d2=D2 * (1 + h)) - closed_form_time(d2=D2 * (1 - h))) / (2 * h * D2)
    assert main(["sensitivity", str(PROBLEM), "--local", "--json", "--out", str(tmp_path / "s"),
                 "--no-figures"]) == 0
    report = json.loads(capsys.readouterr().out)
    schedule = report["schedule"]
    assert schedule["final_time"] == pytest.approx(closed_form_time(), rel=1e-7)
    assert schedule["d_final_time"]["drag.linear.surge"] == pytest.approx(exact_d1, rel=5e-4)
    assert schedule["d_final_time"]["drag.quadratic.surge"] == pytest.approx(exact_d2, rel=5e-4)
    # The direct NLP's derivative carries the O(1/N) error of the switch inside a grid
    # interval (~0.9 % at N = 100); the schedule's is far closer.
    direct_error = abs(report["d_final_time"]["drag.linear.surge"] / exact_d1 - 1)
    schedule_error = abs(schedule["d_final_time"]["drag.linear.surge"] / exact_d1 - 1)
    assert schedule_error < direct_error / 10
