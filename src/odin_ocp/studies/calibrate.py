"""The inverse question: which parameter value makes the model match an observation.

Given a schedule (or a measured run) and an observed final value of one state
(e.g. ``x = 4 m`` at the end of the seed's surge experience), find the value of one
named parameter (e.g. ``drag.surge``) for which the accurate simulation ends there.

The final state is a smooth function of the parameter (:class:`ScheduleSensitivity`
gives it with CVODES forward sensitivities). A Newton step from the nominal value
places the bracket; :func:`scipy.optimize.brentq` then finds the root inside it, so
the answer never depends on Newton converging. The derivative at the root gives how
much the answer moves per unit of error in the observation.

Several parameters matched to as many (or more) observations are solved in the
least-squares sense with the same sensitivities as the Jacobian.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy import optimize

from ..model.dynamics import ANGLE_STATES, STATE_NAMES, OdinModel
from ..common.errors import OdinError
from ..model.schedule import Arc, Schedule
from .sensitivity import ScheduleSensitivity, check_parameter_names

#: Parameters that must stay positive (a factor or a physical coefficient).
_POSITIVE_PREFIXES = ("drag.", "mass", "added_mass.", "inertia.", "thruster_gain.")


@dataclass
class CalibrationResult:
    """Outcome of a calibration.

    Attributes
    ----------
    parameters : tuple of str
    values : numpy.ndarray
        Calibrated parameter values.
    nominal_values : numpy.ndarray
        The values before calibration.
    targets : dict
        State name -> observed value (SI, radians).
    achieved : dict
        State name -> simulated final value at the calibrated parameters.
    nominal_achieved : dict
        State name -> simulated final value at the nominal parameters.
    jacobian : numpy.ndarray, (n_targets, n_params)
        ``d target state / d parameter`` at the calibrated values.
    end_time : float
        Time the observation refers to, s.
    success : bool
    method : str
    evaluations : int
        Simulations run by the root finder.
    """

    parameters: tuple[str, ...]
    values: np.ndarray
    nominal_values: np.ndarray
    targets: dict[str, float]
    achieved: dict[str, float]
    nominal_achieved: dict[str, float]
    jacobian: np.ndarray
    end_time: float
    success: bool = True
    method: str = "brentq"
    evaluations: int = 0
    bracket: tuple[float, float] | None = None
    source: str = ""
    info: dict = field(default_factory=dict)

    @property
    def value(self) -> float:
        """The calibrated value (one parameter)."""
        return float(self.values[0])

    def observation_sensitivity(self) -> dict[str, float]:
        """Change of the answer per unit of observation error (one parameter, one target).

        ``d value / d observed = 1 / (d state / d parameter)``; in display units
        (per m, or per degree for angles).
        """
        if self.jacobian.shape != (1, 1):
            return {}
        name = next(iter(self.targets))
        slope = float(self.jacobian[0, 0])
        if name in _ANGLE_NAMES:
            slope = math.degrees(slope)  # per degree of observation
        return {name: 1.0 / slope if slope != 0 else math.inf}

    def to_dict(self) -> dict:
        """JSON-ready report (angles in degrees)."""
        def shown(mapping):
            return {k: (math.degrees(v) if k in _ANGLE_NAMES else v) for k, v in mapping.items()}

        jac = self.jacobian.copy()
        for i, name in enumerate(self.targets):
            if name in _ANGLE_NAMES:
                jac[i] = np.degrees(jac[i])
        return {
            "source": self.source,
            "parameters": {n: float(v) for n, v in zip(self.parameters, self.values)},
            "nominal": {n: float(v) for n, v in zip(self.parameters, self.nominal_values)},
            "targets": shown(self.targets),
            "achieved": shown(self.achieved),
            "nominal_achieved": shown(self.nominal_achieved),
            "end_time": self.end_time,
            "d_target_d_parameter": {t: {p: float(jac[i, j]) for j, p in enumerate(self.parameters)}
                                     for i, t in enumerate(self.targets)},
            "d_parameter_d_observation": self.observation_sensitivity(),
            "method": self.method,
            "evaluations": self.evaluations,
            "bracket": list(self.bracket) if self.bracket else None,
            "success": self.success,
        }


_ANGLE_NAMES = {STATE_NAMES[i] for i in ANGLE_STATES}


def _unit(name: str) -> str:
    """Display unit of a state (angles and rates in degrees)."""
    if name in ("p", "q", "r"):
        return "deg/s"
    return "deg" if name in _ANGLE_NAMES else "m" if name in ("x", "y", "z") else "m/s"


def truncate_schedule(schedule: Schedule, end_time: float) -> Schedule:
    """The first ``end_time`` seconds of a schedule (the last arc held if it is longer)."""
    if end_time <= 0:
        raise OdinError(f"observation time must be positive, got {end_time:g} s")
    arcs, t = [], 0.0
    for arc in schedule.arcs:
        if t >= end_time - 1e-12:
            break
        length = min(arc.duration, end_time - t)
        arcs.append(Arc(length, wrench=arc.wrench, thrusts=arc.thrusts))
        t += length
    if end_time - t > 1e-9:
        last = schedule.arcs[-1]
        arcs.append(Arc(end_time - t, wrench=last.wrench, thrusts=last.thrusts))
    return Schedule(tuple(arcs), name=schedule.name, description=schedule.description,
                    metadata=dict(schedule.metadata))


#: Parameters that cannot be negative (a delay; the final state is differentiable from d = 0 up).
_NONNEGATIVE_PREFIXES = ("thruster_delay.",)


def _default_domain(name: str) -> tuple[float, float]:
    if name.startswith(_POSITIVE_PREFIXES):
        return 1e-6, math.inf
    if name.startswith(_NONNEGATIVE_PREFIXES):
        return 0.0, math.inf
    return -math.inf, math.inf


def calibrate(model: OdinModel, schedule: Schedule, targets: Mapping[str, float],
              parameters: Sequence[str], x0: np.ndarray | None = None,
              end_time: float | None = None, bracket: tuple[float, float] | None = None,
              p: np.ndarray | None = None, xtol: float = 1e-12, rtol: float = 1e-10,
              atol: float = 1e-10, source: str = "") -> CalibrationResult:
    """Find the parameter value(s) for which the simulated final state hits ``targets``.

    Parameters
    ----------
    model : OdinModel
    schedule : Schedule
        The inputs that were applied.
    targets : mapping
        State name (``x``, ``psi``, ...) -> observed value at ``end_time`` (SI, radians).
    parameters : sequence of str
        Names of the parameters to adjust (docs/spec.md section 10).
    x0 : array (12,), optional
        Initial state; rest at the origin by default.
    end_time : float, optional
        Time of the observation; the end of the schedule by default.
    bracket : (float, float), optional
        Interval known to hold the answer (one parameter); found automatically otherwise.
    p : array, optional
        Base parameter vector; the model's by default.
    xtol : float
        Absolute tolerance on the parameter value.
    rtol, atol : float
        CVODES tolerances.
    source : str
        What the observation came from (for the report).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    OdinError
        Unknown names, an under-determined problem, or no value that matches.
    """
    parameters = check_parameter_names(parameters, model.index)
    if not targets:
        raise OdinError("calibration needs at least one target (e.g. --target x=4)")
    for name, value in targets.items():
        if name not in STATE_NAMES:
            raise OdinError(f"unknown target state '{name}' (known: {' '.join(STATE_NAMES)})")
        if not np.isfinite(value):
            raise OdinError(f"target {name} = {value!r} is not a finite number")
    if len(targets) < len(parameters):
        raise OdinError(f"{len(parameters)} parameters cannot be found from {len(targets)} target(s): "
                        f"give at least one target per parameter")
    if end_time is not None:
        if not np.isfinite(end_time) or end_time > schedule.total_duration * (1 + 1e-12) + 1e-9:
            raise OdinError(f"observation time {end_time:g} s is outside schedule '{schedule.name}' "
                            f"(0 to {schedule.total_duration:g} s): the model cannot extrapolate it")
        schedule = truncate_schedule(schedule, end_time)
    end = schedule.total_duration
    sens = ScheduleSensitivity(model, schedule, parameters, p=p, x0=x0, rtol=rtol, atol=atol)
    rows = [STATE_NAMES.index(n) for n in targets]
    wanted = np.array(list(targets.values()), float)
    nominal = sens.nominal_values()
    count = [0]

    def residual(values):
        count[0] += 1
        return sens.final_state(values)[rows] - wanted

    start = sens.evaluate(nominal)
    nominal_achieved = {k: float(v) for k, v in zip(targets, start.final_state[rows])}

    if len(parameters) == 1 and len(targets) == 1:
        lo_dom, hi_dom = _default_domain(parameters[0])
        slope = float(start.jacobian[rows[0], 0])
        name = next(iter(targets))
        scale = math.degrees(1.0) if name in _ANGLE_NAMES else 1.0
        if bracket is None and abs(slope) * max(abs(float(nominal[0])), 1.0) < 1e-9:
            raise OdinError(f"{name} does not depend on {parameters[0]} on this schedule "
                            f"(d{name}/d{parameters[0]} = {slope * scale:.2g} {_unit(name)} per unit): "
                            f"no value of it makes {name} = {wanted[0] * scale:g} {_unit(name)}; "
                            "calibrate a parameter that moves it")
        if bracket is None:
            try:
                bracket = _find_bracket(lambda v: float(residual([v])[0]), float(nominal[0]),
                                        float(start.final_state[rows[0]] - wanted[0]),
                                        float(start.jacobian[rows[0], 0]), lo_dom, hi_dom)
            except OdinError as exc:
                raise OdinError(f"no {parameters[0]} makes {name} reach {wanted[0] * scale:g} "
                                f"{_unit(name)} on this schedule (nominal {start.final_state[rows[0]] * scale:.6g}, "
                                f"d{name}/d{parameters[0]} = {start.jacobian[rows[0], 0] * scale:.3g}); "
                                f"{exc}") from None
        lo, hi = map(float, bracket)
        f_lo, f_hi = float(residual([lo])[0]), float(residual([hi])[0])
        if np.sign(f_lo) == np.sign(f_hi):
            raise OdinError(
                f"no {parameters[0]} in [{lo:g}, {hi:g}] makes {next(iter(targets))} reach the target "
                f"(final values {f_lo + wanted[0]:.6g} and {f_hi + wanted[0]:.6g})")
        root, info = optimize.brentq(lambda v: float(residual([v])[0]), lo, hi, xtol=xtol,
                                     rtol=4 * np.finfo(float).eps, full_output=True)
        values = np.array([root])
        success, method = bool(info.converged), "brentq"
        bracket = (lo, hi)
    else:
        lower = [_default_domain(n)[0] for n in parameters]
        upper = [_default_domain(n)[1] for n in parameters]

        def jac(values):
            return sens.evaluate(values).jacobian[rows]

        fit = optimize.least_squares(residual, np.clip(nominal, lower, upper), jac=jac,
                                     bounds=(lower, upper), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        values, success, method = fit.x, bool(fit.success), "least_squares"
        bracket = None
    final = sens.evaluate(values)
    achieved = {k: float(v) for k, v in zip(targets, final.final_state[rows])}
    if len(targets) == len(parameters) and np.max(np.abs(final.final_state[rows] - wanted)) > 1e-6:
        success = False
    return CalibrationResult(parameters, values, nominal, dict(targets), achieved, nominal_achieved,
                             final.jacobian[rows], end, success=success, method=method,
                             evaluations=count[0], bracket=bracket, source=source)


def _find_bracket(f, v0: float, f0: float, slope: float, lo_dom: float, hi_dom: float,
                  max_expansions: int = 40) -> tuple[float, float]:
    """An interval around the Newton guess where ``f`` changes sign."""
    if f0 == 0.0:
        return v0 - 1e-9 * max(1.0, abs(v0)), v0 + 1e-9 * max(1.0, abs(v0))
    guess = v0 - f0 / slope if slope != 0 and np.isfinite(slope) else v0
    guess = min(max(guess, lo_dom), hi_dom)
    width = 0.05 * max(abs(guess), abs(v0 - guess), 1e-3)
    lo, hi = max(guess - width, lo_dom), min(guess + width, hi_dom)
    f_lo, f_hi = f(lo), f(hi)
    for _ in range(max_expansions):
        if np.sign(f_lo) != np.sign(f_hi):
            return lo, hi
        width *= 2.0
        if abs(f_lo) < abs(f_hi):
            new = max(lo - width, lo_dom if math.isfinite(lo_dom) else lo - width)
            if new == lo:
                break
            lo, f_lo = new, f(new)
        else:
            new = min(hi + width, hi_dom if math.isfinite(hi_dom) else hi + width)
            if new == hi:
                break
            hi, f_hi = new, f(new)
    raise OdinError(f"could not bracket a value near {guess:.6g} that matches the target "
                    f"(searched [{lo:.6g}, {hi:.6g}])")


def run_observation(run, channels: Sequence[str], at: float | None = None) -> tuple[dict[str, float], float, np.ndarray]:
    """Observed final values of ``channels`` in a measured run.

    Parameters
    ----------
    run : odin_ocp.validation.runs.run_file.Run
    channels : sequence of str
        Measured pose channels to match (``x``, ``psi``...).
    at : float, optional
        Time since the run's start of the observation; by default the last time at
        which every channel has a sample.

    Returns
    -------
    targets : dict
        Channel -> measured value (SI, radians).
    end_time : float
        Time of the observation since the run's start, s.
    x0 : numpy.ndarray, (12,)
        Initial state: the first measured pose (zero where missing), at rest.
    """
    time = np.asarray(run.time, float) - float(run.time[0])
    for c in channels:
        if c not in run.measured:
            raise OdinError(f"run '{run.name}' has no measured channel '{c}' "
                            f"(it has {', '.join(run.channels) or 'none'})")
    finite = np.all([np.isfinite(run.measured[c]) for c in channels], axis=0)
    if not np.any(finite):
        raise OdinError(f"run '{run.name}': no sample where {', '.join(channels)} are all measured")
    if at is None:
        index = int(np.flatnonzero(finite)[-1])
        end_time = float(time[index])
        targets = {c: float(run.measured[c][index]) for c in channels}
    else:
        if not 0 < at <= time[-1] + 1e-9:
            raise OdinError(f"run '{run.name}': --at {at:g} s is outside the run (0 to {time[-1]:g} s)")
        end_time = float(at)
        targets = {}
        for c in channels:
            ok = np.isfinite(run.measured[c])
            targets[c] = float(np.interp(at, time[ok], run.measured[c][ok]))
    x0 = np.zeros(len(STATE_NAMES))
    for i, name in enumerate(STATE_NAMES[:6]):
        series = run.measured.get(name)
        if series is not None and np.any(np.isfinite(series)):
            x0[i] = float(series[np.flatnonzero(np.isfinite(series))[0]])
    return targets, end_time, x0


def calibration_figure(model: OdinModel, schedule: Schedule, result: CalibrationResult,
                       x0: np.ndarray | None = None):
    """The target states over time with the nominal and the calibrated parameters.

    The observation is marked at its time, so the figure shows what the calibration
    changed and where the two models part.
    """
    from ..common.plots import legend_location, plt
    from ..model.simulate import simulate

    schedule = truncate_schedule(schedule, result.end_time)
    calibrated = model.p_nominal.copy()
    for name, value in zip(result.parameters, result.values):
        calibrated[model.index[name]] = value
    dt = max(result.end_time / 2000.0, 1e-3)
    before = simulate(model, schedule, x0=x0, dt=dt)
    after = simulate(model, schedule, x0=x0, p=calibrated, dt=dt)
    names = list(result.targets)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.8 * len(names)), sharex=True, squeeze=False)
    values = ", ".join(f"{n} = {v:.6g}" for n, v in zip(result.parameters, result.values))
    for ax, name in zip(axes[:, 0], names):
        i = STATE_NAMES.index(name)
        scale = math.degrees(1.0) if name in _ANGLE_NAMES else 1.0
        ax.plot(before.time, before.states[:, i] * scale, ":", color="grey", label="nominal model")
        ax.plot(after.time, after.states[:, i] * scale, "-", label=f"calibrated ({values})")
        ax.plot([result.end_time], [result.targets[name] * scale], "k+", markersize=12, label="observation")
        ax.set_ylabel(f"{name} ({_unit(name)})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc=legend_location(ax))
    axes[-1, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(f"calibration of {', '.join(result.parameters)} on {result.source or schedule.name}")
    fig.tight_layout()
    return fig
