"""The worked example of docs/api.md as a script (written by examples/build.py).

Run it from the repository: python examples/api_tour.py
"""

import numpy as np

import odin_ocp

solution = odin_ocp.solve("problems/surge_pure_4m.yaml")
print(f"T* = {solution.final_time:.6f} s")
trajectory = solution.trajectory  # the schedule's accurate re-simulation
print(f"{len(solution.schedule.arcs)} arcs, the switch at {solution.schedule.durations[0]:.6f} s, "
      f"x at the end {trajectory['x'][-1]:.4f} m")
states = trajectory.to_pandas()  # t, x .. r (m, deg, m/s, deg/s), thrusts, wrench

from odin_ocp.demo import HIDDEN, SEED, pool_schedule

pool = pool_schedule(solution.schedule, odin_ocp.load_vehicle())
run = odin_ocp.synthesize(pool, effects=HIDDEN, seed=SEED, name="pool_run")
check = odin_ocp.synthesize(pool, effects=HIDDEN, seed=SEED + 1, name="pool_check")
print(f"{run.name}: {run.duration:g} s, x measured at {np.count_nonzero(np.isfinite(run['x']))} samples")

diagnosis = odin_ocp.diagnose(run, validate=[check])
print("\n".join(diagnosis.headline()))
print(diagnosis.selected)
errors = diagnosis.to_pandas()  # one row per run and channel: RMSE nominal and fitted

result = odin_ocp.fit(run, effects=["current", "drag"], validate=[check])
print(result.summary())
table = result.to_pandas()  # effect, parameter, value, stderr, unit
print(f"drag.surge = {result.params['drag']['surge']:.3f} +- {result.stderr['drag']['surge']:.3f}")

import matplotlib.pyplot as plt

fig, axes = plt.subplots(1, 3, figsize=(15, 4))
solution.plot(ax=axes[0], states=("x",))
run.plot(ax=axes[1], channels=("x", "y"))
result.plot(ax=axes[2])  # RMSE per channel, nominal and fitted
fig.savefig("api_tour.png")
steps = diagnosis.plot()  # the command's rmse_steps.png

import os
from pathlib import Path

data = Path(os.environ.get("ODIN_OCP_SHARED_DATA", "bags"))
logged = odin_ocp.import_log(data / "bluerov-2016" / "yaw_1_2016-04-18-13-44-26.bag",
                             map="problems/bluerov_2016_map.yaml", vehicle="problems/bluerov_2016.yaml")
print(logged.summary().splitlines()[0])
print(f"largest yaw rate {np.nanmax(np.abs(logged['r'])):.1f} deg/s")
comparison = odin_ocp.compare(logged)
metrics = comparison.to_pandas()
print(f"yaw rate fit {comparison.fit_percent()['r']:.1f} %")
