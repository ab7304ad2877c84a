"""The ``thruster_position`` effect: thrusters mounted lower than the allocation says (issue 25 item 3).

The moment is checked against (0, 0, z) x (d f) by hand, and a hidden height of the 2016 BlueROV's
surge pair is recovered from a synthetic yaw-and-surge run (the pitch rate follows the surge force).
"""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import Arc, Schedule
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.fitting.effect_fitter import EffectFitter
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import PROBLEMS


def test_a_surge_pair_below_the_centre_of_gravity_pitches_the_nose_up_by_z_times_its_thrust(bluerov):
    model = OdinModel(bluerov)
    thrust = np.array([0.0, 0.0, 10.0, 10.0, 0.0, 0.0])  # thrusters 3 and 4: surge
    x = np.zeros(12)
    p = model.parameters({"thruster_position.z3": 0.05, "thruster_position.z4": 0.05})
    nominal = model.evaluate(x, thrust)
    moved = model.evaluate(x, thrust, p)
    def inertia(axis):
        return sum(model.p_nominal[model.index[f"{kind}.{axis}"]] for kind in ("inertia", "added_inertia"))

    assert inertia("pitch") == pytest.approx(0.7987)  # the file's B_q

    assert moved[10] - nominal[10] == pytest.approx(0.05 * 20.0 / inertia("pitch"), rel=1e-9)  # q' = M / I
    assert moved[9] == pytest.approx(nominal[9], abs=1e-12) and moved[11] == pytest.approx(nominal[11], abs=1e-12)
    # The sway thruster (6, d = (0, -1, 0)) 4 cm lower rolls the vehicle: K = -z d_y f = +0.04 f.
    sway = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 10.0])
    rolled = model.evaluate(x, sway, model.parameters({"thruster_position.z6": 0.04}))
    assert rolled[9] - model.evaluate(x, sway)[9] == pytest.approx(0.04 * 10.0 / inertia("roll"), rel=1e-9)
    # A vertical thruster's height moves nothing.
    heave = np.array([10.0, 10.0, 0.0, 0.0, 10.0, 0.0])
    assert np.allclose(model.evaluate(x, heave, model.parameters({"thruster_position.z1": 0.1})),
                       model.evaluate(x, heave), atol=1e-12)


@pytest.mark.parametrize("height", [0.03, -0.05], ids=["3cm-below", "5cm-above"])
def test_a_hidden_height_of_the_surge_pair_is_recovered(bluerov, height):
    forward, back = np.array([0, 0, 12.0, 12.0, 0, 0]), np.array([0, 0, -10.0, -10.0, 0, 0])
    turn = np.array([0, 0, 8.0, -8.0, 0, 0])
    arcs = tuple(Arc(1.5, thrusts=t) for t in (forward, turn, back, forward, -turn, back, forward))
    run, _ = synthesize(Schedule(arcs, name="surge telegraph"), vehicle=bluerov, seed=11,
                        effects={"thruster_position": {"z3": height, "z4": height}},
                        channels=("z", "phi", "theta", "psi", "p", "q", "r"), name="surge_pair")
    fit = EffectFitter([run], bluerov).fit(["thruster_position"], parameters={"thruster_position": ["z3", "z4"]})
    assert fit.success
    for name in ("z3", "z4"):
        value, error = fit.params["thruster_position"][name], fit.stderr["thruster_position"][name]
        assert value == pytest.approx(height, abs=max(3 * error, 0.003)), (name, value, error)


def test_a_pure_turn_holds_roll_and_pitch_with_the_pair_at_its_fitted_heights(bluerov, tmp_path):
    """A surge pair mounted 2.1 and 2.6 cm off (the diagnosis's fit of the 2016 runs) turns its
    yaw torque into a pitch moment (z3 - z4) f: the pure turn's held components hold only if the
    design's wrench has that moment too (it missed by 2.7 deg of roll before)."""
    import yaml

    from odin_ocp.design.pipeline import solve_single
    from odin_ocp.design.problem import load_problem

    document = yaml.safe_load(bluerov.to_yaml())
    document.setdefault("effects", {})["thruster_position"] = {"z3": -0.0211, "z4": -0.0263}
    path = tmp_path / "bluerov_heights.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    problem = load_problem(PROBLEMS / "bluerov_2016_yaw_180.yaml", load_vehicle(path))
    model = OdinModel(problem.vehicle)
    thrust = np.array([0.0, 0.0, 8.0, -8.0, 0.0, 0.0])
    moment = np.array(model.thruster_wrench(thrust, model.p_nominal)).ravel()
    plain = OdinModel(bluerov)
    assert moment[4] - np.array(plain.thruster_wrench(thrust, plain.p_nominal)).ravel()[4] \
        == pytest.approx((-0.0211 + 0.0263) * 8.0, rel=1e-9)
    report, _, _ = solve_single(problem, model)
    assert report["status"] == "solved"
    assert report["schedule"]["resim_final_error"]["attitude"] < 0.01
