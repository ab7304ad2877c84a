"""Forward sensitivities of a schedule's final state with respect to named parameters.

The schedule is integrated arc by arc with CVODES (restarted at every arc boundary,
as :func:`odin_ocp.simulate.simulate` does) inside one CasADi expression graph whose
inputs are the values of the chosen parameters (SPEC section 10 names). Its Jacobian
is evaluated by CasADi with CVODES forward sensitivities, one direction per
parameter, so ``d final_state / d parameter`` comes at the accuracy of the
integrator rather than of a finite difference.

The thruster lag (``thruster_lag.tau``) is carried across arcs symbolically, so it
can be differentiated as well.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Sequence

import casadi as ca
import numpy as np

from .dynamics import ANGLE_STATES, N_STATES, STATE_NAMES, OdinModel
from .errors import OdinError
from .parameters import INDEX, PARAMETERS, parameter_index
from .schedule import Schedule
from .vehicle import N_THRUSTERS

#: Drag coefficient names of SPEC section 10 (the default set of a study).
DRAG_COEFFICIENTS: tuple[str, ...] = tuple(
    name for name in PARAMETERS if name.startswith(("drag.linear.", "drag.quadratic.")))
#: Per-DOF drag scale factors (effect ``drag``).
DRAG_FACTORS: tuple[str, ...] = tuple(f"drag.{d}" for d in ("surge", "sway", "heave", "roll", "pitch", "yaw"))


def check_parameter_names(names: Sequence[str]) -> tuple[str, ...]:
    """Validate parameter names; raise :class:`OdinError` naming the unknown one."""
    names = tuple(names)
    for name in names:
        if name not in INDEX:
            raise OdinError(f"unknown parameter '{name}' (names as in SPEC section 10, "
                            f"e.g. drag.linear.surge, drag.surge, current.cx)")
    if len(set(names)) != len(names):
        raise OdinError(f"parameter named twice in {', '.join(names)}")
    return names


@lru_cache(maxsize=16)
def _arc_integrator(model: OdinModel, rtol: float, atol: float) -> ca.Function:
    """CVODES over one arc, time normalised to [0, 1].

    Parameters of the integrator: command (8), start thrust (8), arc duration, p.
    """
    x = ca.SX.sym("x", N_STATES)
    command = ca.SX.sym("command", N_THRUSTERS)
    start = ca.SX.sym("start", N_THRUSTERS)
    duration = ca.SX.sym("T")
    p = ca.SX.sym("p", model.n_params)
    tau = ca.SX.sym("tau_norm")
    ode = duration * model.lagged_rhs(x, command, start, duration * tau, p)
    dae = {"x": x, "p": ca.vertcat(command, start, duration, p), "t": tau, "ode": ode}
    options = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000,
               "fsens_err_con": True}
    return ca.integrator("odin_arc_cvodes", "cvodes", dae, 0.0, 1.0, options)


@dataclass
class FinalStateSensitivity:
    """Final state of a schedule and its derivative with respect to named parameters.

    Attributes
    ----------
    parameters : tuple of str
        Parameter names (columns of ``jacobian``).
    values : numpy.ndarray
        Parameter values the derivative was taken at.
    final_state : numpy.ndarray, (12,)
        Final state (SI, radians).
    jacobian : numpy.ndarray, (12, k)
        ``d final_state[i] / d parameter[j]`` (SI, radians per unit of the parameter).
    """

    parameters: tuple[str, ...]
    values: np.ndarray
    final_state: np.ndarray
    jacobian: np.ndarray
    success: bool = True
    info: dict = field(default_factory=dict)

    def derivative(self, state: str, parameter: str) -> float:
        """``d state / d parameter`` (SI, radians)."""
        return float(self.jacobian[STATE_NAMES.index(state), self.parameters.index(parameter)])

    def column(self, parameter: str) -> dict[str, float]:
        """Derivative of every final state w.r.t. one parameter, angles in degrees."""
        values = self.jacobian[:, self.parameters.index(parameter)].copy()
        values[list(ANGLE_STATES)] = np.degrees(values[list(ANGLE_STATES)])
        return {name: float(v) for name, v in zip(STATE_NAMES, values)}

    def position_derivative(self, parameter: str) -> float:
        """Norm of ``d (x, y, z)_final / d parameter``, m per unit."""
        return float(np.linalg.norm(self.jacobian[0:3, self.parameters.index(parameter)]))

    def to_dict(self) -> dict:
        """JSON-ready form (angles and angle derivatives in degrees)."""
        final = self.final_state.copy()
        final[list(ANGLE_STATES)] = np.degrees(final[list(ANGLE_STATES)])
        return {"final_state": {n: float(v) for n, v in zip(STATE_NAMES, final)},
                "d_final_state": {name: self.column(name) for name in self.parameters}}


class ScheduleSensitivity:
    """Final state of one schedule as a differentiable function of named parameters.

    Built once per (model, schedule, parameter set); each evaluation runs CVODES with
    ``k`` forward-sensitivity directions.

    Parameters
    ----------
    model : OdinModel
    schedule : Schedule
    parameters : sequence of str
        Names of the parameters to vary (SPEC section 10). The others keep ``p``.
    p : array, optional
        Base parameter vector (default: the model's).
    x0 : array (12,), optional
        Initial state (rest at the origin by default).
    initial_thrust : array (8,), optional
        Thrust delivered at t = 0 with a lag; the first command by default.
    rtol, atol : float
        CVODES tolerances (states and sensitivities).
    """

    def __init__(self, model: OdinModel, schedule: Schedule, parameters: Sequence[str],
                 p: np.ndarray | None = None, x0: np.ndarray | None = None,
                 initial_thrust: np.ndarray | None = None, rtol: float = 1e-10, atol: float = 1e-10):
        self.model = model
        self.schedule = schedule
        self.parameters = check_parameter_names(parameters)
        base = np.array(model.p_nominal if p is None else p, float)
        self.base = base
        indices = [parameter_index(n) for n in self.parameters]
        k = len(indices)
        select = np.zeros((model.n_params, k))
        select[indices, range(k)] = 1.0
        masked = base.copy()
        masked[indices] = 0.0

        values = ca.MX.sym("values", k)
        p_full = ca.DM(masked) + ca.DM(select) @ values
        integrator = _arc_integrator(model, rtol, atol)
        commands = schedule.thrusts(model.vehicle)
        x = ca.DM(np.zeros(N_STATES) if x0 is None else np.asarray(x0, float))
        delivered = ca.DM(commands[0] if initial_thrust is None else np.asarray(initial_thrust, float))
        for command, duration in zip(commands, schedule.durations):
            if duration <= 0:
                continue
            command_dm = ca.DM(command)
            x = integrator(x0=x, p=ca.vertcat(command_dm, delivered, duration, p_full))["xf"]
            delivered = OdinModel.delivered(command_dm, delivered, duration, p_full)
        self._function = ca.Function("final_state_sensitivity", [values],
                                     [x, ca.jacobian(x, values)], ["values"], ["xf", "jac"])
        self._value_only = ca.Function("final_state", [values], [x], ["values"], ["xf"])

    def nominal_values(self) -> np.ndarray:
        """Base values of the chosen parameters."""
        return np.array([self.base[INDEX[n]] for n in self.parameters])

    def final_state(self, values: Sequence[float] | None = None) -> np.ndarray:
        """Final state at the given parameter values (no derivatives)."""
        values = self.nominal_values() if values is None else np.asarray(values, float)
        try:
            return np.array(self._value_only(values)).ravel()
        except RuntimeError as exc:
            raise OdinError(f"integration failed in schedule '{self.schedule.name}' at "
                            f"{dict(zip(self.parameters, values))}: {exc}") from None

    def evaluate(self, values: Sequence[float] | None = None) -> FinalStateSensitivity:
        """Final state and its Jacobian at the given parameter values."""
        values = self.nominal_values() if values is None else np.asarray(values, float)
        try:
            out = self._function(values)
        except RuntimeError as exc:
            raise OdinError(f"sensitivity integration failed in schedule '{self.schedule.name}' at "
                            f"{dict(zip(self.parameters, values))}: {exc}") from None
        final = np.array(out[0]).ravel()
        jac = np.array(out[1]).reshape(N_STATES, len(self.parameters))
        return FinalStateSensitivity(self.parameters, values.copy(), final, jac,
                                     success=bool(np.all(np.isfinite(jac))))


def final_state_sensitivity(model: OdinModel, schedule: Schedule, parameters: Sequence[str],
                            p: np.ndarray | None = None, x0: np.ndarray | None = None,
                            rtol: float = 1e-10, atol: float = 1e-10) -> FinalStateSensitivity:
    """Final state of ``schedule`` and its derivative w.r.t. ``parameters``.

    See :class:`ScheduleSensitivity`.
    """
    return ScheduleSensitivity(model, schedule, parameters, p=p, x0=x0, rtol=rtol, atol=atol).evaluate()


def one_dof_min_time(mass: float, linear: float, quadratic: float, limit: float,
                     distance: float) -> tuple[float, float]:
    """Exact minimum time of the 1-DOF rest-to-rest move (bang-bang, one switch).

    ``mass v' = u - linear v - quadratic v |v|``, ``|u| <= limit``, from rest at 0
    to rest at ``distance > 0``. The optimum accelerates at ``+limit`` up to a peak
    speed ``V`` and brakes at ``-limit`` down to rest; time and distance of each arc
    are integrals over the speed, and ``V`` is the root of ``distance(V) = d``.

    Returns
    -------
    (float, float)
        Minimum time and switching time, s.
    """
    from scipy import integrate, optimize

    def drive(v):
        return limit - linear * v - quadratic * v * v

    def brake(v):
        return limit + linear * v + quadratic * v * v

    terminal = (-linear + math.sqrt(linear ** 2 + 4 * quadratic * limit)) / (2 * quadratic) \
        if quadratic > 0 else limit / linear

    def quad(f, top):
        # Probes of the root finder near the terminal speed meet a near-singular
        # integrand; quad's warning there is harmless (the root lies far below).
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", integrate.IntegrationWarning)
            return integrate.quad(f, 0.0, top, epsabs=1e-14, epsrel=1e-13, limit=200)[0]

    def arcs(peak):
        t1 = quad(lambda v: mass / drive(v), peak)
        x1 = quad(lambda v: mass * v / drive(v), peak)
        t2 = quad(lambda v: mass / brake(v), peak)
        x2 = quad(lambda v: mass * v / brake(v), peak)
        return t1, x1, t2, x2

    def miss(peak):
        _, x1, _, x2 = arcs(peak)
        return x1 + x2 - distance

    peak = optimize.brentq(miss, 1e-12, terminal * (1 - 1e-12), xtol=1e-15, rtol=1e-15)
    t1, _, t2, _ = arcs(peak)
    return t1 + t2, t1
