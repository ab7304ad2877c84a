"""Vehicle files: loading, validation and the flat parameter vector.

A vehicle file (YAML) holds the rigid-body and hydrodynamic values (the seed's Table 1
for ODIN), the thrusters (a 6 x n configuration matrix, or their positions and
directions; the allocation; per-thruster limits; voltage-to-thrust tables and/or PWM
command tables) and the effects the model includes. docs/vehicle.md walks through one.
Loading validates every field; an error names the file, the field and the fault.
"""

from __future__ import annotations

import copy
import os
import warnings
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from ..common.checks import finite_number, reject_unknown
from ..common.errors import OdinWarning, VehicleFileError
from ..common.fileio import plain_data
from .command_tables import CommandTable
from .effects import effect_set, parameter_table
from .thruster_description import (ALLOCATIONS, N_THRUSTERS, WRENCH_ROWS, ThrusterTable,  # noqa: F401
                                   configuration_from_geometry, thruster_description)
from .parameters import DOFS, MODEL_PARAMETERS, ROTATION, TRANSLATION

#: Top-level fields of a vehicle file; any other key is refused (a misspelt field would
#: otherwise be silently ignored and the default model used).
VEHICLE_FIELDS = ("name", "description", "source", "mass", "buoyancy_force", "cb_offset", "added_mass",
                  "inertia", "added_inertia", "drag", "thrusters", "effects", "effect_files", "fitted")


def default_vehicle_path() -> Path:
    """Path of the ODIN vehicle file shipped with the package."""
    return Path(str(resources.files("odin_ocp") / "data" / "odin.yaml"))


@dataclass(frozen=True)
class Vehicle:
    """A validated vehicle description.

    Attributes
    ----------
    name : str
        Vehicle name.
    values : dict
        Every model parameter of docs/spec.md section 10 by name (``mass``, ``drag.linear.surge``...).
    configuration : numpy.ndarray (6, n)
        Thruster configuration matrix: wrench ``(F1, F2, F3, tau1, tau2, tau3)`` per newton
        of each thruster's thrust.
    thrust_forward, thrust_reverse : numpy.ndarray
        Largest forward thrust and largest reverse thrust magnitude per thruster, N.
    thruster_tables : tuple of ThrusterTable
        Voltage-to-thrust tables, thrusters 1..n (empty when the file has none).
    allocation : {"minimum_norm", "within_limits"}
        How a wrench becomes thrusts (:func:`odin_ocp.model.thrusters.wrench_to_thrusts`).
    command_tables : tuple of CommandTable
        PWM command tables, thrusters 1..n (empty when the file has none).
    command_voltage : float or None
        Supply voltage the limits assume, V (with command tables).
    design_voltage : float or None
        The supply voltage chosen for a design (:meth:`at_voltage`); None: the file's limits.
    effects : dict
        Effect name -> {parameter: value} for every effect the model includes.
    source : pathlib.Path or None
        File the vehicle was read from.
    document : dict
        The file's content as read (kept so that writing preserves comments' intent).
    user_effects : tuple of Effect subclasses
        User effects (docs/spec.md section 11) the model includes, from ``effect_files``.
    effect_files : tuple of pathlib.Path
        The user effect files (absolute); a saved vehicle records them relative to itself.
    """

    name: str
    values: dict[str, float]
    configuration: np.ndarray
    thrust_forward: np.ndarray
    thrust_reverse: np.ndarray
    thruster_tables: tuple[ThrusterTable, ...] = ()
    effects: dict[str, dict[str, float]] = field(default_factory=dict)
    source: Path | None = None
    document: dict = field(default_factory=dict, repr=False, compare=False)
    allocation: str = "minimum_norm"
    command_tables: tuple[CommandTable, ...] = ()
    command_voltage: float | None = None
    user_effects: tuple = ()
    effect_files: tuple = ()
    design_voltage: float | None = None

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters (columns of the configuration matrix)."""
        return int(self.configuration.shape[1])

    @property
    def net_weight(self) -> float:
        """m g - rho g V in N (negative: the vehicle is positively buoyant)."""
        from .parameters import GRAVITY

        return self.values["mass"] * GRAVITY - self.values["buoyancy_force"]

    @property
    def hold_force(self) -> float:
        """Body heave force F3 that holds depth at zero attitude, N."""
        return -self.net_weight

    def effect_catalogue(self) -> tuple:
        """Every effect the vehicle's model has: the built-ins, then its user effects."""
        return effect_set(self.user_effects, self.n_thrusters)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the model's flat parameter vector (built-ins first, then user effects)."""
        return MODEL_PARAMETERS + tuple(parameter_table(self.effect_catalogue()))

    def parameter_vector(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """The flat parameter vector (order of :attr:`parameter_names`).

        Effects the vehicle does not include take their neutral values.

        Parameters
        ----------
        overrides : mapping, optional
            Parameter name -> value, applied last.
        """
        table = parameter_table(self.effect_catalogue())
        names = MODEL_PARAMETERS + tuple(table)
        index = {name: i for i, name in enumerate(names)}
        vector = np.empty(len(names))
        for name, value in self.values.items():
            vector[index[name]] = value
        for name, (effect, short, parameter) in table.items():
            vector[index[name]] = self.effects.get(effect.name, {}).get(short, parameter.neutral)
        for name, value in (overrides or {}).items():
            if name not in index:
                raise KeyError(f"unknown parameter {name!r}")
            vector[index[name]] = value
        return vector

    def at_voltage(self, voltage: float) -> "Vehicle":
        """This vehicle at a battery's supply voltage: each thruster's limits become the smaller
        of the vehicle file's and what its command table gives at ``voltage``.

        A lower voltage only removes thrust; the file's limits stay the most a design may ask
        (they may be an operator's choice below the table's). A single measured curve takes
        only its own stated voltage (docs/vehicle.md).

        Raises
        ------
        odin_ocp.common.errors.ThrusterTableError
            No command tables, or a voltage outside them (or not a single curve's).
        """
        from ..common.errors import ThrusterTableError

        if not self.command_tables:
            raise ThrusterTableError(f"vehicle {self.name} has no PWM command tables (thrusters.commands): "
                                     "a supply voltage cannot change its limits")
        forward, reverse = self.thrust_forward.astype(float).copy(), self.thrust_reverse.astype(float).copy()
        for i, table in enumerate(self.command_tables):
            try:
                low, high = table.range_at(voltage)
            except ThrusterTableError as exc:
                raise ThrusterTableError(f"vehicle {self.name}: thruster {i + 1}: {exc}") from None
            forward[i], reverse[i] = min(forward[i], high), min(reverse[i], -low)
        return replace(self, values=dict(self.values), thrust_forward=forward, thrust_reverse=reverse,
                       design_voltage=float(voltage))

    def with_effect_files(self, files) -> "Vehicle":
        """A copy with the user effects of ``files`` added (a file already included is skipped).

        Raises
        ------
        odin_ocp.model.effect_files.EffectFileError
            One line naming the file (and line) when a file cannot be used.
        """
        from .effect_files import EffectFileError, load_effect_file

        paths = list(self.effect_files)
        classes = list(self.user_effects)
        for file in files or ():
            path = Path(file).resolve()
            if path in paths:
                continue
            for cls in load_effect_file(path, self.n_thrusters):
                clash = next((c for c in classes if c.name == cls.name), None)
                if clash is not None:
                    raise EffectFileError(f"{path}: effect '{cls.name}' is already defined by another effect file")
                classes.append(cls)
            paths.append(path)
        if len(paths) == len(self.effect_files):
            return self
        return replace(self, user_effects=tuple(classes), effect_files=tuple(paths))

    def with_effects(self, effects: Mapping[str, Mapping[str, float]],
                     fitted: Mapping[str, Any] | None = None, origin: str | None = None) -> "Vehicle":
        """A copy of this vehicle with ``effects`` added (replacing same-named ones).

        Parameters
        ----------
        effects : mapping
            Effect name -> {parameter: value}.
        fitted : mapping, optional
            Provenance to record in the file (``fitted:`` section), e.g. standard errors.
        origin : str, optional
            Where ``effects`` came from, for error messages (e.g. ``"--effect"``); default the
            vehicle file.
        """
        merged = {k: dict(v) for k, v in self.effects.items()}
        catalogue = self.effect_catalogue()
        for effect, params in effects.items():
            _check_effect(effect, params, origin or self.source or Path("<effects>"), catalogue)
            merged.setdefault(effect, {}).update({k: float(v) for k, v in params.items()})
        document = copy.deepcopy(self.document)
        document["effects"] = merged
        if fitted is not None:
            document["fitted"] = plain_data(fitted)
        return replace(self, values=dict(self.values), effects=merged, document=document)

    def nominal(self) -> "Vehicle":
        """This vehicle with no effects (the nominal model)."""
        document = copy.deepcopy(self.document)
        document["effects"] = {}
        return replace(self, values=dict(self.values), effects={}, document=document)

    def to_yaml(self, directory: str | Path | None = None) -> str:
        """The vehicle as YAML text (values as held, effects included).

        Parameters
        ----------
        directory : path-like, optional
            Where the file will live: user effect files are recorded relative to it
            (absolute paths when omitted).
        """
        document = copy.deepcopy(self.document)
        document["effects"] = plain_data(self.effects)
        document.pop("effect_files", None)
        if self.effect_files:
            base = Path(directory).resolve() if directory is not None else None
            document["effect_files"] = [os.path.relpath(f, base) if base is not None else str(f)
                                        for f in self.effect_files]
        _relocate_command_files(document, self.source, directory)
        return yaml.safe_dump(plain_data(document), sort_keys=False)

    def save(self, path: str | Path, directory: str | Path | None = None) -> Path:
        """Write the vehicle file atomically, user effect files recorded relative to it.

        Parameters
        ----------
        path : path-like
        directory : path-like, optional
            The directory the file will finally live in, when ``path`` is in a staging
            directory that is renamed later (the relative paths must hold from there).
        """
        from ..common.fileio import write_text

        return write_text(path, self.to_yaml(directory if directory is not None else Path(path).parent))


def _relocate_command_files(document: dict, source: Path | None, directory: str | Path | None) -> None:
    """Rewrite command-table CSV paths (relative to the file read) for a file in ``directory``."""
    commands = (document.get("thrusters") or {}).get("commands") or {}
    tables = commands.get("tables") if isinstance(commands, dict) else None
    if not isinstance(tables, list) or source is None:
        return
    origin = Path(source).resolve().parent
    base = Path(directory).resolve() if directory is not None else None
    relocated = []
    for k, table in enumerate(tables):
        if not isinstance(table, dict) or not isinstance(table.get("files"), dict):
            continue
        files = {}
        for volts, name in table["files"].items():
            full = Path(name) if Path(name).is_absolute() else origin / name
            files[volts] = os.path.relpath(full, base) if base is not None else str(full)
        relocated.append((k, {**table, "files": files}))
    # A new mapping per table: YAML aliases share one dict between thrusters.
    for k, table in relocated:
        tables[k] = table


def load_vehicle(path: str | Path | None = None) -> Vehicle:
    """Read and validate a vehicle file.

    Parameters
    ----------
    path : path-like, optional
        The YAML file; the shipped ODIN file when omitted.

    Raises
    ------
    VehicleFileError
        One line naming the file, the field and what is wrong.
    """
    from ..common.fileio import read_yaml

    path = Path(path) if path is not None else default_vehicle_path()
    return vehicle_from_document(read_yaml(path, VehicleFileError, "vehicle file"), path)


def vehicle_from_document(document: Any, path: Path) -> Vehicle:
    """Validate a parsed vehicle document (see :func:`load_vehicle`)."""
    if not isinstance(document, dict):
        raise VehicleFileError(f"{path}: a vehicle file must be a mapping of fields")
    _reject_unknown_fields(document, path)

    def number(keys: tuple[str, ...], positive: bool = False, nonnegative: bool = False) -> float:
        node: Any = document
        for i, key in enumerate(keys):
            if not isinstance(node, dict) or key not in node:
                raise VehicleFileError(f"{path}: field '{'.'.join(keys[:i + 1])}' is missing")
            node = node[key]
        return _check_number(node, ".".join(keys), path, positive, nonnegative)

    values: dict[str, float] = {
        "mass": number(("mass",), positive=True),
        "buoyancy_force": number(("buoyancy_force",), positive=True),
        "cb_offset.z": number(("cb_offset", "z")),
    }
    for dof in TRANSLATION:
        values[f"added_mass.{dof}"] = number(("added_mass", dof), nonnegative=True)
    for dof in ROTATION:
        values[f"inertia.{dof}"] = number(("inertia", dof), positive=True)
        values[f"added_inertia.{dof}"] = number(("added_inertia", dof), nonnegative=True)
    for kind in ("linear", "quadratic"):
        for dof in DOFS:
            values[f"drag.{kind}.{dof}"] = number(("drag", kind, dof), nonnegative=True)

    thrusters = document.get("thrusters")
    if not isinstance(thrusters, dict):
        raise VehicleFileError(f"{path}: field 'thrusters' is missing or not a mapping")
    description = thruster_description(thrusters, path)

    name = document.get("name", path.stem)
    vehicle = Vehicle(name=str(name), values=values, effects={}, source=path, document=document, **description)
    vehicle = vehicle.with_effect_files(_effect_files(document, path))
    effects_doc = document.get("effects") or {}
    if not isinstance(effects_doc, dict):
        raise VehicleFileError(f"{path}: field 'effects' must be a mapping of effect names")
    catalogue = vehicle.effect_catalogue()
    effects: dict[str, dict[str, float]] = {}
    for effect, params in effects_doc.items():
        effects[effect] = _check_effect(effect, params, path, catalogue)
    return replace(vehicle, effects=effects)


def _reject_unknown_fields(document: dict, path: Path) -> None:
    """Refuse unknown keys at the top level and in the rigid-body sections."""
    reject_unknown(document, VEHICLE_FIELDS, VehicleFileError, path)
    sections = {"cb_offset": ("z",), "added_mass": TRANSLATION, "inertia": ROTATION,
                "added_inertia": ROTATION, "drag": ("linear", "quadratic")}
    for section, allowed in sections.items():
        if isinstance(document.get(section), dict):
            reject_unknown(document[section], allowed, VehicleFileError, path, f"{section}.")
    drag = document.get("drag")
    for kind in ("linear", "quadratic"):
        if isinstance(drag, dict) and isinstance(drag.get(kind), dict):
            reject_unknown(drag[kind], DOFS, VehicleFileError, path, f"drag.{kind}.")


def _effect_files(document: dict, path: Path) -> list[Path]:
    """The ``effect_files`` a vehicle file records, relative to the file (docs/spec.md section 11)."""
    files = document.get("effect_files") or []
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise VehicleFileError(f"{path}: field 'effect_files' must be a list of file paths")
    resolved = []
    for entry in files:
        file = (path.parent / entry) if not Path(entry).is_absolute() else Path(entry)
        if not file.is_file():
            raise VehicleFileError(f"{path}: field 'effect_files': effect file {entry} not found "
                                   f"(looked for {file})")
        resolved.append(file)
    return resolved


def _check_number(value: Any, field_name: str, path: Path, positive: bool = False,
                  nonnegative: bool = False) -> float:
    return finite_number(value, VehicleFileError, f"{path}: field '{field_name}'", positive, nonnegative)


def _check_effect(effect: Any, params: Any, path: Path, catalogue) -> dict[str, float]:
    known = {e.name: e for e in catalogue}
    if effect not in known:
        raise VehicleFileError(
            f"{path}: field 'effects.{effect}' is not a known effect (known: {', '.join(known)}; "
            f"a user effect needs its file in 'effect_files' or --effect-file)")
    if not isinstance(params, Mapping):
        raise VehicleFileError(f"{path}: field 'effects.{effect}' must map parameter names to numbers")
    table = known[effect].parameters
    checked = {}
    for pname, value in params.items():
        if pname not in table:
            raise VehicleFileError(
                f"{path}: field 'effects.{effect}.{pname}' is not a parameter of {effect} "
                f"(known: {', '.join(table)})")
        number = _check_number(value, f"effects.{effect}.{pname}", path)
        # A negative dead zone or sag is no physics: the thrust would jump at zero or grow with the load.
        if effect in ("drag", "thruster_gain", "thruster_lag", "thruster_delay", "added_mass", "thrust_dead_zone",
                      "supply_sag") and number < 0:
            raise VehicleFileError(f"{path}: field 'effects.{effect}.{pname}' must not be negative, got {number:g}")
        parameter = table[pname]
        if parameter.implausible(number):
            low, high = parameter.plausible
            unit = f" {parameter.unit}" if parameter.unit not in ("", "1") else ""
            warnings.warn(f"{path}: field 'effects.{effect}.{pname}' = {number:g}{unit} is far outside its plausible "
                          f"range ({low:g} to {high:g}{unit}); check the value and its unit", OdinWarning, stacklevel=2)
        checked[pname] = number
    return checked
