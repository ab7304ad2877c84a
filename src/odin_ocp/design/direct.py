"""Direct multiple shooting for minimum-time ODIN problems (Ipopt through CasADi).

The horizon ``[0, T]`` (``T`` free) is cut into ``N`` equal intervals; the control
is constant on each, the state at every node is a decision variable and ``M`` RK4
steps per interval close the gaps. The NLP is built once, with the model parameter
vector ``p`` as an NLP *parameter*: re-solving with other drag values, or asking for the
parametric sensitivity of the optimal time, reuses one solver object.

Speed (default ``backend="compiled"``): every interval touches only its own node state,
control and the final time, so the exact constraint Jacobian and Lagrangian Hessian are
assembled from two small per-interval blocks (12 x 21 and 21 x 21 for 6 DOF), generated
as C, compiled once and cached on disk (:mod:`odin_ocp.common.compiled`), and mapped over the N
intervals. ``benchmarks/solve.py`` (6-DOF surge, N = 100): ~0.6 s per solve once the
library is cached (build 0.05 s, 70 Ipopt iterations in ~0.47 s), ~3 s in the first
process (a 2 s -O0 compile; the -O3 library is built in the background for later).

Scaling: controls enter as ``u = centre + half_width * v`` with ``v`` in [-1, 1].

Pure motions (``pure: surge`` ...) are transcribed on the two states of the named
degree of freedom only; the other wrench components are held at the values that keep
the other degrees of freedom at rest (F3 = net buoyancy, the rest 0). With the
thrusters as controls those held components become linear equality constraints.

Every solution is re-simulated with the accurate CVODES simulator under its own
piecewise-constant controls; the final-state miss and the largest attitude-bound
violation between nodes are reported, and a miss beyond the problem's tolerance makes
the result a failure.

API (stable; used by the sensitivity studies)::

    dt = DirectTranscription(problem, model)
    result = dt.solve()                     # nominal parameters
    result2 = dt.solve(p=p_other, initial_guess=result)   # warm start, same solver
    result.final_time, result.lam_p         # dT*/dp = result.time_sensitivity

    # older alternatives: one SX graph ("sx"), or the MX map with CasADi's own
    # derivatives, optionally with a limited-memory Hessian
    fast = DirectTranscription(problem, model, ipopt_options=FAST_OPTIONS, backend="map")

``time_sensitivity`` (= ``-lam_p``) is the envelope-theorem derivative of the optimal time
with respect to every entry of the parameter vector (names: ``odin_ocp.model.parameters.PARAMETERS``),
checked against finite differences in ``tests/test_direct.py``. Solver failures raise
:class:`~odin_ocp.common.errors.SolverError` (``raise_on_failure=False`` returns the result with
``success`` False instead).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.optimize import linprog

from ..model.dynamics import N_STATES, OdinModel, rk4_step, station_keeping_wrench
from ..common.errors import SolverError
from .initial_guess import axis_inertia, bang_bang_1dof
from ..model.parameters import DOFS, INDEX
from .problem import DOF_STATES, Problem, hold_wrench_nominal
from ..model.schedule import Schedule
from ..model.simulate import Trajectory, simulate
from ..model.thrusters import allocation_pseudoinverse, wrench_to_thrusts
from ..model.vehicle import N_THRUSTERS

#: Ways to build the NLP (see :class:`DirectTranscription`).
BACKENDS = ("sx", "map", "compiled")

#: Ipopt return statuses that count as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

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
}


#: Options for full 6-DOF problems: a limited-memory Hessian needs only the constraint
#: Jacobian (no second derivatives to build or evaluate); with the "map" backend a 6-DOF
#: solve takes ~3-4 s instead of ~15-20 s, and lands in local optima as good as the exact
#: Hessian's (within 0.1 %).
FAST_OPTIONS = {"ipopt.hessian_approximation": "limited-memory", "ipopt.mu_strategy": "adaptive"}


@dataclass
class DirectResult:
    """A direct multiple-shooting solution.

    Attributes
    ----------
    time : numpy.ndarray (N+1,)
        Node times, s.
    states : numpy.ndarray (N+1, 12)
        Node states (SI, radians), full 12-state even for pure motions.
    controls : numpy.ndarray (N, n_u)
        Decision controls per interval: eight thrusts (``thrusters``) or six wrench
        components (``wrench``), N / N m.
    thrusts : numpy.ndarray (N, 8)
        Thrusts per interval (wrench controls: minimum-norm allocation).
    wrench : numpy.ndarray (N, 6)
        Body wrench per interval.
    final_time : float
        s.
    success : bool
        Ipopt converged AND the accurate re-simulation met the tolerance.
    ipopt_status : str
    iterations : int
    solve_seconds : float
        Wall time of the Ipopt call.
    objective : float
    lam_p : numpy.ndarray
        CasADi's multiplier of the parameter vector (``-d objective / d p``).
    time_sensitivity : numpy.ndarray
        d T* / d p (= ``-lam_p`` for the time objective), one entry per parameter.
    raw : dict
        ``x``, ``lam_x``, ``lam_g`` of the NLP solution (warm starts).
    p : numpy.ndarray
        Parameter vector solved for.
    resim : Trajectory or None
        Accurate re-simulation.
    resim_final_error : dict
        ``position`` (m), ``attitude`` (deg), ``velocity`` (m/s), ``angular_rate`` (deg/s).
    max_bound_violation : dict
        Largest excess of |phi|, |theta| over their bounds between nodes (deg) and of the
        controls over their bounds (N).
    report : dict
        The ``direct`` block of the solve report (docs/spec.md section 8).
    """

    time: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    thrusts: np.ndarray
    wrench: np.ndarray
    final_time: float
    success: bool
    ipopt_status: str
    iterations: int
    solve_seconds: float
    objective: float
    lam_p: np.ndarray
    time_sensitivity: np.ndarray
    raw: dict
    p: np.ndarray
    problem: Problem
    resim: Trajectory | None = None
    resim_final_error: dict = field(default_factory=dict)
    max_bound_violation: dict = field(default_factory=dict)
    within_tolerance: bool = False
    max_gap: float = 0.0

    @property
    def interval(self) -> float:
        return self.final_time / (len(self.time) - 1)

    def schedule(self, name: str | None = None) -> Schedule:
        """The piecewise-constant controls as a schedule of N equal arcs."""
        durations = np.full(len(self.controls), self.interval)
        meta = {"problem": self.problem.name, "source": "direct multiple shooting"}
        name = name or f"{self.problem.name}_direct"
        if self.problem.controls.type == "wrench":
            return Schedule.from_wrenches(durations, self.wrench, name=name, metadata=meta)
        return Schedule.from_thrusts(durations, self.thrusts, name=name, metadata=meta)

    @property
    def report(self) -> dict:
        return {
            "final_time": self.final_time,
            "ipopt_status": self.ipopt_status,
            "iterations": self.iterations,
            "solve_seconds": self.solve_seconds,
            "resim_final_error": self.resim_final_error,
            "intervals": len(self.controls),
            "substeps": self.problem.substeps,
            "objective": self.objective,
            "max_bound_violation": self.max_bound_violation,
            "max_constraint_violation": self.max_gap,
            "within_tolerance": self.within_tolerance,
            "success": self.success,
        }


def hold_wrench(p) -> Any:
    """Wrench (6) holding the vehicle at rest at zero attitude, symbolic in ``p``
    (:func:`odin_ocp.model.dynamics.station_keeping_wrench`: net weight, current, yaw moment)."""
    return station_keeping_wrench(p)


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
        6-DOF problem at N = 100, iterations ~10x slower than compiled). ``"map"``: MX
        map with CasADi's own derivatives (builds in ~0.3 s, slowest iterations).
        Same variables, constraints and results (the compiled blocks agree with
        CasADi's derivatives to rounding, ``tests/test_direct_compiled.py``).
    threads : int
        With ``backend="map"``: evaluate the intervals on this many threads.

    Attributes
    ----------
    compile_seconds : float
        Time spent loading or compiling the blocks (``"compiled"`` backend).
    compiled_cold : bool
        True when this process had to compile them (nothing cached).
    solver : casadi.Function
        The Ipopt ``nlpsol`` (inputs ``x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0``).
    n_intervals : int
    reduced_states : tuple of int
        Indices of the full state that are decision variables (all 12, or the two of a
        pure motion).
    """

    def __init__(self, problem: Problem, model: OdinModel | None = None,
                 ipopt_options: dict | None = None, backend: str = "compiled", threads: int = 1):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        self.backend = backend
        self._parallel = ("serial",) if threads <= 1 else ("thread", int(threads))
        self.problem = problem
        self.model = model if model is not None else OdinModel(problem.vehicle)
        self.model.refuse_delay("the direct transcription")
        self.n_intervals = problem.intervals
        self.reduced_states = tuple(DOF_STATES[problem.pure]) if problem.pure else tuple(range(N_STATES))
        self._options = {**DEFAULT_IPOPT, **(ipopt_options or {})}
        self._build()

    # ----------------------------------------------------------- building
    def _control_to_thrust(self, v, p):
        """Scaled decision control -> (8 commanded thrusts, 6-wrench), symbolic."""
        c = self.problem.controls
        centre = (c.upper + c.lower) / 2
        half = (c.upper - c.lower) / 2
        if c.type == "thrusters":
            thrust = ca.DM(centre) + ca.DM(half) * v
            return thrust, ca.DM(self.model.allocation) @ thrust
        pinv = ca.DM(allocation_pseudoinverse(self.problem.vehicle))
        hold = hold_wrench(p)
        if self.problem.pure:
            named = DOFS.index(self.problem.pure)
            wrench = ca.vertcat(*[centre[named] + half[named] * v[0] if j == named else hold[j]
                                  for j in range(6)])
        else:
            wrench = ca.vertcat(*[centre[j] + half[j] * v[j] if c.boxed[j] else hold[j] for j in range(6)])
        return pinv @ wrench, wrench

    @property
    def n_controls(self) -> int:
        c = self.problem.controls
        if c.type == "wrench":
            return 1 if self.problem.pure else 6
        return N_THRUSTERS

    def _build(self):
        prob, model = self.problem, self.model
        n, nx, nv = self.n_intervals, len(self.reduced_states), self.n_controls
        p = ca.SX.sym("p", model.n_params)
        step = rk4_step(model, prob.substeps)
        base = np.where(np.isfinite(prob.initial), prob.initial, 0.0)
        self._base_state = base
        select = np.zeros((N_STATES, nx))
        for j, i in enumerate(self.reduced_states):
            select[i, j] = 1.0
        self._select = select

        # One interval as an SX function: end state, held-wrench residual, energy.
        xk, vk, tk = ca.SX.sym("x", nx), ca.SX.sym("v", nv), ca.SX.sym("T")
        c = prob.controls
        thrust, wrench = self._control_to_thrust(vk, p)
        if prob.pure:
            # Held degrees of freedom stay at their initial values.
            full = ca.DM(base) + ca.DM(select) @ (xk - ca.DM(base[list(self.reduced_states)]))
        else:
            full = xk
        end = step(full, thrust, p, tk / n)
        end = ca.vertcat(*[end[i] for i in self.reduced_states])
        held = self.held_wrench_residual(vk, p)
        effort = tk / n * ca.sumsqr(thrust if c.type == "thrusters" else wrench - hold_wrench(p))
        interval = ca.Function("interval", [xk, vk, tk, p], [end, held, effort])
        if self.backend == "compiled":
            # The same interval as a function of its length h = T / N: its compiled blocks
            # then serve every N (the chain rule through h is a constant scaling).
            hk = ca.SX.sym("h")
            end_h = step(full, thrust, p, hk)
            end_h = ca.vertcat(*[end_h[i] for i in self.reduced_states])
            effort_h = hk * ca.sumsqr(thrust if c.type == "thrusters" else wrench - hold_wrench(p))
            interval_h = ca.Function("interval_h", [xk, vk, hk, p], [end_h, held, effort_h])

        mapped = self.backend in ("map", "compiled")
        sym = ca.MX if mapped else ca.SX
        xs = [sym.sym(f"x{k}", nx) for k in range(n + 1)]
        vs = [sym.sym(f"v{k}", nv) for k in range(n)]
        big_t = sym.sym("T")
        psym = sym.sym("p", model.n_params) if mapped else p
        if mapped:
            ends, helds, efforts = interval.map(n, *self._parallel)(ca.horzcat(*xs[:-1]), ca.horzcat(*vs), big_t, psym)
            gaps = [ca.vec(ca.horzcat(*xs[1:]) - ends)]
            extra = [ca.vec(helds)] if helds.numel() else []
            energy = ca.sum2(efforts)
        else:
            gaps, extra, energy = [], [], 0
            for k in range(n):
                end_k, held_k, effort_k = interval(xs[k], vs[k], big_t, psym)
                gaps.append(xs[k + 1] - end_k)
                if held_k.numel():
                    extra.append(held_k)
                energy = energy + effort_k
        w, lbw, ubw = [], [], []
        self._x_index, self._v_index = [], []
        offset = 0
        lower_state, upper_state = self._state_bounds()
        for k in range(n + 1):
            w.append(xs[k])
            lo, hi = lower_state.copy(), upper_state.copy()
            if k == 0:
                fixed = np.isfinite(prob.initial)[list(self.reduced_states)]
                lo[fixed] = hi[fixed] = prob.initial[list(self.reduced_states)][fixed]
            if k == n:
                fixed = np.isfinite(prob.final)[list(self.reduced_states)]
                lo[fixed] = hi[fixed] = prob.final[list(self.reduced_states)][fixed]
            lbw.append(lo)
            ubw.append(hi)
            self._x_index.append(np.arange(offset, offset + nx))
            offset += nx
            if k < n:
                w.append(vs[k])
                lbw.append(-np.ones(nv))
                ubw.append(np.ones(nv))
                self._v_index.append(np.arange(offset, offset + nv))
                offset += nv
        w.append(big_t)
        self._t_index = offset
        if prob.objective == "time":
            lbw.append([1e-3])
            ubw.append([1e4])
            objective = big_t
        else:
            lbw.append([prob.duration])
            ubw.append([prob.duration])
            objective = energy
        g = ca.vertcat(*gaps, *extra)
        self._n_gaps = int(sum(gi.numel() for gi in gaps))
        nlp = {"x": ca.vertcat(*w), "p": psym, "f": objective, "g": g}
        self._n_g = g.numel()
        self._lbw = np.concatenate([np.atleast_1d(b) for b in lbw]).astype(float)
        self._ubw = np.concatenate([np.atleast_1d(b) for b in ubw]).astype(float)
        options = dict(self._options)
        self.compile_seconds, self.compiled_cold = 0.0, False
        if self.backend == "compiled":
            started = _time.perf_counter()
            jac_g, hess_lag = self._compiled_derivatives(interval_h, nlp)
            self.compile_seconds = _time.perf_counter() - started
            options.update({"jac_g": jac_g, "hess_lag": hess_lag})
        self.solver = ca.nlpsol(f"direct_{prob.name}", "ipopt", nlp, options)

    # ------------------------------------------------ compiled derivatives
    def _compiled_derivatives(self, interval: ca.Function, nlp: dict) -> tuple[ca.Function, ca.Function]:
        # ``interval``: (x, v, h, p) -> (end, held, effort), h = T / N the interval length.
        """Constraint Jacobian and Lagrangian Hessian assembled from compiled per-interval blocks.

        Every interval touches only its own ``z_k = (x_k, v_k, T)``: the Jacobian of its
        constraints and the Hessian of its share of the Lagrangian are small dense SX
        blocks (12 x 21 and 21 x 21 for 6 DOF). Those two block functions are generated
        as C, compiled once (cached on disk, :mod:`odin_ocp.common.compiled`) and mapped over
        the N intervals; a constant sparse matrix scatters their nonzeros into Ipopt's
        sparse Jacobian and upper-triangular Hessian.
        """
        from ..common import compiled as _compiled

        n = self.n_intervals
        nx, nv = len(self.reduced_states), self.n_controls
        energy = self.problem.objective != "time"
        # Named by content only: problems with the same interval function (the legs of a
        # tour, renamed copies) share one library, and any problem name is fine.
        tag = "odin_direct_blocks"
        names = [f"{tag}_jac", f"{tag}_hess"]
        # The blocks follow from the interval function alone: its serialisation is a cache
        # key that costs nothing to compute (building the blocks to hash their C source
        # would cost as much as a whole warm solve).
        key = "|".join([interval.serialize(), str(energy), "v3"])
        # Two builds of the same C source: -O0 compiles in ~2 s (6 DOF) and is used at once
        # when nothing is cached; -O3 -march=native (blocks 2.6x faster than -O0, ~16 s to
        # compile) is built meanwhile by a detached low-priority gcc and used by later
        # processes. No fused multiply-add: FMA rounding moves values that are exactly zero
        # (rest states) off the kink of the quadratic drag v|v| and changes the Hessian there.
        fast = (*_compiled.FLAGS, "-ffp-contract=off")
        quick = ("-O0", "-ffp-contract=off")
        library = _compiled.cached_library(tag, key, fast) or _compiled.cached_library(tag, key, quick)
        self.compiled_cold = library is None and _compiled.compiling_enabled()
        if library is not None:
            self.compiled_library = library
            block_jac, block_hess = _compiled.load(library, names)
        else:
            self.compiled_library = None
            block_jac, block_hess = _compiled.compile_functions(
                self._block_functions(interval, energy, names), tag, key=key, flags=quick,
                background_flags=fast)
        # The compiled functions keep their output sparsity: no differentiation when warm.
        jac_sparsity, hess_sparsity = block_jac.sparsity_out(0), block_hess.sparsity_out(0)
        nh = interval.size1_out(1)
        # Global indices of z_k and of the rows of interval k.
        z_index = [np.concatenate([self._x_index[k], self._v_index[k], [self._t_index]]) for k in range(n)]
        row_index = [np.concatenate([k * nx + np.arange(nx), n * nx + k * nh + np.arange(nh)]).astype(int)
                     for k in range(n)]
        n_w, n_g = len(self._lbw), self._n_g

        z_index, row_index = np.array(z_index), np.array(row_index).reshape(n, nx + nh)
        jr, jc = map(np.array, jac_sparsity.get_triplet())
        nnz_j = jac_sparsity.nnz()
        last = nx + nv          # local index of h: d/dT = d/dh / N
        jac_scale = np.where(jc == last, 1.0 / n, 1.0)
        # Block nonzeros of all intervals, then the identity on x_{k+1} (one shared source of ones).
        rows = np.concatenate([row_index[:, jr].ravel(), np.arange(n * nx)])
        cols = np.concatenate([z_index[:, jc].ravel(), np.array(self._x_index[1:]).ravel()])
        sources = np.concatenate([np.arange(n * nnz_j), n * nnz_j + np.tile(np.arange(nx), n)])
        scale = np.concatenate([np.tile(jac_scale, n), np.ones(n * nx)])
        jac_pattern, jac_sum = _scatter(rows, cols, n_g, n_w, sources, n * nnz_j + nx, scale)

        hr, hc = map(np.array, hess_sparsity.get_triplet())
        nnz_h = hess_sparsity.nnz()
        hess_scale = (1.0 / n) ** ((hr == last).astype(int) + (hc == last).astype(int))
        hess_pattern, hess_sum = _scatter(z_index[:, hr].ravel(), z_index[:, hc].ravel(), n_w, n_w,
                                          np.arange(n * nnz_h), n * nnz_h, np.tile(hess_scale, n))

        w, ps = ca.MX.sym("x", n_w), ca.MX.sym("p", self.model.n_params)
        lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
        xs = ca.horzcat(*[w[self._x_index[k].tolist()] for k in range(n)])
        vs = ca.horzcat(*[w[self._v_index[k].tolist()] for k in range(n)])
        h = w[self._t_index] / n
        g = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])(w, ps)
        blocks = _nonzeros(block_jac.map(n, *self._parallel)(xs, vs, h, ps))
        jac_nz = ca.mtimes(jac_sum, ca.vertcat(blocks, ca.DM.ones(nx)))
        jac_g = ca.Function("nlp_jac_g", [w, ps], [g, ca.MX(jac_pattern, jac_nz)], ["x", "p"], ["g", "jac_g_x"])
        lams = ca.horzcat(*[lg[row_index[k].tolist()] for k in range(n)])
        blocks = _nonzeros(block_hess.map(n, *self._parallel)(xs, vs, h, ps, lf, lams))
        hess_nz = ca.mtimes(hess_sum, blocks)
        hess_lag = ca.Function("nlp_hess_l", [w, ps, lf, lg], [ca.MX(hess_pattern, hess_nz)],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return jac_g, hess_lag

    def _block_functions(self, interval: ca.Function, energy: bool, names) -> list[ca.Function]:
        """Per-interval SX blocks: Jacobian of the residual, upper triangle of the Lagrangian Hessian."""
        nx, nv = len(self.reduced_states), self.n_controls
        xk, vk, tk = ca.SX.sym("x", nx), ca.SX.sym("v", nv), ca.SX.sym("h")
        p = ca.SX.sym("p", self.model.n_params)
        end, held, effort = interval(xk, vk, tk, p)
        z = ca.vertcat(xk, vk, tk)
        residual = ca.vertcat(-end, held)          # g_k = residual_k + (x_{k+1}; 0)
        lam = ca.SX.sym("lam", residual.numel())
        lam_f = ca.SX.sym("lam_f")
        jac = ca.jacobian(residual, z)
        lagrangian = ca.dot(lam, residual) + (lam_f * effort if energy else 0)
        hess = ca.triu(ca.hessian(lagrangian, z)[0])
        return [ca.Function(names[0], [xk, vk, tk, p], [jac]),
                ca.Function(names[1], [xk, vk, tk, p, lam_f, lam], [hess])]

    def full_state(self, reduced):
        """Full 12-state (symbolic or numeric) from the decision states of one node."""
        if not self.problem.pure:
            return reduced
        red = list(self.reduced_states)
        return ca.DM(self._base_state) + ca.DM(self._select) @ (reduced - ca.DM(self._base_state[red]))

    def arc_function(self, substeps: int, symbolic: str = "MX") -> ca.Function:
        """``F(x, v, h, p) -> x_end``: ``substeps`` RK4 steps over ``h`` s under scaled control ``v``.

        ``x`` and ``x_end`` are the decision states (all 12, or the pure motion's two).
        Used by the switching-time stage to integrate whole arcs. The steps are chained
        with ``mapaccum`` so that long arcs do not blow up the expression graph; call it
        with MX arguments. ``symbolic="SX"`` gives one flat SX function instead (best for
        a few tens of steps).
        """
        one = self._one_step_function()
        if symbolic == "SX":
            x = ca.SX.sym("x", len(self.reduced_states))
            v = ca.SX.sym("v", self.n_controls)
            h = ca.SX.sym("h")
            p = ca.SX.sym("p", self.model.n_params)
            xk = x
            for _ in range(substeps):
                xk = one(xk, v, h / substeps, p)
            return ca.Function(f"arc_rk4_{substeps}", [x, v, h, p], [xk], ["x", "v", "h", "p"], ["xf"])
        x = ca.MX.sym("x", len(self.reduced_states))
        v = ca.MX.sym("v", self.n_controls)
        h = ca.MX.sym("h")
        p = ca.MX.sym("p", self.model.n_params)
        chain = one.mapaccum("chain", substeps)
        ends = chain(x, ca.repmat(v, 1, substeps), h / substeps, ca.repmat(p, 1, substeps))
        return ca.Function(f"arc_rk4_{substeps}", [x, v, h, p], [ends[:, -1]], ["x", "v", "h", "p"], ["xf"])

    def _one_step_function(self) -> ca.Function:
        if "_one_step" in self.__dict__:
            return self.__dict__["_one_step"]
        x = ca.SX.sym("x", len(self.reduced_states))
        v = ca.SX.sym("v", self.n_controls)
        h = ca.SX.sym("h")
        p = ca.SX.sym("p", self.model.n_params)
        thrust, _ = self._control_to_thrust(v, p)
        end = rk4_step(self.model, 1)(self.full_state(x), thrust, p, h)
        end = ca.vertcat(*[end[i] for i in self.reduced_states])
        fn = ca.Function("arc_rk4_step", [x, v, h, p], [end], ["x", "v", "h", "p"], ["xf"])
        self.__dict__["_one_step"] = fn
        return fn

    def held_wrench_residual(self, v, p):
        """Held wrench components minus their hold values (pure motion with thrusters), else empty."""
        prob = self.problem
        if not (prob.pure and prob.controls.type == "thrusters"):
            return ca.SX(0, 1)
        thrust, _ = self._control_to_thrust(v, p)
        gains = ca.vertcat(*[p[INDEX[f"thruster_gain.g{i}"]] for i in range(1, 9)])
        delivered = ca.DM(self.model.allocation) @ (gains * thrust)
        named = DOFS.index(prob.pure)
        hold = hold_wrench(p)
        return ca.vertcat(*[delivered[j] - hold[j] for j in range(6) if j != named])

    def scaled(self, controls: np.ndarray) -> np.ndarray:
        """Physical decision controls (N, n_u) -> scaled ones in [-1, 1]."""
        c = self.problem.controls
        centre, half = (c.upper + c.lower) / 2, (c.upper - c.lower) / 2
        if c.type == "wrench":
            if self.problem.pure:
                j = DOFS.index(self.problem.pure)
                return (np.atleast_2d(controls)[:, [j]] - centre[j]) / half[j]
            return np.where(c.boxed, (controls - centre) / np.where(half > 0, half, 1.0), 0.0)
        return (controls - centre) / half

    def _state_bounds(self):
        nx = len(self.reduced_states)
        lo, hi = -np.inf * np.ones(N_STATES), np.inf * np.ones(N_STATES)
        lo[3:5], hi[3:5] = -self.problem.attitude_bounds, self.problem.attitude_bounds
        idx = list(self.reduced_states)
        assert len(idx) == nx
        return lo[idx], hi[idx]

    # ----------------------------------------------------------- guess
    def _axis_force_range(self, dof: str) -> tuple[float, float]:
        """Largest net force (moment) along +dof and -dof with the others held (LP)."""
        j = DOFS.index(dof)
        vehicle = self.problem.vehicle
        c = self.problem.controls
        hold = hold_wrench_nominal(vehicle)
        if c.type == "wrench":
            if self.problem.pure or c.boxed[j]:
                return c.upper[j] - hold[j], hold[j] - c.lower[j]
            return 1.0, 1.0
        b = self.model.allocation
        others = [i for i in range(6) if i != j]
        out = []
        for sign in (1.0, -1.0):
            res = linprog(-sign * b[j], A_eq=b[others], b_eq=hold[others],
                          bounds=list(zip(c.lower, c.upper)), method="highs")
            out.append(sign * (b[j] @ res.x - hold[j]) if res.success else 1.0)
        return max(out[0], 1e-3), max(out[1], 1e-3)

    def bang_bang_guess(self) -> dict:
        """Initial guess from the exact 1-DOF bang-bang motion of every moving axis.

        The slowest axis sets the final time; the others follow their own bang-bang
        profile stretched to that time. Controls: the bang-bang wrench, allocated and
        clipped to the control bounds.
        """
        prob = self.problem
        values = prob.vehicle.values
        start = np.where(np.isfinite(prob.initial), prob.initial, 0.0)
        target = np.where(np.isfinite(prob.final), prob.final, start)
        profiles = {}
        for dof in DOFS:
            i_pos, _ = DOF_STATES[dof]
            d = target[i_pos] - start[i_pos]
            if abs(d) < 1e-9 or (prob.pure and dof != prob.pure):
                continue
            up, down = self._axis_force_range(dof)
            push, brake = (up, down) if d > 0 else (down, up)
            mass, d1, d2 = axis_inertia(values, dof)
            # A guess needs no 1e-10 s accuracy: rtol 1e-6 is ten times faster.
            profiles[dof] = bang_bang_1dof(mass, d1, d2, push, brake, d, rtol=1e-6)
        total = max([bb.final_time for bb in profiles.values()], default=1.0)
        n = self.n_intervals
        t_nodes = np.linspace(0, total, n + 1)
        t_mid = (t_nodes[:-1] + t_nodes[1:]) / 2
        states = np.tile(start, (n + 1, 1))
        wrench = np.tile(hold_wrench_nominal(prob.vehicle), (n, 1))
        for dof, bb in profiles.items():
            i_pos, i_vel = DOF_STATES[dof]
            stretch = bb.final_time / total
            pos, vel = bb.states(t_nodes * stretch)
            states[:, i_pos] = start[i_pos] + pos
            states[:, i_vel] = vel * stretch
            wrench[:, DOFS.index(dof)] += bb.force(t_mid * stretch) * stretch ** 2
        return self._pack(t_nodes, states, wrench)

    def _pack(self, t_nodes, states, wrench) -> dict:
        """Decision vector from node times, full node states and wrenches per interval."""
        c = self.problem.controls
        n = self.n_intervals
        x = np.zeros(len(self._lbw))
        centre = (c.upper + c.lower) / 2
        half = (c.upper - c.lower) / 2
        for k in range(n + 1):
            x[self._x_index[k]] = states[k, list(self.reduced_states)]
        for k in range(n):
            if c.type == "thrusters":
                u = wrench_to_thrusts(self.problem.vehicle, wrench[k])
                v = (u - centre) / half
            elif self.problem.pure:
                j = DOFS.index(self.problem.pure)
                v = np.array([(wrench[k, j] - centre[j]) / half[j]])
            else:
                v = np.where(c.boxed, (wrench[k] - centre) / np.where(half > 0, half, 1.0), 0.0)
            x[self._v_index[k]] = np.clip(v, -1.0, 1.0)
        x[self._t_index] = t_nodes[-1]
        return {"x": np.clip(x, self._lbw, self._ubw)}

    def guess_from(self, result: "DirectResult") -> dict:
        """Initial guess interpolated from another direct result (any N)."""
        n = self.n_intervals
        t_nodes = np.linspace(0, result.final_time, n + 1)
        states = np.column_stack([np.interp(t_nodes, result.time, result.states[:, i]) for i in range(N_STATES)])
        t_mid = (t_nodes[:-1] + t_nodes[1:]) / 2
        index = np.minimum((t_mid / result.interval).astype(int), len(result.controls) - 1)
        guess = self._pack(t_nodes, states, result.wrench[index])
        if self.problem.controls.type == "thrusters":
            c = self.problem.controls
            v = (result.thrusts[index] - (c.upper + c.lower) / 2) / ((c.upper - c.lower) / 2)
            for k in range(n):
                guess["x"][self._v_index[k]] = np.clip(v[k], -1, 1)
        return guess

    # ----------------------------------------------------------- solving
    def solve(self, p: np.ndarray | None = None, initial_guess: Any = None,
              resimulate: bool = True, raise_on_failure: bool = True) -> DirectResult:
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

        Returns
        -------
        DirectResult

        Raises
        ------
        SolverError
            Ipopt did not converge (its status is in the message).
        """
        p = self.model.p_nominal if p is None else np.asarray(p, float)
        args = {"p": p, "lbx": self._lbw, "ubx": self._ubw, "lbg": 0.0, "ubg": 0.0}
        if initial_guess is None:
            guess = self.bang_bang_guess()
        elif isinstance(initial_guess, DirectResult):
            if len(initial_guess.raw["x"]) == len(self._lbw) and initial_guess.problem is self.problem:
                guess = dict(initial_guess.raw)
            else:
                guess = self.guess_from(initial_guess)
        else:
            guess = dict(initial_guess)
        args["x0"] = guess["x"]
        if "lam_x" in guess:
            args["lam_x0"], args["lam_g0"] = guess["lam_x"], guess["lam_g"]
        started = _time.perf_counter()
        sol = self.solver(**args)
        seconds = _time.perf_counter() - started
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", -1))
        converged = bool(stats.get("success", False)) or status in CONVERGED
        if not converged and raise_on_failure:
            raise SolverError(f"problem '{self.problem.name}': Ipopt did not converge "
                              f"(status {status}, {iterations} iterations)")
        result = self._result(sol, p, status, iterations, seconds, converged)
        if resimulate:
            self.check(result)
        return result

    def _result(self, sol, p, status, iterations, seconds, converged) -> DirectResult:
        x = np.array(sol["x"]).ravel()
        n = self.n_intervals
        total = float(x[self._t_index])
        base = self._base_state
        red = list(self.reduced_states)
        states = np.tile(base, (n + 1, 1))
        for k in range(n + 1):
            states[k, red] = x[self._x_index[k]]
        vs = np.array([x[self._v_index[k]] for k in range(n)])
        thrust_fn = self._control_function()
        thrusts, wrenches = [], []
        for k in range(n):
            th, wr = thrust_fn(vs[k], p)
            thrusts.append(np.array(th).ravel())
            wrenches.append(np.array(wr).ravel())
        thrusts, wrenches = np.array(thrusts), np.array(wrenches)
        controls = thrusts if self.problem.controls.type == "thrusters" else wrenches
        lam_p = np.array(sol["lam_p"]).ravel()
        g = np.array(sol["g"]).ravel()
        return DirectResult(
            time=np.linspace(0, total, n + 1), states=states, controls=controls, thrusts=thrusts,
            wrench=wrenches, final_time=total, success=converged, ipopt_status=status,
            iterations=iterations, solve_seconds=seconds, objective=float(sol["f"]), lam_p=lam_p,
            time_sensitivity=-lam_p, p=p, problem=self.problem,
            raw={"x": x, "lam_x": np.array(sol["lam_x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel()},
            max_gap=float(np.max(np.abs(g))) if len(g) else 0.0)

    def _control_function(self) -> ca.Function:
        if not hasattr(self, "_ctrl_fn"):
            v = ca.SX.sym("v", self.n_controls)
            p = ca.SX.sym("p", self.model.n_params)
            th, wr = self._control_to_thrust(v, p)
            self._ctrl_fn = ca.Function("controls", [v, p], [th, wr])
        return self._ctrl_fn

    def check(self, result: DirectResult) -> DirectResult:
        """Re-simulate ``result`` with CVODES; fill its error fields and ``success``."""
        prob = self.problem
        schedule = result.schedule()
        dt = min(0.05, result.interval / 4)
        trajectory = simulate(self.model, schedule, x0=result.states[0], p=result.p, dt=dt, method="cvodes")
        result.resim = trajectory
        result.resim_final_error = final_error(prob, trajectory.final_state)
        result.max_bound_violation = bound_violation(prob, trajectory.states, result.controls)
        result.within_tolerance = within_tolerance(prob, result.resim_final_error)
        result.success = bool(result.success and result.within_tolerance
                              and result.max_bound_violation["attitude_deg"] <= prob.tolerance.attitude)
        return result


def _scatter(rows, cols, n_rows, n_cols, sources, n_sources, scale):
    """Global sparse pattern of the entries (rows, cols) and the sparse matrix that sums
    ``scale * source value`` of every entry into the pattern's (column-major) nonzeros."""
    from scipy.sparse import coo_matrix

    keys, position = np.unique(np.asarray(cols) * n_rows + np.asarray(rows), return_inverse=True)
    pattern = ca.Sparsity.triplet(n_rows, n_cols, (keys % n_rows).tolist(), (keys // n_rows).tolist())
    summing = coo_matrix((np.asarray(scale, float), (position, np.asarray(sources))),
                         shape=(len(keys), n_sources)).tocsc()
    summing.sort_indices()
    summing = ca.DM(ca.Sparsity(len(keys), n_sources, summing.indptr.tolist(), summing.indices.tolist()),
                    summing.data)
    return pattern, summing


def _nonzeros(matrix: ca.MX) -> ca.MX:
    """The nonzeros of a sparse MX as a dense column (no copy)."""
    return ca.sparsity_cast(matrix, ca.Sparsity.dense(matrix.nnz(), 1))


def final_error(problem: Problem, final_state: np.ndarray) -> dict:
    """Distance between the target and a final state (fixed components only).

    Returns ``position`` (m, Euclidean), ``attitude`` (deg, largest angle error),
    ``velocity`` (m/s, Euclidean) and ``angular_rate`` (deg/s, Euclidean).
    """
    target = problem.final
    diff = np.where(np.isfinite(target), final_state - np.nan_to_num(target), 0.0)
    angles = diff[3:6]
    angles = (angles + np.pi) % (2 * np.pi) - np.pi
    return {
        "position": float(np.linalg.norm(diff[0:3])),
        "attitude": float(np.degrees(np.max(np.abs(angles)))),
        "velocity": float(np.linalg.norm(diff[6:9])),
        "angular_rate": float(np.degrees(np.linalg.norm(diff[9:12]))),
    }


def within_tolerance(problem: Problem, error: dict) -> bool:
    tol = problem.tolerance
    return (error["position"] <= tol.position and error["attitude"] <= tol.attitude
            and error["velocity"] <= tol.velocity)


def bound_violation(problem: Problem, states: np.ndarray, controls: np.ndarray) -> dict:
    """Largest excess over the attitude bounds (deg) along ``states`` and over the control bounds."""
    over = np.abs(states[:, 3:5]) - problem.attitude_bounds
    c = problem.controls
    excess = np.maximum(controls - c.upper, c.lower - controls)
    if c.type == "wrench":
        excess = excess[:, list(np.flatnonzero(c.boxed))] if any(c.boxed) else np.zeros((1, 1))
    return {"attitude_deg": float(max(0.0, np.degrees(over.max()))),
            "controls": float(max(0.0, excess.max()))}


__all__ = ["DirectTranscription", "DirectResult", "FAST_OPTIONS", "final_error", "bound_violation", "within_tolerance",
           "hold_wrench", "CONVERGED"]
