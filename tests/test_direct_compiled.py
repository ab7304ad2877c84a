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


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_two_processes_needing_one_library_compile_it_once(tmp_path, monkeypatch):
    """Two test workers (or two commands) that need the same library at once: one gcc, both load it."""
    import os
    import shutil
    import subprocess

    import casadi as ca

    from odin_ocp.common import compiled

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("ODIN_OCP_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("ODIN_OCP_NO_COMPILE", raising=False)
    log = tmp_path / "gcc.log"
    run = subprocess.run

    def counted(command, *args, **kwargs):
        if command[0] == "gcc":
            with open(log, "a") as out:
                out.write(f"{os.getpid()}\n")
        return run(command, *args, **kwargs)

    monkeypatch.setattr(compiled.subprocess, "run", counted)
    x = ca.SX.sym("x", 2)
    function = ca.Function("odin_lock_test", [x], [ca.exp(x) * x])
    children = []
    for _ in range(2):
        pid = os.fork()
        if pid == 0:  # each child: compile, check the compiled function, exit with the verdict
            try:
                loaded = compiled.compiled(function)
                value = np.asarray(loaded(np.array([1.0, 2.0]))).ravel()
                ok = loaded.class_name() == "External" and np.allclose(value, [np.e, 2 * np.exp(2.0)])
            except BaseException:
                ok = False
            os._exit(0 if ok else 1)
        children.append(pid)
    assert [os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) for pid in children] == [0, 0]
    assert len(log.read_text().split()) == 1
    assert len(list((tmp_path / "cache").glob("odin_lock_test_*.so"))) == 1
