"""A run prepared for fitting, and its prediction with forward sensitivities.

:func:`prepare_run` turns a measured run into weighted residual targets on an
integration grid; :func:`predict` simulates it (fixed-step RK4, the thruster lag
carried in closed form: :mod:`odin_ocp.validation.comparison.simulation`) and propagates,
in the same pass, the sensitivities of the pose with respect to chosen parameter
and initial-pose directions (CasADi forward mode).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ...common.errors import IdentifiabilityError
from ...model.dynamics import N_STATES, OdinModel, drifting_velocity
from ...model.vehicle import Vehicle
from ..comparison.metrics import continuous, noise_levels
from ..comparison.measured_attitude import ANGULAR_CHANNELS, AttitudeTrack, drives_attitude, driven_grid
from ..comparison.readings import SensorReadings
from ..comparison.simulation import BLOCK, BLOCK_SIZES, StepGrid, integration_grid, march, model_cached
from ..comparison.stepping import on_nodes, thinned_nodes
from ..runs.run_file import MEASURED_CHANNELS, Run
from ..runs.sensors import SENSOR_NOISE, has_default_sensors

#: Longest integration step, s: sample intervals longer than this are split.
MAX_STEP = 0.1
#: Shortest integration step of a fit, s, for a log sampled more than three times as fast (a
#: 270-Hz log is fitted on a 50-Hz grid; :func:`~odin_ocp.validation.comparison.stepping.thinned_nodes`).
MIN_STEP = 0.02
#: Samples averaged for the initial-pose estimate.
_INITIAL_SAMPLES = 5
#: Seconds of the first samples of a measured velocity or rate averaged for its start.
INITIAL_RATE_WINDOW = 0.1


# ---------------------------------------------------------------- initial state
@model_cached
def _initial_function(model: OdinModel, block: int = BLOCK) -> ca.Function:
    """``init(pose0[6], command0[n], p, pdir[np x B], qdir[6 x B], velocity0[6], measured[6]) -> a0``.

    A run starts at rest in the water (the vehicle was holding station, so it drifts
    with any current): body velocity ``R^T v_c``, no rotation, thrusters already
    delivering the first command (docs/spec.md section 6); a body velocity or rate the
    run measures (``measured`` 1) starts at its measured value ``velocity0`` instead (a
    velocity less ``Omega x r`` of a DVL at ``sensor_offset.dvl``).
    The sensitivities start along the parameter directions ``pdir`` and the
    initial-pose directions ``qdir``.
    """
    from ...model.dynamics import rotation_matrix

    pose = ca.SX.sym("pose0", 6)
    command = ca.SX.sym("command0", model.n_thrusters)
    p = ca.SX.sym("p", model.n_params)
    pdir = ca.SX.sym("pdir", model.n_params, block)
    qdir = ca.SX.sym("qdir", 6, block)
    velocity = ca.SX.sym("velocity0", 6)
    measured = ca.SX.sym("measured", 6)
    current = ca.vertcat(*[p[model.index[f"current.c{a}"]] for a in "xyz"])
    nu0 = ca.vertcat(rotation_matrix(pose[3], pose[4], pose[5]).T @ current, ca.SX.zeros(3))
    start = measured * velocity + (1 - measured) * nu0
    # A DVL away from the CG reads nu + Omega x r: the state starts at what it read, less that.
    dvl = ca.vertcat(*[p[model.index[f"sensor_offset.dvl.{a}"]] for a in "xyz"])
    start = ca.vertcat(start[0:3] - measured[0:3] * ca.cross(start[3:6], dvl), start[3:6])
    z0 = ca.vertcat(pose, start, command)
    sens0 = ca.jacobian(z0, p) @ pdir + ca.jacobian(z0, pose) @ qdir
    return ca.Function("odin_sens_init", [pose, command, p, pdir, qdir, velocity, measured],
                       [z0, ca.densify(ca.vertcat(z0, ca.vec(sens0)))],
                       ["pose0", "command0", "p", "pdir", "qdir", "velocity0", "measured"], ["z0", "a0"])


@model_cached
def _initial_buffer(model: OdinModel, block: int):
    function = _initial_function(model, block)
    buffer, trigger = function.buffer()
    return function, buffer, trigger, np.zeros(function.size1_out(1))


def _initial_state(model: OdinModel, block: int, pose0, command0, p, pdir, qdir, velocity0,
                   measured) -> np.ndarray:
    """:func:`_initial_function`'s ``a0``, evaluated in place (no ``DM`` conversions)."""
    _, buffer, trigger, out = _initial_buffer(model, block)
    # Column-major CasADi matrices are the transposed C-order arrays.
    arrays = [np.ascontiguousarray(pose0, float), np.ascontiguousarray(command0, float),
              np.ascontiguousarray(p, float), np.ascontiguousarray(pdir.T), np.ascontiguousarray(qdir.T),
              np.ascontiguousarray(velocity0, float), np.ascontiguousarray(measured, float)]
    for i, array in enumerate(arrays):
        buffer.set_arg(i, memoryview(array))
    buffer.set_res(1, memoryview(out))
    trigger()
    return out.copy()


# ---------------------------------------------------------------- runs prepared for fitting
@dataclass
class PreparedRun:
    """A run on its integration grid, with the measurements as weighted residual targets.

    Attributes
    ----------
    run : Run
    channels : tuple of str
        Measured channels (:data:`~odin_ocp.validation.runs.run_file.MEASURED_CHANNELS`).
    grid : StepGrid
        Integration grid: every sample interval split into steps of at most :data:`MAX_STEP`.
    rows, cols : numpy.ndarray
        State row (0..11) and sample index of each finite measurement: every channel
        is compared at its own sample times.
    targets, sigma : numpy.ndarray
        Measured value and its noise, per finite measurement.
    initial_pose : numpy.ndarray, (6,)
        Initial pose estimated from the first samples (0 for unmeasured channels).
    initial_spread : numpy.ndarray, (6,)
        Standard error of that estimate (the channel's noise over the root of the
        samples averaged; 0 for unmeasured channels).
    """

    run: Run
    channels: tuple[str, ...]
    grid: StepGrid
    rows: np.ndarray
    cols: np.ndarray
    targets: np.ndarray
    sigma: np.ndarray
    initial_pose: np.ndarray
    first_command: np.ndarray
    initial_spread: np.ndarray
    initial_velocity: np.ndarray = field(default_factory=lambda: np.zeros(6))
    velocity_measured: np.ndarray = field(default_factory=lambda: np.zeros(6))
    #: Samples at a node of ``grid`` (None: every one; see :data:`MIN_STEP`).
    at_node: np.ndarray | None = None
    _between: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def n_residuals(self) -> int:
        return len(self.targets)

    def between_nodes(self, states: np.ndarray) -> np.ndarray:
        """``states`` (one row per sample, exact at the nodes, :func:`predict`) with the samples
        between two nodes interpolated linearly in time between them (a copy). The residuals
        need the nodes alone; a fit's predictions of every sample are made so once, at its end."""
        states = np.array(states, float)
        if self.at_node is None:
            return states
        if self._between is None:
            time = np.asarray(self.run.time, float)
            nodes, inside = np.flatnonzero(self.at_node), np.flatnonzero(~self.at_node)
            after = np.searchsorted(nodes, inside)  # a node both sides: the first and last samples are nodes
            before, following = nodes[after - 1], nodes[after]
            weight = (time[inside] - time[before]) / (time[following] - time[before])
            self._between = (inside, before, following, weight[:, None])
        inside, before, following, weight = self._between
        states[inside] = (1.0 - weight) * states[before] + weight * states[following]
        return states

    def difference(self, predicted: np.ndarray) -> np.ndarray:
        """predicted - measured at every finite measurement (SI, rad).

        An angle's targets are its unwrapped series (:func:`prepare_run`), on the turn
        the initial pose starts from: a model a full turn off is a full turn off.
        """
        return predicted - self.targets

    @property
    def sample_step(self) -> np.ndarray:
        """Integration-grid index of each sample."""
        return self.grid.sample_step


def prepare_run(run: Run, vehicle: Vehicle, noise: Mapping[str, float] | None = None,
                fitted: Sequence[str] | None = None, joined: bool = True) -> PreparedRun:
    """Turn a :class:`Run` into the arrays the fit needs.

    ``fitted`` (default: every channel of the run) are the channels compared; a pose
    channel not among them still gives the initial pose, then held (not a nuisance).
    ``joined``: a log faster than the fit grid on the nodes it needs (:data:`MIN_STEP`);
    False keeps every sample (a free run scored as ``compare`` scores it).

    Raises
    ------
    IdentifiabilityError
        If the run has fewer than two samples or no measured pose channel.
    """
    time = np.asarray(run.time, float) - float(run.time[0])
    if len(time) < 2:
        raise IdentifiabilityError(f"run '{run.name}': a fit needs at least two samples, got {len(time)}")
    channels = run.channels
    if not channels:
        raise IdentifiabilityError(f"run '{run.name}': no measured channel to fit")
    # Without applied thrusts, volts or pwm the plan is all there is (its minimum-norm thrusts).
    source = "applied" if run.has_applied else "wrench"
    if source == "wrench" and run.wrench is None:
        raise IdentifiabilityError(f"run '{run.name}': no input (thrusts, volts or wrench) to simulate")
    thrusts = np.asarray(run.inputs(vehicle, source), float)
    sigma_of = channel_noise(run, noise)

    rows, cols, targets, sigma = [], [], [], []
    # A segment of a multiple-shooting fit starts in motion: its start is read off a line.
    segment = "segment_of" in run.metadata
    initial, spread = np.zeros(6), np.zeros(6)
    velocity, velocity_measured = np.zeros(6), np.zeros(6)
    if fitted is not None:
        unknown = [c for c in fitted if c not in MEASURED_CHANNELS]
        if unknown:
            raise IdentifiabilityError(f"unknown channel(s) {', '.join(unknown)} to fit (known: "
                                       f"{', '.join(MEASURED_CHANNELS)})")
        compared = tuple(c for c in channels if c in fitted)
        if not compared:
            raise IdentifiabilityError(f"run '{run.name}' measures none of the channels {', '.join(fitted)} "
                                       f"to fit (it has {', '.join(channels)})")
    else:
        compared = channels
    driven = drives_attitude(run)
    if driven:
        # The attitude is an input (docs/spec.md section 14): the angular channels are not compared.
        compared = tuple(c for c in compared if c not in ANGULAR_CHANNELS)
        if not compared:
            raise IdentifiabilityError(f"run '{run.name}': with the measured attitude as input, no translational "
                                       f"channel is left to fit (it has {', '.join(channels)})")
    for channel in channels:
        row = MEASURED_CHANNELS.index(channel)
        # Angles unwrapped: a model a turn off is a turn off, and the first samples'
        # mean is the start, also at +-180 deg.
        values = continuous(run.measured[channel], channel)
        finite = np.flatnonzero(np.isfinite(values))
        if row < 6:
            first = finite[:_INITIAL_SAMPLES]
            initial[row] = _start_value(time[first], values[first], segment) if len(finite) else 0.0
            spread[row] = float(sigma_of[channel]) / np.sqrt(max(min(len(finite), _INITIAL_SAMPLES), 1))
        elif len(finite):
            window = finite[time[finite] <= time[finite[0]] + INITIAL_RATE_WINDOW]
            velocity[row - 6], velocity_measured[row - 6] = _start_value(time[window], values[window], segment), 1.0
        if channel not in compared:
            continue
        rows.append(np.full(len(finite), row))
        cols.append(finite)
        targets.append(values[finite])
        sigma.append(np.full(len(finite), float(sigma_of[channel])))
    sampled = [np.bincount(c, minlength=len(time)) > 0 for c in cols]
    grid = integration_grid(time, thrusts, MAX_STEP, thinned_nodes(time, thrusts, sampled, MIN_STEP) if joined else None)
    # A log faster than the grid is compared where the grid has a node: its other samples are
    # a filter's, as correlated as their neighbours, and the fit needs no state between nodes.
    at_node = on_nodes(grid, time)
    kept = [at_node[c] for c in cols]
    rows, cols, targets, sigma = ([a[k] for a, k in zip(arrays, kept)] for arrays in (rows, cols, targets, sigma))
    rows = np.concatenate(rows)
    if driven:
        track = AttitudeTrack(run)
        grid = driven_grid(grid, track)
        start = track.at(np.zeros(1))[0]
        initial[3:6], spread[3:6] = start[:3], 0.0
        velocity[3:6], velocity_measured[3:6] = start[3:], 1.0
    return PreparedRun(
        run=run, channels=compared, grid=grid, rows=rows,
        cols=np.concatenate(cols), targets=np.concatenate(targets), sigma=np.concatenate(sigma),
        initial_pose=initial, first_command=np.asarray(thrusts[0], float), initial_spread=spread,
        initial_velocity=velocity, velocity_measured=velocity_measured,
        at_node=None if at_node.all() else at_node)


def _start_value(time: np.ndarray, values: np.ndarray, in_motion: bool) -> float:
    """A channel's value at the run's start from its first samples.

    Their mean for a run that starts at rest (every whole run); for a segment that starts
    in motion, the least-squares line through them at t = 0 (a mean would lag by half the
    window: at 1 rad/s^2 and 0.1 s, 0.05 rad/s).
    """
    if not in_motion or len(values) < 3 or np.ptp(time) <= 0:
        return float(np.mean(values))
    slope, intercept = np.polyfit(time - time[0], values, 1)
    return float(intercept - slope * time[0])


def channel_noise(run: Run, noise: Mapping[str, float] | None = None) -> dict[str, float]:
    """Noise level (SI, rad) of each measured channel that weights its residuals.

    The pool's sensor model (:data:`~odin_ocp.validation.runs.sensors.SENSOR_NOISE`) for
    the pose of a run made with it (a synthetic run, or one that names no other
    source); every other channel (body rates, velocities, a real log's channels) from
    its own samples (:func:`~odin_ocp.validation.comparison.metrics.noise_levels`); ``noise``
    overrides both.
    """
    estimated = noise_levels(run)
    sigma_of = {c: estimated[c] for c in run.channels}
    if has_default_sensors(run):
        sigma_of.update({c: v for c, v in SENSOR_NOISE.items() if c in sigma_of})
    sigma_of.update({c: float(v) for c, v in (noise or {}).items() if c in sigma_of})
    return sigma_of


def predict(model: OdinModel, prepared: PreparedRun, p: np.ndarray, pose0: np.ndarray,
            directions: Sequence[tuple[str, int]] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Simulate one prepared run, with forward sensitivities along ``directions``.

    Parameters
    ----------
    directions : sequence of (kind, index)
        ``("p", i)``: derivative with respect to parameter vector entry ``i``;
        ``("pose", j)``: with respect to initial pose coordinate ``j``.

    Returns
    -------
    states : numpy.ndarray, (n_samples, 12)
        Predicted state at every sample (SI, radians); on a joined grid a sample between two
        nodes has the nearer node's (:meth:`PreparedRun.between_nodes` interpolates them).
    sens : numpy.ndarray, (n_residuals, len(directions))
        d prediction / d direction at every finite measurement (``prepared.rows``,
        ``prepared.cols``): only what the residuals need is kept, not the derivative
        of every state at every sample.
    """
    n = N_STATES
    readings = SensorReadings(model, p)
    if not directions:
        current = [p[model.index[f"current.c{a}"]] for a in "xyz"]
        nu0 = np.concatenate([drifting_velocity(pose0[3:6], current), np.zeros(3)])
        velocity = np.where(prepared.velocity_measured > 0, prepared.initial_velocity, nu0)
        if readings.dvl.any():  # a DVL off the centre reads omega x r_s too (np.cross costs 90 us a call)
            velocity[0:3] -= prepared.velocity_measured[0:3] * np.cross(velocity[3:6], readings.dvl)
        z0 = np.concatenate([pose0, velocity, prepared.first_command])
        out = march(model, prepared.grid, z0, p, rows=prepared.sample_step, columns=n)
        return readings.apply(out), np.zeros((prepared.n_residuals, 0))
    states = None
    sens = np.empty((prepared.n_residuals, len(directions)))
    n_aug = n + model.n_thrusters
    first = 0
    while first < len(directions):
        remaining = len(directions) - first
        width = next(b for b in BLOCK_SIZES if b >= min(remaining, BLOCK))
        block = directions[first:first + width]
        pdir, qdir = np.zeros((model.n_params, width)), np.zeros((6, width))
        for j, (kind, index) in enumerate(block):
            (pdir if kind == "p" else qdir)[index, j] = 1.0
        a0 = _initial_state(model, width, pose0, prepared.first_command, p, pdir, qdir,
                            prepared.initial_velocity, prepared.velocity_measured)
        # Only the sensitivity of each measured state at its own samples is kept (the
        # state-major layout of a: state, then B columns of n_aug entries).
        wanted = [n_aug + j * n_aug + row for j in range(len(block)) for row in range(n)]
        # CasADi matrices are column-major: pdir (np x B) is the C-order (B, np) array.
        out = march(model, prepared.grid, a0, p, np.ascontiguousarray(pdir.T), rows=prepared.sample_step,
                    columns=list(range(n)) + wanted)
        states = out[:, :n].copy()  # not a view that keeps the whole block alive in the memo
        at_samples = states[prepared.cols]
        for j, (kind, index) in enumerate(block):
            # Picked pairwise (sample, state entry): no copy of the whole block.
            column = out[prepared.cols, n + j * n + prepared.rows]
            sens[:, first + j] = readings.sensitivity(
                column, prepared.rows, at_samples, lambda k, j=j: out[prepared.cols, n + j * n + k],
                index if kind == "p" else None)
        first += len(block)
    return readings.apply(states), sens
