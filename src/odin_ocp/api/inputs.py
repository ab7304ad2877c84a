"""What the API functions accept: a path or the object itself, for vehicles, runs and schedules."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from ..model.vehicle import Vehicle, default_vehicle_path, load_vehicle
from ..validation.runs.run_file import Run, read_run


def as_vehicle(vehicle, effect_files: Sequence = ()) -> Vehicle | None:
    """A :class:`Vehicle` from a vehicle, a vehicle file path or None (None stays None), with ``effect_files``."""
    if vehicle is None:
        return None
    loaded = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    return loaded.with_effect_files(effect_files) if effect_files else loaded


def as_run(run) -> Run:
    """A :class:`Run` from a run or a run file path."""
    return run if isinstance(run, Run) else read_run(run)


def as_runs(runs) -> list[Run]:
    """Runs from one run, one path, or a sequence of either."""
    if isinstance(runs, (Run, str, Path)):
        return [as_run(runs)]
    return [as_run(run) for run in runs]


def run_vehicle(vehicle, runs: Sequence[Run], effect_files: Sequence = ()) -> tuple[Vehicle, list[str]]:
    """The vehicle for ``runs`` and notes: ``vehicle`` (checked to be the one they record) or theirs.

    As the commands' ``--vehicle``: a vehicle given must be the one the runs were made with
    (:func:`~odin_ocp.validation.runs.recorded_vehicle.check_run_vehicle`); without one the
    vehicle the runs record is used, with a note when it is not the shipped ODIN.
    """
    from ..validation.runs.recorded_vehicle import check_run_vehicle
    from ..validation.runs.recorded_vehicle import run_vehicle as recorded_vehicle

    notes = []
    if vehicle is not None:
        chosen = as_vehicle(vehicle)
        check_run_vehicle(runs, chosen, "the vehicle given" if isinstance(vehicle, Vehicle) else f"vehicle {vehicle}")
    else:
        chosen = recorded_vehicle(runs)
        if chosen.source is not None and Path(chosen.source).resolve() != default_vehicle_path().resolve():
            notes.append(f"using the vehicle {chosen.name} ({chosen.source}), which the "
                         f"{'runs record' if len(runs) > 1 else 'run records'}")
    return chosen.with_effect_files(effect_files), notes


def warn(*messages: str) -> None:
    """Issue each message as an :class:`~odin_ocp.common.errors.OdinWarning` (a command prints it as
    ``odin-ocp NAME: warning: ...``, a notebook shows it)."""
    import warnings

    from ..common.errors import OdinWarning

    for message in messages:
        warnings.warn(message, OdinWarning, stacklevel=3)
