"""Runs from Python: :func:`read_run`, :func:`import_log` a vehicle's log, :func:`synthesize` a pool
run, :func:`compare` the model with a run (``odin-ocp import``, ``synth``, ``compare``)."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Mapping, Sequence

from ..validation.comparison.compare import Comparison
from ..common.errors import LogFileError, RunFileError
from ..validation.runs.run_file import Run
from .inputs import as_run, as_vehicle, run_vehicle, warn


def read_run(path) -> Run:
    """Read a run file (CSV, docs/spec.md section 5).

    Parameters
    ----------
    path : path
        The run file.

    Returns
    -------
    Run
        Indexed by channel (``run["r"]``, run-file units: m, deg, m/s, deg/s).

    Raises
    ------
    RunFileError
        One line naming the file, the line and the column at fault.
    """
    return as_run(path)


def import_log(paths, map=None, vehicle=None, *, start: float | None = None, end: float | None = None,
               name: str | None = None, allow_truncated: bool = False, progress: bool = True) -> Run:
    """Turn a vehicle's own log into a run (``odin-ocp import``, docs/import.md).

    Parameters
    ----------
    paths : path or sequence of path
        The log: a ROS 1 bag, a ROS 2 bag (folder, .db3 or .mcap), an ArduSub .BIN or .tlog, or
        rostopic echo -p CSV files (one topic each).
    map : path, optional
        Map file (YAML): each run column's topic or message, field and unit; ArduSub logs take
        the built-in map without one.
    vehicle : Vehicle or path, optional
        Recorded in the run (its name, file and sha256); sets the number of thrusters.
    start, end : float, optional
        The window, s from the log's start.
    name : str, optional
        The run's name (default: the log's file name without its extension).
    allow_truncated : bool
        Import a MAVLink log whose last record is cut off, without that record.
    progress : bool
        Show progress on stderr for a large log.

    Returns
    -------
    Run
        The run the command writes as run.csv (read back from that text, so the numbers are
        the file's); ``run.source_log`` is the import (its channels and notes, ``.write(path)``),
        ``run.summary()`` what the command prints.

    Raises
    ------
    LogFileError, MapFileError
        One line naming the log (or map) and the topic or message.
    """
    from ..validation.runs.logs import import_log as import_run

    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    if name is None:
        first = Path(paths[0])
        name = first.name if first.is_dir() else first.stem
    imported = import_run(paths, map_path=map, vehicle=as_vehicle(vehicle), start=start, end=end, name=name,
                          allow_truncated=allow_truncated, progress=progress)
    with tempfile.TemporaryDirectory(prefix="odin_ocp_import_") as directory:
        written = imported.write(Path(directory) / f"{name}.csv")
        try:
            run = as_run(written)
        except RunFileError as exc:
            raise LogFileError(_imported_fault(paths, written, str(exc))) from None
    run.source_log = imported
    return run


def _imported_fault(paths, written: Path, message: str) -> str:
    """A run-file check the imported run fails, said of the log (at the run's time), not of the
    temporary file it was read back from."""
    detail = message[len(str(written)) + 2:] if message.startswith(f"{written}: ") else message
    line = re.match(r"line (\d+), column \d+ \('([^']+)'\): (.*)", detail)
    if line:
        text = written.read_text(encoding="utf-8").splitlines()
        number, column, cause = int(line.group(1)), line.group(2), line.group(3)
        t = text[number - 1].split(",", 1)[0] if 0 < number <= len(text) else "?"
        detail = f"{column} at t = {t} s of the run: {cause}"
    logs = ", ".join(str(p) for p in paths)
    return f"{logs}: the imported run fails the run-file checks (docs/spec.md section 5): {detail}; check the map"


def synthesize(schedule, vehicle=None, *, effects: Mapping[str, Mapping[str, float]] | None = None,
               noise: str = "default", seed: int = 0, feedback: Sequence[str] = (), name: str | None = None,
               channels: Sequence[str] | None = None, rates: Mapping[str, float] | None = None,
               pwm_voltage: float | None = None, effect_files: Sequence = ()) -> Run:
    """A synthetic pool run of a schedule through hidden effects (``odin-ocp synth``).

    Parameters
    ----------
    schedule : Schedule or path
        The plan (its wrench is recorded as the planned wrench).
    vehicle : Vehicle or path, optional
        The model (default: the shipped ODIN); the truth is this vehicle plus ``effects``.
    effects : dict, optional
        Hidden effects ``{effect: {parameter: value}}`` (docs/spec.md section 6 names).
    noise : {"default", "none"}
        Sensor noise (3 cm video x, y; 1 cm depth; 0.2 deg attitude) or none.
    seed : int
        Noise seed.
    feedback : sequence of {"yaw", "depth"}
        Feedback loops in the truth.
    name : str, optional
        The run's name (default: the schedule's).
    channels : sequence of str, optional
        Channels recorded (default: the six pose channels).
    rates : dict, optional
        Channel -> sample rate, Hz.
    pwm_voltage : float, optional
        Record the commands as pulse widths through the command tables at this voltage.
    effect_files : sequence of path
        User effect files (docs/spec.md section 11).

    Returns
    -------
    Run
        ``run.truth``: the hidden truth (effects, seed, noise, the true states).
    """
    from ..model.vehicle import load_vehicle
    from ..validation.runs.synthetic import synthesize as synthesize_run

    chosen = as_vehicle(vehicle, effect_files) or load_vehicle(None).with_effect_files(effect_files)
    run, truth = synthesize_run(schedule, chosen, effects=effects or {}, noise=noise, seed=seed,
                                feedback=list(feedback), name=name, channels=channels, rates=rates,
                                pwm_voltage=pwm_voltage)
    run.truth = truth
    return run


def write_synthetic(run: Run, directory, vehicle, figure: bool = False, schedule_name: str = "") -> list[str]:
    """Write what ``odin-ocp synth`` writes: run.csv, run.truth.yaml and, with ``figure``, run.png."""
    from ..validation.runs.run_file import write_run
    from ..validation.runs.synthetic import write_truth

    directory = Path(directory)
    write_run(run, directory / "run.csv")
    write_truth(run.truth, directory / "run.csv")
    if not figure:
        return ["run.csv", "run.truth.yaml"]
    from ..common.plots import Series, save_figure, states_figure
    from ..model.thrusters import thrusts_to_wrench
    from ..validation.comparison.compare import measured_matrix

    series = [Series("measured", run.time, measured_matrix(run), style="-", marker="."),
              Series("truth", run.time, run.truth["true_states"], style="--")]
    recorded = thrusts_to_wrench(vehicle, run.inputs(vehicle, "applied"))  # the plan plus any loop's corrections
    save_figure(states_figure(series, run.time, recorded, title=f"{run.name}: synthetic run of {schedule_name}"),
                directory / "run.png")
    return ["run.csv", "run.truth.yaml", "run.png"]


def synthetic_summary(run: Run) -> str:
    """What ``odin-ocp synth`` prints of a synthetic run: schedule, samples, loops, noise, seed, hidden effects."""
    truth = run.truth
    hidden = ", ".join(f"{e}({', '.join(f'{k}={v:g}' for k, v in p.items())})" for e, p in truth["effects"].items())
    return (f"{run.name}: {truth['schedule']}, {run.duration:g} s, {len(run.time)} samples, feedback "
            f"{','.join(truth['feedback']) or 'none'}, noise {'none' if truth['noise'] == 'none' else 'default'}, "
            f"seed {truth['seed']}\nhidden effects: {hidden or 'none'}")


def compare(run, vehicle=None, *, signatures: bool = True, effect_files: Sequence = (),
            attitude: str = "auto") -> Comparison:
    """Compare the model with a measured run (``odin-ocp compare``, docs/spec.md section 9).

    Parameters
    ----------
    run : Run or path
        The measured run (or its file).
    vehicle : Vehicle or path, optional
        Must be the vehicle the run was made with (default: the one it records, else the
        shipped ODIN).
    signatures : bool
        Run the residual-signature checks (False: ``--no-signatures``).
    effect_files : sequence of path
        User effect files (docs/spec.md section 11).
    attitude : {"auto", "measured", "simulated"}
        Drive the translation by the run's measured attitude, simulate the rotation, or choose
        (``--attitude``, docs/spec.md section 14).

    Returns
    -------
    Comparison
        Per-channel RMSE and fit % of the post- and pre-theoretical models (``.to_pandas()``),
        where the model fails, the signatures that fired; ``.summary()`` and ``.to_dict()`` are
        what the command prints and writes (compare.json); ``.left_out`` the stretches diagnose and
        fit leave out (named in both, not cut); ``.warnings`` holds its warnings
        (each also issued as an :class:`~odin_ocp.common.errors.OdinWarning`), ``.notes`` how the
        vehicle was chosen.
    """
    from ..model.dynamics import OdinModel
    from ..validation.comparison.compare import compare_run
    from ..validation.fitting.stretches import find_stretches

    run = as_run(run)
    chosen, notes = run_vehicle(vehicle, [run], effect_files)
    model = OdinModel(chosen)
    comparison = compare_run(run, chosen, signatures=signatures, model=model, attitude=attitude)
    comparison.notes = notes
    # Named, not cut: compare is the seed's whole-run comparison, and a May run's first 2-3 s
    # (commands the thrusters never acted on) would otherwise read as the model's failure.
    comparison.left_out = find_stretches(run, chosen, model).left_out
    warn(*comparison.warnings)
    return comparison
