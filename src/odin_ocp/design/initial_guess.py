"""Exact 1-DOF minimum-time solutions and the initial guesses built from them.

A single degree of freedom with linear and quadratic drag,

    m v' = f - D1 v - D2 v |v|,      push_down <= f <= push_up,

moved rest to rest over a distance ``d`` in minimum time, is bang-bang with one
switch: full push until the switch, full brake until the vehicle stops at ``d``.
:func:`bang_bang_1dof` finds that switch (to integrator accuracy, ~1e-10 s); the
direct solver uses it, axis by axis, as its initial guess.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from ..model.parameters import DOFS, ROTATION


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
    rtol: float = 1e-12

    def force(self, t: np.ndarray) -> np.ndarray:
        """Net force (signed, along the axis) at times ``t``."""
        sign = np.sign(self.distance)
        return np.where(np.asarray(t) < self.switch_time, sign * self.push, -sign * self.brake)

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity (signed) at times ``t``."""
        t = np.clip(np.asarray(t, float), 0.0, self.final_time)
        sign = np.sign(self.distance) or 1.0
        pos, vel = _profile(self.mass, self.d1, self.d2, self.push, self.brake, self.switch_time,
                            self.final_time, t, self.rtol)
        return sign * pos, sign * vel


def _rhs(mass, d1, d2, force):
    def f(_t, y):
        v = y[1]
        return [v, (force - d1 * v - d2 * v * abs(v)) / mass]
    return f


def _accelerate(mass, d1, d2, push, t1, rtol=1e-12):
    sol = solve_ivp(_rhs(mass, d1, d2, push), (0.0, t1), [0.0, 0.0], rtol=rtol, atol=rtol / 10,
                    dense_output=True)
    return sol


def _stop(mass, d1, d2, brake, y1, rtol=1e-12):
    stop = lambda _t, y: y[1]  # noqa: E731
    stop.terminal, stop.direction = True, -1
    horizon = 10.0 * mass / d1 + 100.0
    return solve_ivp(_rhs(mass, d1, d2, -brake), (0.0, horizon), y1, rtol=rtol, atol=rtol / 10,
                     events=stop, dense_output=True)


def _distance_for_switch(mass, d1, d2, push, brake, t1, rtol=1e-12):
    if t1 <= 0:
        return 0.0, 0.0
    acc = _accelerate(mass, d1, d2, push, t1, rtol)
    dec = _stop(mass, d1, d2, brake, acc.y[:, -1], rtol)
    return float(dec.y_events[0][0][0]), float(dec.t_events[0][0])


def _profile(mass, d1, d2, push, brake, t1, total, t, rtol=1e-12):
    acc = _accelerate(mass, d1, d2, push, max(t1, 1e-12), rtol)
    dec = _stop(mass, d1, d2, brake, acc.y[:, -1], rtol)
    pos = np.empty_like(t)
    vel = np.empty_like(t)
    first = t < t1
    if np.any(first):
        pos[first], vel[first] = acc.sol(t[first])
    if np.any(~first):
        later = np.minimum(t[~first] - t1, dec.t[-1])
        pos[~first], vel[~first] = dec.sol(later)
    return pos, vel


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
        Relative tolerance of the integrations (and of the switch time). The default
        gives the exact optimum to ~1e-10 s; an initial guess needs far less (1e-6 is
        ten times faster).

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
    high = 1.0
    while _distance_for_switch(mass, d1, d2, push, brake, high, rtol)[0] < d:
        high *= 2.0
    t1 = brentq(lambda t: _distance_for_switch(mass, d1, d2, push, brake, t, rtol)[0] - d, 0.0, high,
                xtol=max(1e-13, rtol * 0.1), rtol=max(1e-14, rtol * 0.01), maxiter=200)
    t_stop = _distance_for_switch(mass, d1, d2, push, brake, t1, rtol)[1]
    return BangBang(t1 + t_stop, t1, float(distance), push, brake, mass, d1, d2, rtol)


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
    from scipy.optimize import linprog

    j = DOFS.index(dof)
    c = problem.controls
    if c.type == "wrench":
        if problem.pure or c.boxed[j]:
            return c.upper[j] - hold[j], hold[j] - c.lower[j]
        return 1.0, 1.0
    others = [i for i in range(6) if i != j]
    out = []
    for sign in (1.0, -1.0):
        res = linprog(-sign * allocation[j], A_eq=allocation[others], b_eq=hold[others],
                      bounds=list(zip(c.lower, c.upper)), method="highs")
        out.append(sign * (allocation[j] @ res.x - hold[j]) if res.success else 1.0)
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
    from ..model.dynamics import station_keeping_wrench
    from .problem import DOF_STATES

    hold = np.array(station_keeping_wrench(problem.vehicle.parameter_vector())).ravel()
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
        # A guess needs no 1e-10 s accuracy: rtol 1e-6 is ten times faster.
        profiles[dof] = bang_bang_1dof(mass, d1, d2, push, brake, d, rtol=1e-6)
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


__all__ = ["BangBang", "bang_bang_1dof", "axis_inertia", "axis_force_range", "bang_bang_motion",
           "DOFS"]
