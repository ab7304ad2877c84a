"""Simulating a run for the comparison: its free run with the accurate or the fast simulator.

:func:`simulate_run` simulates a run from its measured initial state on its own sample grid
(with the measured attitude as input where the run is driven by it,
:mod:`odin_ocp.validation.comparison.measured_attitude`). The engine, lagged fixed-step RK4 in
compiled chunks that the fits share, is :mod:`odin_ocp.validation.comparison.stepping`; its
names are re-exported here.
"""

from __future__ import annotations

import numpy as np

from ...model.dynamics import N_STATES, OdinModel
from ...model.simulate import simulate
from ...model.vehicle import Vehicle
from ..runs.run_file import Run
from .measured_attitude import drives_attitude, run_driven_grid
from .readings import SensorReadings
# The engine (re-exported: the fits and tests take it from here).
from .stepping import (BLOCK, BLOCK_SIZES, CHUNK, N_AUG, StepGrid, integration_grid, lagged_step,  # noqa: F401
                       march, model_cached, plain_step, sensitivity_step, simulate_samples)


#: Longest RK4 step of the fast simulation (``method="rk4"``), s.
RK4_MAX_STEP = 0.05
#: Shortest output step of the accurate simulation (``method="cvodes"``), s: runs sampled
#: faster are interpolated between outputs this far apart.
MIN_OUTPUT_STEP = 0.005


def model_grid(relative: np.ndarray, thrusts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The simulation grid of an unevenly sampled run, and the commands held on it.

    The grid's points are the instants the command changes and an even grid of
    :data:`RK4_MAX_STEP`: the step follows the model, not the log's row spacing (a
    dataflash log's rows come 62.5 us apart, and most of them carry no new command),
    and every command change falls on a grid point, at its own time.

    Parameters
    ----------
    relative : numpy.ndarray, (n,)
        Sample times from the run's start, s, increasing.
    thrusts : numpy.ndarray, (n, k)
        Command held from each sample on.

    Returns
    -------
    grid : numpy.ndarray, (m,)
        Increasing times from 0 to ``relative[-1]``.
    held : numpy.ndarray, (m, k)
        The command in force at each grid point.
    """
    thrusts = np.asarray(thrusts, float)
    changed = np.concatenate([[True], np.any(thrusts[1:] != thrusts[:-1], axis=1)])
    even = np.arange(int(np.floor(relative[-1] / RK4_MAX_STEP + 1e-9)) + 1) * RK4_MAX_STEP
    grid = np.union1d(np.concatenate([even, relative[changed], relative[-1:]]), [])
    # A point closer than a microsecond to the next one is the same instant (even grid and a change).
    grid = grid[np.concatenate([np.diff(grid) > 1e-6, [True]])]
    grid[-1] = relative[-1]
    held = thrusts[np.clip(np.searchsorted(relative, grid + 1e-12, side="right") - 1, 0, len(relative) - 1)]
    return grid, held


# ------------------------------------------------------------------ simulation
def simulate_run(run: Run, vehicle: Vehicle, source: str = "applied", x0: np.ndarray | None = None,
                 p: np.ndarray | None = None, model: OdinModel | None = None,
                 method: str = "cvodes") -> np.ndarray:
    """Simulate the model with one of the run's inputs, sampled at the run's times.

    Parameters
    ----------
    run : Run
    vehicle : Vehicle
    source : {"applied", "thrusts", "volts", "wrench"}
        Input family (see :meth:`Run.schedule`): ``applied`` is the
        post-theoretical input, ``wrench`` the pre-theoretical one.
    x0 : array (12,), optional
        Initial state; rest at the origin when omitted.
    p : array, optional
        Parameter vector (default: the vehicle's own).
    model : OdinModel, optional
        Reused when given (building one costs ~0.1 s).
    method : {"cvodes", "rk4"}
        ``rk4``: fixed-step RK4 (steps of at most :data:`RK4_MAX_STEP`) on the
        run's sample grid in compiled code (:mod:`odin_ocp.validation.comparison.simulation`), some
        100x faster than CVODES and accurate to well below sensor noise for ODIN; an
        unevenly sampled run is simulated on the grid of :func:`model_grid` (its command
        changes and steps of :data:`RK4_MAX_STEP`) and interpolated at its samples.

        A run driven by its measured attitude
        (:mod:`~odin_ocp.validation.comparison.measured_attitude`) is always simulated so.

    Returns
    -------
    numpy.ndarray, (n, 12)
        States at ``run.time`` (SI, radians), as the sensors read them (depth and body
        velocity at their ``sensor_offset``: :mod:`~odin_ocp.validation.comparison.readings`).
    """
    model = model if model is not None else OdinModel(vehicle)
    readings = SensorReadings(model, model.p_nominal if p is None else np.asarray(p, float))
    if drives_attitude(run):
        return readings.apply(_simulate_driven(run, vehicle, source, x0, p, model))
    return readings.apply(_simulate_free(run, vehicle, source, x0, p, model, method))


def _simulate_driven(run: Run, vehicle: Vehicle, source: str, x0, p, model: OdinModel) -> np.ndarray:
    """:func:`simulate_run` of a run driven by its measured attitude: RK4 on the run's own sample
    grid (steps of at most :data:`RK4_MAX_STEP`), the attitude and rates from the run."""
    relative = run.time - run.time[0]
    thrusts = run.inputs(vehicle, source)
    p = model.p_nominal if p is None else np.asarray(p, float)
    grid, start = run_driven_grid(run, integration_grid(relative, thrusts, RK4_MAX_STEP))
    x0 = np.zeros(N_STATES) if x0 is None else np.array(x0, float)
    x0[3:6], x0[9:12] = start[:3], start[3:]
    z0 = np.concatenate([x0, np.asarray(thrusts[0], float)])
    return march(model, grid, z0, p)[grid.sample_step, :N_STATES]


def _simulate_free(run: Run, vehicle: Vehicle, source: str, x0, p, model: OdinModel, method: str) -> np.ndarray:
    """:func:`simulate_run` of every state (see there)."""
    relative = run.time - run.time[0]
    if method == "rk4" and len(relative) > 2:
        thrusts = run.inputs(vehicle, source)
        x0 = np.zeros(N_STATES) if x0 is None else np.asarray(x0, float)
        p = model.p_nominal if p is None else np.asarray(p, float)
        spacing = np.diff(relative)
        h = float(np.median(spacing))
        if np.max(np.abs(spacing - h)) < 1e-6 * max(h, 1.0):
            return simulate_samples(model, np.arange(len(relative)) * h, thrusts, x0, p, RK4_MAX_STEP)
        grid, held = model_grid(relative, thrusts)
        states = simulate_samples(model, grid, held, x0, p, RK4_MAX_STEP)
        return np.column_stack([np.interp(relative, grid, states[:, i]) for i in range(N_STATES)])
    schedule = run.schedule(vehicle, source)
    # Reported on a grid the model needs, not the log's row spacing (a dataflash log's rows
    # are 62.5 us apart: 377,599 outputs for 23.6 s), then interpolated at the samples.
    spacing = float(np.median(np.diff(relative))) if len(relative) > 1 else 0.1
    dt = min(0.1, max(spacing, MIN_OUTPUT_STEP))
    kwargs = {"rtol": 1e-8, "atol": 1e-8} if method == "cvodes" else {"rk4_step_size": RK4_MAX_STEP}
    trajectory = simulate(model, schedule, x0=x0, p=p, dt=dt, method=method, **kwargs)
    return trajectory.at(relative)
