"""Forward sensitivities of a schedule's final state with respect to named parameters.

The schedule is integrated arc by arc with CVODES (restarted at every arc boundary,
as :func:`odin_ocp.model.simulate.simulate` does) inside one CasADi expression graph whose
inputs are the values of the chosen parameters (docs/spec.md section 10 names). Its Jacobian
is evaluated by CasADi with CVODES forward sensitivities, one direction per
parameter, so ``d final_state / d parameter`` comes at the accuracy of the
integrator rather than of a finite difference.

The thruster lag (``thruster_lag.tau``) is carried across arcs symbolically, so it
can be differentiated as well; a thruster delay (``thruster_delay.d``) splits the arcs
where each delayed command arrives, as the simulator does, and those boundaries move
with the delay, so it too can be differentiated.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Sequence

import casadi as ca
import numpy as np

from ..model.dynamics import ANGLE_STATES, N_STATES, STATE_NAMES, OdinModel
from ..common.errors import OdinError
from ..model.parameters import INDEX, PARAMETERS
from ..model.schedule import Schedule
from ..model.schedule import DelayPiece, delay_pieces

#: Drag coefficient names of docs/spec.md section 10 (the default set of a study).
DRAG_COEFFICIENTS: tuple[str, ...] = tuple(
    name for name in PARAMETERS if name.startswith(("drag.linear.", "drag.quadratic.")))
#: Per-DOF drag scale factors (effect ``drag``).
DRAG_FACTORS: tuple[str, ...] = tuple(f"drag.{d}" for d in ("surge", "sway", "heave", "roll", "pitch", "yaw"))


def check_parameter_names(names: Sequence[str], index=None) -> tuple[str, ...]:
    """Validate parameter names (against a model's ``index``, default the built-in vector's);
    raise :class:`OdinError` naming the unknown one."""
    names = tuple(names)
    for name in names:
        if name not in (INDEX if index is None else index):
            raise OdinError(f"unknown parameter '{name}' (names as in docs/spec.md section 10, "
                            f"e.g. drag.linear.surge, drag.surge, current.cx)")
    if len(set(names)) != len(names):
        raise OdinError(f"parameter named twice in {', '.join(names)}")
    return names


@lru_cache(maxsize=16)
def _arc_integrator(model: OdinModel, rtol: float, atol: float) -> ca.Function:
    """CVODES over one arc, time normalised to [0, 1].

    Parameters of the integrator: command (n_thrusters), start thrust (n_thrusters), arc duration, p.
    """
    x = ca.SX.sym("x", N_STATES)
    command = ca.SX.sym("command", model.n_thrusters)
    start = ca.SX.sym("start", model.n_thrusters)
    duration = ca.SX.sym("T")
    p = ca.SX.sym("p", model.n_params)
    tau = ca.SX.sym("tau_norm")
    ode = duration * model.lagged_rhs(x, command, start, duration * tau, p)
    dae = {"x": x, "p": ca.vertcat(command, start, duration, p), "t": tau, "ode": ode}
    # No line per rejected step on stderr (see odin_ocp.model.simulate); a failure raises.
    options = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000,
               "fsens_err_con": True, "disable_internal_warnings": True, "show_eval_warnings": False}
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
        Names of the parameters to vary (docs/spec.md section 10). The others keep ``p``.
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
        self.parameters = check_parameter_names(parameters, model.index)
        base = np.array(model.p_nominal if p is None else p, float)
        self.base = base
        indices = [model.index[n] for n in self.parameters]
        k = len(indices)
        select = np.zeros((model.n_params, k))
        select[indices, range(k)] = 1.0
        masked = base.copy()
        masked[indices] = 0.0

        self._select, self._masked = select, masked
        self._x0 = np.zeros(N_STATES) if x0 is None else np.asarray(x0, float)
        self._initial_thrust = initial_thrust
        self._rtol, self._atol = rtol, atol
        self._delay_position = self.parameters.index("thruster_delay.d") if "thruster_delay.d" in self.parameters \
            else None
        self._graphs: dict = {}
        self._function, self._value_only = self._graph(self.nominal_values())

    def _delay(self, values: np.ndarray) -> float:
        if self._delay_position is not None:
            return float(values[self._delay_position])
        return float(self.base[self.model.index["thruster_delay.d"]])

    def _graph(self, values: np.ndarray) -> tuple[ca.Function, ca.Function]:
        """The final state (and its Jacobian) as CasADi functions of the parameter values.

        With a thruster delay the schedule is integrated in the pieces the thrusters receive
        (:func:`odin_ocp.model.schedule.delay_pieces`), and a piece boundary where a delayed
        command arrives moves with ``thruster_delay.d``: the derivative in the delay is exact
        while no arrival crosses an arc end. One graph per arrangement of the pieces.
        """
        pieces = delay_pieces(self.schedule.durations, self._delay(values))
        if self._delay_position is not None and self._delay(values) <= 0:
            pieces = _pieces_at_no_delay(self.schedule.durations)
        key = tuple((q.command, q.start_moves, q.end_moves) for q in pieces)
        if key in self._graphs:
            return self._graphs[key]
        model = self.model
        symbols = ca.MX.sym("values", len(self.parameters))
        p_full = ca.DM(self._masked) + ca.DM(self._select) @ symbols
        delay = p_full[model.index["thruster_delay.d"]]
        nominal_delay = self._delay(values)
        integrator = _arc_integrator(model, self._rtol, self._atol)
        commands = self.schedule.thrusts(model.vehicle)
        x = ca.DM(self._x0)
        delivered = ca.DM(commands[0] if self._initial_thrust is None else np.asarray(self._initial_thrust, float))
        for piece in pieces:
            # Boundaries where a delayed command arrives sit at (arc end + delay).
            start = (piece.start - nominal_delay + delay) if piece.start_moves else piece.start
            end = (piece.end - nominal_delay + delay) if piece.end_moves else piece.end
            duration = end - start
            if not piece.start_moves and not piece.end_moves and piece.end - piece.start <= 0:
                continue
            command_dm = ca.DM(commands[piece.command])
            x = integrator(x0=x, p=ca.vertcat(command_dm, delivered, duration, p_full))["xf"]
            delivered = OdinModel.delivered(command_dm, delivered, duration, p_full)
        graphs = (ca.Function("final_state_sensitivity", [symbols], [x, ca.jacobian(x, symbols)],
                              ["values"], ["xf", "jac"]),
                  ca.Function("final_state", [symbols], [x], ["values"], ["xf"]))
        self._graphs[key] = graphs
        return graphs

    def nominal_values(self) -> np.ndarray:
        """Base values of the chosen parameters."""
        return np.array([self.base[self.model.index[n]] for n in self.parameters])

    def final_state(self, values: Sequence[float] | None = None) -> np.ndarray:
        """Final state at the given parameter values (no derivatives)."""
        values = self.nominal_values() if values is None else np.asarray(values, float)
        try:
            return np.array(self._graph(values)[1](values)).ravel()
        except RuntimeError as exc:
            raise OdinError(f"integration failed in schedule '{self.schedule.name}' at "
                            f"{dict(zip(self.parameters, values))}: {exc}") from None

    def evaluate(self, values: Sequence[float] | None = None) -> FinalStateSensitivity:
        """Final state and its Jacobian at the given parameter values."""
        values = self.nominal_values() if values is None else np.asarray(values, float)
        try:
            out = self._graph(values)[0](values)
        except RuntimeError as exc:
            raise OdinError(f"sensitivity integration failed in schedule '{self.schedule.name}' at "
                            f"{dict(zip(self.parameters, values))}: {exc}") from None
        final = np.array(out[0]).ravel()
        jac = np.array(out[1]).reshape(N_STATES, len(self.parameters))
        return FinalStateSensitivity(self.parameters, values.copy(), final, jac,
                                     success=bool(np.all(np.isfinite(jac))))


def _pieces_at_no_delay(durations: np.ndarray) -> list[DelayPiece]:
    """The pieces of a schedule at a delay of zero that is differentiated (from above):
    after each arc end but the last, an empty piece that still receives that arc's
    command and ends where the next command arrives (which moves with the delay)."""
    ends = np.cumsum(durations)
    pieces = []
    for k, end in enumerate(ends):
        start = float(ends[k - 1]) if k else 0.0
        pieces.append(DelayPiece(k, start, float(end), k > 0, False, True))
        if k < len(ends) - 1:
            pieces.append(DelayPiece(k, float(end), float(end), False, True, False))
    return pieces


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


# --------------------------------------------------------------------------- local study
#: Parameters of a local study when none are named: every drag coefficient and drag factor.
DEFAULT_LOCAL_PARAMETERS: tuple[str, ...] = DRAG_COEFFICIENTS + DRAG_FACTORS


@dataclass
class LocalSensitivity:
    """Derivatives of the optimal time and of the schedule's final state at the optimum.

    Attributes
    ----------
    problem : str
        Problem name.
    parameters : tuple of str
    values : numpy.ndarray
        Nominal parameter values.
    final_time : float
        Optimal final time T* of the direct solution, s.
    d_final_time : numpy.ndarray
        ``d T* / d p`` (s per unit of each parameter), from the NLP multipliers
        (envelope theorem: the derivative of the Lagrangian with respect to the
        parameter at the optimum; CasADi's ``lam_p`` is its negative).
    schedule_source : str
        What the final-state sensitivities were computed for (``switching`` or ``direct``).
    final_state : FinalStateSensitivity
        Final state of the nominal schedule and its Jacobian w.r.t. the parameters.
    target : numpy.ndarray (12,)
        Target final state (NaN where free).
    finite_difference : numpy.ndarray or None
        Central differences of re-solved problems (``check=True``).
    direct : object
        The nominal :class:`~odin_ocp.design.direct.solution.DirectResult`.
    schedule : Schedule
        The nominal schedule studied.
    schedule_final_time : float or None
        Optimal time of the switching-time schedule (None when the direct schedule is studied).
    schedule_d_final_time : numpy.ndarray or None
        Its ``d T / d p`` with the switching structure held (switch times and levels
        re-optimised), from the arc NLP's multipliers: exact where the direct NLP's
        derivative carries the O(1/N) error of a switch inside a grid interval.
    """

    problem: str
    parameters: tuple[str, ...]
    values: np.ndarray
    final_time: float
    d_final_time: np.ndarray
    schedule_source: str
    final_state: FinalStateSensitivity
    target: np.ndarray
    finite_difference: np.ndarray | None = None
    direct: object = None
    schedule: Schedule | None = None
    info: dict = field(default_factory=dict)
    schedule_final_time: float | None = None
    schedule_d_final_time: np.ndarray | None = None

    @property
    def elasticity(self) -> np.ndarray:
        """Relative sensitivity ``(p / T*) dT*/dp``: % change of T* per % change of p."""
        return self.values * self.d_final_time / self.final_time

    def order(self) -> np.ndarray:
        """Parameter indices, most influential (largest |elasticity|) first."""
        return np.argsort(-np.abs(self.elasticity), kind="stable")

    def d_position_miss(self) -> np.ndarray:
        """``|d (x, y, z)_final / d p|`` of the nominal schedule, m per unit."""
        return np.linalg.norm(self.final_state.jacobian[0:3], axis=0)

    def spec_report(self) -> dict:
        """The docs/spec.md section 10 report: ``{"final_time", "d_final_time"}``, plus
        ``"schedule": {"final_time", "d_final_time"}`` when a switching-time schedule was studied."""
        # + 0.0 turns the -0.0 of parameters that do not matter into 0.0.
        report = {"final_time": float(self.final_time),
                  "d_final_time": {n: float(v) + 0.0 for n, v in zip(self.parameters, self.d_final_time)}}
        if self.schedule_d_final_time is not None:
            report["schedule"] = {"final_time": float(self.schedule_final_time),
                                  "d_final_time": {n: float(v) + 0.0 for n, v in
                                                   zip(self.parameters, self.schedule_d_final_time)}}
        return report

    def to_dict(self) -> dict:
        """Full report: docs/spec.md section 10 keys plus elasticities and final-state derivatives."""
        out = self.spec_report()
        out["problem"] = self.problem
        out["values"] = {n: float(v) for n, v in zip(self.parameters, self.values)}
        out["elasticity"] = {n: float(v) for n, v in zip(self.parameters, self.elasticity)}
        out["order"] = [self.parameters[i] for i in self.order()]
        out["schedule"] = {**out.get("schedule", {}), "source": self.schedule_source, **self.final_state.to_dict(),
                           "d_position_miss": {n: float(v) for n, v in
                                               zip(self.parameters, self.d_position_miss())}}
        if self.finite_difference is not None:
            out["finite_difference"] = {n: float(v) for n, v in zip(self.parameters, self.finite_difference)}
        if self.info:
            out["notes"] = dict(self.info)
        return out

    def to_csv(self) -> str:
        """CSV sorted by influence: ``parameter,value,d_final_time,elasticity,d_position_miss``
        (and ``finite_difference`` when checked), full precision."""
        checked = self.finite_difference is not None
        rows = ["parameter,value,d_final_time,elasticity,d_position_miss" + (",finite_difference" if checked else "")]
        miss = self.d_position_miss()
        for i in self.order():
            values = [self.values[i], self.d_final_time[i], self.elasticity[i], miss[i]]
            if checked:
                values.append(self.finite_difference[i])
            rows.append(",".join([self.parameters[i], *(repr(float(v)) for v in values)]))
        return "\n".join(rows) + "\n"

    def table(self) -> str:
        """Plain-text table sorted by influence; with a thruster lag (which only the
        switching-time schedule models) also the schedule's ``dT/dp``."""
        lagged = "thruster_lag" in self.info and self.schedule_d_final_time is not None
        lines = [f"{'parameter':<24}{'value':>12}{'dT*/dp':>14}{'elasticity':>12}"
                 f"{'d|pos|/dp':>12}" + (f"{'FD dT*/dp':>14}" if self.finite_difference is not None else "")
                 + (f"{'schedule dT/dp':>16}" if lagged else "")]
        def shown(values):
            # Round-off (1e-20 and below) of parameters that play no role prints as 0.
            return np.where(np.abs(values) < 1e-12, 0.0, values)

        miss = shown(self.d_position_miss())
        d_final_time = shown(self.d_final_time)
        elasticity = shown(self.elasticity)
        for i in self.order():
            row = (f"{self.parameters[i]:<24}{self.values[i]:>12.6g}{d_final_time[i]:>14.6g}"
                   f"{elasticity[i]:>12.4f}{miss[i]:>12.4g}")
            if self.finite_difference is not None:
                row += f"{self.finite_difference[i]:>14.6g}"
            if lagged:
                row += f"{shown(self.schedule_d_final_time)[i]:>16.6g}"
            lines.append(row)
        return "\n".join(lines)


def nominal_schedule(transcription, direct_result, use_switching: bool = True):
    """The schedule whose final state is studied.

    The switching-time schedule (:func:`odin_ocp.design.switching.schedule.switching_schedule`) when the
    problem enables that stage and it succeeds; otherwise the direct solution's
    piecewise-constant controls.

    Returns
    -------
    (Schedule, str)
        The schedule and its source (``"switching"`` or ``"direct"``).
    """
    schedule, source, _ = nominal_stage(transcription, direct_result, use_switching)
    return schedule, source


def nominal_stage(transcription, direct_result, use_switching: bool = True):
    """As :func:`nominal_schedule`, plus the :class:`~odin_ocp.design.switching.schedule.SwitchingResult`
    (None when the direct schedule is used)."""
    problem = transcription.problem
    options = getattr(problem, "schedule", None)
    if use_switching and options is not None and getattr(options, "enabled", False) \
            and problem.objective == "time":
        try:
            from ..design.switching.schedule import switching_schedule

            stage = switching_schedule(transcription, direct_result)
        except Exception:  # noqa: BLE001 - the direct schedule is always a valid fallback
            stage = None
        if stage is not None and stage.success:
            return stage.schedule, "switching", stage
    return direct_result.schedule(), "direct", None


def local_sensitivity(problem, model: OdinModel | None = None, parameters: Sequence[str] | None = None,
                      transcription=None, use_switching: bool = True, check: bool = False,
                      check_step: float = 1e-4) -> LocalSensitivity:
    """Parametric sensitivity of the minimum time and of the schedule's final state.

    Parameters
    ----------
    problem : odin_ocp.design.problem.Problem
    model : OdinModel, optional
    parameters : sequence of str, optional
        Names to report; default :data:`DEFAULT_LOCAL_PARAMETERS`.
    transcription : DirectTranscription, optional
        A solver already built for ``problem`` (reused).
    use_switching : bool
        Study the switching-time schedule when that stage is available.
    check : bool
        Also re-solve at ``p (1 +- check_step)`` and report central differences.

    Raises
    ------
    SolverError
        If the nominal problem does not solve.
    """
    from ..design.direct.transcription import DirectTranscription
    from ..common.errors import SolverError

    if transcription is None:
        transcription = DirectTranscription(problem, model)
    model = transcription.model
    parameters = check_parameter_names(parameters or DEFAULT_LOCAL_PARAMETERS, model.index)
    result = transcription.solve()
    if not result.success:
        raise SolverError(f"problem '{problem.name}': the nominal solution failed its check "
                          f"(Ipopt {result.ipopt_status}, re-simulation miss {result.resim_final_error})")
    indices = [model.index[n] for n in parameters]
    values = result.p[indices].copy()
    d_final_time = np.asarray(result.time_sensitivity, float)[indices].copy()
    schedule, source, stage = nominal_stage(transcription, result, use_switching)
    x0 = np.where(np.isfinite(problem.initial), problem.initial, 0.0)
    # The direct grid is the thrust the thrusters receive and cannot be advanced for a delay
    # (its first interval is shorter), and its NLP does not model a lag: it is studied
    # without either, as its check ran.
    delay_neutral = source == "direct" and result.thruster_delay > 0
    lag_neutral = source == "direct" and result.thruster_lag > 0
    studied = result.p
    if delay_neutral or lag_neutral:
        from ..design.acceptance import history_neutral

        studied = history_neutral(model, result.p)
    final = ScheduleSensitivity(model, schedule, parameters, p=studied, x0=x0).evaluate()
    fd = None
    if check:
        fd = np.empty(len(parameters))
        for j, i in enumerate(indices):
            step = check_step * max(abs(result.p[i]), 1e-2)
            times = []
            for sign in (1.0, -1.0):
                p = result.p.copy()
                p[i] += sign * step
                times.append(transcription.solve(p=p, initial_guess=result, resimulate=False).final_time)
            fd[j] = (times[0] - times[1]) / (2 * step)
    study = LocalSensitivity(problem.name, parameters, values, float(result.final_time), d_final_time,
                             source, final, np.array(problem.final, float), fd, result, schedule)
    if delay_neutral:
        study.info["thruster_delay"] = "the direct schedule's final state is studied without the thruster delay"
    if stage is not None and stage.thruster_delay > 0 and stage.delivered_schedule.durations[0] <= \
            stage.thruster_delay + 1e-9:
        study.info["thruster_delay"] = ("the schedule's first arc is held at the thruster delay, which costs time: "
                                        "schedule.d_final_time has it; the direct optimum is the delay-free one")
    if lag_neutral:
        study.info["thruster_lag"] = ("the direct stage does not model the thruster lag: d_final_time is the "
                                      "lag-free optimum's and its schedule's final state is studied without the lag")
    elif stage is not None and float(model.lag_time_constant(result.p)) > 0:
        study.info["thruster_lag"] = ("the switching-time schedule models the thruster lag: schedule.d_final_time "
                                      "(thruster_lag.tau included) is its optimum's; d_final_time is the lag-free "
                                      "direct optimum's")
    if stage is not None and stage.time_sensitivity is not None:
        study.schedule_final_time = float(stage.final_time)
        study.schedule_d_final_time = np.asarray(stage.time_sensitivity, float)[indices].copy()
    return study


def tornado_figure(study: LocalSensitivity, relative_change: float = 0.1, top: int = 12):
    """Tornado chart: linearised change of T* (and of the final position) for +-10 % of each parameter."""
    from ..common.plots import plt

    shift_t = np.abs(relative_change * study.values * study.d_final_time)
    shift_x = np.abs(relative_change * study.values * study.d_position_miss())
    # Parameters that move neither T* nor the final position (round-off only) are left out.
    order = [i for i in study.order() if shift_t[i] > 1e-9 or shift_x[i] > 1e-9][:top]
    if not order:
        order = list(study.order()[:top])
    names = [study.parameters[i] for i in order][::-1]
    delta_t = (relative_change * study.values * study.d_final_time)[order][::-1]
    delta_x = (relative_change * study.values * study.d_position_miss())[order][::-1]
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.45 * len(names) + 1.6), sharey=True)
    y = np.arange(len(names))
    axes[0].barh(y, delta_t, color="tab:red", label=f"+{relative_change:.0%}")
    axes[0].barh(y, -delta_t, color="tab:blue", label=f"-{relative_change:.0%}")
    axes[0].axvline(0, color="k", lw=0.8)
    axes[0].set_yticks(y, names)
    axes[0].set_xlabel(f"change of T* (s); T* = {study.final_time:.4f} s")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].barh(y, delta_x, color="tab:gray")
    axes[1].set_xlabel("|change of final position| of the nominal schedule (m)")
    for ax in axes:
        ax.grid(alpha=0.3, axis="x")
    fig.suptitle(f"{study.problem}: sensitivity to {relative_change:.0%} parameter changes (linearised)")
    fig.tight_layout()
    return fig
