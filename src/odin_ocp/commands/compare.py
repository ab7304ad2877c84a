"""Compare the model with a measured run, as the seed does: experimental against
pre-theoretical (the planned wrench) and post-theoretical (the applied thrusts or volts).

Prints per-channel RMSE, fit % (MATLAB compare, free run), largest and final errors,
where the model fails in plain words and the residual signatures that fired; writes
DIR/compare.json (docs/spec.md section 9), DIR/metrics.csv, DIR/residuals.csv and the figures
DIR/states.png, inputs.png, residuals.png, xy.png. Positions in m, angles in deg.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import (add_attitude_argument, add_effect_file_argument, add_out_argument, add_vehicle_argument,
                      load_run_vehicle_option, output_directory)


#: ``--vehicle`` default of the commands that read a run (docs/spec.md section 5).
RUN_VEHICLE = ("the vehicle the run records (# vehicle: and # vehicle_file:, docs/spec.md section 5), "
               "else the shipped ODIN")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", metavar="RUN", help="run file (CSV, docs/spec.md section 5)")
    add_vehicle_argument(parser, RUN_VEHICLE)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "report and figures (default: results/compare_<run name>)")
    parser.add_argument("--no-figures", action="store_true", help="write the JSON and CSV only")
    parser.add_argument("--no-signatures", action="store_true", help="skip the residual-signature checks")
    add_attitude_argument(parser)


def run(args: argparse.Namespace) -> int:
    from ..api import compare
    from ..validation.runs.run_file import read_run

    run_data = read_run(args.run)
    vehicle = load_run_vehicle_option(args, [run_data])
    comparison = compare(run_data, vehicle, signatures=not args.no_signatures, attitude=args.attitude)
    out = Path(args.out) if args.out else Path("results") / f"compare_{run_data.name}"
    with output_directory(args, out) as stage:
        comparison.save(stage, figures=not args.no_figures)
    print(comparison.summary())
    print(f"wrote {out}/compare.json, metrics.csv, residuals.csv" + ("" if args.no_figures else " and figures"))
    return 0 if comparison.success else 1
