"""Benchmark: a Monte Carlo of the schedule held against one nominal solve (issue 28 item 4).

Vehicle: the demo's fitted vehicle (tests/test_uncertainty.py writes it: the shipped ODIN with
the demo's fitted current and drag and their ``fitted:`` record). Problem:
problems/surge_pure_4m.yaml. Baseline: one nominal ``solve_single`` (direct solve,
switching-time schedule, CVODES re-simulations) in this process, after one warm-up solve.
Then the end states of N samples (default 1000) of the fit's distribution, serial and on a
local pool of forked processes (every core), and optionally on a local Dask cluster
(``--dask``: two worker processes, each building its integrator from the vehicle file). The
numbers must be the same on every executor (exit 1 otherwise), and the pool must take less
than ten nominal solves (the done-when of issue 28; exit 1 otherwise).

Run: ``python benchmarks/uncertainty.py [--samples N] [--dask]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "src"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--dask", action="store_true", help="also on a local Dask cluster (two processes)")
    args = parser.parse_args()

    import numpy as np

    from odin_ocp.design.pipeline import solve_single
    from odin_ocp.design.problem import load_problem
    from odin_ocp.model.dynamics import OdinModel
    from odin_ocp.studies.fitted import fitted_distribution
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.studies.uncertainty import monte_carlo
    from tests.test_uncertainty import SURGE, fitted_file

    with tempfile.TemporaryDirectory() as tmp:
        problem = load_problem(SURGE, load_vehicle(fitted_file(Path(tmp))))
        model = OdinModel(problem.vehicle)
        solve_single(problem, model)  # warm-up: compiled blocks loaded
        started = time.perf_counter()
        _, result, switching = solve_single(problem, model)
        nominal = time.perf_counter() - started
        d = fitted_distribution(problem.vehicle)
        runs = {}
        for name, kwargs in (("serial", {"workers": 1}), ("pool", {"workers": None})):
            finals, info = monte_carlo(problem, model, switching.schedule, d, result.p, args.samples, 0, **kwargs)
            runs[name] = (finals, info)
        if args.dask:
            import distributed

            with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                          dashboard_address=None) as cluster, distributed.Client(cluster) as client:
                runs["dask"] = monte_carlo(problem, model, switching.schedule, d, result.p, args.samples, 0,
                                           client=client)
    print(f"nominal solve (baseline): {nominal:.3f} s")
    for name, (finals, info) in runs.items():
        print(f"{name:>7}: {args.samples} samples in {info['seconds']:.3f} s ({info['executor']}, "
              f"{info['workers']} workers) = {info['seconds'] / nominal:.2f} nominal solves; end position std "
              f"{np.sqrt(np.trace(np.cov(finals[:, :3].T))) * 100:.4f} cm")
    serial = runs["serial"][0]
    same = all(np.array_equal(serial, finals) for finals, _ in runs.values())
    fast = runs["pool"][1]["seconds"] < 10 * nominal
    print(f"same numbers on every executor: {same}; pool under ten nominal solves: {fast}")
    return 0 if same and fast else 1


if __name__ == "__main__":
    sys.exit(main())
