"""Sensitivity of the optimal time and of the schedule to model parameters.

--local: solve the minimum-time problem once and report dT*/dp for every drag
coefficient (and every --param NAME) from the NLP multipliers, plus the derivative
of the nominal schedule's final state (CVODES forward sensitivities). Prints a table
sorted by influence (elasticity = % change of T* per % change of p) and writes
DIR/sensitivity.json, DIR/sensitivity.csv and DIR/tornado.png. With --json only the
docs/spec.md section 10 report is printed: {"final_time": s, "d_final_time": {name: s/unit}}.

--sweep NAME=LOW:HIGH (once or twice): re-solve the problem for every sample and
re-simulate the nominal schedule under it; writes DIR/sweep.csv, DIR/sweep.json and
DIR/sweep.png. Runs on a local process pool (--workers, default every core) or on a
Dask cluster (--dask-scheduler tcp://host:8786). A sweep estimated to take over an hour
(its first samples timed) is refused with the estimate, unless --allow-long.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .options import (add_effect_file_argument, add_out_argument, add_vehicle_argument, output_directory,
                      problem_vehicle_option)
from .solve import interval_count


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", metavar="PROBLEM", help="problem file (YAML, kind: problem)")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--local", action="store_true", help="local (derivative) sensitivities at the optimum")
    mode.add_argument("--sweep", action="append", metavar="NAME=LOW:HIGH",
                      help="sweep a parameter over a range (repeat for a 2-D map)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME",
                        help="--local: also report this parameter (docs/spec.md section 10 name, or 'all'); repeatable")
    parser.add_argument("--json", action="store_true",
                        help="--local: print only the docs/spec.md section 10 JSON report on stdout")
    parser.add_argument("--check", action="store_true",
                        help="--local: compare with central differences of re-solved problems")
    parser.add_argument("--direct-schedule", action="store_true",
                        help="study the direct solution's piecewise-constant controls, not the "
                             "switching-time schedule")
    parser.add_argument("--intervals", type=interval_count, default=None, metavar="N",
                        help="override the problem's number of intervals")
    samples = parser.add_mutually_exclusive_group()
    samples.add_argument("--samples", type=int, default=None, metavar="N",
                         help="--sweep: N samples (evenly spaced for one parameter, Latin hypercube for two)")
    samples.add_argument("--grid", type=int, default=None, metavar="N", help="--sweep: N x N grid")
    parser.add_argument("--workers", type=int, default=None, metavar="K",
                        help="--sweep: local worker processes (default: every core; 1: this process)")
    parser.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                        help="--sweep: run on this Dask distributed scheduler instead")
    parser.add_argument("--chunk", type=int, default=None, metavar="N",
                        help="--sweep: neighbouring samples per task (default 4)")
    parser.add_argument("--allow-long", action="store_true",
                        help="--sweep: run a sweep estimated to take over an hour (else refused with the "
                             "estimate)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-figures", action="store_true", help="write the data files only")
    add_vehicle_argument(parser)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "results (default: results/<problem>/sensitivity or .../sweep)")


def _load(args):
    from ..common.errors import OdinError
    from ..design.problem import load_problem

    vehicle = problem_vehicle_option(args)
    problem = load_problem(args.problem, vehicle=vehicle)
    if not hasattr(problem, "controls"):
        raise OdinError(f"{args.problem}: sensitivity studies need a single problem (not legs)")
    if args.intervals:
        problem = problem.with_intervals(args.intervals)
    return problem


def _local(args) -> int:
    from ..model.parameters import PARAMETERS
    from ..common.plots import save_figure
    from ..studies.sensitivity import DEFAULT_LOCAL_PARAMETERS, local_sensitivity, tornado_figure

    problem = _load(args)
    extra = list(PARAMETERS) if "all" in args.param else args.param
    names = list(DEFAULT_LOCAL_PARAMETERS) + [n for n in extra if n not in DEFAULT_LOCAL_PARAMETERS]
    study = local_sensitivity(problem, parameters=names, check=args.check,
                              use_switching=not args.direct_schedule)
    out = Path(args.out) if args.out else Path("results") / problem.name / "sensitivity"
    with output_directory(args, out) as stage:
        (stage / "sensitivity.json").write_text(json.dumps(study.to_dict(), indent=2) + "\n")
        (stage / "sensitivity.csv").write_text(study.to_csv())
        if not args.no_figures:
            save_figure(tornado_figure(study), stage / "tornado.png")
    if args.json:
        json.dump(study.spec_report(), sys.stdout)
        sys.stdout.write("\n")
        print(f"wrote {out}/sensitivity.json", file=sys.stderr)
        return 0
    print(f"{problem.name}: T* = {study.final_time:.6f} s (N = {problem.intervals}); "
          f"final state of the {study.schedule_source} schedule")
    print(study.table())
    for note in study.info.values():
        print(f"note: {note}")
    print(f"wrote {out}/sensitivity.json, sensitivity.csv" + ("" if args.no_figures else ", tornado.png"))
    return 0


def _sweep_samples(args):
    """The axes of ``--sweep`` and their samples, the options checked before any work."""
    from ..common.errors import OdinError
    from ..studies import sweep_budget
    from ..studies.sweep import SweepSamples, parse_sweep

    axes = [parse_sweep(text) for text in args.sweep]
    if len({a.name for a in axes}) != len(axes):
        raise OdinError("the same parameter is swept twice")
    if args.workers is not None and args.workers < 1:
        raise OdinError(f"--workers must be at least 1, got {args.workers}")
    if args.chunk is not None and args.chunk < 1:
        raise OdinError(f"--chunk must be at least 1, got {args.chunk}")
    values = SweepSamples(tuple(axes), samples=args.samples, grid=args.grid)
    if values.count <= sweep_budget.MADE_AHEAD:  # its checks, before any work
        values = values.values()  # the samples timed for the estimate are then kept
    if args.intervals:
        raise OdinError("--intervals is not supported with --sweep (set the problem's transcription)")
    return axes, values


def _sweep(args) -> int:
    import os

    from ..common.plots import save_figure
    from ..studies import sweep_budget
    from ..studies.sweep import DEFAULT_CHUNK, run_sweep, sweep_figure

    axes, values = _sweep_samples(args)
    result = run_sweep(args.problem, axes, values, vehicle_path=args.vehicle,
                       workers=args.workers if args.workers is not None else (os.cpu_count() or 1),
                       scheduler=args.dask_scheduler, chunk=args.chunk or DEFAULT_CHUNK,
                       progress=not args.no_progress, use_switching=not args.direct_schedule,
                       time_limit=None if args.allow_long else sweep_budget.SWEEP_TIME_LIMIT)
    out = Path(args.out) if args.out else Path("results") / result.problem / "sweep"
    with output_directory(args, out) as stage:
        (stage / "sweep.csv").write_text(result.to_csv())
        (stage / "sweep.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
        if not args.no_figures:
            save_figure(sweep_figure(result), stage / "sweep.png")
    summary = result.summary()
    print(f"{result.problem}: {summary['samples']} samples of {', '.join(result.names)} on "
          f"{result.executor} ({result.workers} worker{'s' if result.workers != 1 else ''}), "
          f"{result.wall_seconds:.1f} s; nominal T* = {result.nominal_time:.4f} s")
    if summary["final_time_range"]:
        lo, hi = summary["final_time_range"]
        print(f"  T* from {lo:.4f} to {hi:.4f} s; largest miss of the nominal schedule "
              f"{summary['max_miss_position']:.3f} m")
    for row in result.failed:
        values_text = ", ".join(f"{n} = {row[n]:.4g}" for n in result.names)
        print(f"  sample {row['index']} ({values_text}) failed: {row.get('message', '')}", file=sys.stderr)
    print(f"wrote {out}/sweep.csv, sweep.json" + ("" if args.no_figures else ", sweep.png"))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.local:
        return _local(args)
    return _sweep(args)
