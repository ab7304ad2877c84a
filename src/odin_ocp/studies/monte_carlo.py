"""End states of one schedule held under many parameter samples: serial, on a process pool, or on Dask.

Each sample is the schedule re-simulated with CVODES (arc by arc, as
:class:`~odin_ocp.studies.sensitivity.ScheduleSensitivity` integrates it, without
derivatives) with the sampled values of the named parameters. The samples are cut into
chunks in their order and the chunks' end states put back in that order, so one worker,
a local pool of forked processes and the workers of a Dask cluster give the same numbers
(the integration is deterministic). A forked worker inherits the integrator built in the
caller; a Dask worker builds it once from :class:`MonteCarloSpec` (the vehicle file and the
schedule as data).
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass

import numpy as np

_LOCAL = threading.local()


@dataclass(frozen=True)
class MonteCarloSpec:
    """What a worker needs to re-simulate the schedule (plain data, picklable).

    Attributes
    ----------
    vehicle_path : str or None
        The vehicle file (None: the shipped ODIN).
    effect_files : tuple of str
        User effect files beyond the vehicle file's own.
    schedule : dict
        :meth:`odin_ocp.model.schedule.Schedule.to_dict`.
    names : tuple of str
        The sampled parameters.
    base_p : tuple of float
        The full parameter vector the others keep.
    x0 : tuple of float
        Initial state (12).
    initial_thrust : tuple of float or None
    """

    vehicle_path: str | None
    effect_files: tuple
    schedule: dict
    names: tuple
    base_p: tuple
    x0: tuple
    initial_thrust: tuple | None = None

    @property
    def key(self) -> tuple:
        return (self.vehicle_path, self.effect_files, repr(self.schedule), self.names, self.base_p, self.x0,
                self.initial_thrust)


def spec_for(vehicle, schedule, names, base_p, x0, initial_thrust=None) -> MonteCarloSpec:
    """The :class:`MonteCarloSpec` of ``schedule`` on ``vehicle`` (read back from its file)."""
    return MonteCarloSpec(str(vehicle.source) if vehicle.source else None,
                          tuple(str(f) for f in vehicle.effect_files), schedule.to_dict(), tuple(names),
                          tuple(map(float, base_p)), tuple(map(float, x0)),
                          None if initial_thrust is None else tuple(map(float, initial_thrust)))


def prime(spec: MonteCarloSpec, integrator) -> None:
    """Put an integrator built in this process into the cache (forked workers inherit it)."""
    _cache()[spec.key] = integrator


def _cache() -> dict:
    cache = getattr(_LOCAL, "cache", None)
    if cache is None:
        cache = _LOCAL.cache = {}
    return cache


def _integrator(spec: MonteCarloSpec):
    cache = _cache()
    if spec.key not in cache:
        from ..model.dynamics import OdinModel
        from ..model.schedule import schedule_from_dict
        from ..model.vehicle import load_vehicle
        from .sensitivity import ScheduleSensitivity

        vehicle = load_vehicle(spec.vehicle_path).with_effect_files(spec.effect_files)
        schedule = schedule_from_dict(spec.schedule, "<monte carlo schedule>")
        initial = None if spec.initial_thrust is None else np.asarray(spec.initial_thrust, float)
        cache[spec.key] = ScheduleSensitivity(OdinModel(vehicle), schedule, spec.names,
                                              p=np.asarray(spec.base_p, float), x0=np.asarray(spec.x0, float),
                                              initial_thrust=initial)
    return cache[spec.key]


def final_states_chunk(spec: MonteCarloSpec, values: np.ndarray) -> np.ndarray:
    """End states (n, 12) of the samples ``values`` (n, k), in order."""
    integrator = _integrator(spec)
    return np.array([integrator.final_state(v) for v in np.atleast_2d(values)])


def _chunks(n: int, size: int) -> list[slice]:
    return [slice(i, min(n, i + size)) for i in range(0, n, size)]


def final_states(spec: MonteCarloSpec, values: np.ndarray, workers: int | None = 1, client=None,
                 chunk: int = 50) -> tuple[np.ndarray, dict]:
    """End states (n, 12) of every sample, and how they were computed.

    Parameters
    ----------
    spec : MonteCarloSpec
    values : numpy.ndarray (n, k)
    workers : int or None
        Local processes (forked, so only from a process without threads; otherwise serial);
        None: every core; 1: this process.
    client : dask.distributed.Client, optional
        Run the chunks on this Dask cluster instead.
    chunk : int
        Samples per task.

    Returns
    -------
    (numpy.ndarray, dict)
        The end states and ``{"executor", "workers", "seconds"}``.
    """
    values = np.atleast_2d(np.asarray(values, float))
    tasks = _chunks(len(values), max(1, int(chunk)))
    started = time.perf_counter()
    if client is not None:
        futures = [client.submit(final_states_chunk, spec, values[t], pure=False) for t in tasks]
        parts = client.gather(futures)
        executor, used = "dask", len(client.scheduler_info().get("workers", {}))
    else:
        from ..common.forked import can_fork

        used = (os.cpu_count() or 1) if workers is None else int(workers)
        used = min(used, len(tasks))
        if used > 1 and can_fork():
            import concurrent.futures
            import multiprocessing

            _integrator(spec)  # built here once: the forked workers inherit it
            context = multiprocessing.get_context("fork")
            with concurrent.futures.ProcessPoolExecutor(used, mp_context=context) as pool:
                parts = list(pool.map(final_states_chunk, [spec] * len(tasks), [values[t] for t in tasks]))
            executor = "processes"
        else:
            parts, executor, used = [final_states_chunk(spec, values[t]) for t in tasks], "serial", 1
    finals = np.vstack(parts) if parts else np.zeros((0, 12))
    return finals, {"executor": executor, "workers": used, "seconds": time.perf_counter() - started}


__all__ = ["MonteCarloSpec", "spec_for", "prime", "final_states", "final_states_chunk"]
