"""Fit named effects to measured runs and write a vehicle file with them added.

The effects (docs/spec.md section 6 names) are fitted by weighted least squares over
all the runs at once, on top of the vehicle given with --vehicle (whose own effects
stay in), added one at a time in the order a diagnosis adds them, so that fit and
diagnose give the same numbers for the same effects. Only the parameters the runs
determine are fitted; the others keep their values and are listed. Channels the sensor
checks distrust (a fused attitude the rates do not integrate to) are left out, as diagnose
leaves them out, and named on stderr (--trust-all, --channels). An effect the runs
do not support (it lowers the BIC by less than 10) is left out and named on stderr; a
fit that stops before converging writes nothing (exit 1). Inputs beyond the vehicle's
limits and fitted values that are not physics (at a bound, or outside what the physics
allows) are warned about on stderr. The vehicle is the one the runs record (or
--vehicle, which must be the same vehicle). The vehicle file written holds the effects
and, under 'fitted', the list of fits that made it (the earlier ones of a refitted
vehicle kept), each with its date, values, standard errors, their correlation (what
solve --uncertainty reads, docs/spec.md section 8) and runs; every other
command takes it with --vehicle.

Grey box (docs/validation.md, "Real runs"): --param NAME fits a vehicle parameter by its
docs/spec.md section 10 name (drag.linear.roll, inertia.pitch, cb_offset.z ...) from the
vehicle's value, --grey-box every one the fitted channels depend on (rates and angles: the
rotational ones; body velocities and positions: the translational ones, docs/spec.md section 14:
with --attitude auto, runs whose rotation cannot be simulated are fitted with the translation
driven by the measured attitude, over 20-s segments); the parameters
are refined together first, then the effects added on top, and the fitted values are
written into the vehicle's own fields. --segments S fits segments of about S s restarted
from the measured state (multiple shooting), --loss huber weighs outliers linearly,
--channels picks the channels fitted; with --segments or --validate RUN... the free-run
fit % of the fitted and the left-out runs is printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .options import (add_effect_file_argument, add_fit_arguments, add_out_argument, add_vehicle_argument,
                      load_run_vehicle_option, output_directory)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", metavar="RUN", nargs="+", help="run file(s) (CSV, docs/spec.md section 5)")
    parser.add_argument("--effect", metavar="NAME", action="append", default=[],
                        help="effect to fit (repeat for several): a built-in of docs/spec.md "
                             "section 6 (drag, current, thruster_gain, ...) or a user effect's name; "
                             "--effect, --param or --grey-box is required")
    add_fit_arguments(parser, "fitted")
    add_vehicle_argument(parser)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "fitted vehicle file DIR/fitted_vehicle.yaml "
                                   "(default: results/fit_<first run name>)")


def run(args: argparse.Namespace) -> int:
    from ..api import fit
    from ..validation.runs.run_file import read_run

    runs = [read_run(path) for path in args.runs]
    vehicle = load_run_vehicle_option(args, runs)
    result = fit(runs, effects=args.effect, params=args.params, vehicle=vehicle, validate=args.validate,
                 grey_box=args.grey_box, segments=args.segments, loss=args.loss, channels=args.channels,
                 trust_all=args.trust_all, attitude=args.attitude, parallel=True,
                 progress=lambda line: print(f"odin-ocp fit: {line}", file=sys.stderr))
    out = Path(args.out) if args.out else Path("results") / f"fit_{runs[0].name}"
    with output_directory(args, out) as stage:
        result.save(stage / "fitted_vehicle.yaml", directory=out)
    print(result.summary())
    print(f"wrote {out / 'fitted_vehicle.yaml'}")
    return 0
