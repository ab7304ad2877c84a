"""Export a schedule as the per-thruster file a vehicle operator uploads.

For every arc (or, with --rate, every control tick) the file gives the start time,
the duration, the body wrench, every thruster's thrust, the thruster voltages from the
inverse voltage tables of the vehicle file (where it has them) and, with --voltage V,
the PWM pulse widths (pwm_1 ..) from its thrusters' command tables at supply voltage V.
A schedule beyond a thruster's limit, outside its table or beyond what the command table
gives at V is refused, naming the arc and the thruster. Without --vehicle the vehicle the
schedule was designed for is used, and without --voltage the voltage it was designed at;
a vehicle whose command tables are single measured curves gets PWM columns without one.
Format: docs/export.md. Written as DIR/export.csv (or .json); DIR defaults to results/<schedule name>.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .options import (SCHEDULE_VEHICLE, add_effect_file_argument, add_out_argument, add_vehicle_argument,
                      output_directory, positive_number, schedule_vehicle_option)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("schedule", metavar="SCHEDULE", help="schedule file (YAML or CSV)")
    parser.add_argument("--format", choices=("csv", "json"), default="csv", help="file format (default csv)")
    parser.add_argument("--rate", type=positive_number, default=None, metavar="HZ",
                        help="one row per control tick at this rate (default: one row per arc)")
    parser.add_argument("--voltage", type=positive_number, default=None, metavar="V",
                        help="supply voltage: add the PWM pulse widths pwm_1.. from the vehicle's "
                             "command tables (e.g. the T200's) at this voltage (default: the voltage the "
                             "schedule was designed at; none for single measured curves)")
    add_vehicle_argument(parser, SCHEDULE_VEHICLE)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "file export.<format> (default: results/<schedule name>)")


def run(args: argparse.Namespace) -> int:
    from ..design.export import export_schedule
    from ..model.schedule import load_schedule

    schedule = load_schedule(args.schedule)
    vehicle = schedule_vehicle_option(args, schedule)
    voltage = args.voltage if args.voltage is not None else schedule.design_voltage
    table = export_schedule(schedule, vehicle, rate=args.rate, voltage=voltage)
    directory = Path(args.out) if args.out else Path("results") / schedule.name
    out = directory / f"export.{args.format}"
    with output_directory(args, directory) as stage:
        table.save(stage / out.name, args.format)
    print(f"{schedule.name}: {len(table.start)} {table.kind}s, {schedule.total_duration:g} s, vehicle {vehicle.name}")
    if table.rate is not None and table.max_boundary_offset > 1e-9:
        print(f"note: arc boundaries moved by up to {table.max_boundary_offset:.4g} s to fall on a tick")
    for arc, duration in table.dropped_arcs:
        print(f"warning: arc {arc} ({duration:.4g} s) is shorter than half a tick at {table.rate:g} Hz "
              "and no tick holds it; use a higher --rate", file=sys.stderr)
    if table.pwm is None and vehicle.command_tables:
        print(f"note: vehicle {vehicle.name} has PWM command tables: add --voltage V for pwm_1.. columns")
    print(f"wrote {out}")
    return 0
