"""Solve a minimum-time problem and derive an implementable thrust schedule.

Direct multiple shooting (Ipopt, free final time, piecewise-constant controls), an
accurate CVODES re-simulation of its controls, then (unless --no-schedule) the
switching-time stage: a few constant-thrust arcs whose durations and levels are
optimised and re-simulated again. A problem file with 'legs' is solved leg by leg
and joined into one schedule.

Writes DIR (default results/<problem>): report.json (SPEC section 8), nodes.csv
(node times, states in degrees, controls per interval), schedule.yaml, figures
states.png, thrusts.png and xy.png. Exit 1, with report.json saying "failed", when a
re-simulation misses the problem's tolerance; an Ipopt failure writes nothing.
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from pathlib import Path

import numpy as np

from ..cli import add_out_argument, add_vehicle_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", metavar="PROBLEM", help="problem file (YAML, kind: problem)")
    add_vehicle_argument(parser)
    add_out_argument(parser, None, "results (default: results/<problem name>)")
    parser.add_argument("--intervals", type=int, default=None, help="override the problem's N")
    parser.add_argument("--no-schedule", action="store_true", help="stop after the direct solution")
    parser.add_argument("--no-figures", action="store_true", help="write report, CSV and schedule only")


def nodes_csv(result) -> str:
    """Node times, states (angles in degrees) and the controls of the interval each node starts."""
    from ..dynamics import ANGLE_STATES, STATE_NAMES
    from ..thrusters import THRUST_NAMES, WRENCH_NAMES

    states = result.states.copy()
    states[:, ANGLE_STATES] = np.degrees(states[:, ANGLE_STATES])
    n = len(result.controls)
    inputs = np.vstack([np.hstack([result.thrusts, result.wrench]), np.full((1, 14), np.nan)])
    buffer = io.StringIO()
    buffer.write(",".join(["t", *STATE_NAMES, *THRUST_NAMES, *WRENCH_NAMES]) + "\n")
    np.savetxt(buffer, np.hstack([result.time[:, None], states, inputs[: n + 1]]), delimiter=",",
               fmt="%.10g")
    return buffer.getvalue().replace("nan", "")


def write_figures(stage: Path, name: str, vehicle, direct_result=None, schedule=None, trajectory=None,
                  extra_series=(), marks=None) -> None:
    """states.png, thrusts.png, xy.png of a direct result and/or a schedule's re-simulation."""
    from ..plots import Series, is_planar, save_figure, states_figure, thrusts_figure, xy_figure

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
    from ..direct import FAST_OPTIONS, DirectTranscription
    from ..switching import switching_schedule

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


def run(args: argparse.Namespace) -> int:
    from ..dynamics import OdinModel
    from ..fileio import staged_directory, write_json
    from ..problem import LegsProblem, load_problem
    from ..vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle) if args.vehicle else None
    problem = load_problem(args.problem, vehicle)
    out = Path(args.out) if args.out else Path("results") / problem.name

    def progress(message):
        print(message, file=sys.stderr, flush=True)

    if isinstance(problem, LegsProblem):
        from ..legs import solve_legs, write_legs_results

        if args.intervals:
            problem = LegsProblem(problem.name, tuple(leg.with_intervals(args.intervals) for leg in problem.legs),
                                  problem.rest, problem.description, problem.source)
        model = OdinModel(problem.vehicle)
        legs = solve_legs(problem, model, progress=progress)
        with staged_directory(out) as stage:
            write_legs_results(stage, legs, figures=not args.no_figures)
        report = legs.report
    else:
        if args.intervals:
            problem = problem.with_intervals(args.intervals)
        model = OdinModel(problem.vehicle)
        report, result, switching = solve_single(problem, model, not args.no_schedule, progress)
        with staged_directory(out) as stage:
            (stage / "nodes.csv").write_text(nodes_csv(result))
            if switching is not None:
                switching.schedule.save(stage / "schedule.yaml")
            write_json(stage / "report.json", report)
            if not args.no_figures:
                write_figures(stage, problem.name, problem.vehicle, result,
                              switching.schedule if switching else None,
                              switching.resim if switching else None)
    direct = report["direct"]
    print(f"{report['problem']}: {report['status']}; direct T = {direct['final_time']:.6f} s "
          f"({direct['ipopt_status']}, {direct['iterations']} iterations, {direct['solve_seconds']:.2f} s)")
    if "schedule" in report:
        s = report["schedule"]
        print(f"schedule: T = {s['final_time']:.6f} s, {s['arcs']} arcs, switchings {s['switchings']}, "
              f"re-simulation miss {s['resim_final_error']['position'] * 100:.3f} cm")
    print(f"wrote {out}/report.json")
    if report["status"] != "solved":
        print(f"odin-ocp solve: error: {report.get('failure', 'solution failed its checks')}", file=sys.stderr)
        return 1
    return 0
