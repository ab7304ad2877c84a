"""The ``odin-ocp`` command line.

Each subcommand lives in its own module ``odin_ocp.commands.<name>`` with two
functions: ``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported
only when their command runs, so ``odin-ocp simulate`` does not pay for Dask.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from pathlib import Path

from .commands.options import check_out
from .common.errors import OdinError

#: name -> one-line help. The order is the order of ``odin-ocp --help``.
COMMANDS: dict[str, str] = {
    "simulate": "simulate a thrust schedule with the accurate simulator",
    "solve": "solve a minimum-time problem and derive an implementable schedule",
    "export": "export a schedule as the per-thruster file a vehicle uploads",
    "compare": "compare the model with a measured run (pre- and post-theoretical)",
    "synth": "make a synthetic pool run with hidden effects",
    "diagnose": "find which physical effect the model is missing",
    "fit": "fit named effects and write a vehicle file with them",
    "sensitivity": "sensitivity of the optimal time and the schedule to model parameters",
    "calibrate": "find the parameter value that makes the model match an observation",
    "import": "turn a ROS bag or an ArduSub log into a run file",
    "demo": "the whole loop: solve, export, synthetic run, diagnose, fit, redesign",
    "examples": "copy the example vehicle, problem and schedule files into a directory",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="odin-ocp",
        description="Time-optimal thrust schedules for the ODIN AUV, and validation of its model.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, summary in COMMANDS.items():
        module = _command_module(name)
        if module is None:
            continue
        command_parser = sub.add_parser(name, help=summary, description=(module.__doc__ or summary).strip())
        module.add_arguments(command_parser)
        command_parser.set_defaults(_module=module)
    return parser


#: Commands whose module is not named after them (``import`` is a Python keyword).
MODULES = {"import": "import_log"}


def _command_module(name: str):
    module = MODULES.get(name, name)
    try:
        return importlib.import_module(f"odin_ocp.commands.{module}")
    except ModuleNotFoundError as exc:
        if exc.name == f"odin_ocp.commands.{module}":
            return None
        raise


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage and the error (or --help)
        return int(exc.code or 0)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        check_out(args)
        return int(args._module.run(args) or 0)
    except OdinError as exc:
        message = " ".join(str(exc).split())
        print(f"odin-ocp {args.command}: error: {message}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"odin-ocp {args.command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print(f"odin-ocp {args.command}: error: out of memory (the input asks for more samples or "
              "steps than this machine holds)", file=sys.stderr)
        return 1
    except Exception as exc:  # the last line of defence: a bug, reported in one line
        if os.environ.get("ODIN_OCP_DEBUG"):
            raise
        where = traceback.extract_tb(exc.__traceback__)[-1]
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"odin-ocp {args.command}: internal error: {type(exc).__name__}: {message} "
              f"(at {Path(where.filename).name}:{where.lineno}; please report it with the command "
              "and its input files)", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
