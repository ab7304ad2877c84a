"""How a problem's states and controls become decision variables.

Both transcriptions of a problem, the direct multiple shooting
(:mod:`odin_ocp.design.direct.transcription`) and the switching-time schedule
(:mod:`odin_ocp.design.switching.schedule`), see the vehicle through one
:class:`Parameterisation`:

- **states**: all twelve, or, for a pure motion (``pure: surge`` ...), only the two of
  the named degree of freedom; the others stay at their initial values;
- **controls**: scaled to ``v`` in [-1, 1] with ``u = centre + half_width * v``, where
  ``u`` is the eight thrusts (``thrusters``) or the boxed wrench components
  (``wrench``; unboxed components are held by
  :func:`odin_ocp.model.dynamics.station_keeping_wrench`). A pure motion with wrench
  controls has a single scaled control, its driving component;
- **bounds**: the attitude box on every node and the fixed endpoint components.

Allocation goes through :mod:`odin_ocp.model.thrusters` (the model's allocation matrix and
the minimum-norm pseudo-inverse), so any thruster layout a vehicle file gives flows through.
A wrench control is the wrench the body receives: its commands invert the built-in thrust
maps (``thruster_gain``, ``reverse_gain``, ``thrust_dead_zone``), so a vehicle with weaker reverse thrust gets
larger reverse commands, and the thrusters' limits apply to the commands.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...model.dynamics import N_STATES, OdinModel, rk4_step
from ...model.parameters import DOFS
from ...model.thrusters import (WRENCH_NAMES, allocation_pseudoinverse, commands_for_thrusts, configuration_rank,
                                delivered_limits, wrench_to_commands, wrench_to_thrusts)
from ..problem import DOF_STATES, Problem


#: A hold value (N, N m) no thruster acts on that still counts as none: the 2016 BlueROV's
#: file gives its buoyancy to the gram, 1e-5 N off its weight.
HOLD_FLOOR = 1e-3

class Parameterisation:
    """Decision states and scaled controls of one problem (built once, read-only).

    Parameters
    ----------
    problem : Problem
    model : OdinModel

    Attributes
    ----------
    reduced_states : tuple of int
        Indices of the full state that are decision variables.
    n_states, n_controls : int
        Decision states per node, scaled controls per interval.
    centre, half_width : numpy.ndarray
        ``u = centre + half_width * v`` for every entry of the problem's control set.
    base_state : numpy.ndarray (12,)
        The initial state with free components at 0 (the held values of a pure motion).
    """

    def __init__(self, problem: Problem, model: OdinModel):
        self.problem = problem
        self.model = model
        c = problem.controls
        self.centre = (c.upper + c.lower) / 2
        self.half_width = (c.upper - c.lower) / 2
        self.reduced_states = tuple(DOF_STATES[problem.pure]) if problem.pure else tuple(range(N_STATES))
        self.n_states = len(self.reduced_states)
        if c.type == "wrench":
            self.n_controls = 1 if problem.pure else 6
        else:
            self.n_controls = model.allocation.shape[1]
        self.base_state = np.where(np.isfinite(problem.initial), problem.initial, 0.0)
        self._named = DOFS.index(problem.pure) if problem.pure else None
        self._functions: dict = {}

    # ----------------------------------------------------------- controls
    def control_to_thrust(self, v, p):
        """Scaled decision control -> (commanded thrusts, body wrench), symbolic in ``v`` and ``p``."""
        c = self.problem.controls
        centre, half = self.centre, self.half_width
        if c.type == "thrusters":
            thrust = ca.DM(centre) + ca.DM(half) * v
            return thrust, ca.DM(self.model.allocation) @ thrust
        pinv = ca.DM(allocation_pseudoinverse(self.problem.vehicle))
        hold = self.model.hold_wrench(p)
        if self._named is not None:
            named = self._named
            wrench = ca.vertcat(*[centre[named] + half[named] * v[0] if j == named else hold[j]
                                  for j in range(6)])
        else:
            wrench = ca.vertcat(*[centre[j] + half[j] * v[j] if c.boxed[j] else hold[j] for j in range(6)])
        # The wrench is the one the body receives: the minimum-norm allocation gives the
        # delivered thrusts, the inverse thrust maps (gains, reverse gain) the commands.
        return self.commands_for(pinv @ wrench, p), wrench

    def controlled_components(self) -> list[int]:
        """Wrench components (0-5) the controls set: the pure motion's one, or every boxed one
        (the others are held at the station-keeping wrench)."""
        if self._named is not None:
            return [self._named]
        return [j for j in range(6) if self.problem.controls.boxed[j]]

    def commands_for(self, delivered, p):
        """Commands (symbolic in ``p``) that make the thrusters deliver ``delivered``: the inverse
        of the built-in thrust maps (:func:`odin_ocp.model.thrusters.commands_for_thrusts`)."""
        index = self.model.index
        gains = ca.vertcat(*[p[index[f"thruster_gain.g{i}"]] for i in range(1, self.model.n_thrusters + 1)])
        return commands_for_thrusts(delivered, gains, p[index["reverse_gain.r"]], p[index["thrust_dead_zone.d"]],
                                    p[index["supply_sag.c"]])

    def control_function(self) -> ca.Function:
        """``controls(v, p) -> (thrusts, wrench)`` as a CasADi function (built once)."""
        if "controls" not in self._functions:
            v = ca.SX.sym("v", self.n_controls)
            p = ca.SX.sym("p", self.model.n_params)
            thrust, wrench = self.control_to_thrust(v, p)
            self._functions["controls"] = ca.Function("controls", [v, p], [thrust, wrench])
        return self._functions["controls"]

    def physical_controls(self, scaled: np.ndarray, p: np.ndarray,
                          allocated: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Scaled controls (n, n_controls) -> (thrusts (n, n_thrusters), wrenches (n, 6)).

        ``allocated``: the commands a wrench control is sent as, by the vehicle's allocation
        (``within_limits``: within every thruster's limits, where the NLP's symbolic
        minimum-norm commands may not be; the same wrench, and for a box that needs it the
        problem file has made sure the motion does not depend on the allocation). Else the
        NLP's own commands.
        """
        fn = self.control_function()
        thrusts, wrenches = [], []
        for v in np.atleast_2d(scaled):
            th, wr = fn(v, p)
            thrusts.append(np.array(th).ravel())
            wrenches.append(np.array(wr).ravel())
        thrusts, wrenches = np.array(thrusts), np.array(wrenches)
        vehicle = self.problem.vehicle
        if allocated and self.problem.controls.type == "wrench" and vehicle.allocation == "within_limits":
            index = self.model.index
            gains = np.array([float(p[index[f"thruster_gain.g{i}"]]) for i in range(1, self.model.n_thrusters + 1)])
            reverse, dead_zone = float(p[index["reverse_gain.r"]]), float(p[index["thrust_dead_zone.d"]])
            delivered = wrench_to_thrusts(vehicle, wrenches, limits=delivered_limits(vehicle, gains, reverse, dead_zone))
            thrusts = commands_for_thrusts(delivered, gains, reverse, dead_zone, float(p[index["supply_sag.c"]]))
        return thrusts, wrenches

    def scaled(self, controls: np.ndarray) -> np.ndarray:
        """Physical decision controls (n, n_u: thrusts or the six wrench components) -> scaled ones."""
        c = self.problem.controls
        centre, half = self.centre, self.half_width
        if c.type == "wrench":
            if self._named is not None:
                j = self._named
                return (np.atleast_2d(controls)[:, [j]] - centre[j]) / half[j]
            return np.where(c.boxed, (controls - centre) / np.where(half > 0, half, 1.0), 0.0)
        return (controls - centre) / half

    def scaled_from_wrench(self, wrench: np.ndarray) -> np.ndarray:
        """Scaled controls (n, n_controls) that produce body wrenches (n, 6), clipped to [-1, 1]
        (thrusters: the minimum-norm allocation)."""
        wrench = np.atleast_2d(wrench)
        if self.problem.controls.type == "thrusters":
            vehicle = self.problem.vehicle
            if configuration_rank(vehicle) < 6:
                # A guess: the thrusts nearest to the wrench (least squares) where the thrusters
                # cannot make it all (rank below 6); the solver then finds what they can do.
                controls = wrench @ allocation_pseudoinverse(vehicle).T
            else:
                controls = wrench_to_commands(vehicle, wrench)
        else:
            controls = wrench
        return np.clip(self.scaled(controls), -1.0, 1.0)

    def zero_scaled(self) -> np.ndarray:
        """The scaled value of zero thrust (zero wrench) on every scaled control."""
        centre, half = self.centre, self.half_width
        zero = np.where(half > 0, -centre / np.where(half > 0, half, 1.0), 0.0)
        if self.problem.controls.type == "wrench" and self._named is not None:
            return zero[[self._named]]
        return zero

    def held_wrench_residual(self, v, p):
        """Held wrench components minus their hold values (pure motion with thrusters), else empty.

        With thrusters as controls, a pure motion keeps the other degrees of freedom at rest
        through these equalities: the delivered wrench (the thrust maps applied: gains,
        reverse gain, user maps; thrusters mounted off their height) on every
        component but the named one equals the station-keeping wrench.
        """
        prob = self.problem
        if not (prob.pure and prob.controls.type == "thrusters"):
            return ca.SX(0, 1)
        thrust, _ = self.control_to_thrust(v, p)
        delivered = self.model.thruster_wrench(thrust, p)
        hold = self.model.hold_wrench(p)
        return ca.vertcat(*[delivered[j] - hold[j] for j in self.held_rows()])

    def held_rows(self) -> list[int]:
        """The wrench components a pure motion with thrusters holds: every one but the named one
        that some thruster acts on (no thruster acting on it, its hold value must be 0, to within
        :data:`HOLD_FLOOR`, and stays so: an equality ``0 = 0`` would leave Ipopt too few degrees
        of freedom).

        Raises
        ------
        ProblemFileError
            A component no thruster acts on must hold a nonzero value (the net buoyancy).
        """
        from ...common.errors import ProblemFileError

        allocation = np.asarray(self.model.allocation, float)
        hold = np.asarray(ca.DM(self.model.hold_wrench(self.model.p_nominal))).ravel()
        rows = []
        for j in range(6):
            if j == self._named:
                continue
            if np.any(np.abs(allocation[j]) > 0):
                rows.append(j)
            elif abs(hold[j]) > HOLD_FLOOR:
                raise ProblemFileError(
                    f"problem '{self.problem.name}': pure {self.problem.pure}: no thruster of vehicle "
                    f"{self.problem.vehicle.name} acts on {WRENCH_NAMES[j]}, which must hold {hold[j]:.4g} "
                    f"{'N' if j < 3 else 'N m'} (the net buoyancy) to keep the other degrees of freedom at rest")
        return rows

    def _effort(self, thrust, wrench, p):
        """Squared control effort rate: thrusts (thrusters) or wrench off its hold value (wrench)."""
        if self.problem.controls.type == "thrusters":
            return ca.sumsqr(thrust)
        return ca.sumsqr(wrench - self.model.hold_wrench(p))

    # ----------------------------------------------------------- states
    def full_state(self, reduced):
        """Full 12-state (symbolic or numeric) from the decision states of one node."""
        if not self.problem.pure:
            return reduced
        red = list(self.reduced_states)
        select = np.zeros((N_STATES, self.n_states))
        select[red, range(self.n_states)] = 1.0
        return ca.DM(self.base_state) + ca.DM(select) @ (reduced - ca.DM(self.base_state[red]))

    def reduce(self, states: np.ndarray) -> np.ndarray:
        """The decision states of full states (..., 12)."""
        return np.asarray(states)[..., list(self.reduced_states)]

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the decision states on an interior node (the attitude box)."""
        lo, hi = np.full(N_STATES, -np.inf), np.full(N_STATES, np.inf)
        lo[3:5], hi[3:5] = -self.problem.attitude_bounds, self.problem.attitude_bounds
        return self.reduce(lo), self.reduce(hi)

    def node_bounds(self, first: bool = False, last: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of one node's decision states: the attitude box, with the fixed components
        of the initial state (``first``) and of the final state (``last``) pinned."""
        lo, hi = self.state_bounds()
        for pinned, target in ((first, self.problem.initial), (last, self.problem.final)):
            if pinned:
                value = self.reduce(target)
                fixed = np.isfinite(value)
                lo[fixed] = hi[fixed] = value[fixed]
        return lo, hi

    # ----------------------------------------------------------- integration
    def interval_function(self, substeps: int) -> ca.Function:
        """``interval(x, v, h, p) -> (x_end, held, effort)``: ``substeps`` RK4 steps over ``h`` s.

        ``x`` and ``x_end`` are decision states; ``held`` is :meth:`held_wrench_residual` and
        ``effort`` ``h`` times :meth:`effort`. One SX function: the building block of both
        transcriptions and of their compiled derivative blocks
        (:mod:`odin_ocp.design.blocks`), which it names by its serialisation.
        """
        key = ("interval", substeps)
        if key not in self._functions:
            x, v = ca.SX.sym("x", self.n_states), ca.SX.sym("v", self.n_controls)
            h, p = ca.SX.sym("h"), ca.SX.sym("p", self.model.n_params)
            thrust, wrench = self.control_to_thrust(v, p)
            end = rk4_step(self.model, substeps)(self.full_state(x), thrust, p, h)
            end = ca.vertcat(*[end[i] for i in self.reduced_states])
            held = self.held_wrench_residual(v, p)
            effort = h * self._effort(thrust, wrench, p)
            self._functions[key] = ca.Function("interval_h", [x, v, h, p], [end, held, effort])
        return self._functions[key]

    def arc_function(self, substeps: int, symbolic: str = "MX") -> ca.Function:
        """``F(x, v, h, p) -> x_end``: ``substeps`` RK4 steps over ``h`` s under scaled control ``v``.

        ``symbolic="MX"`` chains one-step functions with ``mapaccum`` (long arcs keep a small
        expression graph); ``symbolic="SX"`` gives one flat SX function (best for a few tens
        of steps).
        """
        one = self._one_step_function()
        if symbolic == "SX":
            x, v = ca.SX.sym("x", self.n_states), ca.SX.sym("v", self.n_controls)
            h, p = ca.SX.sym("h"), ca.SX.sym("p", self.model.n_params)
            xk = x
            for _ in range(substeps):
                xk = one(xk, v, h / substeps, p)
            return ca.Function(f"arc_rk4_{substeps}", [x, v, h, p], [xk], ["x", "v", "h", "p"], ["xf"])
        x, v = ca.MX.sym("x", self.n_states), ca.MX.sym("v", self.n_controls)
        h, p = ca.MX.sym("h"), ca.MX.sym("p", self.model.n_params)
        chain = one.mapaccum("chain", substeps)
        ends = chain(x, ca.repmat(v, 1, substeps), h / substeps, ca.repmat(p, 1, substeps))
        return ca.Function(f"arc_rk4_{substeps}", [x, v, h, p], [ends[:, -1]], ["x", "v", "h", "p"], ["xf"])

    def _one_step_function(self) -> ca.Function:
        if "one_step" not in self._functions:
            x, v = ca.SX.sym("x", self.n_states), ca.SX.sym("v", self.n_controls)
            h, p = ca.SX.sym("h"), ca.SX.sym("p", self.model.n_params)
            thrust, _ = self.control_to_thrust(v, p)
            end = rk4_step(self.model, 1)(self.full_state(x), thrust, p, h)
            end = ca.vertcat(*[end[i] for i in self.reduced_states])
            self._functions["one_step"] = ca.Function("arc_rk4_step", [x, v, h, p], [end],
                                                      ["x", "v", "h", "p"], ["xf"])
        return self._functions["one_step"]


__all__ = ["Parameterisation"]
