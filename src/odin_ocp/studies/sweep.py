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
from .sweep_budget import DEFAULT_SAMPLES, SweepSamples, sample_count, sample_values, within_time_limit  # noqa: F401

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
    use_switching: bool = True  # with a lag, a sample's time is its lagged schedule's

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
    """A lagged sample's time: its switching-time schedule's, as ``solve``'s (the direct NLP
    does not model the lag); the direct one is kept as ``direct_final_time``."""
    from ..design.switching.schedule import switching_schedule

    row.update(direct_final_time=row["final_time"], time_source="lagged schedule")
    try:
        stage = switching_schedule(state["plain"], result)
    except Exception as exc:  # noqa: BLE001 - one sample never kills the sweep
        row.update(status="failed", message=f"lagged schedule: {' '.join(str(exc).split())[:250]}")
        return
    row["final_time"] = float(stage.final_time)
    if not stage.success:
        miss = stage.resim_final_error.get("position", math.nan)
        row.update(status="failed", message=f"lagged schedule misses the target by {miss:.3g} m")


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
        Samples (:func:`sample_values`), or their description (made once within ``time_limit``).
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
        Refuse a sweep estimated to take longer (s, wall time; :mod:`.sweep_budget`).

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
    values = values if isinstance(values, SweepSamples) else np.atleast_2d(np.asarray(values, float))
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
        schedule, source = nominal[4], "given"
    else:
        schedule, source = nominal_schedule(transcription, result, use_switching)
    nominal_time = float(result.final_time)
    if source == "switching" and float(model.lag_time_constant(result.p)) > LAG_FLOOR:
        nominal_time = schedule.total_duration  # the lagged schedule's, as its samples'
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
    rows = within_time_limit(lambda probe: solve_chunk(spec, list(range(len(probe))), probe), axes, values,
                             result, client, workers, chunk, time_limit)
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
