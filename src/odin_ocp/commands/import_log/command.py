"""The arguments of ``odin-ocp import`` and what it prints (the package docstring is its help)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..options import add_out_argument, add_vehicle_argument, output_directory


def _seconds(text: str) -> float:
    """argparse type: a time from the log's start, s (0 or more)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a time in s from the log's start (0 or more), got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("logs", nargs="+", metavar="LOG",
                        help="the log: a ROS 1 bag, a ROS 2 bag (folder, .db3 or .mcap), an ArduSub .BIN or "
                             ".tlog, or rostopic echo -p CSV files (one topic each, named after it, also with a run "
                             "number: wrench_3.csv)")
    parser.add_argument("--map", metavar="MAP.yaml", default=None,
                        help="map file: each run column's topic or message, field and unit (docs/import.md); "
                             "default for ArduSub logs: the built-in map")
    add_vehicle_argument(parser, help="vehicle file, recorded in the run (its name, file and sha256) for compare, "
                                      "diagnose and fit; its thruster count n must be the map's or the number of "
                                      "motors the ArduSub log assigns (default: none recorded)")
    parser.add_argument("--start", type=_seconds, default=None, metavar="S",
                        help="start of the window, s from the log's start (default: its start)")
    parser.add_argument("--end", type=_seconds, default=None, metavar="S",
                        help="end of the window, s from the log's start; the last command is held to it (default: "
                             "the last command message)")
    parser.add_argument("--allow-truncated", action="store_true",
                        help="import a MAVLink log whose last record is cut off, without that record")
    add_out_argument(parser, None, "run file run.csv (default: results/<log name>)")


def run(args: argparse.Namespace) -> int:
    from ...api import import_log

    first = Path(args.logs[0])
    out = Path(args.out) if args.out else Path("results") / (first.name if first.is_dir() else first.stem)
    imported = import_log(args.logs, map=args.map, vehicle=args.vehicle, start=args.start, end=args.end,
                          name=out.resolve().name, allow_truncated=args.allow_truncated)
    with output_directory(args, out) as stage:
        imported.source_log.write(stage / "run.csv")
    print(imported.summary())
    print(f"wrote {out / 'run.csv'}")
    return 0
