"""Stretches of a run no model can be asked to explain, found from the data (docs/spec.md section 7 ``left_out``).

Real logs hold stretches where the log is not what the vehicle did:

- **commands the thrusters did not act on** (a lead-in): a controller or a topside program
  logs large commands while the thrusters are not yet armed, or not yet in the water. Over
  every :data:`WINDOW` s from the run's start, the vehicle's model is simulated from the
  measured state at the window's start twice: with the logged commands and with no thrust.
  What the commands add is the difference of the two; what the vehicle did beyond its own
  motion (a vehicle let go rolls and pitches back on its righting moment, thrusters or not)
  is the measured channel less the simulation without thrust. On the channel the commands
  drive hardest (in units of the excursion that tells, below), a response under
  :data:`NOT_ACTING_SHARE` of what the commands add says the thrusters did not act, one above
  :data:`ACTING_SHARE` that they did, and one in between tells neither. The stretch runs from
  the start to the end of the last window without a response before the first with one.
- **contact** with the pool's bottom (or a wall, or a taut tether): a steady descent stops at
  the deepest the run goes and the depth stays near it to the run's end, for at least
  :data:`CONTACT_SECONDS`, while the commands do not change enough to stop it (a vehicle sinking
  at its terminal speed, under the same commands, slows only as fast as drag lets it, never at
  once). It is told from the depth and the commands alone: a vehicle file whose net weight is off
  (the 2016 BlueROV sinks at 0.14 m/s on 04-04 without a vertical command) cannot say whether the
  commands push it down. At the **surface**: the vehicle rises to the run's shallowest depth, no deeper
  than :data:`SURFACE_DEPTH` (where a pressure sensor a few decimetres under a vehicle's top
  reads when the top breaks the water), and stays there to the run's end (a floor: a depth that
  rises on through 0, as a simulation's can, has none); a vehicle that breaks
  the surface loses buoyancy and is held by its waterline, which no submerged model has (the
  2016 BlueROV's closed-loop runs of 05-25 end at 0.23-0.28 m, their residuals growing tenfold
  there).
- **turned against its commands** at the run's end (a hand taking the vehicle out, a taut
  tether): over the same windows, walked back from the end, the measured response on the channel
  the commands drive hardest projects on what they add at under -:data:`AGAINST_SHARE` of it, and
  no later window shows them acting (:func:`find_turned_against`).
- **a channel that is not what its name says**: a depth above the surface (below
  :data:`SURFACE_TOLERANCE`) or moving faster than :data:`MAX_DEPTH_RATE`; only that
  channel's samples are set aside.

A model built from a vehicle file that is far from the truth could see any stretch as "not
acting"; the tests are one-sided on purpose (the measured response must be under
:data:`NOT_ACTING_SHARE` of the predicted one on the channel the commands drive hardest, with
the predicted one beyond both :data:`EXCURSION_NOISE` noise levels and a floor), so that a model
a few tens of per cent off never flags a run whose thrusters act.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ...model.attitude import rotation_from_euler_np
from ...model.dynamics import N_STATES, OdinModel
from ...model.thrusters import thrusts_to_wrench
from ...model.vehicle import Vehicle
from ..runs.checks import MIN_SAMPLES, run_part
from ..runs.columns import MEASURED_CHANNELS, unwrapped
from ..runs.run_file import Run
from ..comparison.metrics import noise_levels
from ..comparison.simulation import RK4_MAX_STEP, simulate_samples

#: Length of the windows the model is simulated over, s, and their spacing.
WINDOW = 1.0
WINDOW_STEP = 0.5
#: A measured response under this share of the predicted one is no response...
NOT_ACTING_SHARE = 0.2
#: ...and one above this share is one (a model a few tens of per cent off in between tells neither).
ACTING_SHARE = 0.5
#: A measured response whose projection on the predicted one is below minus this share of it went
#: the other way: something outside the model turned the vehicle against its commands.
AGAINST_SHARE = 0.5
#: A predicted excursion must exceed this many noise levels, and the floor below, to tell.
EXCURSION_NOISE = 6.0
#: Smallest predicted excursion (RMS of the change over a window) that tells, per channel (SI).
EXCURSION_FLOOR = {"p": np.radians(3.0), "q": np.radians(3.0), "r": np.radians(3.0),
                   "u": 0.05, "v": 0.05, "w": 0.05}
#: A lead-in is left out only when it lasts at least this long, s.
LEAD_IN_SECONDS = 1.0
#: Contact: a descent of at least CONTACT_SPEED m/s over the CONTACT_APPROACH s before the depth
#: first comes within CONTACT_BAND m of the run's deepest, and no slower than STEADY_SHARE of
#: the speed over the CONTACT_APPROACH s before that (a steady descent, not a turn)...
CONTACT_BAND = 0.03
CONTACT_SPEED = 0.05
CONTACT_APPROACH = 1.5
STEADY_SHARE = 0.5
#: ...stops there: from then to the run's end, at least CONTACT_SECONDS, the depth sinks at under
#: STOP_SHARE of that speed and its medians stay within CONTACT_STAY m of the deepest...
STOP_SHARE = 0.25
CONTACT_STAY = 0.15
CONTACT_SECONDS = 1.0
#: ...while the commanded vertical force drops by less than this share of what stopping takes
#: (the heave drag at the descent's speed times the speed lost).
COMMANDED_SHARE = 0.5
#: At the surface: the shallowest depth is no deeper than SURFACE_DEPTH, m, reached from at least
#: SURFACE_RISE deeper, and the depth stays within SURFACE_STAY of it to the run's end (a vehicle
#: that dives again touched the surface and went on, which does not end the run).
SURFACE_DEPTH = 0.4
SURFACE_RISE = 0.3
SURFACE_STAY = 0.1
#: A depth this far above the surface is not a depth, m (a pressure sensor's offset allows less).
SURFACE_TOLERANCE = -0.10
#: Faster than this no pool vehicle changes depth, m/s.
MAX_DEPTH_RATE = 3.0
#: Length of the stretches whose median a depth sample is compared with, s.
SPIKE_WINDOW = 0.5

RESPONSE_CHANNELS = ("u", "v", "w", "p", "q", "r")
#: A DVL reading below this on all three axes at once is a zero, m/s (its noise is a few mm/s on
#: each axis alone)...
DVL_ZERO = 1e-3
#: ...and a dropout when the readings before and after it are this fast or faster, m/s: no vehicle
#: stops and starts again between two readings (the TAUV 2022 runs read -0.0, 0.0, -0.0 between
#: 0.33 m/s readings of sway, a bottom lock lost at speed).
DVL_MOVING = 0.05
DVL_CHANNELS = ("u", "v", "w")


@dataclass(frozen=True)
class LeftOut:
    """A stretch of a run set aside (docs/spec.md section 7 ``left_out``).

    Attributes
    ----------
    start, end : float
        s of the run file (its ``t`` column).
    why : str
        Plain words.
    kind : str
        ``"lead-in"``, ``"contact"`` (the bottom), ``"surface"`` or ``"channel"``.
    channels : tuple of str
        For ``"channel"``: the channels whose samples are set aside (the rest of the run is kept).
    """

    start: float
    end: float
    why: str
    kind: str
    channels: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"from": round(float(self.start), 3), "to": round(float(self.end), 3), "why": self.why}


@dataclass
class RunWindow:
    """The part of a run a model is asked to explain, and what was set aside.

    Attributes
    ----------
    run : Run
        The run cut to :attr:`window`, with the samples of channel stretches removed.
    window : (float, float)
        s of the run file.
    left_out : list of LeftOut
    """

    run: Run
    window: tuple[float, float]
    left_out: list[LeftOut] = field(default_factory=list)

    def report_fields(self) -> dict:
        """``window`` and ``left_out`` of a free-run entry (docs/spec.md section 7), as diagnose and fit write them."""
        return {"window": [float(f"{float(t):.6g}") for t in self.window],
                "left_out": [s.to_dict() for s in self.left_out]}


def _measured_state(run: Run, row: int) -> np.ndarray:
    """The state at sample ``row`` from the nearest finite samples of each channel (0 where none)."""
    x = np.zeros(N_STATES)
    time = run.time
    for channel, values in run.measured.items():
        k = MEASURED_CHANNELS.index(channel)
        finite = np.flatnonzero(np.isfinite(values))
        if not len(finite):
            continue
        series = unwrapped(values[finite]) if k in (3, 4, 5) else values[finite]
        x[k] = float(np.interp(time[row], time[finite], series))
    x[0] = x[1] = 0.0
    return x


def _excursions(run: Run, vehicle: Vehicle, model: OdinModel, rows: np.ndarray, thrusts: np.ndarray,
                channels: Sequence[str]) -> dict[str, tuple[float, float, float]]:
    """Per channel over ``rows``: (predicted, measured) RMS of what the commands add to the
    vehicle's motion without thrust, in the model and in the measurements (module docstring),
    and the measured one's projection on the predicted one, as a share of it (negative: the
    vehicle went the other way)."""
    x0 = _measured_state(run, int(rows[0]))
    time = run.time[rows] - run.time[rows[0]]
    commanded = simulate_samples(model, time, thrusts[rows], x0, model.p_nominal, RK4_MAX_STEP)
    unforced = simulate_samples(model, time, np.zeros_like(thrusts[rows]), x0, model.p_nominal, RK4_MAX_STEP)
    out = {}
    for channel in channels:
        k = MEASURED_CHANNELS.index(channel)
        values = run.measured[channel][rows]
        finite = np.isfinite(values)
        if finite.sum() < MIN_SAMPLES:
            continue
        predicted = commanded[finite, k] - unforced[finite, k]
        measured = values[finite] - unforced[finite, k]
        power = float(np.sum(predicted ** 2))
        out[channel] = (float(np.sqrt(power / len(predicted))), float(np.sqrt(np.mean(measured ** 2))),
                        float(np.sum(measured * predicted)) / power if power > 0 else 0.0)
    return out


def _hardest_driven(run: Run, vehicle: Vehicle, model: OdinModel, rows: np.ndarray, thrusts: np.ndarray,
                    channels: Sequence[str], noise) -> tuple[str, float, float, float] | None:
    """(channel, predicted, measured, projection share) of :func:`_excursions` on the channel the
    commands drive hardest over ``rows``, in units of the excursion that tells; None when they
    drive none beyond it (small commands: no evidence either way)."""
    excursions = _excursions(run, vehicle, model, rows, thrusts, channels)
    floors = {c: max(EXCURSION_NOISE * noise[c], EXCURSION_FLOOR[c]) for c in excursions}
    telling = [(values[0] / floors[c], c, *values) for c, values in excursions.items() if values[0] > floors[c]]
    if not telling:
        return None
    # The channel the commands drive hardest decides; a vehicle rocking in the others, more
    # or less than a model of its free motion says, does not.
    return max(telling)[1:]


def _windows(run: Run) -> list[np.ndarray]:
    time = run.time - run.time[0]
    starts = np.arange(0.0, max(time[-1] - WINDOW, 0.0) + 1e-9, WINDOW_STEP)
    return [rows for rows in (np.flatnonzero((time >= s) & (time < s + WINDOW)) for s in starts)
            if len(rows) >= MIN_SAMPLES]


def find_lead_in(run: Run, vehicle: Vehicle, model: OdinModel | None = None,
                 thrusts: np.ndarray | None = None) -> LeftOut | None:
    """The stretch at the start of ``run`` whose commands the thrusters did not act on, or None."""
    channels = [c for c in RESPONSE_CHANNELS if c in run.measured]
    if not channels or len(run.time) < 2 * MIN_SAMPLES:
        return None
    model = model if model is not None else OdinModel(vehicle)
    thrusts = run.inputs(vehicle) if thrusts is None else thrusts
    noise = noise_levels(run)
    not_acting_until = None
    for rows in _windows(run):
        driven = _hardest_driven(run, vehicle, model, rows, thrusts, channels, noise)
        if driven is None:
            continue
        _, predicted, measured, _ = driven
        if measured < NOT_ACTING_SHARE * predicted:
            not_acting_until = float(run.time[rows[-1]])
        elif measured > ACTING_SHARE * predicted:
            break
    if not_acting_until is None:
        return None
    # Cut where the last window without a response ends: a model restarted there from the
    # measured state loses at most a fraction of a window of executed commands.
    end = not_acting_until
    if end - float(run.time[0]) < LEAD_IN_SECONDS:
        return None
    largest = _largest_command(run, thrusts, end)
    why = (f"commands the thrusters did not act on: up to {largest} logged while the measured "
           f"{'/'.join(channels)} moved as without thrust")
    return LeftOut(float(run.time[0]), end, why, "lead-in")


def _largest_command(run: Run, thrusts: np.ndarray, end: float) -> str:
    rows = run.time <= end
    if run.pwm is not None:
        return f"{float(np.max(np.abs(run.pwm[rows] - 1500.0))):.0f} us from neutral"
    return f"{float(np.max(np.abs(thrusts[rows]))):.1f} N"


def find_bad_depth(run: Run) -> list[LeftOut]:
    """Depth samples that are no depth: above the surface, or moving faster than a vehicle can."""
    if "z" not in run.measured:
        return []
    values = run.measured["z"]
    finite = np.flatnonzero(np.isfinite(values))
    if len(finite) < MIN_SAMPLES:
        return []
    time = run.time[finite]
    z = values[finite]
    bad = z < SURFACE_TOLERANCE
    # A sample the vehicle cannot have reached: farther from the median of its neighbours
    # (the samples of the same SPIKE_WINDOW s) than it could move in that time. Sample-to-sample rates are no
    # test: a fused depth logged at 200 Hz with jittering stamps has intervals of microseconds.
    firsts, medians = _medians(z, time)
    neighbours = np.repeat(medians, np.diff(np.append(firsts, len(z))))
    bad |= np.abs(z - neighbours) > MAX_DEPTH_RATE * SPIKE_WINDOW
    out = []
    for start, stop in _runs_of(bad):
        t0, t1 = float(time[start]), float(time[stop - 1])
        deepest = float(np.max(np.abs(z[start:stop])))
        why = (f"depth {float(np.min(z[start:stop])):+.2f} m is above the surface" if np.min(z[start:stop]) < SURFACE_TOLERANCE
               else f"depth jumps to {deepest:.2f} m, away from its neighbours faster than {MAX_DEPTH_RATE:g} m/s: no "
                    f"vehicle moves so")
        out.append(LeftOut(t0, t1, why + ": the depth samples there are set aside", "channel", ("z",)))
    return out


def find_dvl_dropouts(run: Run) -> list[LeftOut]:
    """DVL readings that are no speed: zero on all three axes at once between readings of a moving
    vehicle (:data:`DVL_ZERO`, :data:`DVL_MOVING`)."""
    if not all(c in run.measured for c in DVL_CHANNELS):
        return []
    readings = np.column_stack([run.measured[c] for c in DVL_CHANNELS])
    rows = np.flatnonzero(np.all(np.isfinite(readings), axis=1))
    if len(rows) < 3:
        return []
    speed = np.max(np.abs(readings[rows]), axis=1)
    zero = speed < DVL_ZERO
    out = []
    for start, stop in _runs_of(zero):
        if start == 0 or stop == len(rows):
            continue
        before, after = float(speed[start - 1]), float(speed[stop])
        if min(before, after) >= DVL_MOVING:
            t0, t1 = float(run.time[rows[start]]), float(run.time[rows[stop - 1]])
            out.append(LeftOut(t0, t1, f"the DVL reads 0 on all three axes between readings of {before:.2f} and "
                                       f"{after:.2f} m/s: a lost bottom lock, not a speed; its u, v, w there are set "
                                       "aside", "channel", DVL_CHANNELS))
    return out


def _runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of every stretch of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def find_stretches(run: Run, vehicle: Vehicle, model: OdinModel | None = None) -> RunWindow:
    """Every stretch of ``run`` to leave out, and the run without them (:class:`RunWindow`)."""
    model = model if model is not None else OdinModel(vehicle)
    left_out: list[LeftOut] = []
    start, end = float(run.time[0]), float(run.time[-1])
    # Only thrusts the vehicle was given can be found not acting (a planned wrench is a plan).
    thrusts = run.inputs(vehicle) if any(x is not None for x in (run.volts, run.thrusts, run.pwm)) else None
    if thrusts is not None:
        lead_in = find_lead_in(run, vehicle, model, thrusts)
        if lead_in is not None:
            left_out.append(lead_in)
            start = lead_in.end
        contact = find_contact(run, vehicle, thrusts, start)
        if contact is not None:
            left_out.append(contact)
            end = contact.start
    surface = find_surface(run, start) if end == float(run.time[-1]) else None
    if surface is not None:
        left_out.append(surface)
        end = surface.start
    against = find_turned_against(run, vehicle, model, thrusts, start, end) if thrusts is not None else None
    if against is not None:
        left_out.append(against)
        end = against.start
    left_out += [s for s in find_bad_depth(run) + find_dvl_dropouts(run) if s.end >= start and s.start <= end]
    if not left_out:
        return RunWindow(run, (start, end), [])
    rows = np.flatnonzero((run.time >= start) & (run.time <= end))
    kept = run_part(run, rows, run.name)
    for stretch in (s for s in left_out if s.kind == "channel"):
        for channel in stretch.channels:
            inside = (kept.time >= stretch.start) & (kept.time <= stretch.end)
            kept.measured[channel] = np.where(inside, np.nan, kept.measured[channel])
    kept.metadata["window"] = f"{start:.6f} s to {end:.6f} s of the run file (stretches left out)"
    return RunWindow(kept, (start, end), left_out)


def find_contact(run: Run, vehicle: Vehicle, thrusts: np.ndarray, after: float) -> LeftOut | None:
    """The stretch at the end of ``run`` where it rests on the bottom (or against a wall), or None.

    Contact is only looked for at the run's end (from ``after`` on): a vehicle that
    rests on the bottom and then rises again would make two runs of one, which this
    does not do. The tests are in the module docstring and at :data:`CONTACT_SPEED`.
    """
    if "z" not in run.measured:
        return None
    values = run.measured["z"]
    rows = np.flatnonzero(np.isfinite(values) & (run.time >= after))
    if len(rows) < 2 * MIN_SAMPLES:
        return None
    z, time = values[rows], run.time[rows]
    firsts, medians = _medians(z, time)
    deepest = float(np.max(medians))
    away = np.flatnonzero(medians < deepest - CONTACT_STAY)
    left = 0 if not len(away) else (firsts[away[-1] + 1] if away[-1] + 1 < len(firsts) else len(z))
    arrived = left + np.flatnonzero(z[left:] >= deepest - CONTACT_BAND)
    if not len(arrived):
        return None
    start = float(time[arrived[0]])
    if float(run.time[-1]) - start < CONTACT_SECONDS:
        return None
    late = (time >= start - CONTACT_APPROACH) & (time < start)
    early = (time >= start - 2 * CONTACT_APPROACH) & (time < start - CONTACT_APPROACH)
    resting = time >= start
    if min(late.sum(), early.sum()) < MIN_SAMPLES:
        return None
    speed, before = _rate(time[late], z[late]), _rate(time[early], z[early])
    if speed < CONTACT_SPEED or speed < STEADY_SHARE * before:
        return None
    stopped = _rate(time[resting], z[resting])
    if stopped > STOP_SHARE * speed:
        return None
    down = _commanded_down_force(run, vehicle, thrusts)[rows]
    drop = float(np.mean(down[late]) - np.mean(down[resting]))
    drag = vehicle.values["drag.linear.heave"] + 2.0 * vehicle.values["drag.quadratic.heave"] * speed
    if drop > COMMANDED_SHARE * drag * (speed - stopped):
        return None  # the commands stopped it
    return LeftOut(start, float(run.time[-1]),
                   f"resting on the bottom or against a wall: its descent at {speed:.2f} m/s stops at "
                   f"{deepest:.2f} m, the deepest of the run, and the commands did not stop it "
                   f"(their vertical force changes by {-drop:+.1f} N)", "contact")


def find_turned_against(run: Run, vehicle: Vehicle, model: OdinModel, thrusts: np.ndarray, start: float,
                        end: float) -> LeftOut | None:
    """The stretch at the end of ``run`` (of ``start``-``end``) where the vehicle turns against its
    commands, or None.

    Over the windows of :func:`find_lead_in`, walked back from ``end``: on the channel the commands
    drive hardest, the measured response's projection on what the commands add is below
    -:data:`AGAINST_SHARE` of it (the vehicle accelerates the other way, harder than its model
    could be wrong by), and no later window shows the thrusters acting as commanded (above
    :data:`ACTING_SHARE`). Something the model does not have holds or turns the vehicle: a hand
    taking it out of the water, a taut tether, a wall; the controller fights it, so its commands
    there say nothing of the vehicle. The stretch starts at the earliest such window after the
    last one acting as commanded and lasts at least :data:`CONTACT_SECONDS`. Only the run's end
    is looked at, as for the bottom and the surface.
    """
    channels = [c for c in RESPONSE_CHANNELS if c in run.measured]
    if not channels:
        return None
    noise = noise_levels(run)
    found = None
    for rows in reversed(_windows(run)):
        if run.time[rows[0]] < start:
            break
        if run.time[rows[-1]] > end:
            continue
        driven = _hardest_driven(run, vehicle, model, rows, thrusts, channels, noise)
        if driven is None:
            continue
        if driven[3] > ACTING_SHARE:
            break
        if driven[3] < -AGAINST_SHARE:
            found = (float(run.time[rows[0]]), driven)
    if found is None or end - found[0] < CONTACT_SECONDS:
        return None
    begin, (channel, _, _, share) = found
    return LeftOut(begin, end,
                   f"turned against its commands: from {begin:.1f} s the measured {channel} moves the other way "
                   f"from what the commands add ({share:+.1f} times it), and the thrusters never again act as "
                   f"commanded (a hand, a taut tether or a wall holds or turns the vehicle, which the model "
                   f"does not have, while the controller fights it)", "contact")


def _rate(time: np.ndarray, values: np.ndarray) -> float:
    """Slope of the straight line through ``values`` against ``time`` (per s)."""
    return float(np.polyfit(time - time[0], values, 1)[0])


def _commanded_down_force(run: Run, vehicle: Vehicle, thrusts: np.ndarray) -> np.ndarray:
    """The commanded thrust's force along the world's down axis, N, per sample (level where no attitude)."""
    angles = np.zeros((len(run.time), 3))
    for k, channel in enumerate(("phi", "theta")):
        values = run.measured.get(channel)
        finite = np.flatnonzero(np.isfinite(values)) if values is not None else np.array([], int)
        if len(finite):
            angles[:, k] = np.interp(run.time, run.time[finite], values[finite])
    # The world's down axis is R's last row, which the heading does not change.
    down = rotation_from_euler_np(angles)[:, 2, :]
    return np.einsum("ij,ij->i", down, thrusts_to_wrench(vehicle, thrusts)[:, :3])


def _medians(z: np.ndarray, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First index and median of each :data:`SPIKE_WINDOW`-s stretch of ``z`` (a lone spike sets no level)."""
    bins = np.floor((time - time[0]) / SPIKE_WINDOW).astype(int)
    firsts = np.concatenate([[0], np.flatnonzero(np.diff(bins)) + 1])
    return firsts, np.array([float(np.median(part)) for part in np.split(z, firsts[1:])])


def find_surface(run: Run, after: float) -> LeftOut | None:
    """The stretch at the end of ``run`` where it floats at the surface, or None.

    The depth rises from at least :data:`SURFACE_RISE` deeper to the run's shallowest, no deeper
    than :data:`SURFACE_DEPTH`, and stays within :data:`SURFACE_STAY` of it to the end; the
    stretch starts where it first comes within :data:`CONTACT_BAND` of the shallowest (after
    ``after``, the end of a lead-in) and lasts at least :data:`CONTACT_SECONDS`. Only the run's
    end is looked at, as for contact with the bottom.
    """
    if "z" not in run.measured:
        return None
    values = run.measured["z"]
    rows = np.flatnonzero(np.isfinite(values) & (run.time >= after))
    if len(rows) < 2 * MIN_SAMPLES:
        return None
    z, time = values[rows], run.time[rows]
    firsts, medians = _medians(z, time)  # a lone spike is no floor
    shallowest = float(np.min(medians))
    if not SURFACE_TOLERANCE <= shallowest <= SURFACE_DEPTH:
        return None  # no surface there, or a depth that passes above it (no floor: no surface either)
    away = np.flatnonzero(medians > shallowest + SURFACE_STAY)
    if not len(away) or float(np.max(medians[:away[-1] + 1])) - shallowest < SURFACE_RISE:
        return None  # it never left the surface's neighbourhood, or dived from it again
    left = firsts[away[-1] + 1] if away[-1] + 1 < len(firsts) else len(z)
    arrived = left + np.flatnonzero(z[left:] <= shallowest + CONTACT_BAND)
    if not len(arrived) or float(run.time[-1]) - float(time[arrived[0]]) < CONTACT_SECONDS:
        return None
    start = float(time[arrived[0]])
    return LeftOut(start, float(run.time[-1]),
                   f"at the surface: the vehicle rose to {shallowest:.2f} m, the shallowest of the run, and stays "
                   f"there to its end (a vehicle breaking the surface loses buoyancy and is held by its waterline, "
                   f"which the model does not have)", "surface")
