"""Simulate a thrust schedule with the accurate (CVODES) simulator.

Writes DIR/trajectory.csv (t x y z phi theta psi u v w p q r; angles in degrees,
rates in deg/s), DIR/states.png (six states and the applied wrench) and, for
planar motions, DIR/xy.png; prints the duration and the final state. A schedule
that solve wrote is flown from the state it was designed from (designed_for.initial),
any other from rest at the origin.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import (SCHEDULE_VEHICLE, add_effect_file_argument, add_out_argument, add_vehicle_argument,
                      output_directory, positive_number)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("schedule", metavar="SCHEDULE", help="schedule file (YAML or CSV)")
    add_vehicle_argument(parser, SCHEDULE_VEHICLE)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "trajectory and figures (default: results/<schedule name>)")
    parser.add_argument("--dt", type=positive_number, default=0.05, help="output grid spacing, s (default 0.05)")
    parser.add_argument("--method", choices=("cvodes", "rk4"), default="cvodes",
                        help="integrator (default: cvodes, the accurate one)")
    parser.add_argument("--no-figures", action="store_true", help="write the CSV only")


def run(args: argparse.Namespace) -> int:
    from ..api import simulate

    trajectory = simulate(args.schedule, args.vehicle, dt=args.dt, method=args.method, effect_files=args.effect_files)
    out = Path(args.out) if args.out else Path("results") / trajectory.info["schedule"]
    with output_directory(args, out) as stage:
        trajectory.save(stage, figures=not args.no_figures)
    print(trajectory.summary())
    print(f"wrote {out}/trajectory.csv")
    return 0
