"""Sensor checks: measured channels checked against each other before a fit (docs/spec.md section 7).

A run often measures the same motion twice: a navigation filter's fused attitude
(``phi theta psi``) and the gyro's body rates (``p q r``) it was fused from, a fused depth ``z``
and a pressure sensor's depth, or ``z`` and a DVL's velocities. What one channel says, the other
must agree with. Three checks:

- **attitude against rates**: every :data:`WINDOW` s the measured rates are integrated as a
  unit quaternion (``q' = q (x) (0, w) / 2``, exact for rates linear between their samples up to
  second order) from the measured attitude, and compared with the measured attitude
  :data:`WINDOW` s later. The error is the rotation between the two, taken about the body
  axes of the measured attitude (roll, pitch, yaw axes: named ``phi``, ``theta``, ``psi``), so
  that wraps through +-180 deg and pitch +-90 deg, where Euler angles jump, change nothing.
  Its size per axis is the median over the windows of its magnitude, in deg per window.
- **depth against vertical motion** (a run with ``w``): ``z`` differenced over each window
  against the integral of the earth-frame vertical speed ``(R (u, v, w))_z`` (``u``, ``v``
  taken as 0 when not measured).
- **a second depth source** (an unknown column whose name holds ``depth``, as
  ``depth_pressure`` of ``odin-ocp import``): the difference to ``z``, less a constant and a
  lever arm ``c_x g_x + c_y g_y`` (``g`` the earth's down axis in body axes: a sensor mounted
  a distance ``c`` along the body x axis from the point ``z`` refers to reads
  ``c g_x`` more or less depth as the vehicle pitches), fitted by least squares and reported.

A check disagrees when its size exceeds both three times what the channels' noise explains
(the noise levels of :func:`~odin_ocp.validation.comparison.metrics.noise_levels`, propagated
through the check) and a tolerance (:data:`ANGLE_DRIFT_TOLERANCE` per second of window for
the attitude, :data:`DEPTH_TOLERANCE` for depth): a filter's bias-corrected rates still carry a
residual bias of a few tenths of a deg/s, and a depth sensor a few centimetres of waves and
lever arms, which no fit should be denied its data for.

Which channel is trusted: the rates over a fused attitude (a gyro measures the rates
directly; a fused attitude is the gyro's integral moved by accelerometer and magnetometer
corrections, which shift the attitude without a rotation, and it is the attitude the
kinematics cannot follow), a pressure sensor over a fused ``z`` (it measures depth directly),
and a DVL's velocities over ``z`` by the same rule (the velocities are measured, ``z``
may be fused). The trusted ones are checked too: a disagreement whose gain is a sign or a
unit mistake of the trusted sensor blames that sensor (:mod:`~odin_ocp.validation.comparison.sensor_plausibility`). A distrusted channel is left out of the fit, except for its samples in the
first :data:`START_WINDOW` s, which give the start pose (:func:`trusted_run`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...model.attitude import quaternion_from_euler_np, rotation_from_quaternion_np
from ..runs.columns import ANGLE_CHANNELS, MEASURED_CHANNELS, RATE_CHANNELS, unwrapped
from ..runs.run_file import Run
from . import sensor_plausibility as plausibility
from .metrics import noise_levels

#: Length of each integration window, s (the integration restarts from the measured attitude).
WINDOW = 2.0
#: A drift of the attitude from the integrated rates tolerated per second of window, deg/s.
ANGLE_DRIFT_TOLERANCE = 0.5
#: A depth disagreement tolerated (window differences, or the standard deviation of the
#: difference to a second depth source after offset and lever arm), m.
DEPTH_TOLERANCE = 0.05
#: How many times the noise-explained size a check must exceed to disagree.
NOISE_FACTOR = 3.0
#: A distrusted channel keeps its samples of the first seconds: they give the start pose.
START_WINDOW = 1.0
#: Fewest windows a check needs to say anything.
MIN_WINDOWS = 2
#: The median of |N(0, s)| in units of s.
_HALF_NORMAL_MEDIAN = 0.6745


@dataclass
class SensorCheck:
    """One check of channels against each other.

    Attributes
    ----------
    check : str
        ``attitude vs rates``, ``depth vs vertical motion`` or ``depth vs COLUMN``.
    channels, against : tuple of str
        The channels checked and those they are checked against.
    size : dict
        Disagreement per checked channel (deg per window, or m).
    explained : dict
        What the noise explains of it (same unit), per channel.
    tolerance : float
    unit : str
    disagrees : tuple of str
        The channels whose disagreement exceeds both the noise and the tolerance.
    distrusted : tuple of str
        The channels left out of the fit because of this check.
    words : str
        Plain words.
    windows : int
        Windows (or samples) the check used.
    extra : dict
        Check-specific numbers (the lever arm of a second depth source).
    """

    check: str
    channels: tuple
    against: tuple
    size: dict
    explained: dict
    tolerance: float
    unit: str
    disagrees: tuple = ()
    distrusted: tuple = ()
    words: str = ""
    windows: int = 0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"check": self.check, "channels": list(self.channels), "against": list(self.against),
                "size": {c: float(v) for c, v in self.size.items()},
                "noise_explains": {c: float(v) for c, v in self.explained.items()},
                "tolerance": float(self.tolerance), "unit": self.unit, "windows": int(self.windows),
                "disagrees": list(self.disagrees), "distrusted": list(self.distrusted), "words": self.words,
                **({"extra": self.extra} if self.extra else {})}


@dataclass
class SensorChecks:
    """Every sensor check of one run, and the channels a fit uses.

    Attributes
    ----------
    run : str
    checks : list of SensorCheck
    distrusted : tuple of str
        Channels the checks distrust.
    used : tuple of str
        Channels the fit uses (the measured ones less the distrusted, unless overridden).
    override : str or None
        ``trust-all`` or ``channels a,b,...`` when the user chose the channels.
    notes : list of str
        Checks that could not be made (a channel missing) in words.
    """

    run: str
    checks: list
    distrusted: tuple
    used: tuple
    override: str | None = None
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"run": self.run, "window": WINDOW, "checks": [c.to_dict() for c in self.checks],
                "distrusted": list(self.distrusted), "used": list(self.used), "override": self.override,
                "notes": list(self.notes)}

    def words(self) -> list[str]:
        """One line per disagreeing check, and what the fit does about it."""
        lines = [f"{self.run}: {c.words}" for c in self.checks if c.disagrees]
        if self.override and self.distrusted:
            lines.append(f"{self.run}: {self.override}: the fit uses {', '.join(self.used)} all the same")
        return lines


# ---------------------------------------------------------------- helpers
def _channel_series(run: Run, channels) -> tuple[np.ndarray, np.ndarray] | None:
    """Times where every one of ``channels`` has a sample and their (k, len) values, or None."""
    if not all(c in run.measured for c in channels):
        return None
    values = np.column_stack([run.measured[c] for c in channels])
    rows = np.all(np.isfinite(values), axis=1)
    if rows.sum() < 3:
        return None
    return run.time[rows] - run.time[0], values[rows]


def _rates_at(run: Run) -> tuple[np.ndarray, np.ndarray] | None:
    """The body rates (rad/s) at every time any of them is sampled (each linear between its samples)."""
    if not all(c in run.measured for c in RATE_CHANNELS):
        return None
    time = run.time - run.time[0]
    any_rate = np.zeros(len(time), bool)
    columns = []
    for c in RATE_CHANNELS:
        finite = np.isfinite(run.measured[c])
        if finite.sum() < 3:
            return None
        any_rate |= finite
        columns.append((time[finite], run.measured[c][finite]))
    t = time[any_rate]
    return t, np.column_stack([np.interp(t, tc, vc) for tc, vc in columns])


def _quaternion_products(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (x) b row by row, quaternions (n, 4), scalar first."""
    a0, av, b0, bv = a[:, :1], a[:, 1:], b[:, :1], b[:, 1:]
    return np.column_stack([a0[:, 0] * b0[:, 0] - np.einsum("ij,ij->i", av, bv),
                            a0 * bv + b0 * av + np.cross(av, bv)])


def _integrate(q0: np.ndarray, t0: float, t1: float, rate_time: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """The attitude quaternion at ``t1`` from ``q0`` at ``t0``, the rates linear between their samples."""
    inside = (rate_time > t0) & (rate_time < t1)
    nodes = np.concatenate([[t0], rate_time[inside], [t1]])
    middle = 0.5 * (nodes[:-1] + nodes[1:])
    omega = np.column_stack([np.interp(middle, rate_time, rates[:, i]) for i in range(3)])
    speed = np.linalg.norm(omega, axis=1)
    half = 0.5 * speed * np.diff(nodes)
    axis = np.divide(omega, speed[:, None], out=np.zeros_like(omega), where=speed[:, None] > 0)
    steps = np.column_stack([np.cos(half), np.sin(half)[:, None] * axis])
    # The product q0 (x) s_1 (x) ... (x) s_n, neighbours multiplied in rounds (it is associative,
    # not commutative): log2(n) vectorised rounds instead of n small products.
    chain = np.vstack([np.asarray(q0, float)[None, :], steps])
    while len(chain) > 1:
        if len(chain) % 2:
            chain = np.vstack([chain, [[1.0, 0.0, 0.0, 0.0]]])
        chain = _quaternion_products(chain[0::2], chain[1::2])
    q = chain[0]
    return q / np.linalg.norm(q)


def _rotation_vector(rot: np.ndarray) -> np.ndarray:
    """The rotation vector (rad, (3,)) of a rotation matrix."""
    cos_angle = np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(cos_angle))
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    if angle < 1e-9:
        return 0.5 * axis
    if angle < np.pi - 1e-6:
        return angle / (2.0 * np.sin(angle)) * axis
    return angle * axis / max(np.linalg.norm(axis), 1e-300)


def _window_starts(time: np.ndarray, window: float) -> list[tuple[int, int]]:
    """(start, end) sample indices of consecutive windows: the end the first sample at or after start + window."""
    pairs = []
    i = 0
    while True:
        j = int(np.searchsorted(time, time[i] + window - 1e-9, side="left"))
        if j >= len(time):
            return pairs
        # A gap in the samples (more than half a window beyond) is no window.
        if time[j] - time[i] <= 1.5 * window:
            pairs.append((i, j))
        i = j


def _names(channels) -> str:
    return ", ".join(channels)


# ---------------------------------------------------------------- the checks
def attitude_check(run: Run, noise: dict, window: float = WINDOW) -> SensorCheck | None:
    """The measured attitude against the quaternion integral of the measured rates (module text)."""
    attitude = _channel_series(run, ANGLE_CHANNELS)
    rates = _rates_at(run)
    if attitude is None or rates is None:
        return None
    a_time, angles = attitude
    r_time, omega = rates
    pairs = [(i, j) for i, j in _window_starts(a_time, window)
             if a_time[i] >= r_time[0] and a_time[j] <= r_time[-1]]
    if len(pairs) < MIN_WINDOWS:
        return None
    quaternions = quaternion_from_euler_np(angles)
    rotations = rotation_from_quaternion_np(quaternions)

    def drift_of(omega: np.ndarray, first: int | None = None) -> dict:
        """Per angle, the median over the (``first``) windows of the drift from the integral of ``omega``, deg."""
        errors = []
        for i, j in pairs[:first]:
            q = _integrate(quaternions[i], a_time[i], a_time[j], r_time, omega)
            # The integral seen from the measured attitude, about its body axes.
            errors.append(_rotation_vector(rotations[j].T @ rotation_from_quaternion_np(q)))
        errors = np.degrees(np.abs(np.asarray(errors)))
        return {c: float(np.median(errors[:, k])) for k, c in enumerate(ANGLE_CHANNELS)}

    size = drift_of(omega)
    mean_step = float(np.median(np.diff(r_time)))
    explained = {}
    for k, c in enumerate(ANGLE_CHANNELS):
        sigma = np.hypot(np.sqrt(2.0) * noise.get(c, 0.0),
                         noise.get(RATE_CHANNELS[k], 0.0) * np.sqrt(mean_step * window))
        explained[c] = float(np.degrees(_HALF_NORMAL_MEDIAN * sigma))
    tolerance = ANGLE_DRIFT_TOLERANCE * window
    disagrees = tuple(c for c in ANGLE_CHANNELS if size[c] > max(NOISE_FACTOR * explained[c], tolerance))
    check = SensorCheck("attitude vs rates", ANGLE_CHANNELS, RATE_CHANNELS, size, explained, tolerance, "deg",
                        disagrees, disagrees, windows=len(pairs))
    if disagrees:
        sizes = ", ".join(f"{size[c]:.1f}" for c in disagrees)
        check.words = (f"{_names(disagrees)}: the fused attitude drifts {sizes} deg per {window:g} s from the "
                       f"integral of p, q, r (median of {len(pairs)} windows restarted from the measured attitude; "
                       f"the noise explains {max(explained[c] for c in disagrees):.2f} deg, "
                       f"{tolerance:g} deg tolerated); the gyro's rates are trusted (a gyro measures them, "
                       f"a fused attitude is their integral moved by accelerometer and magnetometer corrections): "
                       f"{_names(disagrees)} left out of the fit")
    else:
        check.words = (f"phi, theta, psi agree with the integral of p, q, r to "
                       f"{max(size.values()):.2f} deg per {window:g} s ({tolerance:g} deg tolerated)")
    if disagrees:  # the gyro checked too: a sign or a unit mistake of its own
        limits = {c: max(NOISE_FACTOR * explained[c], tolerance) for c in ANGLE_CHANNELS}
        plausibility.blame_rates(check, plausibility.rate_mistake(drift_of, omega, limits), ANGLE_CHANNELS,
                                 RATE_CHANNELS, limits)
    return check


def depth_motion_check(run: Run, noise: dict, window: float = WINDOW) -> SensorCheck | None:
    """``z`` against the integral of the earth-frame vertical speed from ``w`` (and ``u``, ``v``)."""
    depth = _channel_series(run, ("z",))
    if depth is None or "w" not in run.measured:
        return None
    z_time, z = depth[0], depth[1][:, 0]
    time = run.time - run.time[0]
    body = []
    for c in ("u", "v", "w"):
        column = run.measured.get(c)
        finite = np.isfinite(column) if column is not None else None
        if column is None or finite.sum() < 3:
            body.append(np.zeros(len(time)))
        else:
            body.append(np.interp(time, time[finite], column[finite]))
    attitude = _channel_series(run, ANGLE_CHANNELS)
    if attitude is not None:
        a_time, angles = attitude
        angles = np.column_stack([np.interp(time, a_time, unwrapped(angles[:, k])) for k in range(3)])
        down = rotation_from_quaternion_np(quaternion_from_euler_np(angles))[:, 2, :]
    else:
        down = np.tile([0.0, 0.0, 1.0], (len(time), 1))
    vertical = np.sum(down * np.column_stack(body), axis=1)
    w_rows = np.isfinite(run.measured["w"])
    pairs = [(i, j) for i, j in _window_starts(z_time, window)
             if z_time[i] >= time[w_rows][0] and z_time[j] <= time[w_rows][-1]]
    if len(pairs) < MIN_WINDOWS:
        return None
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (vertical[1:] + vertical[:-1]) * np.diff(time))])
    travelled = np.array([np.interp(z_time[j], time, cumulative) - np.interp(z_time[i], time, cumulative)
                          for i, j in pairs])
    measured = np.array([z[j] - z[i] for i, j in pairs])
    size = {"z": float(np.median(np.abs(measured - travelled)))}
    w_step = float(np.median(np.diff(time[w_rows])))
    sigma = np.hypot(np.sqrt(2.0) * noise.get("z", 0.0), noise.get("w", 0.0) * np.sqrt(w_step * window))
    explained = {"z": float(_HALF_NORMAL_MEDIAN * sigma)}
    disagrees = ("z",) if size["z"] > max(NOISE_FACTOR * explained["z"], DEPTH_TOLERANCE) else ()
    against = tuple(c for c in ("u", "v", "w") if c in run.measured)
    check = SensorCheck("depth vs vertical motion", ("z",), against, size, explained, DEPTH_TOLERANCE, "m",
                        disagrees, disagrees, windows=len(pairs))
    if disagrees:
        check.words = (f"z: the depth changes {size['z']:.3f} m per {window:g} s differently from the integral of "
                       f"the vertical speed from {_names(against)} (median of {len(pairs)} windows; the noise "
                       f"explains {explained['z']:.3f} m, {DEPTH_TOLERANCE:g} m tolerated); the measured "
                       f"velocities are trusted: z left out of the fit")
    else:
        check.words = (f"z agrees with the integral of the vertical speed from {_names(against)} to "
                       f"{size['z']:.3f} m per {window:g} s")
    plausibility.blame_velocity(check, plausibility.gain(measured, travelled), against)
    return check


def second_depth_check(run: Run, noise: dict, column: str) -> SensorCheck | None:
    """``z`` against a second depth source (an unknown column), less an offset and a lever arm."""
    depth = _channel_series(run, ("z",))
    other = np.asarray(run.extra.get(column), float)
    finite = np.isfinite(other)
    if depth is None or finite.sum() < 10:
        return None
    time = run.time - run.time[0]
    z_time, z = depth[0], depth[1][:, 0]
    inside = finite & (time >= z_time[0]) & (time <= z_time[-1])
    if inside.sum() < 10:
        return None
    t = time[inside]
    difference = np.interp(t, z_time, z) - other[inside]
    design = [np.ones(len(t))]
    attitude = _channel_series(run, ANGLE_CHANNELS)
    if attitude is not None:
        a_time, angles = attitude
        angles = np.column_stack([np.interp(t, a_time, unwrapped(angles[:, k])) for k in range(3)])
        down = rotation_from_quaternion_np(quaternion_from_euler_np(angles))[:, 2, :]
        design += [down[:, 0], down[:, 1]]
    design = np.column_stack(design)
    coef = np.linalg.lstsq(design, difference, rcond=None)[0]
    left = difference - design @ coef
    raw = float(np.std(difference))
    size = {"z": float(np.std(left))}
    explained = {"z": float(np.hypot(noise.get("z", 0.0), _white_noise(other[inside])))}
    disagrees = ("z",) if size["z"] > max(NOISE_FACTOR * explained["z"], DEPTH_TOLERANCE) else ()
    extra = {"offset": float(coef[0]), "std_before_lever_arm": raw}
    if len(coef) == 3:
        extra.update({"lever_arm_x": float(coef[1]), "lever_arm_y": float(coef[2])})
    check = SensorCheck(f"depth vs {column}", ("z",), (column,), size, explained, DEPTH_TOLERANCE, "m",
                        disagrees, disagrees, windows=int(inside.sum()), extra=extra)
    arm = (f", lever arm {coef[1]:+.3f} m x g_x {coef[2]:+.3f} m x g_y (g the down axis in body axes)"
           if len(coef) == 3 else "")
    if disagrees:
        check.words = (f"z: differs from {column} by {size['z']:.3f} m (standard deviation after an offset "
                       f"{coef[0]:+.3f} m{arm}; the noise explains {explained['z']:.3f} m, "
                       f"{DEPTH_TOLERANCE:g} m tolerated); {column} is trusted (a pressure sensor measures "
                       f"depth directly): z left out of the fit")
    else:
        check.words = (f"z agrees with {column} to {size['z']:.3f} m (standard deviation, {raw:.3f} m before an "
                       f"offset {coef[0]:+.3f} m{arm})")
    # The pressure sensor checked too: z = a + k other (+ lever arm), k near 1.
    scaled = np.linalg.lstsq(np.column_stack([design[:, :1], other[inside], design[:, 1:]]),
                             np.interp(t, z_time, z), rcond=None)[0]
    plausibility.blame_second_depth(check, column, float(scaled[1]), tuple(coef[1:]))
    return check


def _white_noise(values: np.ndarray) -> float:
    """White-noise level of a series, as :func:`~odin_ocp.validation.comparison.metrics.noise_levels`."""
    if len(values) < 5:
        return 0.0
    second = values[1:-1] - 0.5 * (values[:-2] + values[2:])
    return float(np.median(np.abs(second - np.median(second))) * 1.4826 / np.sqrt(1.5))


def depth_columns(run: Run) -> list[str]:
    """The run's unknown columns that hold a second depth (their name holds ``depth``)."""
    return [name for name in run.extra if "depth" in name.lower()]


def check_sensors(run: Run, trust_all: bool = False, channels=None) -> SensorChecks:
    """Every sensor check of ``run`` and the channels a fit then uses.

    Parameters
    ----------
    run : Run
    trust_all : bool
        Report the checks but fit every measured channel (``--trust-all``).
    channels : sequence of str, optional
        Fit exactly these channels (``--channels``); those the run does not measure are ignored.

    Returns
    -------
    SensorChecks
    """
    noise = noise_levels(run)
    checks, notes = [], []
    attitude = attitude_check(run, noise)
    if attitude is not None:
        checks.append(attitude)
    elif any(c in run.measured for c in ANGLE_CHANNELS):
        notes.append("attitude not checked: the run needs phi, theta, psi and p, q, r over two windows "
                     f"of {WINDOW:g} s")
    motion = depth_motion_check(run, noise)
    if motion is not None:
        checks.append(motion)
    elif "z" in run.measured:
        notes.append("depth not checked against vertical motion: the run measures no velocity w")
    for column in depth_columns(run):
        check = second_depth_check(run, noise, column)
        if check is not None:
            checks.append(check)
    distrusted = tuple(c for c in MEASURED_CHANNELS if any(c in check.distrusted for check in checks))
    measured = run.channels
    if channels is not None:
        used = tuple(c for c in MEASURED_CHANNELS if c in measured and c in set(channels))
        override = f"channels {','.join(channels)}"
    elif trust_all:
        used, override = measured, "trust-all"
    else:
        used, override = tuple(c for c in measured if c not in distrusted), None
    if not used:
        used, override = measured, (override or "") + " (every channel distrusted: all kept)"
    return SensorChecks(run.name, checks, distrusted, used, override, notes)


def trusted_run(run: Run, used) -> Run:
    """``run`` with the channels outside ``used`` left out after the first :data:`START_WINDOW` s.

    Their first samples stay: the fit's start pose comes from them (a vehicle at rest in its
    first second is where a fused attitude is right). Returns ``run`` itself when every
    channel is used.
    """
    dropped = [c for c in run.channels if c not in used]
    if not dropped:
        return run
    late = (run.time - run.time[0]) > START_WINDOW
    measured = dict(run.measured)
    for c in dropped:
        column = np.array(measured[c], float)
        column[late] = np.nan
        measured[c] = column
    from dataclasses import replace

    # Named in the metadata, which every part of the run keeps (:func:`fitted_channels_only`).
    return replace(run, measured=measured, metadata={**run.metadata, START_ONLY: ",".join(dropped)})


#: Metadata key of a trusted run (:func:`trusted_run`) naming the channels kept for the start only.
START_ONLY = "sensor_checks.start_only"


def fitted_channels_only(run: Run) -> Run:
    """``run`` without the channels :func:`trusted_run` kept for the start pose only.

    Their first second is no measurement to judge a model by (the adequacy tests).
    """
    names = [c for c in run.metadata.get(START_ONLY, "").split(",") if c in run.measured]
    if not names or len(names) == len(run.channels):
        return run
    from dataclasses import replace

    return replace(run, measured={c: v for c, v in run.measured.items() if c not in names})


def parse_channels(text: str | None):
    """``--channels a,b,...`` as a tuple (None when not given); a name that is no channel is an error."""
    from ...common.errors import OdinError

    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise OdinError(f"--channels {text!r} names no channel; give a,b,... or leave it out")
    unknown = [n for n in names if n not in MEASURED_CHANNELS]
    if unknown:
        raise OdinError(f"--channels {text!r}: {', '.join(unknown) or 'no channel'} is not a measured channel "
                        f"({' '.join(MEASURED_CHANNELS)})")
    return names


def fitted_channels(checks, channels=None, trust_all: bool = False):
    """The channels every fit of these runs uses: ``channels`` when given, else those no run's
    sensor checks distrust (None: every measured one). The runs keep every channel, so that
    multiple-shooting segments still start from the measured attitude."""
    if channels is not None or trust_all:
        return tuple(channels) if channels is not None else None
    distrusted = set().union(*[set(c.distrusted) for c in checks])
    if not distrusted:
        return None
    measured = set().union(*[set(c.used) | set(c.distrusted) for c in checks])
    return tuple(c for c in MEASURED_CHANNELS if c in measured and c not in distrusted)


def trusted_runs(runs, trust_all: bool = False, channels=None) -> tuple[list[Run], list[SensorChecks]]:
    """Every run checked (:func:`check_sensors`) and as the fit takes it (:func:`trusted_run`).

    Returns
    -------
    runs : list of Run
        The runs with their distrusted channels left out (unless ``trust_all`` or ``channels``).
    checks : list of SensorChecks
        One per run.
    """
    checks = [check_sensors(run, trust_all, channels) for run in runs]
    return [trusted_run(run, c.used) for run, c in zip(runs, checks)], checks
