"""A sweep's samples, and how long it would take before it runs (refused beyond a limit).

``sensitivity --samples 100000000`` would run for months. :func:`within_time_limit` bounds
the sweep's time by a few nominal solves a sample; a sweep that could exceed the limit has
its first chunk timed (and kept) and is refused in one line when the estimate is over it.
The samples themselves are described by :class:`SweepSamples` and made only once the
estimate passes.
"""

from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..common.errors import OdinError

#: Samples of a sweep given neither ``samples`` nor ``grid``.
DEFAULT_SAMPLES = 21


def sample_values(axes: Sequence, samples: int | None = None, grid: int | None = None,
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


def sample_count(axes: Sequence, samples: int | None = None, grid: int | None = None) -> int:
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


def within_time_limit(first_chunk, axes, values, nominal_result, client, workers, chunk: int,
                      time_limit: float | None) -> list[dict]:
    """Refuse a sweep estimated beyond ``time_limit`` s; the rows of its first chunk when they
    were timed for the estimate (an empty list when the sweep is clearly short enough).

    ``first_chunk(values)`` solves samples as the sweep's first chunk does (a plain solve,
    then warm-started ones) and returns their rows.
    """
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
    rows = first_chunk(probe)
    per_sample = (_time.perf_counter() - timed) / len(probe)
    remaining = count - (0 if lazy else len(probe))
    estimate = estimated_seconds(per_sample, remaining, n_workers, chunk)
    if estimate > time_limit:
        raise OdinError(f"a sweep of {count} samples would take about {_duration_text(estimate)} on "
                        f"{n_workers} worker{'s' if n_workers != 1 else ''} ({per_sample:.2g} s a sample, timed "
                        f"on {len(probe)}), beyond the limit of {_duration_text(time_limit)}: sweep fewer "
                        f"samples or on more workers, or allow it (--allow-long)")
    return [] if lazy else rows


__all__ = ["sample_values", "SWEEP_TIME_LIMIT", "MADE_AHEAD", "DEFAULT_SAMPLES", "SweepSamples", "sample_count",
           "estimated_seconds", "within_time_limit"]
