"""What the sensors read: the depth sensor and the DVL where they sit (``sensor_offset``, docs/spec.md section 6).

A depth sensor at r_s in the body frame reads the depth of that point, ``z + (R r_s)_z``; a DVL
at r_s the velocity of that point over ground in the body frame, ``nu + Omega x r_s``. Every
prediction of a measured channel (comparisons, fits and their sensitivities, free runs) goes
through :class:`SensorReadings`; with both offsets zero (the default) the readings are the state.
"""

from __future__ import annotations

import weakref
from typing import Callable

import numpy as np

from ...model.dynamics import OdinModel
from ...model.effects import OFFSET_SENSORS

#: State rows the readings change: z, and u v w.
DEPTH_ROW, VELOCITY_ROWS = 2, (6, 7, 8)


def _down(phi, theta) -> np.ndarray:
    """(n, 3): the third row of R(phi, theta, psi), the body axes' downward components."""
    return np.column_stack([-np.sin(theta), np.cos(theta) * np.sin(phi), np.cos(theta) * np.cos(phi)])


#: Model -> where its offsets sit in the parameter vector (one SensorReadings is made per simulation).
_LAYOUTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _offset_layout(model: OdinModel):
    """``index`` (``depth.x`` ... -> parameter entry), its inverse, and the depth and DVL entries."""
    layout = _LAYOUTS.get(model)
    if layout is None:
        index = {f"{sensor}.{a}": model.index[f"sensor_offset.{sensor}.{a}"] for sensor in OFFSET_SENSORS for a in "xyz"}
        layout = (index, {i: name for name, i in index.items()}, [index[f"depth.{a}"] for a in "xyz"],
                  [index[f"dvl.{a}"] for a in "xyz"])
        _LAYOUTS[model] = layout
    return layout


class SensorReadings:
    """The readings of one parameter vector's sensors.

    Parameters
    ----------
    model : OdinModel
    p : numpy.ndarray
        Parameter vector (``sensor_offset.depth.x`` ... in it).
    """

    def __init__(self, model: OdinModel, p: np.ndarray):
        self.index, self._of_index, depth, dvl = _offset_layout(model)
        self.depth = np.asarray(p, float)[depth]
        self.dvl = np.asarray(p, float)[dvl]
        self._active = bool(np.any(self.depth != 0.0) or np.any(self.dvl != 0.0))

    @property
    def active(self) -> bool:
        """Whether any offset is non-zero (otherwise the readings are the state)."""
        return self._active

    def offset_parameter(self, index: int) -> str | None:
        """``depth.x`` ... when parameter vector entry ``index`` is an offset, else None."""
        return self._of_index.get(index)

    def apply(self, states: np.ndarray) -> np.ndarray:
        """The readings (n, 12) of the states (n, 12): z and u v w replaced, the rest as it is."""
        if not self.active:
            return states
        out = np.array(states, float)
        out[:, DEPTH_ROW] += _down(states[:, 3], states[:, 4]) @ self.depth
        out[:, 6:9] += np.cross(states[:, 9:12], self.dvl)
        return out

    def sensitivity(self, column: np.ndarray, rows: np.ndarray, states: np.ndarray,
                    state_sensitivity: Callable[[int], np.ndarray], parameter: int | None = None) -> np.ndarray:
        """The sensitivity of each reading along one direction, from that of the state.

        Parameters
        ----------
        column : numpy.ndarray, (k,)
            d state[rows] / d direction at each residual (changed in place and returned).
        rows : numpy.ndarray, (k,)
            State row of each residual.
        states : numpy.ndarray, (k, 12)
            The state at each residual's sample.
        state_sensitivity : callable
            ``state_sensitivity(j)`` -> (k,) d state[j] / d direction at each residual's sample.
        parameter : int, optional
            The parameter vector entry the direction moves (None: an initial-pose direction).
        """
        moved = self.offset_parameter(parameter) if parameter is not None else None
        if moved is None and not self.active:
            # Readings that are the state, along a direction that moves no sensor: the state's own
            # sensitivity (a fit calls this for every direction of every piece; the masks cost more).
            return column
        depth = rows == DEPTH_ROW
        if depth.any() and (np.any(self.depth != 0.0) or (moved or "").startswith("depth")):
            phi, theta = states[depth, 3], states[depth, 4]
            cph, sph, cth, sth = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
            d_phi = np.column_stack([np.zeros_like(phi), cth * cph, -cth * sph]) @ self.depth
            d_theta = np.column_stack([-cth, -sth * sph, -sth * cph]) @ self.depth
            column[depth] += d_phi * state_sensitivity(3)[depth] + d_theta * state_sensitivity(4)[depth]
            if moved is not None and moved.startswith("depth"):
                column[depth] += _down(phi, theta)[:, "xyz".index(moved[-1])]
        velocity = np.isin(rows, VELOCITY_ROWS)
        if velocity.any() and (np.any(self.dvl != 0.0) or (moved or "").startswith("dvl")):
            axis = rows[velocity] - VELOCITY_ROWS[0]
            omega_sens = np.column_stack([state_sensitivity(j)[velocity] for j in (9, 10, 11)])
            column[velocity] += np.cross(omega_sens, self.dvl)[np.arange(len(axis)), axis]
            if moved is not None and moved.startswith("dvl"):
                unit = np.zeros(3)
                unit["xyz".index(moved[-1])] = 1.0
                column[velocity] += np.cross(states[velocity, 9:12], unit)[np.arange(len(axis)), axis]
        return column
