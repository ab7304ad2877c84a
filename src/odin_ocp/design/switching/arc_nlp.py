"""The switching-time NLP: durations and levels of a fixed arc structure.

The decision vector is ``(segment start states ..., final state, durations d_a, levels)``.
Arc ``a`` is cut into ``K_a`` segments (about one direct interval each); every segment is
one call of the direct transcription's own interval function
(:meth:`~odin_ocp.design.direct.parameterisation.Parameterisation.interval_function`, the same
RK4 steps) with length ``h = d_a / K_a`` and the arc's scaled control, whose entries are
constants (a bound, zero, a fixed direct control) or free levels. So the NLP is a
multiple-shooting chain like the direct one, and gets the same exact derivatives from the
same compiled blocks (:mod:`odin_ocp.design.blocks`, nothing new to compile). The
objective is ``sum(d_a)``; the model parameter vector is an NLP parameter, so the
multiplier ``lam_p`` gives the derivative of the schedule's own optimal time with its
switching structure held (``dT/dp = -lam_p``). A thruster delay d enters only as the lower
bound d on the first arc (the thrusters receive the first command until at least t = d),
imposed when the optimum's first arc is shorter; its derivative is that bound's multiplier,
zero while the first arc is longer.

A thruster lag (``thruster_lag.tau``) makes the commanded thrust at a segment's start part
of the state: every node carries it beside the vehicle's states, and a segment integrates
the lag's closed form (:meth:`~odin_ocp.model.dynamics.OdinModel.lag_response`, the thrust
at each RK4 stage from the segment's start thrust, or its mean over the stage for a lag
shorter than the step) and hands on its end value
(:func:`lagged_interval_function`). So the lag keeps the multiple-shooting chain of blocks
(the same compiled derivatives, on the longer state), the thrust is continuous across arc
boundaries as on the vehicle, and one more equality pins the start thrust to the first
arc's command (a run starts in equilibrium with it, docs/spec.md section 6). ``tau`` is
symbolic, so ``lam_p`` gives dT/dtau as well.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...model.dynamics import LAG_FLOOR, lag_end_thrust
from ...model.schedule import Schedule
from .. import acceptance
from ..blocks import BlockLayout, CompiledBlocks, assemble, local_inputs
from .structure import Structure

#: Ipopt options of the arc NLP. The guess (read off the direct solution) is close to
#: the optimum: a small initial barrier keeps Ipopt near it instead of re-centring.
SWITCHING_IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                   "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-8, "ipopt.max_iter": 300,
                   "ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-4,
                   "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6,
                   "show_eval_warnings": False}  # a NaN is reported once, in the error


def cpu_budget(n_variables: int) -> float:
    """CPU seconds an arc NLP may take before it counts as not converged on its structure.

    Arc NLPs converge in 0.1-2 s. One that does not can crawl instead of failing: measured
    on bluerov2_surge_6dof (1827 variables), a restoration phase whose Hessian needed
    regularisation of 1e6-1e9 took 0.5 s per iteration, 127 s in all, before "Restoration
    Failed". The budget (4 s, and 4 s more per 1000 variables: 11 s there) is six times the
    slowest converging solve measured on the shipped problems (1.7 s, 160 iterations, on that
    same problem); past it the next structure is tried.
    """
    return 4.0 + 4.0 * n_variables / 1000.0


@dataclass
class ArcSolution:
    """The optimised arcs of one structure.

    Attributes
    ----------
    schedule : Schedule
        Arcs that kept a positive duration, neighbours with equal commands joined.
    outcome : acceptance.IpoptOutcome
    solve_seconds : float
    time_sensitivity : numpy.ndarray
        d T / d p of the schedule's optimal time, switching structure held (= ``-lam_p``).
    durations : numpy.ndarray
        Optimal durations of every arc of the structure (zeros included).
    """

    schedule: Schedule
    outcome: acceptance.IpoptOutcome
    solve_seconds: float
    time_sensitivity: np.ndarray
    durations: np.ndarray


def segment_counts(durations: np.ndarray, segment: float) -> list[int]:
    """Segments per arc: about one per ``segment`` seconds of its guessed duration."""
    return [max(1, int(math.ceil(d / segment - 1e-9))) for d in durations]


def lagged_interval_function(param, substeps: int, averaged: bool = False) -> ca.Function:
    """``interval(x, v, h, p) -> (x_end, held, effort)`` of a vehicle with a thruster lag.

    ``x`` is the decision state followed by the commanded thrust the thrusters deliver at
    the segment's start (one per thruster, before the thrust maps); under the constant
    command of scaled control ``v`` the delivered thrust relaxes towards it in closed form,
    and ``x_end`` ends with its value after ``h`` s. ``effort`` is zero (the arc NLP
    minimises time).

    Each RK4 stage takes the closed-form thrust at its time (``averaged=False``: fourth
    order while the steps are no longer than ``tau``), or (``averaged=True``, for a lag
    shorter than the steps) its closed-form mean over the stage's share of the step
    (``[0, h/6]``, ``[h/6, 5h/6]``, ``[5h/6, h]``, RK4's weights), so that the thrust impulse
    of every step is exact however fast the lag: pointwise stages would take a rise much
    faster than the step as Simpson's rule does (an impulse error of up to step / 6 times
    the thrust change).
    """
    model = param.model
    n, m = param.n_states, model.n_thrusters
    x, v = ca.SX.sym("x", n + m), ca.SX.sym("v", param.n_controls)
    h, p = ca.SX.sym("h"), ca.SX.sym("p", model.n_params)
    command, _ = param.control_to_thrust(v, p)
    start = x[n:]
    tau = model.lag_time_constant(p)
    lagging = tau > LAG_FLOOR
    safe_tau = ca.fmax(tau, LAG_FLOOR)

    def thrust(a, b):
        """Delivered thrust of a stage on [a, b] into the segment (at b when not averaged)."""
        if not averaged:
            return model.lag_response(command, start, b, p)
        # mean of exp(-s / tau) over [a, b] = tau exp(-a / tau) (1 - exp(-(b - a) / tau)) / (b - a)
        mean = -safe_tau * ca.exp(-a / safe_tau) * ca.expm1(-(b - a) / safe_tau) / (b - a)
        return ca.if_else(lagging, command + (start - command) * mean, command)

    step = h / substeps
    xk, sk = param.full_state(x[:n]), 0
    for _ in range(substeps):
        cuts = (sk, sk + step / 6, sk + 5 * step / 6, sk + step) if averaged else (sk, sk, sk + step / 2, sk + step)
        k1 = model.xdot(xk, thrust(cuts[0], cuts[1]), p)
        middle = thrust(cuts[1], cuts[2])
        k2 = model.xdot(xk + step / 2 * k1, middle, p)
        k3 = model.xdot(xk + step / 2 * k2, middle, p)
        k4 = model.xdot(xk + step * k3, thrust(cuts[2], cuts[3]), p)
        xk = xk + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        sk = sk + step
    end = ca.vertcat(*[xk[i] for i in param.reduced_states], model.lag_response(command, start, h, p))
    held = param.held_wrench_residual(v, p)
    return ca.Function("interval_lagged_h", [x, v, h, p], [end, held, ca.SX(1, 1)])


class ScheduleNLP:
    """The switching-time NLP of one structure (built once, solved from a direct result).

    Parameters
    ----------
    direct : DirectTranscription
        Supplies the parameterisation, the model and the interval function.
    structure : Structure
    durations : numpy.ndarray
        Initial arc durations (s), which also set the segments per arc.
    segment : float
        Target segment length, s (default: the direct interval length).
    ipopt_options : dict, optional
    lag : float
        The thruster lag's time constant ``tau`` (s) the NLP is built for: above
        :data:`~odin_ocp.model.dynamics.LAG_FLOOR` the nodes carry the delivered thrust
        (:func:`lagged_interval_function`, ``tau`` itself stays a parameter); a lag shorter
        than the segment takes the stages' mean thrusts.
    final_by_wrench : bool
        With a lag and ``problem.final_thrust``: end on the wrench the final thrusts deliver in
        the controlled components, not on each thruster's thrust. Wrench controls through thrust
        maps that are not linear (a reverse gain, a dead zone) make the lagged commands leave the
        span of the arcs' commands: with fewer channels than thrusters, no settling arc brings
        every thruster to its final thrust at once (an 8-thruster surge with a reverse gain:
        the forward pair settles ``r`` times faster than the reversed one).
    """

    def __init__(self, direct, structure: Structure, durations: np.ndarray, segment: float,
                 ipopt_options: dict | None = None, lag: float = 0.0, final_by_wrench: bool = False):
        self.direct = direct
        self.problem, self.param = direct.problem, direct.parameterisation
        self.structure = structure
        self.segments = segment_counts(durations, segment)
        self.n_arcs = structure.n_arcs
        self.n_levels = len(structure.level_guess)
        self.lagged = bool(lag > LAG_FLOOR)
        self.final_by_wrench = bool(self.lagged and final_by_wrench and direct.problem.final_thrust is not None
                                    and direct.problem.controls.type == "wrench")
        # Node state: the decision states, with a lag followed by the thrust delivered there.
        self.nx = self.param.n_states + (direct.model.n_thrusters if self.lagged else 0)
        self._layout_variables()
        substeps = self.problem.substeps
        interval = (lagged_interval_function(self.param, substeps, averaged=lag < segment / substeps)
                    if self.lagged else self.param.interval_function(substeps))
        self.layout = self._block_layout(interval.size1_out(1))
        w = ca.MX.sym("w", self.n_variables)
        p = ca.MX.sym("p", direct.model.n_params)
        local = local_inputs(self.layout, w)
        nx, n_blocks = self.nx, self.layout.n_blocks
        n_local = self.layout.columns.shape[1]
        ends, helds, _ = interval.map(n_blocks)(local[:nx, :], local[nx:n_local - 1, :], local[n_local - 1, :], p)
        next_states = ca.horzcat(*[w[list(cols)] for cols in self.layout.next_state])
        g = [ca.vec(next_states - ends)]
        if self._held_blocks:
            g.append(ca.vec(helds[:, self._held_blocks]))
        g = ca.vertcat(*g)
        blocks = CompiledBlocks(interval, energy=False)
        self.compile_seconds = blocks.seconds
        g_fn = ca.Function("g", [w, p], [g])
        jac_g, hess_lag = assemble(blocks, self.layout, g_fn, direct.model.n_params)
        if self.lagged:
            g, jac_g, hess_lag = self._with_thrust_ends(w, p, g, jac_g, hess_lag)
        self.n_constraints = g.numel()
        objective = ca.sum1(w[self._duration_index.tolist()])
        nlp = {"x": w, "p": p, "f": objective, "g": g}
        options = {**SWITCHING_IPOPT, "ipopt.max_cpu_time": cpu_budget(self.n_variables), **(ipopt_options or {}),
                   "jac_g": jac_g, "hess_lag": hess_lag}
        self.solver = ca.nlpsol("switching", "ipopt", nlp, options)

    # ------------------------------------------------------------ layout
    def _with_thrust_ends(self, w, p, g, jac_g, hess_lag):
        """Append ``start thrust - first command = 0`` (a run starts in equilibrium with its
        first command), or ``- problem.initial_thrust`` when given, to the block constraints
        and to their derivative callbacks; with ``final_by_wrench`` also the controlled
        components of the final thrusts' wrench less those of ``problem.final_thrust``."""
        n = self.param.n_states
        columns, constants = self._arc_control(0)
        v0 = ca.vertcat(*[w[int(c)] if c >= 0 else float(k) for c, k in zip(columns, constants)])
        given = self.problem.initial_thrust
        command = self.param.control_function()(v0, p)[0] if given is None else ca.DM(np.asarray(given, float))
        start = self._state_index[0][0][n:]
        extra = w[start.tolist()] - command
        if self.final_by_wrench:
            wrench = self.direct.model.thruster_wrench
            rows = self.param.controlled_components()
            target = ca.DM(np.asarray(self.problem.final_thrust, float))
            end = wrench(w[self._final_index[n:].tolist()], p) - wrench(target, p)
            extra = ca.vertcat(extra, end[rows])
        n_blocks_rows = g.numel()
        values, jacobian = jac_g(w, p)
        jac = ca.Function("nlp_jac_g", [w, p], [ca.vertcat(values, extra), ca.vertcat(jacobian, ca.jacobian(extra, w))],
                          ["x", "p"], ["g", "jac_g_x"])
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_blocks_rows + extra.numel())
        extra_hessian = ca.triu(ca.hessian(ca.dot(lam_g[n_blocks_rows:], extra), w)[0])
        hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g],
                           [hess_lag(w, p, lam_f, lam_g[:n_blocks_rows]) + extra_hessian],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return ca.vertcat(g, extra), jac, hess

    def _layout_variables(self):
        nx = self.nx
        self._state_index = []          # per arc, per segment start (then the final node)
        offset = 0
        for count in self.segments:
            self._state_index.append([np.arange(offset + s * nx, offset + (s + 1) * nx) for s in range(count)])
            offset += count * nx
        self._final_index = np.arange(offset, offset + nx)
        offset += nx
        self._duration_index = np.arange(offset, offset + self.n_arcs)
        offset += self.n_arcs
        self._level_index = np.arange(offset, offset + self.n_levels)
        self.n_variables = offset + self.n_levels

    def _arc_control(self, a: int) -> tuple[np.ndarray, np.ndarray]:
        """Columns (-1: constant) and constants of arc ``a``'s scaled control."""
        s = self.structure
        nv = self.param.n_controls
        if s.fixed is not None:
            return np.full(nv, -1), np.asarray(s.fixed[a], float)
        zero = self.param.zero_scaled()
        columns, constants = np.full(nv, -1), np.zeros(nv)
        for i, cls in enumerate(s.classes[a]):
            if cls == "U":
                constants[i] = 1.0
            elif cls == "L":
                constants[i] = -1.0
            elif cls == "Z":
                constants[i] = zero[i]
            else:
                columns[i] = self._level_index[s.level_index[a][i]]
        return columns, constants

    def _block_layout(self, n_held: int) -> BlockLayout:
        nx, s = self.nx, self.structure
        columns, divisors, constants, next_state = [], [], [], []
        held_blocks, seen = [], set()
        for a in range(self.n_arcs):
            v_cols, v_const = self._arc_control(a)
            # Identical arc controls (a level shared over arcs) would repeat the held-wrench
            # equalities: keep one copy, or Ipopt sees a rank-deficient Jacobian.
            key = (tuple(s.classes[a]), tuple(s.level_index[a]))
            if n_held and s.fixed is None and key not in seen:
                seen.add(key)
                held_blocks.append(len(columns))
            starts = self._state_index[a]
            following = starts[1:] + [self._state_index[a + 1][0] if a + 1 < self.n_arcs else self._final_index]
            for start, end in zip(starts, following):
                columns.append(np.concatenate([start, v_cols, [self._duration_index[a]]]))
                divisors.append(np.concatenate([np.ones(nx + len(v_cols)), [len(starts)]]))
                constants.append(np.concatenate([np.zeros(nx), v_const, [0.0]]))
                next_state.append(end)
        n_blocks = len(columns)
        self._held_blocks = held_blocks
        rows = np.full((n_blocks, nx + n_held), -1, dtype=int)
        rows[:, :nx] = np.arange(n_blocks * nx).reshape(n_blocks, nx)
        for j, k in enumerate(held_blocks):
            rows[k, nx:] = n_blocks * nx + j * n_held + np.arange(n_held)
        return BlockLayout(np.array(columns, dtype=int), np.array(divisors), np.array(constants),
                           np.array(next_state, dtype=int), rows, self.n_variables,
                           n_blocks * nx + len(held_blocks) * n_held)

    # ------------------------------------------------------------ solving
    def initial_guess(self, result, durations: np.ndarray, p: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x0, lbx, ubx): states at each segment start read off the direct nodes at the same
        fraction of the arc, the given durations, the structure's level guesses; with a lag
        the thrust at each node from its closed form along the guessed arcs."""
        param, s = self.param, self.structure
        n = param.n_states
        x0, lbx, ubx = (np.zeros(self.n_variables) for _ in range(3))
        nodes = np.arange(len(result.states))
        b = s.boundaries
        for a in range(self.n_arcs):
            for k, index in enumerate(self._state_index[a]):
                lo, hi = param.node_bounds(first=a == 0 and k == 0)
                at = b[a] + (b[a + 1] - b[a]) * k / len(self._state_index[a])
                node = np.array([np.interp(at, nodes, result.states[:, i]) for i in param.reduced_states])
                x0[index[:n]], lbx[index[:n]], ubx[index[:n]] = np.clip(node, lo, hi), lo, hi
        lo, hi = param.node_bounds(last=True)
        final = self._final_index[:n]
        x0[final] = np.clip(param.reduce(result.states[-1]), lo, hi)
        lbx[final], ubx[final] = lo, hi
        x0[self._duration_index], lbx[self._duration_index] = durations, 0.0
        ubx[self._duration_index] = 10 * result.final_time + 10
        x0[self._level_index] = np.clip(s.level_guess, -1, 1)
        lbx[self._level_index], ubx[self._level_index] = -1.0, 1.0
        if self.lagged:
            self._guess_thrusts(x0, lbx, ubx, durations, result.p if p is None else p)
        return x0, lbx, ubx

    def _arc_scaled(self, x: np.ndarray) -> np.ndarray:
        """Scaled controls (n_arcs, n_controls) of every arc at the decision vector ``x``."""
        scaled = []
        for a in range(self.n_arcs):
            cols, const = self._arc_control(a)
            scaled.append(np.where(cols >= 0, x[np.maximum(cols, 0)], const))
        return np.array(scaled)

    def _arc_commands(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Commanded thrusts (n_arcs, n_thrusters) of every arc at the decision vector ``x``."""
        return self.param.physical_controls(self._arc_scaled(x), p)[0]

    def _guess_thrusts(self, x0, lbx, ubx, durations, p) -> None:
        """The delivered thrust at every node along the guessed arcs (closed form), unbounded."""
        n, tau = self.param.n_states, float(self.direct.model.lag_time_constant(p))
        commands = self._arc_commands(x0, p)
        given = self.problem.initial_thrust
        thrust = commands[0].copy() if given is None else np.asarray(given, float).copy()
        for a in range(self.n_arcs):
            for index in self._state_index[a]:
                x0[index[n:]], lbx[index[n:]], ubx[index[n:]] = thrust, -np.inf, np.inf
                thrust = lag_end_thrust(commands[a], thrust, durations[a] / len(self._state_index[a]), tau)
        final = self._final_index[n:]
        x0[final], lbx[final], ubx[final] = thrust, -np.inf, np.inf
        if self.problem.final_thrust is not None:
            # A settling arc (switching.settling_structure) ends on the required thrust
            # (or, final_by_wrench, on its wrench: a constraint of its own).
            x0[final] = np.asarray(self.problem.final_thrust, float)
            if not self.final_by_wrench:
                lbx[final] = ubx[final] = x0[final]

    def _run(self, x0, lbx, ubx, p):
        """One Ipopt solve; (solution, outcome, seconds), :class:`SolverError` when it does not converge."""
        started = _time.perf_counter()
        with acceptance.solver_console():
            sol = self.solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0, p=p)
        seconds = _time.perf_counter() - started
        outcome = acceptance.ipopt_outcome(self.solver.stats(), f"problem '{self.problem.name}': "
                                           f"switching-time NLP on {self.n_arcs} arcs")
        return sol, outcome, seconds

    def solve(self, result, durations: np.ndarray, p: np.ndarray) -> ArcSolution:
        """Solve from the direct ``result``; raises :class:`SolverError` when Ipopt does not converge.

        With a thruster delay d the thrusters receive the first command from t = 0 until at
        least t = d (nothing sent arrives earlier): an optimum whose first arc is shorter is
        solved again with the first arc bounded below by d.
        """
        x0, lbx, ubx = self.initial_guess(result, durations, p)
        model = self.direct.model
        delay = float(model.transport_delay(p))
        first = self._duration_index[0]
        sol, outcome, seconds = self._run(x0, lbx, ubx, p)
        held = delay > 0 and float(np.array(sol["x"]).ravel()[first]) < delay
        if held:
            lbx[first], x0[first] = delay, max(x0[first], delay)
            sol, outcome, more = self._run(x0, lbx, ubx, p)
            seconds += more
        x = np.array(sol["x"]).ravel()
        dur = x[self._duration_index]
        dur[0] = max(dur[0], delay)  # Ipopt relaxes the bound by ~1e-8
        # Ipopt relaxes bounds by ~1e-8: a level at its bound comes back a hair beyond it.
        # Put it on the bound, so that arcs at the same bound join.
        levels = np.clip(x[self._level_index], -1.0, 1.0)
        levels[np.abs(np.abs(levels) - 1.0) < 1e-7] = np.sign(levels[np.abs(np.abs(levels) - 1.0) < 1e-7])
        x[self._level_index] = levels
        thrusts, wrenches = self.param.physical_controls(self._arc_scaled(x), p, allocated=True)
        keep = dur > 1e-7
        prob = self.problem
        meta = {"problem": prob.name, "source": "switching-time optimisation",
                "direct_final_time": float(result.final_time)}
        name = f"{prob.name}_schedule"
        if prob.controls.type == "wrench" and self.direct.model.thrust_maps_neutral(p):
            schedule = Schedule.from_wrenches(dur[keep], wrenches[keep], name=name, metadata=meta)
        else:
            schedule = Schedule.from_thrusts(dur[keep], thrusts[keep], name=name, metadata=meta)
        sensitivity = -np.array(sol["lam_p"]).ravel()
        # The delay enters only as that bound: dT/dd is its multiplier (zero without it).
        sensitivity[model.index["thruster_delay.d"]] = -float(np.array(sol["lam_x"]).ravel()[first]) if held else 0.0
        return ArcSolution(merge_equal_arcs(schedule), outcome, seconds, sensitivity, dur)


def merge_equal_arcs(schedule: Schedule, tolerance: float = 1e-9) -> Schedule:
    """Join neighbouring arcs with the same command."""
    arcs = list(schedule.arcs)
    out = [arcs[0]]
    for arc in arcs[1:]:
        last = out[-1]
        a = last.wrench if last.wrench is not None else last.thrusts
        b = arc.wrench if arc.wrench is not None else arc.thrusts
        if last.kind == arc.kind and np.max(np.abs(a - b)) <= tolerance:
            out[-1] = type(arc)(last.duration + arc.duration, wrench=last.wrench, thrusts=last.thrusts)
        else:
            out.append(arc)
    return Schedule(tuple(out), schedule.name, schedule.description, dict(schedule.metadata))


__all__ = ["ScheduleNLP", "merge_equal_arcs", "ArcSolution", "SWITCHING_IPOPT", "cpu_budget", "segment_counts",
           "lagged_interval_function", "LAG_FLOOR"]
