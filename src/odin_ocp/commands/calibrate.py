"""Find the parameter value that makes the model match an observation.

SOURCE is a schedule (YAML or CSV) with --target STATE=VALUE (positions in m, angles
in degrees, at the end of the schedule or at --at T), or a measured run (CSV, or
--run) whose last sample of the --target channels is matched (give the channel
names only, e.g. --target x). The seed's surge question:

    odin-ocp calibrate problems/surge_15N.yaml --param drag.surge --target x=4

Prints the calibrated value, the simulated final value before and after, and how
much the answer moves per unit of observation error; --json prints the report. With
--out DIR, writes DIR/calibration.json (the report) and DIR/calibration.png (the target
states over time, nominal and calibrated, with the observation marked).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from .options import (add_effect_file_argument, add_out_argument, add_vehicle_argument, load_run_vehicle_option,
                      load_vehicle_option, output_directory, positive_number)

ANGLES = ("phi", "theta", "psi", "p", "q", "r")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", metavar="SOURCE", help="schedule file (YAML/CSV) or run file (CSV)")
    parser.add_argument("--run", action="store_true", help="SOURCE is a run file (detected from a 't' column)")
    parser.add_argument("--param", action="append", required=True, metavar="NAME",
                        help="parameter to adjust (docs/spec.md section 10 name, e.g. drag.surge); repeatable")
    parser.add_argument("--target", action="append", required=True, metavar="STATE[=VALUE]",
                        help="observed final value, e.g. x=4 (m) or psi=90 (deg); for a run only the "
                             "channel name (its measurement is used); repeatable")
    parser.add_argument("--at", type=positive_number, default=None, metavar="T",
                        help="time of the observation, s (default: end of the schedule / last sample)")
    parser.add_argument("--bracket", default=None, metavar="LO:HI",
                        help="interval holding the answer, e.g. 0.5:3 or -0.5:0.5 (one parameter; default: found "
                             "from a Newton step)")
    add_vehicle_argument(parser, "for a run, the vehicle it records (# vehicle: and # vehicle_file:, docs/spec.md "
                                 "section 5), else the shipped ODIN")
    add_effect_file_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    add_out_argument(parser, None, "report and figure (default: none written)")
    parser.add_argument("--no-figures", action="store_true", help="with --out: write the report only")


def _parse_targets(items: list[str], need_values: bool) -> dict[str, float | None]:
    from ..common.errors import OdinError
    from ..model.dynamics import STATE_NAMES

    targets: dict[str, float | None] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if name not in STATE_NAMES:
            raise OdinError(f"--target {item}: unknown state '{name}' (known: {' '.join(STATE_NAMES)})")
        if name in targets:
            raise OdinError(f"--target {item}: state '{name}' is given twice; give each target once")
        if not sep:
            if need_values:
                raise OdinError(f"--target {item}: give STATE=VALUE (e.g. x=4) for a schedule")
            targets[name] = None
            continue
        try:
            number = float(value)
        except ValueError:
            raise OdinError(f"--target {item}: '{value}' is not a number") from None
        if not math.isfinite(number):
            raise OdinError(f"--target {item}: '{value}' is not a finite number")
        targets[name] = math.radians(number) if name in ANGLES else number
    return targets


def _bracket(text: str | None) -> tuple[float, float] | None:
    """``--bracket LO:HI`` as a pair of numbers."""
    from ..common.errors import OdinError

    if not text:
        return None
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise OdinError(f"--bracket {text}: expected LO:HI") from None
    return lo, hi


def run(args: argparse.Namespace) -> int:
    from ..api.studies import calibrate, is_run_file
    from ..common.errors import OdinError

    source = Path(args.source)
    if not source.exists():
        raise OdinError(f"{source}: no such file")
    is_run = args.run or is_run_file(source)
    targets = _parse_targets(args.target, need_values=not is_run)
    if is_run:
        from ..validation.runs.run_file import read_run

        recorded = read_run(source)
        calibration = calibrate(recorded, args.param, targets, load_run_vehicle_option(args, [recorded]),
                                at=args.at, bracket=_bracket(args.bracket))
    else:
        calibration = calibrate(source, args.param, targets, load_vehicle_option(args), at=args.at,
                                bracket=_bracket(args.bracket), run=False)
    if args.json:
        json.dump(calibration.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(calibration.summary())
    if args.out is not None:
        with output_directory(args, args.out) as stage:
            calibration.save(stage, figures=not args.no_figures)
        print(f"wrote {args.out}/calibration.json" + ("" if args.no_figures else " and calibration.png"),
              file=sys.stderr if args.json else sys.stdout)
    if not calibration.result.success:
        raise OdinError(f"calibration did not converge ({calibration.result.method})")
    return 0
