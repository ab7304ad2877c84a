"""Samples the vehicle cannot have reached: a damaged byte, not a measurement.

A flipped bit in a log turns one depth sample of 2.9 m into 47.3 m, and nothing else about
the log looks wrong. Such a sample is a **spike**: it lies farther from the samples on either
side of it than the vehicle can move in the time between them, while those two agree with
each other. The import leaves each spike out (a blank cell: no sample) and names it in the
run's metadata (``# implausible:``) and the listing. A jump that is no spike (the samples
after it stay there: a reset of a dead-reckoned position, a unit change) is kept and named.

How far the vehicle can move: at most :data:`LIMITS` (a speed, an acceleration, an angular
acceleration) times the time between two samples, and never less than a floor (the
largest step real pool logs show between two samples is well below it: 0.18 m of depth,
0.4 m/s of DVL velocity, 98 deg/s of body rate between samples 5 ms apart, whose receive
times jitter to near zero). Angles are not checked for spikes: a heading may turn 40 deg between
two samples when the vehicle passes pitch 90 deg; an angle that wraps at +-3.14 deg is refused
as radians under a map's ``deg``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ....common.errors import LogFileError
from .maps import column_quantity

#: quantity -> (the most it can change per s, the least step that can be implausible, unit).
LIMITS = {"length": (20.0, 1.0, "m"), "speed": (50.0, 1.0, "m/s"), "rate": (20_000.0, 1_000.0, "deg/s")}
#: More implausible samples than this share of a column's (and more than MAX_SPIKES) mean a
#: wrong unit or scale rather than damaged bytes: the import refuses the column.
MAX_SHARE, MAX_SPIKES = 0.01, 3


#: The run's angle columns (deg), checked for radians written as degrees (:func:`_radians_as_degrees`).
ANGLES = ("phi", "theta", "psi")


def _radians_as_degrees(column: str, stamps: np.ndarray, values: np.ndarray, seconds, where: str) -> None:
    """Refuse an angle that wraps from +3.14 to -3.14 deg and never leaves +-3.14 deg: an angle in
    rad under a map's ``deg`` (a jump of 6.28 deg between samples no vehicle turns, and
    degrees wrap at 180)."""
    if len(values) < 2 or np.max(np.abs(values)) > np.pi * 1.001:
        return
    wraps = np.flatnonzero((np.abs(np.diff(values)) > 1.8 * np.pi) & (np.abs(values[:-1]) > 0.8 * np.pi))
    if len(wraps):
        i = int(wraps[0])
        raise LogFileError(f"{where}: {column}: wraps from {values[i]:+.4g} to {values[i + 1]:+.4g} deg at "
                           f"{seconds(stamps[i + 1]):.3f} s of the log ({len(wraps)} time{'s' if len(wraps) > 1 else ''})"
                           f" and never leaves +-3.1416 deg, as an angle in rad does: the map reads it as deg "
                           f"(unit: rad?)")


def implausible_samples(column: str, stamps: np.ndarray, values: np.ndarray, seconds: Callable[[int], float],
                        where: str) -> tuple[np.ndarray, str]:
    """Which samples of one measured column to keep, and what was left out, in words.

    Parameters
    ----------
    column : str
        The run column (a length, a speed or a rate is checked; a column the run format does
        not know counts as a length when its name holds ``depth``).
    stamps, values : numpy.ndarray
        Its samples (ns, run units).
    seconds : callable
        A stamp as s from the log's start, for the words.
    where : str
        The log and topic, for the error.

    Returns
    -------
    keep : numpy.ndarray of bool
    words : str
        ``""`` when nothing is implausible.

    Raises
    ------
    LogFileError
        When too many samples are implausible to be damaged bytes.
    """
    if column in ANGLES:
        _radians_as_degrees(column, stamps, np.asarray(values, float), seconds, where)
    quantity = column_quantity(column) or ("length" if "depth" in column.lower() else None)
    keep = np.ones(len(values), bool)
    if quantity not in LIMITS or len(values) < 3:
        return keep, ""
    per_second, floor, unit = LIMITS[quantity]
    time = (np.asarray(stamps, np.int64) - int(stamps[0])) / 1e9
    values = np.asarray(values, float)

    def reach(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.maximum(floor, per_second * np.abs(time[b] - time[a]))

    index = np.arange(len(values))
    jump = np.abs(np.diff(values)) > reach(index[:-1], index[1:])  # between sample i and i + 1
    inner = index[1:-1]
    spike = np.zeros(len(values), bool)
    spike[inner] = jump[:-1] & jump[1:] & (np.abs(values[2:] - values[:-2]) <= reach(inner - 1, inner + 1))
    spike[0] = jump[0] and not jump[1]
    spike[-1] = jump[-1] and not jump[-2]
    steps = np.flatnonzero(jump & ~spike[:-1] & ~spike[1:])
    if not spike.any() and not len(steps):
        return keep, ""
    if spike.sum() + len(steps) > max(MAX_SPIKES, MAX_SHARE * len(values)):
        raise LogFileError(f"{where}: {column}: {int(spike.sum()) + len(steps)} of its {len(values)} samples jump "
                           f"farther than the vehicle can move between samples (more than {per_second:g} {unit} "
                           f"per s and {floor:g} {unit}): a wrong unit or scale in the map?")
    keep = ~spike
    said = []
    for i in np.flatnonzero(spike):
        others = [values[j] for j in (i - 1, i + 1) if 0 <= j < len(values)]
        said.append(f"{values[i]:.6g} {unit} at {seconds(stamps[i]):.3f} s of the log "
                    f"({min(abs(values[i] - o) for o in others):.3g} {unit} from the samples beside it)")
    words = []
    if said:
        words.append(f"{column}: left out {len(said)} sample{'s' if len(said) > 1 else ''} the vehicle cannot have "
                     f"reached: {', '.join(said)}")
    for i in steps:
        words.append(f"{column}: jumps from {values[i]:.6g} to {values[i + 1]:.6g} {unit} at "
                     f"{seconds(stamps[i + 1]):.3f} s of the log (kept: the samples after it stay there)")
    return keep, "; ".join(words)
