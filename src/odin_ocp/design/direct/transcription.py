"""Direct multiple shooting for minimum-time problems (Ipopt through CasADi).

The horizon ``[0, T]`` (``T`` free) is cut into ``N`` equal intervals; the control
is constant on each, the state at every node is a decision variable and ``M`` RK4
steps per interval close the gaps. The NLP is built once, with the model parameter
vector ``p`` as an NLP *parameter*: re-solving with other drag values, or asking for the
parametric sensitivity of the optimal time, reuses one solver object.

The pieces: the decision states and scaled controls come from
:class:`~odin_ocp.design.direct.parameterisation.Parameterisation` (shared with the
switching-time schedule), the exact derivatives from compiled per-interval blocks
(:mod:`odin_ocp.design.blocks`), the verdict from :mod:`odin_ocp.design.acceptance`
(Ipopt's status, then a CVODES re-simulation whose miss beyond the problem's tolerance
makes the result a failure), and the result is a
:class:`~odin_ocp.design.direct.solution.DirectResult`.

Speed (default ``backend="compiled"``): ``benchmarks/solve.py`` (6-DOF surge, N = 100):
~0.6 s per solve once the library is cached, ~3 s in the first process (a 2 s -O0
compile; the -O3 library is built in the background for later).

Pure motions (``pure: surge`` ...) are transcribed on the two states of the named
degree of freedom only; the other wrench components are held at the values that keep
the other degrees of freedom at rest. With the thrusters as controls those held
components become linear equality constraints.

API (stable; used by the sensitivity studies)::

    dt = DirectTranscription(problem, model)
    result = dt.solve()                     # nominal parameters
    result2 = dt.solve(p=p_other, initial_guess=result)   # warm start, same solver
    result.final_time, result.time_sensitivity             # dT*/dp = -lam_p

``time_sensitivity`` is the envelope-theorem derivative of the optimal time with respect
to every entry of the parameter vector (names: the model's ``parameter_names``), checked
against finite differences in ``tests/test_direct.py``. Solver failures raise
:class:`~odin_ocp.common.errors.SolverError` (``raise_on_failure=False`` returns the result with
``success`` False instead).
"""

from __future__ import annotations

import time as _time
from typing import Any

import casadi as ca
import numpy as np

from ...model.dynamics import N_STATES, OdinModel
from .. import acceptance
from ..blocks import BlockLayout, CompiledBlocks, assemble
from .initial_guess import bang_bang_motion
from .parameterisation import Parameterisation
from ..problem import Problem
from .solution import DirectResult

#: Ways to build the NLP (see :class:`DirectTranscription`).
BACKENDS = ("sx", "map", "compiled")

DEFAULT_IPOPT = {
    "ipopt.print_level": 0,
    "ipopt.tol": 1e-10,
    "ipopt.acceptable_tol": 1e-7,
    "ipopt.max_iter": 1000,
    "ipopt.linear_solver": "mumps",
    # Monotone barrier: about half the iterations of "adaptive" on the 6-DOF problems.
    "ipopt.mu_strategy": "monotone",
    "ipopt.sb": "yes",
    "print_time": False,
    # A model that is NaN somewhere (a user effect) is reported once, in the error:
    # CasADi's own lines ("nlp_jac_g failed: NaN detected") would reach the console.
    "show_eval_warnings": False,
}

#: Options for full 6-DOF problems with the "map" backend: a limited-memory Hessian needs
#: only the constraint Jacobian (no second derivatives to build or evaluate).
FAST_OPTIONS = {"ipopt.hessian_approximation": "limited-memory", "ipopt.mu_strategy": "adaptive"}

#: First phase of :meth:`DirectTranscription.solve_quasi_newton_first`: a limited-memory
#: Hessian to a loose tolerance. On the 6-DOF problems it finds better local optima than the
#: exact Hessian from the same guess (bench_surge_6dof 17.2495 s against 17.2768 s,
#: diagonal_6dof 10.1454 s against 10.2205 s; docs/solving.md).
QUASI_NEWTON = {**FAST_OPTIONS, "ipopt.tol": 1e-4}

#: Second phase: the exact Hessian from the first phase's primal-dual point, with a small
#: barrier and tight pushes so that Ipopt stays at that point instead of re-centring
#: (5-10 iterations to Solve_Succeeded).
POLISH = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-7,
          "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
          "ipopt.warm_start_bound_frac": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9,
          "ipopt.warm_start_slack_bound_frac": 1e-9}


class DirectTranscription:
    """Direct multiple-shooting NLP of one problem, built once, solved many times.

    Parameters
    ----------
    problem : Problem
    model : OdinModel, optional
        Built from ``problem.vehicle`` when omitted.
    ipopt_options : dict, optional
        Extra ``nlpsol`` options (``"ipopt.print_level"`` ...), merged over the defaults.
    backend : {"compiled", "sx", "map"}
        ``"compiled"`` (default): MX map of one SX interval function, with the exact
        Jacobian and Hessian from compiled per-interval blocks (cached in
        ``$ODIN_OCP_CACHE``, default ``~/.cache/odin_ocp``; without gcc, or with
        ``ODIN_OCP_NO_COMPILE=1``, the same blocks run in CasADi's virtual machine).
        ``"sx"``: the whole NLP is one SX graph (exact Hessian, ~5 s to build for a
        6-DOF problem at N = 100). ``"map"``: MX map with CasADi's own derivatives.
        Same variables, constraints and results (``tests/test_direct_compiled.py``).
    threads : int
        With ``backend="map"`` or ``"compiled"``: evaluate the intervals on this many threads.

    Attributes
    ----------
    parameterisation : Parameterisation
        Decision states, scaled controls and their bounds.
    compile_seconds : float
        Time spent loading or compiling the blocks (``"compiled"`` backend).
    compiled_cold : bool
        True when this process had to compile them (nothing cached).
    solver : casadi.Function
        The Ipopt ``nlpsol`` (inputs ``x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0``).
    n_intervals : int
    lower_bounds, upper_bounds : numpy.ndarray
        Bounds of the decision vector.
    n_constraints : int
    """

    def __init__(self, problem: Problem, model: OdinModel | None = None,
                 ipopt_options: dict | None = None, backend: str = "compiled", threads: int = 1):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        self.backend = backend
        self._parallel = ("serial",) if threads <= 1 else ("thread", int(threads))
        self.problem = problem
        self.model = model if model is not None else OdinModel(problem.vehicle)
        self.parameterisation = Parameterisation(problem, self.model)
        self.n_intervals = problem.intervals
        self._options = {**DEFAULT_IPOPT, **(ipopt_options or {})}
        self._build()

    @property
    def reduced_states(self) -> tuple[int, ...]:
        """Indices of the full state that are decision variables."""
        return self.parameterisation.reduced_states

    @property
    def n_controls(self) -> int:
        return self.parameterisation.n_controls

    # ----------------------------------------------------------- building
    def _layout(self):
        """Decision vector ``(x_0, v_0, x_1, v_1, ..., x_N, T)``: indices and bounds."""
        param, n = self.parameterisation, self.n_intervals
        nx, nv = param.n_states, param.n_controls
        lbw, ubw, self._x_index, self._v_index = [], [], [], []
        offset = 0
        for k in range(n + 1):
            lo, hi = param.node_bounds(first=k == 0, last=k == n)
            lbw.append(lo)
            ubw.append(hi)
            self._x_index.append(np.arange(offset, offset + nx))
            offset += nx
            if k < n:
                lbw.append(-np.ones(nv))
                ubw.append(np.ones(nv))
                self._v_index.append(np.arange(offset, offset + nv))
                offset += nv
        self._t_index = offset
        if self.problem.objective == "time":
            lbw.append([1e-3])
            ubw.append([1e4])
        else:
            lbw.append([self.problem.duration])
            ubw.append([self.problem.duration])
        self.lower_bounds = np.concatenate([np.atleast_1d(b) for b in lbw]).astype(float)
        self.upper_bounds = np.concatenate([np.atleast_1d(b) for b in ubw]).astype(float)

    def _build(self):
        prob, model, param = self.problem, self.model, self.parameterisation
        n, nx, nv = self.n_intervals, param.n_states, param.n_controls
        self._layout()
        interval = param.interval_function(prob.substeps)
        mapped = self.backend in ("map", "compiled")
        sym = ca.MX if mapped else ca.SX
        xs = [sym.sym(f"x{k}", nx) for k in range(n + 1)]
        vs = [sym.sym(f"v{k}", nv) for k in range(n)]
        big_t = sym.sym("T")
        psym = sym.sym("p", model.n_params)
        if mapped:
            ends, helds, efforts = interval.map(n, *self._parallel)(ca.horzcat(*xs[:-1]), ca.horzcat(*vs),
                                                                    big_t / n, psym)
            gaps = [ca.vec(ca.horzcat(*xs[1:]) - ends)]
            extra = [ca.vec(helds)] if helds.numel() else []
            energy = ca.sum2(efforts)
        else:
            gaps, extra, energy = [], [], 0
            for k in range(n):
                end_k, held_k, effort_k = interval(xs[k], vs[k], big_t / n, psym)
                gaps.append(xs[k + 1] - end_k)
                if held_k.numel():
                    extra.append(held_k)
                energy = energy + effort_k
        w = [xs[0]]
        for k in range(n):
            w += [vs[k], xs[k + 1]]
        g = ca.vertcat(*gaps, *extra)
        objective = big_t if prob.objective == "time" else energy
        nlp = {"x": ca.vertcat(*w, big_t), "p": psym, "f": objective, "g": g}
        self.n_constraints = g.numel()
        options = dict(self._options)
        self.compile_seconds, self.compiled_cold = 0.0, False
        if self.backend == "compiled":
            blocks = CompiledBlocks(interval, prob.objective != "time")
            self.compile_seconds, self.compiled_cold = blocks.seconds, blocks.cold
            g_fn = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])
            jac_g, hess_lag = assemble(blocks, self.block_layout(interval.size1_out(1)), g_fn,
                                       model.n_params, self._parallel)
            options.update({"jac_g": jac_g, "hess_lag": hess_lag})
        self._nlp, self._solver_options = nlp, options
        self._variants: dict = {}
        self.solver = ca.nlpsol(f"direct_{prob.name}", "ipopt", nlp, options)

    def variant(self, ipopt_options: dict) -> ca.Function:
        """The same NLP (and derivative blocks) with other Ipopt options merged in (built once)."""
        key = tuple(sorted(ipopt_options.items()))
        if key not in self._variants:
            self._variants[key] = ca.nlpsol(f"direct_{self.problem.name}_variant", "ipopt", self._nlp,
                                            {**self._solver_options, **ipopt_options})
        return self._variants[key]

    def block_layout(self, n_held: int) -> BlockLayout:
        """Where interval ``k``'s ``(x_k, v_k, h = T / N)`` and constraint rows sit in the NLP."""
        n, nx = self.n_intervals, self.parameterisation.n_states
        columns = np.array([np.concatenate([self._x_index[k], self._v_index[k], [self._t_index]])
                            for k in range(n)])
        divisors = np.ones(columns.shape)
        divisors[:, -1] = n
        rows = np.array([np.concatenate([k * nx + np.arange(nx), n * nx + k * n_held + np.arange(n_held)])
                         for k in range(n)]).astype(int).reshape(n, nx + n_held)
        return BlockLayout(columns=columns, divisors=divisors, constants=np.zeros(columns.shape),
                           next_state=np.array(self._x_index[1:]), rows=rows,
                           n_variables=len(self.lower_bounds), n_constraints=self.n_constraints)

    # ----------------------------------------------------------- guesses
    def bang_bang_guess(self) -> dict:
        """Initial guess from the exact 1-DOF bang-bang motion of every moving axis
        (:func:`odin_ocp.design.direct.initial_guess.bang_bang_motion`)."""
        return self.pack(*bang_bang_motion(self.problem, self.model.allocation, self.n_intervals))

    def pack(self, t_nodes: np.ndarray, states: np.ndarray, wrench: np.ndarray,
             scaled_controls: np.ndarray | None = None) -> dict:
        """Decision vector from node times, full node states and wrenches per interval
        (or the scaled controls themselves), clipped to the bounds."""
        param = self.parameterisation
        x = np.zeros(len(self.lower_bounds))
        if scaled_controls is None:
            scaled_controls = param.scaled_from_wrench(wrench)
        for k in range(self.n_intervals + 1):
            x[self._x_index[k]] = param.reduce(states[k])
        for k in range(self.n_intervals):
            x[self._v_index[k]] = np.clip(scaled_controls[k], -1.0, 1.0)
        x[self._t_index] = t_nodes[-1]
        return {"x": np.clip(x, self.lower_bounds, self.upper_bounds)}

    def guess_from(self, result: DirectResult) -> dict:
        """Initial guess interpolated from another direct result (any N)."""
        n = self.n_intervals
        t_nodes = np.linspace(0, result.final_time, n + 1)
        states = np.column_stack([np.interp(t_nodes, result.time, result.states[:, i]) for i in range(N_STATES)])
        t_mid = (t_nodes[:-1] + t_nodes[1:]) / 2
        index = np.minimum((t_mid / result.interval).astype(int), len(result.controls) - 1)
        scaled = None
        if self.problem.controls.type == "thrusters":
            scaled = self.parameterisation.scaled(result.thrusts[index])
        return self.pack(t_nodes, states, result.wrench[index], scaled)

    # ----------------------------------------------------------- solving
    def guess_final_time(self, guess: dict) -> float:
        """The final time of a decision vector (e.g. of :meth:`bang_bang_guess`), s."""
        return float(guess["x"][self._t_index])

    def solve_quasi_newton_first(self, p: np.ndarray | None = None, resimulate: bool = True,
                                 raise_on_failure: bool = True, initial_guess: Any = None) -> DirectResult:
        """Solve in two phases: :data:`QUASI_NEWTON` from the bang-bang guess, then the exact
        Hessian polished from its primal-dual point (:data:`POLISH`) to ``Solve_Succeeded``.

        If the first phase does not converge, the exact Hessian starts from the guess instead.
        ``iterations`` and ``solve_seconds`` cover both phases; ``method`` says what ran.
        """
        first = self.solve(p, initial_guess, resimulate=False, raise_on_failure=False, ipopt_options=QUASI_NEWTON)
        if first.ipopt_status not in acceptance.CONVERGED:
            result = self.solve(p, initial_guess, resimulate=resimulate, raise_on_failure=raise_on_failure)
            result.method = f"exact Hessian (limited-memory phase: {first.ipopt_status})"
            return result
        result = self.solve(p, initial_guess=first, resimulate=resimulate, raise_on_failure=raise_on_failure,
                            ipopt_options=POLISH)
        result.method = (f"limited-memory Hessian ({first.iterations} iterations, tol 1e-4), then exact "
                         f"Hessian ({result.iterations} iterations)")
        result.iterations += first.iterations
        result.solve_seconds += first.solve_seconds
        return result

    def solve(self, p: np.ndarray | None = None, initial_guess: Any = None,
              resimulate: bool = True, raise_on_failure: bool = True,
              ipopt_options: dict | None = None) -> DirectResult:
        """Solve the NLP.

        Parameters
        ----------
        p : array, optional
            Model parameter vector (default: the model's own).
        initial_guess : DirectResult or dict, optional
            A previous result (same N: warm start with its primal and dual values; other N:
            interpolated) or a dict with ``x`` (and optionally ``lam_x``, ``lam_g``).
            Default: :meth:`bang_bang_guess`.
        resimulate : bool
            Re-simulate with CVODES and check the tolerance (default True).
        raise_on_failure : bool
            Raise :class:`SolverError` when Ipopt does not converge (default True).
        ipopt_options : dict, optional
            Solve with these options merged over the transcription's (:meth:`variant`).

        Returns
        -------
        DirectResult

        Raises
        ------
        SolverError
            Ipopt did not converge (its status is in the message).
        """
        p = self.model.p_nominal if p is None else np.asarray(p, float)
        args = {"p": p, "lbx": self.lower_bounds, "ubx": self.upper_bounds, "lbg": 0.0, "ubg": 0.0}
        guess = _starting_point(self, initial_guess)
        args["x0"] = guess["x"]
        if "lam_x" in guess:
            args["lam_x0"], args["lam_g0"] = guess["lam_x"], guess["lam_g"]
        solver = self.variant(ipopt_options) if ipopt_options else self.solver
        started = _time.perf_counter()
        with acceptance.solver_console():
            sol = solver(**args)
        seconds = _time.perf_counter() - started
        self.last_stats = solver.stats()
        outcome = acceptance.ipopt_outcome(self.last_stats, f"problem '{self.problem.name}': Ipopt",
                                           raise_on_failure)
        result = self._result(sol, p, outcome, seconds)
        if resimulate:
            self.check(result)
        return result

    def _result(self, sol, p, outcome, seconds) -> DirectResult:
        param = self.parameterisation
        x = np.array(sol["x"]).ravel()
        n = self.n_intervals
        total = float(x[self._t_index])
        states = np.tile(param.base_state, (n + 1, 1))
        for k in range(n + 1):
            states[k, list(param.reduced_states)] = x[self._x_index[k]]
        scaled = np.array([x[self._v_index[k]] for k in range(n)])
        thrusts, wrenches = param.physical_controls(scaled, p, allocated=True)
        controls = thrusts if self.problem.controls.type == "thrusters" else wrenches
        lam_p = np.array(sol["lam_p"]).ravel()
        g = np.array(sol["g"]).ravel()
        return DirectResult(
            time=np.linspace(0, total, n + 1), states=states, controls=controls, thrusts=thrusts,
            wrench=wrenches, final_time=total, success=outcome.converged, ipopt_status=outcome.status,
            iterations=outcome.iterations, solve_seconds=seconds, objective=float(sol["f"]), lam_p=lam_p,
            time_sensitivity=-lam_p, p=p, problem=self.problem,
            raw={"x": x, "lam_x": np.array(sol["lam_x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel()},
            max_gap=float(np.max(np.abs(g))) if len(g) else 0.0,
            thrust_maps_neutral=self.model.thrust_maps_neutral(p),
            thruster_delay=float(self.model.transport_delay(p)),
            thruster_lag=float(self.model.lag_time_constant(p)))

    def check(self, result: DirectResult) -> DirectResult:
        """Re-simulate ``result`` with CVODES; fill its error fields and ``success``.

        A thruster delay (the controls are the thrust the thrusters receive, which it does not
        change) and a thruster lag (which this NLP does not model) are left out.
        """
        dt = min(0.05, result.interval / 4)
        check = acceptance.resimulate(self.problem, self.model, result.schedule(), result.states[0],
                                      acceptance.history_neutral(self.model, result.p), dt,
                                      controls=result.controls)
        result.resim = check.trajectory
        result.resim_final_error = check.final_error
        result.max_bound_violation = check.bound_violation
        result.within_tolerance = check.within_tolerance
        result.success = bool(result.success and check.ok)
        return result


__all__ = ["DirectTranscription", "FAST_OPTIONS", "QUASI_NEWTON", "POLISH", "BACKENDS", "DEFAULT_IPOPT"]


def _starting_point(transcription: DirectTranscription, initial_guess) -> dict:
    """Ipopt's start: the bang-bang guess, a previous result (warm, or interpolated), or a dict."""
    if initial_guess is None:
        return transcription.bang_bang_guess()
    if isinstance(initial_guess, DirectResult):
        same_grid = len(initial_guess.raw["x"]) == len(transcription.lower_bounds)
        if same_grid and initial_guess.problem is transcription.problem:
            return dict(initial_guess.raw)
        return transcription.guess_from(initial_guess)
    return dict(initial_guess)
