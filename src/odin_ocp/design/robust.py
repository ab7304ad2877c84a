"""One schedule for several models: the scenario NLP of ``solve --robust``.

A minimum-time direct multiple shooting (the transcription's grid: ``N`` equal intervals of
``T / N``, ``M`` RK4 steps each, the same scaled controls :class:`Parameterisation` gives)
in which the controls are shared and every scenario, a parameter vector, has its own states.
Every scenario (the first is the nominal model) ends within the problem's tolerance of the
target, as a box (pinning the nominal one to the target exactly makes the NLP stall): ``tolerance.position / sqrt(m)`` on each of
the ``m`` fixed position components, the same for the velocity, ``tolerance.attitude`` on
each fixed angle and the velocity's number (rad/s) on each fixed angular rate. The commands
are the nominal model's: a pure motion's held wrench components keep their nominal hold
values in every scenario (the thrusters cannot know which model is true).

Which scenarios, and how far out, is the caller's choice (:mod:`odin_ocp.studies.robust`
puts them on the fit's covariance ellipsoid). The result is the grid's piecewise-constant
schedule, equal neighbouring intervals merged.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..common.errors import SolverError
from ..model.dynamics import N_STATES, rk4_step
from ..model.schedule import Schedule
from . import acceptance
from .direct.parameterisation import Parameterisation
from .switching.arc_nlp import merge_equal_arcs

#: Weight (s) of the sum of squared changes of the scaled control between intervals.
REGULARISATION = 1e-3
#: Ipopt options of the scenario NLP (exact Hessian by CasADi's AD).
ROBUST_IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-9,
                "ipopt.acceptable_tol": 1e-6, "ipopt.max_iter": 1000, "ipopt.mu_strategy": "adaptive"}


@dataclass
class ScenarioSolution:
    """The shared schedule of a scenario NLP.

    Attributes
    ----------
    schedule : Schedule
    final_time : float
    scenarios : int
    ipopt_status : str
    iterations : int
    solve_seconds : float
    raw : numpy.ndarray
        The NLP's solution (a warm start for scenarios a little further out).
    """

    schedule: Schedule
    final_time: float
    scenarios: int
    ipopt_status: str
    iterations: int
    solve_seconds: float
    raw: np.ndarray | None = None


def end_box(problem, param: Parameterisation) -> tuple[np.ndarray, np.ndarray]:
    """(target, half width) of the reduced end state; NaN target where the end is free."""
    tol = problem.tolerance
    target = np.asarray(problem.final, float)
    width = np.full(N_STATES, np.inf)
    for rows, limit in ((range(0, 3), tol.position), (range(6, 9), tol.velocity)):
        fixed = [i for i in rows if np.isfinite(target[i])]
        width[fixed] = limit / np.sqrt(max(len(fixed), 1))
    width[3:6] = np.radians(tol.attitude)
    width[9:12] = tol.velocity
    return param.reduce(target), param.reduce(width)


def _interval(param: Parameterisation, substeps: int) -> ca.Function:
    """``(x, v, h, p_command, p_model) -> (x_end, held)``: the commands from the nominal model."""
    x, v = ca.SX.sym("x", param.n_states), ca.SX.sym("v", param.n_controls)
    h = ca.SX.sym("h")
    p_command, p_model = ca.SX.sym("pc", param.model.n_params), ca.SX.sym("pm", param.model.n_params)
    thrust, _ = param.control_to_thrust(v, p_command)
    end = rk4_step(param.model, substeps)(param.full_state(x), thrust, p_model, h)
    end = ca.vertcat(*[end[i] for i in param.reduced_states])
    return ca.Function("robust_interval", [x, v, h, p_command, p_model], [end, param.held_wrench_residual(v, p_command)])


def solve_scenarios(problem, model, result, scenarios: np.ndarray, ipopt_options: dict | None = None,
                    warm: ScenarioSolution | None = None) -> ScenarioSolution:
    """Minimum time with shared controls over ``scenarios`` (S, n_params; the first the nominal).

    ``result`` (the nominal :class:`~odin_ocp.design.direct.solution.DirectResult` on the
    same grid) is the initial guess of every scenario, or ``warm``: the solution of as many
    scenarios nearer the nominal (a continuation).

    Raises
    ------
    SolverError
        Ipopt does not converge (the scenarios may be too far apart for one schedule).
    """
    param = Parameterisation(problem, model)
    scenarios = np.atleast_2d(np.asarray(scenarios, float))
    n, nx, nv, s = problem.intervals, param.n_states, param.n_controls, len(scenarios)
    p_command = scenarios[0]
    # SX throughout: a flat graph whose exact Hessian is cheap (ten times faster per
    # iteration than MX on surge_pure_4m).
    big_t = ca.SX.sym("T")
    controls = ca.SX.sym("V", nv, n)
    states = [ca.SX.sym(f"X{k}", nx, n + 1) for k in range(s)]
    interval = _interval(param, problem.substeps)
    starts = ca.horzcat(*[x[:, :-1] for x in states])
    ends, held = interval.map(n * s)(starts, ca.repmat(controls, 1, s), big_t / n, ca.DM(p_command),
                                     ca.DM(np.repeat(scenarios, n, axis=0).T))
    gaps = ca.horzcat(*[x[:, 1:] for x in states]) - ends
    target, width = end_box(problem, param)
    fixed = np.isfinite(target)
    finals = ca.horzcat(*[x[:, -1] for x in states])
    g = [ca.vec(gaps), ca.vec(held[:, :n]) if held.numel() else ca.SX(0, 1)]
    lbg = [np.zeros(gaps.numel()), np.zeros(n * held.size1())]
    if fixed.any():
        g.append(ca.vec(finals[np.flatnonzero(fixed).tolist(), :]))
        centre = np.repeat(target[fixed][:, None], s, axis=1)
        half = np.repeat(width[fixed][:, None], s, axis=1)
        lbg.append((centre - half).ravel(order="F"))
    ubg = [b.copy() for b in lbg]
    if fixed.any():
        ubg[-1] = (centre + half).ravel(order="F")
    w = ca.vertcat(big_t, ca.vec(controls), *[ca.vec(x) for x in states])
    lbw, ubw, w0 = _bounds_and_guess(problem, param, result, s)
    if warm is not None and warm.raw is not None and len(warm.raw) == len(w0):
        w0 = np.clip(warm.raw, lbw, ubw)
    # A small penalty on the control's changes (REGULARISATION s per unit^2 of scaled control)
    # keeps the singular arcs the scenarios ask for well-posed.
    objective = big_t + REGULARISATION * ca.sumsqr(ca.diff(controls, 1, 1))
    solver = ca.nlpsol("robust", "ipopt", {"x": w, "f": objective, "g": ca.vertcat(*g)},
                       {**ROBUST_IPOPT, **(ipopt_options or {})})
    started = time.perf_counter()
    with acceptance.solver_console():
        sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    seconds = time.perf_counter() - started
    outcome = acceptance.ipopt_outcome(solver.stats(), f"problem '{problem.name}': robust scenario NLP "
                                       f"({s} scenarios)")
    x = np.array(sol["x"]).ravel()
    total = float(x[0])
    scaled = x[1:1 + n * nv].reshape(n, nv)
    schedule = _schedule(problem, model, param, scaled, total / n, p_command)
    return ScenarioSolution(schedule, total, s, outcome.status, outcome.iterations, seconds, x)


def _bounds_and_guess(problem, param, result, s: int):
    """Bounds and start of ``(T, V, X_1, ..., X_S)``: the nominal optimum for every scenario."""
    n = problem.intervals
    nodes_lo, nodes_hi = [], []
    for k in range(n + 1):
        lo, hi = param.node_bounds(first=k == 0, last=False)
        nodes_lo.append(lo)
        nodes_hi.append(hi)
    first_lo, first_hi = np.concatenate(nodes_lo), np.concatenate(nodes_hi)
    scaled = np.clip(param.scaled(result.controls), -1.0, 1.0)
    states = param.reduce(result.states).ravel()
    lbw = np.concatenate([[1e-3], -np.ones(scaled.size)] + [first_lo] * s)
    ubw = np.concatenate([[1e4], np.ones(scaled.size)] + [first_hi] * s)
    w0 = np.concatenate([[result.final_time], scaled.T.ravel(order="F")] + [states] * s)
    return lbw, ubw, np.clip(w0, lbw, ubw)


def _schedule(problem, model, param, scaled: np.ndarray, step: float, p: np.ndarray) -> Schedule:
    thrusts, wrenches = param.physical_controls(scaled, p, allocated=True)
    durations = np.full(len(scaled), step)
    meta = {"problem": problem.name, "source": "robust scenario optimisation"}
    name = f"{problem.name}_robust_schedule"
    if problem.controls.type == "wrench" and model.thrust_maps_neutral(p):
        schedule = Schedule.from_wrenches(durations, wrenches, name=name, metadata=meta)
    else:
        schedule = Schedule.from_thrusts(durations, thrusts, name=name, metadata=meta)
    merged = merge_equal_arcs(schedule, tolerance=1e-7)
    if not np.isfinite(merged.total_duration):
        raise SolverError(f"problem '{problem.name}': the robust schedule is not finite")
    return merged


__all__ = ["ScenarioSolution", "solve_scenarios", "end_box", "ROBUST_IPOPT"]
