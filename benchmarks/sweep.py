"""Sweep benchmark: 40 samples of drag.surge on one worker and on two, and the speed-up.

    python benchmarks/sweep.py [--problem problems/surge_pure_4m.yaml] [--samples 40] [--repeat 1]

Both runs use the same chunks (so the same numbers, which the script checks); the
nominal solve and the solver builds happen before the timer starts in both, so the
timings compare the sweep itself (the pool's fork is inside the timing). The machine load is printed next to the result:
a speed-up measured while other jobs hold a core says little about the code.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from odin_ocp.design.direct.transcription import DirectTranscription
    from odin_ocp.model.dynamics import OdinModel
    from odin_ocp.design.problem import load_problem
    from odin_ocp.studies.sensitivity import nominal_schedule
    from odin_ocp.studies.sweep import parse_sweep, run_sweep, sample_values

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default=str(REPO / "problems" / "surge_pure_4m.yaml"))
    parser.add_argument("--sweep", default="drag.surge=0.5:1.5")
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--chunk", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=1, help="best of this many runs each")
    args = parser.parse_args(argv)

    axes = [parse_sweep(args.sweep)]
    values = sample_values(axes, samples=args.samples)
    problem = load_problem(args.problem)
    model = OdinModel(problem.vehicle)
    transcription = DirectTranscription(problem, model)
    result = transcription.solve()
    schedule, source = nominal_schedule(transcription, result)
    nominal = (problem, model, transcription, result, schedule)
    # Build the warm-start solver before any timing (the pool's forked workers inherit it,
    # so building it inside the one-worker timing would flatter the speed-up).
    run_sweep(args.problem, axes, values[:1], workers=1, progress=False, nominal=nominal)

    load_before = os.getloadavg()
    timings, results, cpu = {}, {}, {}
    for workers in (1, 2):
        best = np.inf
        for _ in range(args.repeat):
            before = _cpu_seconds()
            started = time.perf_counter()
            result = run_sweep(args.problem, axes, values, workers=workers, chunk=args.chunk,
                               progress=False, nominal=nominal)
            elapsed = time.perf_counter() - started
            if elapsed < best:
                best, cpu[workers] = elapsed, _cpu_seconds() - before
        timings[workers], results[workers] = best, result
    load_after = os.getloadavg()

    same = np.allclose(results[1].final_time, results[2].final_time, rtol=1e-10, equal_nan=True)
    failed = len(results[1].failed)
    speedup = timings[1] / timings[2]
    print(f"problem {problem.name}, sweep {args.sweep}, {args.samples} samples, chunks of {args.chunk}, "
          f"nominal schedule: {source} ({len(schedule.arcs)} arcs)")
    print(f"one worker : {timings[1]:7.2f} s  ({timings[1] / args.samples * 1000:.0f} ms per sample)")
    print(f"two workers: {timings[2]:7.2f} s")
    print(f"speed-up   : {speedup:.2f} (target >= 1.7 on 2 cores)")
    print(f"same numbers on both: {same}; failed samples: {failed}")
    # CPU seconds do not depend on the load: equal totals mean the pool adds no work,
    # and a quiet 2-core machine would then give about the ideal speed-up.
    print(f"CPU seconds: one worker {cpu[1]:.2f}, two workers together {cpu[2]:.2f} "
          f"(pool overhead {100 * (cpu[2] / cpu[1] - 1):+.0f} %)")
    # The same in each worker: the sweep's critical path in CPU seconds, i.e. the wall
    # time a quiet machine would need (estimate; excludes the pool's start-up).
    per_worker = {}
    for row in results[2].rows:
        per_worker[row.get("worker")] = per_worker.get(row.get("worker"), 0.0) + row.get("cpu_seconds", 0.0)
    serial_cpu = sum(row.get("cpu_seconds", 0.0) for row in results[1].rows)
    print(f"CPU seconds in the samples: one worker {serial_cpu:.2f}; per worker of two "
          f"{', '.join(f'{v:.2f}' for v in per_worker.values())}; CPU-bound speed-up "
          f"{serial_cpu / max(per_worker.values()):.2f} (what a quiet machine would give, estimated)")
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f} on {os.cpu_count()} cores")
    return 0 if same else 1


def _cpu_seconds() -> float:
    """CPU time of this process and of its finished children (the pool's workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


if __name__ == "__main__":
    sys.exit(main())
