"""Simulating a run on its own sample grid: lagged fixed-step RK4 in compiled chunks.

The one engine behind the comparison's fast free-run trajectories and signature
templates (:func:`simulate_run`) and the fits, which propagate
forward sensitivities in the same pass (:func:`odin_ocp.validation.fitting.effect_fitter.predict`).

- Every sample interval is split into equal steps of at most ``max_step``
  (:func:`integration_grid`); the thrust command of the interval's first sample
  is held over it.
- A thruster delay d (``thruster_delay.d``) is applied to that command history:
  each step receives the average of the delayed command over the step, a blend of
  the two commands whose change falls inside it, with a weight linear in d
  (:meth:`StepGrid.step_inputs`). The blend keeps the thrust impulse of every step
  exact and the response differentiable in d (the fits need its sensitivity); the
  change itself is placed to within a step.
- One step is :func:`odin_ocp.model.dynamics.rk4_step` (lagged) on the state, with the
  thrusters' delivered thrust carried across command changes in closed form: the
  state is augmented with the delivered thrusts (20 numbers, :data:`N_AUG`).
- :data:`CHUNK` steps run in one call (``mapaccum``) of a function compiled to C
  once per vehicle geometry (:func:`odin_ocp.common.compiled.compiled`: the allocation
  matrix is in the code), evaluated in place on numpy buffers: the loop over steps
  runs in C, about seven times faster (sensitivity step) than in CasADi's virtual
  machine, and no Python runs per step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from ...common.compiled import compiled
from ...model.dynamics import LAG_FLOOR, N_STATES, OdinModel, rk4_step
from ...model.simulate import simulate
from ...model.vehicle import N_THRUSTERS, Vehicle
from ..runs.run_file import Run

#: Augmented state: the 12 states and the 8 delivered thrusts.
N_AUG = N_STATES + N_THRUSTERS
#: Forward-sensitivity directions one compiled call propagates; fits needing more
#: make several calls.
BLOCK = 8
#: Narrower compiled variants, used when a fit needs fewer directions.
BLOCK_SIZES = (2, 3, 4, 6, BLOCK)
#: Integration steps per compiled call: a run of m steps takes ceil(m / CHUNK)
#: calls (the last one padded with zero-length steps, which leave the state and
#: the delivered thrust unchanged).
CHUNK = 64


# ---------------------------------------------------------------- the integration grid
@dataclass(frozen=True, eq=False)
class StepGrid:
    """A run's integration grid.

    Attributes
    ----------
    steps : numpy.ndarray, (m,)
        Step lengths, s.
    commands : numpy.ndarray, (m, 8)
        Command held over each step.
    sample_step : numpy.ndarray, (n,)
        Grid index of each sample.
    """

    steps: np.ndarray
    commands: np.ndarray
    sample_step: np.ndarray

    def step_inputs(self, delay: float = 0.0) -> np.ndarray:
        """Per step: the delayed commands ``(c_a, c_b)`` and the offset ``base`` (m, 2 n + 1).

        The command received over step j (from t_j to t_j + h_j) is the command of
        ``t - delay``. Its window holds (on an even grid exactly) one step start t_c,
        with ``c_b`` before it and ``c_a`` after; the step then receives
        ``c_a + f (c_b - c_a)`` with ``f = (delay - base) / h_j`` and ``base = t_j - t_c``
        (:func:`lagged_step`). Before t = 0 the first command is received.
        """
        n = self.commands.shape[1]
        m = len(self.steps)
        starts = np.concatenate([[0.0], np.cumsum(self.steps)[:-1]]) if m else np.zeros(0)
        window_start = starts - delay
        window_end = window_start + self.steps
        k = np.searchsorted(starts, window_end - 1e-12, side="left") - 1
        inside = (k >= 0) & (starts[np.maximum(k, 0)] >= window_start - 1e-9)
        kk = np.maximum(k, 0)
        before = np.where(inside, np.maximum(kk - 1, 0), kk)
        out = np.empty((m, 2 * n + 1))
        out[:, :n] = self.commands[kk]
        out[:, n:2 * n] = self.commands[before]
        out[:, 2 * n] = np.where(inside, starts - starts[kk], 0.0)
        return out

    def chunks(self, delay: float = 0.0) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Step inputs ((CHUNK, 2 n + 1) C-order each, :meth:`step_inputs`) and step lengths
        per compiled call, padded with zero-length steps."""
        cache = self.__dict__.setdefault("_chunks", {})  # frozen: the cache is not part of the value
        cached = cache.get(delay)
        if cached is None:
            inputs = self.step_inputs(delay)
            m = len(self.steps)
            n_chunks = max(1, -(-m // CHUNK))
            padded = np.zeros((n_chunks * CHUNK, inputs.shape[1]))
            padded[:m] = inputs
            if m:
                n = self.commands.shape[1]
                padded[m:, :n] = padded[m:, n:2 * n] = self.commands[-1]
            steps = np.zeros(n_chunks * CHUNK)
            steps[:m] = self.steps
            cached = ([np.ascontiguousarray(padded[k * CHUNK:(k + 1) * CHUNK]) for k in range(n_chunks)],
                      [np.ascontiguousarray(steps[k * CHUNK:(k + 1) * CHUNK]) for k in range(n_chunks)])
            if len(cache) > 8:
                cache.clear()  # a fit of the delay visits many values
            cache[delay] = cached
        return cached


def integration_grid(time: np.ndarray, thrusts: np.ndarray, max_step: float) -> StepGrid:
    """Split every interval of ``time`` into equal steps of at most ``max_step``.

    ``thrusts[k]`` (n, 8) is held from ``time[k]`` to ``time[k + 1]``; the last row
    is not used.
    """
    intervals = np.diff(np.asarray(time, float))
    pieces = np.maximum(1, np.ceil(intervals / max_step - 1e-9).astype(int))
    sample_step = np.concatenate([[0], np.cumsum(pieces)]).astype(int)
    return StepGrid(steps=np.repeat(intervals / pieces, pieces),
                    commands=np.repeat(np.asarray(thrusts, float)[:-1], pieces, axis=0).reshape(-1, np.shape(thrusts)[1]),
                    sample_step=sample_step)


# ---------------------------------------------------------------- one step, symbolic
def lagged_step(model: OdinModel, z, inputs, h, p):
    """One RK4 step of the augmented state ``z`` (state, delivered thrust).

    ``inputs`` are the step's delayed commands and offset (:meth:`StepGrid.step_inputs`);
    the command they blend to is held over the step.
    """
    n = model.n_thrusters
    x, delivered = z[:N_STATES], z[N_STATES:]
    c_a, c_b, base = inputs[:n], inputs[n:2 * n], inputs[2 * n]
    command = c_a + (model.transport_delay(p) - base) / ca.fmax(h, 1e-9) * (c_b - c_a)
    x_next = rk4_step(model, substeps=1, lagged=True, attitude="quaternion")(x, command, delivered, 0, p, h)
    tau = model.lag_time_constant(p)
    lagged = command + (delivered - command) * ca.exp(-h / ca.fmax(tau, LAG_FLOOR))
    d_next = ca.if_else(tau > LAG_FLOOR, lagged, command)
    return ca.vertcat(x_next, d_next)


def model_cached(builder):
    """Cache a builder by the model's equations (:attr:`OdinModel.key`), not the object.

    Every :class:`~odin_ocp.model.dynamics.OdinModel` of the same vehicle geometry and
    effect classes has the same equations (parameters are inputs), so a new model for
    a new fit or comparison reuses the functions and the compiled code already loaded.
    """
    cache: dict = {}

    def cached(model: OdinModel, *args):
        key = (model.key, args)
        if key not in cache:
            cache[key] = builder(model, *args)
        return cache[key]

    cached.__doc__ = builder.__doc__
    cached.__name__ = builder.__name__
    return cached


@model_cached
def plain_step(model: OdinModel) -> ca.Function:
    """``step(z[12 + n], inputs[2 n + 1], h, p) -> z_next``: state and delivered thrust."""
    z = ca.SX.sym("z", N_STATES + model.n_thrusters)
    command = ca.SX.sym("inputs", 2 * model.n_thrusters + 1)
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", model.n_params)
    return ca.Function("odin_plain_step", [z, command, h, p], [lagged_step(model, z, command, h, p)])


@model_cached
def sensitivity_step(model: OdinModel, block: int = BLOCK) -> ca.Function:
    """One step with ``block`` forward sensitivities.

    ``step(a[20 + 20 B], inputs[2 n + 1], h, p, pdir[np x B]) -> a_next``: ``a`` stacks the
    state, the delivered thrust and the sensitivity matrix ``d(state, delivered)/d theta``
    (20 x B, column-major) along the parameter directions ``pdir`` (for n = 8 thrusters).
    """
    n_aug = N_STATES + model.n_thrusters
    z = ca.SX.sym("z", n_aug)
    sens = ca.SX.sym("S", n_aug, block)
    command = ca.SX.sym("inputs", 2 * model.n_thrusters + 1)
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", model.n_params)
    pdir = ca.SX.sym("pdir", model.n_params, block)
    z_next = lagged_step(model, z, command, h, p)
    sens_next = ca.jtimes(z_next, ca.vertcat(z, p), ca.vertcat(sens, pdir))
    a = ca.vertcat(z, ca.vec(sens))
    return ca.Function(f"odin_sens{block}_step", [a, command, h, p, pdir], [ca.vertcat(z_next, ca.vec(sens_next))],
                       ["a", "command", "h", "p", "pdir"], ["a_next"])


# ---------------------------------------------------------------- compiled chunks
class _ChunkRunner:
    """A compiled ``CHUNK``-step function evaluated in place on numpy buffers."""

    def __init__(self, model: OdinModel, with_sensitivities: bool, block: int = BLOCK):
        step = sensitivity_step(model, block) if with_sensitivities else plain_step(model)
        name = f"odin_chunk_sens{block}" if with_sensitivities else "odin_chunk_plain"
        accumulated = step.mapaccum(f"{name}_loop", CHUNK)
        # Parameters enter once, not repeated per step (the MX call broadcasts them).
        inputs = [ca.MX.sym(step.name_in(i), step.size1_in(i), step.size2_in(i) * (CHUNK if i in (1, 2) else 1))
                  for i in range(step.n_in())]
        self.function = compiled(ca.Function(name, inputs, [accumulated(*inputs)]))
        self.with_sensitivities = with_sensitivities
        try:
            self.buffer, self.trigger = self.function.buffer()
        except (AttributeError, RuntimeError):  # older CasADi: plain calls
            self.buffer = None

    def bind(self, p, pdir) -> None:
        """Parameters (and directions) for the calls that follow: the same for a whole run."""
        self._p, self._pdir = p, pdir  # kept alive while the buffer points at them
        if self.buffer is not None:
            self.buffer.set_arg(3, memoryview(p))
            if self.with_sensitivities:
                self.buffer.set_arg(4, memoryview(pdir))

    def __call__(self, a, commands, steps, out):
        """``out`` (CHUNK, n_a) receives the state after each step."""
        if self.buffer is None:
            args = [a, commands.T, steps[None, :], self._p] + ([self._pdir.T] if self.with_sensitivities else [])
            out[:] = self.function(*args).full().T
            return
        self.buffer.set_arg(0, memoryview(a))
        self.buffer.set_arg(1, memoryview(commands))
        self.buffer.set_arg(2, memoryview(steps))
        self.buffer.set_res(0, memoryview(out))
        self.trigger()


@model_cached
def _runner(model: OdinModel, with_sensitivities: bool, block: int = BLOCK) -> _ChunkRunner:
    return _ChunkRunner(model, with_sensitivities, block)


def march(model: OdinModel, grid: StepGrid, a0: np.ndarray, p: np.ndarray,
          pdir: np.ndarray | None = None, rows: np.ndarray | None = None,
          columns: int | Sequence[int] | None = None) -> np.ndarray:
    """Augmented states at every grid point, (m + 1, n_a), from ``a0``.

    Parameters
    ----------
    a0 : numpy.ndarray
        Augmented state (12 + n,), or with ``pdir`` the state and its sensitivities
        (12 + n + (12 + n) B,) as :func:`sensitivity_step` stacks them.
    p : numpy.ndarray
        Parameter vector.
    pdir : numpy.ndarray (B, np), optional
        Parameter directions of the sensitivities, C-order (CasADi's column-major
        (np x B) matrix).
    rows, columns : optional
        Keep only these grid points (sorted) and these entries of the augmented
        state (a count keeps the first ones): a long run then needs memory for one
        chunk of steps and the rows kept, not for every step of every sensitivity.
    """
    runner = _runner(model, pdir is not None, pdir.shape[0] if pdir is not None else BLOCK)
    commands, steps = grid.chunks(float(model.transport_delay(p)))
    n_chunks = len(steps)
    runner.bind(np.ascontiguousarray(p, dtype=float), pdir)
    if rows is None and columns is None:
        out = np.empty((n_chunks * CHUNK + 1, len(a0)))
        out[0] = a0
        for k in range(n_chunks):
            # Each chunk starts from the last row of the one before: a contiguous row of out.
            runner(out[k * CHUNK], commands[k], steps[k], out[1 + k * CHUNK:1 + (k + 1) * CHUNK])
        return out[:len(grid.steps) + 1]
    rows = np.arange(len(grid.steps) + 1) if rows is None else np.asarray(rows, int)
    keep = np.arange(columns) if isinstance(columns, (int, np.integer)) else (
        np.arange(len(a0)) if columns is None else np.asarray(columns, int))
    kept = np.empty((len(rows), len(keep)))
    # scratch[0] holds the state a chunk starts from, scratch[1:] the chunk's steps.
    scratch = np.empty((CHUNK + 1, len(a0)))
    scratch[-1] = a0
    done = 0
    if len(rows) and rows[0] == 0:
        kept[0] = np.asarray(a0, float)[keep]
        done = 1
    for k in range(n_chunks):
        scratch[0] = scratch[-1]
        runner(scratch[0], commands[k], steps[k], scratch[1:])
        last = (k + 1) * CHUNK
        stop = int(np.searchsorted(rows, last, side="right"))
        if stop > done:
            kept[done:stop] = scratch[rows[done:stop] - k * CHUNK][:, keep]
            done = stop
    return kept


def simulate_samples(model: OdinModel, time: np.ndarray, thrusts: np.ndarray, x0: np.ndarray,
                     p: np.ndarray, max_step: float) -> np.ndarray:
    """States (n, 12) at ``time`` from ``x0``, ``thrusts[k]`` held from ``time[k]`` on.

    The thrusters start delivering ``thrusts[0]`` (a run starts in equilibrium).
    """
    grid = integration_grid(time, thrusts, max_step)
    z0 = np.concatenate([np.asarray(x0, float), np.asarray(thrusts[0], float)])
    return march(model, grid, z0, p)[grid.sample_step, :N_STATES]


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

    Returns
    -------
    numpy.ndarray, (n, 12)
        States at ``run.time`` (SI, radians).
    """
    model = model if model is not None else OdinModel(vehicle)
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
