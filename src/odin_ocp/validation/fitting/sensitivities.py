"""A run prepared for fitting, and its prediction with forward sensitivities.

:func:`prepare_run` turns a measured run into weighted residual targets on an
integration grid; :func:`predict` simulates it (fixed-step RK4, the thruster lag
carried in closed form: :mod:`odin_ocp.validation.comparison.simulation`) and propagates,
in the same pass, the sensitivities of the pose with respect to chosen parameter
and initial-pose directions (CasADi forward mode).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ...common.errors import IdentifiabilityError
from ...model.dynamics import OdinModel, drifting_velocity
from ...model.vehicle import N_THRUSTERS, Vehicle
from ..comparison.simulation import (BLOCK, BLOCK_SIZES, N_AUG, StepGrid, integration_grid, march, model_cached)
from ..runs.run_file import POSE_CHANNELS, Run
from ..runs.sensors import SENSOR_NOISE

#: Longest integration step, s: sample intervals longer than this are split.
MAX_STEP = 0.1
#: Samples averaged for the initial-pose estimate.
_INITIAL_SAMPLES = 5


# ---------------------------------------------------------------- initial state
@model_cached
def _initial_function(model: OdinModel, block: int = BLOCK) -> ca.Function:
    """``init(pose0[6], command0[8], p, pdir[np x B], qdir[6 x B]) -> a0``.

    A run starts at rest in the water (the vehicle was holding station, so it drifts
    with any current): body velocity ``R^T v_c``, no rotation, thrusters already
    delivering the first command (docs/spec.md section 6). The sensitivities start along the
    parameter directions ``pdir`` and the initial-pose directions ``qdir``.
    """
    from ...model.dynamics import rotation_matrix

    pose = ca.SX.sym("pose0", 6)
    command = ca.SX.sym("command0", N_THRUSTERS)
    p = ca.SX.sym("p", model.n_params)
    pdir = ca.SX.sym("pdir", model.n_params, block)
    qdir = ca.SX.sym("qdir", 6, block)
    current = ca.vertcat(*[p[model.index[f"current.c{a}"]] for a in "xyz"])
    nu0 = rotation_matrix(pose[3], pose[4], pose[5]).T @ current
    z0 = ca.vertcat(pose, nu0, ca.SX.zeros(3), command)
    sens0 = ca.jacobian(z0, p) @ pdir + ca.jacobian(z0, pose) @ qdir
    return ca.Function("odin_sens_init", [pose, command, p, pdir, qdir], [z0, ca.densify(ca.vertcat(z0, ca.vec(sens0)))],
                       ["pose0", "command0", "p", "pdir", "qdir"], ["z0", "a0"])


@model_cached
def _initial_buffer(model: OdinModel, block: int):
    function = _initial_function(model, block)
    buffer, trigger = function.buffer()
    return function, buffer, trigger, np.zeros(function.size1_out(1))


def _initial_state(model: OdinModel, block: int, pose0, command0, p, pdir, qdir) -> np.ndarray:
    """:func:`_initial_function`'s ``a0``, evaluated in place (no ``DM`` conversions)."""
    _, buffer, trigger, out = _initial_buffer(model, block)
    # Column-major CasADi matrices are the transposed C-order arrays.
    arrays = [np.ascontiguousarray(pose0, float), np.ascontiguousarray(command0, float),
              np.ascontiguousarray(p, float), np.ascontiguousarray(pdir.T), np.ascontiguousarray(qdir.T)]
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
        Measured pose channels.
    grid : StepGrid
        Integration grid: every sample interval split into steps of at most :data:`MAX_STEP`.
    rows, cols : numpy.ndarray
        Pose row (0..5) and sample index of each finite measurement.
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

    @property
    def n_residuals(self) -> int:
        return len(self.targets)

    @property
    def sample_step(self) -> np.ndarray:
        """Integration-grid index of each sample."""
        return self.grid.sample_step


def prepare_run(run: Run, vehicle: Vehicle, noise: Mapping[str, float] | None = None) -> PreparedRun:
    """Turn a :class:`Run` into the arrays the fit needs.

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
        raise IdentifiabilityError(f"run '{run.name}': no measured pose channel to fit")
    # Without applied thrusts or volts the plan is all there is (its minimum-norm thrusts).
    source = "applied" if run.thrusts is not None or run.volts is not None else "wrench"
    if source == "wrench" and run.wrench is None:
        raise IdentifiabilityError(f"run '{run.name}': no input (thrusts, volts or wrench) to simulate")
    thrusts = np.asarray(run.inputs(vehicle, source), float)
    sigma_of = dict(SENSOR_NOISE)
    sigma_of.update(noise or {})


    rows, cols, targets, sigma = [], [], [], []
    initial, spread = np.zeros(6), np.zeros(6)
    for channel in channels:
        row = POSE_CHANNELS.index(channel)
        values = np.asarray(run.measured[channel], float).copy()
        finite = np.flatnonzero(np.isfinite(values))
        if channel == "psi" and len(finite) > 1:
            values[finite] = np.unwrap(values[finite])
        initial[row] = float(np.mean(values[finite[:_INITIAL_SAMPLES]])) if len(finite) else 0.0
        spread[row] = float(sigma_of[channel]) / np.sqrt(max(min(len(finite), _INITIAL_SAMPLES), 1))
        rows.append(np.full(len(finite), row))
        cols.append(finite)
        targets.append(values[finite])
        sigma.append(np.full(len(finite), float(sigma_of[channel])))
    return PreparedRun(
        run=run, channels=channels, grid=integration_grid(time, thrusts, MAX_STEP), rows=np.concatenate(rows), cols=np.concatenate(cols),
        targets=np.concatenate(targets), sigma=np.concatenate(sigma), initial_pose=initial,
        first_command=np.asarray(thrusts[0], float), initial_spread=spread)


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
    poses : numpy.ndarray, (n_samples, 6)
        Predicted pose at every sample (SI, radians).
    sens : numpy.ndarray, (n_samples, 6, len(directions))
        d pose / d direction.
    """
    if not directions:
        current = [p[model.index[f"current.c{a}"]] for a in "xyz"]
        z0 = np.concatenate([pose0, drifting_velocity(pose0[3:6], current), np.zeros(3), prepared.first_command])
        out = march(model, prepared.grid, z0, p)[prepared.sample_step, :6]
        return out, np.zeros((len(out), 6, 0))
    poses = None
    sens = np.empty((len(prepared.sample_step), 6, len(directions)))
    first = 0
    while first < len(directions):
        remaining = len(directions) - first
        width = next(b for b in BLOCK_SIZES if b >= min(remaining, BLOCK))
        block = directions[first:first + width]
        pdir, qdir = np.zeros((model.n_params, width)), np.zeros((6, width))
        for j, (kind, index) in enumerate(block):
            (pdir if kind == "p" else qdir)[index, j] = 1.0
        a0 = _initial_state(model, width, pose0, prepared.first_command, p, pdir, qdir)
        # CasADi matrices are column-major: pdir (np x B) is the C-order (B, np) array.
        out = march(model, prepared.grid, a0, p, np.ascontiguousarray(pdir.T))[prepared.sample_step]
        poses = out[:, :6]
        block_sens = out[:, N_AUG:].reshape(len(out), width, N_AUG)[:, :len(block), :6]
        sens[:, :, first:first + len(block)] = np.transpose(block_sens, (0, 2, 1))
        first += len(block)
    return poses, sens

