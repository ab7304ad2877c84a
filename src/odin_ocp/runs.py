"""Runs (measurements): the data structure every validation stage shares.

The run-file format is SPEC section 5. Inside the code a :class:`Run` holds SI
units and radians; files hold degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .schedule import Schedule
from .thrusters import volts_to_thrust, wrench_to_thrusts
from .vehicle import Vehicle

#: Measured pose channels a run may hold, in state order.
POSE_CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
ANGLE_CHANNELS = ("phi", "theta", "psi")
INPUT_FAMILIES = ("thrusts", "volts", "wrench")


@dataclass
class Run:
    """One measured run.

    Attributes
    ----------
    name : str
        Run name (file stem unless the metadata says otherwise).
    time : numpy.ndarray, (n,)
        Sample times, s, strictly increasing.
    measured : dict
        Pose channel -> (n,) samples in SI units and radians, NaN where missing.
    thrusts : numpy.ndarray or None, (n, 8)
        Commanded thrusts, held forward over missing cells.
    volts : numpy.ndarray or None, (n, 8)
        Applied voltages, held forward.
    wrench : numpy.ndarray or None, (n, 6)
        Planned body wrench (the pre-experiment plan), held forward.
    metadata : dict
        ``# key: value`` lines of the file.
    extra : dict
        Unknown columns, kept as read.
    """

    name: str
    time: np.ndarray
    measured: dict[str, np.ndarray]
    thrusts: np.ndarray | None = None
    volts: np.ndarray | None = None
    wrench: np.ndarray | None = None
    metadata: dict[str, str] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def channels(self) -> tuple[str, ...]:
        """Measured pose channels, in state order."""
        return tuple(c for c in POSE_CHANNELS if c in self.measured)

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    def applied_thrusts(self, vehicle: Vehicle) -> np.ndarray:
        """Thrusts actually applied (n, 8): the volts through the thruster model when
        the run has volts, otherwise the commanded thrusts."""
        if self.volts is not None:
            return volts_to_thrust(vehicle, self.volts)
        if self.thrusts is not None:
            return self.thrusts
        raise ValueError(f"run '{self.name}' has no applied thrusts or volts")

    def schedule(self, vehicle: Vehicle, source: str = "applied") -> Schedule:
        """The run's inputs as a piecewise-constant schedule from its first sample.

        Parameters
        ----------
        source : {"applied", "thrusts", "volts", "wrench"}
            ``applied``: volts if present, else thrusts (the post-theoretical input);
            ``wrench``: the planned wrench (the pre-theoretical input).
        """
        if source == "applied":
            values = self.applied_thrusts(vehicle)
        elif source == "thrusts" and self.thrusts is not None:
            values = self.thrusts
        elif source == "volts" and self.volts is not None:
            values = volts_to_thrust(vehicle, self.volts)
        elif source == "wrench" and self.wrench is not None:
            values = wrench_to_thrusts(vehicle, self.wrench)
        else:
            raise ValueError(f"run '{self.name}' has no {source} input")
        return piecewise_constant_schedule(self.time - self.time[0], values, name=f"{self.name}:{source}")


def piecewise_constant_schedule(time: np.ndarray, thrusts: np.ndarray, name: str = "run") -> Schedule:
    """Schedule holding each row of ``thrusts`` from its sample to the next one.

    Consecutive equal rows are merged into one arc. The last row holds for one
    mean sample interval so that the schedule covers the last sample.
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
