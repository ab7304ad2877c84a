"""Simulators: an accurate CVODES one and a fast fixed-step RK4 one.

Both march a :class:`~odin_ocp.model.schedule.Schedule` arc by arc. The accurate
simulator restarts CVODES at every arc boundary (the right-hand side jumps there)
and reports the state on a uniform time grid, plus the final instant. Thruster
lag (``thruster_lag.tau``) is carried across arcs in closed form. A thruster delay
(``thruster_delay.d``) shifts every command change by d (before t = d the thrusters
deliver the first command): the arcs are split where a delayed change falls, so the
integration stays exact.

Both integrate the attitude as a unit quaternion (:mod:`odin_ocp.model.attitude`), valid
through pitch +-90 deg and any roll, and report ZYX Euler angles: theta within [-90, 90] deg,
phi and psi continuous from sample to sample (whole turns are not wrapped away, as Euler
integration gave them), jumping by 180 deg where the pitch passes +-90 deg.
"""

from __future__ import annotations

import io
import math
import threading
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import casadi as ca
import numpy as np

from ..common.compiled import compile_functions
from . import attitude
from .dynamics import ANGLE_STATES, N_STATES, STATE_NAMES, OdinModel, lag_end_thrust, rk4_step
from .effects import BUILTIN_NAMES as _BUILTIN
from ..common.checks import check_sample_count
from ..common.errors import OdinError, ScheduleError
from .schedule import Schedule, delayed_segments
from .thrusters import WRENCH_NAMES, thrust_names, thrusts_to_wrench

_TIME_TOL = 1e-9
#: The quaternion state CVODES integrates: x y z, q (4), u v w p q r.
N_QUATERNION = N_STATES + 1


@dataclass
class Trajectory:
    """A simulated trajectory.

    Attributes
    ----------
    time : numpy.ndarray, (n,)
        Sample times, s (uniform grid plus the final instant).
    states : numpy.ndarray, (n, 12)
        States in SI units and radians, order :data:`STATE_NAMES`.
    thrusts : numpy.ndarray, (n, n_thrusters)
        Commanded thrusts in force at each sample, N.
    wrench : numpy.ndarray, (n, 6)
        Body wrench of the commanded thrusts (no effects), N and N m.
    arc_times : numpy.ndarray
        Arc boundaries, s (starts, then the end).
    arc_end_states : numpy.ndarray, (n_arcs, 12)
        Exact state at the end of each arc.
    info : dict
        With a thruster delay, ``received_arc_end_states`` (n_arcs, 12): the exact state when
        the thrusters stop receiving each arc's command (``delay`` s after its end, or the
        end of the schedule).
    success : bool
        Whether every integration step succeeded.
    method : str
        ``"cvodes"`` or ``"rk4"``.
    """

    time: np.ndarray
    states: np.ndarray
    thrusts: np.ndarray
    wrench: np.ndarray
    arc_times: np.ndarray
    arc_end_states: np.ndarray
    success: bool = True
    method: str = "cvodes"
    name: str = "trajectory"
    info: dict = field(default_factory=dict)

    @property
    def final_state(self) -> np.ndarray:
        """The exact state at the end of the schedule (SI, radians)."""
        return self.arc_end_states[-1]

    def state(self, name: str) -> np.ndarray:
        """One state column by name (SI, radians)."""
        return self.states[:, STATE_NAMES.index(name)]

    def at(self, times: np.ndarray) -> np.ndarray:
        """States linearly interpolated at ``times`` (n, 12), see :func:`interpolate_states`."""
        return interpolate_states(times, self.time, self.states)

    def display_states(self) -> np.ndarray:
        """States with angles in degrees and rates in deg/s (for files and plots)."""
        shown = self.states.copy()
        shown[:, ANGLE_STATES] = np.degrees(shown[:, ANGLE_STATES])
        return shown

    def __getitem__(self, name: str) -> np.ndarray:
        """A column by name in docs/spec.md units (``t``; states in m, deg, m/s, deg/s; ``T1``..; ``F1``..)."""
        columns = self._columns()
        if name not in columns:
            raise KeyError(f"{name!r}: not a column of the trajectory (columns: {' '.join(columns)})")
        return columns[name]

    def _columns(self) -> dict[str, np.ndarray]:
        shown = self.display_states()
        columns = {"t": self.time, **{n: shown[:, k] for k, n in enumerate(STATE_NAMES)}}
        columns.update(zip(thrust_names(self.thrusts.shape[1]), self.thrusts.T))
        columns.update(zip(WRENCH_NAMES, self.wrench.T))
        return columns

    def to_pandas(self):
        """A pandas.DataFrame, one row per sample: ``t``, states (m, deg, m/s, deg/s), thrusts, wrench."""
        from ..common.series import data_frame

        return data_frame(self._columns())

    def to_dict(self) -> dict:
        """The columns of ``trajectory.csv`` (and the inputs) as lists, in docs/spec.md units."""
        return {"name": self.name, "method": self.method, "success": bool(self.success),
                "columns": {n: v.tolist() for n, v in self._columns().items()}}

    def summary(self) -> str:
        """What ``odin-ocp simulate`` prints: the schedule, its vehicle and the final state."""
        final = self.final_state.copy()
        final[list(ANGLE_STATES)] = np.degrees(final[list(ANGLE_STATES)])
        units = ["m"] * 3 + ["deg"] * 3 + ["m/s"] * 3 + ["deg/s"] * 3
        info = self.info
        head = (f"{info.get('schedule', self.name)}: {info.get('arcs', len(self.arc_times) - 1)} arcs, "
                f"{info.get('duration', self.time[-1]):g} s, vehicle {info.get('vehicle', '?')}")
        return head + "\nfinal state: " + ", ".join(f"{n} = {v:.4f} {u}"
                                                     for n, v, u in zip(STATE_NAMES, final, units))

    def plot(self, ax=None, states=("x", "y", "z")):
        """The figure (returned): the pose and wrench panels, or with ``ax`` the ``states`` on that axes."""
        from ..common.plots import Series, states_figure
        from ..common.plots import axes_of

        if ax is None:
            return states_figure([Series(self.name, self.time, self.states)], self.time, self.wrench,
                                 title=f"{self.info.get('schedule', self.name)} ({self.info.get('vehicle', '')})")
        fig, ax = axes_of(ax)
        for name in states:
            ax.plot(self.time, self[name], label=name)
        ax.set_xlabel("t (s)")
        ax.legend()
        return fig

    def save(self, directory, figures: bool = True) -> None:
        """Write ``trajectory.csv`` (and ``states.png``, ``xy.png`` when planar) into ``directory``."""
        from pathlib import Path

        from ..common.fileio import write_text

        directory = Path(directory)
        write_text(directory / "trajectory.csv", self.to_csv())
        if figures:
            from ..common.plots import Series, is_planar, save_figure, xy_figure

            save_figure(self.plot(), directory / "states.png")
            if is_planar(self.states):
                name = self.info.get("schedule", self.name)
                save_figure(xy_figure([Series(name, self.time, self.states)], title=name), directory / "xy.png")

    def to_csv(self, include_inputs: bool = False) -> str:
        """CSV text: ``t x y z phi theta psi u v w p q r`` (degrees), optionally inputs."""
        columns = ["t", *STATE_NAMES]
        data = [self.time[:, None], self.display_states()]
        if include_inputs:
            columns += [*thrust_names(self.thrusts.shape[1]), *WRENCH_NAMES]
            data += [self.thrusts, self.wrench]
        buffer = io.StringIO()
        buffer.write(",".join(columns) + "\n")
        np.savetxt(buffer, np.hstack(data), delimiter=",", fmt="%.10g")
        return buffer.getvalue()


def interpolate_states(times: np.ndarray, grid: np.ndarray, states: np.ndarray) -> np.ndarray:
    """States (len(times), 12) between the samples ``states`` (n, 12) at ``grid``.

    Linear in everything but the attitude, which is interpolated between the two
    samples' rotations (normalised linear blend of their quaternions, the shorter way
    round): exact at the samples, and right across a pitch of +-90 deg, where the Euler
    angles of neighbouring samples jump by 180 deg.
    """
    times = np.asarray(times, float)
    grid = np.asarray(grid, float)
    out = np.column_stack([np.interp(times, grid, states[:, i]) for i in range(N_STATES)])
    if len(grid) < 2:
        return out
    k = np.clip(np.searchsorted(grid, times, side="right") - 1, 0, len(grid) - 2)
    share = (times - grid[k]) / (grid[k + 1] - grid[k])
    between = (share > 0) & (share < 1)  # at a sample (or beyond the ends) the sample's angles stay
    k, share = k[between], share[between, None]
    q0 = attitude.quaternion_from_euler_np(states[k, 3:6])
    q1 = attitude.quaternion_from_euler_np(states[k + 1, 3:6])
    q1 = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0, -q1, q1)
    angles = attitude.euler_from_quaternion_np((1 - share) * q0 + share * q1)
    # Roll and yaw on the branch the linear interpolation takes (continuous samples stay so).
    angles[:, 0] = attitude.nearest_branch_np(angles[:, 0], out[between, 3])
    angles[:, 2] = attitude.nearest_branch_np(angles[:, 2], out[between, 5])
    out[between, 3:6] = angles
    return out


def _uniform_grid(total: float, dt: float) -> np.ndarray:
    n = int(math.floor(total / dt + _TIME_TOL))
    grid = np.arange(n + 1) * dt
    if total - grid[-1] > _TIME_TOL:
        grid = np.append(grid, total)
    return grid


@lru_cache(maxsize=32)
def _normalised_ode(model: OdinModel) -> ca.Function:
    """``ode(xq, [command, start, s0, T, p], tau) -> dxq/dtau`` on an arc mapped to tau in [0, 1].

    ``xq`` is the quaternion state (13, :func:`odin_ocp.model.dynamics.quaternion_equations_of_motion`).
    Compiled to C with its Jacobian (which CVODES asks for when it is built) and cached
    on disk: CVODES spends most of its time in this function, and compiled it runs
    about five times faster than in CasADi's virtual machine.
    """
    x = ca.SX.sym("x", N_QUATERNION)
    command = ca.SX.sym("command", model.n_thrusters)
    start = ca.SX.sym("start", model.n_thrusters)
    s0 = ca.SX.sym("s0")
    duration = ca.SX.sym("T")
    p = ca.SX.sym("p", model.n_params)
    tau = ca.SX.sym("tau_norm")
    ode = duration * model.quaternion_xdot(x, model.lag_response(command, start, s0 + duration * tau, p), p)
    function = ca.Function("odin_cvodes_quaternion_ode", [x, ca.vertcat(command, start, s0, duration, p), tau],
                           [ode], ["x", "p", "t"], ["ode"])
    return compile_functions([function, function.jacobian()], "odin_cvodes_quaternion_ode", flags=("-O2",))[0]


@lru_cache(maxsize=256)
def _cvodes_chunk(model: OdinModel, n_out: int, rtol: float, atol: float,
                  functional: bool = True) -> ca.Function:
    """CVODES over a normalised interval [0, 1] with ``n_out`` equal outputs.

    Time is normalised so that one integrator serves every arc length with the same
    number of uniform samples; cached, since a run has few distinct arc lengths.
    """
    ode = _normalised_ode(model)
    x = ca.MX.sym("x", N_QUATERNION)
    p = ca.MX.sym("p", ode.size1_in(1))
    tau = ca.MX.sym("tau_norm")
    dae = {"x": x, "p": p, "t": tau, "ode": ode(x, p, tau)}
    grid = np.linspace(0.0, 1.0, n_out + 1)[1:]
    # ODIN's dynamics are not stiff (slowest and fastest time constants ~5 s and ~0.2 s,
    # and a thruster lag enters in closed form): Adams-Moulton takes half the steps of
    # BDF at the same tolerance, and fixed-point corrector iterations need no Jacobian.
    # Newton iterations remain as the fallback for a stiff vehicle.
    # A failing step is reported once, by simulate() (the time, the state and the effect):
    # CVODES's and CasADi's own warnings would print one line per rejected step (a model
    # that is NaN in some states made 156,066 of them).
    options = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000,
               "linear_multistep_method": "adams",
               "nonlinear_solver_iteration": "functional" if functional else "newton",
               "disable_internal_warnings": True, "show_eval_warnings": False}
    return ca.integrator("odin_cvodes", "cvodes", dae, 0.0, grid, options)


@lru_cache(maxsize=32)
def _rk4_function(model: OdinModel) -> ca.Function:
    return rk4_step(model, substeps=1, lagged=True, attitude="quaternion")


Advance = Callable[[np.ndarray, np.ndarray, np.ndarray, float, float, int], np.ndarray]

_buffers = threading.local()


class _CvodesCall:
    """One CVODES chunk bound to NumPy arrays through ``Function.buffer``.

    Converting arguments to ``DM`` and the result back with ``.full()`` cost more
    than the integration itself on short arcs; the buffer reads and writes the
    arrays in place instead.
    """

    def __init__(self, chunk: ca.Function, n_out: int):
        self.chunk = chunk  # keeps the Function alive as long as its buffer
        self.x0 = np.zeros(N_QUATERNION)
        self.p = np.zeros(chunk.size1_in(2))
        self.out = np.zeros((n_out, N_QUATERNION))  # column-major 13 x n_out = C-order n_out x 13
        self.buffer, self.evaluate = chunk.buffer()
        self.buffer.set_arg(0, memoryview(self.x0))
        self.buffer.set_arg(2, memoryview(self.p))
        self.buffer.set_res(0, memoryview(self.out))

    def __call__(self, x, parameters):
        """States (n_out, 12) from the 12-state ``x``: in and out through the quaternion state."""
        self.x0[:3], self.x0[7:] = x[:3], x[6:]
        self.x0[3:7] = attitude.quaternion_from_euler_np(x[3:6])
        self.p[:] = parameters
        self.evaluate()
        if self.buffer.ret() != 0:
            raise RuntimeError("CVODES failed")
        return from_quaternion_states(self.out, x[3:6])


def from_quaternion_states(states: np.ndarray, start: np.ndarray) -> np.ndarray:
    """12-states (n, 12) of consecutive quaternion states (n, 13) after the Euler angles ``start``.

    Roll and yaw continue from ``start`` and from sample to sample (each on the branch
    nearest the one before); theta within [-90, 90] deg.
    """
    out = np.empty((len(states), N_STATES))
    out[:, :3], out[:, 6:] = states[:, :3], states[:, 7:]
    angles = attitude.euler_from_quaternion_np(states[:, 3:7])
    for j in (0, 2):
        # Samples are close in time: the unwrapped sequence from the start is the branch choice.
        angles[:, j] = np.unwrap(np.concatenate([[start[j]], angles[:, j]]))[1:]
    out[:, 3:6] = angles
    return out


def _cvodes_call(model: OdinModel, n_out: int, rtol: float, atol: float,
                 functional: bool = True) -> _CvodesCall:
    # Per thread, since a call writes into the arrays it owns.
    calls = getattr(_buffers, "calls", None)
    if calls is None:
        calls = _buffers.calls = {}
    chunk = _cvodes_chunk(model, n_out, rtol, atol, functional)
    key = (id(chunk), n_out)
    call = calls.get(key)
    if call is None or call.chunk is not chunk:
        if len(calls) >= 512:
            calls.clear()  # bounded, like the chunk cache: models come and go
        call = calls[key] = _CvodesCall(chunk, n_out)
    return call


def _cvodes_advance(model: OdinModel, p: np.ndarray, rtol: float, atol: float) -> Advance:
    n = model.n_thrusters
    parameters = np.concatenate([np.zeros(2 * n + 2), p])

    def advance(x, command, start, s0, length, n_out):
        parameters[:n] = command
        parameters[n:2 * n] = start
        parameters[2 * n:2 * n + 2] = s0, length
        try:
            return _cvodes_call(model, n_out, rtol, atol)(x, parameters)
        except RuntimeError:
            # A model that is not finite somewhere on the way fails whatever the iteration;
            # otherwise fixed-point iterations diverge on a stiff arc, Newton's do not.
            _raise_if_not_finite(model, p, x, command, start, s0, length)
            return _cvodes_call(model, n_out, rtol, atol, functional=False)(x, parameters)

    return advance


class NotFinite(Exception):
    """The right-hand side is not finite at ``state``, ``offset`` s into a piece that starts
    ``s0`` s into its arc (see :func:`_raise_if_not_finite`)."""

    def __init__(self, offset: float, state: np.ndarray, thrust: np.ndarray):
        super().__init__(f"not finite {offset:g} s into the piece")
        self.offset, self.state, self.thrust = offset, state, thrust


def _raise_if_not_finite(model: OdinModel, p, x, command, start, s0: float, length: float,
                         step: float = 0.01) -> None:
    """March the piece with RK4 and raise :class:`NotFinite` at the first state whose
    derivative is not finite (every RK4 stage is checked); return if there is none.

    Used only after an integrator failed, to say where and why: an effect that is NaN in
    some states (a square root of a negative depth, a division by a speed) fails every
    integrator there, and the state names the cause.
    """
    x = np.asarray(x, float)
    n = max(1, int(math.ceil(length / step)))
    h = length / n
    tau = float(model.lag_time_constant(p))
    rhs = model.lagged_rhs

    def derivative(state, offset):
        value = np.array(rhs(state, command, start, s0 + offset, p)).ravel()
        if not np.all(np.isfinite(value)) or not np.all(np.isfinite(state)):
            raise NotFinite(offset, state, lag_end_thrust(command, start, s0 + offset, tau))
        return value

    for k in range(n):
        t = k * h
        k1 = derivative(x, t)
        k2 = derivative(x + h / 2 * k1, t + h / 2)
        k3 = derivative(x + h / 2 * k2, t + h / 2)
        k4 = derivative(x + h * k3, t + h)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def not_finite_explanation(model: OdinModel, p, x, command, start, length: float, t0: float,
                           what: str) -> str | None:
    """Why a simulation from ``x`` at ``t0`` over ``length`` s under ``command`` (lagged from
    ``start``) failed, as one line naming the time, the state and the effect; None when the
    model stays finite there (the failure is something else).

    Parameters
    ----------
    what : str
        What was simulated, to begin the line (``"synthetic run of 'surge'"``).
    """
    try:
        _raise_if_not_finite(model, p, x, command, start, 0.0, length)
    except NotFinite as failure:
        return _not_finite_message(model, p, failure, t0 + failure.offset, what)
    return None


def _not_finite_message(model: OdinModel, p, failure: NotFinite, time: float, what: str) -> str:
    """One line: when and where the model stopped being finite, and which effect made it so."""
    state = failure.state
    shown = state.copy()
    shown[list(ANGLE_STATES)] = np.degrees(shown[list(ANGLE_STATES)])
    shown = np.round(shown, 6) + 0.0  # no 4e-16 m, no -0
    groups = ((0, 3, "m"), (3, 6, "deg"), (6, 9, "m/s"), (9, 12, "deg/s"))
    where = ", ".join(" ".join(f"{STATE_NAMES[i]} = {shown[i]:.4g}" for i in range(a, b)) + f" {unit}"
                      for a, b, unit in groups)
    culprits = _effects_not_finite(model, p, state, failure.thrust)
    cause = ("; ".join(culprits) if culprits
             else "no effect is, the equations of motion are (a state or parameter beyond what they take)")
    return (f"{what} stopped at t = {time:.6g} s: the model is not finite "
            f"(NaN or infinite) in state {where}; {cause}")


def _effects_not_finite(model: OdinModel, p, state: np.ndarray, thrust: np.ndarray) -> list[str]:
    """``"effect 'a' (FILE): wrench() gives nan"`` for each effect whose output is not finite there."""
    import inspect

    from .effects import Coefficients, effect_views, vehicle_coefficients

    x = ca.SX.sym("x", N_STATES)
    delivered = ca.SX.sym("thrust", model.n_thrusters)
    symbols = ca.SX.sym("p", model.n_params)
    views = effect_views(model.effects, symbols, model.index)
    found = []
    for effect in model.effects:
        outputs = {}
        if effect.has_hook("wrench"):
            outputs["wrench"] = effect.wrench(x, delivered, views[effect.name])
        if effect.has_hook("thrust"):
            outputs["thrust"] = effect.thrust(delivered, views[effect.name])
        if effect.has_hook("coefficients"):
            c = vehicle_coefficients(symbols, model.index, [effect], views)
            outputs["coefficients"] = ca.vertcat(*[ca.reshape(ca.SX(getattr(c, f)), -1, 1) for f in Coefficients.FIELDS])
        for hook, expression in outputs.items():
            value = np.array(ca.Function("probe", [x, delivered, symbols], [ca.SX(expression)])(state, thrust, p)).ravel()
            if not np.all(np.isfinite(value)):
                try:
                    origin = f" ({inspect.getsourcefile(type(effect))})" if effect.name not in _BUILTIN else ""
                except TypeError:
                    origin = ""
                found.append(f"effect '{effect.name}'{origin}: {hook}() gives {value[~np.isfinite(value)][0]} there")
    return found


def _rk4_advance(model: OdinModel, p: np.ndarray, max_step: float) -> Advance:
    step = _rk4_function(model)

    def advance(x, command, start, s0, length, n_out):
        h_out = length / n_out
        substeps = max(1, int(math.ceil(h_out / max_step - 1e-12)))
        h = h_out / substeps
        out = np.empty((n_out, N_STATES))
        xk, sk = np.asarray(x, float), s0
        for i in range(n_out):
            for _ in range(substeps):
                xk = np.array(step(xk, command, start, sk, p, h)).ravel()
                sk += h
            out[i] = xk
        return out

    return advance


def simulate(model: OdinModel, schedule: Schedule, x0: np.ndarray | None = None,
             p: np.ndarray | None = None, dt: float = 0.05, method: str = "cvodes",
             rtol: float = 1e-10, atol: float = 1e-10, rk4_step_size: float = 0.1,
             initial_thrust: np.ndarray | None = None) -> Trajectory:
    """Simulate a schedule.

    Parameters
    ----------
    model : OdinModel
    schedule : Schedule
    x0 : array (12,), optional
        Initial state (SI, radians); rest at the origin when omitted.
    p : array, optional
        Parameter vector; the model's own (its vehicle's effects included) when omitted.
    dt : float
        Output grid spacing, s.
    method : {"cvodes", "rk4"}
        Accurate variable-step Adams (CVODES) or fixed-step RK4.
    rtol, atol : float
        CVODES tolerances.
    rk4_step_size : float
        Largest RK4 step, s.
    initial_thrust : array (n_thrusters,), optional
        Thrust delivered at t = 0 (with a thruster lag); by default the first
        command, since a run starts in equilibrium (docs/spec.md section 6).

    Returns
    -------
    Trajectory
    """
    if not dt > 0 or not math.isfinite(dt):
        raise ScheduleError(f"the output step dt must be a positive number, got {dt!r}")
    if not schedule.total_duration > 0:
        raise ScheduleError(f"schedule '{schedule.name}' lasts 0 s: nothing to simulate")
    check_sample_count(schedule.total_duration / dt, f"simulating {schedule.total_duration:g} s at dt = {dt:g} s",
                       "use a larger dt or a shorter schedule")
    p = model.p_nominal if p is None else np.asarray(p, float)
    x = np.zeros(N_STATES) if x0 is None else np.asarray(x0, float).copy()
    if method == "cvodes":
        advance = _cvodes_advance(model, p, rtol, atol)
    elif method == "rk4":
        advance = _rk4_advance(model, p, rk4_step_size)
    else:
        raise ValueError(f"unknown simulation method {method!r} (cvodes or rk4)")

    commands = schedule.thrusts(model.vehicle)
    durations = schedule.durations
    tau = float(model.lag_time_constant(p))
    delivered = commands[0].copy() if initial_thrust is None else np.asarray(initial_thrust, float)
    total = float(durations.sum())
    grid = _uniform_grid(total, dt)

    states = np.empty((len(grid), N_STATES))
    states[0] = x
    filled = 1
    piece_ends = [(0.0, x)]
    delay = float(model.transport_delay(p))
    t_arc = 0.0
    try:
        for command, t_arc, t_end, _ in delayed_segments(commands, durations, delay):
            x_arc, delivered_arc = x.copy(), delivered.copy()
            # Uniform samples strictly inside (t_arc, t_end], the last one possibly at t_end.
            first = int(math.floor(t_arc / dt + _TIME_TOL)) + 1
            last = int(math.floor(t_end / dt + _TIME_TOL))
            t, s = t_arc, 0.0
            if last >= first:
                lead = first * dt - t_arc
                if lead < dt * (1 - 1e-9):
                    # The segment starts between two samples: step to the first one.
                    x = advance(x, command, delivered, s, lead, 1)[-1].copy()
                    states[filled] = x
                    filled += 1
                    s, t, first = lead, first * dt, first + 1
                n_out = last - first + 1
                if n_out > 0:
                    out = advance(x, command, delivered, s, n_out * dt, n_out)
                    states[filled:filled + n_out] = out
                    filled += n_out
                    x = out[-1].copy()
                    s, t = s + n_out * dt, last * dt
            if t_end - t > _TIME_TOL:
                x = advance(x, command, delivered, s, t_end - t, 1)[-1].copy()
            if not np.all(np.isfinite(x)):
                _raise_if_not_finite(model, p, x_arc, command, delivered_arc, 0.0, t_end - t_arc)
                raise OdinError(f"simulation of schedule '{schedule.name}' diverged (non-finite state)")
            piece_ends.append((t_end, x))
            delivered = lag_end_thrust(command, delivered, t_end - t_arc, tau)
    except NotFinite as failure:
        raise OdinError(_not_finite_message(model, p, failure, t_arc + failure.offset,
                                            f"simulation of schedule '{schedule.name}'")) from None
    except RuntimeError as exc:
        message = str(exc).splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise OdinError(f"integration failed in schedule '{schedule.name}': {message}") from None
    if filled < len(grid):
        states[filled:] = x  # the final instant, off the uniform grid

    held = schedule.command_at(model.vehicle, grid)
    arc_times = np.concatenate([[0.0], np.cumsum(durations)])
    info = {}
    if delay > _TIME_TOL:
        info["received_arc_end_states"] = _states_at(piece_ends, np.minimum(arc_times[1:] + delay, total))
    return Trajectory(time=grid, states=states, thrusts=held,
                      wrench=thrusts_to_wrench(model.vehicle, held), arc_times=arc_times,
                      arc_end_states=_states_at(piece_ends, arc_times[1:]), success=True, method=method,
                      name=schedule.name, info=info)


def _states_at(piece_ends, times: np.ndarray) -> np.ndarray:
    """Exact states (len(times), 12) at piece boundaries: every arc end, and with a delay every
    arrival of a delayed command change, is one (an empty arc ends where the one before does)."""
    ends = np.array([t for t, _ in piece_ends])
    last = np.searchsorted(ends, np.asarray(times, float) + _TIME_TOL, side="right") - 1
    return np.array([piece_ends[k][1] for k in last])
