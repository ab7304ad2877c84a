"""The seed's feedback loops, as simple PID loops running at the vehicle's control rate.

ODIN runs its open-loop schedules with a yaw loop (surge and rectangle runs) or
with depth, roll and pitch loops (the dive). Each loop tracks the plan (the
nominal model's trajectory of the schedule) and adds a correction to the planned
body wrench; the thrusters then get the minimum-norm thrusts of plan plus
correction. The proportional and integral parts use the measured pose (depth
sensor, attitude sensor), the derivative part the body rates (the vehicle's INS).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...model.vehicle import Vehicle

#: Loop names accepted by ``--feedback``: ``depth`` means depth, roll and pitch.
FEEDBACK_LOOPS = ("depth", "yaw")


@dataclass(frozen=True)
class LoopGains:
    """PID gains of one loop (SI: N or N m per m or rad, per m/s or rad/s, per m s or rad s)."""

    kp: float
    kd: float
    ki: float = 0.0


#: Default gains. Yaw: about 0.9 N m for 10 deg, as the seed reports; depth,
#: roll, pitch: stiff enough to hold within a few centimetres and a degree.
DEFAULT_GAINS = {
    "yaw": LoopGains(kp=5.0, kd=4.0, ki=0.5),
    "depth": LoopGains(kp=40.0, kd=40.0, ki=4.0),
    "roll": LoopGains(kp=10.0, kd=3.0, ki=0.0),
    "pitch": LoopGains(kp=10.0, kd=3.0, ki=0.0),
}

# Loop -> (pose index, rate index in the state, wrench index) of the axis it holds.
_AXES = {"depth": (2, 8, 2), "roll": (3, 9, 3), "pitch": (4, 10, 4), "yaw": (5, 11, 5)}


@dataclass
class FeedbackController:
    """PID corrections of the body wrench, one tick at a time.

    Parameters
    ----------
    vehicle : Vehicle
    loops : iterable of {"yaw", "depth"}
    dt : float
        Control tick, s.
    gains : dict, optional
        Axis (``yaw``, ``depth``, ``roll``, ``pitch``) -> :class:`LoopGains`.
    """

    vehicle: Vehicle
    loops: tuple[str, ...]
    dt: float = 0.1
    gains: dict = field(default_factory=lambda: dict(DEFAULT_GAINS))
    _integral: dict = field(default_factory=dict)

    @property
    def axes(self) -> tuple[str, ...]:
        axes = []
        if "depth" in self.loops:
            axes += ["depth", "roll", "pitch"]
        if "yaw" in self.loops:
            axes.append("yaw")
        return tuple(axes)

    def correction(self, measured_pose: np.ndarray, state: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Wrench correction (6) for this tick.

        Parameters
        ----------
        measured_pose : (6,)
            Sensed x y z phi theta psi (SI, rad).
        state : (12,)
            True state (only the body rates are used, as the INS gives them).
        reference : (12,)
            Planned state at this tick.
        """
        wrench = np.zeros(6)
        for axis in self.axes:
            pose_i, rate_i, wrench_i = _AXES[axis]
            error = measured_pose[pose_i] - reference[pose_i]
            if axis == "yaw":
                error = (error + np.pi) % (2 * np.pi) - np.pi
            rate_error = state[rate_i] - reference[rate_i]
            gains = self.gains[axis]
            self._integral[axis] = self._integral.get(axis, 0.0) + error * self.dt
            wrench[wrench_i] = -(gains.kp * error + gains.kd * rate_error + gains.ki * self._integral[axis])
        return wrench

    def gains_dict(self) -> dict:
        """Gains of the running axes, for the truth file."""
        return {axis: {"kp": self.gains[axis].kp, "kd": self.gains[axis].kd, "ki": self.gains[axis].ki}
                for axis in self.axes}
