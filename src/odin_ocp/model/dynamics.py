"""CasADi symbolic ODIN dynamics (docs/spec.md section 2) with every effect of docs/spec.md section 6.

The right-hand side is a function of the state (12), the commanded thrusts (8) and
the flat parameter vector (:data:`odin_ocp.model.parameters.PARAMETERS`): every Table 1
value and every effect parameter is symbolic, so later stages can fit and
differentiate any of them. The nominal model is the vehicle with neutral effects.

Effects and how they enter:

- ``drag``: factors on both drag coefficients of each degree of freedom.
- ``current``: constant earth-frame water velocity; drag and added-mass terms see
  the velocity through the water ``nu - R^T v_c``, the kinematics the velocity over ground.
- ``thruster_gain``: delivered = gain * commanded thrust, per thruster.
- ``thruster_lag``: first-order lag of every thruster, applied to the command
  history by the simulators (see :meth:`OdinModel.delivered`).
- ``buoyancy``: extra net upward force (earth frame).
- ``yaw_moment``: constant body-frame yaw moment.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .parameters import DOFS, GRAVITY, INDEX, PARAMETERS, ROTATION, TRANSLATION
from .thrusters import allocation_matrix
from .vehicle import N_THRUSTERS, Vehicle, load_vehicle

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
N_STATES = len(STATE_NAMES)
ANGLE_STATES = (3, 4, 5, 9, 10, 11)
#: Lags below this (s) are treated as none: the delivered thrust is the command.
LAG_FLOOR = 1e-6


def rotation_matrix(phi, theta, psi):
    """Body-to-earth rotation R(phi, theta, psi), ZYX Euler angles (Fossen)."""
    cph, sph = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    cps, sps = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth),
        ca.horzcat(sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph),
        ca.horzcat(-sth, cth * sph, cth * cph),
    )


def euler_rate_matrix(phi, theta):
    """T(phi, theta): body rates (p, q, r) -> Euler-angle rates."""
    cph, sph = ca.cos(phi), ca.sin(phi)
    cth, tth = ca.cos(theta), ca.tan(theta)
    return ca.vertcat(
        ca.horzcat(1, sph * tth, cph * tth),
        ca.horzcat(0, cph, -sph),
        ca.horzcat(0, sph / cth, cph / cth),
    )


def _p(p, name):
    return p[INDEX[name]]


def equations_of_motion(x, thrust, p, allocation: np.ndarray):
    """Symbolic state derivative of docs/spec.md section 2 with all effects.

    Parameters
    ----------
    x : casadi.SX or MX, (12,)
        State ``x y z phi theta psi u v w p q r`` (SI, radians).
    thrust : (8,)
        Commanded thrusts after any lag, N (gains are applied here).
    p : (len(PARAMETERS),)
        Flat parameter vector.
    allocation : numpy.ndarray, (6, 8)
        Wrench = allocation @ delivered thrusts.
    """
    phi, theta, psi = x[3], x[4], x[5]
    nu, omega = x[6:9], x[9:12]
    rot = rotation_matrix(phi, theta, psi)

    mass = _p(p, "mass")
    added = ca.vertcat(*[_p(p, f"added_mass.{d}") for d in TRANSLATION])
    inertia = ca.vertcat(*[_p(p, f"inertia.{d}") + _p(p, f"added_inertia.{d}") for d in ROTATION])
    factor = ca.vertcat(*[_p(p, f"drag.{d}") for d in DOFS])
    d1 = ca.vertcat(*[_p(p, f"drag.linear.{d}") for d in DOFS]) * factor
    d2 = ca.vertcat(*[_p(p, f"drag.quadratic.{d}") for d in DOFS]) * factor

    current = ca.vertcat(_p(p, "current.cx"), _p(p, "current.cy"), _p(p, "current.cz"))
    nu_r = nu - rot.T @ current

    gains = ca.vertcat(*[_p(p, f"thruster_gain.g{i}") for i in range(1, N_THRUSTERS + 1)])
    wrench = ca.DM(allocation) @ (gains * thrust)
    force = wrench[0:3]
    torque = wrench[3:6] + ca.vertcat(0, 0, _p(p, "yaw_moment.n"))

    buoyancy = _p(p, "buoyancy_force")
    net_weight = mass * GRAVITY - buoyancy - _p(p, "buoyancy.delta")
    k_body = rot.T @ ca.vertcat(0, 0, 1)
    r_b = ca.vertcat(0, 0, _p(p, "cb_offset.z"))

    # Rigid-body momentum moves with the ground velocity, added-mass momentum with the water.
    momentum = mass * nu + added * nu_r
    m_total = mass + added
    nu_dot = (ca.cross(momentum, omega) - (d1[0:3] + d2[0:3] * ca.fabs(nu_r)) * nu_r
              + net_weight * k_body + force) / m_total
    j_omega = inertia * omega
    omega_dot = (ca.cross(j_omega, omega) + ca.cross(m_total * nu_r, nu_r)
                 - (d1[3:6] + d2[3:6] * ca.fabs(omega)) * omega
                 - ca.cross(r_b, buoyancy * k_body) + torque) / inertia
    eta_dot = ca.vertcat(rot @ nu, euler_rate_matrix(phi, theta) @ omega)
    return ca.vertcat(eta_dot, nu_dot, omega_dot)


def station_keeping_wrench(p):
    """Body wrench (6) that holds the vehicle at rest over ground, level and at heading 0.

    It balances the net weight (with a ``buoyancy`` offset), the drag and Munk moment of
    a ``current`` flowing past the resting vehicle, and a ``yaw_moment``. Symbolic in the
    parameter vector ``p`` (SX, MX or DM alike). Pure motions hold every other degree of
    freedom with it.
    """
    factor = ca.vertcat(*[_p(p, f"drag.{d}") for d in TRANSLATION])
    d1 = ca.vertcat(*[_p(p, f"drag.linear.{d}") for d in TRANSLATION]) * factor
    d2 = ca.vertcat(*[_p(p, f"drag.quadratic.{d}") for d in TRANSLATION]) * factor
    current = ca.vertcat(_p(p, "current.cx"), _p(p, "current.cy"), _p(p, "current.cz"))
    # At rest and level the water passes the vehicle at -current (body = earth frame).
    nu_r = -current
    m_total = _p(p, "mass") + ca.vertcat(*[_p(p, f"added_mass.{d}") for d in TRANSLATION])
    net_weight = _p(p, "mass") * GRAVITY - _p(p, "buoyancy_force") - _p(p, "buoyancy.delta")
    force = (d1 + d2 * ca.fabs(nu_r)) * nu_r - ca.vertcat(0, 0, net_weight)
    torque = -ca.cross(m_total * nu_r, nu_r) - ca.vertcat(0, 0, _p(p, "yaw_moment.n"))
    return ca.vertcat(force, torque)


class OdinModel:
    """The symbolic ODIN model of one vehicle, built once and then frozen.

    Parameters
    ----------
    vehicle : Vehicle, optional
        Vehicle description; the shipped ODIN when omitted.

    Attributes
    ----------
    vehicle : Vehicle
    rhs : casadi.Function
        ``rhs(x[12], thrust[8], p[np]) -> xdot[12]`` (thrust = commanded after lag).
    lagged_rhs : casadi.Function
        ``lagged_rhs(x, command, start_thrust, s, p) -> xdot`` for an arc whose command
        is constant, ``s`` seconds into the arc, starting from ``start_thrust``.
    p_nominal : numpy.ndarray
        Parameter vector of the vehicle as given (its effects included).
    """

    state_names = STATE_NAMES
    parameter_names = PARAMETERS

    def __init__(self, vehicle: Vehicle | None = None):
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.allocation = allocation_matrix(self.vehicle)
        self.p_nominal = self.vehicle.parameter_vector()
        self.n_params = len(PARAMETERS)

        x = ca.SX.sym("x", N_STATES)
        thrust = ca.SX.sym("thrust", N_THRUSTERS)
        p = ca.SX.sym("p", self.n_params)
        xdot = equations_of_motion(x, thrust, p, self.allocation)
        self.rhs = ca.Function("odin_rhs", [x, thrust, p], [xdot], ["x", "thrust", "p"], ["xdot"])

        command = ca.SX.sym("command", N_THRUSTERS)
        start = ca.SX.sym("start_thrust", N_THRUSTERS)
        s = ca.SX.sym("s")
        delivered = self.delivered(command, start, s, p)
        self.lagged_rhs = ca.Function(
            "odin_lagged_rhs", [x, command, start, s, p],
            [equations_of_motion(x, delivered, p, self.allocation)],
            ["x", "command", "start_thrust", "s", "p"], ["xdot"])
        self._frozen = True

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError("OdinModel is frozen once built; build a new one from a Vehicle")
        super().__setattr__(name, value)

    @staticmethod
    def delivered(command, start_thrust, s, p):
        """Thrust delivered ``s`` s into a constant-command arc (first-order lag).

        With ``thruster_lag.tau`` below :data:`LAG_FLOOR` the command itself.
        """
        tau = p[INDEX["thruster_lag.tau"]]
        safe_tau = ca.fmax(tau, LAG_FLOOR)
        lagged = command + (start_thrust - command) * ca.exp(-s / safe_tau)
        return ca.if_else(tau > LAG_FLOOR, lagged, command)

    def parameters(self, overrides=None) -> np.ndarray:
        """Parameter vector of this vehicle with named ``overrides`` applied."""
        return self.vehicle.parameter_vector(overrides)

    def evaluate(self, x, thrust, p=None) -> np.ndarray:
        """Numeric state derivative (for tests and checks)."""
        p = self.p_nominal if p is None else p
        return np.array(self.rhs(x, thrust, p)).ravel()


def lag_end_thrust(command: np.ndarray, start_thrust: np.ndarray, duration: float, tau: float) -> np.ndarray:
    """Delivered thrust at the end of a constant-command arc (numeric)."""
    if tau <= LAG_FLOOR:
        return np.asarray(command, float).copy()
    return command + (start_thrust - command) * np.exp(-duration / tau)


def rk4_step(model: OdinModel, substeps: int = 1, lagged: bool = False) -> ca.Function:
    """A fixed-step RK4 integrator over one interval of length ``h``.

    Parameters
    ----------
    model : OdinModel
    substeps : int
        RK4 steps per interval.
    lagged : bool
        If True the function takes ``(x, command, start_thrust, s0, p, h)`` and applies
        the thruster lag; otherwise ``(x, thrust, p, h)``.

    Returns
    -------
    casadi.Function
        Maps the inputs to the state at the end of the interval.
    """
    x = ca.SX.sym("x", N_STATES)
    p = ca.SX.sym("p", model.n_params)
    h = ca.SX.sym("h")
    command = ca.SX.sym("command", N_THRUSTERS)
    if lagged:
        start = ca.SX.sym("start_thrust", N_THRUSTERS)
        s0 = ca.SX.sym("s0")

        def f(xk, sk):
            return model.lagged_rhs(xk, command, start, sk, p)
    else:
        def f(xk, sk):
            return model.rhs(xk, command, p)
        s0 = 0
    step = h / substeps
    xk, sk = x, s0
    for _ in range(substeps):
        k1 = f(xk, sk)
        k2 = f(xk + step / 2 * k1, sk + step / 2)
        k3 = f(xk + step / 2 * k2, sk + step / 2)
        k4 = f(xk + step * k3, sk + step)
        xk = xk + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        sk = sk + step
    if lagged:
        return ca.Function("odin_rk4_lagged", [x, command, start, s0, p, h], [xk],
                           ["x", "command", "start_thrust", "s0", "p", "h"], ["xf"])
    return ca.Function("odin_rk4", [x, command, p, h], [xk], ["x", "thrust", "p", "h"], ["xf"])
