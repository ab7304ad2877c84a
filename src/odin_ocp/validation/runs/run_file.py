"""Runs (measurements): the data structure every validation stage shares.

The run-file format is docs/spec.md section 5. Inside the code a :class:`Run` holds SI
units and radians; files hold degrees.
"""

from __future__ import annotations

import csv
import io
import math
import re
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...common.errors import OdinWarning, RunFileError
from ...common.fileio import read_text, write_text
from ...model.schedule import Schedule
from ...model.thrusters import WRENCH_NAMES, volts_to_thrust, wrench_to_thrusts
from ...model.vehicle import Vehicle
from .columns import (ANGLE_CHANNELS, INPUT_FAMILIES, MEASURED_CHANNELS, POSE_CHANNELS,  # noqa: F401 (re-exported)
                      RATE_CHANNELS, THRUSTER_PREFIXES, VELOCITY_CHANNELS, _THRUSTER_COLUMN, aligned_measurement,
                      channel_difference, display_scale, display_unit, input_families, pwm_through_tables,
                      thruster_names, unwrapped, wrapped)
from .views import RunViews


@dataclass
class Run(RunViews):
    """One measured run.

    Every channel keeps its own sample times: :attr:`time` is the union of all
    sample times, and a channel is NaN at the times it has no sample.

    Attributes
    ----------
    name : str
        Run name (file stem unless the metadata says otherwise).
    time : numpy.ndarray, (n,)
        Sample times, s, strictly increasing.
    measured : dict
        Channel (:data:`MEASURED_CHANNELS`) -> (n,) samples in SI units and radians,
        NaN where the channel has no sample.
    thrusts : numpy.ndarray or None, (n, k)
        Commanded thrusts of thrusters 1..k, held forward over missing cells.
    volts : numpy.ndarray or None, (n, k)
        Applied voltages, held forward.
    wrench : numpy.ndarray or None, (n, 6)
        Body wrench F1..tau3, held forward: the planned wrench (the pre-experiment plan), or,
        in a run commanded by a body wrench (``# command: wrench``, :attr:`commanded_by_wrench`),
        the wrench the vehicle was commanded, its applied input.
    metadata : dict
        ``# key: value`` lines of the file.
    extra : dict
        Unknown columns, kept as read.
    pwm : numpy.ndarray or None, (n, k)
        Commanded pulse widths, µs, held forward (turned into thrust where the vehicle is
        known: :meth:`inputs`).
    voltage : numpy.ndarray or None, (n,)
        Measured supply voltage, V, held forward (the ``voltage`` column).
    input_rows : numpy.ndarray or None, (n,)
        Whether each row holds an input sample (a command, not a value held from the
        row before); None: every row does.
    """

    name: str
    time: np.ndarray
    measured: dict[str, np.ndarray]
    thrusts: np.ndarray | None = None
    volts: np.ndarray | None = None
    wrench: np.ndarray | None = None
    metadata: dict[str, str] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    pwm: np.ndarray | None = None
    voltage: np.ndarray | None = None
    input_rows: np.ndarray | None = None

    @property
    def channels(self) -> tuple[str, ...]:
        """Measured channels, in state order."""
        return tuple(c for c in MEASURED_CHANNELS if c in self.measured)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.time[-1] - self.time[0])

    @property
    def n_thrusters(self) -> int | None:
        """Thrusters the run's per-thruster inputs name (None with only a wrench)."""
        for block in (self.thrusts, self.volts, self.pwm):
            if block is not None:
                return int(np.shape(block)[1])
        return None

    @property
    def commanded_by_wrench(self) -> bool:
        """Whether the vehicle was commanded by the body wrench F1..tau3 (``# command: wrench``):
        then the wrench is the run's applied input, not a plan (docs/spec.md section 5)."""
        return self.wrench is not None and is_wrench_command(self.metadata)

    @property
    def plan(self) -> np.ndarray | None:
        """The planned wrench (the pre-theoretical input), None when the run has none."""
        return None if self.commanded_by_wrench else self.wrench

    @property
    def has_applied(self) -> bool:
        """Whether the run records what the vehicle was told: thrusts, volts, pwm, or a commanded wrench."""
        return self.thrusts is not None or self.volts is not None or self.pwm is not None or self.commanded_by_wrench

    @property
    def applied_input(self) -> str:
        """The applied input in words (for reports)."""
        if self.volts is not None:
            return "applied volts"
        if self.thrusts is not None:
            return "applied thrusts"
        if self.pwm is not None:
            return "pwm through the command tables"
        return "commanded wrench" if self.commanded_by_wrench else "planned wrench"

    def check_vehicle(self, vehicle: Vehicle) -> None:
        """Refuse a run whose thruster columns do not fit ``vehicle``.

        Raises
        ------
        RunFileError
            The run names more (or fewer) thrusters than the vehicle has.
        """
        n = self.n_thrusters
        if n is not None and n != vehicle.n_thrusters:
            family = next(f for f in ("thrusts", "volts", "pwm") if getattr(self, f) is not None)
            raise RunFileError(f"run '{self.name}': columns {THRUSTER_PREFIXES[family]}1..{THRUSTER_PREFIXES[family]}{n} "
                               f"name {n} thrusters, but vehicle {vehicle.name} has {vehicle.n_thrusters}")

    def supply_voltage(self) -> np.ndarray | None:
        """Supply voltage per sample, V: the ``voltage`` column, else ``# voltage: V``, else None."""
        if self.voltage is not None:
            return self.voltage
        text = self.metadata.get("voltage")
        if text is None:
            return None
        try:
            value = float(text.split()[0])
        except (ValueError, IndexError):
            raise RunFileError(f"run '{self.name}': metadata '# voltage: {text}' is not a number of volts") from None
        if not (math.isfinite(value) and value > 0):
            raise RunFileError(f"run '{self.name}': metadata '# voltage: {text}' is not a positive voltage")
        return np.full(len(self.time), value)

    def pwm_thrusts(self, vehicle: Vehicle) -> np.ndarray:
        """The pulse widths through the vehicle's command tables (docs/spec.md section 12), N."""
        if self.pwm is None:
            raise ValueError(f"run '{self.name}' has no pwm input")
        self.check_vehicle(vehicle)
        return pwm_through_tables(vehicle, self.pwm, self.supply_voltage(), f"run '{self.name}'")

    def applied_thrusts(self, vehicle: Vehicle) -> np.ndarray:
        """Thrusts actually applied (n, k): the volts through the thruster model when
        the run has volts, otherwise the commanded thrusts, otherwise the pulse widths
        through the command tables, otherwise the commanded wrench through the vehicle's
        allocation."""
        self.check_vehicle(vehicle)
        if self.volts is not None:
            return volts_to_thrust(vehicle, self.volts)
        if self.thrusts is not None:
            return self.thrusts
        if self.pwm is not None:
            return self.pwm_thrusts(vehicle)
        if self.commanded_by_wrench:
            return wrench_to_thrusts(vehicle, self.wrench)
        raise ValueError(f"run '{self.name}' has no applied thrusts, volts, pwm or commanded wrench")

    def inputs(self, vehicle: Vehicle, source: str = "applied") -> np.ndarray:
        """The (n, k) thrusts of one input family.

        Parameters
        ----------
        source : {"applied", "thrusts", "volts", "pwm", "wrench"}
            ``applied``: volts if present, else thrusts, else pwm, else a commanded
            wrench (the post-theoretical input); ``volts``: through the thruster model;
            ``pwm``: through the command tables; ``wrench``: the minimum-norm thrusts of
            the wrench (the planned one: the pre-theoretical input).
        """
        if source == "applied":
            return self.applied_thrusts(vehicle)
        if source == "thrusts" and self.thrusts is not None:
            self.check_vehicle(vehicle)
            return self.thrusts
        if source == "volts" and self.volts is not None:
            self.check_vehicle(vehicle)
            return volts_to_thrust(vehicle, self.volts)
        if source == "pwm" and self.pwm is not None:
            return self.pwm_thrusts(vehicle)
        if source == "wrench" and self.wrench is not None:
            return wrench_to_thrusts(vehicle, self.wrench)
        raise ValueError(f"run '{self.name}' has no {source} input")

    def schedule(self, vehicle: Vehicle, source: str = "applied") -> Schedule:
        """The run's inputs (:meth:`inputs`) as a piecewise-constant schedule from its first sample."""
        return piecewise_constant_schedule(self.time - self.time[0], self.inputs(vehicle, source),
                                           name=f"{self.name}:{source}")


#: ``# command: wrench``: the run was commanded by its body wrench F1..tau3 (docs/spec.md section 5).
COMMAND_KEY = "command"


def is_wrench_command(metadata: dict[str, str]) -> bool:
    """Whether run metadata says the vehicle was commanded by its body wrench."""
    return metadata.get(COMMAND_KEY, "").strip().lower() == "wrench"


def _wrench_command(metadata: dict[str, str], present: dict, path: Path, header_line: int, columns=()) -> bool:
    """Whether the file says it was commanded by its wrench (``# command: wrench``), checked against its columns."""
    command = metadata.get(COMMAND_KEY, "").strip()
    if command and command.lower() != "wrench":
        raise RunFileError(f"{path}: metadata '# {COMMAND_KEY}: {command}': the one command a run file names is "
                           "'wrench' (the vehicle was commanded by F1..tau3); thruster inputs need no such line")
    if command and ("wrench" not in present or len(present) > 1):
        others = ", ".join(f"{THRUSTER_PREFIXES[f]}1.." for f in present if f != "wrench")
        raise RunFileError(f"{path}: line {header_line}: '# {COMMAND_KEY}: wrench' needs the wrench columns F1..tau3 "
                           + (f"and no thruster columns (found {others}): which commanded the vehicle?" if others
                              else "(none found)"))
    missing = [c for c in WRENCH_NAMES if c not in columns]
    if command and columns and missing:
        raise RunFileError(f"{path}: line {header_line}: '# {COMMAND_KEY}: wrench' needs all of F1..tau3, and column "
                           f"'{missing[0]}' is missing (the vehicle was commanded by all six; one left out is no 0)")
    return bool(command)


def piecewise_constant_schedule(time: np.ndarray, thrusts: np.ndarray, name: str = "run") -> Schedule:
    """Schedule holding each row of ``thrusts`` from its sample to the next one.

    Consecutive equal rows are merged into one arc. The schedule ends at the last
    sample, so the last row only matters if it starts a change there (it then
    gets no duration and is dropped).
    """
    time = np.asarray(time, float)
    thrusts = np.asarray(thrusts, float)
    change = np.ones(len(time), bool)
    change[1:] = np.any(np.abs(np.diff(thrusts, axis=0)) > 0, axis=1)
    starts = np.flatnonzero(change)
    ends = np.append(time[starts[1:]], time[-1])
    durations = ends - time[starts]
    keep = durations > 0
    if not np.any(keep):
        durations, keep = np.array([max(time[-1] - time[0], 1e-9)]), np.array([True])
    return Schedule.from_thrusts(durations[keep], thrusts[starts][keep], name=name)


# ------------------------------------------------------------------ run files
#: Units each column may carry in its header (``psi [deg]`` or ``psi (deg)``),
#: as the factor that turns the value into the unit the file uses by default.
_LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_ANGLE_UNITS = {"deg": 1.0, "rad": 180.0 / np.pi}
_FORCE_UNITS = {"N": 1.0}
_MOMENT_UNITS = {"N m": 1.0, "Nm": 1.0, "N*m": 1.0, "N.m": 1.0}
_VOLT_UNITS = {"V": 1.0}
_TIME_UNITS = {"s": 1.0}
_RATE_UNITS = {"deg/s": 1.0, "rad/s": 180.0 / np.pi}
_SPEED_UNITS = {"m/s": 1.0, "cm/s": 0.01}
_PWM_UNITS = {"us": 1.0, "µs": 1.0, "μs": 1.0}


def _column_units(name: str) -> dict[str, float] | None:
    """Units a known column accepts (factor to the file's default unit); None if unknown column."""
    if name == "t":
        return _TIME_UNITS
    if name in ("x", "y", "z"):
        return _LENGTH_UNITS
    if name in ANGLE_CHANNELS:
        return _ANGLE_UNITS
    if name in RATE_CHANNELS:
        return _RATE_UNITS
    if name in VELOCITY_CHANNELS:
        return _SPEED_UNITS
    if name in ("F1", "F2", "F3"):
        return _FORCE_UNITS
    if name in ("tau1", "tau2", "tau3"):
        return _MOMENT_UNITS
    if name == "voltage":
        return _VOLT_UNITS
    match = _THRUSTER_COLUMN.match(name)
    if match and int(match.group(2)) >= 1:
        return {"thrust": _FORCE_UNITS, "volt": _VOLT_UNITS, "pwm": _PWM_UNITS}[match.group(1)]
    return None


#: Bounds of a run (a size that fits in memory, enough samples to compare a model with).
MAX_RUN_SAMPLES = 1_000_000
MIN_RUN_SAMPLES = 3
_PROGRESS_ROWS = 200_000
#: Largest plausible magnitude of a pose channel, in the file's units (after a header
#: unit): 100 km of travel, a full turn of roll or pitch, 100 turns of heading.
_PLAUSIBLE = ([(c, 1e5, "m") for c in ("x", "y", "z")] + [(c, 360.0, "deg") for c in ("phi", "theta")]
              + [("psi", 36000.0, "deg")] + [(c, 36000.0, "deg/s") for c in RATE_CHANNELS]
              + [(c, 100.0, "m/s") for c in VELOCITY_CHANNELS] + [("voltage", 1000.0, "V")])
#: Pulse widths a servo signal can have, µs.
_PWM_RANGE = (500.0, 2500.0)

_UNIT_PATTERN = re.compile(r"^\s*([^\[\(]+?)\s*(?:[\[\(]\s*([^\]\)]*?)\s*[\]\)])?\s*$")


def read_run(path: str | Path) -> Run:
    """Read a run file (docs/spec.md section 5).

    Metadata lines ``# key: value`` come before the header; a header cell may
    carry a unit (``psi [deg]``, ``x (cm)``). Blank cells are missing samples;
    input columns hold their last value over blanks (before their first value
    they take it). Unknown columns are kept in :attr:`Run.extra`.

    Returns
    -------
    Run
        SI units and radians.

    Raises
    ------
    RunFileError
        One line naming the file, the line, the column and the fault.
    """
    path = Path(path)
    text = read_text(path, RunFileError, "run file")
    lines = text.splitlines()
    metadata: dict[str, str] = {}
    index = 0
    while index < len(lines) and (lines[index].startswith("#") or not lines[index].strip()):
        line = lines[index]
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep and key.strip():
                metadata[key.strip()] = value.strip()
        index += 1
    if index >= len(lines):
        raise RunFileError(f"{path}: no header row (expected columns t, x, y, z, ...)")
    header_line = index + 1
    try:
        header_cells = next(csv.reader([lines[index]]))
    except csv.Error as exc:
        raise RunFileError(f"{path}: line {header_line}: not a CSV header ({exc})") from None
    columns: list[str] = []
    factors: list[float] = []
    for number, cell in enumerate(header_cells, start=1):
        match = _UNIT_PATTERN.match(cell)
        name = match.group(1).strip() if match else cell.strip()
        unit = match.group(2) if match else None
        if name in columns:
            raise RunFileError(f"{path}: line {header_line}, column {number} ('{name}'): column appears twice")
        allowed = _column_units(name)
        factor = 1.0
        if unit is not None and unit != "":
            unit_key = " ".join(unit.split())
            if allowed is None:
                factor = 1.0  # unknown columns keep their values as written
            elif unit_key not in allowed:
                raise RunFileError(
                    f"{path}: line {header_line}, column {number} ('{name}'): unknown unit '{unit}' "
                    f"(expected {' or '.join(allowed)})")
            else:
                factor = allowed[unit_key]
        columns.append(name)
        factors.append(factor)
    if "t" not in columns:
        raise RunFileError(f"{path}: line {header_line}: column 't' (time, s) is missing")
    if not any(c in columns for c in MEASURED_CHANNELS):
        raise RunFileError(f"{path}: line {header_line}: no measured state column "
                           f"(need at least one of {', '.join(MEASURED_CHANNELS)})")
    present = input_families(columns, path, header_line)
    if not present:
        raise RunFileError(f"{path}: line {header_line}: no input columns (need thrust_1..thrust_n, "
                           f"volt_1..volt_n, pwm_1..pwm_n or F1..tau3)")

    body = lines[index + 1:]
    _warn_if_cut(text, lines, index + 1, path)
    if len(body) > MAX_RUN_SAMPLES:
        raise RunFileError(f"{path}: {len(body):,} lines of samples; at most {MAX_RUN_SAMPLES:,} are read "
                           "(split the run, or resample it)")
    values, extra, row_lines = _read_samples(body, columns, factors, header_line, path)
    time = values["t"]
    t_col = columns.index("t") + 1
    blank = np.flatnonzero(np.isnan(time))
    if len(blank):
        raise RunFileError(f"{path}: line {row_lines[blank[0]]}, column {t_col} ('t'): time is blank")
    backwards = np.flatnonzero(np.diff(time) <= 0) + 1
    if len(backwards):
        i = int(backwards[0])
        raise RunFileError(f"{path}: line {row_lines[i]}, column {t_col} ('t'): time {time[i]:g} s "
                           f"does not increase (previous {time[i - 1]:g} s)")
    measured = {}
    for channel in MEASURED_CHANNELS:
        # A column of blanks (a sensor that logged nothing) is no channel: not compared, not fitted.
        if channel in values and np.isfinite(values[channel]).any():
            column = values[channel]
            measured[channel] = np.radians(column) if display_scale(channel) != 1.0 else column
    if not measured:
        raise RunFileError(f"{path}: line {header_line}: the measured state columns hold no samples")
    if len(time) < MIN_RUN_SAMPLES:
        raise RunFileError(f"{path}: run too short: {len(time)} sample{'s' if len(time) != 1 else ''} "
                           f"(at least {MIN_RUN_SAMPLES} are needed to compare or fit a model)")
    _check_magnitudes(values, columns, row_lines, path)

    command = _wrench_command(metadata, present, path, header_line, columns)
    inputs: dict[str, np.ndarray | None] = {"thrusts": None, "volts": None, "pwm": None, "wrench": None}
    input_rows = np.zeros(len(time), bool)
    for family, names in present.items():
        block = np.column_stack([values[n] if n in values else np.zeros(len(time)) for n in names])
        for j, name in enumerate(names):
            if np.all(np.isnan(block[:, j])):
                raise RunFileError(f"{path}: line {header_line}, column {columns.index(name) + 1} "
                                   f"('{name}'): input column holds no value")
        if family != "wrench" or command:  # a plan is no command the vehicle received
            input_rows |= np.any(np.isfinite(block), axis=1)
        inputs[family] = _hold_forward(block)
    if not (command or any(inputs[f] is not None for f in ("thrusts", "volts", "pwm"))) or input_rows.all():
        input_rows = None
    voltage = None
    if "voltage" in values and np.any(np.isfinite(values["voltage"])):
        voltage = _hold_forward(values["voltage"][:, None])[:, 0]
    name = metadata.pop("name", path.stem)
    return Run(name=name, time=time, measured=measured, thrusts=inputs["thrusts"],
               volts=inputs["volts"], wrench=inputs["wrench"], metadata=metadata, extra=extra,
               pwm=inputs["pwm"], voltage=voltage, input_rows=input_rows)


def _warn_if_cut(text: str, lines: list[str], first_sample: int, path: Path) -> None:
    """Warn when the last sample row has no line end (a file cut while it was written).

    A row cut in its last cell has all its cells (``-40.`` from ``-40.63``), so it
    cannot be told from a whole row; it is read, and the warning names it.
    """
    last = len(lines) - next((k for k, line in enumerate(reversed(lines)) if line.strip()), 0)
    if last > first_sample and not text.endswith(("\n", "\r")):
        warnings.warn(f"{path}: line {last}, the last, has no line end: if the file was cut while it was "
                      f"written, that row's last cell is cut too (end the file with a line break if it is whole)",
                      OdinWarning, stacklevel=3)


def _read_samples(body: list[str], columns: list[str], factors: list[float], header_line: int,
                  path: Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], list[int]]:
    """Parse the sample rows into one float column per known column (NaN for blanks).

    Returns the known columns (in the file's units times their header factor), the
    unknown columns as read, and the line number of every sample.
    """
    known = [k for k, c in enumerate(columns) if _column_units(c) is not None]
    unknown = [k for k, c in enumerate(columns) if _column_units(c) is None]
    table = np.full((len(body), len(known)), np.nan)
    cells_of = {columns[k]: [] for k in unknown}
    row_lines: list[int] = []
    rows = enumerate(csv.reader(body), start=header_line + 1)
    if len(body) > _PROGRESS_ROWS:
        from tqdm import tqdm

        rows = tqdm(rows, total=len(body), desc=f"reading {path.name}", unit=" rows", unit_scale=True,
                    file=sys.stderr, leave=False, disable=None, mininterval=0.5)
    line_number = header_line
    try:
        for line_number, row in rows:
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) > len(columns):
                raise RunFileError(f"{path}: line {line_number}, column {len(columns) + 1}: "
                                   f"more cells than header columns ({len(row)} > {len(columns)})")
            if len(row) < len(columns):
                # Its cells cannot be told apart: a file cut while written, or cells lost
                # (a blank sample is an empty cell between commas).
                raise RunFileError(f"{path}: line {line_number}: {len(row)} cell{'s' if len(row) != 1 else ''}, "
                                   f"the header names {len(columns)} columns (a row cut short, or cells lost)")
            n = len(row_lines)
            for j, k in enumerate(known):
                cell = row[k].strip()
                if cell:
                    table[n, j] = _cell_number(cell, path, line_number, k, columns[k])
            for k in unknown:
                cells_of[columns[k]].append(row[k].strip())
            row_lines.append(line_number)
    except csv.Error as exc:
        raise RunFileError(f"{path}: line {line_number + 1}: not a CSV row ({exc})") from None
    if not row_lines:
        raise RunFileError(f"{path}: line {header_line}: no samples after the header")
    table = table[:len(row_lines)]
    values = {columns[k]: table[:, j] * factors[k] for j, k in enumerate(known)}
    extra: dict[str, np.ndarray] = {}
    for name, cells in cells_of.items():
        try:
            extra[name] = np.array([float(c) if c else np.nan for c in cells])
        except ValueError:
            extra[name] = np.array(cells, dtype=object)
    return values, extra, row_lines


def _cell_number(cell: str, path: Path, line_number: int, k: int, name: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise RunFileError(f"{path}: line {line_number}, column {k + 1} ('{name}'): "
                           f"not a number ({cell!r})") from None
    if not math.isfinite(value):
        raise RunFileError(f"{path}: line {line_number}, column {k + 1} ('{name}'): "
                           f"not a finite number ({cell!r})")
    return value


def _check_magnitudes(values: dict[str, np.ndarray], columns: list[str], row_lines: list[int],
                      path: Path) -> None:
    """Refuse values no vehicle reaches: a wrong unit or a corrupted export, not a measurement."""
    for name, limit, unit in _PLAUSIBLE:
        if name not in values:
            continue
        beyond = np.flatnonzero(np.abs(np.nan_to_num(values[name])) > limit)
        if len(beyond):
            i = int(beyond[0])
            raise RunFileError(f"{path}: line {row_lines[i]}, column {columns.index(name) + 1} ('{name}'): "
                               f"{values[name][i]:.6g} {unit} is beyond any plausible value "
                               f"(|{name}| <= {limit:g} {unit}); wrong unit?")
    low, high = _PWM_RANGE
    for name in values:
        if name.startswith("pwm_"):
            beyond = np.flatnonzero((values[name] < low) | (values[name] > high))
            if len(beyond):
                i = int(beyond[0])
                raise RunFileError(f"{path}: line {row_lines[i]}, column {columns.index(name) + 1} ('{name}'): "
                                   f"{values[name][i]:.6g} us is not a servo pulse width ({low:g}..{high:g} us)")


def _hold_forward(block: np.ndarray) -> np.ndarray:
    """Fill NaN cells with the last value above them (the first value before it)."""
    block = block.copy()
    for j in range(block.shape[1]):
        column = block[:, j]
        valid = np.flatnonzero(~np.isnan(column))
        index = np.searchsorted(valid, np.arange(len(column)), side="right") - 1
        block[:, j] = column[valid[np.maximum(index, 0)]]
    return block


def _format(value: float) -> str:
    return "" if not np.isfinite(value) else repr(float(value))


def write_run(run: Run, path: str | Path) -> Path:
    """Write a run file (docs/spec.md section 5) atomically: angles in degrees, blanks for NaN.

    The name goes in a ``# name:`` metadata line, followed by the run's metadata.
    """
    path = Path(path)
    header = ["t"]
    blocks = [run.time[:, None]]
    for channel in MEASURED_CHANNELS:
        if channel in run.measured:
            header.append(channel)
            column = run.measured[channel]
            blocks.append((column * display_scale(channel))[:, None])
    for family in ("thrusts", "volts", "pwm"):
        block = getattr(run, family)
        if block is not None:
            header.extend(thruster_names(family, np.shape(block)[1]))
            block = np.array(block, float)
            if run.input_rows is not None:
                block[~np.asarray(run.input_rows, bool)] = np.nan  # held, not sampled: blank
            blocks.append(block)
    if run.wrench is not None:
        header.extend(WRENCH_NAMES)
        block = np.array(run.wrench, float)
        if run.commanded_by_wrench and run.input_rows is not None:
            block[~np.asarray(run.input_rows, bool)] = np.nan  # held, not sampled: blank
        blocks.append(block)
    if run.voltage is not None:
        header.append("voltage")
        blocks.append(np.asarray(run.voltage, float)[:, None])
    table = np.hstack(blocks)
    buffer = io.StringIO()
    buffer.write(f"# name: {_one_line(run.name)}\n")
    for key, value in run.metadata.items():
        if key == "name":
            continue
        buffer.write(f"# {_one_line(key)}: {_one_line(value)}\n")
    writer = csv.writer(buffer, lineterminator="\n")
    extra_names = list(run.extra)
    writer.writerow(header + extra_names)
    for i, row in enumerate(table):
        cells = [_format(v) for v in row]
        for name in extra_names:
            value = run.extra[name][i]
            if isinstance(value, (float, np.floating)):
                cells.append(_format(value))
            else:
                cells.append(str(value))
        writer.writerow(cells)
    return write_text(path, buffer.getvalue())


def _one_line(value) -> str:
    return " ".join(str(value).split())
