"""A user effect that explains a run is found whatever its bounds (issue 22 item 2).

Whether the runs determine a parameter is judged from the runs (its standard error
against its value, collinearity with the other parameters), not from the width of the
bounds the user happened to give: the same effect with bounds halved, as written, or ten
times wider is identified, selected and recovered alike. The effect files are written by
the test: an angle in degrees and a factor.
"""

from __future__ import annotations

import pytest

from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.runs.synthetic import synthesize

EFFECT = '''
import casadi as ca
from odin_ocp import Effect, Parameter


class {cls}(Effect):
    """{doc}"""
    name = "{name}"
    parameters = {{"{param}": Parameter(neutral=0.0, lower={lower!r}, upper={upper!r}, unit="{unit}")}}

    def wrench(self, x, thrust, p):
        return {wrench}
'''

#: name -> (class, doc, parameter, unit, half-width of the bounds as written, hidden value, wrench)
EFFECTS = {
    "skeg_angle": ("SkegAngle", "A skeg set at an angle (deg): a sway force from the surge speed.", "a", "deg",
                   30.0, 10.0, 'ca.vertcat(0, -25.0 * ca.sin(p["a"] * ca.pi / 180) * x[6], 0, 0, 0, 0)'),
    "yaw_leak": ("YawLeak", "A yaw moment of a factor k times 1 N s of sway speed.", "k", "1",
                 1.0, 0.4, 'ca.vertcat(0, 0, 0, 0, 0, p["k"] * 1.0 * x[7])'),
}


def effect_file(directory, name: str, widen: float):
    cls, doc, param, unit, half, _, wrench = EFFECTS[name]
    path = directory / f"{name}.py"
    path.write_text(EFFECT.format(cls=cls, doc=doc, name=name, param=param, unit=unit,
                                  lower=-half * widen, upper=half * widen, wrench=wrench))
    return path


@pytest.mark.parametrize("widen", [0.5, 1.0, 10.0], ids=["bounds-x0.5", "bounds-x1", "bounds-x10"])
@pytest.mark.parametrize("name", list(EFFECTS), ids=["angle-deg", "factor"])
def test_user_effect_is_selected_whatever_its_bounds(tmp_path, name, widen):
    _, _, param, _, _, hidden, _ = EFFECTS[name]
    vehicle = load_vehicle().with_effect_files([effect_file(tmp_path, name, widen)])
    run, _ = synthesize("problems/rectangle_adhoc.yaml", vehicle=vehicle, effects={name: {param: hidden}},
                        seed=51, name=f"{name}-{widen:g}")
    diagnosis = diagnose([run], vehicle, effects=[name])
    assert diagnosis.not_identifiable == {}, diagnosis.not_identifiable
    assert diagnosis.selected == [name], diagnosis.verdict()
    fitted, stderr = diagnosis.final.params[name][param], diagnosis.final.stderr[name][param]
    assert abs(fitted - hidden) <= 3 * stderr + 0.01 * abs(hidden), (fitted, stderr)
    assert stderr < 0.1 * abs(hidden)
    assert diagnosis.explained, diagnosis.verdict()
