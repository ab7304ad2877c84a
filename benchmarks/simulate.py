"""Benchmark: our accurate simulator against scipy's solve_ivp on the same equations.

Runs the seed's ad hoc rectangle (66 s, 8 arcs) with

* baseline: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, atol 1e-10), restarted at every
  arc boundary, on the same right-hand side (the CasADi function evaluated numerically);
* ours: :func:`odin_ocp.simulate.simulate` (CVODES, restarted at every arc, uniform output).

checks that both agree within 1 mm, and prints wall times and their ratio (target: ours
at least 50 times faster). Usage: ``python benchmarks/simulate.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from odin_ocp.dynamics import OdinModel
from odin_ocp.schedule import load_schedule
from odin_ocp.simulate import _cvodes_chunk, simulate

SCHEDULE = Path(__file__).resolve().parents[1] / "problems" / "rectangle_adhoc.yaml"


def solve_ivp_rectangle(model, schedule, dt=0.05):
    p = model.p_nominal
    rhs = model.rhs
    x = np.zeros(12)
    t0 = 0.0
    states = []
    for thrust, duration in zip(schedule.thrusts(model.vehicle), schedule.durations):
        grid = np.arange(np.ceil(t0 / dt - 1e-9), np.floor((t0 + duration) / dt + 1e-9) + 1) * dt

        def f(t, y, thrust=thrust):
            return np.asarray(rhs(y, thrust, p)).ravel()

        sol = solve_ivp(f, (t0, t0 + duration), x, method="RK45", rtol=1e-8, atol=1e-10, t_eval=grid)
        states.append(sol.y.T if not states else sol.y.T[1:])
        x = sol.y[:, -1]
        t0 += duration
    return np.vstack(states)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    model = OdinModel()
    schedule = load_schedule(SCHEDULE)

    start = time.perf_counter()
    _cvodes_chunk.cache_clear()
    cold = simulate(model, schedule)
    cold_time = time.perf_counter() - start

    ours = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        trajectory = simulate(model, schedule)
        ours.append(time.perf_counter() - start)

    baseline = []
    for _ in range(max(1, args.repeat // 2)):
        start = time.perf_counter()
        reference = solve_ivp_rectangle(model, schedule)
        baseline.append(time.perf_counter() - start)

    difference = np.max(np.linalg.norm(reference[:, :3] - trajectory.states[:, :3], axis=1))
    assert difference < 1e-3, f"simulators disagree by {difference:.2e} m"
    assert np.allclose(cold.states, trajectory.states)
    ours_best, base_best = min(ours), min(baseline)
    print(f"ad hoc rectangle, {schedule.total_duration:g} s, {len(schedule.arcs)} arcs, "
          f"{len(trajectory.time)} output samples; agreement {difference * 1e3:.4f} mm")
    print(f"baseline  solve_ivp RK45 rtol 1e-8 : {base_best * 1e3:9.1f} ms")
    print(f"ours      CVODES (warm)            : {ours_best * 1e3:9.1f} ms")
    print(f"ours      CVODES (cold, incl. build): {cold_time * 1e3:9.1f} ms")
    print(f"speed-up vs baseline: {base_best / ours_best:.1f}x warm, {base_best / cold_time:.1f}x cold (target 50x)")


if __name__ == "__main__":
    main()
