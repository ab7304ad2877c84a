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
        solution = solve(problem, schedule=not args.no_schedule, parallel=not args.serial, progress=progress)
        with output_directory(args, out) as stage:
            solution.save(stage, figures=not args.no_figures, worker=figures)
    print(solution.summary())
    print(f"wrote {out}/report.json")
    if not solution.success:
        print(f"odin-ocp solve: error: {solution.report.get('failure', 'solution failed its checks')}", file=sys.stderr)
        return 1
    return 0
