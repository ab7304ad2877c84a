"""The columns of a run file (docs/spec.md section 5): channels, their units, angles, inputs.

The names a run's columns may carry and what they mean, shared by the reader
(:mod:`odin_ocp.validation.runs.run_file`) and every stage that compares a channel: the twelve
measured channels in state order, their report units, how an angle is compared as an angle,
the per-thruster input families and the pulse widths' way through the command tables.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...common.errors import RunFileError
from ...model.thrusters import WRENCH_NAMES
from ...model.vehicle import Vehicle

#: Measured pose channels a run may hold, in state order.
POSE_CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
ANGLE_CHANNELS = ("phi", "theta", "psi")
#: Measured body velocities (a DVL) and body rates (a gyro).
VELOCITY_CHANNELS = ("u", "v", "w")
RATE_CHANNELS = ("p", "q", "r")
#: Every channel a run may measure, in state order (docs/spec.md section 1): a channel's
#: index here is its index in the 12-state.
MEASURED_CHANNELS = POSE_CHANNELS + VELOCITY_CHANNELS + RATE_CHANNELS
INPUT_FAMILIES = ("thrusts", "volts", "pwm", "wrench")
#: Column prefix of each per-thruster input family (``thrust_1`` .. ``thrust_n``).
THRUSTER_PREFIXES = {"thrusts": "thrust_", "volts": "volt_", "pwm": "pwm_"}
_THRUSTER_COLUMN = re.compile(r"^(thrust|volt|pwm)_(\d+)$")


def display_scale(channel: str) -> float:
    """Factor from a channel's SI/rad value to its report unit (m, deg, m/s, deg/s)."""
    return float(np.degrees(1.0)) if channel in ANGLE_CHANNELS or channel in RATE_CHANNELS else 1.0


def display_unit(channel: str) -> str:
    """Report unit of a channel: ``deg``, ``m``, ``m/s`` or ``deg/s``."""
    if channel in ANGLE_CHANNELS:
        return "deg"
    if channel in RATE_CHANNELS:
        return "deg/s"
    return "m/s" if channel in VELOCITY_CHANNELS else "m"


def wrapped(difference: np.ndarray) -> np.ndarray:
    """An angle (rad) brought into [-pi, pi], as a vehicle logs it; within half a turn, bit for bit."""
    difference = np.asarray(difference, float)
    turns = np.round(difference / (2 * np.pi))
    return np.where(turns != 0, difference - 2 * np.pi * turns, difference)


def unwrapped(values: np.ndarray) -> np.ndarray:
    """A logged angle series (rad, NaN where missing) with its wraps through +-180 deg removed.

    Unchanged, bit for bit, where nothing wraps.
    """
    out = np.array(values, float)
    finite = np.isfinite(out)
    if finite.sum() > 1:
        out[finite] = np.unwrap(out[finite])
    return out


def aligned_measurement(measured: np.ndarray, model: np.ndarray, channel: str) -> np.ndarray:
    """A channel's measured series as it is compared with the model's (SI, rad).

    An angle is compared as an angle: its logged series is unwrapped and put on the
    model's turn at its first sample, so that psi logged as -179 deg against a model at
    181 deg is 2 deg off, and a model that turns once too often is a full turn off (a
    pointwise wrap would call it right). Any other channel, and an angle that neither
    wraps nor starts a turn away, is returned unchanged.
    """
    measured = np.asarray(measured, float)
    if channel not in ANGLE_CHANNELS:
        return measured
    model = np.asarray(model, float)
    measured = unwrapped(measured)
    both = np.flatnonzero(np.isfinite(measured) & np.isfinite(model))
    if len(both):
        turns = np.round((model[both[0]] - measured[both[0]]) / (2 * np.pi))
        if turns != 0:
            measured = measured + 2 * np.pi * turns
    return measured


def channel_difference(measured: np.ndarray, model: np.ndarray, channel: str) -> np.ndarray:
    """measured - model of one channel's series (SI, rad; an angle's as in :func:`aligned_measurement`)."""
    return aligned_measurement(measured, model, channel) - np.asarray(model, float)


def thruster_names(family: str, n: int) -> tuple[str, ...]:
    """Run-file columns of a per-thruster input family for n thrusters (``pwm_1`` .. ``pwm_n``)."""
    return tuple(f"{THRUSTER_PREFIXES[family]}{i}" for i in range(1, n + 1))


def pwm_through_tables(vehicle: Vehicle, pwm: np.ndarray, voltage: np.ndarray | None, what: str) -> np.ndarray:
    """Thrust (n, k) of pulse widths (µs) at a supply voltage per sample, by the command tables.

    Linear in the pulse width within one voltage's table and linear in the voltage
    between the two nearest tables (docs/spec.md section 12), vectorised over the
    samples; a single-voltage table needs no voltage.

    Raises
    ------
    RunFileError
        No command tables, no voltage where the tables need one, or a voltage outside them.
    """
    tables = vehicle.command_tables
    if not tables:
        raise RunFileError(f"{what} gives pwm_1..pwm_n, but vehicle {vehicle.name} has no PWM command tables "
                           f"(thrusters.commands)")
    pwm = np.asarray(pwm, float)
    out = np.empty_like(pwm)
    for i, table in enumerate(tables):
        v = np.asarray(table.voltages, float)
        if table.single_curve:  # one measured curve, at a stated voltage or at none
            out[:, i] = np.interp(pwm[:, i], table.pwm[0], table.thrust[0])
            continue
        if voltage is None:
            raise RunFileError(f"{what} gives pwm_1..pwm_n without a supply voltage: add '# voltage: V' or a "
                               f"'voltage' column (vehicle {vehicle.name}'s tables span {v[0]:g}..{v[-1]:g} V)")
        outside = (voltage < v[0] - 1e-9) | (voltage > v[-1] + 1e-9)
        if np.any(outside):
            raise RunFileError(f"{what}: supply voltage {voltage[outside][0]:g} V is outside vehicle "
                               f"{vehicle.name}'s command tables ({v[0]:g}..{v[-1]:g} V)")
        upper = np.clip(np.searchsorted(v, voltage), 1, len(v) - 1)
        lower = upper - 1
        share = np.clip((voltage - v[lower]) / (v[upper] - v[lower]), 0.0, 1.0)
        curves = {k: np.interp(pwm[:, i], table.pwm[k], table.thrust[k]) for k in np.union1d(lower, upper)}
        below = np.choose(np.searchsorted(sorted(curves), lower), [curves[k] for k in sorted(curves)])
        above = np.choose(np.searchsorted(sorted(curves), upper), [curves[k] for k in sorted(curves)])
        out[:, i] = (1 - share) * below + share * above
    return out


def input_families(columns: list[str], path: Path, header_line: int) -> dict[str, tuple[str, ...]]:
    """The input families a header names, each as its columns in order.

    A per-thruster family runs from 1 to its highest number without a gap, and every
    per-thruster family names the same thrusters; a wrench family may name only some
    of F1..tau3 (the others are zero).

    Raises
    ------
    RunFileError
        A gap in a family's thruster numbers, or families of different lengths.
    """
    numbers: dict[str, list[int]] = {}
    for name in columns:
        match = _THRUSTER_COLUMN.match(name)
        if match:
            family = {"thrust": "thrusts", "volt": "volts", "pwm": "pwm"}[match.group(1)]
            numbers.setdefault(family, []).append(int(match.group(2)))
    present: dict[str, tuple[str, ...]] = {}
    for family in ("thrusts", "volts", "pwm"):
        if family not in numbers:
            continue
        found = sorted(numbers[family])
        prefix = THRUSTER_PREFIXES[family]
        missing = [i for i in range(1, found[-1] + 1) if i not in found]
        if missing or found[0] < 1:
            shown = ", ".join(f"{prefix}{i}" for i in found)
            raise RunFileError(f"{path}: line {header_line}: thruster columns {prefix}1..{prefix}{found[-1]} have a "
                               f"gap: column '{prefix}{missing[0] if missing else 0}' is missing (found {shown})")
        present[family] = thruster_names(family, found[-1])
    counts = {family: len(names) for family, names in present.items()}
    if len(set(counts.values())) > 1:
        shown = ", ".join(f"{THRUSTER_PREFIXES[f]}1..{THRUSTER_PREFIXES[f]}{n}" for f, n in counts.items())
        raise RunFileError(f"{path}: line {header_line}: input families name different numbers of thrusters "
                           f"({shown})")
    if any(n in columns for n in WRENCH_NAMES):
        present["wrench"] = WRENCH_NAMES
    return present
