"""CasADi symbolic ODIN dynamics (docs/spec.md section 2) with every effect of docs/spec.md sections 6 and 11.

The right-hand side is a function of the state (12), the commanded thrusts (one per
thruster) and the model's flat parameter vector (:attr:`OdinModel.parameter_names`):
every Table 1 value and every effect parameter is symbolic, so later stages can fit
and differentiate any of them. The nominal model is the vehicle with neutral effects.

Every effect, built-in or a user's, is an :class:`odin_ocp.model.effects.Effect` and
enters through its hooks, in the model's effect order:

1. ``coefficients``: the vehicle's coefficients (``drag`` factors, ``added_mass``
   factors, the ``current``'s water velocity, the ``trim``'s centre of gravity);
2. ``thrust``: the commanded thrust after the command-history effects
   (``thruster_delay``, then ``thruster_lag``, applied by the simulators, see
   :meth:`OdinModel.lag_response`) is mapped to the delivered thrust
   (``thruster_gain``, then ``reverse_gain``, ``thrust_scale`` and ``thrust_dead_zone``, then
   the user maps);
3. ``wrench``: body wrenches added to the thrusters' (``buoyancy``, ``yaw_moment``,
   user wrenches).

Drag and added-mass terms see the velocity through the water ``nu - R^T v_c``, the
kinematics the velocity over ground.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import attitude as quat  # (rk4_step has an argument named attitude)
from .effects import (Coefficients, Effect, builtin_effects, effect_views, parameter_table, rotation,
                      vehicle_coefficients)
from .parameters import GRAVITY, MODEL_PARAMETERS
from .thrusters import allocation_matrix
from .vehicle import Vehicle, load_vehicle

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
N_STATES = len(STATE_NAMES)
ANGLE_STATES = (3, 4, 5, 9, 10, 11)
#: Lags below this (s) are treated as none: the delivered thrust is the command.
LAG_FLOOR = 1e-6

#: The body-to-earth rotation (kept under its old name).
rotation_matrix = rotation


def euler_rate_matrix(phi, theta):
    """T(phi, theta): body rates (p, q, r) -> Euler-angle rates."""
    cph, sph = ca.cos(phi), ca.sin(phi)
    cth, tth = ca.cos(theta), ca.tan(theta)
    return ca.vertcat(
        ca.horzcat(1, sph * tth, cph * tth),
        ca.horzcat(0, cph, -sph),
        ca.horzcat(0, sph / cth, cph / cth),
    )


def _layout(effects, index):
    """Default effects (the built-ins of an eight-thruster vehicle) and their vector index."""
    effects = builtin_effects() if effects is None else tuple(effects)
    if index is None:
        names = MODEL_PARAMETERS + tuple(parameter_table(effects))
        index = {name: i for i, name in enumerate(names)}
    return effects, index


def delivered_thrust(command, effects, views):
    """The thrust maps of ``effects`` applied in order to ``command`` (after lag and delay)."""
    thrust = command
    for effect in effects:
        if effect.has_hook("thrust"):
            thrust = effect.thrust(thrust, views[effect.name])
    return thrust


def effect_wrench(x, thrust, effects, views):
    """Sum of the body wrenches ``effects`` add (6)."""
    total = ca.DM.zeros(6)
    for effect in effects:
        if effect.has_hook("wrench"):
            total = total + ca.reshape(effect.wrench(x, thrust, views[effect.name]), 6, 1)
    return total


def thruster_position_wrench(delivered, allocation: np.ndarray, views):
    """The moment of thrusters that sit lower than the allocation says (effect ``thruster_position``).

    Thruster i pushing ``f_i`` along ``d_i`` (its column's force part) from z_i lower adds
    (0, 0, z_i) x (d_i f_i) = z_i f_i (-d_y, d_x, 0).
    """
    offsets = views.get("thruster_position")
    if not offsets:
        return ca.DM.zeros(6)
    n = allocation.shape[1]
    lever = ca.vertcat(*[offsets[f"z{i + 1}"] for i in range(n)]) * delivered
    directions = np.asarray(allocation, float)[:3, :]
    roll = -ca.mtimes(ca.DM(directions[1:2, :]), lever)
    pitch = ca.mtimes(ca.DM(directions[0:1, :]), lever)
    return ca.vertcat(0, 0, 0, roll, pitch, 0)


def thrusters_wrench(delivered, allocation: np.ndarray, views):
    """The body wrench (6) of the delivered thrusts: their allocation and the moment of thrusters
    mounted off their height (:func:`thruster_position_wrench`)."""
    return ca.DM(allocation) @ delivered + thruster_position_wrench(delivered, allocation, views)


def _loads(x, c: Coefficients, wrench, rot=None):
    """Body force and moment on the vehicle apart from the rigid-body terms in Omega x.

    Hydrodynamic drag and the Munk moment in the water-relative velocity, weight at
    ``c.cg``, buoyancy at ``c.cb``, and ``wrench`` (thrusters and effects). ``rot`` is the
    body-to-earth rotation (default R of the Euler angles in ``x``).
    """
    rot = rotation(x[3], x[4], x[5]) if rot is None else rot
    nu_r = x[6:9] - rot.T @ c.water_velocity
    omega = x[9:12]
    k_body = rot.T @ ca.vertcat(0, 0, 1)
    weight = c.mass * GRAVITY
    m_total = c.mass + c.added_mass
    force = (-(c.drag_linear[0:3] + c.drag_quadratic[0:3] * ca.fabs(nu_r)) * nu_r
             + (weight - c.buoyancy_force) * k_body + wrench[0:3])
    torque = (ca.cross(m_total * nu_r, nu_r) - (c.drag_linear[3:6] + c.drag_quadratic[3:6] * ca.fabs(omega)) * omega
              - ca.cross(c.cb, c.buoyancy_force * k_body) + ca.cross(c.cg, weight * k_body) + wrench[3:6])
    return force, torque, nu_r


def equations_of_motion(x, thrust, p, allocation: np.ndarray, effects=None, index=None):
    """Symbolic state derivative of docs/spec.md section 2 with every effect.

    Parameters
    ----------
    x : casadi.SX or MX, (12,)
        State ``x y z phi theta psi u v w p q r`` (SI, radians).
    thrust : (n,)
        Commanded thrusts after any delay and lag, N (the thrust maps are applied here).
    p : (n_params,)
        Flat parameter vector, laid out by ``index``.
    allocation : numpy.ndarray, (6, n)
        Wrench = allocation @ delivered thrusts.
    effects : sequence of Effect, optional
        The model's effects (default: the built-ins of an eight-thruster vehicle).
    index : dict, optional
        Parameter name -> position in ``p`` (default: the layout of ``effects``).
    """
    nu_dot, omega_dot = body_accelerations(x, thrust, p, allocation, effects, index)
    nu, omega = x[6:9], x[9:12]
    eta_dot = ca.vertcat(rotation(x[3], x[4], x[5]) @ nu, euler_rate_matrix(x[3], x[4]) @ omega)
    return ca.vertcat(eta_dot, nu_dot, omega_dot)


def body_accelerations(x, thrust, p, allocation: np.ndarray, effects=None, index=None, rot=None):
    """``(nu', Omega')`` of docs/spec.md section 2 with every effect (the arguments of
    :func:`equations_of_motion`); ``rot`` is the body-to-earth rotation, by default R of the
    Euler angles in ``x`` (effects see ``x`` either way)."""
    effects, index = _layout(effects, index)
    views = effect_views(effects, p, index)
    c = vehicle_coefficients(p, index, effects, views)
    delivered = delivered_thrust(thrust, effects, views)
    wrench = thrusters_wrench(delivered, allocation, views) + effect_wrench(x, delivered, effects, views)
    force, torque, nu_r = _loads(x, c, wrench, rot)
    nu, omega = x[6:9], x[9:12]
    # Rigid-body momentum moves with the ground velocity, added-mass momentum with the water.
    momentum = c.mass * nu + c.added_mass * nu_r
    nu_dot = (ca.cross(momentum, omega) + force) / (c.mass + c.added_mass)
    omega_dot = (ca.cross(c.inertia * omega, omega) + torque) / c.inertia
    return nu_dot, omega_dot


def quaternion_equations_of_motion(xq, thrust, p, allocation: np.ndarray, effects=None, index=None):
    """Symbolic derivative of the quaternion state ``x y z eta eps1 eps2 eps3 u v w p q r`` (13).

    The same equations as :func:`equations_of_motion` with the attitude a quaternion
    (:mod:`odin_ocp.model.attitude`), regular at every attitude (the Euler rates divide
    by cos(theta)). The rotation comes from the normalised quaternion; effects see
    the 12-state with the Euler angles of that rotation. The kinematics use ``q`` as it is,
    so that |q| is a first integral of the exact flow.
    """
    q = xq[3:7]
    rot = quat.rotation_from_quaternion(q / ca.norm_2(q))
    x = ca.vertcat(xq[0:3], quat.euler_from_rotation(rot), xq[7:13])
    nu_dot, omega_dot = body_accelerations(x, thrust, p, allocation, effects, index, rot)
    return ca.vertcat(rot @ xq[7:10], quat.quaternion_rate(q, xq[10:13]), nu_dot, omega_dot)


def to_quaternion_state(x):
    """The quaternion state (13) of a 12-state (symbolic)."""
    return ca.vertcat(x[0:3], quat.quaternion_from_euler(x[3], x[4], x[5]), x[6:12])


def from_quaternion_state(xq, reference):
    """The 12-state of a quaternion state, roll and yaw on the branch nearest ``reference``
    (the Euler angles (3,) the integration started from: they stay continuous, as Euler
    integration gave them; theta within [-90, 90] deg). Symbolic."""
    angles = quat.euler_from_quaternion(xq[3:7] / ca.norm_2(xq[3:7]))
    phi = quat.nearest_branch(angles[0], reference[0])
    psi = quat.nearest_branch(angles[2], reference[2])
    return ca.vertcat(xq[0:3], phi, angles[1], psi, xq[7:13])


def station_keeping_wrench(p, effects=None, index=None):
    """Body wrench (6) that holds the vehicle at rest over ground, level and at heading 0.

    It balances everything but the thrusters at that state: the net weight (with a
    ``buoyancy`` offset), the drag and Munk moment of a ``current`` flowing past the
    resting vehicle, a ``yaw_moment``, a ``trim``'s weight moment and any user wrench
    (taken at zero thrust). Symbolic in the parameter vector ``p`` (SX, MX or DM
    alike). Pure motions hold every other degree of freedom with it.
    """
    effects, index = _layout(effects, index)
    views = effect_views(effects, p, index)
    c = vehicle_coefficients(p, index, effects, views)
    rest = ca.DM.zeros(N_STATES)
    n_thrusters = len(next((e for e in effects if e.name == "thruster_gain")).parameters)
    extra = effect_wrench(rest, ca.DM.zeros(n_thrusters), effects, views)
    force, torque, _ = _loads(rest, c, extra)
    return -ca.vertcat(force, torque)


def vehicle_hold_wrench(vehicle: Vehicle) -> np.ndarray:
    """The numeric station-keeping wrench (6) of a vehicle at its parameter values, laid out
    by its own effects (its thruster count and user effects)."""
    effects = vehicle.effect_catalogue()
    index = {name: i for i, name in enumerate(vehicle.parameter_names)}
    return np.array(station_keeping_wrench(vehicle.parameter_vector(), effects, index)).ravel()


class OdinModel:
    """The symbolic model of one vehicle and its effects, built once and then frozen.

    Parameters
    ----------
    vehicle : Vehicle, optional
        Vehicle description (with any user effects it carries); the shipped ODIN when omitted.

    Attributes
    ----------
    vehicle : Vehicle
    effects : tuple of Effect
        Built-in effects (docs/spec.md section 6 order), then the vehicle's user effects.
    parameter_names : tuple of str
        The model's flat parameter vector: docs/spec.md section 10 names, then every
        effect's ``EFFECT.PARAM`` (built-ins first, in the order of
        :data:`odin_ocp.model.parameters.PARAMETERS`, then the user effects').
    index : dict
        Parameter name -> position in the vector.
    n_params : int
    n_thrusters : int
    rhs : casadi.Function
        ``rhs(x[12], thrust[n], p[n_params]) -> xdot[12]`` (thrust = commanded after delay and lag).
    lagged_rhs : casadi.Function
        ``lagged_rhs(x, command, start_thrust, s, p) -> xdot`` for an arc whose command
        is constant, ``s`` seconds into the arc, starting from ``start_thrust``.
    deliver : casadi.Function
        ``deliver(thrust[n], p) -> delivered[n]``: the thrust maps (gains, reverse gain, user maps).
    thruster_wrench : casadi.Function
        ``thruster_wrench(thrust[n], p) -> wrench[6]``: what the thrusters deliver on the body, the
        allocation of the delivered thrusts and the moment of thrusters mounted off their nominal
        height (``thruster_position``).
    hold : casadi.Function
        ``hold(p) -> wrench[6]`` (:func:`station_keeping_wrench` with this model's effects).
    p_nominal : numpy.ndarray
        Parameter vector of the vehicle as given (its effects included).
    key : tuple
        What the equations depend on besides ``p`` (thruster geometry and effect classes):
        models with equal keys share compiled functions.
    """

    state_names = STATE_NAMES

    def __init__(self, vehicle: Vehicle | None = None):
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.allocation = allocation_matrix(self.vehicle)
        self.n_thrusters = int(self.allocation.shape[1])
        self.effects: tuple[Effect, ...] = self.vehicle.effect_catalogue()
        self._table = parameter_table(self.effects)
        self.parameter_names = MODEL_PARAMETERS + tuple(self._table)
        self.index = {name: i for i, name in enumerate(self.parameter_names)}
        self.n_params = len(self.parameter_names)
        self.p_nominal = self.vehicle.parameter_vector()
        self.key = (np.asarray(self.allocation, float).tobytes(), tuple(type(e) for e in self.effects))

        x = ca.SX.sym("x", N_STATES)
        thrust = ca.SX.sym("thrust", self.n_thrusters)
        p = ca.SX.sym("p", self.n_params)
        xdot = self.xdot(x, thrust, p)
        self.rhs = ca.Function("odin_rhs", [x, thrust, p], [xdot], ["x", "thrust", "p"], ["xdot"])
        views = effect_views(self.effects, p, self.index)
        delivered = delivered_thrust(thrust, self.effects, views)
        self.deliver = ca.Function("odin_deliver", [thrust, p], [delivered], ["thrust", "p"], ["delivered"])
        self.hold = ca.Function("odin_hold", [p], [station_keeping_wrench(p, self.effects, self.index)],
                                ["p"], ["wrench"])
        self.thruster_wrench = ca.Function("odin_thruster_wrench", [thrust, p],
                                           [thrusters_wrench(delivered, self.allocation, views)],
                                           ["thrust", "p"], ["wrench"])

        command = ca.SX.sym("command", self.n_thrusters)
        start = ca.SX.sym("start_thrust", self.n_thrusters)
        s = ca.SX.sym("s")
        lagged = self.lag_response(command, start, s, p)
        self.lagged_rhs = ca.Function(
            "odin_lagged_rhs", [x, command, start, s, p], [self.xdot(x, lagged, p)],
            ["x", "command", "start_thrust", "s", "p"], ["xdot"])
        self._frozen = True

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError("OdinModel is frozen once built; build a new one from a Vehicle")
        super().__setattr__(name, value)

    # ------------------------------------------------------------ equations
    def xdot(self, x, thrust, p):
        """Symbolic state derivative with this model's effects (``thrust`` after delay and lag)."""
        return equations_of_motion(x, thrust, p, self.allocation, self.effects, self.index)

    def quaternion_xdot(self, xq, thrust, p):
        """Symbolic derivative of the quaternion state (13, :func:`quaternion_equations_of_motion`)."""
        return quaternion_equations_of_motion(xq, thrust, p, self.allocation, self.effects, self.index)

    def hold_wrench(self, p):
        """Station-keeping wrench (6), symbolic or numeric in ``p`` (see :func:`station_keeping_wrench`)."""
        return station_keeping_wrench(p, self.effects, self.index)

    def lag_time_constant(self, p):
        """``thruster_lag.tau`` of a parameter vector (symbolic or numeric)."""
        return p[self.index["thruster_lag.tau"]]

    def transport_delay(self, p):
        """``thruster_delay.d`` of a parameter vector (symbolic or numeric)."""
        return p[self.index["thruster_delay.d"]]

    def without_delay(self, p=None) -> np.ndarray:
        """A copy of the parameter vector ``p`` (default the model's) with ``thruster_delay.d`` = 0.

        A pure transport delay does not enter the right-hand side: the transcriptions design
        the thrust the thrusters receive, and the upload is advanced by the delay
        (:func:`odin_ocp.model.schedule.delay_compensated`).
        """
        neutral = np.array(self.p_nominal if p is None else p, float)
        neutral[self.index["thruster_delay.d"]] = 0.0
        return neutral

    def thrust_maps_neutral(self, p=None) -> bool:
        """Whether the built-in thrust maps of ``p`` (``thruster_gain``, ``reverse_gain``, ``thrust_scale``,
        ``thrust_dead_zone``, ``supply_sag``) are the identity."""
        p = np.asarray(self.p_nominal if p is None else p, float)
        names = [f"thruster_gain.g{i}" for i in range(1, self.n_thrusters + 1)] + ["reverse_gain.r", "thrust_scale.k"]
        return bool(all(p[self.index[n]] == 1.0 for n in names)
                    and all(p[self.index[n]] == 0.0 for n in ("thrust_dead_zone.d", "supply_sag.c")))

    def lag_response(self, command, start_thrust, s, p):
        """Thrust ``s`` s into a constant-command arc after the first-order lag (symbolic).

        With ``thruster_lag.tau`` below :data:`LAG_FLOOR` the command itself.
        """
        tau = self.lag_time_constant(p)
        lagged = command + (start_thrust - command) * ca.exp(-s / ca.fmax(tau, LAG_FLOOR))
        return ca.if_else(tau > LAG_FLOOR, lagged, command)

    @staticmethod
    def delivered(command, start_thrust, s, p):
        """:meth:`lag_response` for a vector laid out as the built-in one (an eight-thruster vehicle)."""
        from .parameters import INDEX

        tau = p[INDEX["thruster_lag.tau"]]
        lagged = command + (start_thrust - command) * ca.exp(-s / ca.fmax(tau, LAG_FLOOR))
        return ca.if_else(tau > LAG_FLOOR, lagged, command)

    # ------------------------------------------------------------ parameters
    def parameters(self, overrides=None) -> np.ndarray:
        """Parameter vector of this vehicle with named ``overrides`` applied."""
        return self.vehicle.parameter_vector(overrides)

    def effect(self, name: str) -> Effect:
        """The model's effect of that name (KeyError naming the known ones)."""
        for effect in self.effects:
            if effect.name == name:
                return effect
        raise KeyError(f"unknown effect {name!r} (known: {', '.join(self.effect_names)})")

    @property
    def effect_names(self) -> tuple[str, ...]:
        """Names of the model's effects: the built-ins, then the user effects."""
        return tuple(e.name for e in self.effects)

    def effect_parameter_names(self, effect: str) -> tuple[str, ...]:
        """Full names of one effect's parameters (``added_mass`` -> ``added_mass.factor.surge`` ...)."""
        return self.effect(effect).full_names

    def parameter_name(self, effect: str, param: str) -> str:
        """Full name of ``effect``'s parameter ``param``."""
        found = self.effect(effect)
        if param not in found.parameters:
            raise KeyError(f"effect {effect!r} has no parameter {param!r} (known: {', '.join(found.parameters)})")
        return found.full_name(param)

    def parameter_info(self, name: str):
        """``(effect, short name, Parameter)`` of a full effect parameter name."""
        try:
            return self._table[name]
        except KeyError:
            raise KeyError(f"{name!r} is not an effect parameter of this model") from None

    def neutral(self, name: str) -> float:
        """Neutral value of an effect parameter (full name)."""
        return float(self.parameter_info(name)[2].neutral)

    def bounds(self, name: str) -> tuple[float, float]:
        """(lower, upper) of an effect parameter (full name)."""
        parameter = self.parameter_info(name)[2]
        return float(parameter.lower), float(parameter.upper)

    def rest_attitude(self, thrust, p=None, state=None) -> np.ndarray:
        """Roll and pitch (rad) at which the vehicle rests with ``thrust`` delivered.

        The angular accelerations of roll and pitch vanish there, with no rotation and
        the velocity of ``state`` (12, default at rest); level unless something
        (a ``trim``, a user moment) tilts the vehicle against its restoring moment.
        """
        p = self.p_nominal if p is None else np.asarray(p, float)
        x = np.zeros(N_STATES) if state is None else np.asarray(state, float).copy()
        x[9:12] = 0.0
        thrust = np.asarray(thrust, float)
        angles = x[3:5].copy()
        for _ in range(50):
            x[3:5] = angles
            residual = self.evaluate(x, thrust, p)[9:11]
            if np.max(np.abs(residual)) < 1e-13:
                break
            jac = np.empty((2, 2))
            for j in range(2):
                probe = x.copy()
                probe[3 + j] += 1e-7
                jac[:, j] = (self.evaluate(probe, thrust, p)[9:11] - residual) / 1e-7
            try:
                step = np.linalg.solve(jac, -residual)
            except np.linalg.LinAlgError:
                break  # nothing rights roll or pitch (the CB at the CG): no rest attitude, keep the given one
            angles = angles + np.clip(step, -0.3, 0.3)
        return angles

    def evaluate(self, x, thrust, p=None) -> np.ndarray:
        """Numeric state derivative (for tests and checks)."""
        p = self.p_nominal if p is None else p
        return np.array(self.rhs(x, thrust, p)).ravel()


def lag_end_thrust(command: np.ndarray, start_thrust: np.ndarray, duration: float, tau: float) -> np.ndarray:
    """Delivered thrust at the end of a constant-command arc (numeric)."""
    if tau <= LAG_FLOOR:
        return np.asarray(command, float).copy()
    return command + (start_thrust - command) * np.exp(-duration / tau)


def drifting_velocity(attitude, current) -> np.ndarray:
    """Body velocity (u, v, w) of a vehicle at rest in the water: drifting with the current.

    A run starts in equilibrium (docs/spec.md section 6): ``R(phi, theta, psi)^T v_c`` for the
    earth-frame current ``v_c`` (the numeric twin of :func:`rotation_matrix`).
    """
    phi, theta, psi = attitude
    cph, sph, cth, sth, cps, sps = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    body_to_earth = np.array([[cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth],
                              [sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph],
                              [-sth, cth * sph, cth * cph]])
    return body_to_earth.T @ np.asarray(current, float)


def rk4_step(model: OdinModel, substeps: int = 1, lagged: bool = False, attitude: str = "euler") -> ca.Function:
    """A fixed-step RK4 integrator over one interval of length ``h``.

    Parameters
    ----------
    model : OdinModel
    substeps : int
        RK4 steps per interval.
    lagged : bool
        If True the function takes ``(x, command, start_thrust, s0, p, h)`` and applies
        the thruster lag; otherwise ``(x, thrust, p, h)``.
    attitude : {"euler", "quaternion"}
        The attitude the RK4 stages integrate. ``"euler"`` steps the 12-state with the
        Euler rates T(phi, theta) Omega, singular at pitch +-90 deg: the direct
        transcription's form (its attitude is bounded; its optima stay as they were).
        ``"quaternion"`` converts the start's Euler angles to a unit quaternion, takes the
        stages on the quaternion state (:func:`quaternion_equations_of_motion`),
        renormalises after every substep and returns Euler angles
        (:func:`from_quaternion_state`): valid at every attitude, for simulating runs.
        Both take and return the 12-state.

    Returns
    -------
    casadi.Function
        Maps the inputs to the state at the end of the interval.
    """
    if attitude not in ("euler", "quaternion"):
        raise ValueError(f"unknown attitude {attitude!r} (euler or quaternion)")
    x = ca.SX.sym("x", N_STATES)
    p = ca.SX.sym("p", model.n_params)
    h = ca.SX.sym("h")
    command = ca.SX.sym("command", model.n_thrusters)
    quaternion = attitude == "quaternion"
    if lagged:
        start = ca.SX.sym("start_thrust", model.n_thrusters)
        s0 = ca.SX.sym("s0")

        if quaternion:
            def f(xk, sk):
                return model.quaternion_xdot(xk, model.lag_response(command, start, sk, p), p)
        else:
            def f(xk, sk):
                return model.lagged_rhs(xk, command, start, sk, p)
    else:
        if quaternion:
            def f(xk, sk):
                return model.quaternion_xdot(xk, command, p)
        else:
            def f(xk, sk):
                return model.rhs(xk, command, p)
        s0 = 0
    step = h / substeps
    xk, sk = (to_quaternion_state(x) if quaternion else x), s0
    for _ in range(substeps):
        k1 = f(xk, sk)
        k2 = f(xk + step / 2 * k1, sk + step / 2)
        k3 = f(xk + step / 2 * k2, sk + step / 2)
        k4 = f(xk + step * k3, sk + step)
        xk = xk + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if quaternion:
            xk = ca.vertcat(xk[0:3], xk[3:7] / ca.norm_2(xk[3:7]), xk[7:13])
        sk = sk + step
    if quaternion:
        xk = from_quaternion_state(xk, x[3:6])
    suffix = "_quaternion" if quaternion else ""
    if lagged:
        return ca.Function(f"odin_rk4_lagged{suffix}", [x, command, start, s0, p, h], [xk],
                           ["x", "command", "start_thrust", "s0", "p", "h"], ["xf"])
    return ca.Function(f"odin_rk4{suffix}", [x, command, p, h], [xk], ["x", "thrust", "p", "h"], ["xf"])
