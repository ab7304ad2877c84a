"""The thruster part of a vehicle file: configuration, allocation, limits and thruster models.

A vehicle file's ``thrusters`` section (docs/vehicle.md section 3) gives the 6 x n thruster
configuration matrix (or each thruster's position and direction, or ODIN's two 3 x 4 thrust
control matrices), the allocation, per-thruster limits, voltage-to-thrust tables and PWM
command tables. :func:`thruster_description` validates it; every error names the file and
the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..common.checks import finite_number
from ..common.errors import VehicleFileError
from .command_tables import CommandTable, command_table_from_document

#: ODIN's number of thrusters (deprecated: a vehicle has any number n >= 1, its
#: ``Vehicle.n_thrusters``; kept importable for code that still names ODIN's eight).
N_THRUSTERS = 8
#: Thrusters of ODIN's legacy form (two 3 x 4 thrust control matrices).
_LEGACY_THRUSTERS = 8
#: Wrench rows of the configuration matrix.
WRENCH_ROWS = ("F1", "F2", "F3", "tau1", "tau2", "tau3")
#: Ways to turn a wrench into thrusts (``thrusters.allocation``).
ALLOCATIONS = ("minimum_norm", "within_limits")
# Rows of the wrench ODIN's two 3 x 4 thrust control matrices produce (docs/spec.md section 3).
_LEGACY_ROWS = {"tcm_horizontal": ((0, 1, 5), slice(0, 4)), "tcm_vertical": ((2, 3, 4), slice(4, 8))}


@dataclass(frozen=True)
class ThrusterTable:
    """Piecewise-linear voltage-to-thrust map of one thruster (both increasing)."""

    volts: np.ndarray
    thrust: np.ndarray


_THRUSTER_FIELDS = {"configuration", "geometry", "tcm_horizontal", "tcm_vertical", "allocation", "limits",
                    "model", "commands", "note", "source", "assumption"}
_NOTES = {"note", "source", "assumption"}


def thruster_description(thrusters: dict, path: Path) -> dict[str, Any]:
    """Validate a vehicle file's ``thrusters`` section.

    The configuration is given in one of three forms: ``configuration`` (the 6 x n
    matrix, rows F1 F2 F3 tau1 tau2 tau3), ``geometry`` (per thruster ``position`` from
    the centre of gravity, m, and ``direction`` of positive thrust, body frame) or ODIN's
    ``tcm_horizontal`` + ``tcm_vertical`` (docs/spec.md section 3).

    Returns
    -------
    dict
        The thruster fields of :class:`Vehicle` (configuration, limits, tables, allocation).
    """
    unknown = set(thrusters) - _THRUSTER_FIELDS
    if unknown:
        raise VehicleFileError(f"{path}: field 'thrusters.{sorted(map(str, unknown))[0]}' is not known "
                               f"(known: {', '.join(sorted(_THRUSTER_FIELDS - _NOTES))})")
    configuration = _configuration(thrusters, path)
    n = configuration.shape[1]
    allocation = thrusters.get("allocation", "minimum_norm")
    if allocation not in ALLOCATIONS:
        raise VehicleFileError(f"{path}: field 'thrusters.allocation' must be one of {', '.join(ALLOCATIONS)}, "
                               f"got {allocation!r}")

    limits = thrusters.get("limits")
    if not isinstance(limits, dict):
        raise VehicleFileError(f"{path}: field 'thrusters.limits' is missing or not a mapping")
    _known(limits, {"forward", "reverse"}, path, "thrusters.limits")
    forward = _vector(limits, "forward", path, "thrusters.limits", length=n, positive=True)
    reverse = _vector(limits, "reverse", path, "thrusters.limits", length=n, positive=True)

    tables: tuple[ThrusterTable, ...] = ()
    if "model" in thrusters:
        tables = _voltage_tables(thrusters["model"], path, forward, reverse)
    commands: tuple[CommandTable, ...] = ()
    command_voltage = None
    if "commands" in thrusters:
        commands, command_voltage = _command_tables(thrusters["commands"], path, forward, reverse)
    return {"configuration": configuration, "thrust_forward": forward, "thrust_reverse": reverse,
            "thruster_tables": tables, "allocation": allocation, "command_tables": commands,
            "command_voltage": command_voltage}


def configuration_from_geometry(positions: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The 6 x n configuration matrix of thrusters at ``positions`` (n, 3) pushing along
    ``directions`` (n, 3, normalised here): force d, moment r x d per newton."""
    positions = np.asarray(positions, float)
    directions = np.asarray(directions, float)
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    return np.vstack([directions.T, np.cross(positions, directions).T])


def _configuration(thrusters: dict, path: Path) -> np.ndarray:
    forms = [k for k in ("configuration", "geometry", "tcm_horizontal") if k in thrusters]
    if "tcm_vertical" in thrusters and "tcm_horizontal" not in forms:
        forms.append("tcm_horizontal")
    if len(forms) != 1:
        raise VehicleFileError(f"{path}: field 'thrusters' needs exactly one of 'configuration' (6 x n matrix), "
                               "'geometry' (positions and directions) or 'tcm_horizontal' + 'tcm_vertical'")
    form = forms[0]
    if form == "configuration":
        value = thrusters["configuration"]
        width = len(value[0]) if isinstance(value, list) and value and isinstance(value[0], list) else 0
        return _matrix(thrusters, "configuration", (6, max(width, 1)), path)
    if form == "geometry":
        entries = thrusters["geometry"]
        if not isinstance(entries, list) or not entries:
            raise VehicleFileError(f"{path}: field 'thrusters.geometry' must list one "
                                   "{position: [x, y, z], direction: [x, y, z]} per thruster")
        positions, directions = [], []
        for i, entry in enumerate(entries, start=1):
            where = f"thrusters.geometry[{i}]"
            if not isinstance(entry, dict):
                raise VehicleFileError(f"{path}: field '{where}' must map 'position' and 'direction'")
            _known(entry, {"position", "direction"}, path, where)
            positions.append(_vector(entry, "position", path, where, length=3))
            directions.append(_vector(entry, "direction", path, where, length=3))
            if np.linalg.norm(directions[-1]) < 1e-9:
                raise VehicleFileError(f"{path}: field '{where}.direction' must not be zero")
        return configuration_from_geometry(np.array(positions), np.array(directions))
    configuration = np.zeros((6, _LEGACY_THRUSTERS))
    for key, (rows, columns) in _LEGACY_ROWS.items():
        configuration[np.ix_(rows, range(_LEGACY_THRUSTERS)[columns])] = _matrix(thrusters, key, (3, 4), path)
    return configuration


def _voltage_tables(model: Any, path: Path, forward: np.ndarray, reverse: np.ndarray) -> tuple[ThrusterTable, ...]:
    tables_doc = _table_list(model, "model", {"tables"}, len(forward), path)
    tables = []
    for i, table in enumerate(tables_doc, start=1):
        where = f"thrusters.model.tables[{i}]"
        if not isinstance(table, dict):
            raise VehicleFileError(f"{path}: field '{where}' must map 'volts' and 'thrust'")
        volts = _vector(table, "volts", path, where, length=None)
        thrust = _vector(table, "thrust", path, where, length=None)
        if len(volts) != len(thrust) or len(volts) < 2:
            raise VehicleFileError(
                f"{path}: field '{where}' needs as many 'volts' as 'thrust' entries (at least 2)")
        if np.any(np.diff(volts) <= 0) or np.any(np.diff(thrust) <= 0):
            raise VehicleFileError(f"{path}: field '{where}' must be strictly increasing in volts and thrust")
        if thrust[-1] < forward[i - 1] or thrust[0] > -reverse[i - 1]:
            raise VehicleFileError(
                f"{path}: field '{where}' does not span thruster {i}'s limits "
                f"(-{reverse[i - 1]:g} N .. {forward[i - 1]:g} N)")
        tables.append(ThrusterTable(volts=volts, thrust=thrust))
    return tuple(tables)

def _command_tables(commands: Any, path: Path, forward: np.ndarray,
                    reverse: np.ndarray) -> tuple[tuple[CommandTable, ...], float | None]:
    """The PWM command tables and the supply voltage the limits assume.

    Tables at several voltages need ``thrusters.commands.voltage``; single measured curves
    (``curve``) take it as the voltage they were measured at, or have none (None).
    """
    tables_doc = _table_list(commands, "commands", {"tables", "voltage"}, len(forward), path)
    curves = [isinstance(node, dict) and "curve" in node for node in tables_doc]
    if any(curves) and not all(curves):
        odd = curves.index(not curves[0]) + 1
        raise VehicleFileError(f"{path}: field 'thrusters.commands.tables[{odd}]': a single measured curve "
                               "beside tables at several voltages; give every thruster the same kind")
    voltage = None
    if "voltage" in commands and commands["voltage"] is not None:
        voltage = _check_number(commands["voltage"], "thrusters.commands.voltage", path, positive=True)
    elif not all(curves):
        raise VehicleFileError(f"{path}: field 'thrusters.commands.voltage' (the supply voltage the limits "
                               "assume) is missing")
    tables = []
    for i, node in enumerate(tables_doc, start=1):
        where = f"thrusters.commands.tables[{i}]"
        table = command_table_from_document(node, path, where, voltage if curves[i - 1] else None)
        if not table.single_curve and not table.voltages[0] <= voltage <= table.voltages[-1]:
            raise VehicleFileError(f"{path}: field 'thrusters.commands.voltage' = {voltage:g} V is outside "
                                   f"thruster {i}'s tables ({table.voltages[0]:g} V .. {table.voltages[-1]:g} V)")
        if table.single_curve and table.stated_voltage is not None and voltage is not None \
                and abs(table.stated_voltage - voltage) > 1e-9:
            raise VehicleFileError(f"{path}: field 'thrusters.commands.voltage' = {voltage:g} V differs from "
                                   f"thruster {i}'s only table ({table.stated_voltage:g} V)")
        low, high = table.range_at(voltage if not table.single_curve else None)
        at = f"at {voltage:g} V" if voltage is not None else "(its measured curve)"
        if forward[i - 1] > high + 1e-9 or reverse[i - 1] > -low + 1e-9:
            raise VehicleFileError(
                f"{path}: field 'thrusters.limits': thruster {i}'s limits (-{reverse[i - 1]:g} N .. "
                f"{forward[i - 1]:g} N) exceed its command table {at} ({low:.3f} N .. {high:.3f} N)")
        tables.append(table)
    return tuple(tables), voltage


def _table_list(node: Any, section: str, allowed: set, count: int, path: Path) -> list:
    """The ``thrusters.<section>.tables`` list, one entry per thruster."""
    where = f"thrusters.{section}"
    if not isinstance(node, dict) or not isinstance(node.get("tables"), list):
        raise VehicleFileError(f"{path}: field '{where}.tables' is missing or not a list")
    _known(node, allowed, path, where)
    if len(node["tables"]) != count:
        raise VehicleFileError(f"{path}: field '{where}.tables' needs {count} tables, got {len(node['tables'])}")
    return node["tables"]


def _known(node: dict, allowed: set, path: Path, where: str) -> None:
    unknown = set(node) - allowed - _NOTES
    if unknown:
        raise VehicleFileError(f"{path}: field '{where}.{sorted(map(str, unknown))[0]}' is not known "
                               f"(known: {', '.join(sorted(allowed))})")


def _check_number(value: Any, field_name: str, path: Path, positive: bool = False) -> float:
    return finite_number(value, VehicleFileError, f"{path}: field '{field_name}'", positive)


def _vector(node: dict, key: str, path: Path, where: str, length: int | None,
            positive: bool = False) -> np.ndarray:
    name = f"{where}.{key}"
    if key not in node:
        raise VehicleFileError(f"{path}: field '{name}' is missing")
    value = node[key]
    if not isinstance(value, list):
        raise VehicleFileError(f"{path}: field '{name}' must be a list of numbers")
    if length is not None and len(value) != length:
        raise VehicleFileError(f"{path}: field '{name}' needs {length} entries, got {len(value)}")
    return np.array([_check_number(v, f"{name}[{i + 1}]", path, positive) for i, v in enumerate(value)])


def _matrix(node: dict, key: str, shape: tuple[int, int], path: Path) -> np.ndarray:
    name = f"thrusters.{key}"
    value = node.get(key)
    if value is None:
        raise VehicleFileError(f"{path}: field '{name}' is missing")
    if (not isinstance(value, list) or len(value) != shape[0]
            or any(not isinstance(row, list) or len(row) != shape[1] for row in value)):
        what = f"{shape[0]} x {shape[1]}" if key != "configuration" else "6 x n (rows F1 F2 F3 tau1 tau2 tau3)"
        raise VehicleFileError(f"{path}: field '{name}' must be a {what} matrix")
    return np.array([[_check_number(v, f"{name}[{r + 1}][{c + 1}]", path) for c, v in enumerate(row)]
                     for r, row in enumerate(value)])


__all__ = ["N_THRUSTERS", "WRENCH_ROWS", "ALLOCATIONS", "ThrusterTable", "thruster_description",
           "configuration_from_geometry"]
