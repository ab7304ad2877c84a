"""The ``odin-ocp`` command line.

Each subcommand lives in its own module ``odin_ocp.commands.<name>`` with two
functions: ``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported
only when their command runs, so ``odin-ocp simulate`` does not pay for Dask.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import re
import sys
import traceback
import warnings
from pathlib import Path

from .commands.options import check_out, out_locked
from .common.errors import OdinError, OdinWarning
from .common.fileio import results_held
from .common.interrupts import interrupts_remembered, raise_if_interrupted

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


#: Options whose value may start with a minus sign (``--bracket -5:-1``); argparse takes
#: such a value for an option unless it is written ``--bracket=-5:-1``.
NEGATIVE_VALUE_OPTIONS = ("--bracket",)
_NEGATIVE_VALUE = re.compile(r"-\.?\d.*")


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--bracket -5:-1`` as ``--bracket=-5:-1``, which argparse reads as meant."""
    joined, i = [], 0
    while i < len(argv):
        if argv[i] in NEGATIVE_VALUE_OPTIONS and i + 1 < len(argv) and _NEGATIVE_VALUE.fullmatch(argv[i + 1]):
            joined.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            joined.append(argv[i])
            i += 1
    return joined


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage and the error (or --help)
        return int(exc.code or 0)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    with warnings.catch_warnings():
        warnings.simplefilter("default", OdinWarning)  # each distinct warning once
        # A user effect's np.sin on a CasADi symbol works (CasADi maps it); its notice about
        # a future numpy mode means nothing to a user of the command line.
        warnings.filterwarnings("ignore", message=r"\s*casadi: a numpy function was called on a casadi value",
                                category=FutureWarning)
        warnings.showwarning = _one_line_warning(args.command, warnings.showwarning)
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    """The command, every way it can end turned into an exit status and at most one line."""
    name = args.command
    stdout, stderr = sys.stdout, sys.stderr
    try:
        sys.stdout = _StdoutNamingItsErrors(stdout)
        sys.stderr = _QuietStderr(stderr)
        with interrupts_remembered():
            check_out(args)  # before the lock file's parent is made, and again under the lock
            with out_locked(args):
                check_out(args)
                # The results are moved into place once the report is out: a stdout that
                # cannot be written (a full device) fails the command and leaves nothing.
                with results_held(keep_on=(BrokenPipeError,)):
                    code = int(args._module.run(args) or 0)
                    sys.stdout.flush()
            raise_if_interrupted()  # Ctrl-C that a solver swallowed
    except BaseException as exc:
        return _ended_by(name, exc)
    finally:
        sys.stdout, sys.stderr = stdout, stderr
    try:
        sys.stdout.flush()  # a broken pipe or a full device shows here, not at exit
    except BrokenPipeError:
        _discard_stdout()
    except OSError as exc:
        _discard_stdout()
        print(f"odin-ocp {name}: error: cannot write to stdout: {exc.strerror or exc}", file=sys.stderr)
        return 1
    return code


def _ended_by(name: str, exc: BaseException) -> int:
    """The exit status of a command that raised ``exc``, after at most one line on stderr."""
    if isinstance(exc, OdinError):
        message = " ".join(str(exc).split())
        print(f"odin-ocp {name}: error: {message}", file=sys.stderr)
        return 1
    if isinstance(exc, KeyboardInterrupt):
        from .common.forked import stop_children

        stop_children()  # a forked solve would otherwise finish and print after this line
        print(f"odin-ocp {name}: interrupted", file=sys.stderr)
        return 130
    if isinstance(exc, MemoryError):
        print(f"odin-ocp {name}: error: out of memory (the input asks for more samples or "
              "steps than this machine holds)", file=sys.stderr)
        return 1
    if isinstance(exc, BrokenPipeError):
        # The reader went away (``odin-ocp ... | head``): what it did not read is not
        # wanted. Python's recommended handling: quiet, and stdout pointed at devnull so
        # that the flush at exit does not fail again.
        _discard_stdout()
        return 0
    if isinstance(exc, OSError) and exc.errno in _NO_SPACE:
        what = "to stdout" if isinstance(exc, StdoutError) else (exc.filename or "the output")
        _discard_stdout()
        print(f"odin-ocp {name}: error: cannot write {what}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    if isinstance(exc, Exception):  # the last line of defence: a bug, reported in one line
        return _internal_error(name, exc)
    raise exc  # SystemExit and the like go on as they are


#: errno values of a device or quota that is full (``> /dev/full``).
_NO_SPACE = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def _internal_error(name: str, exc: Exception) -> int:
    if os.environ.get("ODIN_OCP_DEBUG"):
        raise exc
    where = traceback.extract_tb(exc.__traceback__)[-1]
    message = " ".join(str(exc).split()) or type(exc).__name__
    print(f"odin-ocp {name}: internal error: {type(exc).__name__}: {message} "
          f"(at {Path(where.filename).name}:{where.lineno}; please report it with the command "
          "and its input files)", file=sys.stderr)
    return 2


class StdoutError(OSError):
    """Writing to stdout failed (a full device); a broken pipe stays a BrokenPipeError."""


class _StdoutNamingItsErrors:
    """``sys.stdout`` during a command: a failed write says that it was stdout's."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from exc

    def flush(self):
        try:
            return self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from exc

    def __getattr__(self, name):
        return getattr(self._stream, name)


class _QuietStderr:
    """``sys.stderr`` during a command: CasADi's own warning lines dropped, a full device ignored.

    CasADi prints a line per failed evaluation (``CasADi - ... WARNING("nlp_jac_g failed: NaN
    detected ...")``) through Python's stderr, in pieces; odin_ocp says what went wrong once,
    in its error. Progress and warnings on a stderr that cannot be written (``2> /dev/full``)
    are lost, and the command goes on. ``ODIN_OCP_DEBUG`` keeps CasADi's lines.
    """

    _PREFIX = "CasADi - "

    def __init__(self, stream):
        self._stream = stream
        self._line = ""  # a CasADi line being written, held until its end
        self._debug = bool(os.environ.get("ODIN_OCP_DEBUG"))

    def write(self, text):
        if self._debug:
            return self._write(text)
        self._line += text
        while self._line:
            held = self._line
            if not (held.startswith(self._PREFIX) or self._PREFIX.startswith(held)):
                self._line = ""
                self._write(held)
            elif "\n" not in held:
                break  # the rest of a CasADi line (or of its prefix) comes in the next pieces
            else:
                line, _, self._line = held.partition("\n")
                if " WARNING(" not in line:
                    self._write(line + "\n")
        return len(text)

    def _write(self, text):
        try:
            return self._stream.write(text)
        except OSError as exc:
            if exc.errno in _NO_SPACE:
                return len(text)
            raise

    def flush(self):
        try:
            return self._stream.flush()
        except OSError as exc:
            if exc.errno not in _NO_SPACE:
                raise

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _discard_stdout() -> None:
    """Point stdout at devnull: its unwritten buffer cannot be written anyway."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # a stdout without a file descriptor
        pass


#: Packages whose own warnings (numpy's "Mean of empty slice", matplotlib's layout notes) mean
#: nothing to a user: kept off the console unless ODIN_OCP_DEBUG is set. odin_ocp is one of them:
#: what it has to say is an OdinWarning.
_QUIET_PACKAGES = ("numpy", "scipy", "matplotlib", "casadi", "odin_ocp", "yaml", "tqdm")


def _quiet_directories() -> tuple[str, ...]:
    import importlib.util

    found = []
    for package in _QUIET_PACKAGES:
        spec = importlib.util.find_spec(package)
        if spec is not None and spec.submodule_search_locations:
            found += [str(Path(location).resolve()) + os.sep for location in spec.submodule_search_locations]
    return tuple(found)


def _one_line_warning(name: str, fallback):
    """``warnings.showwarning`` printing an :class:`OdinWarning` as ``odin-ocp NAME: warning: ...``.

    A warning raised in a numerical library (or in odin_ocp's own use of one) is dropped; any
    other (a user effect file's own) goes to ``fallback``.
    """
    quiet = _quiet_directories()

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, OdinWarning):
            print(f"odin-ocp {name}: warning: {' '.join(str(message).split())}", file=sys.stderr)
        elif os.environ.get("ODIN_OCP_DEBUG") or not str(Path(filename).resolve()).startswith(quiet):
            fallback(message, category, filename, lineno, file, line)
    return show


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
