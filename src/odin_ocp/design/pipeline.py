"""One problem from file to schedule: the direct solve, then the switching-time schedule.

:func:`solve_single` is what ``odin-ocp solve`` runs for a problem without legs
(:mod:`odin_ocp.design.legs` runs it once per leg); :func:`write_figures` draws the
figures the command leaves in its result directory (the node CSV is
:meth:`odin_ocp.design.solution.DirectResult.to_csv`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def write_figures(stage: Path, name: str, vehicle, direct_result=None, schedule=None, trajectory=None,
                  extra_series=(), marks=None) -> None:
    """states.png, thrusts.png, xy.png of a direct result and/or a schedule's re-simulation."""
    from ..common.plots import Series, is_planar, save_figure, states_figure, thrusts_figure, xy_figure

    series = []
    if direct_result is not None:
        series.append(Series("direct (nodes)", direct_result.time, direct_result.states, style="-."))
        if direct_result.resim is not None:
            series.append(Series("direct, CVODES re-simulation", direct_result.resim.time,
                                 direct_result.resim.states, style=":"))
    if trajectory is not None:
        series.append(Series("schedule, CVODES re-simulation", trajectory.time, trajectory.states, style="-"))
    series.extend(extra_series)
    limits = (vehicle.thrust_forward, vehicle.thrust_reverse)
    if trajectory is not None:
        wrench_time, wrench = trajectory.time, trajectory.wrench
        thrust_time = np.append(schedule.start_times, schedule.total_duration)
        thrusts = schedule.thrusts(vehicle)
        thrusts = np.vstack([thrusts, thrusts[-1]])
    else:
        wrench_time = direct_result.time
        wrench = np.vstack([direct_result.wrench, direct_result.wrench[-1]])
        thrust_time = direct_result.time
        thrusts = np.vstack([direct_result.thrusts, direct_result.thrusts[-1]])
    save_figure(states_figure(series, wrench_time, wrench, title=f"{name} ({vehicle.name})"), stage / "states.png")
    save_figure(thrusts_figure(thrust_time, thrusts, limits, title=name), stage / "thrusts.png")
    if any(is_planar(s.states) for s in series) or marks is not None:
        save_figure(xy_figure(series, title=name, marks=marks), stage / "xy.png")


def solve_single(problem, model, with_schedule: bool = True, progress=None):
    """Direct solution, and the switching-time schedule; returns (report, direct, switching)."""
    from .direct import FAST_OPTIONS, DirectTranscription
    from .switching import switching_schedule

    started = time.perf_counter()
    # A full 12-state NLP takes ~8 s to build as one SX graph with its exact Hessian;
    # an MX map of one interval with a limited-memory Hessian builds in ~0.1 s and solves
    # in ~3 s. Pure motions (two states) keep the exact Hessian: ~15 iterations.
    if problem.pure:
        direct = DirectTranscription(problem, model)
    else:
        direct = DirectTranscription(problem, model, ipopt_options=FAST_OPTIONS, backend="map")
    if progress:
        progress(f"{problem.name}: NLP built ({time.perf_counter() - started:.1f} s), solving")
    result = direct.solve()
    if progress:
        progress(f"{problem.name}: direct T = {result.final_time:.6f} s ({result.iterations} iterations, "
                 f"{result.solve_seconds:.2f} s)")
    switching = None
    if with_schedule and problem.schedule.enabled and problem.objective == "time":
        switching = switching_schedule(direct, result)
        if progress:
            progress(f"{problem.name}: schedule T = {switching.final_time:.6f} s, "
                     f"{len(switching.schedule.arcs)} arcs")
    ok = result.success and (switching is None or switching.success)
    report = {"problem": problem.name, "status": "solved" if ok else "failed", "direct": result.report}
    if switching is not None:
        report["schedule"] = switching.report
    report["vehicle"] = problem.vehicle.name
    report["tolerance"] = vars(problem.tolerance)
    report["wall_seconds"] = time.perf_counter() - started
    if not ok:
        report["failure"] = _failure_text(problem, result, switching)
    return report, result, switching


def _failure_text(problem, result, switching) -> str:
    tol = problem.tolerance
    if not result.success:
        e = result.resim_final_error
        return (f"direct solution re-simulated misses the target: {e['position']:.4g} m, {e['attitude']:.4g} deg, "
                f"{e['velocity']:.4g} m/s (tolerance {tol.position:g} m, {tol.attitude:g} deg, {tol.velocity:g} m/s)")
    e = switching.resim_final_error
    return (f"schedule re-simulated misses the target: {e['position']:.4g} m, {e['attitude']:.4g} deg, "
            f"{e['velocity']:.4g} m/s (tolerance {tol.position:g} m, {tol.attitude:g} deg, {tol.velocity:g} m/s)")
