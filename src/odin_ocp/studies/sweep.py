"""Parameter sweeps: the minimum time and the nominal schedule's miss over a range of drag.

For every sample of the swept parameters (e.g. ``drag.surge`` from 0.5 to 1.5) the
minimum-time problem is re-solved (warm-started from its neighbour) and the nominal
schedule (the one designed for the nominal model) is re-simulated under the sample's
parameters, which gives the miss at the target the model error would cause.

Samples are cut into fixed *chunks* of neighbouring samples. A chunk is one task: its
first sample is warm-started from the nominal solution, each later one from the
sample before it. Because the chunks do not depend on how many workers there are,
the numbers are the same on one worker, on a local process pool and on a Dask
cluster.

CasADi functions do not pickle, so a task carries only plain data (file paths,
parameter values, the nominal warm start and schedule as arrays); each worker process
builds its solver once and keeps it in a module-level cache.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..common.errors import OdinError
from .sensitivity import check_parameter_names

#: Samples per task (neighbours solved one after the other, warm-started).
DEFAULT_CHUNK = 4
#: Ipopt options of the warm-started re-solves: start from the neighbour's primal and
#: dual values with a small barrier parameter (falls back to a plain solve on failure).
WARM_IPOPT = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
              "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6,
              "ipopt.mu_strategy": "monotone"}


@dataclass(frozen=True)
class SweepAxis:
    """One swept parameter: its name and range."""

    name: str
    low: float
    high: float


def parse_sweep(text: str) -> SweepAxis:
    """Parse ``NAME=LOW:HIGH`` (e.g. ``drag.surge=0.5:1.5``).

    Raises
    ------
    OdinError
        One line naming the faulty part.
    """
    name, sep, span = text.partition("=")
    name = name.strip()
    if not sep or ":" not in span:
        raise OdinError(f"--sweep {text}: expected NAME=LOW:HIGH (e.g. drag.surge=0.5:1.5)")
    check_parameter_names([name])
    low_text, _, high_text = span.partition(":")
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise OdinError(f"--sweep {text}: LOW and HIGH must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high)) or high <= low:
        raise OdinError(f"--sweep {text}: need LOW < HIGH, got {low:g} and {high:g}")
    if (name in _POSITIVE or name.startswith(_POSITIVE_PREFIXES)) and low <= 0:
        raise OdinError(f"--sweep {text}: {name} must be positive, got LOW = {low:g}")
    if name.startswith(_NONNEGATIVE) and low < 0:
        raise OdinError(f"--sweep {text}: {name} must not be negative (non-physical), got LOW = {low:g}")
    return SweepAxis(name, low, high)


#: Parameters a sweep may not take to zero or below (a body without mass or inertia; a
#: reverse gain, which a wrench's reverse commands are divided by).
_POSITIVE = ("mass", "inertia.roll", "inertia.pitch", "inertia.yaw")
_POSITIVE_PREFIXES = ("reverse_gain.",)
#: Parameters a sweep may not take below zero, as a vehicle file refuses them: negative drag
#: (coefficients or factors) feeds energy in, negative gains or lags have no physical meaning.
_NONNEGATIVE = ("drag.", "added_mass.", "added_inertia.", "thruster_gain.", "thruster_lag.",
                "thruster_delay.", "buoyancy_force")


def sample_values(axes: Sequence[SweepAxis], samples: int | None = None, grid: int | None = None,
                  seed: int = 0) -> np.ndarray:
    """Sample points (n, k), ordered so that consecutive samples are neighbours.

    Parameters
    ----------
    axes : sequence of SweepAxis
    samples : int, optional
        Number of samples: evenly spaced for one axis, a Latin hypercube for several.
    grid : int, optional
        Points per axis of a full grid (``grid ** k`` samples, serpentine order).
    seed : int
        Seed of the Latin hypercube.
    """
    k = len(axes)
    if k == 0:
        raise OdinError("a sweep needs at least one --sweep NAME=LOW:HIGH")
    if samples is not None and grid is not None:
        raise OdinError("give either --samples or --grid, not both")
    low = np.array([a.low for a in axes])
    high = np.array([a.high for a in axes])
    if grid is None and (samples is None or k == 1):
        n = samples if samples is not None else DEFAULT_SAMPLES
        if n < 1:
            raise OdinError(f"--samples must be at least 1, got {n}")
        samples = n
        if k == 1:
            return np.linspace(low[0], high[0], n)[:, None] if n > 1 else np.array([[0.5 * (low[0] + high[0])]])
    if grid is not None:
        if grid < 1:
            raise OdinError(f"--grid must be at least 1, got {grid}")
        lines = [np.linspace(lo, hi, grid) if grid > 1 else np.array([0.5 * (lo + hi)])
                 for lo, hi in zip(low, high)]
        points = [[]]
        for axis, line in enumerate(lines):
            new = []
            for j, prefix in enumerate(points):
                # Serpentine: every other row runs backwards, so neighbours stay adjacent.
                ordered = line if j % 2 == 0 else line[::-1]
                new.extend(prefix + [v] for v in ordered)
            points = new
        return np.array(points, float)
    from scipy.stats import qmc

    unit = qmc.LatinHypercube(d=k, seed=seed).random(samples)
    points = qmc.scale(unit, low, high)
    # Order along a serpentine of bands in the first axis, so that chunks hold neighbours.
    bands = max(1, int(round(math.sqrt(samples))))
    band = np.minimum((unit[:, 0] * bands).astype(int), bands - 1)
    second = np.where(band % 2 == 0, unit[:, 1], -unit[:, 1])
    return points[np.lexsort((second, band))]


#: Samples of a sweep given neither ``samples`` nor ``grid``.
DEFAULT_SAMPLES = 21


def sample_count(axes: Sequence[SweepAxis], samples: int | None = None, grid: int | None = None) -> int:
    """How many samples :func:`sample_values` gives, without making them (and with its checks)."""
    if len(axes) == 0:
        raise OdinError("a sweep needs at least one --sweep NAME=LOW:HIGH")
    if samples is not None and grid is not None:
        raise OdinError("give either --samples or --grid, not both")
    if grid is not None:
        if grid < 1:
            raise OdinError(f"--grid must be at least 1, got {grid}")
        return int(grid) ** len(axes)
    n = DEFAULT_SAMPLES if samples is None else int(samples)
    if n < 1:
        raise OdinError(f"--samples must be at least 1, got {n}")
    return n


@dataclass(frozen=True)
class SweepSamples:
    """The samples of a sweep, not made yet: :func:`run_sweep` estimates the sweep's time
    from :attr:`count` before it makes (and holds) a hundred million of them."""

    axes: tuple
    samples: int | None = None
    grid: int | None = None

    @property
    def count(self) -> int:
        return sample_count(self.axes, self.samples, self.grid)

    def values(self) -> np.ndarray:
        return sample_values(self.axes, samples=self.samples, grid=self.grid)


#: Sweeps of up to this many samples are made before the estimate (a few MB), so that the
#: samples timed for it are the sweep's first ones; larger ones are timed on others.
MADE_AHEAD = 100_000
#: Longest sweep (s, estimated) that :func:`run_sweep` starts when given a ``time_limit``
#: (the ``sensitivity`` command's default; ``--allow-long`` lifts it).
SWEEP_TIME_LIMIT = 3600.0
#: A sample costs at most this many nominal solves (a warm re-solve, its fallback and the
#: re-simulation): below the limit at this cost, a sweep starts without timing samples.
_SAMPLE_COST_BOUND = 3.0


def _duration_text(seconds: float) -> str:
    """``"42 s"``, ``"12 min"``, ``"3.1 h"``, ``"58 days"``, ``"2.3 years"``."""
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= 2 * size or (unit == "h" and seconds >= size):
            return f"{seconds / size:.2g} {unit}" if seconds / size < 100 else f"{seconds / size:.0f} {unit}"
    return f"{seconds:.2g} s"


def estimated_seconds(per_sample: float, count: int, workers: int, chunk: int) -> float:
    """Wall time of ``count`` samples at ``per_sample`` s each on ``workers`` (chunks of ``chunk``)."""
    tasks = math.ceil(count / max(1, chunk))
    return per_sample * count / max(1, min(workers, tasks))


@dataclass(frozen=True)
class SweepSpec:
    """Everything a worker needs, as plain (picklable) data."""

    problem_path: str
    vehicle_path: str | None
    names: tuple[str, ...]
    base_p: tuple[float, ...]
    warm_start: dict = field(compare=False, hash=False, repr=False)
    schedule: dict = field(compare=False, hash=False, repr=False)
    x0: tuple[float, ...] = ()
    #: With a thruster lag, a sample's time is its switching-time schedule's (the direct NLP
    #: does not model the lag, and its T* would not move with it).
    use_switching: bool = True

    @property
    def key(self) -> tuple:
        return (self.problem_path, self.vehicle_path)


# One solver per (problem, vehicle) and thread, built on first use in each worker.
_LOCAL = threading.local()


def _worker_state(spec: SweepSpec):
    cache = getattr(_LOCAL, "cache", None)
    if cache is None:
        cache = _LOCAL.cache = {}
    state = cache.get(spec.key)
    if state is None:
        from ..design.direct.transcription import DirectTranscription
        from ..design.pipeline import settled_problem
        from ..model.dynamics import OdinModel
        from ..design.problem import load_problem
        from ..model.vehicle import load_vehicle

        vehicle = load_vehicle(spec.vehicle_path) if spec.vehicle_path else None
        problem = load_problem(spec.problem_path, vehicle=vehicle)
        model = OdinModel(problem.vehicle)
        problem = settled_problem(problem, model, whatever_the_lag=True)
        state = cache[spec.key] = {"problem": problem, "model": model,
                                   "plain": DirectTranscription(problem, model)}
    if "warm" not in state:
        from ..design.direct.transcription import DirectTranscription

        state["warm"] = DirectTranscription(state["problem"], state["model"], ipopt_options=WARM_IPOPT)
    return state


def prime_worker(problem_path: str, vehicle_path: str | None, problem, model, transcription) -> None:
    """Put an already built solver into this process's cache (the parent of a forked pool)."""
    cache = getattr(_LOCAL, "cache", None)
    if cache is None:
        cache = _LOCAL.cache = {}
    entry = cache.setdefault((problem_path, vehicle_path), {})
    if entry.get("plain") is not transcription:
        entry.clear()
        entry.update(problem=problem, model=model, plain=transcription)


def _initialize_worker(spec: SweepSpec) -> None:
    """Process-pool initializer: build (or find, after a fork) the solver once."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _worker_state(spec)


def solve_chunk(spec: SweepSpec, indices: Sequence[int], values: np.ndarray) -> list[dict]:
    """Solve the samples of one chunk in order; each warm-starts the next.

    A failed sample gives a row with ``status = "failed"`` and its message; the chunk
    carries on from the last good solution.
    """
    from ..design.acceptance import final_error
    from ..model.schedule import schedule_from_dict
    from ..model.simulate import simulate

    from ..model.dynamics import LAG_FLOOR
    from ..model.parameters import INDEX

    state = _worker_state(spec)
    problem, model = state["problem"], state["model"]

    schedule = schedule_from_dict(spec.schedule, "<nominal schedule>")
    guess = {k: np.asarray(v, float) for k, v in spec.warm_start.items()}
    x0 = np.asarray(spec.x0, float) if spec.x0 else None
    rows = []
    for index, sample in zip(indices, np.atleast_2d(values)):
        p = np.array(spec.base_p, float)
        for name, value in zip(spec.names, sample):
            p[INDEX[name]] = value
        row = {"index": int(index), **{n: float(v) for n, v in zip(spec.names, sample)}}
        started = _time.perf_counter()
        cpu_started = _time.process_time()
        try:
            result, iterations, seconds = _solve_sample(state, p, guess, first=not rows)
            row.update(final_time=float(result.final_time), ipopt_status=result.ipopt_status,
                       iterations=iterations, solve_seconds=seconds,
                       resim_position=float(result.resim_final_error.get("position", math.nan)))
            if result.success and spec.use_switching and float(model.lag_time_constant(p)) > LAG_FLOOR:
                _lagged_time(state, result, row)
            if row.get("status") == "failed":
                row["final_time"] = math.nan
            elif result.success:
                row["status"] = "solved"
                guess = dict(result.raw)
            else:
                row["status"] = "failed"
                row["final_time"] = math.nan  # no optimum to report
                row["message"] = (f"Ipopt {result.ipopt_status}" if result.ipopt_status not in
                                  ("Solve_Succeeded", "Solved_To_Acceptable_Level")
                                  else f"re-simulation misses the target by "
                                       f"{result.resim_final_error.get('position', math.nan):.3g} m")
        except Exception as exc:  # noqa: BLE001 - one sample never kills the sweep
            row.update(status="failed", message=" ".join(str(exc).split())[:300], final_time=math.nan)
        try:
            final = simulate(model, schedule, x0=x0, p=p, dt=max(schedule.total_duration, 1e-3)).final_state
            miss = final_error(problem, final)
            row.update(miss_position=miss["position"], miss_attitude=miss["attitude"],
                       miss_velocity=miss["velocity"], final_x=float(final[0]), final_y=float(final[1]),
                       final_z=float(final[2]))
        except Exception as exc:  # noqa: BLE001
            row.setdefault("message", f"nominal schedule: {' '.join(str(exc).split())[:200]}")
            row.update(miss_position=math.nan, miss_attitude=math.nan, miss_velocity=math.nan)
        row["seconds"] = _time.perf_counter() - started
        # CPU time and worker process: what a sample costs whatever the machine's load.
        row["cpu_seconds"] = _time.process_time() - cpu_started
        row["worker"] = os.getpid()
        rows.append(row)
    return rows


def _lagged_time(state, result, row: dict) -> None:
    """A lagged sample's time: its switching-time schedule's, which models the lag (and, at
    rest to rest, settles onto the hold thrust, as ``solve``'s); the direct one is kept as
    ``direct_final_time``."""
    from ..design.switching.schedule import switching_schedule

    row["direct_final_time"] = row["final_time"]
    row["time_source"] = "lagged schedule"
    try:
        stage = switching_schedule(state["plain"], result)
    except Exception as exc:  # noqa: BLE001 - one sample never kills the sweep
        row.update(status="failed", message=f"lagged schedule: {' '.join(str(exc).split())[:250]}")
        return
    row["final_time"] = float(stage.final_time)
    if not stage.success:
        row.update(status="failed", message=f"lagged schedule misses the target by "
                                            f"{stage.resim_final_error.get('position', math.nan):.3g} m")


def _solve_sample(state, p, guess, first):
    """Warm-started re-solve from the neighbour, plain solve as the fallback.

    The first sample of a chunk starts from the nominal solution with a plain solve
    (its neighbour may be far); later ones from the previous sample's primal-dual point.
    """
    iterations, seconds = 0, 0.0
    if not first:
        result = state["warm"].solve(p=p, initial_guess=guess, raise_on_failure=False)
        iterations, seconds = result.iterations, result.solve_seconds
        if result.success:
            return result, iterations, seconds
    result = state["plain"].solve(p=p, initial_guess={"x": guess["x"]}, raise_on_failure=False)
    return result, iterations + int(result.iterations), seconds + float(result.solve_seconds)


@dataclass
class SweepResult:
    """Every sample of a sweep.

    Attributes
    ----------
    names : tuple of str
        Swept parameters.
    values : numpy.ndarray (n, k)
    rows : list of dict
        One per sample, in sample order: the parameter values, ``status``
        (``solved``/``failed``), ``final_time``, ``iterations``, ``miss_position`` (m),
        ``miss_attitude`` (deg), ``miss_velocity`` (m/s), ``final_x/y/z`` and ``message``.
    nominal_time : float
    executor : str
    workers : int
    wall_seconds : float
    grid : int or None
    """

    problem: str
    names: tuple[str, ...]
    values: np.ndarray
    rows: list[dict]
    nominal_time: float
    executor: str
    workers: int
    wall_seconds: float
    grid: int | None = None

    @property
    def final_time(self) -> np.ndarray:
        return np.array([r.get("final_time", math.nan) if r["status"] == "solved" else math.nan
                         for r in self.rows])

    @property
    def miss_position(self) -> np.ndarray:
        return np.array([r.get("miss_position", math.nan) for r in self.rows])

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["status"] != "solved"]

    COLUMNS = ("status", "final_time", "iterations", "solve_seconds", "miss_position", "miss_attitude",
               "miss_velocity", "final_x", "final_y", "final_z", "ipopt_status", "message",
               "direct_final_time", "time_source")

    def to_csv(self) -> str:
        """CSV: ``index``, the swept parameters, then :attr:`COLUMNS`."""
        import csv
        import io

        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        buffer.write(f"# problem: {self.problem}\n# nominal_final_time: {float(self.nominal_time)!r}\n")
        buffer.write("# units: final_time s, miss_position m, miss_attitude deg, miss_velocity m/s\n")
        writer.writerow(["index", *self.names, *self.COLUMNS])
        for r in self.rows:
            cells = [r["index"], *[repr(float(r[n])) for n in self.names]]
            for c in self.COLUMNS:
                v = r.get(c, "")
                # float(): numpy scalars would print as "np.float64(...)".
                cells.append(repr(float(v)) if isinstance(v, float) else v)
            writer.writerow(cells)
        return buffer.getvalue()

    def summary(self) -> dict:
        t = self.final_time
        ok = np.isfinite(t)
        return {"problem": self.problem, "parameters": list(self.names), "samples": len(self.rows),
                "solved": int(ok.sum()), "failed": len(self.rows) - int(ok.sum()),
                "nominal_final_time": self.nominal_time,
                "final_time_range": [float(np.min(t[ok])), float(np.max(t[ok]))] if ok.any() else None,
                "max_miss_position": float(np.nanmax(self.miss_position)) if len(self.rows) else None,
                "executor": self.executor, "workers": self.workers, "wall_seconds": self.wall_seconds}


def _chunks(n: int, size: int) -> list[list[int]]:
    return [list(range(i, min(i + size, n))) for i in range(0, n, size)]


def run_sweep(problem_path: str | os.PathLike, axes: Sequence[SweepAxis], values: np.ndarray,
              vehicle_path: str | None = None, workers: int | None = 1, scheduler: str | None = None,
              client=None, chunk: int = DEFAULT_CHUNK, progress: bool = True,
              nominal=None, connect_timeout: float = 20.0, use_switching: bool = True,
              time_limit: float | None = None) -> SweepResult:
    """Re-solve the minimum-time problem and re-simulate the nominal schedule per sample.

    Parameters
    ----------
    problem_path : path-like
        Problem file (workers read it themselves).
    axes : sequence of SweepAxis
    values : numpy.ndarray (n, k) or SweepSamples
        Samples (:func:`sample_values`), or their description, made only once the
        sweep's time is known to be within ``time_limit``.
    vehicle_path : str, optional
        Vehicle file overriding the problem's.
    workers : int or None
        Local processes; 1 runs in this process; None: every core.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); overrides ``workers``.
    client : dask.distributed.Client, optional
        An existing Dask client (e.g. of a ``LocalCluster``).
    chunk : int
        Samples per task.
    progress : bool
        tqdm progress bar on stderr.
    nominal : (problem, model, transcription, DirectResult[, Schedule]), optional
        The nominal solve (and the nominal schedule), if already done.
    connect_timeout : float
        Seconds to wait for the Dask scheduler.
    use_switching : bool
        Study the switching-time schedule (when the problem enables that stage) as the
        nominal schedule; otherwise the direct solution's piecewise-constant controls.
    time_limit : float, optional
        Refuse a sweep estimated to take longer (s, wall time). Unless it is clearly
        shorter (every sample at a few nominal solves' cost), the first chunk is timed
        here first (and kept as the first chunk's result when ``values`` are given).

    Raises
    ------
    SolverError
        If the nominal problem does not solve (no schedule to study).
    OdinError
        The estimate exceeds ``time_limit``: one line with the estimate.
    """
    problem_path = str(Path(problem_path).resolve())
    vehicle_path = str(Path(vehicle_path).resolve()) if vehicle_path else None
    names = tuple(a.name for a in axes)
    if not isinstance(values, SweepSamples):
        values = np.atleast_2d(np.asarray(values, float))
    if not isinstance(values, SweepSamples) and values.shape[1] != len(names):
        raise OdinError(f"sample values have {values.shape[1]} columns for {len(names)} parameters")
    own_client = False
    if scheduler is not None and client is None:
        # Connect first: an unreachable cluster is reported before any solving.
        from distributed import Client

        try:
            client = Client(scheduler, timeout=connect_timeout)
        except Exception as exc:  # noqa: BLE001
            raise OdinError(f"cannot connect to the Dask scheduler at {scheduler}: "
                            f"{' '.join(str(exc).split())}") from None
        own_client = True
    try:
        return _run(problem_path, axes, values, vehicle_path, workers, client, chunk, progress,
                    nominal, names, use_switching, time_limit)
    finally:
        if own_client:
            client.close()


def _run(problem_path, axes, values, vehicle_path, workers, client, chunk, progress, nominal, names,
         use_switching, time_limit=None):
    """Body of :func:`run_sweep` once the executor is known (``client`` for Dask)."""
    from tqdm import tqdm

    from ..design.direct.transcription import DirectTranscription
    from ..design.pipeline import settled_problem
    from ..model.dynamics import LAG_FLOOR, OdinModel
    from ..common.errors import SolverError
    from ..design.problem import load_problem
    from .sensitivity import nominal_schedule
    from ..model.vehicle import load_vehicle

    if nominal is None:
        vehicle = load_vehicle(vehicle_path) if vehicle_path else None
        problem = load_problem(problem_path, vehicle=vehicle)
        if not hasattr(problem, "controls"):
            raise OdinError(f"{problem_path}: sweeps need a single problem (not legs)")
        model = OdinModel(problem.vehicle)
        # As the workers' (_worker_state): a lagged sample's schedule settles onto the hold.
        problem = settled_problem(problem, model, whatever_the_lag=True)
        transcription = DirectTranscription(problem, model)
        result = transcription.solve(raise_on_failure=True)
    else:
        problem, model, transcription, result = nominal[:4]
    if not result.success:
        raise SolverError(f"problem '{problem.name}': the nominal solution failed its check; "
                          f"no nominal schedule to sweep")
    if nominal is not None and len(nominal) > 4:
        schedule = nominal[4]
        source = "given"
    else:
        schedule, source = nominal_schedule(transcription, result, use_switching)
    nominal_time = float(result.final_time)
    if source == "switching" and float(model.lag_time_constant(result.p)) > LAG_FLOOR:
        nominal_time = schedule.total_duration  # the lagged schedule's T, as its samples'
    prime_worker(problem_path, vehicle_path, problem, model, transcription)
    spec = SweepSpec(problem_path, vehicle_path, names, tuple(map(float, result.p)),
                     warm_start={k: np.asarray(v) for k, v in result.raw.items()},
                     schedule=schedule.to_dict(),
                     x0=tuple(map(float, np.where(np.isfinite(problem.initial), problem.initial, 0.0))),
                     use_switching=use_switching)
    if client is None:
        # Build the warm-start solver here once: forked workers inherit it.
        _worker_state(spec)
    chunk = max(1, int(chunk))
    started = _time.perf_counter()
    rows = _within_time_limit(spec, axes, values, result, client, workers, chunk, time_limit)
    if isinstance(values, SweepSamples):
        values = values.values()
    tasks = _chunks(len(values), chunk)[1 if rows else 0:]
    bar = tqdm(total=len(values), desc=f"sweep {problem.name}", unit="sample", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)
    bar.update(len(rows))

    def failed_rows(task, exc):
        return [{"index": i, **{n: float(v) for n, v in zip(names, values[i])}, "status": "failed",
                 "final_time": math.nan, "message": f"worker failed: {' '.join(str(exc).split())[:200]}"}
                for i in task]

    def collect(futures, as_completed):
        # Dask and concurrent.futures share this shape; a chunk that raised is reported
        # as failed samples and the sweep goes on.
        for future in as_completed(futures):
            task = futures[future]
            try:
                rows.extend(future.result())
            except Exception as exc:  # noqa: BLE001
                rows.extend(failed_rows(task, exc))
            bar.update(len(task))

    if client is not None:
        from distributed import as_completed

        executor = "dask"
        workers = len(client.scheduler_info().get("workers", {}))
        futures = {client.submit(solve_chunk, spec, task, values[task], pure=False): task for task in tasks}
        collect(futures, as_completed)
    elif workers == 1 or len(tasks) <= 1:
        executor, workers = "serial", 1
        for task in tasks:
            try:
                rows.extend(solve_chunk(spec, task, values[task]))
            except Exception as exc:  # noqa: BLE001
                rows.extend(failed_rows(task, exc))
            bar.update(len(task))
    else:
        import concurrent.futures as cf
        import multiprocessing as mp

        executor = "processes"
        workers = workers or os.cpu_count() or 1
        workers = min(workers, len(tasks))
        # fork (Linux) lets the workers inherit the solver built above; spawn elsewhere.
        method = "fork" if "fork" in mp.get_all_start_methods() and sys.platform.startswith("linux") else "spawn"
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context(method),
                                    initializer=_initialize_worker, initargs=(spec,)) as pool:
            futures = {pool.submit(solve_chunk, spec, task, values[task]): task for task in tasks}
            collect(futures, cf.as_completed)
    bar.close()
    rows.sort(key=lambda r: r["index"])
    return SweepResult(problem.name, names, values, rows, nominal_time, executor, int(workers),
                       _time.perf_counter() - started)


def _within_time_limit(spec: SweepSpec, axes, values, nominal_result, client, workers, chunk: int,
                       time_limit: float | None) -> list[dict]:
    """Refuse a sweep estimated beyond ``time_limit`` s; the rows of its first chunk when they
    were timed for the estimate (an empty list when the sweep is clearly short enough)."""
    if time_limit is None:
        return []
    lazy = isinstance(values, SweepSamples)
    count = values.count if lazy else len(values)
    if client is not None:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    else:
        n_workers = 1 if workers == 1 else (workers or os.cpu_count() or 1)
    bound = _SAMPLE_COST_BOUND * max(float(nominal_result.solve_seconds), 1e-3)
    if estimated_seconds(bound, count, n_workers, chunk) <= time_limit:
        return []
    # Time the first chunk (a plain solve, then warm-started ones, as every chunk runs).
    probe = sample_values(axes, samples=min(chunk, count)) if lazy else values[:chunk]
    timed = _time.perf_counter()
    rows = solve_chunk(spec, list(range(len(probe))), probe)
    per_sample = (_time.perf_counter() - timed) / len(probe)
    remaining = count - (0 if lazy else len(probe))
    estimate = estimated_seconds(per_sample, remaining, n_workers, chunk)
    if estimate > time_limit:
        raise OdinError(f"a sweep of {count} samples would take about {_duration_text(estimate)} on "
                        f"{n_workers} worker{'s' if n_workers != 1 else ''} ({per_sample:.2g} s a sample, timed "
                        f"on {len(probe)}), beyond the limit of {_duration_text(time_limit)}: sweep fewer "
                        f"samples or on more workers, or allow it (--allow-long)")
    return [] if lazy else rows


def sweep_figure(result: SweepResult, grid: int | None = None):
    """Curves (one parameter) or maps (two parameters) of T* and of the nominal schedule's miss."""
    from ..common.plots import plt

    t = result.final_time
    miss = result.miss_position
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    if len(result.names) == 1:
        v = result.values[:, 0]
        ok = np.isfinite(t)
        axes[0].plot(v[ok], t[ok], "o-", ms=3)
        if (~ok).any():
            axes[0].plot(v[~ok], np.full((~ok).sum(), np.nanmin(t) if ok.any() else 0), "rx", label="failed")
            axes[0].legend()
        axes[0].axhline(result.nominal_time, color="gray", ls=":", lw=1)
        axes[0].set_xlabel(result.names[0])
        axes[0].set_ylabel("minimum time T* (s)")
        axes[1].plot(v, miss, "o-", ms=3, color="tab:red")
        axes[1].set_xlabel(result.names[0])
        axes[1].set_ylabel("nominal schedule: miss at target (m)")
    else:
        x, y = result.values[:, 0], result.values[:, 1]
        for ax, z, label, cmap in ((axes[0], t, "minimum time T* (s)", "viridis"),
                                   (axes[1], miss, "nominal schedule: miss at target (m)", "magma")):
            ok = np.isfinite(z)
            if ok.sum() >= 3 and len(np.unique(x[ok])) > 1 and len(np.unique(y[ok])) > 1:
                art = ax.tricontourf(x[ok], y[ok], z[ok], levels=14, cmap=cmap)
            else:
                art = ax.scatter(x[ok], y[ok], c=z[ok], cmap=cmap)
            ax.plot(x[ok], y[ok], "k.", ms=2)
            if (~ok).any():
                ax.plot(x[~ok], y[~ok], "rx", label="failed")
                ax.legend(fontsize=8)
            fig.colorbar(art, ax=ax, label=label)
            ax.set_xlabel(result.names[0])
            ax.set_ylabel(result.names[1])
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{result.problem}: sweep of {', '.join(result.names)} ({len(result.rows)} samples)")
    fig.tight_layout()
    return fig
