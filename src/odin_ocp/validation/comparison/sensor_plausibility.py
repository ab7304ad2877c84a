"""The trusted sensors checked too: a sign or a unit mistake in the gyro, a DVL or a pressure sensor.

The sensor checks (:mod:`~odin_ocp.validation.comparison.sensor_checks`) trust the channels a
sensor measures directly (the gyro's rates, a DVL's velocities, a pressure sensor's depth) over
those a filter fuses. A mistake in the trusted one (a gyro axis of the other sign, a column in
deg/s under a rad/s header, a depth in cm) would then be blamed on the good channel. So when a
check disagrees, the gain between the two is fitted: the motion the checked channel shows
against what the trusted one predicts, by least squares over the check's windows,
``measured = k predicted``. A gain near 1 (a drift, a bias) leaves the blame where the check put
it. A gain within :data:`GAIN_TOLERANCE` of what a known mistake of the trusted sensor gives
(:data:`RATE_MISTAKES`, :data:`LENGTH_MISTAKES`: -1, 1/57.3, 57.3, 0.01, ...) blames the trusted
sensor instead: its channel is left out of the fit and the fused one kept, and the words say
which channel disagrees with which, by what factor.

A second depth source is held to a lever arm a vehicle can have (:data:`MAX_LEVER_ARM`): one of
72 m is no mounting but a unit or sign mistake, and a pressure depth that reads k times the
fused depth is named as the channel at fault (it is no fitted channel: the fused depth is kept).
"""

from __future__ import annotations

import math

import numpy as np

#: Windows a candidate gyro mistake is first tried on (:func:`rate_mistake`).
SCREEN_WINDOWS = 5
#: How far (relative) a fitted gain may sit from a mistake's gain to be taken as that mistake.
GAIN_TOLERANCE = 0.1
#: The longest lever arm a depth sensor may have from the point the fused depth refers to, m.
MAX_LEVER_ARM = 2.0
#: Factors a rate channel carries with a mistake, and the mistake (the gain is their inverse).
RATE_MISTAKES = ((-1.0, "the opposite sign"),
                 (math.degrees(1.0), "deg/s written under a rad/s header"),
                 (math.radians(1.0), "rad/s written under a deg/s header"),
                 (-math.degrees(1.0), "the opposite sign, and deg/s written under a rad/s header"),
                 (-math.radians(1.0), "the opposite sign, and rad/s written under a deg/s header"))
#: Factors a length or a speed carries with a mistake (a depth in cm, in mm, in feet; a sign).
LENGTH_MISTAKES = ((-1.0, "the opposite sign"), (100.0, "cm written as m"), (1000.0, "mm written as m"),
                   (1 / 0.3048, "feet written as m"), (0.01, "m written as cm"),
                   (-100.0, "the opposite sign, in cm"))


def gain(measured: np.ndarray, predicted: np.ndarray) -> float | None:
    """Least-squares ``k`` of ``measured = k predicted`` (None when ``predicted`` is all zero)."""
    power = float(np.dot(predicted, predicted))
    return float(np.dot(measured, predicted)) / power if power > 0 else None


def mistake(k: float | None, mistakes) -> tuple[float, str] | None:
    """The mistake of the trusted channel whose gain ``1 / factor`` is within :data:`GAIN_TOLERANCE` of ``k``."""
    if k is None or not math.isfinite(k):
        return None
    for factor, words in mistakes:
        if abs(k * factor - 1.0) <= GAIN_TOLERANCE:
            return factor, words
    return None


def rate_mistake(sizes, omega: np.ndarray, limits: dict) -> tuple[int, float, str, dict] | None:
    """The one gyro axis and mistake that, undone, makes the attitude agree with the rates.

    ``sizes(omega, first=None)`` is the attitude check's drift per angle (deg) from the
    integral of the rates ``omega`` (n, 3; rad/s) over its (first) windows; ``limits`` what each
    angle may drift (in the order of the rates' axes). Each axis is divided in turn by each
    factor of :data:`RATE_MISTAKES`; the first that brings every angle within its limit, or
    (a fused attitude that drifts of its own, as the 2016 BlueROV's does by 1-3 deg per 2 s)
    cuts the drift of its own angle and of all three together :data:`IMPROVEMENT`-fold and makes
    none worse, is returned as ``(axis, factor, words, sizes)``, else None (the
    attitude is at fault, as the check said).
    """
    angles = list(limits)
    before = {None: None, SCREEN_WINDOWS: None}
    for k in range(omega.shape[1]):
        for factor, words in RATE_MISTAKES:
            undone = omega.copy()
            undone[:, k] = undone[:, k] / factor
            # A few windows first: most candidates fail there (a long run has hundreds).
            if before[SCREEN_WINDOWS] is None:
                before[SCREEN_WINDOWS] = sizes(omega, SCREEN_WINDOWS)
            if not _undone(sizes(undone, SCREEN_WINDOWS), before[SCREEN_WINDOWS], limits, angles[k]):
                continue
            after = sizes(undone)
            if before[None] is None:
                before[None] = sizes(omega)
            if _undone(after, before[None], limits, angles[k]):
                return k, factor, words, after
    return None


#: How many times smaller the three angles' drift must get for a gyro mistake to be taken as the
#: cause while the fused attitude drifts beyond the tolerance of its own (:func:`rate_mistake`).
IMPROVEMENT = 3.0


def _undone(after: dict, before: dict, limits: dict, angle: str) -> bool:
    """Whether the drifts ``after`` a candidate gyro mistake is undone say it was the mistake."""
    if all(after[c] <= limits[c] for c in limits):
        return True
    return (before[angle] >= IMPROVEMENT * after[angle] and sum(before.values()) >= IMPROVEMENT * sum(after.values())
            and all(after[c] <= 1.1 * before[c] for c in limits))


def blame_rates(check, found: tuple[int, float, str, dict] | None, angles, rates, limits=None) -> None:
    """Turn an attitude check's blame onto the gyro axis of :func:`rate_mistake` (in place); an angle
    that still drifts beyond its limit (``limits``) with the mistake undone stays left out too."""
    if found is None:
        return
    k, factor, words, after = found
    rate, angle = rates[k], angles[k]
    still = tuple(a for a in angles if limits is not None and after[a] > limits[a])
    check.extra["rate_mistake"] = {"channel": rate, "factor": float(factor), "sizes_undone": after}
    check.distrusted = (rate, *still)
    check.disagrees = tuple(dict.fromkeys(check.disagrees + (angle,)))
    kept = [a for a in angles if a not in still]
    check.words = (f"{rate}: the gyro's rate disagrees with the fused attitude ({', '.join(check.disagrees)} "
                   f"drift {max(check.size[a] for a in check.disagrees):.1f} deg per window from the integral of "
                   f"{', '.join(rates)}); {rate} divided by {factor:+.4g} agrees to "
                   f"{max(after.values()):.2f} deg, as with {words} in {rate}: {rate} left out of the fit"
                   + (f", and {', '.join(still)}, which drift{'s' if len(still) == 1 else ''} "
                      f"{', '.join(f'{after[a]:.1f}' for a in still)} deg per window of {'its' if len(still) == 1 else 'their'} own" if still else "")
                   + (f", {', '.join(kept)} kept" if kept else ""))


def blame_velocity(check, k: float | None, against) -> None:
    """Turn a depth-against-motion check's blame onto the velocities when their gain is a mistake (in place)."""
    found = mistake(k, LENGTH_MISTAKES)
    if found is None or not check.disagrees:
        return
    check.extra["gain"] = float(k)
    check.distrusted = tuple(c for c in against if c == "w") or tuple(against)
    check.words = (f"{', '.join(check.distrusted)}: the vertical speed disagrees with z: the depth changes "
                   f"{k:+.4g} times the integral of the vertical speed from {', '.join(against)}, as with "
                   f"{found[1]} in {', '.join(check.distrusted)}: {', '.join(check.distrusted)} left out of "
                   f"the fit, z kept")


def blame_second_depth(check, column: str, k: float | None, lever_arm: tuple[float, ...]) -> None:
    """A second depth source that reads a mistake's gain times z, or needs an impossible lever arm (in place):
    the source is at fault, z is kept."""
    found = mistake(k, LENGTH_MISTAKES) if k is not None and abs(k - 1.0) > GAIN_TOLERANCE else None
    arm = max((abs(a) for a in lever_arm), default=0.0)
    if found is None and arm <= MAX_LEVER_ARM:
        return
    check.extra["gain"] = None if k is None else float(k)
    check.disagrees = check.disagrees or ("z",)
    check.distrusted = ()
    if found is not None:
        why = f"z reads {k:+.4g} times {column}, as with {found[1]} in {column}"
    else:
        why = (f"the two agree only with a lever arm of {arm:.3g} m, which no sensor on a vehicle has "
               f"(at most {MAX_LEVER_ARM:g} m: a unit or sign mistake in one of them?)")
    check.words = f"{column}: disagrees with z: {why}; {column} is not trusted, z kept in the fit"
