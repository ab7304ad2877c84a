"""The vehicle a run was made with: found from what the run records, or checked against the one given.

A run records its vehicle in its metadata (docs/spec.md section 5): ``# vehicle: NAME``,
and, when written by ``synth``, ``# vehicle_file: PATH`` and ``# vehicle_sha256: HEX``
(the file's bytes). :func:`run_vehicle` finds that vehicle, so that a BlueROV2 run is
not diagnosed as ODIN: the recorded file when it is still there unchanged, else the
shipped vehicle (ODIN, or one of the examples, ``odin-ocp examples``) with that hash,
else the shipped one of that name. A vehicle given on purpose must be the one the runs
name, and the runs of one diagnosis or fit must all come from one vehicle: anything
else is refused in one line.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path
from typing import Sequence

from ...common.errors import RunFileError
from ...model.vehicle import Vehicle, default_vehicle_path, load_vehicle
from .run_file import Run

#: Metadata keys of the vehicle a run was made with.
NAME_KEY, FILE_KEY, HASH_KEY = "vehicle", "vehicle_file", "vehicle_sha256"


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def vehicle_metadata(vehicle: Vehicle) -> dict[str, str]:
    """What a run made with ``vehicle`` records of it (name, and its file and hash when it has one)."""
    metadata = {NAME_KEY: vehicle.name}
    source = vehicle.source
    if source is not None and Path(source).is_file():
        metadata[FILE_KEY] = str(Path(source).resolve())
        metadata[HASH_KEY] = file_sha256(source)
    return metadata


def recorded_name(run: Run) -> str | None:
    """The name of the vehicle ``run`` records, or None. ``odin-ocp import`` once wrote
    ``NAME (6 thrusters)``: that is the vehicle NAME."""
    name = re.sub(r"\s*\(\d+ thrusters\)$", "", run.metadata.get(NAME_KEY, "").strip())
    return name or None


def check_one_vehicle(runs: Sequence[Run]) -> str | None:
    """The one vehicle name the runs record (None when none does).

    Raises
    ------
    RunFileError
        When two runs record different vehicles.
    """
    names: dict[str, str] = {}
    for run in runs:
        name = recorded_name(run)
        if name is not None and not any(same_name(name, known) for known in names):
            names[name] = run.name
    if len(names) > 1:
        (first, a), (second, b) = list(names.items())[:2]
        raise RunFileError(f"runs of two vehicles: '{a}' was made with {first}, '{b}' with {second}; "
                           f"diagnose or fit the runs of one vehicle at a time")
    return next(iter(names), None)


def check_run_vehicle(runs: Sequence[Run], vehicle: Vehicle, given: str = "--vehicle") -> None:
    """Refuse ``vehicle`` for runs that record another one (or runs of two vehicles).

    Raises
    ------
    RunFileError
        One line naming the run, the vehicle it records and the one given.
    """
    name = check_one_vehicle(runs)
    if name is not None and not same_name(name, vehicle.name):
        run = next(r for r in runs if same_name(recorded_name(r) or "", name))
        source = f" ({vehicle.source})" if vehicle.source is not None else ""
        raise RunFileError(f"run '{run.name}' was made with the vehicle '{name}', not '{vehicle.name}' "
                           f"of {given}{source}: give the vehicle the run was made with")


def run_vehicle(runs: Sequence[Run]) -> Vehicle:
    """The vehicle ``runs`` record (the shipped ODIN when none records one).

    Raises
    ------
    RunFileError
        When the runs record two vehicles, or one that cannot be found.
    """
    name = check_one_vehicle(runs)
    if name is None:
        return load_vehicle()
    run = next(r for r in runs if same_name(recorded_name(r) or "", name))
    recorded_file, recorded_hash = run.metadata.get(FILE_KEY, "").strip(), run.metadata.get(HASH_KEY, "").strip()
    if recorded_file and Path(recorded_file).is_file():
        if not recorded_hash or file_sha256(recorded_file) == recorded_hash:
            vehicle = load_vehicle(recorded_file)
            if same_name(vehicle.name, name):
                return vehicle
    shipped = shipped_vehicles()
    if recorded_hash:
        for path in shipped:
            if file_sha256(path) == recorded_hash:
                return load_vehicle(path)
    for path, shipped_name in shipped.items():
        if same_name(shipped_name, name):
            return load_vehicle(path)
    where = f" (file {recorded_file}, not found or changed)" if recorded_file else ""
    names = ", ".join(f"'{n}'" for n in dict.fromkeys(shipped.values()))
    raise RunFileError(f"run '{run.name}' was made with the vehicle '{name}'{where}, which is not a shipped "
                       f"vehicle (those are {names}): give its file with --vehicle FILE")


def same_name(a: str, b: str) -> bool:
    """Whether two vehicle names are one: without case and surrounding or repeated blanks
    (``odin`` is ``ODIN``)."""
    return " ".join(a.split()).casefold() == " ".join(b.split()).casefold()


def shipped_vehicles() -> dict[Path, str]:
    """Every vehicle file shipped with the package (ODIN first, then the examples), with its name."""
    import yaml

    from ...common.outputs import example_files

    paths = [default_vehicle_path()] + [p for n, p in example_files().items() if n.endswith(".yaml")]
    found: dict[Path, str] = {}
    for path in paths:
        try:
            document = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError):  # an example that is not a vehicle file
            continue
        if isinstance(document, dict) and "thrusters" in document and "mass" in document:
            found.setdefault(path, str(document.get("name", path.stem)))
    return found
