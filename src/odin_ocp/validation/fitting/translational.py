"""What a fit of the translation needs, chosen from the runs (docs/spec.md sections 6, 7 and 14).

Runs whose rotation cannot be simulated (:func:`~odin_ocp.validation.comparison.attitude_choice.choose_attitude`)
are fitted with the translation driven by the measured attitude; what the translational
equations then depend on is refined by name (:data:`~odin_ocp.validation.fitting.parameters.TRANSLATIONAL_PARAMETERS`:
added mass, linear drag per axis, the buoyancy, within bounds from the physics; the quadratic drag
per axis is a candidate, :data:`CANDIDATE_PARAMETERS`),
with a constant body force, the command delay, the thrusters' dead zone and, when the runs
measure a DVL, the sensors' offsets beside them (:data:`REFINED_EFFECTS`), and the effects that a
real vehicle's translation may also show are its candidates (:data:`TRANSLATIONAL_EFFECTS`: a
thruster lag, a weaker reverse thrust, beside the quadratic drag; the refined ones when the user's
``refine`` leaves them out), over segments of :data:`TRANSLATIONAL_SEGMENTS_S` restarted from the measured velocity.
:func:`translational_plan` is that choice, :meth:`TranslationalPlan.method` its words for the
report's ``method``; :func:`correlated_parameters` names the parameters a fit cannot
tell apart (from a commanded wrench alone, the mass, the drag and the delivered share of the
command trade off).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from ..comparison.attitude_choice import AttitudeChoice, choose_attitude
from ..comparison.measured_attitude import ANGULAR_CHANNELS, TRANSLATIONAL_CHANNELS
from ..runs.run_file import Run
from .parameters import grey_box_parameters

#: Candidate effects of a driven translation fit: what a commanded wrench does not say (those of
#: :data:`REFINED_EFFECTS` are candidates only when the user's ``refine`` leaves them out). The
#: dead zone: the TAUV 2022 controller ramped its sway command by 8 N over 50 s with the vehicle at
#: rest, which no drag, mass or constant force explains. The supply's sag: the one TAUV run whose
#: thrusters work hard together (run 8, 61 N of sway) was overshot by half; with it, seven runs
#: fitted and the eighth judged in turn, the mean fit % of u, v, w went from 47.0 to 49.4 (49.1
#: since every first-round candidate starts from one primed Jacobian).
TRANSLATIONAL_EFFECTS = ("thruster_lag", "reverse_gain", "supply_sag", "thruster_delay", "thrust_dead_zone",
                         "body_force", "sensor_offset")
#: Effects of a driven translation fit refined in every model beside the vehicle's parameters, not
#: on trial. A commanded wrench holds what the controller fights at rest (the TAUV 2022 runs hold
#: 2-6 N of sway and 6-8 N of heave while the vehicle stands still): fitted without a constant
#: body force, the drag and the added mass take that load, end at their ceilings and are held at the
#: file's values (runs 8-14 fitted, 0-6 left out: mean fit % of v -667, u 11), with it they are
#: the vehicle's (v 23, u 41); it was the first effect every diagnosis selected anyway. A DVL never
#: sits at the centre of gravity, and what it reads depends on where it sits (``sensor_offset``):
#: refined whenever the runs measure its velocity, not left to a selection that, after the dead
#: zone, stopped short of it (runs 0-6 fitted: the left-out v fell from 47 to 29 %). A commanded
#: wrench always reaches the thrusters late and through their dead band: the delay and the dead
#: zone are refined with the vehicle's parameters too, since fitted after them the added mass takes
#: their sluggishness (on all eight TAUV runs the sway's ran to its ceiling and was held at the
#: file's 10 kg, and four more parameters with it). Measured on the eight runs (left-out free-run
#: fit %, mean of u, v and w): as candidates 41.0 over four halves (0-6 / 8-14 and 0, 4, 8, 12 /
#: 2, 6, 10, 14, each way) and 40.2 fitted on seven and judged on the eighth; refined 43.6 and 43.7.
REFINED_EFFECTS = ("body_force", "sensor_offset", "thruster_delay", "thrust_dead_zone")
#: Vehicle parameters of a driven translation fit that are candidates, not refined in every model:
#: the quadratic drag per axis. At pool speeds (the TAUV 2022 runs stay under 0.6 m/s) it trades
#: with the linear drag (correlation about 0.75) and a fit puts it anywhere from 0 to 175 N s^2/m^2
#: from one seven-run fit to the next; kept only where it predicts the runs left out of each fit.
#: Measured on the eight runs (seven fitted, the eighth judged, in turn; mean left-out free-run fit %
#: of u, v, w): refined in every model 44.0 with 10-s segments and 45.8 with 20-s ones; left out,
#: 45.5 and 46.9; as candidates with 20-s segments, 47.0 (the heave's kept in two of the eight fits).
CANDIDATE_PARAMETERS = tuple(f"drag.quadratic.{axis}" for axis in ("surge", "sway", "heave"))
#: The channels that make a sensor offset worth refining in every model (a DVL's velocity).
OFFSET_CHANNELS = ("u", "v", "w")
#: Segments of a driven translation fit, s: long enough for the drag to show (many of the
#: velocity's time constants, about a second), short enough that a wrong start or a slow drift
#: does not weigh on a whole run. On the TAUV 2022 runs (four fitted, four left out; least squares),
#: before the dead zone was a candidate, the left-out runs' mean fit % of u, v, w was 17.8 / 44.6 /
#: 32.1 with 10 s, 24.6 / 44.5 / 34.7 with 20 s, 25.5 / 42.9 / 34.4 with 30 s and 24.7 / 40.9 / 37.3
#: with whole runs; with it (the default diagnosis, both halves of the day fitted in turn, the mean
#: of u, v and w over the two) 42.6 with 5 s, 43.8 with 10 s, 40.8 with 15 s, 37.8 with 20 s and
#: 31.3 with 40 s: a longer segment lets a run's own slow drift (its buoyancy, the controller's
#: integrator) weigh on the fit of the dead zone and the drag. With the delay and the dead zone
#: refined (seven runs fitted, the eighth judged, in turn): 42.0 with 7.5 s, 43.7 with 10 s, 43.6 with 15 s;
#: later, with the DVL's dropouts set aside, 44.0 with 10 s, 45.8 with 20 s and 45.2 with whole runs,
#: and with the quadratic drag a candidate (:data:`CANDIDATE_PARAMETERS`) 47.0 with 20 s: a free run of
#: a driven translation does not run away (drag damps every velocity), and three restarts in a
#: 60-s run leave each segment long enough for the slow balance of the forces that decides a free run.
TRANSLATIONAL_SEGMENTS_S = 20.0
#: Correlation beyond which two fitted parameters are said to trade off (the linear and quadratic
#: drag of one axis on pool runs: about 0.75).
CORRELATION_LIMIT = 0.7
#: Why a commanded wrench cannot fix the scale of the translational parameters (said whenever they are fitted).
SCALE_WORDS = ("From a commanded wrench alone, the mass, the drag and the share of the command the thrusters "
               "deliver trade off: all scaled by one factor they give the same motion, so the fitted values are "
               "per newton commanded (a run with a known force, or measured thrust, separates them).")


@dataclass
class TranslationalPlan:
    """What a diagnosis or fit of ``runs`` does by itself (docs/spec.md section 7 ``method``).

    Attributes
    ----------
    attitude : AttitudeChoice
    runs, validate : list of Run
        The runs, marked with the attitude mode (:func:`~odin_ocp.validation.comparison.measured_attitude.with_attitude`).
    refine : list of str
        Vehicle parameters refined in every model (empty when the rotation is simulated).
    effects : list of str
        Candidate effects (empty: the caller's default).
    segments : float or None
        Multiple shooting segments, s (None: the caller's default).
    channels : tuple of str or None
        Channels fitted (None: the caller's default).
    """

    attitude: AttitudeChoice
    runs: list
    validate: list = field(default_factory=list)
    refine: list = field(default_factory=list)
    effects: list = field(default_factory=list)
    segments: float | None = None
    channels: tuple | None = None

    @property
    def driven(self) -> bool:
        return self.attitude.mode == "measured"

    def drive(self, method, effects, segments, refine):
        """A driven plan's choices put into a diagnosis ``method``
        (:class:`~odin_ocp.validation.diagnosis.method.DiagnosisMethod`) where the user made none:
        the segments, the parameters refined; returns the candidate effects (``effects`` when given)."""
        if not self.driven:
            return effects
        if segments is None:
            method.segments_s = self.segments
        if refine is None:
            method.parameters = list(self.refine)
        method.why = "; ".join([
            f"{method.kind} runs", self.attitude.why,
            f"fitted over {method.segments_s:g}-s segments restarted from the measured velocity"
            if method.segments_s else "fitted as whole runs",
            "Huber's loss" if method.loss == "huber" else "least squares",
            f"the vehicle's {', '.join(method.parameters)} refined in every model" if method.parameters
            else "nothing refined in every model",
            "effects kept only as far as they predict runs left out of each fit (cross-validation)"
            if method.selection == "cross-validation" else "effects selected by BIC"]) + (
            f" (set by the user: {', '.join(method.overridden)})" if method.overridden else "")
        candidates = [e for e in self.effects if e not in method.parameters]
        return [e for e in effects or () if e not in method.parameters] or candidates

    def report(self, fit) -> dict:
        """What a diagnosis reports of the plan, with its final ``fit``: ``{"method": :meth:`method`,
        "trade_offs": :func:`correlated_parameters`}`` (empty when the rotation is simulated:
        ``method`` is then the diagnosis's own)."""
        return {"method": self.method(), "trade_offs": correlated_parameters(fit)} if self.driven else {}

    def method(self) -> dict:
        """The plan's part of the report's ``method``: the attitude and why, in words."""
        out = {"attitude": self.attitude.mode, "attitude_why": self.attitude.why,
               "attitude_chosen_by": "user" if self.attitude.given else "auto"}
        if self.driven:
            out["translational"] = {
                "parameters": list(self.refine), "effects": [e for e in self.effects if e not in self.refine],
                "segments_s": self.segments,
                "channels": list(self.channels or ()),
                "why": ("the translation is fitted on its own: added mass and linear drag per axis "
                        "and the buoyancy refined within bounds from the physics, with a constant body force "
                        "(what the controller holds at rest), the command delay and the thrusters' dead zone"
                        + (" and the sensors' offsets (a DVL reads the velocity where it sits)"
                           if "sensor_offset" in self.refine else "")
                        + f", in every model; {_listed(self.effects, self.refine)} as candidates, over "
                        f"{self.segments:g}-s segments restarted from the measured velocity"),
                "trade_off": SCALE_WORDS}
        return out


#: How the report's words name the candidate effects.
EFFECT_WORDS = {"thruster_delay": "the command delay", "thrust_dead_zone": "the thrusters' dead zone",
                "body_force": "a constant body force", "sensor_offset": "the sensors' offsets",
                **{name: f"the {name.split('.')[-1]}'s quadratic drag" for name in CANDIDATE_PARAMETERS},
                "thruster_lag": "a thruster lag", "reverse_gain": "a weaker reverse thrust",
                "supply_sag": "a supply that sags under the thrusters' load"}


def _listed(effects, refined) -> str:
    words = [EFFECT_WORDS.get(e, e) for e in effects if e not in refined]
    return ", ".join(words[:-1]) + " and " + words[-1] if len(words) > 1 else (words[0] if words else "nothing")


def translational_plan(runs: Sequence[Run], vehicle: Vehicle, attitude: str = "auto",
                       validate: Sequence[Run] = (), model: OdinModel | None = None,
                       channels: Sequence[str] | None = None) -> TranslationalPlan:
    """The ``--attitude`` decision for ``runs`` and, when it drives the translation, the fit it needs.

    Parameters
    ----------
    runs, validate : sequence of Run
        Fitted and left-out runs (both marked alike).
    attitude : {"auto", "measured", "simulated"}
    channels : sequence of str, optional
        The channels the user asked to fit (None: every translational one the runs measure).

    Returns
    -------
    TranslationalPlan
    """
    model = model if model is not None else OdinModel(vehicle)
    choice = choose_attitude(list(runs) + list(validate), vehicle, attitude, model)
    plan = TranslationalPlan(choice, choice.apply(runs), choice.apply(validate))
    if not plan.driven:
        return plan
    measured = [c for c in TRANSLATIONAL_CHANNELS if any(c in run.measured for run in runs)]
    plan.channels = tuple(c for c in (channels or measured) if c not in ANGULAR_CHANNELS)
    refined = [e for e in REFINED_EFFECTS if e in model.effect_names
               and (e != "sensor_offset" or set(OFFSET_CHANNELS) & set(plan.channels))]
    grey = list(grey_box_parameters(plan.channels))
    plan.refine = [name for name in grey if name not in CANDIDATE_PARAMETERS] + refined
    plan.effects = ([name for name in grey if name in CANDIDATE_PARAMETERS]
                    + [e for e in TRANSLATIONAL_EFFECTS if e in model.effect_names])
    plan.segments = TRANSLATIONAL_SEGMENTS_S
    return plan


def correlated_parameters(fit, limit: float = CORRELATION_LIMIT) -> list[dict]:
    """The pairs of fitted parameters the runs cannot tell apart: |correlation| of ``limit`` or more.

    Returns
    -------
    list of dict
        ``{"parameters": [a, b], "correlation": r, "words": "..."}``, strongest first (initial
        poses and per-segment nuisances left out).
    """
    if fit.correlation is None or not fit.fitted_names:
        return []
    names = list(fit.fitted_names)
    correlation = np.asarray(fit.correlation, float)
    keep = [i for i, n in enumerate(names) if ":" not in n and not n.startswith("initial.")]
    pairs = []
    for a_pos, i in enumerate(keep):
        for j in keep[a_pos + 1:]:
            r = float(correlation[i, j])
            if np.isfinite(r) and abs(r) >= limit:
                pairs.append({"parameters": [names[i], names[j]], "correlation": r,
                              "words": f"{names[i]} and {names[j]} trade off (correlation {r:+.2f}): the runs "
                                       f"determine a combination of them, not each one"})
    return sorted(pairs, key=lambda p: -abs(p["correlation"]))


def trade_off_words(pairs: Sequence[dict], most: int = 5) -> list[str]:
    """The verdict's sentences for :func:`correlated_parameters`: the strongest ``most`` pairs, and why."""
    if not pairs:
        return []
    lines = ["Parameters the runs cannot tell apart: " + "; ".join(p["words"] for p in pairs[:most])
             + (f"; and {len(pairs) - most} more pair(s)." if len(pairs) > most else ".")]
    return lines
