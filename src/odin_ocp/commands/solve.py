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

from ..design.problem import MAX_STEPS
from .options import (add_effect_file_argument, add_out_argument, add_vehicle_argument, output_directory,
                      positive_number, problem_vehicle_option)


def _integer_at_least(minimum: int, option: str, maximum: int | None = None):
    """argparse type of ``option``: an integer of at least ``minimum`` (and at most ``maximum``)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer of at least {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer of at least {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"must be an integer from {minimum} to {maximum:,} (a solve of more "
                                             f"intervals takes hours), got {value:,}")
        return value

    parse.__doc__ = f"``{option}``: an integer of at least {minimum} (argparse type)."
    return parse


interval_count = _integer_at_least(2, "--intervals N", MAX_STEPS)
sample_count = _integer_at_least(10, "--samples N")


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
    from ..api.design import load, solve
    from ..common.interrupts import raise_if_interrupted
    from ..design.pipeline import figure_worker

    problem = load(args.problem, problem_vehicle_option(args), voltage=args.voltage, intervals=args.intervals)
    out = Path(args.out) if args.out else Path("results") / problem.name

    def progress(message):
        raise_if_interrupted()  # Ctrl-C that Ipopt swallowed ends the solve at its next stage
        print(message, file=sys.stderr, flush=True)

    # Started first, so that matplotlib is imported while the solver runs.
    with figure_worker(not args.serial and not args.no_figures) as figures:
        solution = solve(problem, schedule=not args.no_schedule, parallel=not args.serial, progress=progress,
                         uncertainty=args.uncertainty, samples=args.samples, seed=args.seed, robust=args.robust)
        with output_directory(args, out) as stage:
            solution.save(stage, figures=not args.no_figures, worker=figures)
    print(solution.summary())
    print(f"wrote {out}/report.json")
    if not solution.success:
        print(f"odin-ocp solve: error: {solution.report.get('failure', 'solution failed its checks')}", file=sys.stderr)
        return 1
    return 0
