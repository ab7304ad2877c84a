"""The pool's sensors: sample period and white-noise level of every measured channel.

Both the synthetic runs (:mod:`odin_ocp.validation.runs.synthetic`) and the fits
(:mod:`odin_ocp.validation.fitting.effect_fitter`, which weight each channel by its noise) read
them here, after the seed's pool set-up: video x, y at 2 Hz with 3 cm noise, depth
z at 10 Hz with 1 cm, attitude at 10 Hz with 0.2 deg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sensor:
    """One measured channel: sample period (s) and white-noise standard deviation (SI, rad)."""

    period: float
    sigma: float


#: The seed's pool sensors.
DEFAULT_SENSORS: dict[str, Sensor] = {
    "x": Sensor(0.5, 0.03),
    "y": Sensor(0.5, 0.03),
    "z": Sensor(0.1, 0.01),
    "phi": Sensor(0.1, np.radians(0.2)),
    "theta": Sensor(0.1, np.radians(0.2)),
    "psi": Sensor(0.1, np.radians(0.2)),
}

#: Sensors a synthetic run may add on request (``synth --channels``): a gyro's body
#: rates at 200 Hz with 0.3 deg/s, a DVL's body velocities at 5 Hz with 5 mm/s.
EXTRA_SENSORS: dict[str, Sensor] = {
    "u": Sensor(0.2, 0.005),
    "v": Sensor(0.2, 0.005),
    "w": Sensor(0.2, 0.005),
    "p": Sensor(0.005, np.radians(0.3)),
    "q": Sensor(0.005, np.radians(0.3)),
    "r": Sensor(0.005, np.radians(0.3)),
}

#: Sensor noise (one standard deviation) per channel, SI / radians.
SENSOR_NOISE: dict[str, float] = {channel: float(sensor.sigma) for channel, sensor in DEFAULT_SENSORS.items()}


def has_default_sensors(run) -> bool:
    """Whether a run's pose was measured by the pool sensors of :data:`DEFAULT_SENSORS`.

    True for a synthetic run and for a run that names no source (a file written by
    hand, as the seed's runs were); a run that names another source (an imported log)
    has its noise estimated from its own samples.
    """
    source = str(run.metadata.get("source", "synthetic")).strip().lower()
    return source.startswith("synthetic")
