"""What a figure draws, without matplotlib: trajectories that a figure process is handed.

:class:`Series` is built where the data are (a solver process that never imports
matplotlib) and drawn by :mod:`odin_ocp.common.plots`, possibly in another process.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Series:
    """One trajectory to draw: times (n,), states (n, 12) in SI/radians.

    ``states`` may hold NaN where a channel was not measured.
    """

    label: str
    time: np.ndarray
    states: np.ndarray
    style: str = "-"
    color: str | None = None
    marker: str | None = None


def is_planar(states: np.ndarray, tolerance: float = 0.05) -> bool:
    """Whether a trajectory moves in x-y enough for an x-y figure to be worth drawing."""
    span = np.nanmax(states[:, :2], axis=0) - np.nanmin(states[:, :2], axis=0)
    return bool(np.nanmax(span) > tolerance)


__all__ = ["Series", "is_planar"]
