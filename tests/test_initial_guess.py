"""The closed-form 1-DOF drag arcs against numerical integration, and the bang-bang optimum."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from odin_ocp.design.direct.initial_guess import DragArc, bang_bang_1dof


def integrated(mass, d1, d2, force, v0, times):
    rhs = lambda _t, y: [y[1], (force - d1 * y[1] - d2 * y[1] * abs(y[1])) / mass]  # noqa: E731
    sol = solve_ivp(rhs, (0.0, times[-1]), [0.0, v0], t_eval=times, rtol=1e-12, atol=1e-13, method="DOP853")
    return sol.y


CASES = {
    "push, quadratic drag": (196.55, 35.789, 36.836, 15.0, 0.0),
    "brake, real roots": (196.55, 35.789, 5.0, -15.0, 0.4),
    "brake, complex roots": (196.55, 3.0, 36.836, -15.0, 0.4),
    "brake, double root": (100.0, 20.0, 10.0, -10.0, 0.5),
    "linear drag only": (50.0, 12.0, 0.0, 8.0, 0.1),
    "no drag": (50.0, 0.0, 0.0, 8.0, 0.1),
}


@pytest.mark.parametrize("mass, d1, d2, force, v0", CASES.values(), ids=CASES.keys())
def test_arc_matches_integration(mass, d1, d2, force, v0):
    arc = DragArc(mass, d1, d2, force, v0)
    horizon = arc.stop_time() if force < 0 else 20.0
    times = np.linspace(0.0, horizon, 25)
    pos, vel = arc.state(times)
    np.testing.assert_allclose(np.vstack([pos, vel]), integrated(mass, d1, d2, force, v0, times), atol=1e-9)
    if force < 0:
        assert vel[-1] == pytest.approx(0.0, abs=1e-12)


DRAG = st.one_of(st.just(0.0), st.floats(0.01, 60.0))


@settings(max_examples=100, deadline=None)
@example(mass=494.0, d1=0.01171875, d2=0.0, push=19.0, brake=1.0, distance=0.125)  # light linear drag (CI)
@given(mass=st.floats(5.0, 500.0), d1=DRAG, d2=DRAG,
       push=st.floats(0.5, 40.0), brake=st.floats(0.5, 40.0), distance=st.floats(0.05, 6.0))
def test_bang_bang_stops_at_the_distance(mass, d1, d2, push, brake, distance):
    """Integrating the bang-bang forces numerically lands at rest on the distance."""
    bb = bang_bang_1dof(mass, d1, d2, push, brake, distance)
    first = integrated(mass, d1, d2, push, 0.0, np.array([0.0, bb.switch_time]))[:, -1]
    rhs = lambda _t, y: [y[1], (-brake - d1 * y[1] - d2 * y[1] * abs(y[1])) / mass]  # noqa: E731
    second = solve_ivp(rhs, (0.0, bb.final_time - bb.switch_time), first, rtol=1e-12, atol=1e-13,
                       method="DOP853").y[:, -1]
    assert second[0] == pytest.approx(distance, rel=1e-7, abs=1e-9)
    assert second[1] == pytest.approx(0.0, abs=1e-7 * max(1.0, first[1]))
    pos, vel = bb.states(np.array([bb.switch_time, bb.final_time]))
    np.testing.assert_allclose(pos, [first[0], distance], rtol=1e-7, atol=1e-9)
    assert vel[0] == pytest.approx(first[1], rel=1e-7, abs=1e-12)
