"""How a diagnosis fits the runs it is given, chosen from the runs themselves (docs/spec.md section 7 ``method``).

Two kinds of runs call for two methods:

- **runs measured by the pool's own sensors** (synthetic runs and hand-written files, whose
  noise is the sensor model's, :func:`~odin_ocp.validation.runs.sensors.has_default_sensors`):
  whole runs, least squares, effects selected stepwise by BIC and checked on the last run.
  There the residuals of a right model are the sensors' white noise, which is what BIC
  assumes.
- **logged runs** (a vehicle's own log, through ``odin-ocp import``): a navigation filter's
  channels, sample rates of hundreds of hertz, kicks and drifts, a vehicle file that is an
  estimate. Each fit runs over segments of :data:`SEGMENT_S` s restarted from the measured
  state (multiple shooting: a free run of a long real run drifts off for reasons no
  parameter holds), with Huber's loss (a kick weighs linearly), on the channels the sensor
  checks trust; the vehicle's own parameters that the measured channels depend on are
  refined in every model (grey box), with the thruster effects every logged command goes
  through; and effects and parameters are kept only as far as they predict the runs left
  out of each fit (cross-validation by run, :mod:`odin_ocp.validation.diagnosis.cross_validation`),
  never by a likelihood that assumes white residuals.

Every choice can be overridden (``segments``, ``loss``, ``channels``, ``refine``); the
report's ``method`` names what was chosen, what the user set, and why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..comparison.measured_attitude import ANGULAR_CHANNELS, drives_attitude
from ..fitting.parameters import GREY_BOX, HEAVE_PARAMETERS
from ..fitting.parameters import grey_box_parameters as translational_grey_box
from ..runs.columns import MEASURED_CHANNELS, RATE_CHANNELS
from ..runs.run_file import Run
from ..runs.sensors import has_default_sensors

#: Segment length of the multiple-shooting fits of logged runs, s.
SEGMENT_S = 3.0
#: The thruster effects refined on logged runs: a first-order lag of the thrust (commands
#: logged before a serial link and an ESC) and what a thruster delivers in reverse.
THRUSTER_STRUCTURE = ("thruster_lag", "reverse_gain")
#: Selection by cross-validation needs at least this many runs (or days).
CV_MIN_GROUPS = 2


@dataclass
class DiagnosisMethod:
    """What a diagnosis does with its runs (docs/spec.md section 7 ``method``).

    Attributes
    ----------
    segments_s : float or None
        Multiple-shooting segment length, s (None: whole runs).
    loss : str
        ``"l2"`` or ``"huber"``.
    parameters : list of str
        Effects and vehicle parameters refined in every model (not on trial).
    channels : list of str or None
        Channels fitted (None: every measured one).
    selection : str
        ``"cross-validation"`` or ``"bic"``.
    kind : str
        ``"logged"`` or ``"pool sensors"``: which runs the choice was made for.
    overridden : list of str
        The choices the user made (options given).
    why : str
        Plain words.
    """

    segments_s: float | None
    loss: str
    parameters: list[str]
    channels: list[str] | None
    selection: str
    kind: str
    overridden: list[str] = field(default_factory=list)
    why: str = ""

    def to_dict(self, channels: Sequence[str] | None = None) -> dict:
        return {"segments_s": self.segments_s, "loss": self.loss, "parameters": list(self.parameters),
                "channels": list(self.channels if self.channels is not None else channels or []),
                "selection": self.selection, "runs": self.kind,
                "overridden": list(self.overridden), "why": self.why}


def is_logged(runs: Sequence[Run]) -> bool:
    """Whether the runs come from a vehicle's log (``odin-ocp import`` names it) rather than the pool's sensor model."""
    return any("source_log" in run.metadata or not has_default_sensors(run) for run in runs)


def structure_parameters(channels: Sequence[str], has_commands: bool) -> list[str]:
    """The vehicle parameters and thruster effects the measured ``channels`` depend on.

    Body rates (or the attitude) depend on the rotational parameters of
    :data:`~odin_ocp.validation.fitting.parameters.GREY_BOX`, depth on the heave ones
    (heave drag and added mass, :data:`~odin_ocp.validation.fitting.parameters.HEAVE_PARAMETERS`);
    every commanded run goes through the thrusters (:data:`THRUSTER_STRUCTURE`).
    """
    names: list[str] = []
    if any(c in channels for c in RATE_CHANNELS + ("phi", "theta", "psi")):
        names += list(GREY_BOX)
    if "z" in channels or "w" in channels:
        names += [n for n in HEAVE_PARAMETERS if n not in names]
    if has_commands:
        names += list(THRUSTER_STRUCTURE)
    return names


def grey_box_parameters(runs: Sequence[Run]) -> list[str]:
    """``--grey-box``: every vehicle parameter the measured channels of ``runs`` depend on
    (the rotational ones when no run is given; the translational ones of runs driven by their
    measured attitude, :func:`~odin_ocp.validation.fitting.parameters.grey_box_parameters`)."""
    measured = [c for c in MEASURED_CHANNELS if any(c in run.measured for run in runs)] or ["p"]
    if runs and all(drives_attitude(run) for run in runs):
        return list(translational_grey_box([c for c in measured if c not in ANGULAR_CHANNELS]))
    return [n for n in structure_parameters(measured, False)]


def choose_method(runs: Sequence[Run], channels: Sequence[str] | None, *, segments: float | None = None,
                  loss: str | None = None, refine: Sequence[str] | None = None,
                  channels_given: bool = False) -> DiagnosisMethod:
    """The method for ``runs`` (see the module notes); options given override a choice.

    Parameters
    ----------
    runs : sequence of Run
    channels : sequence of str or None
        The channels the sensor checks (or the user) leave for the fit (None: all).
    segments, loss, refine : optional
        The user's choices (None: choose).
    channels_given : bool
        Whether the user chose the channels (``--channels``, ``--trust-all``).
    """
    logged = is_logged(runs)
    measured = [c for c in MEASURED_CHANNELS if any(c in run.measured for run in runs)]
    fitted = list(channels) if channels is not None else measured
    overridden = [name for name, value in (("segments", segments), ("loss", loss), ("refine", refine))
                  if value is not None] + (["channels"] if channels_given else [])
    if not logged:
        why = ("runs measured by the pool's sensor model: whole runs and least squares, effects "
               "selected stepwise by BIC (the residuals of a right model are the sensors' white noise)")
        return DiagnosisMethod(segments_s=segments or None, loss=loss or "l2", parameters=list(refine or []),
                               channels=list(channels) if channels is not None else None, selection="bic",
                               kind="pool sensors", overridden=overridden, why=_with_overrides(why, overridden))
    has_commands = all(run.has_applied for run in runs)
    long_enough = min(run.duration for run in runs) > 2 * SEGMENT_S
    chosen_segments = segments if segments is not None else (SEGMENT_S if long_enough else None)
    parameters = list(refine) if refine is not None else structure_parameters(fitted, has_commands)
    groups = len({run_group(run) for run in runs})
    selection = "cross-validation" if groups >= CV_MIN_GROUPS else "bic"
    pieces = [
        "logged runs",
        f"fitted over {chosen_segments:g}-s segments restarted from the measured state (a free run of a "
        f"long real run drifts for reasons no parameter holds)" if chosen_segments else "fitted as whole runs",
        "Huber's loss (a filter's kicks weigh linearly)" if (loss or "huber") == "huber" else "least squares",
        f"on {', '.join(fitted)}",
        (f"the vehicle's {', '.join(parameters)} refined in every model" if parameters else
         "nothing refined in every model"),
        ("effects kept only as far as they predict runs left out of each fit (cross-validation by "
         + ("day" if groups > 1 and _by_day(runs) else "run") + ")") if selection == "cross-validation" else
        "one run (or day): effects selected by BIC, which assumes white residuals (give more runs)",
    ]
    return DiagnosisMethod(segments_s=chosen_segments, loss=loss or "huber", parameters=parameters,
                           channels=list(channels) if channels is not None else None, selection=selection,
                           kind="logged", overridden=overridden, why=_with_overrides("; ".join(pieces), overridden))


def _with_overrides(why: str, overridden: Sequence[str]) -> str:
    return why + (f" (set by the user: {', '.join(overridden)})" if overridden else "")


def run_day(run: Run) -> str | None:
    """The day a run was recorded (``YYYY-MM-DD`` from its metadata), or None."""
    for key in ("start_time", "date"):
        text = run.metadata.get(key, "")
        for token in text.replace("(", " ").replace(")", " ").split():
            if len(token) >= 10 and token[4] == "-" and token[7] == "-" and token[:4].isdigit():
                return token[:10]
    return None


def _by_day(runs: Sequence[Run]) -> bool:
    days = {run_day(run) for run in runs}
    return None not in days and len(days) > 1


def run_group(run: Run) -> str:
    """The name of the run a part or segment belongs to (its own name for a whole run)."""
    return run.metadata.get("segment_of", run.name)


def excited_channels(run: Run, vehicle, channels: Sequence[str]) -> list[str]:
    """The channels of ``run`` its commands drive (the ones a fit % says much for).

    A body rate or velocity (and the angle or position it integrates to) is excited when the
    commanded body wrench on its axis varies by more than :data:`EXCITED_SHARE` of what the
    thrusters can make on that axis and the channel moves by more than :data:`EXCITED_NOISE`
    noise levels and :data:`EXCITED_FLOOR` (standard deviations over the run): a channel that
    only moves through coupling from another axis is not. Depth counts as excited whenever it
    is measured (net buoyancy drives it in every run).
    """
    from ...model.thrusters import allocation_matrix, thrusts_to_wrench
    from ..comparison.metrics import noise_levels

    noise = noise_levels(run)

    # A run with only a planned wrench is simulated from that plan, so the plan is what drives it.
    thrusts = np.asarray(run.inputs(vehicle, "applied" if run.has_applied else "wrench"), float)
    wrench = thrusts_to_wrench(vehicle, thrusts)
    authority = np.abs(allocation_matrix(vehicle)) @ np.asarray(vehicle.thrust_forward, float)
    out = []
    for channel in channels:
        if channel not in run.measured:
            continue
        if channel == "z":
            out.append(channel)
            continue
        axis = AXIS_OF[channel]
        values = run.measured[channel]
        moves = float(np.nanstd(values)) > max(EXCITED_NOISE * noise.get(channel, 0.0), EXCITED_FLOOR[channel])
        if moves and authority[axis] > 0 and float(np.std(wrench[:, axis])) > EXCITED_SHARE * authority[axis]:
            out.append(channel)
    return out


#: A channel is excited when its axis's commanded wrench varies by this share of the thrusters' authority.
EXCITED_SHARE = 0.01
#: ... and the channel moves by more than this many noise levels ...
EXCITED_NOISE = 10.0
#: ... and more than this (SI, rad; standard deviations).
EXCITED_FLOOR = {"x": 0.1, "y": 0.1, "z": 0.05, "phi": np.radians(3.0), "theta": np.radians(3.0),
                 "psi": np.radians(5.0), "u": 0.03, "v": 0.03, "w": 0.03, "p": np.radians(5.0),
                 "q": np.radians(5.0), "r": np.radians(5.0)}
#: The body axis (F1 .. tau3) each measured channel responds to.
AXIS_OF = {"x": 0, "y": 1, "z": 2, "phi": 3, "theta": 4, "psi": 5, "u": 0, "v": 1, "w": 2, "p": 3, "q": 4, "r": 5}
