"""Sweep benchmark: 40 samples of drag.surge on one worker and on two, and the speed-up.

    python benchmarks/sweep.py [--problem problems/surge_pure_4m.yaml] [--samples 40] [--repeat 1]

Both runs use the same chunks (so the same numbers, which the script checks); the
nominal solve and the solver build happen before the timer starts in both, so the
timings compare the sweep itself. The machine load is printed next to the result:
a speed-up measured while other jobs hold a core says little about the code.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from odin_ocp.direct import DirectTranscription
    from odin_ocp.dynamics import OdinModel
    from odin_ocp.problem import load_problem
    from odin_ocp.sweep import parse_sweep, run_sweep, sample_values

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
    nominal = (problem, model, transcription, transcription.solve())

    load_before = os.getloadavg()
    timings, results = {}, {}
    for workers in (1, 2):
        best = np.inf
        for _ in range(args.repeat):
            started = time.perf_counter()
            result = run_sweep(args.problem, axes, values, workers=workers, chunk=args.chunk,
                               progress=False, nominal=nominal)
            best = min(best, time.perf_counter() - started)
        timings[workers], results[workers] = best, result
    load_after = os.getloadavg()

    same = np.allclose(results[1].final_time, results[2].final_time, rtol=1e-10, equal_nan=True)
    failed = len(results[1].failed)
    speedup = timings[1] / timings[2]
    print(f"problem {problem.name}, sweep {args.sweep}, {args.samples} samples, chunks of {args.chunk}")
    print(f"one worker : {timings[1]:7.2f} s  ({timings[1] / args.samples * 1000:.0f} ms per sample)")
    print(f"two workers: {timings[2]:7.2f} s")
    print(f"speed-up   : {speedup:.2f} (target >= 1.7 on 2 cores)")
    print(f"same numbers on both: {same}; failed samples: {failed}")
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f} on {os.cpu_count()} cores")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
