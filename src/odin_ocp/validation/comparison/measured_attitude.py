"""Translation driven by the measured attitude (docs/spec.md section 14).

Where a run's rotation cannot be simulated (torque commands that sit at a controller's
limit, a rotation the model lets run away) its translation can still be: the
translational equations of docs/spec.md section 2 with R(phi, theta, psi) and Omega
taken from the measured attitude instead of integrated.

- The attitude is interpolated linearly between its samples (heading unwrapped); the
  body rates are the run's own ``p q r`` where it measures them, else
  ``Omega = T(phi, theta)^-1 d(phi, theta, psi)/dt`` from the slope of the attitude over
  :data:`RATE_WINDOW` (:class:`AttitudeTrack`).
- Each RK4 step receives the attitude and rates at its start, middle and end
  (:class:`DrivenGrid`: 18 inputs beside the delayed commands of
  :class:`~odin_ocp.validation.comparison.simulation.StepGrid`); the step integrates
  position and body velocity only and sets the attitude and rates to the measured ones
  at its end (:func:`driven_step`). The thrusters' delay and lag are carried as in the
  free model, in the same compiled chunks with forward sensitivities
  (:func:`~odin_ocp.validation.comparison.simulation.march`): a run's angular states
  have no sensitivity, the angular channels are not compared.
- A run is driven so when its metadata says ``attitude_input: measured``
  (:func:`with_attitude`): segments and parts of it keep the mark, so that every fit,
  free run and comparison of it is driven alike.

The ``--attitude auto`` decision is :func:`odin_ocp.validation.comparison.attitude_choice.choose_attitude`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

import casadi as ca
import numpy as np

from ...common.errors import OdinError
from ...model.dynamics import LAG_FLOOR, N_STATES, OdinModel, body_accelerations
from ...model.effects import rotation
from ..runs.run_file import ANGLE_CHANNELS, RATE_CHANNELS, Run, unwrapped
from .stepping import StepGrid, model_cached

#: The ``--attitude`` choices.
ATTITUDE_MODES = ("measured", "simulated", "auto")
#: Run metadata key marking a run whose translation is driven by its measured attitude.
ATTITUDE_KEY = "attitude_input"
#: Half-width of the window whose least-squares slope gives the attitude's rate, s.
RATE_WINDOW = 0.15
#: Channels not compared when the attitude is an input.
ANGULAR_CHANNELS = ANGLE_CHANNELS + RATE_CHANNELS
TRANSLATIONAL_CHANNELS = ("x", "y", "z", "u", "v", "w")
#: Inputs per step: attitude and rates (6) at the step's start, middle and end.
N_ATTITUDE_INPUTS = 18


def drives_attitude(run: Run) -> bool:
    """Whether ``run``'s translation is driven by its measured attitude."""
    return run.metadata.get(ATTITUDE_KEY) == "measured"


def with_attitude(run: Run, mode: str) -> Run:
    """A copy of ``run`` marked to be simulated with its attitude ``mode`` ("measured" or "simulated").

    Raises
    ------
    OdinError
        ``measured`` for a run without the three attitude channels.
    """
    if mode not in ("measured", "simulated"):
        raise ValueError(f"attitude mode must be measured or simulated, not {mode!r}")
    metadata = dict(run.metadata)
    if mode == "measured":
        missing = [c for c in ANGLE_CHANNELS if c not in run.measured or not np.isfinite(run.measured[c]).any()]
        if missing:
            raise OdinError(f"run '{run.name}': --attitude measured needs the measured attitude, and the run has "
                            f"no {', '.join(missing)}")
        if not any(c in run.measured for c in TRANSLATIONAL_CHANNELS):
            raise OdinError(f"run '{run.name}': --attitude measured simulates the translation, and the run "
                            f"measures none of {', '.join(TRANSLATIONAL_CHANNELS)}")
        metadata[ATTITUDE_KEY] = "measured"
    else:
        metadata.pop(ATTITUDE_KEY, None)
    return replace(run, metadata=metadata)


# ---------------------------------------------------------------- the measured attitude
class AttitudeTrack:
    """A run's measured attitude and body rates at any time (SI, radians; time from the run's start).

    Parameters
    ----------
    run : Run
        With phi, theta and psi measured (each at its own samples; heading unwrapped).
    """

    def __init__(self, run: Run):
        time = np.asarray(run.time, float) - float(run.time[0])
        self._angles = []
        for channel in ANGLE_CHANNELS:
            values = unwrapped(np.asarray(run.measured[channel], float))
            finite = np.isfinite(values)
            if finite.sum() < 1:
                raise OdinError(f"run '{run.name}': no {channel} sample to drive the translation with")
            self._angles.append((time[finite], values[finite]))
        self._rates = []
        for k, channel in enumerate(RATE_CHANNELS):
            column = run.measured.get(channel)
            finite = np.isfinite(column) if column is not None else np.zeros(len(time), bool)
            self._rates.append((time[finite], np.asarray(column)[finite]) if finite.sum() >= 2 else None)
        self._slopes = [(t, _window_slopes(t, y, RATE_WINDOW)) for t, y in self._angles]

    def angles(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 3): phi, theta, psi interpolated linearly (held beyond the samples)."""
        return np.column_stack([np.interp(times, t, y) for t, y in self._angles])

    def rates(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 3): p, q, r, measured where the run has them, else from the attitude's slope."""
        angles = self.angles(times)
        euler_rates = np.column_stack([np.interp(times, t, s) for t, s in self._slopes])
        phi, theta = angles[:, 0], angles[:, 1]
        omega = np.column_stack([
            euler_rates[:, 0] - np.sin(theta) * euler_rates[:, 2],
            np.cos(phi) * euler_rates[:, 1] + np.sin(phi) * np.cos(theta) * euler_rates[:, 2],
            -np.sin(phi) * euler_rates[:, 1] + np.cos(phi) * np.cos(theta) * euler_rates[:, 2]])
        for k, measured in enumerate(self._rates):
            if measured is not None:
                omega[:, k] = np.interp(times, *measured)
        return omega

    def at(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 6): the attitude and the body rates."""
        times = np.asarray(times, float)
        return np.hstack([self.angles(times), self.rates(times)])


def _window_slopes(t: np.ndarray, y: np.ndarray, half_width: float) -> np.ndarray:
    """Least-squares slope of ``y`` over the samples within ``half_width`` of each one
    (at least its two neighbours); 0 for a single sample."""
    n = len(t)
    if n < 2:
        return np.zeros(n)
    lo = np.minimum(np.searchsorted(t, t - half_width, side="left"), np.maximum(np.arange(n) - 1, 0))
    hi = np.maximum(np.searchsorted(t, t + half_width, side="right"), np.minimum(np.arange(n) + 2, n))
    # Windowed sums by cumulative sums: sum t, y, t^2, t y over [lo, hi).
    tc = t - t[0]
    sums = [np.concatenate([[0.0], np.cumsum(a)]) for a in (np.ones(n), tc, y, tc * tc, tc * y)]
    s0, st, sy, stt, sty = [s[hi] - s[lo] for s in sums]
    denominator = s0 * stt - st * st
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (s0 * sty - st * sy) / denominator
    return np.where(np.abs(denominator) > 1e-15, slope, 0.0)


# ---------------------------------------------------------------- the grid and its step
@dataclass(frozen=True, eq=False)
class DrivenGrid(StepGrid):
    """A :class:`StepGrid` whose steps also receive the measured attitude.

    Attributes
    ----------
    attitude : numpy.ndarray, (m, 18)
        Per step: attitude and rates (phi theta psi p q r) at its start, middle and end.
    """

    attitude: np.ndarray = field(default_factory=lambda: np.zeros((0, N_ATTITUDE_INPUTS)))
    kind: ClassVar[str] = "driven"

    def step_inputs(self, delay: float = 0.0) -> np.ndarray:
        return np.hstack([super().step_inputs(delay), self.attitude])

    def pad_row(self) -> np.ndarray:
        """Attitude inputs of a padding step: the end of the run, held."""
        last = self.attitude[-1, 12:18] if len(self.attitude) else np.zeros(6)
        return np.tile(last, 3)

    @classmethod
    def step_function(cls, model: OdinModel, with_sensitivities: bool, block: int) -> ca.Function:
        return driven_sensitivity_step(model, block) if with_sensitivities else driven_plain_step(model)


def driven_grid(grid: StepGrid, track: AttitudeTrack) -> DrivenGrid:
    """``grid`` with the measured attitude of ``track`` at every step's start, middle and end."""
    starts = np.concatenate([[0.0], np.cumsum(grid.steps)[:-1]]) if len(grid.steps) else np.zeros(0)
    stages = [track.at(starts + fraction * grid.steps) for fraction in (0.0, 0.5, 1.0)]
    return DrivenGrid(steps=grid.steps, commands=grid.commands, sample_step=grid.sample_step,
                      attitude=np.ascontiguousarray(np.hstack(stages)))


#: The last runs' attitude inputs (:func:`run_driven_grid`): a comparison simulates one run many
#: times (the signature templates), and the attitude is the run's, whatever the model.
_RECENT: list = []
RECENT_RUNS = 4


def run_driven_grid(run: Run, grid: StepGrid) -> tuple[DrivenGrid, np.ndarray]:
    """:func:`driven_grid` of ``run``'s own attitude, and its attitude and rates at the start (6,).

    The grids of the last :data:`RECENT_RUNS` runs are kept (by identity of the run, and its grid's
    steps and commands; the delayed commands cached with them), so that simulating one run again
    costs the integration alone.
    """
    for k, (cached_run, driven, start) in enumerate(_RECENT):
        if cached_run is run and np.array_equal(driven.steps, grid.steps):
            if not np.array_equal(driven.commands, grid.commands):  # another model's thrusts: same attitude
                driven = DrivenGrid(steps=grid.steps, commands=grid.commands, sample_step=grid.sample_step,
                                    attitude=driven.attitude)
                _RECENT[k] = (run, driven, start)
            return driven, start
    track = AttitudeTrack(run)
    driven, start = driven_grid(grid, track), track.at(np.zeros(1))[0]
    _RECENT.insert(0, (run, driven, start))
    del _RECENT[RECENT_RUNS:]
    return driven, start


def driven_step(model: OdinModel, z, inputs, h, p):
    """One RK4 step of the augmented state ``z`` (state, delivered thrust) with the attitude given.

    ``inputs``: the delayed commands and offset of :meth:`StepGrid.step_inputs`, then the
    attitude and rates at the step's start, middle and end. Position and body velocity are
    integrated (docs/spec.md section 2 with R and Omega measured); the attitude and rates of the
    result are the measured ones at the step's end.
    """
    n = model.n_thrusters
    delivered = z[N_STATES:]
    c_a, c_b, base = inputs[:n], inputs[n:2 * n], inputs[2 * n]
    stage = [inputs[2 * n + 1 + 6 * k:2 * n + 7 + 6 * k] for k in range(3)]
    command = c_a + (model.transport_delay(p) - base) / ca.fmax(h, 1e-9) * (c_b - c_a)
    tau = model.lag_time_constant(p)

    def thrust_at(s):
        return model.lag_response(command, delivered, s, p)

    def f(position, nu, s, attitude):
        x = ca.vertcat(position, attitude[0:3], nu, attitude[3:6])
        nu_dot, _ = body_accelerations(x, thrust_at(s), p, model.allocation, model.effects, model.index)
        return rotation(attitude[0], attitude[1], attitude[2]) @ nu, nu_dot

    position, nu = z[0:3], z[6:9]
    k1 = f(position, nu, 0, stage[0])
    k2 = f(position + h / 2 * k1[0], nu + h / 2 * k1[1], h / 2, stage[1])
    k3 = f(position + h / 2 * k2[0], nu + h / 2 * k2[1], h / 2, stage[1])
    k4 = f(position + h * k3[0], nu + h * k3[1], h, stage[2])
    position = position + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    nu = nu + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    lagged = command + (delivered - command) * ca.exp(-h / ca.fmax(tau, LAG_FLOOR))
    d_next = ca.if_else(tau > LAG_FLOOR, lagged, command)
    return ca.vertcat(position, stage[2][0:3], nu, stage[2][3:6], d_next)


def _symbols(model: OdinModel):
    z = ca.SX.sym("z", N_STATES + model.n_thrusters)
    inputs = ca.SX.sym("inputs", 2 * model.n_thrusters + 1 + N_ATTITUDE_INPUTS)
    return z, inputs, ca.SX.sym("h"), ca.SX.sym("p", model.n_params)


@model_cached
def driven_plain_step(model: OdinModel) -> ca.Function:
    """``step(z[12 + n], inputs[2 n + 19], h, p) -> z_next`` (:func:`driven_step`)."""
    z, inputs, h, p = _symbols(model)
    return ca.Function("odin_driven_step", [z, inputs, h, p], [driven_step(model, z, inputs, h, p)])


@model_cached
def driven_sensitivity_step(model: OdinModel, block: int) -> ca.Function:
    """:func:`driven_step` with ``block`` forward sensitivities (the layout of
    :func:`~odin_ocp.validation.comparison.simulation.sensitivity_step`)."""
    z, inputs, h, p = _symbols(model)
    sens = ca.SX.sym("S", z.numel(), block)
    pdir = ca.SX.sym("pdir", model.n_params, block)
    z_next = driven_step(model, z, inputs, h, p)
    sens_next = ca.jtimes(z_next, ca.vertcat(z, p), ca.vertcat(sens, pdir))
    return ca.Function(f"odin_driven_sens{block}_step", [ca.vertcat(z, ca.vec(sens)), inputs, h, p, pdir],
                       [ca.vertcat(z_next, ca.vec(sens_next))], ["a", "command", "h", "p", "pdir"], ["a_next"])
