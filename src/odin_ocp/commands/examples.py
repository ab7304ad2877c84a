"""Copy the example vehicle, problem and schedule files into a directory of your own.

A package installed with pip does not carry the repository's problems/ folder; this
command writes the same files (ODIN and BlueROV2 vehicles, the seed's experiences,
minimum-time problems) into DIR, where every other command can read them, e.g.
odin-ocp examples my_problems && odin-ocp solve my_problems/surge_pure_4m.yaml
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", metavar="DIR",
                        help="directory to write the files into (new, or holding only earlier copies)")


def run(args: argparse.Namespace) -> int:
    from ..common.outputs import copy_examples

    fresh, edited = copy_examples(args.out)
    print(f"wrote {len(fresh)} example files to {Path(args.out)}: {', '.join(fresh)}")
    if edited:
        print(f"kept your edited {', '.join(edited)} (delete them to get the shipped ones back)")
    return 0
