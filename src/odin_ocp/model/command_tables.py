"""Thruster command tables: measured thrust against PWM pulse width at several supply voltages.

docs/spec.md section 12. Blue Robotics publishes such a table for its T200 thruster
(shipped with the package as ``data/t200/``, one CSV per supply voltage). Thrust at
supply voltage ``V`` and pulse width ``w`` is linear in ``w`` within one voltage's table
and linear in ``V`` between the two nearest voltages, so at any voltage inside the tables
the thrust is again a piecewise-linear function of ``w`` (on the union of the two
tables' pulse widths) and inverts exactly.

The inverse (the pulse width that gives a thrust) searches the side of the dead band of the
thrust's sign, outwards from the neutral 1500 µs, and takes the first pulse width that
reaches the thrust: the smallest command that does, also where the measured curve is
not monotonic. Zero thrust is the neutral pulse width.

A table may also be a single measured curve at one supply voltage (or at a voltage no
one logged), as the 2016 BlueROV's ``measuredthrust.txt`` is: thrust against the
normalised command u = (PWM - 1500) / 400 or against the pulse width, embedded in the
vehicle file (``{command: normalised, curve: [[u, N], ...]}``). Its voltage is the
vehicle's ``thrusters.commands.voltage`` when the file states one, else unknown. The rule
for a single curve: no supply voltage is needed (``None`` selects the curve); a voltage
that differs from the curve's stated one, or any voltage when it states none, is refused.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..common.checks import as_number
from ..common.errors import ThrusterTableError, VehicleFileError

#: Pulse width of zero thrust, µs (the centre of an ESC's dead band).
NEUTRAL_PWM = 1500.0
#: Pulse widths per unit of the normalised command u = (PWM - 1500) / 400 (full range +-1).
PWM_PER_UNIT = 400.0
#: How far beyond a table's largest thrust (N) a thrust is still the largest one (solver round-off:
#: the thrust-limit checks accept 1e-6 N as well).
THRUST_TOLERANCE = 1e-6
#: Thrusts at most this large (N) are zero: allocation round-off, not a command.
ZERO_THRUST = 1e-9
KGF = 9.80665  # N per kilogram-force
#: Command table data sets shipped with the package (``data/<name>/``).
DATASETS = {"t200": "Blue Robotics T200, \"T200 Public Performance Data 10-20V September 2019\" workbook"}


@dataclass(frozen=True)
class CommandTable:
    """Thrust against PWM pulse width of one thruster at several supply voltages.

    Attributes
    ----------
    voltages : numpy.ndarray (k,)
        Supply voltages of the tables, strictly increasing, V; empty for a single curve
        measured at a voltage no one stated.
    pwm : tuple of numpy.ndarray
        Pulse widths of each voltage's table, strictly increasing, µs.
    thrust : tuple of numpy.ndarray
        Measured thrust at those pulse widths, N (negative: reverse).
    source : str
        Where the measurements come from.
    """

    voltages: np.ndarray
    pwm: tuple[np.ndarray, ...]
    thrust: tuple[np.ndarray, ...]
    source: str = ""

    @property
    def single_curve(self) -> bool:
        """One measured curve (one voltage, stated or not): no supply voltage needed."""
        return len(self.pwm) == 1

    @property
    def stated_voltage(self) -> float | None:
        """The single curve's supply voltage, V, when the vehicle file states one."""
        return float(self.voltages[0]) if len(self.voltages) == 1 else None

    def describe_voltages(self) -> str:
        """``10 V .. 20 V``, ``16 V`` or ``no stated voltage`` (for messages)."""
        if not len(self.voltages):
            return "one curve, no stated supply voltage"
        if len(self.voltages) == 1:
            return f"one curve at {self.voltages[0]:g} V"
        return f"{self.voltages[0]:g} V .. {self.voltages[-1]:g} V"

    def curve(self, voltage: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The exact piecewise-linear thrust curve ``(pwm, thrust)`` at a supply voltage.

        ``voltage`` may be None for a single curve (module docstring: the rule).

        Raises
        ------
        ThrusterTableError
            The voltage lies outside the tables, differs from a single curve's, or is
            missing for tables at several voltages.
        """
        if self.single_curve:
            stated = self.stated_voltage
            if voltage is not None and (stated is None or not abs(voltage - stated) <= 1e-9):
                if stated is None:
                    raise ThrusterTableError(f"{voltage:g} V: the command table is a single curve measured at no "
                                             "stated supply voltage; give no voltage")
                raise ThrusterTableError(f"{voltage:g} V: the command table is a single curve measured at "
                                         f"{stated:g} V; give {stated:g} V or no voltage")
            return self.pwm[0], self.thrust[0]
        v = self.voltages
        if voltage is None:
            raise ThrusterTableError(f"the command tables hold several supply voltages ({v[0]:g} V .. {v[-1]:g} V): "
                                     "give the supply voltage")
        if not (math.isfinite(voltage) and v[0] - 1e-9 <= voltage <= v[-1] + 1e-9):
            raise ThrusterTableError(f"{voltage:g} V is outside the command tables ({v[0]:g} V .. {v[-1]:g} V)")
        upper = int(min(max(np.searchsorted(v, voltage), 1), len(v) - 1)) if len(v) > 1 else 0
        if len(v) == 1 or abs(voltage - v[upper]) <= 1e-12:
            return self.pwm[upper], self.thrust[upper]
        lower = upper - 1
        if abs(voltage - v[lower]) <= 1e-12:
            return self.pwm[lower], self.thrust[lower]
        share = (voltage - v[lower]) / (v[upper] - v[lower])
        grid = np.union1d(self.pwm[lower], self.pwm[upper])
        blended = ((1 - share) * np.interp(grid, self.pwm[lower], self.thrust[lower])
                   + share * np.interp(grid, self.pwm[upper], self.thrust[upper]))
        return grid, blended

    def thrust_at(self, voltage: float | None, pwm: np.ndarray) -> np.ndarray:
        """Thrust (N) at pulse widths ``pwm`` (µs) and a supply voltage (V)."""
        grid, thrust = self.curve(voltage)
        return np.interp(np.asarray(pwm, float), grid, thrust)

    def range_at(self, voltage: float | None = None) -> tuple[float, float]:
        """Largest reverse thrust (negative) and forward thrust the table gives at a voltage, N."""
        grid, thrust = self.curve(voltage)
        return float(min(thrust.min(), 0.0)), float(max(thrust.max(), 0.0))

    def pwm_for(self, voltage: float | None, thrust: float) -> float:
        """Pulse width (µs) that gives ``thrust`` (N) at a supply voltage.

        Raises
        ------
        ThrusterTableError
            The table cannot give that thrust at that voltage.
        """
        if abs(thrust) <= ZERO_THRUST:
            return NEUTRAL_PWM
        grid, curve = self.curve(voltage)
        # Walk outwards from the neutral pulse width on the side of the thrust's sign.
        if thrust > 0:
            keep = grid >= NEUTRAL_PWM
            w, f = grid[keep], curve[keep]
        else:
            keep = grid <= NEUTRAL_PWM
            w, f = grid[keep][::-1], -curve[keep][::-1]
        target = abs(thrust)
        if len(w) == 0 or w[0] != NEUTRAL_PWM:
            w = np.concatenate([[NEUTRAL_PWM], w])
            f = np.concatenate([[np.interp(NEUTRAL_PWM, grid, curve) * np.sign(thrust)], f])
        reached = np.flatnonzero(f >= target)
        if len(reached) == 0 and target <= f.max() + THRUST_TOLERANCE:
            # A solver's level a hair beyond the table's largest thrust: that largest thrust.
            reached = np.flatnonzero(f >= f.max())
            target = float(f.max())
        if len(reached) == 0:
            side = "forward" if thrust > 0 else "reverse"
            low, high = self.range_at(voltage)
            limit = high if thrust > 0 else low
            at = f"at {voltage:g} V" if voltage is not None else f"({self.describe_voltages()})"
            raise ThrusterTableError(f"{thrust:.3f} N is beyond what the command table gives {at} "
                                     f"({side} at most {limit:.3f} N)")
        k = int(reached[0])
        if k == 0:
            return float(w[0])
        # Linear between the last pulse width below the target and the first one reaching it.
        share = (target - f[k - 1]) / (f[k] - f[k - 1])
        return float(w[k - 1] + share * (w[k] - w[k - 1]))


def shipped_dataset_dir(name: str) -> Path:
    """Directory of a command table data set shipped with the package (``data/<name>/``)."""
    return Path(str(resources.files("odin_ocp") / "data" / name))


def read_command_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Pulse widths (µs) and thrusts (N) of one voltage's table from a CSV file.

    Columns are found by name: ``PWM (µs)`` (or any column starting with ``PWM``) and
    ``Force (Kg f)`` (Blue Robotics' workbook, kilogram-force) or ``thrust`` (N).

    Raises
    ------
    VehicleFileError
        Missing file or column, a cell that is not a number, or pulse widths not increasing.
    """
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise VehicleFileError(f"{path}: cannot read command table ({getattr(exc, 'strerror', None) or exc})") from None
    rows = [row for row in csv.reader(text.splitlines()) if row and any(c.strip() for c in row)]
    if not rows:
        raise VehicleFileError(f"{path}: command table is empty")
    header = [h.strip() for h in rows[0]]
    pwm_col = next((i for i, h in enumerate(header) if h.lower().startswith("pwm")), None)
    force_col = next((i for i, h in enumerate(header) if re.fullmatch(r"force \(kg ?f\)", h.lower())), None)
    scale = KGF
    if force_col is None:
        force_col = next((i for i, h in enumerate(header) if h.lower() in ("thrust", "thrust (n)", "force (n)")), None)
        scale = 1.0
    if pwm_col is None or force_col is None:
        missing = "PWM (µs)" if pwm_col is None else "Force (Kg f) or thrust (N)"
        raise VehicleFileError(f"{path}: command table column '{missing}' is missing")
    pwm, thrust = [], []
    for line, row in enumerate(rows[1:], start=2):
        values = []
        for col in (pwm_col, force_col):
            cell = row[col].strip() if col < len(row) else ""
            try:
                value = float(cell)
            except ValueError:
                raise VehicleFileError(f"{path}: line {line}, column '{header[col]}': not a number ({cell!r})") from None
            if not math.isfinite(value):
                raise VehicleFileError(f"{path}: line {line}, column '{header[col]}': not finite ({cell!r})")
            values.append(value)
        pwm.append(values[0])
        thrust.append(values[1] * scale)
    pwm_arr, thrust_arr = np.array(pwm), np.array(thrust)
    if len(pwm_arr) < 2 or np.any(np.diff(pwm_arr) <= 0):
        raise VehicleFileError(f"{path}: command table needs at least 2 rows with strictly increasing PWM")
    return pwm_arr, thrust_arr


_TABLE_FORMS = ("dataset", "files", "curve")


def command_table_from_document(node: object, path: Path, where: str,
                                voltage: float | None = None) -> CommandTable:
    """One thruster's command table from its vehicle-file entry.

    ``{dataset: t200}`` (the shipped T200 tables), ``{files: {VOLTS: CSV, ...}}`` (paths
    relative to the vehicle file) or a single measured curve ``{command: normalised | pwm,
    curve: [[command, thrust N], ...]}`` (``voltage``: the supply voltage it was measured
    at, None when unknown), optionally with ``source``.

    Raises
    ------
    VehicleFileError
        Naming the vehicle file and the field.
    """
    if not isinstance(node, dict):
        raise VehicleFileError(f"{path}: field '{where}' must map 'dataset', 'files' or 'curve'")
    unknown = set(node) - {"dataset", "files", "curve", "command", "source"}
    if unknown:
        raise VehicleFileError(f"{path}: field '{where}.{sorted(map(str, unknown))[0]}' is not known "
                               "(known: dataset, files, curve, command, source)")
    if sum(form in node for form in _TABLE_FORMS) != 1:
        raise VehicleFileError(f"{path}: field '{where}' needs exactly one of 'dataset', 'files' or 'curve'")
    if "curve" in node:
        return _measured_curve(node, path, where, voltage)
    if "command" in node:
        raise VehicleFileError(f"{path}: field '{where}.command' belongs to a 'curve' table")
    if "dataset" in node:
        name = node["dataset"]
        if name not in DATASETS:
            raise VehicleFileError(f"{path}: field '{where}.dataset' must be one of {', '.join(DATASETS)}, "
                                   f"got {name!r}")
        files = _dataset_files(shipped_dataset_dir(name))
        source = str(node.get("source", DATASETS[name]))
    else:
        entries = node["files"]
        if not isinstance(entries, dict) or not entries:
            raise VehicleFileError(f"{path}: field '{where}.files' must map supply voltages to CSV files")
        files = {}
        for key, name in entries.items():
            volts = as_number(key)      # a number, or its text (as a written vehicle file has it)
            if volts is None or not math.isfinite(volts) or volts <= 0:
                raise VehicleFileError(f"{path}: field '{where}.files': key {key!r} must be a positive voltage")
            if not isinstance(name, str):
                raise VehicleFileError(f"{path}: field '{where}.files.{key}' must be a file name")
            candidate = Path(name)
            files[float(volts)] = candidate if candidate.is_absolute() else path.parent / candidate
        source = str(node.get("source", ""))
    voltages = np.array(sorted(files))
    pwm, thrust = zip(*(read_command_csv(files[v]) for v in voltages))
    return CommandTable(voltages=voltages, pwm=tuple(pwm), thrust=tuple(thrust), source=source)


def _measured_curve(node: dict, path: Path, where: str, voltage: float | None) -> CommandTable:
    """A single measured curve: ``command`` ``normalised`` (u = (PWM - 1500) / 400) or ``pwm`` (µs)."""
    scale = node.get("command", "normalised")
    if scale not in ("normalised", "pwm"):
        raise VehicleFileError(f"{path}: field '{where}.command' must be 'normalised' (u = (PWM - 1500) / 400) "
                               f"or 'pwm' (µs), got {scale!r}")
    rows = node["curve"]
    if not isinstance(rows, list) or len(rows) < 2:
        raise VehicleFileError(f"{path}: field '{where}.curve' must list at least 2 [command, thrust] pairs")
    values = []
    for k, row in enumerate(rows, start=1):
        if not isinstance(row, list) or len(row) != 2:
            raise VehicleFileError(f"{path}: field '{where}.curve[{k}]' must be a pair [command, thrust N]")
        pair = []
        for cell in row:
            number = as_number(cell)
            if number is None or not math.isfinite(number):
                raise VehicleFileError(f"{path}: field '{where}.curve[{k}]': {cell!r} is not a finite number")
            pair.append(number)
        values.append(pair)
    command, thrust = np.array(values).T
    if np.any(np.diff(command) <= 0):
        k = int(np.flatnonzero(np.diff(command) <= 0)[0]) + 2
        raise VehicleFileError(f"{path}: field '{where}.curve[{k}]': the commands must increase strictly")
    pwm = NEUTRAL_PWM + PWM_PER_UNIT * command if scale == "normalised" else command
    if not pwm[0] <= NEUTRAL_PWM <= pwm[-1]:
        raise VehicleFileError(f"{path}: field '{where}.curve' must span the neutral command "
                               f"({'u = 0' if scale == 'normalised' else '1500 us'})")
    voltages = np.array([float(voltage)]) if voltage is not None else np.empty(0)
    return CommandTable(voltages=voltages, pwm=(pwm,), thrust=(thrust,), source=str(node.get("source", "")))


def _dataset_files(directory: Path) -> dict[float, Path]:
    files = {}
    for csv_path in sorted(directory.glob("*.csv")):
        match = re.search(r"_(\d+(?:\.\d+)?)V\.csv$", csv_path.name)
        if match:
            files[float(match.group(1))] = csv_path
    if not files:
        raise VehicleFileError(f"{directory}: no command tables found (installation incomplete?)")
    return files


__all__ = ["CommandTable", "NEUTRAL_PWM", "PWM_PER_UNIT", "KGF", "DATASETS", "command_table_from_document",
           "read_command_csv", "shipped_dataset_dir"]
