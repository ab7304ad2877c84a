"""How each of a model's effects is fitted: its parameters, their resolution, bounds, start and plausible range.

The candidates of a diagnosis are the effects of the vehicle's model: the built-ins
of docs/spec.md section 6 and any user effects (section 11), each with its
:class:`~odin_ocp.model.effects.Parameter` table. :class:`FitSettings` adds what a
fit needs on top of it, shared by the evaluator (:mod:`odin_ocp.validation.fitting.residuals`),
the screens (:mod:`odin_ocp.validation.fitting.screening`) and the fits
(:mod:`odin_ocp.validation.fitting.effect_fitter`):

- the *resolution* of each parameter: the size a departure from neutral must reach
  to matter in practice, and a third of which the runs must fix for the parameter to
  count as identified. For the built-ins it is set from what pool runs show
  (:data:`RESOLUTION`). A user parameter has none the tool could know: it gets 1/200
  of its bounds' span, at most :data:`USER_SCALE_CAP` (times its neutral value, if
  larger), as the scale of its fit steps only; whether the runs determine it and
  whether its departure matters is judged from the runs (:meth:`FitSettings.judged_by_runs`,
  :func:`odin_ocp.validation.fitting.screening.identifiable`), so that the same
  effect with tight or wide bounds is found alike;
- the fit bounds (the effect's own, narrowed for a few built-ins, :data:`FIT_BOUNDS`);
- where a fit starts when the neutral value has a zero gradient (:data:`START`);
- what the physics allows (:meth:`FitSettings.plausible`): wider than any pool run
  shows, narrower than the bounds.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from ...common.errors import OdinError
from ...model.dynamics import OdinModel
from ...model.parameters import GRAVITY, MODEL_PARAMETERS

#: Built-in parameters not fitted unless asked for (a vertical current looks like buoyancy; a CG
#: lower than the file says looks like a larger CB offset; a depth sensor higher or lower than the
#: CG shifts every depth reading by a constant that the measured start takes as well: on the TAUV
#: 2022 runs it ran to its 1 m bound and the left-out depth to a fit % of -3,900).
NOT_FITTED_BY_DEFAULT = ("current.cz", "trim.z", "body_force.fz", "sensor_offset.depth.z")

#: Built-in effects that are no default candidate of a diagnosis: a body force looks like a current
#: or a trim on a vehicle whose rotation is simulated, and a sensor offset matters only for a DVL
#: or a depth sensor away from the CG; they are candidates when named (--effects) and in a fit
#: of the translation (:mod:`~odin_ocp.validation.fitting.translational`). So is the thrust dead
#: zone: on the 2016 BlueROV's rate runs, whose PWM tables hold the ESC's dead band already, a
#: candidate dead zone was kept by one of benchmarks/realdata.py's two folds (in place of the yaw
#: moment) and its left-out runs lost: against the better published set, same day +7.2 -> +2.5,
#: other days -2.2 -> -8.9 points a channel.
#: The supply's sag is a candidate of the translation fit, where it was measured (the TAUV 2022
#: runs); as a candidate of the BlueROV's rate runs it was kept in neither fold of
#: benchmarks/realdata.py, changed the path, and the left-out runs lost (same day +8.1 -> +7.9,
#: other days +3.9 -> +1.9 with 5 of 20 channels below, against 4).
NOT_CANDIDATES_BY_DEFAULT = ("body_force", "sensor_offset", "thrust_dead_zone", "supply_sag")


def default_candidates(effect_names) -> list[str]:
    """The default candidate effects of a diagnosis among ``effect_names`` (a model's)."""
    return [e for e in effect_names if e not in NOT_CANDIDATES_BY_DEFAULT]


#: Resolution of the built-in effects' parameters (per effect; see the module notes).
RESOLUTION: dict[str, float] = {
    "drag": 0.10, "current": 0.005, "thruster_gain": 0.05, "thruster_lag": 0.10,
    "buoyancy": 0.5, "yaw_moment": 0.02, "trim": 0.0002, "reverse_gain": 0.05, "added_mass": 0.10,
    "thruster_delay": 0.10, "inertia": 0.10, "body_force": 0.5, "sensor_offset": 0.01,
    "thruster_position": 0.005, "thrust_scale": 0.02, "thrust_dead_zone": 0.1,
    # 1/kN: 2 % of every thrust (the thrust scale's resolution) at 100 N of thrust in all.
    "supply_sag": 0.2,
}

#: Effects fitted with the fewest parameters that explain the runs (see screening.sparse_subset).
SPARSE_EFFECTS = ("thruster_gain",)

#: Fit bounds of built-in effects that differ from the effect's own: a lag starts at
#: 10 ms (its sensitivity vanishes at zero).
FIT_BOUNDS: dict[str, tuple[float, float]] = {"thruster_lag": (0.01, 3.0)}

#: Where a fit starts when the vehicle has no value yet. The lag starts away from
#: zero: at tau = 0 the delivered thrust does not depend on tau (zero gradient).
START: dict[str, float] = {"thruster_lag.tau": 0.3}

#: Largest step scale of a user parameter, in units of max(1, |neutral|): bounds of
#: +-1e300 must not make a fit's steps (and its Gram matrices) overflow.
USER_SCALE_CAP = 1.0

#: Initial-pose coordinates fitted as nuisance parameters of every run.
NUISANCE_CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
#: The nuisance coordinates whose Jacobian columns come from the forward sensitivities
#: (the position enters as a pure translation).
ATTITUDE_NUISANCE = ("phi", "theta", "psi")
#: How far the fitted initial roll and pitch may move from the mean of the first
#: samples, in standard errors of that mean.
INITIAL_TILT_REACH = 5.0

#: What the physics allows the built-in parameters (absolute; buoyancy and the yaw moment
#: scale with the vehicle, see :meth:`FitSettings.plausible`).
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "drag": (0.4, 3.0), "current": (-0.3, 0.3), "thruster_gain": (0.5, 1.25), "thruster_lag": (0.0, 1.5),
    "reverse_gain": (0.4, 1.1), "added_mass": (0.5, 3.0), "thruster_delay": (0.0, 1.0), "inertia": (0.5, 2.0),
    "sensor_offset": (-1.0, 1.0),
}


#: A vehicle parameter fitted by name (grey box, docs/spec.md section 10): its short name
#: in a fit's ``params`` (``params["drag.linear.roll"]["value"]``).
GREY_SHORT = "value"
#: Resolution of a grey-box parameter, relative to its value in the vehicle file.
GREY_RESOLUTION = 0.05
#: Smallest resolution of a grey-box parameter (SI) by its kind, for a value of zero.
GREY_FLOOR = {"mass": 0.05, "buoyancy_force": 0.5, "added_mass": 0.05, "inertia": 0.005,
              "added_inertia": 0.005, "drag": 0.005, "cb_offset": 0.001}
#: Units of the grey-box parameters by kind (rotational ones in N m s ... when the name ends so).
GREY_UNITS = {"mass": "kg", "buoyancy_force": "N", "added_mass": "kg", "inertia": "kg m^2",
              "added_inertia": "kg m^2", "cb_offset": "m"}
#: The vehicle's angular parameters (``diagnose --grey-box``): what the 2016 BlueROV thesis
#: identified (docs/validation.md, "Real runs").
ANGULAR_PARAMETERS = ("cb_offset.z", *(f"drag.linear.{d}" for d in ("roll", "pitch", "yaw")),
                      *(f"drag.quadratic.{d}" for d in ("roll", "pitch", "yaw")),
                      *(f"inertia.{d}" for d in ("roll", "pitch", "yaw")))
#: The vehicle's heave parameters: what a depth record depends on besides the thrust and the
#: net buoyancy (the ``buoyancy`` effect, which changes from day to day).
HEAVE_PARAMETERS = ("drag.linear.heave", "drag.quadratic.heave", "added_mass.heave")
#: ``--grey-box``: every vehicle parameter the rotational equations depend on that the runs
#: can tell apart: the angular ones, and the added masses (their Munk moments turn the
#: vehicle; a file's added masses are often an assumption). Left out: added inertia (only
#: the total with the inertia enters), mass and buoyancy (only their product with the CB
#: offset).
GREY_BOX = ANGULAR_PARAMETERS + tuple(f"added_mass.{d}" for d in ("surge", "sway", "heave"))


#: The vehicle's translational parameters: what the translational equations depend on that the
#: runs can tell apart from a commanded wrench. Left out: the mass (only the total with the added
#: mass enters, and the weight only less the buoyancy).
TRANSLATIONAL_PARAMETERS = (*(f"added_mass.{d}" for d in ("surge", "sway", "heave")),
                            *(f"drag.linear.{d}" for d in ("surge", "sway", "heave")),
                            *(f"drag.quadratic.{d}" for d in ("surge", "sway", "heave")), "buoyancy_force")
#: Physical ceilings of the translational parameters, from the vehicle's displaced volume V
#: (``buoyancy_force / (rho g)``; :func:`translational_bounds`). Quadratic drag 1/2 rho C_d A is at
#: most that of a flat plate (C_d = 2) of six times the face of a cube of volume V
#: (C_d A <= DRAG_AREA V^(2/3); an open frame's outline is several times its displaced volume):
#: the published BlueROV2 Heavy's sway drag reaches 64 % of it, ODIN's 2.4 %.
DRAG_AREA = 12.0
#: The linear drag stands for the quadratic one at pool speeds, below this (m/s): its ceiling is
#: the quadratic ceiling times it.
REFERENCE_SPEED = 1.0
#: The added mass of any axis is at most this many times the displaced water's mass. A sphere has
#: 0.5, a cylinder broadside 1, the published BlueROV2 Heavy's heave 1.4; but a fit from commanded
#: forces finds the added mass per newton commanded, and a vehicle whose thrusters deliver 40 % of
#: the command looks 2.5 times heavier (TAUV 2022's surge, sway and heave all end at 3).
ADDED_MASS_CEILING = 10.0
#: The buoyancy within this share of the weight (a vehicle that floats 25 % light or heavy is
#: not trimmed for a pool).
BUOYANCY_REACH = 0.25
WATER_DENSITY = 1000.0
#: Resolution of a translational parameter, at least this share of its ceiling (a file value
#: of 0, the quadratic drag of a vehicle that was given none, has no 5 % of its own).
CEILING_RESOLUTION = 0.005


def translational_bounds(name: str, values) -> tuple[float, float] | None:
    """Physical bounds of a translational vehicle parameter (None for any other name).

    ``values``: the vehicle's parameter values. Drag and added mass from 0 to the ceilings above
    (never below 1.5 times the file's own value), the buoyancy within :data:`BUOYANCY_REACH` of
    the weight.
    """
    if name not in TRANSLATIONAL_PARAMETERS:
        return None
    weight = float(values["mass"]) * GRAVITY
    if name == "buoyancy_force":
        return ((1 - BUOYANCY_REACH) * weight, (1 + BUOYANCY_REACH) * weight)
    volume = float(values["buoyancy_force"]) / (WATER_DENSITY * GRAVITY)
    if name.startswith("added_mass."):
        ceiling = ADDED_MASS_CEILING * WATER_DENSITY * volume
    else:
        ceiling = 0.5 * WATER_DENSITY * DRAG_AREA * volume ** (2 / 3)
        if name.startswith("drag.linear."):
            ceiling *= REFERENCE_SPEED
    return (0.0, max(ceiling, 1.5 * float(values[name])))


def grey_box_parameters(channels) -> tuple[str, ...]:
    """The vehicle parameters ``--grey-box`` refines for runs compared on ``channels``.

    Those the compared channels depend on: the angular ones (:data:`GREY_BOX`) for a rate or
    an angle, the translational ones (:data:`TRANSLATIONAL_PARAMETERS`) for a body velocity or
    a horizontal position, or a depth without any angular channel; both for both (a depth beside
    the rotation says too little of the translation to refine it).
    """
    channels = set(channels)
    angular = channels & {"phi", "theta", "psi", "p", "q", "r"}
    names: tuple[str, ...] = ()
    if angular:
        names += GREY_BOX
    if channels & {"x", "y", "u", "v", "w"} or ("z" in channels and not angular):
        names += tuple(n for n in TRANSLATIONAL_PARAMETERS if n not in names)
    return names


def mounted_pairs(model) -> tuple[str, ...]:
    """``thruster_position`` parameters fitted by default: the heights of horizontal thrusters that
    push along the same axis as another (a surge pair on one frame), not those of a lone one.

    A pair's height shows in every run that drives its axis (a pitch rate that follows the surge
    force, on every day of the 2016 BlueROV); a lone thruster's moment trades off with the damping
    and inertia of the axis it turns (the BlueROV's sway thruster, also used to roll, fits a height
    that one afternoon's roll runs need and the next afternoon's do not), so it is fitted only
    when named (``EffectFitter.fit(..., parameters={"thruster_position": ["z6"]})``).
    """
    directions = np.asarray(model.allocation, float)[:3, :]
    norms = np.linalg.norm(directions, axis=0)
    unit = directions / np.where(norms > 0, norms, 1.0)
    names = []
    for i in range(unit.shape[1]):
        horizontal = norms[i] > 0 and abs(unit[2, i]) < 0.5
        paired = any(j != i and abs(float(unit[:, i] @ unit[:, j])) > 0.99 for j in range(unit.shape[1]))
        if horizontal and paired:
            names.append(f"thruster_position.z{i + 1}")
    return tuple(names)


def is_grey(name: str) -> bool:
    """Whether ``name`` is one of the vehicle's own parameters (docs/spec.md section 10)."""
    return name in MODEL_PARAMETERS


def nuisance_resolution(name: str) -> float:
    """Resolution of an initial-pose coordinate: 1 cm, 0.2 deg."""
    return 0.01 if name[-1] in "xyz" else math.radians(0.2)


class FitSettings:
    """The fitting settings of every effect of one model (see the module notes).

    Parameters
    ----------
    model : OdinModel
        The vehicle's model: its effects are the candidates.
    vehicle : Vehicle, optional
        The vehicle the plausible ranges scale with (default: the model's).
    """

    def __init__(self, model: OdinModel, vehicle=None):
        self.model = model
        self.vehicle = vehicle if vehicle is not None else model.vehicle
        self._effect_of = {name: effect.name for effect in model.effects for name in effect.full_names}
        self._short = {name: short for effect in model.effects
                       for short, name in zip(effect.parameters, effect.full_names)}
        self._builtin = {e.name for e in model.effects if type(e).__module__ == "odin_ocp.model.effects"}

    @property
    def effects(self) -> tuple[str, ...]:
        """Every effect of the model, built-ins first (the default candidates)."""
        return self.model.effect_names

    def check(self, effects: Iterable[str]) -> list[str]:
        """Validate effect names and return them as a list (order kept, duplicates dropped)."""
        out: list[str] = []
        for effect in effects:
            if effect not in self.effects and not is_grey(effect):
                raise OdinError(f"unknown effect '{effect}' (known: {', '.join(self.effects)}; or a vehicle "
                                f"parameter of docs/spec.md section 10: {', '.join(MODEL_PARAMETERS)})")
            if effect not in out:
                out.append(effect)
        return out

    def effect_of(self, name: str) -> str:
        """Effect of a full parameter name (``added_mass.factor.surge`` -> ``added_mass``).

        A vehicle parameter fitted by name is its own (pseudo-)effect.
        """
        if is_grey(name):
            return name
        return self._effect_of.get(name, name.split(".", 1)[0])

    def short(self, name: str) -> str:
        """Short name of a full parameter name (``added_mass.factor.surge`` -> ``surge``)."""
        if is_grey(name):
            return GREY_SHORT
        return self._short[name]

    def full_name(self, effect: str, short: str) -> str:
        if is_grey(effect):
            return effect
        return self.model.parameter_name(effect, short)

    def fit_parameters(self, effect: str) -> tuple[str, ...]:
        """Full names an effect fits by default (a vehicle parameter: itself)."""
        if is_grey(effect):
            return (effect,)
        if effect == "thruster_position":
            return mounted_pairs(self.model)
        return tuple(n for n in self.model.effect_parameter_names(effect) if n not in NOT_FITTED_BY_DEFAULT)

    def neutral(self, name: str) -> float:
        """Neutral value: an effect's, or a vehicle parameter's value in the vehicle file."""
        if is_grey(name):
            return float(self.vehicle.values[name])
        return self.model.neutral(name)

    def unit(self, name: str) -> str:
        if is_grey(name):
            kind = name.split(".")[0]
            if kind == "drag":
                rotational = name.split(".")[-1] in ("roll", "pitch", "yaw")
                if name.split(".")[1] == "linear":
                    return "N m s" if rotational else "N s/m"
                return "N m s^2" if rotational else "N s^2/m^2"
            return GREY_UNITS.get(kind, "")
        return self.model.parameter_info(name)[2].unit

    def resolution(self, name: str) -> float:
        """Resolution of a parameter (see the module notes); initial poses: 1 cm / 0.2 deg."""
        if name.startswith("initial."):
            return nuisance_resolution(name)
        if is_grey(name):
            resolution = max(GREY_RESOLUTION * abs(self.neutral(name)), GREY_FLOOR[name.split(".")[0]])
            physical = translational_bounds(name, self.vehicle.values)
            if name == "buoyancy_force":
                return RESOLUTION["buoyancy"]  # what matters is the net force, a few newtons
            if physical is not None:
                resolution = max(resolution, CEILING_RESOLUTION * physical[1])
            return resolution
        effect = self.effect_of(name)
        if effect in self._builtin and effect in RESOLUTION:
            return RESOLUTION[effect]
        parameter = self.model.parameter_info(name)[2]
        given = getattr(parameter, "resolution", None)
        if given:
            return float(given)
        cap = USER_SCALE_CAP * max(1.0, abs(float(parameter.neutral)))
        return min((float(parameter.upper) - float(parameter.lower)) / 200.0, cap)

    def judged_by_runs(self, name: str) -> bool:
        """Whether a parameter has no resolution of its own (a user parameter without one).

        Its resolution (:meth:`resolution`) is then only a step scale made from its
        bounds: it is identified when the runs fix it to a third of its own estimated
        departure from neutral (or of that scale), and a departure of any size may matter.
        """
        if name.startswith("initial.") or is_grey(name) or self.effect_of(name) in self._builtin:
            return False
        return not getattr(self.model.parameter_info(name)[2], "resolution", None)

    def bounds(self, name: str) -> tuple[float, float]:
        """Fit bounds; a translational vehicle parameter's from the physics
        (:func:`translational_bounds`), another's a tenth to ten times its value (drag down
        to 0, the CB offset on either side of the CG)."""
        if is_grey(name):
            physical = translational_bounds(name, self.vehicle.values)
            if physical is not None:
                return physical
            value = self.neutral(name)
            floor = 100 * GREY_FLOOR[name.split(".")[0]]
            if name == "cb_offset.z":
                reach = max(10 * abs(value), floor)
                return (-reach, reach)
            high = max(10 * value, floor)
            return (0.0 if name.startswith(("drag.", "added_")) else value / 10, high)
        effect = self.effect_of(name)
        if effect in self._builtin and effect in FIT_BOUNDS:
            return FIT_BOUNDS[effect]
        return self.model.bounds(name)

    def sparse(self, effect: str) -> bool:
        return effect in SPARSE_EFFECTS and effect in self._builtin

    def plausible(self, effect: str) -> tuple[float, float]:
        """What the physics allows every parameter of ``effect`` (the bounds for a user effect).

        Buoyancy and a body force: a tenth of the vehicle's weight; yaw moment: a quarter of what its
        thrusters make at full forward thrust; trim: an offset that would heel the
        vehicle by at most 30 deg at rest.
        """
        if is_grey(effect):
            return self.bounds(effect)
        if effect not in self._builtin:
            return (-math.inf, math.inf)
        vehicle = self.vehicle
        if effect in ("buoyancy", "body_force"):
            weight = float(vehicle.values["mass"]) * GRAVITY
            return (-0.1 * weight, 0.1 * weight)
        if effect == "yaw_moment":
            authority = float(np.abs(np.asarray(self.model.allocation, float)[5])
                              @ np.asarray(vehicle.thrust_forward, float))
            return (-0.25 * authority, 0.25 * authority)
        if effect == "trim":
            # tan(angle) = offset m g / (rho g V |z_B|) at rest.
            restoring = float(vehicle.values["buoyancy_force"]) * abs(float(vehicle.values["cb_offset.z"]))
            offset = restoring * math.tan(math.radians(30)) / (float(vehicle.values["mass"]) * GRAVITY)
            return (-offset, offset)
        return PLAUSIBLE.get(effect, (-math.inf, math.inf))

    def implausibility(self, effect: str, params: dict[str, float]) -> list[str]:
        """Why a fitted effect is not physics, in words (empty when it is plausible).

        A parameter at its fit bound (the optimum lies beyond what the fit allows;
        a bound at the neutral value excepted: a lag fitted to nothing ends there), or
        outside the range the physics allows (:meth:`plausible`).
        """
        flags = []
        low, high = self.plausible(effect)
        for short, value in params.items():
            name = self.full_name(effect, short)
            lower, upper = self.bounds(name)
            span, neutral, resolution = upper - lower, self.neutral(name), self.resolution(name)
            if (value <= lower + 1e-3 * span and abs(lower - neutral) > resolution
                    or value >= upper - 1e-3 * span and abs(upper - neutral) > resolution):
                flags.append(f"{name} = {value:.4g}, at its bound [{lower:g}, {upper:g}]")
            elif not low <= value <= high:
                flags.append(f"{name} = {value:.4g}, outside what the physics allows [{low:.3g}, {high:.3g}]")
        return flags
