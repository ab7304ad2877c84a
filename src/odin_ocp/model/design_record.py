"""What a schedule was designed for: the ``designed_for`` record and the vehicle it names.

A schedule that ``solve`` wrote records the vehicle file's path and sha256, the user
effect files', the thruster lag and delay, the supply voltage and the initial state it was
designed from (:func:`design_record`); ``export`` and ``simulate`` use that vehicle
(:func:`designed_vehicle`, the rules in docs/export.md) and ``simulate`` that initial state.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..common.checks import finite_number, reject_unknown
from ..common.errors import ScheduleError
from .vehicle import Vehicle

#: Fields of a schedule's ``designed_for`` record (:func:`design_record`).
DESIGN_FIELDS = ("vehicle", "vehicle_file", "vehicle_sha256", "effect_files", "thruster_lag", "thruster_delay",
                 "voltage", "initial")
#: The states of ``designed_for.initial`` (m, deg, m/s, deg/s; docs/spec.md section 1).
_STATES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
_ANGLES = (3, 4, 5, 9, 10, 11)


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def design_record(vehicle: Vehicle, initial: np.ndarray | None = None, vehicle_file: str | Path | None = None,
                  moved: tuple[Path, Path] | None = None) -> dict:
    """What a schedule is designed for: the vehicle file (absolute path, sha256), the user
    effect files (path, sha256), ``thruster_lag.tau`` and ``thruster_delay.d`` (s), the
    supply voltage of the design (V, or None: the vehicle file's limits) and the initial
    state ``initial`` (12, SI and rad; in the record m, deg, m/s, deg/s).

    ``vehicle_file``: the file the vehicle was written to (default: the one it was read
    from). ``moved``: ``(staging, final)`` for files written in a staging directory that
    is moved into place later (the demo's fitted vehicle and effect file): their paths are
    recorded where they will be.
    """
    def where(path) -> str:
        path = Path(path).resolve()
        if moved is not None and path.is_relative_to(Path(moved[0]).resolve()):
            return str(Path(moved[1]).resolve() / path.relative_to(Path(moved[0]).resolve()))
        return str(path)

    record: dict[str, Any] = {"vehicle": vehicle.name}
    source = vehicle_file if vehicle_file is not None else vehicle.source
    if source is not None and Path(source).is_file():
        record["vehicle_file"] = where(source)
        record["vehicle_sha256"] = file_sha256(source)
    record["effect_files"] = [{"path": where(f), "sha256": file_sha256(f)}
                              for f in vehicle.effect_files]
    record["thruster_lag"] = float(vehicle.effects.get("thruster_lag", {}).get("tau", 0.0))
    record["thruster_delay"] = float(vehicle.effects.get("thruster_delay", {}).get("d", 0.0))
    record["voltage"] = vehicle.design_voltage
    if initial is not None:
        shown = np.asarray(initial, float).copy()
        shown[list(_ANGLES)] = np.degrees(shown[list(_ANGLES)])
        record["initial"] = {n: float(v) for n, v in zip(_STATES, shown)}
    return record


def designed_vehicle(schedule: Any, vehicle_file: str | Path | None = None,
                     effect_files: Sequence = ()) -> tuple[Vehicle, list[str]]:
    """The vehicle to export or simulate ``schedule`` (a :class:`~odin_ocp.model.schedule.Schedule`) with,
    and one-line warnings.

    * ``vehicle_file`` given (``--vehicle``): that vehicle; a warning when the schedule
      records another vehicle file (path or content).
    * else the recorded vehicle file with the recorded effect files: an error when a file
      is missing (nothing else would be right), a warning when its content changed since
      (it is used as it is now).
    * else (a schedule without a record): the shipped ODIN.

    ``effect_files`` (``--effect-file``) are added in every case. A thruster lag that differs
    from the recorded one is a warning.

    Raises
    ------
    ScheduleError
        The recorded vehicle or effect file no longer exists.
    """
    from .vehicle import load_vehicle

    record = schedule.design
    recorded = record.get("vehicle_file")
    warnings: list[str] = []
    files: list = []
    if vehicle_file is not None:
        vehicle = load_vehicle(vehicle_file)
        if recorded is not None and (Path(vehicle_file).resolve() != Path(recorded)
                                     and file_sha256(vehicle_file) != record.get("vehicle_sha256")):
            warnings.append(f"schedule '{schedule.name}' was designed for vehicle {record.get('vehicle')} "
                            f"({recorded}); using --vehicle {vehicle_file} ({vehicle.name}) as asked")
    elif recorded is not None:
        if not Path(recorded).is_file():
            raise ScheduleError(f"schedule '{schedule.name}' was designed for vehicle file {recorded}, which no "
                                "longer exists; pass the vehicle with --vehicle FILE")
        vehicle = load_vehicle(recorded)
        if file_sha256(recorded) != record.get("vehicle_sha256"):
            warnings.append(f"vehicle file {recorded} changed since schedule '{schedule.name}' was designed for "
                            "it (sha256 differs); using it as it is now")
        for entry in record.get("effect_files") or ():
            path = Path(str(entry.get("path", "")))
            if not path.is_file():
                raise ScheduleError(f"schedule '{schedule.name}' was designed with effect file {path}, which no "
                                    "longer exists; pass it with --effect-file FILE")
            if file_sha256(path) != entry.get("sha256"):
                warnings.append(f"effect file {path} changed since schedule '{schedule.name}' was designed with "
                                "it (sha256 differs); using it as it is now")
            files.append(path)
    else:
        vehicle = load_vehicle()
    vehicle = vehicle.with_effect_files([*files, *effect_files])
    lag = float(vehicle.effects.get("thruster_lag", {}).get("tau", 0.0))
    if "thruster_lag" in record and abs(lag - float(record["thruster_lag"])) > 1e-12:
        warnings.append(f"schedule '{schedule.name}' was designed for a thruster lag of {record['thruster_lag']:g} s, "
                        f"vehicle {vehicle.name} has {lag:g} s (thruster_lag.tau)")
    return vehicle, warnings


def check_design(record: Any, path: str | Path) -> None:
    """A ``designed_for`` record: known fields, a path and a hash as text, numbers where numbers go."""
    if not isinstance(record, dict):
        raise ScheduleError(f"{path}: field 'designed_for' must map {', '.join(DESIGN_FIELDS)}")
    reject_unknown(record, DESIGN_FIELDS, ScheduleError, path, "designed_for.")
    for key in ("vehicle_file", "vehicle_sha256"):
        if key in record and not isinstance(record[key], str):
            raise ScheduleError(f"{path}: field 'designed_for.{key}' must be text")
    for key in ("thruster_lag", "thruster_delay"):
        if key in record and finite_number(record[key], ScheduleError, f"{path}: field 'designed_for.{key}'") < 0:
            raise ScheduleError(f"{path}: field 'designed_for.{key}' must not be negative")
    if record.get("voltage") is not None and finite_number(record["voltage"], ScheduleError, f"{path}: field 'designed_for.voltage'") <= 0:
        raise ScheduleError(f"{path}: field 'designed_for.voltage' must be a positive voltage or null")
    initial = record.get("initial")
    if initial is not None:
        if not isinstance(initial, dict):
            raise ScheduleError(f"{path}: field 'designed_for.initial' must map {', '.join(_STATES)} to numbers")
        reject_unknown(initial, _STATES, ScheduleError, path, "designed_for.initial.")
        for key, value in initial.items():
            finite_number(value, ScheduleError, f"{path}: field 'designed_for.initial.{key}'")
    files = record.get("effect_files") or []
    if not isinstance(files, list) or not all(isinstance(f, dict) and isinstance(f.get("path"), str) for f in files):
        raise ScheduleError(f"{path}: field 'designed_for.effect_files' must list {{path, sha256}} entries")
