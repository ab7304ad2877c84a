"""The "compiled" backend of the direct solver gives the same NLP as the "sx" backend."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from odin_ocp.design.direct.transcription import DirectTranscription
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.design.problem import load_problem

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
T_STAR = 17.957813          # docs/spec.md section 4, 4 m with 15 N


def _pair(problem):
    model = OdinModel(problem.vehicle)
    sx = DirectTranscription(problem, model).solve()
    compiled = DirectTranscription(problem, model, backend="compiled").solve()
    return sx, compiled


@pytest.mark.parametrize("name, objective", [("surge_pure_4m", "time"), ("surge_pure_4m_thrusters", "time"),
                                             ("surge_pure_4m", "energy")],
                         ids=["surge-wrench-time", "surge-thrusters-time", "surge-wrench-energy"])
def test_compiled_backend_matches_sx(name, objective):
    problem = load_problem(PROBLEMS / f"{name}.yaml")
    if objective == "energy":
        problem = replace(problem.with_intervals(50), objective="energy", duration=25.0)
    sx, compiled = _pair(problem)
    assert compiled.success and sx.success
    assert compiled.objective == pytest.approx(sx.objective, rel=1e-9)
    assert compiled.iterations == sx.iterations
    np.testing.assert_allclose(compiled.states, sx.states, atol=1e-7)
    np.testing.assert_allclose(compiled.lam_p, sx.lam_p, rtol=1e-6, atol=1e-8)
    if name == "surge_pure_4m" and objective == "time":
        assert abs(compiled.final_time - T_STAR) / T_STAR < 2e-4


def test_compiled_jacobian_and_hessian_equal_the_symbolic_ones():
    """6-DOF: the assembled sparse Jacobian and Hessian equal CasADi's own (map backend)."""
    problem = load_problem(PROBLEMS / "bench_surge_6dof.yaml").with_intervals(20)
    model = OdinModel(problem.vehicle)
    ours = DirectTranscription(problem, model, backend="compiled")
    ref = DirectTranscription(problem, model, backend="map")
    rng = np.random.default_rng(3)
    x = ours.bang_bang_guess()["x"] + 0.01 * rng.standard_normal(len(ours.lower_bounds))
    lam_g = rng.standard_normal(ours.n_constraints)
    p = model.p_nominal
    for name, args in [("nlp_jac_g", (x, p)), ("nlp_hess_l", (x, p, 1.0, lam_g))]:
        a = ours.solver.get_function(name)(*args)
        b = ref.solver.get_function(name)(*args)
        a, b = (a[-1], b[-1]) if isinstance(a, tuple) else (a, b)
        scale = max(1.0, float(np.max(np.abs(b.full()))))
        assert float(np.max(np.abs((a - b).full()))) < 1e-12 * scale, name
