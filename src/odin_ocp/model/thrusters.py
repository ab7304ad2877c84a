"""Thrust allocation (wrench <-> eight thrusts) and the voltage-to-thrust model.

Wrench order everywhere: ``(F1, F2, F3, tau1, tau2, tau3)`` in the body frame.
Thruster numbering (docs/spec.md section 3): 1-4 horizontal, 5-8 vertical.
"""

from __future__ import annotations

import numpy as np

from ..common.errors import ScheduleError, ThrusterTableError
from .vehicle import N_THRUSTERS, Vehicle

WRENCH_NAMES = ("F1", "F2", "F3", "tau1", "tau2", "tau3")
THRUST_NAMES = tuple(f"thrust_{i}" for i in range(1, N_THRUSTERS + 1))
VOLT_NAMES = tuple(f"volt_{i}" for i in range(1, N_THRUSTERS + 1))

# Rows of the wrench each block of the thrust control matrices produces.
_HORIZONTAL_ROWS = (0, 1, 5)   # F1, F2, tau3 from thrusters 1-4
_VERTICAL_ROWS = (2, 3, 4)     # F3, tau1, tau2 from thrusters 5-8


def _cached(vehicle: Vehicle, key: str, build):
    # A Vehicle is frozen, so a matrix derived from it never goes stale; simulations
    # allocate every arc, and a pseudo-inverse per arc is measurable.
    value = vehicle.__dict__.get(key)
    if value is None:
        value = build()
        value.setflags(write=False)
        object.__setattr__(vehicle, key, value)
    return value


def allocation_matrix(vehicle: Vehicle) -> np.ndarray:
    """The 6 x 8 matrix B with wrench = B @ thrusts (read-only)."""
    def build():
        b = np.zeros((6, N_THRUSTERS))
        b[np.ix_(_HORIZONTAL_ROWS, range(4))] = vehicle.tcm_horizontal
        b[np.ix_(_VERTICAL_ROWS, range(4, 8))] = vehicle.tcm_vertical
        return b
    return _cached(vehicle, "_allocation_matrix", build)


def allocation_pseudoinverse(vehicle: Vehicle) -> np.ndarray:
    """The 8 x 6 minimum-norm allocation: thrusts = A @ wrench, block by block (read-only)."""
    def build():
        a = np.zeros((N_THRUSTERS, 6))
        a[np.ix_(range(4), _HORIZONTAL_ROWS)] = np.linalg.pinv(vehicle.tcm_horizontal)
        a[np.ix_(range(4, 8), _VERTICAL_ROWS)] = np.linalg.pinv(vehicle.tcm_vertical)
        return a
    return _cached(vehicle, "_allocation_pseudoinverse", build)


def thrusts_to_wrench(vehicle: Vehicle, thrusts: np.ndarray) -> np.ndarray:
    """Body wrench of thrusts (shape (..., 8)) -> (..., 6)."""
    return np.asarray(thrusts, float) @ allocation_matrix(vehicle).T


def wrench_to_thrusts(vehicle: Vehicle, wrench: np.ndarray) -> np.ndarray:
    """Minimum-norm thrusts (..., 8) that produce the body wrench (..., 6)."""
    return np.asarray(wrench, float) @ allocation_pseudoinverse(vehicle).T


def check_thrust_limits(vehicle: Vehicle, thrusts: np.ndarray, what: str = "arc",
                        tolerance: float = 1e-6) -> None:
    """Raise :class:`ScheduleError` naming the row and thruster beyond its limits.

    Parameters
    ----------
    thrusts : array, shape (n, 8)
        Thrusts, one row per arc (or tick).
    what : str
        How a row is called in the message ("arc", "tick").
    """
    thrusts = np.atleast_2d(thrusts)
    for row, values in enumerate(thrusts, start=1):
        for i, value in enumerate(values):
            if value > vehicle.thrust_forward[i] + tolerance:
                raise ScheduleError(
                    f"{what} {row}: thruster {i + 1} asked for {value:.3f} N, beyond its forward "
                    f"limit of {vehicle.thrust_forward[i]:g} N")
            if value < -vehicle.thrust_reverse[i] - tolerance:
                raise ScheduleError(
                    f"{what} {row}: thruster {i + 1} asked for {value:.3f} N, beyond its reverse "
                    f"limit of -{vehicle.thrust_reverse[i]:g} N")


def volts_to_thrust(vehicle: Vehicle, volts: np.ndarray) -> np.ndarray:
    """Thrust of each thruster for applied voltages (shape (..., 8)), by its table.

    Raises
    ------
    ThrusterTableError
        If a voltage lies outside its thruster's table.
    """
    volts = np.asarray(volts, float)
    out = np.empty_like(volts)
    for i, table in enumerate(vehicle.thruster_tables):
        column = volts[..., i]
        bad = (column < table.volts[0] - 1e-9) | (column > table.volts[-1] + 1e-9)
        if np.any(bad):
            value = column[bad].flat[0]
            raise ThrusterTableError(
                f"thruster {i + 1}: {value:g} V is outside its table "
                f"({table.volts[0]:g} V .. {table.volts[-1]:g} V)")
        out[..., i] = np.interp(column, table.volts, table.thrust)
    return out


def thrust_to_volts(vehicle: Vehicle, thrust: np.ndarray) -> np.ndarray:
    """Voltage that makes each thruster deliver the given thrust (inverse table).

    Raises
    ------
    ThrusterTableError
        If a thrust lies outside its thruster's table.
    """
    thrust = np.asarray(thrust, float)
    out = np.empty_like(thrust)
    for i, table in enumerate(vehicle.thruster_tables):
        column = thrust[..., i]
        bad = (column < table.thrust[0] - 1e-9) | (column > table.thrust[-1] + 1e-9)
        if np.any(bad):
            value = column[bad].flat[0]
            raise ThrusterTableError(
                f"thruster {i + 1}: {value:g} N is outside its table "
                f"({table.thrust[0]:g} N .. {table.thrust[-1]:g} N)")
        out[..., i] = np.interp(column, table.thrust, table.volts)
    return out


__all__ = [
    "WRENCH_NAMES", "THRUST_NAMES", "VOLT_NAMES", "allocation_matrix", "allocation_pseudoinverse",
    "thrusts_to_wrench", "wrench_to_thrusts", "check_thrust_limits", "volts_to_thrust",
    "thrust_to_volts", "ScheduleError",
]
