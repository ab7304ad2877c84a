"""The engine of run simulation: lagged fixed-step RK4 on a run's sample grid in compiled chunks.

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
from typing import ClassVar, Sequence

import casadi as ca
import numpy as np

from ...common.compiled import compiled
from ...model.dynamics import LAG_FLOOR, N_STATES, OdinModel, rk4_step
from ...model.vehicle import N_THRUSTERS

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
    #: What the steps integrate: the free model (every state), or a driven one
    #: (:class:`~odin_ocp.validation.comparison.measured_attitude.DrivenGrid`).
    kind: ClassVar[str] = "free"

    @classmethod
    def step_function(cls, model: OdinModel, with_sensitivities: bool, block: int) -> ca.Function:
        """The one-step function the compiled chunks of this kind of grid repeat."""
        return sensitivity_step(model, block) if with_sensitivities else plain_step(model)

    def pad_row(self) -> np.ndarray | None:
        """Inputs beyond the commands of a padding step (None: there are none)."""
        return None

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
                extra = self.pad_row()
                if extra is not None:
                    padded[m:, 2 * n + 1:] = extra
            steps = np.zeros(n_chunks * CHUNK)
            steps[:m] = self.steps
            cached = ([np.ascontiguousarray(padded[k * CHUNK:(k + 1) * CHUNK]) for k in range(n_chunks)],
                      [np.ascontiguousarray(steps[k * CHUNK:(k + 1) * CHUNK]) for k in range(n_chunks)])
            if len(cache) > 8:
                cache.clear()  # a fit of the delay visits many values
            cache[delay] = cached
        return cached


def integration_grid(time: np.ndarray, thrusts: np.ndarray, max_step: float,
                     nodes: np.ndarray | None = None) -> StepGrid:
    """Split every interval of ``time`` into equal steps of at most ``max_step``.

    ``thrusts[k]`` (n, 8) is held from ``time[k]`` to ``time[k + 1]``; the last row
    is not used. ``nodes`` (sorted sample indices with the first and the last,
    :func:`thinned_nodes`) joins the sample intervals between them: a joined interval
    receives the duration-weighted mean of their commands (each command's impulse kept),
    and a sample inside it gets the grid index of the nearer end (:func:`on_nodes` tells
    the samples at a node from those).
    """
    time = np.asarray(time, float)
    thrusts = np.asarray(thrusts, float)
    intervals = np.diff(time)
    joined = nodes is not None and len(nodes) < len(time)
    if joined:
        spans = np.diff(time[nodes])
        weighted = np.add.reduceat(thrusts[:-1] * intervals[:, None], nodes[:-1], axis=0)
        thrusts = np.vstack([weighted / np.where(spans > 0, spans, 1.0)[:, None], thrusts[-1:]])
        intervals = spans
    pieces = np.maximum(1, np.ceil(intervals / max_step - 1e-9).astype(int))
    node_step = np.concatenate([[0], np.cumsum(pieces)]).astype(int)
    if joined:
        after = np.clip(np.searchsorted(nodes, np.arange(len(time)), side="left"), 1, len(nodes) - 1)
        nearer_before = time - time[nodes[after - 1]] < time[nodes[after]] - time
        sample_step = node_step[np.where(nearer_before, after - 1, after)]
    else:
        sample_step = node_step
    return StepGrid(steps=np.repeat(intervals / pieces, pieces),
                    commands=np.repeat(thrusts[:-1], pieces, axis=0).reshape(-1, thrusts.shape[1]),
                    sample_step=sample_step)


def thinned_nodes(time: np.ndarray, thrusts: np.ndarray, sampled: Sequence[np.ndarray],
                  min_step: float) -> np.ndarray | None:
    """The samples a grid needs at most every ``min_step`` s (:func:`integration_grid`'s ``nodes``).

    For each mask of ``sampled`` (a channel's finite samples) and for the commands' changes,
    the first in each ``min_step`` of time; with the run's first and last samples. None for a
    log whose median sample interval is not below a third of ``min_step`` (a 50-Hz or 100-Hz
    log keeps its grid: joining would gain little and move where its steps fall) or when that
    keeps every sample.
    """
    time = np.asarray(time, float)
    if len(time) < 3 or min_step <= 0 or np.median(np.diff(time)) >= min_step / 3:
        return None
    bins = np.floor((time - time[0]) / min_step + 1e-9)
    changes = np.concatenate([[True], np.any(np.diff(np.asarray(thrusts, float), axis=0) != 0, axis=1)])
    keep = np.zeros(len(time), bool)
    keep[[0, -1]] = True
    for mask in [*sampled, changes]:
        rows = np.flatnonzero(mask)
        if len(rows):
            keep[rows[np.concatenate([[True], np.diff(bins[rows]) > 0])]] = True
    return None if keep.all() else np.flatnonzero(keep)


def on_nodes(grid: StepGrid, time: np.ndarray) -> np.ndarray:
    """Whether each sample of ``time`` falls on a node of ``grid`` (not inside an interval
    :func:`integration_grid` joined)."""
    node_times = np.concatenate([[0.0], np.cumsum(grid.steps)])
    return np.abs(node_times[grid.sample_step] - (np.asarray(time, float) - float(time[0]))) < 1e-9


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

    def __init__(self, model: OdinModel, with_sensitivities: bool, block: int = BLOCK, grid: type = None):
        grid = grid if grid is not None else StepGrid
        step = grid.step_function(model, with_sensitivities, block)
        name = (f"odin_chunk_sens{block}" if with_sensitivities else "odin_chunk_plain") + (
            "" if grid.kind == "free" else f"_{grid.kind}")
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
def _runner(model: OdinModel, with_sensitivities: bool, block: int = BLOCK, grid: type = None) -> _ChunkRunner:
    return _ChunkRunner(model, with_sensitivities, block, grid)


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
    runner = _runner(model, pdir is not None, pdir.shape[0] if pdir is not None else BLOCK, type(grid))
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
