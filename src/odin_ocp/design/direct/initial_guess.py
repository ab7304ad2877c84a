"""Exact 1-DOF minimum-time solutions and the initial guesses built from them.

A single degree of freedom with linear and quadratic drag,

    m v' = f - D1 v - D2 v |v|,      push_down <= f <= push_up,

moved rest to rest over a distance ``d`` in minimum time, is bang-bang with one
switch: full push until the switch, full brake until the vehicle stops at ``d``.
The velocity stays non-negative along the motion, so each arc is a Riccati equation
with constant coefficients, solved here in closed form (:class:`DragArc`);
:func:`bang_bang_1dof` finds the switch on those closed forms to ~1e-12 s. The direct
solver uses the motion, axis by axis, as its initial guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...model.parameters import DOFS, ROTATION


@dataclass(frozen=True)
class DragArc:
    """Closed-form motion under a constant force with drag, from ``v0 >= 0`` while ``v >= 0``.

    ``m v' = force - d1 v - d2 v**2``. With ``d2 > 0`` the right side factors over its roots
    (real: the cross-ratio ``w = (v - a) / (v - b)`` decays as ``exp(-k t)``; complex: ``v``
    follows a tangent); with ``d2 = 0`` it is exponential, without drag uniform acceleration.

    Parameters
    ----------
    mass, d1, d2 : float
        Mass (incl. added mass), linear and quadratic drag coefficients (>= 0).
    force : float
        Net force along the motion (negative: braking).
    v0 : float
        Initial velocity (>= 0).
    """

    mass: float
    d1: float
    d2: float
    force: float
    v0: float

    def _roots(self):
        disc = self.d1 ** 2 + 4.0 * self.d2 * self.force
        scale = self.d1 ** 2 + 4.0 * self.d2 * abs(self.force)
        return disc, scale

    def _real_roots(self, root):
        """Roots a > b of ``force - d1 v - d2 v**2``, without cancellation when d2 << d1."""
        half = -0.5 * (self.d1 + root)
        return -self.force / half, half / self.d2

    def state(self, t):
        """Position (from 0) and velocity at times ``t`` (s) into the arc."""
        t = np.asarray(t, float)
        m, d1, d2, f, v0 = self.mass, self.d1, self.d2, self.force, self.v0
        if d2 <= 0.0:
            if d1 <= 0.0:
                return v0 * t + f * t ** 2 / (2 * m), v0 + f * t / m
            terminal, rate = f / d1, d1 / m
            y = rate * t
            rise = -np.expm1(-y)  # 1 - exp(-y), exact for small y
            # t - rise / rate = phi(y) / rate with phi(y) = y - 1 + exp(-y): its series where
            # the two terms would cancel (light drag, short arcs).
            phi = np.where(y < 1e-3, y ** 2 / 2 - y ** 3 / 6 + y ** 4 / 24, y - rise)
            return v0 * rise / rate + terminal * phi / rate, terminal + (v0 - terminal) * (1.0 - rise)
        disc, scale = self._roots()
        if abs(disc) <= 1e-14 * scale:
            a = -d1 / (2 * d2)
            growth = 1.0 + (d2 / m) * (v0 - a) * t
            return a * t + (m / d2) * np.log(growth), a + (v0 - a) / growth
        if disc > 0.0:
            root = math.sqrt(disc)
            a, b = self._real_roots(root)
            w0 = (v0 - a) / (v0 - b)
            w = w0 * np.exp(-(root / m) * t)
            return a * t + (m / d2) * (np.log1p(-w) - math.log1p(-w0)), (a - b * w) / (1.0 - w)
        q = math.sqrt(-disc) / (2 * d2)
        theta0 = math.atan((v0 + d1 / (2 * d2)) / q)
        theta = theta0 - (d2 * q / m) * t
        # log(cos) as log1p(-2 sin^2(theta / 2)): cos is ~1 when the drag is small, and
        # the difference of the two logs is then what carries the distance.
        log_cos = np.log1p(-2.0 * np.sin(theta / 2) ** 2) - math.log1p(-2.0 * math.sin(theta0 / 2) ** 2)
        return (m / d2) * log_cos - d1 * t / (2 * d2), q * np.tan(theta) - d1 / (2 * d2)

    def stop_time(self) -> float:
        """When a braking arc (``force < 0``) reaches ``v = 0``, s."""
        m, d1, d2, f, v0 = self.mass, self.d1, self.d2, self.force, self.v0
        if f >= 0.0:
            raise ValueError("only a braking arc (negative force) stops")
        if v0 <= 0.0:
            return 0.0
        if d2 <= 0.0:
            if d1 <= 0.0:
                return -v0 * m / f
            return (m / d1) * math.log((d1 * v0 - f) / (-f))
        disc, scale = self._roots()
        if abs(disc) <= 1e-14 * scale:
            a = -d1 / (2 * d2)
            return (m / d2) * (-1.0 / a - 1.0 / (v0 - a))
        if disc > 0.0:
            root = math.sqrt(disc)
            a, b = self._real_roots(root)
            return math.log(((v0 - a) / (v0 - b)) / (a / b)) * m / root
        q = math.sqrt(-disc) / (2 * d2)
        return (math.atan((v0 + d1 / (2 * d2)) / q) - math.atan(d1 / (2 * d2 * q))) * m / (d2 * q)


@dataclass(frozen=True)
class BangBang:
    """A rest-to-rest 1-DOF bang-bang motion.

    Attributes
    ----------
    final_time, switch_time : float
        s.
    distance : float
        Signed displacement (m or rad).
    push, brake : float
        Net force (or moment) magnitudes of the two arcs, along and against the motion.
    """

    final_time: float
    switch_time: float
    distance: float
    push: float
    brake: float
    mass: float
    d1: float
    d2: float

    def force(self, t: np.ndarray) -> np.ndarray:
        """Net force (signed, along the axis) at times ``t``."""
        sign = np.sign(self.distance)
        return np.where(np.asarray(t) < self.switch_time, sign * self.push, -sign * self.brake)

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity (signed) at times ``t``."""
        t = np.clip(np.asarray(t, float), 0.0, self.final_time)
        sign = np.sign(self.distance) or 1.0
        push = DragArc(self.mass, self.d1, self.d2, self.push, 0.0)
        x1, v1 = (float(z) for z in push.state(self.switch_time))
        brake = DragArc(self.mass, self.d1, self.d2, -self.brake, v1)
        first = t < self.switch_time
        pos_push, vel_push = push.state(np.where(first, t, 0.0))
        pos_brake, vel_brake = brake.state(np.where(first, 0.0, t - self.switch_time))
        pos = np.where(first, pos_push, x1 + pos_brake)
        vel = np.where(first, vel_push, np.maximum(vel_brake, 0.0))
        return sign * pos, sign * vel


def _travel(mass, d1, d2, push, brake, switch):
    """(distance, braking time) of full push for ``switch`` s, then full brake to rest."""
    x1, v1 = DragArc(mass, d1, d2, push, 0.0).state(switch)
    arc = DragArc(mass, d1, d2, -brake, float(v1))
    t_stop = arc.stop_time()
    return float(x1) + float(arc.state(t_stop)[0]), t_stop


def bang_bang_1dof(mass: float, d1: float, d2: float, push: float, brake: float,
                   distance: float, rtol: float = 1e-12) -> BangBang:
    """Minimum-time rest-to-rest motion of one degree of freedom.

    Parameters
    ----------
    mass : float
        Mass including added mass (or inertia), kg (kg m^2).
    d1, d2 : float
        Linear and quadratic drag coefficients.
    push, brake : float
        Largest net force along the motion and against it (both positive).
    distance : float
        Signed displacement.
    rtol : float
        Relative tolerance of the switch time (bisection on the closed-form arcs).

    Returns
    -------
    BangBang

    Examples
    --------
    The docs/spec.md section 4 reference (4 m of surge with 15 N): T* = 17.957813 s.

    >>> bb = bang_bang_1dof(196.55, 35.789, 36.836, 15.0, 15.0, 4.0)
    >>> round(bb.final_time, 6), round(bb.switch_time, 6)
    (17.957813, 15.030366)
    """
    if push <= 0 or brake <= 0:
        raise ValueError("push and brake must be positive")
    d = abs(distance)
    if d == 0:
        return BangBang(0.0, 0.0, 0.0, push, brake, mass, d1, d2)
    low, high = 0.0, 1.0
    while _travel(mass, d1, d2, push, brake, high)[0] < d:
        low, high = high, high * 2.0
    # The travelled distance grows monotonically with the switch time: bisect.
    for _ in range(200):
        if high - low <= max(rtol * high, 1e-14):
            break
        middle = 0.5 * (low + high)
        if _travel(mass, d1, d2, push, brake, middle)[0] < d:
            low = middle
        else:
            high = middle
    switch = 0.5 * (low + high)
    return BangBang(switch + _travel(mass, d1, d2, push, brake, switch)[1], switch, float(distance), push, brake,
                    mass, d1, d2)


def axis_inertia(values: dict, dof: str) -> tuple[float, float, float]:
    """(mass or inertia incl. added, linear drag, quadratic drag) of one degree of freedom."""
    if dof in ROTATION:
        mass = values[f"inertia.{dof}"] + values[f"added_inertia.{dof}"]
    else:
        mass = values["mass"] + values[f"added_mass.{dof}"]
    return mass, values[f"drag.linear.{dof}"], values[f"drag.quadratic.{dof}"]


def axis_force_range(problem, allocation: np.ndarray, hold: np.ndarray, dof: str) -> tuple[float, float]:
    """Largest net force (moment) along +dof and -dof with the others held (an LP over the
    thrusters, or the wrench box).

    Parameters
    ----------
    problem : Problem
    allocation : numpy.ndarray (6, n_thrusters)
        The model's allocation matrix (wrench = allocation @ thrusts).
    hold : numpy.ndarray (6,)
        The station-keeping wrench (:func:`odin_ocp.model.dynamics.station_keeping_wrench`).
    dof : str
    """
    j = DOFS.index(dof)
    c = problem.controls
    if c.type == "wrench":
        if problem.pure or c.boxed[j]:
            return c.upper[j] - hold[j], hold[j] - c.lower[j]
        return 1.0, 1.0
    others = [i for i in range(6) if i != j]
    # CasADi's HiGHS interface rather than scipy's linprog: the same solver, without
    # importing scipy.optimize (0.3 s) into every solve.
    equalities = np.asarray(allocation[others], float)
    lp = ca.conic("axis_force_range", "highs", {"a": ca.DM(equalities).sparsity()},
                  {"highs": {"output_flag": False}, "error_on_fail": False, "verbose": False, "print_time": False})
    out = []
    for sign in (1.0, -1.0):
        res = lp(g=-sign * allocation[j], a=equalities, lba=hold[others], uba=hold[others],
                 lbx=c.lower, ubx=c.upper)
        x = np.asarray(res["x"]).ravel()
        out.append(sign * (allocation[j] @ x - hold[j]) if lp.stats()["success"] else 1.0)
    return max(out[0], 1e-3), max(out[1], 1e-3)


def bang_bang_motion(problem, allocation: np.ndarray, intervals: int):
    """Node times, full node states and wrenches per interval of a bang-bang initial guess.

    Every moving axis follows its exact 1-DOF bang-bang motion (:func:`bang_bang_1dof`, with
    the net force range of :func:`axis_force_range`); the slowest axis sets the final time
    and the others are stretched to it. The wrench is the station-keeping wrench plus each
    axis's bang-bang force.

    Returns
    -------
    t_nodes : numpy.ndarray (intervals + 1,)
    states : numpy.ndarray (intervals + 1, 12)
    wrench : numpy.ndarray (intervals, 6)
    """
    from ...model.dynamics import vehicle_hold_wrench
    from ..problem import DOF_STATES

    hold = vehicle_hold_wrench(problem.vehicle)
    values = problem.vehicle.values
    start = np.where(np.isfinite(problem.initial), problem.initial, 0.0)
    target = np.where(np.isfinite(problem.final), problem.final, start)
    profiles = {}
    for dof in DOFS:
        i_pos, _ = DOF_STATES[dof]
        d = target[i_pos] - start[i_pos]
        if abs(d) < 1e-9 or (problem.pure and dof != problem.pure):
            continue
        up, down = axis_force_range(problem, allocation, hold, dof)
        push, brake = (up, down) if d > 0 else (down, up)
        mass, d1, d2 = axis_inertia(values, dof)
        profiles[dof] = bang_bang_1dof(mass, d1, d2, push, brake, d)
    total = max([bb.final_time for bb in profiles.values()], default=1.0)
    t_nodes = np.linspace(0, total, intervals + 1)
    t_mid = (t_nodes[:-1] + t_nodes[1:]) / 2
    states = np.tile(start, (intervals + 1, 1))
    wrench = np.tile(hold, (intervals, 1))
    for dof, bb in profiles.items():
        i_pos, i_vel = DOF_STATES[dof]
        stretch = bb.final_time / total
        pos, vel = bb.states(t_nodes * stretch)
        states[:, i_pos] = start[i_pos] + pos
        states[:, i_vel] = vel * stretch
        wrench[:, DOFS.index(dof)] += bb.force(t_mid * stretch) * stretch ** 2
    return t_nodes, states, wrench


__all__ = ["BangBang", "DragArc", "bang_bang_1dof", "axis_inertia", "axis_force_range", "bang_bang_motion",
           "DOFS"]
