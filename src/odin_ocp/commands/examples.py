"""Copy the example vehicle, problem and schedule files into a directory of your own.

A package installed with pip does not carry the repository's problems/ folder; this
command writes the same files (ODIN and BlueROV2 vehicles, the seed's experiences,
minimum-time problems) into DIR, where every other command can read them, e.g.
odin-ocp examples my_problems && odin-ocp solve my_problems/surge_pure_4m.yaml
"""

from __future__ import annotations

import argparse
import shutil


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", metavar="DIR",
                        help="directory to write the files into (new, or holding only earlier copies)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..common.errors import OdinError
    from ..common.fileio import staged_directory
    from ..common.outputs import example_files

    files = example_files()
    if not files:
        raise OdinError("this installation ships no example files (reinstall odin_ocp)")
    out = Path(args.out)
    # A copy the user has edited is theirs now: left as it is, never overwritten.
    edited = [name for name, source in files.items()
              if (out / name).is_file() and (out / name).read_bytes() != source.read_bytes()]
    fresh = {name: source for name, source in files.items() if name not in edited}
    with staged_directory(out, tuple(fresh), keeps=tuple(edited)) as stage:
        for name, source in fresh.items():
            shutil.copyfile(source, stage / name)
    print(f"wrote {len(fresh)} example files to {out}: {', '.join(fresh)}")
    if edited:
        print(f"kept your edited {', '.join(edited)} (delete them to get the shipped ones back)")
    return 0
