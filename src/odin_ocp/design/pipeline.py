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


#: Interval length (s) beyond which a solve is warned to be long: the motions the
#: transcription is tuned for take 0.1-0.2 s per interval at N = 100.
LONG_INTERVAL = 2.0


def solve_single(problem, model, with_schedule: bool = True, progress=None):
    """Direct solution, and the switching-time schedule; returns (report, direct, switching).

    Pure motions (two states) solve with the exact Hessian from the bang-bang guess
    (~15 iterations). Full 12-state problems run
    :meth:`~odin_ocp.design.direct.DirectTranscription.solve_quasi_newton_first` (a
    limited-memory phase, then the exact Hessian to ``Solve_Succeeded``) and the exact
    Hessian from the same guess: two local optima, the better reported, the schedule read
    off both and the faster kept. All on the compiled derivative blocks (docs/solving.md). A stop at Ipopt's acceptable level is kept in the
    report (``ipopt_status``, ``warnings``) and never passes as a clean solve.
    """
    from .direct import DirectTranscription

    started = time.perf_counter()
    direct = DirectTranscription(problem, model)
    guess = direct.bang_bang_guess()
    horizon = direct.guess_final_time(guess)
    if progress:
        progress(f"{problem.name}: NLP built ({time.perf_counter() - started:.1f} s), solving")
        if horizon / problem.intervals > LONG_INTERVAL:
            progress(f"{problem.name}: warning: the bang-bang guess takes {horizon:.4g} s, "
                     f"{horizon / problem.intervals:.3g} s per interval at N = {problem.intervals}: expect a "
                     f"long solve (minutes) or a failure; a shorter motion or more --intervals helps")
    candidates = []
    if problem.pure:
        result = direct.solve(initial_guess=guess)
    else:
        result = direct.solve_quasi_newton_first(initial_guess=guess)
    if progress:
        progress(f"{problem.name}: direct T = {result.final_time:.6f} s ({result.ipopt_status}, "
                 f"{result.iterations} iterations, {result.solve_seconds:.2f} s)")
    schedule_wanted = with_schedule and problem.schedule.enabled and problem.objective == "time"
    candidates.append(result)
    if not problem.pure:
        # The NLP is not convex: the exact Hessian from the same guess reaches another local
        # optimum, better on surge_6dof_4m (10.4605 s against 10.4709 s), and its arcs can
        # carry the faster schedule (bench_surge_6dof: 17.3272 s against 17.3486 s;
        # docs/solving.md). Both are solved; the best direct optimum is reported, the
        # fastest schedule kept.
        other = direct.solve(initial_guess=guess, raise_on_failure=False)
        if other.success and other.ipopt_status == "Solve_Succeeded":
            candidates.append(other)
            if progress:
                progress(f"{problem.name}: second direct optimum T = {other.final_time:.6f} s "
                         f"({other.ipopt_status}, {other.iterations} iterations)")
        clean = [c for c in candidates if c.success and c.ipopt_status == "Solve_Succeeded"] or candidates
        result = min(clean, key=lambda c: c.final_time)
    switching = None
    if schedule_wanted:
        switching = _fastest_schedule(direct, candidates)
        switching.direct_final_time = result.final_time
        if progress:
            progress(f"{problem.name}: schedule T = {switching.final_time:.6f} s, "
                     f"{len(switching.schedule.arcs)} arcs ({switching.ipopt_status}, "
                     f"{switching.solve_seconds:.2f} s)")
    ok = result.success and (switching is None or switching.success)
    report = {"problem": problem.name, "status": "solved" if ok else "failed", "direct": result.report}
    if switching is not None:
        report["schedule"] = switching.report
    report["vehicle"] = problem.vehicle.name
    report["tolerance"] = vars(problem.tolerance)
    report["wall_seconds"] = time.perf_counter() - started
    warnings = [f"{stage}: Ipopt stopped at its acceptable level ({status}), not a clean Solve_Succeeded"
                for stage, status in (("direct", result.ipopt_status),
                                      ("schedule", switching.ipopt_status if switching else None))
                if status == "Solved_To_Acceptable_Level"]
    if warnings:
        report["warnings"] = warnings
    if not ok:
        report["failure"] = _failure_text(problem, result, switching)
    return report, result, switching


def _fastest_schedule(direct, candidates):
    """The fastest successful switching-time schedule read off any of the direct results."""
    from ..common.errors import SolverError
    from .switching import switching_schedule

    best, error = None, None
    for candidate in candidates:
        try:
            stage = switching_schedule(direct, candidate)
        except SolverError as exc:
            error = exc
            continue
        if best is None or (stage.success, -stage.final_time) > (best.success, -best.final_time):
            best = stage
    if best is None:
        raise error
    return best


def _failure_text(problem, result, switching) -> str:
    tol = problem.tolerance
    if not result.success:
        e = result.resim_final_error
        return (f"direct solution re-simulated misses the target: {e['position']:.4g} m, {e['attitude']:.4g} deg, "
                f"{e['velocity']:.4g} m/s (tolerance {tol.position:g} m, {tol.attitude:g} deg, {tol.velocity:g} m/s)")
    e = switching.resim_final_error
    return (f"schedule re-simulated misses the target: {e['position']:.4g} m, {e['attitude']:.4g} deg, "
            f"{e['velocity']:.4g} m/s (tolerance {tol.position:g} m, {tol.attitude:g} deg, {tol.velocity:g} m/s)")
