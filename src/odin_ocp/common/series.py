"""What a figure or a table draws, without matplotlib or pandas: trajectories that a figure
process is handed, columns that a result object hands to pandas.

:class:`Series` is built where the data are (a solver process that never imports
matplotlib) and drawn by :mod:`odin_ocp.common.plots`, possibly in another process.
:func:`data_frame` is what every result's ``.to_pandas()`` shares (docs/api.md): pandas
is optional, imported only there.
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


def data_frame(columns: dict):
    """A :class:`pandas.DataFrame` of ``columns`` (name -> values), pandas imported here.

    Raises
    ------
    OdinError
        pandas is not installed (it is optional: ``pip install odin_ocp[notebook]``).
    """
    try:
        import pandas
    except ImportError:
        from .errors import OdinError

        raise OdinError("to_pandas() needs pandas, which is not installed: pip install pandas "
                        "(or odin_ocp[notebook])") from None
    return pandas.DataFrame(columns)


__all__ = ["Series", "data_frame", "is_planar"]
