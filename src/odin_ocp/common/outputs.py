"""The files each command writes in its output directory (``--out DIR``).

An existing output directory is reused only when it holds nothing but these
(:func:`odin_ocp.common.fileio.staged_directory`): a command replaces its own files
and leaves alone the files other commands write into the same directory by default
(a schedule's directory holds both ``simulate``'s trajectory and ``export``'s table).
Names may be ``fnmatch`` patterns.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SIMULATE = ("trajectory.csv", "states.png", "xy.png")
SOLVE = ("report.json", "nodes.csv", "schedule.yaml", "trajectory.csv", "states.png", "thrusts.png",
         "xy.png", "uncertainty.png")
EXPORT = ("export.csv", "export.json")
COMPARE = ("compare.json", "metrics.csv", "residuals.csv", "states.png", "inputs.png", "residuals.png",
           "xy.png")
DIAGNOSE = ("diagnosis.json", "verdict.txt", "fitted_vehicle.yaml", "rmse_steps.png", "trajectories_*.png", "xy.png")
SENSITIVITY = ("sensitivity.json", "sensitivity.csv", "tornado.png")
SWEEP = ("sweep.csv", "sweep.json", "sweep.png")
SYNTH = ("run.csv", "run.truth.yaml", "run.png")
IMPORT = ("run.csv",)
FIT = ("fitted_vehicle.yaml",)
CALIBRATE = ("calibration.json", "calibration.png")
DEMO = (tuple(f"{stem}_{what}" for stem in ("original", "redesigned")
              for what in ("schedule.yaml", "upload.csv", "solve.json"))
        + ("pool_schedule.yaml", "pool_run.csv", "pool_run.truth.json", "fitted_vehicle.yaml", "summary.png", "summary.json",
           "summary.txt")
        + tuple(f"compare/{name}" for name in COMPARE)
        + tuple(f"diagnosis/{name}" for name in DIAGNOSE)
        # demo --chapter user-effect (docs/tutorial.md, second chapter)
        + ("compressible_hull.py",) + tuple(f"diagnosis_with_effect/{name}" for name in DIAGNOSE))

#: The default sub-directories a problem's directory holds (``sensitivity --out`` default).
_PROBLEM_SUBDIRS = (tuple(f"sensitivity/{name}" for name in SENSITIVITY)
                    + tuple(f"sweep/{name}" for name in SWEEP))


def command_outputs(command: str, local: bool = False, fmt: str = "csv") -> tuple[tuple, tuple]:
    """``(writes, keeps)`` of one command: the files it replaces, the ones it leaves alone.

    Parameters
    ----------
    command : str
        The command's name (``simulate``, ``solve``...).
    local : bool
        ``sensitivity --local`` (else a sweep).
    fmt : str
        ``export --format``.
    """
    if command == "simulate":
        return SIMULATE, EXPORT
    if command == "solve":
        return SOLVE, EXPORT + _PROBLEM_SUBDIRS
    if command == "export":
        written = (f"export.{fmt}",)
        return written, tuple(n for n in EXPORT if n not in written) + SIMULATE + SOLVE + _PROBLEM_SUBDIRS
    if command == "sensitivity":
        return (SENSITIVITY, SWEEP) if local else (SWEEP, SENSITIVITY)
    table = {"compare": COMPARE, "diagnose": DIAGNOSE, "synth": SYNTH, "fit": FIT, "calibrate": CALIBRATE,
             "demo": DEMO, "examples": tuple(sorted(example_files())), "import": IMPORT}
    return table[command], ()


#: Repository files the package does not ship (setup.py): the 2016 BlueROV files embed the
#: thesis's measured thrust table, whose data come with no licence; the Tartan AUV files come
#: from a repository without one.
NOT_SHIPPED_PREFIXES = ("bluerov_2016", "tauv_2022")


def example_files() -> dict[str, Path]:
    """The example vehicle, problem, schedule and user-effect files shipped with the package, by name.

    An installed package holds them as ``odin_ocp.examples`` (the repository's
    ``problems/``, see setup.py); a source checkout reads ``problems/`` itself.
    """
    try:
        # A folder without __init__.py: a namespace package, whose files() is a
        # MultiplexedPath; its entries are plain paths.
        root = resources.files("odin_ocp.examples")
    except ModuleNotFoundError:
        root = Path(__file__).resolve().parents[3] / "problems"
    if not root.is_dir():
        return {}
    entries = [Path(str(p)) for p in root.iterdir()]
    return {p.name: p for p in sorted(entries) if p.suffix in (".yaml", ".md", ".py") and p.is_file()
            and not p.name.startswith("__") and not p.name.startswith(NOT_SHIPPED_PREFIXES)}


def copy_examples(out: str | Path) -> tuple[list[str], list[str]]:
    """Copy :func:`example_files` into ``out`` (``odin-ocp examples``): the names written and those kept.

    A copy the user has edited is theirs now: left as it is, never overwritten.

    Raises
    ------
    OdinError
        The installation ships no example files.
    """
    import shutil

    from .errors import OdinError
    from .fileio import staged_directory

    files = example_files()
    if not files:
        raise OdinError("this installation ships no example files (reinstall odin_ocp)")
    out = Path(out)
    edited = [name for name, source in files.items()
              if (out / name).is_file() and (out / name).read_bytes() != source.read_bytes()]
    fresh = {name: source for name, source in files.items() if name not in edited}
    with staged_directory(out, tuple(fresh), keeps=tuple(edited)) as stage:
        for name, source in fresh.items():
            shutil.copyfile(source, stage / name)
    return list(fresh), edited
