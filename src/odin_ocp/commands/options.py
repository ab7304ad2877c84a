"""Options that several commands share, so that they read and behave the same everywhere."""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path
from typing import Iterator


def add_vehicle_argument(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """The ``--vehicle FILE`` option every model-based command shares (``help``: what a command
    without a model, such as ``import``, takes it for)."""
    parser.add_argument("--vehicle", metavar="FILE", default=None,
                        help=help or "vehicle file (YAML); default: the shipped ODIN")


def add_effect_file_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--effect-file FILE`` option (repeatable) of every model-based command (docs/spec.md section 11)."""
    parser.add_argument("--effect-file", action="append", default=[], dest="effect_files", metavar="FILE",
                        help="user effect file (Python, docs/effects.md); repeat for several; a vehicle "
                             "file fitted with user effects records its own")


def load_vehicle_option(args: argparse.Namespace):
    """The vehicle of ``--vehicle`` (the shipped ODIN when omitted) with every ``--effect-file``."""
    from ..model.vehicle import load_vehicle

    return load_vehicle(args.vehicle).with_effect_files(getattr(args, "effect_files", None) or ())


def problem_vehicle_option(args: argparse.Namespace):
    """For commands reading a problem file: the ``--vehicle`` with every ``--effect-file``, or
    None when neither is given (the problem's own vehicle). ``--effect-file`` alone adds the
    user effects to the vehicle the problem names."""
    files = getattr(args, "effect_files", None) or ()
    if args.vehicle:
        return load_vehicle_option(args)
    if not files:
        return None
    from ..design.problem import load_problem

    return load_problem(args.problem).vehicle.with_effect_files(files)


def add_out_argument(parser: argparse.ArgumentParser, default: str | None, what: str = "results") -> None:
    """The ``--out DIR`` option: the directory a command writes its files into.

    A new directory is created; an existing one is reused only when it holds nothing
    but files this command writes (replaced) or other commands write there (left
    alone), else the command refuses before doing any work.
    """
    parser.add_argument("--out", metavar="DIR", default=default,
                        help=f"directory for the {what}" + (f" (default: {default})" if default else "")
                             + "; an existing one must hold only odin-ocp's files")


def _outputs(args: argparse.Namespace) -> tuple[tuple, tuple]:
    from ..common.outputs import command_outputs

    return command_outputs(args.command, local=bool(getattr(args, "local", False)),
                           fmt=getattr(args, "format", "csv"))


def check_out(args: argparse.Namespace) -> None:
    """Refuse an unusable ``--out`` before the command does any work (see :func:`add_out_argument`)."""
    from ..common.fileio import check_output_directory

    from ..common.fileio import check_writable_below

    out = getattr(args, "out", None)
    if not getattr(args, "command", None) or not hasattr(args, "out"):
        return
    if out is not None:
        check_output_directory(out, *_outputs(args))
    elif args.command != "calibrate":  # the default results/<name>/ is named after the input
        check_writable_below("results")


@contextlib.contextmanager
def output_directory(args: argparse.Namespace, out: str | os.PathLike) -> Iterator[Path]:
    """The staging directory of the command's results; they land in ``out`` when complete."""
    from ..common.fileio import staged_directory

    with staged_directory(out, *_outputs(args)) as stage:
        yield stage


def positive_number(text: str) -> float:
    """argparse type: a finite number above zero (``--dt``, ``--at``, ``--rate``)."""
    from ..common.checks import as_number

    value = as_number(text)
    if value is None or not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def seed_number(text: str) -> int:
    """argparse type: a noise seed, an integer from 0 to 2**32 - 1 (numpy's range)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if not 0 <= value < 2 ** 32:
        raise argparse.ArgumentTypeError(f"must lie between 0 and {2 ** 32 - 1}, got {value}")
    return value
