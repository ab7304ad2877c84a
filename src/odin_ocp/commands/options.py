"""Options that several commands share, so that they read and behave the same everywhere."""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path
from typing import Iterator


def add_vehicle_argument(parser: argparse.ArgumentParser, default: str = "the shipped ODIN",
                         help: str | None = None) -> None:
    """The ``--vehicle FILE`` option every model-based command shares (``help``: what a command
    without a model, such as ``import``, takes it for)."""
    parser.add_argument("--vehicle", metavar="FILE", default=None,
                        help=help or f"vehicle file (YAML); default: {default}")


#: ``--vehicle`` default of the commands that read a schedule (export, simulate).
SCHEDULE_VEHICLE = "the vehicle the schedule was designed for (its designed_for record), else the shipped ODIN"


def schedule_vehicle_option(args: argparse.Namespace, schedule):
    """The vehicle for a schedule (:func:`odin_ocp.model.schedule.designed_vehicle`); its
    warnings go to stderr, one line each."""
    import sys

    from ..model.schedule import designed_vehicle

    vehicle, warnings = designed_vehicle(schedule, args.vehicle, getattr(args, "effect_files", None) or ())
    for warning in warnings:
        print(f"odin-ocp {args.command}: warning: {warning}", file=sys.stderr)
    return vehicle


def add_effect_file_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--effect-file FILE`` option (repeatable) of every model-based command (docs/spec.md section 11)."""
    parser.add_argument("--effect-file", action="append", default=[], dest="effect_files", metavar="FILE",
                        help="user effect file (Python, docs/effects.md); repeat for several; a vehicle "
                             "file fitted with user effects records its own")


def add_channel_arguments(parser: argparse.ArgumentParser) -> None:
    """``--trust-all`` and ``--channels``: override which channels the sensor checks leave in the fit."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--trust-all", action="store_true",
                       help="fit every measured channel, also those the sensor checks distrust "
                            "(docs/validation.md, \"Sensor checks\"); the checks are still reported")
    group.add_argument("--channels", metavar="a,b,...", default=None,
                       help="fit exactly these measured channels (e.g. p,q,r), whatever the sensor checks say; "
                            "the others still give each run's (and segment's) start")


def load_vehicle_option(args: argparse.Namespace):
    """The vehicle of ``--vehicle`` (the shipped ODIN when omitted) with every ``--effect-file``."""
    from ..model.vehicle import load_vehicle

    return load_vehicle(args.vehicle).with_effect_files(getattr(args, "effect_files", None) or ())


def load_run_vehicle_option(args: argparse.Namespace, runs):
    """For commands reading runs: the vehicle the runs record, with every ``--effect-file``.

    ``--vehicle`` must name the vehicle the runs were made with; without it the one they
    record is used (said on stderr when it is not the shipped ODIN). Runs of two vehicles
    are refused (:mod:`odin_ocp.validation.runs.recorded_vehicle`).
    """
    import sys

    from ..model.vehicle import default_vehicle_path, load_vehicle
    from ..validation.runs.recorded_vehicle import check_run_vehicle, run_vehicle

    if args.vehicle:
        vehicle = load_vehicle(args.vehicle)
        check_run_vehicle(runs, vehicle, f"--vehicle {args.vehicle}")
    else:
        vehicle = run_vehicle(runs)
        if vehicle.source is not None and Path(vehicle.source).resolve() != default_vehicle_path().resolve():
            print(f"odin-ocp {args.command}: using the vehicle {vehicle.name} ({vehicle.source}), which the "
                  f"{'runs record' if len(runs) > 1 else 'run records'}", file=sys.stderr)
    return vehicle.with_effect_files(getattr(args, "effect_files", None) or ())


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

    from ..common.errors import OutputError

    out = getattr(args, "out", None)
    if not getattr(args, "command", None) or not hasattr(args, "out"):
        return
    if out is not None and not str(out):
        # Path("") is ".", so an empty value (an unset shell variable) would write into the
        # working directory.
        raise OutputError("--out '': an empty directory name; give a directory (e.g. --out results/run, "
                          "or --out . for this one)")
    if out is not None:
        check_output_directory(out, *_outputs(args))
    elif args.command != "calibrate":  # the default results/<name>/ is named after the input
        check_writable_below("results")


@contextlib.contextmanager
def out_locked(args: argparse.Namespace) -> Iterator[None]:
    """Hold the lock of the command's ``--out`` (when given) from its checks to its last file:
    a second command writing the same directory meanwhile is refused (common/locks.py)."""
    from ..common.locks import output_lock

    out = getattr(args, "out", None) if getattr(args, "command", None) else None
    if out is None:
        yield
        return
    with output_lock(out):
        yield


@contextlib.contextmanager
def output_directory(args: argparse.Namespace, out: str | os.PathLike) -> Iterator[Path]:
    """The staging directory of the command's results; they land in ``out`` when complete."""
    from ..common.fileio import staged_directory
    from ..common.interrupts import raise_if_interrupted

    with staged_directory(out, *_outputs(args)) as stage:
        yield stage
        raise_if_interrupted()  # Ctrl-C during the work: nothing is moved into place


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


def add_fit_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """The grey-box, multiple-shooting, loss, channel and validation options of ``fit`` and ``diagnose``.

    ``what`` says what a ``--param`` is to the command ("fitted" / "a candidate").
    """
    parser.add_argument("--param", metavar="NAME", action="append", default=[], dest="params",
                        help=f"a vehicle parameter {what} by name (grey box, docs/spec.md section 10: "
                             "drag.linear.roll, drag.quadratic.yaw, inertia.pitch, added_mass.heave, "
                             "cb_offset.z, mass ...), from the vehicle's value; repeat for several")
    parser.add_argument("--grey-box", action="store_true",
                        help="add every vehicle parameter the runs' measured channels depend on as --param "
                             "(rates: cb_offset.z, drag.linear/quadratic.roll/pitch/yaw, inertia.roll/pitch/yaw; "
                             "depth: drag.linear/quadratic.heave, added_mass.heave; with the attitude measured, "
                             "docs/spec.md section 14, the translational ones: added_mass.*, "
                             "drag.linear/quadratic.surge/sway/heave, buoyancy_force)")
    add_attitude_argument(parser)
    parser.add_argument("--segments", metavar="S", type=non_negative_number, default=None,
                        help="multiple shooting: fit segments of about S s, each restarted from its measured "
                             "state (rates, attitude); 0: fit the whole runs free (default: chosen from the "
                             "runs, docs/validation.md 'The method': 3 s for logged runs, 20 s with the attitude "
                             "measured, whole runs otherwise)")
    parser.add_argument("--loss", choices=("l2", "huber"), default=None,
                        help="l2 or huber (residuals beyond 3 noise levels weigh linearly); default: chosen "
                             "from the runs (huber for logged runs, l2 otherwise)")
    add_channel_arguments(parser)
    parser.add_argument("--validate", metavar="RUN", nargs="+", action="extend", default=[],
                        help="runs left out of the fit: each simulated free from its measured start with the "
                             "nominal and the fitted model, fit %% per channel (docs/spec.md section 7)")


def fit_options(args: argparse.Namespace) -> dict:
    """``segments``, ``loss``, ``channels`` and ``trust_all`` of :func:`add_fit_arguments` for the fitting calls."""
    from ..validation.comparison.sensor_checks import parse_channels

    return {"segments": args.segments, "loss": args.loss, "channels": parse_channels(args.channels),
            "trust_all": args.trust_all}


def grey_parameters(args: argparse.Namespace, runs=None) -> list[str]:
    """The vehicle parameters of ``--param`` (comma lists allowed) and ``--grey-box``, checked.

    ``--grey-box`` stands for every vehicle parameter the measured channels of ``runs``
    depend on (:func:`~odin_ocp.validation.diagnosis.method.grey_box_parameters`).
    """
    from ..common.errors import OdinError
    from ..model.parameters import MODEL_PARAMETERS
    from ..validation.diagnosis.method import grey_box_parameters

    names = []
    for item in args.params:
        names += [n.strip() for n in item.split(",") if n.strip()]
    for name in names:
        if name not in MODEL_PARAMETERS:
            raise OdinError(f"--param {name}: not a vehicle parameter (docs/spec.md section 10: "
                            f"{', '.join(MODEL_PARAMETERS)})")
    if args.grey_box:
        names += [n for n in grey_box_parameters(runs or []) if n not in names]
    return list(dict.fromkeys(names))


def non_negative_number(text: str) -> float:
    """argparse type: a finite number of zero or more (``--segments``)."""
    from ..common.checks import as_number

    value = as_number(text)
    if value is None or not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number of zero or more, got {text!r}")
    return value


def add_attitude_argument(parser: argparse.ArgumentParser) -> None:
    """``--attitude measured|simulated|auto`` (docs/spec.md section 14) of ``compare``, ``diagnose`` and ``fit``."""
    parser.add_argument("--attitude", choices=("auto", "measured", "simulated"), default="auto",
                        help="measured: drive the translation with the run's measured attitude (the angular "
                             "channels are not compared); simulated: simulate the rotation too; auto (default): "
                             "measured when the rotation cannot be simulated (torque commands at a controller's "
                             "limit, a simulated roll or pitch that runs away), said in the report")
