"""Solve a minimum-time problem and derive an implementable thrust schedule.

Direct multiple shooting (Ipopt, free final time, piecewise-constant controls), an
accurate CVODES re-simulation of its controls, then (unless --no-schedule) the
switching-time stage: a few constant-thrust arcs whose durations and levels are
optimised and re-simulated again. A problem file with 'legs' is solved leg by leg
and joined into one schedule.

Writes DIR (default results/<problem>): report.json (docs/spec.md section 8), nodes.csv
(node times, states in degrees, controls per interval), schedule.yaml, figures
states.png, thrusts.png and xy.png. Exit 1, with report.json saying "failed", when a
re-simulation misses the problem's tolerance; an Ipopt failure writes nothing.
With --voltage V (or the problem's 'voltage:') the thrust limits are what the vehicle's
command tables give at V, and the schedule records V for export.

With --uncertainty (a vehicle whose file has a fit's 'fitted:' record) the report adds the
"uncertainty" block (docs/spec.md section 8): the optimal time and switching times +- their
standard deviations, the end-state miss of the schedule held, first order and by a Monte
Carlo of --samples draws of the fit's distribution, and the parameters ranked by their share
of the miss variance; DIR/uncertainty.png draws the samples' end points. With --robust P the
report adds the "robust" block and schedule.yaml is the robust schedule: one set of commands
that reaches the tolerance with probability P (docs/solving.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .options import (add_effect_file_argument, add_out_argument, add_vehicle_argument, output_directory,
                      positive_number, problem_vehicle_option)


def interval_count(text: str) -> int:
    """``--intervals N``: an integer of at least 2 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer of at least 2, got {text!r}") from None
    if value < 2:
        raise argparse.ArgumentTypeError(f"must be an integer of at least 2, got {value}")
    return value


def sample_count(text: str) -> int:
    """``--samples N``: an integer of at least 10 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer of at least 10, got {text!r}") from None
    if value < 10:
        raise argparse.ArgumentTypeError(f"must be an integer of at least 10, got {value}")
    return value


def probability(text: str) -> float:
    """``--robust P``: a probability strictly between 0 and 1 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a probability between 0 and 1, got {text!r}") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"must be a probability between 0 and 1 (exclusive), got {value:g}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", metavar="PROBLEM", help="problem file (YAML, kind: problem)")
    add_vehicle_argument(parser)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "results (default: results/<problem name>)")
    parser.add_argument("--voltage", type=positive_number, default=None, metavar="V",
                        help="battery supply voltage: thrust limits from the vehicle's command tables at V "
                             "(at most the vehicle file's); overrides the problem's 'voltage'")
    parser.add_argument("--intervals", type=interval_count, default=None, help="override the problem's N")
    parser.add_argument("--no-schedule", action="store_true", help="stop after the direct solution")
    parser.add_argument("--no-figures", action="store_true", help="write report, CSV and schedule only")
    parser.add_argument("--uncertainty", action="store_true",
                        help="error bars from the vehicle file's fit (its 'fitted:' covariance): first order and "
                             "Monte Carlo (report 'uncertainty', uncertainty.png)")
    parser.add_argument("--samples", type=sample_count, default=None, metavar="N",
                        help="Monte Carlo samples of --uncertainty / --robust (default 300; --robust: 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the Monte Carlo samples (default 0)")
    parser.add_argument("--robust", type=probability, default=None, metavar="P",
                        help="design one schedule that reaches the tolerance with probability P under the fit's "
                             "distribution (implies --uncertainty; schedule.yaml is the robust one)")
    parser.add_argument("--serial", action="store_true",
                        help="everything in this process (default: with two or more cores, the second local "
                             "solve and the figures run in forked processes; same results)")


def run(args: argparse.Namespace) -> int:
    from ..common.interrupts import raise_if_interrupted
    from ..model.dynamics import OdinModel
    from ..common.fileio import write_json
    from ..design.pipeline import figure_worker, solve_single, write_figures
    from ..design.problem import LegsProblem, load_problem

    vehicle = problem_vehicle_option(args)
    problem = load_problem(args.problem, vehicle, voltage=args.voltage)
    out = Path(args.out) if args.out else Path("results") / problem.name
    if args.uncertainty or args.robust is not None:
        from ..common.errors import OdinError
        from ..model.fitted import fitted_distribution

        if isinstance(problem, LegsProblem):
            raise OdinError(f"{args.problem}: --uncertainty and --robust take a problem without legs")
        fitted_distribution(problem.vehicle)  # before solving: a vehicle without a fit is refused at once

    def progress(message):
        raise_if_interrupted()  # Ctrl-C that Ipopt swallowed ends the solve at its next stage
        print(message, file=sys.stderr, flush=True)

    parallel = not args.serial
    # Started first, so that matplotlib is imported while the solver runs.
    with figure_worker(parallel and not args.no_figures) as figures:
        if isinstance(problem, LegsProblem):
            from ..design.legs import solve_legs, write_legs_results

            if args.intervals:
                problem = LegsProblem(problem.name, tuple(leg.with_intervals(args.intervals) for leg in problem.legs),
                                      problem.rest, problem.description, problem.source)
            model = OdinModel(problem.vehicle)
            legs = solve_legs(problem, model, progress=progress, parallel=parallel)
            with output_directory(args, out) as stage:
                write_legs_results(stage, legs, figures=not args.no_figures, worker=figures)
            report = legs.report
        else:
            if args.intervals:
                problem = problem.with_intervals(args.intervals)
            model = OdinModel(problem.vehicle)
            report, result, switching = solve_single(problem, model, not args.no_schedule, progress,
                                                      parallel=parallel)
            uncertain = _uncertainty(args, problem, model, report, result, switching, parallel, progress)
            with output_directory(args, out) as stage:
                (stage / "nodes.csv").write_text(result.to_csv())
                if switching is not None:
                    (uncertain[0] if uncertain else switching.schedule).save(stage / "schedule.yaml")
                write_json(stage / "report.json", report)
                if uncertain and not args.no_figures:
                    from ..common.plots import save_figure
                    from ..studies.robust import end_points_figure

                    save_figure(end_points_figure(problem, uncertain[1], f"{problem.name}: end points of "
                                                  f"{report['uncertainty']['samples']} parameter samples"),
                                stage / "uncertainty.png")
                if not args.no_figures:
                    write_figures(stage, problem.name, problem.vehicle, result,
                                  switching.schedule if switching else None,
                                  switching.resim if switching else None, worker=figures)
    direct = report["direct"]
    print(f"{report['problem']}: {report['status']}; direct T = {direct['final_time']:.6f} s "
          f"({direct['ipopt_status']}, {direct['iterations']} iterations, {direct['solve_seconds']:.2f} s)")
    if "schedule" in report:
        s = report["schedule"]
        print(f"schedule: T = {s['final_time']:.6f} s, {s['arcs']} arcs, switchings {s['switchings']}, "
              f"re-simulation miss {s['resim_final_error']['position'] * 100:.3f} cm")
    _print_uncertainty(report)
    for warning in report.get("warnings", []):
        print(f"odin-ocp solve: warning: {warning}", file=sys.stderr)
    print(f"wrote {out}/report.json")
    if report["status"] != "solved":
        print(f"odin-ocp solve: error: {report.get('failure', 'solution failed its checks')}", file=sys.stderr)
        return 1
    return 0


def _uncertainty(args, problem, model, report, result, switching, parallel: bool, progress):
    """(schedule to write, end points) of --uncertainty / --robust, their blocks put in ``report``;
    None without either."""
    from ..common.errors import OdinError

    if not (args.uncertainty or args.robust is not None):
        return None
    if switching is None or report["status"] != "solved":
        raise OdinError(f"{args.problem}: --uncertainty and --robust need a solved switching-time schedule "
                        f"(not --no-schedule, and the solve must succeed)")
    from ..studies.robust import uncertainty_report

    samples = args.samples or (1000 if args.robust is not None else 300)
    progress(f"{problem.name}: uncertainty from the fit's covariance, {samples} Monte Carlo samples")
    blocks, schedule, points = uncertainty_report(problem, model, result, switching, samples, args.seed,
                                                  args.robust, workers=None if parallel else 1)
    report.update(blocks)
    return schedule, points


def _print_uncertainty(report: dict) -> None:
    block = report.get("uncertainty")
    if block:
        t, miss, mc = block["final_time"], block["miss"]["position"], block["monte_carlo"]
        print(f"uncertainty: T = {t['value']:.4f} +- {t['std']:.4f} s; end position std {miss['std'] * 100:.3f} cm "
              f"(first order), {mc['position_std'] * 100:.3f} cm (Monte Carlo, {block['samples']} samples, "
              f"{mc['seconds']:.2f} s); within tolerance {mc['p_within_tolerance']:.1%}")
    robust = report.get("robust")
    if robust:
        print(f"robust (P = {robust['probability']:g}): T = {robust['final_time']:.4f} s against "
              f"{robust['nominal_final_time']:.4f} s; within tolerance {robust['p_within_tolerance']:.1%} against "
              f"{robust['nominal_p_within_tolerance']:.1%} ({robust['samples']} fresh samples, "
              f"{robust['scenarios']} scenarios, {robust['solve_seconds']:.1f} s)")
