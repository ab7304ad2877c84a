"""Cost of a full diagnosis of a 66 s rectangle run, in accurate simulations of that run.

A synthetic pool run of the seed's ad hoc rectangle (66 s, sensor noise on) with a
hidden current and drag is diagnosed with every built-in candidate effect (docs/spec.md
section 6, the vehicle model's effect list) fitted on its own, then the stepwise selection (default: every remaining candidate
refitted on top of each added effect; also timed: the faster variant that refits only
the candidates still significant). Its wall time is compared with one accurate
simulation of the same run (``simulate(..., method="cvodes")`` at its default tolerances). Target (issue 12,
with the ten built-ins): the diagnosis costs no more than 60 simulations (issue 6 asked 40 of six).

The compiled sensitivity step is built (or loaded from the cache) before timing;
the one-off build time is printed separately.

Usage: python benchmarks/diagnose.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.validation.fitting.effect_fitter import EffectFitter
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.validation.runs.synthetic import synthesize
from odin_ocp.model.vehicle import load_vehicle

TARGET = 60.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10, help="timings repeated, best kept (default 10)")
    args = parser.parse_args()

    vehicle = load_vehicle()
    schedule = load_schedule("problems/rectangle_adhoc.yaml")
    hidden = {"current": {"cx": 0.02, "cy": 0.03}, "drag": {"surge": 1.3, "sway": 1.3}}
    run, _ = synthesize(schedule, effects=hidden, seed=2007)

    start = time.perf_counter()
    EffectFitter([run], vehicle).fit([])  # builds or loads the compiled steps
    diagnose([run], vehicle)
    build = time.perf_counter() - start

    model = OdinModel(vehicle)
    simulate(model, schedule, method="cvodes")  # first call builds the integrator
    # Interleaved, so that the simulations and the diagnoses see the same machine
    # (a shared machine's speed drifts by tens of per cent); the best of each counts.
    sim_times, diag_times, pruned_times = [], [], []
    diagnosis = pruned = None
    for _ in range(max(args.repeat, 1)):
        for _ in range(5):
            t0 = time.perf_counter()
            simulate(model, schedule, method="cvodes")
            sim_times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        diagnosis = diagnose([run], vehicle)
        diag_times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        pruned = diagnose([run], vehicle, exhaustive=False)
        pruned_times.append(time.perf_counter() - t0)
    one_sim = float(np.min(sim_times))
    one_diag = float(np.min(diag_times))
    ratio = one_diag / one_sim
    fits = 1 + sum(len(r) for r in diagnosis.rounds)
    print(f"run: {run.name}, {run.duration:.0f} s, {len(run.time)} samples; hidden: current + drag")
    print(f"selected: {', '.join(diagnosis.selected) or 'nothing'}")
    print(f"candidates: {len(diagnosis.candidates) + len(diagnosis.not_identifiable)} "
          f"({', '.join(diagnosis.settings.effects)})")
    print(f"fits: {fits} (nominal, {len(diagnosis.candidates)} candidates, "
          f"{sum(len(r) for r in diagnosis.rounds[1:])} stepwise); model evaluations: {diagnosis.simulations}")
    print(f"compiled steps build/load and a first diagnosis (once): {build:.2f} s")
    print(f"one accurate simulation (CVODES): {one_sim * 1e3:.1f} ms (best of {len(sim_times)})")
    print(f"full diagnosis: {one_diag:.2f} s (best of {len(diag_times)})")
    print(f"ratio: {ratio:.1f} simulations (target <= {TARGET:g}): {'MET' if ratio <= TARGET else 'NOT MET'}")
    fits_pruned = 1 + sum(len(r) for r in pruned.rounds)
    print(f"significant-only stepwise (--significant-only, {fits_pruned} fits, "
          f"selected {', '.join(pruned.selected)}): {np.min(pruned_times):.2f} s, "
          f"ratio {np.min(pruned_times) / one_sim:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
