"""Effects: the physics a model may be missing (docs/spec.md sections 6 and 11).

An effect is a subclass of :class:`Effect` with a ``name``, a table of named
:class:`Parameter` s (each with the neutral value that leaves the model as it is,
bounds and a unit) and up to three hooks, CasADi expressions of the state and of
the effect's own parameters:

- ``wrench(x, thrust, p)``: the body wrench ``(F1, F2, F3, tau1, tau2, tau3)`` it adds;
- ``thrust(command, p)``: the delivered thrusts from the commanded ones;
- ``coefficients(c, p)``: changes to the vehicle's coefficients (:class:`Coefficients`:
  masses, drag, centres of gravity and buoyancy, the water's velocity), for effects
  that change the vehicle rather than push it.

The built-in effects below are written with this same API. Two of them,
``thruster_lag`` and ``thruster_delay``, act on the command *history*, which no
instantaneous hook can express: they are effects for their parameters (names,
bounds, vehicle files, fits) and the simulators apply them
(:meth:`odin_ocp.model.dynamics.OdinModel.lag_time_constant`,
:meth:`~odin_ocp.model.dynamics.OdinModel.transport_delay`). A third, ``sensor_offset``,
moves no water: it says where the depth sensor and the DVL sit, and so changes what the
measured channels are compared with (:mod:`odin_ocp.validation.comparison.readings`), not
the motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

#: Degrees of freedom in docs/spec.md order (surge, sway, heave, roll, pitch, yaw).
DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
TRANSLATION = DOFS[:3]
ROTATION = DOFS[3:]


@dataclass(frozen=True)
class Parameter:
    """One effect parameter.

    Attributes
    ----------
    neutral : float
        The value that leaves the model unchanged.
    lower, upper : float
        Bounds: fits stay within them. Required (a user effect without them is an error).
    unit : str
        Unit shown in reports (``"1"`` for a factor).
    plausible : (float, float), optional
        Values a real vehicle may have, wider than the fit bounds: a value given in a
        vehicle file or with ``--effect`` outside it is taken but warned about (a delay
        of 100 s, a drag factor of 1e9 are a unit or typing mistake, not physics).
        None: no such range (user effects).
    """

    neutral: float
    lower: float | None = None
    upper: float | None = None
    unit: str = ""
    plausible: tuple[float, float] | None = None

    def implausible(self, value: float) -> bool:
        """Whether ``value`` lies outside :attr:`plausible` (False when there is no range)."""
        return self.plausible is not None and not self.plausible[0] <= value <= self.plausible[1]

    @property
    def bounded(self) -> bool:
        """Whether both bounds are finite numbers with lower < upper around the neutral value."""
        try:
            lower, upper, neutral = float(self.lower), float(self.upper), float(self.neutral)
        except (TypeError, ValueError):
            return False
        return all(map(math.isfinite, (lower, upper, neutral))) and lower < upper and lower <= neutral <= upper


def rotation(phi, theta, psi):
    """Body-to-earth rotation R(phi, theta, psi), ZYX Euler angles (Fossen; docs/spec.md section 1)."""
    cph, sph = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    cps, sps = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth),
        ca.horzcat(sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph),
        ca.horzcat(-sth, cth * sph, cth * cph),
    )


class Coefficients:
    """The vehicle's coefficients as CasADi expressions, which ``Effect.coefficients`` may change.

    Attributes
    ----------
    mass : scalar
        Rigid-body mass m, kg.
    added_mass : (3,)
        M_uf, M_vf, M_wf, kg.
    inertia : (3,)
        I + J_f per rotation axis (rigid plus added), kg m^2.
    drag_linear, drag_quadratic : (6,)
        D1 and D2 per degree of freedom (surge .. yaw).
    buoyancy_force : scalar
        rho g V, N.
    cb : (3,)
        Centre of buoyancy from the body origin, m.
    cg : (3,)
        Point where the weight acts, from the body origin, m (0: at the origin).
    water_velocity : (3,)
        Velocity of the water in the earth frame, m/s.
    """

    #: Every coefficient there is; no other attribute may be set (a misspelt
    #: ``c.drag_lineer = ...`` would otherwise change nothing without a word).
    FIELDS: ClassVar[tuple[str, ...]] = ("mass", "added_mass", "inertia", "drag_linear", "drag_quadratic",
                                         "buoyancy_force", "cb", "cg", "water_velocity")
    __slots__ = FIELDS

    def __init__(self, **terms: Any):
        for name, value in terms.items():
            setattr(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        if name not in self.FIELDS:
            raise UnknownCoefficientError(name, "sets")
        object.__setattr__(self, name, value)

    def __getattr__(self, name: str):
        # Only called when the normal lookup fails: an unknown name, or a field not yet set.
        if name in type(self).FIELDS or name.startswith("__"):
            raise AttributeError(name)
        raise UnknownCoefficientError(name, "reads")


class UnknownCoefficientError(AttributeError):
    """An effect's ``coefficients`` hook set or read an attribute :class:`Coefficients` does not have."""

    def __init__(self, name: str, action: str):
        super().__init__(f"{action} c.{name}, which is not a coefficient (the coefficients are "
                         f"{', '.join(Coefficients.FIELDS)})")
        self.attribute, self.action = name, action


def vehicle_coefficients(p, index, effects=(), views=None) -> Coefficients:
    """The vehicle's :class:`Coefficients` from the parameter vector ``p``, ``effects`` applied.

    ``index`` maps docs/spec.md section 10 names (and the effects' full names) to positions
    in ``p``; ``views`` holds each effect's parameter dict (see ``effect_views``).
    """
    def entry(name):
        return p[index[name]]

    c = Coefficients(
        mass=entry("mass"),
        added_mass=ca.vertcat(*[entry(f"added_mass.{d}") for d in TRANSLATION]),
        inertia=ca.vertcat(*[entry(f"inertia.{d}") + entry(f"added_inertia.{d}") for d in ROTATION]),
        drag_linear=ca.vertcat(*[entry(f"drag.linear.{d}") for d in DOFS]),
        drag_quadratic=ca.vertcat(*[entry(f"drag.quadratic.{d}") for d in DOFS]),
        buoyancy_force=entry("buoyancy_force"),
        cb=ca.vertcat(0, 0, entry("cb_offset.z")),
        cg=ca.vertcat(0, 0, 0),
        water_velocity=ca.vertcat(0, 0, 0),
    )
    for effect in effects:
        if effect.has_hook("coefficients"):
            effect.coefficients(c, views[effect.name])
    return c


def effect_views(effects, p, index) -> dict[str, dict]:
    """Each effect's parameters as the dict its hooks receive: short name -> entry of ``p``."""
    return {e.name: {q: p[index[e.full_name(q)]] for q in e.parameters} for e in effects}


class Effect:
    """Base class of every effect, built-in or a user's (docs/spec.md section 11).

    Subclasses set ``name`` and ``parameters`` and define at least one of
    :meth:`wrench`, :meth:`thrust` or :meth:`coefficients`. ``p`` in every hook is
    a dict of the effect's parameters (CasADi symbols) by their short name.
    """

    #: Effect name in reports, vehicle files and ``--effect NAME``.
    name: ClassVar[str] = ""
    #: Parameter name -> :class:`Parameter`.
    parameters: ClassVar[dict[str, Parameter]] = {}
    #: Prefix of the full parameter names (``name.param``); the built-in ``added_mass``
    #: differs, since docs/spec.md section 10 already names the vehicle's added masses so.
    prefix: ClassVar[str | None] = None

    def wrench(self, x, thrust, p):
        """Body wrench (6) the effect adds, or None for none."""
        return None

    def thrust(self, command, p):
        """Delivered thrusts from the commanded ones (one per thruster)."""
        return command

    def coefficients(self, c: Coefficients, p) -> None:
        """Change the vehicle's :class:`Coefficients` in place (default: none)."""
        return None

    # ------------------------------------------------------------------ naming
    def full_name(self, param: str) -> str:
        """The parameter's name in the model's vector and in sensitivity reports."""
        return f"{self.prefix or self.name}.{param}"

    @property
    def full_names(self) -> tuple[str, ...]:
        """The parameters' full names (``effect.parameter``)."""
        return tuple(self.full_name(q) for q in self.parameters)

    def has_hook(self, hook: str) -> bool:
        """Whether this effect defines ``hook`` (``"wrench"``, ``"thrust"`` or ``"coefficients"``)."""
        return getattr(type(self), hook) is not getattr(Effect, hook)

    def __repr__(self) -> str:
        return f"<effect {self.name} ({', '.join(self.parameters)})>"


# ---------------------------------------------------------------------- built-ins
def _vector(p, names):
    return ca.vertcat(*[p[n] for n in names])


class Drag(Effect):
    """Factor on both drag coefficients (linear and quadratic) of each degree of freedom."""

    name = "drag"
    parameters = {d: Parameter(1.0, 0.2, 5.0, "1", plausible=(0.05, 20.0)) for d in DOFS}

    def coefficients(self, c, p):
        factor = _vector(p, DOFS)
        c.drag_linear = c.drag_linear * factor
        c.drag_quadratic = c.drag_quadratic * factor


class Current(Effect):
    """Constant water velocity in the earth frame: drag and added mass see the
    velocity through the water, the kinematics the velocity over ground."""

    name = "current"
    parameters = {a: Parameter(0.0, -0.5, 0.5, "m/s", plausible=(-2.0, 2.0)) for a in ("cx", "cy", "cz")}

    def coefficients(self, c, p):
        c.water_velocity = c.water_velocity + _vector(p, ("cx", "cy", "cz"))


class ThrusterGain(Effect):
    """Delivered / commanded thrust of each thruster."""

    name = "thruster_gain"

    def __init__(self, n_thrusters: int = 8):
        # 0 is a dead thruster: plausible.
        self.parameters = {f"g{i}": Parameter(1.0, 0.3, 1.7, "1", plausible=(0.0, 3.0))
                           for i in range(1, n_thrusters + 1)}

    def thrust(self, command, p):
        return command * _vector(p, list(self.parameters))


class ThrusterPosition(Effect):
    """How much lower each thruster sits than the vehicle file's allocation says, m (z down).

    A thruster pushing along d from the point r + (0, 0, z) adds the moment
    (0, 0, z) x (d f) = z f (-d_y, d_x, 0): a surge pair mounted below the centre of gravity
    pitches the vehicle nose up as it pushes forward (the 2016 BlueROV's pitch rate follows
    its surge force). A vertical thruster's height changes nothing: the runs never determine
    it. Applied with the allocation (:func:`odin_ocp.model.dynamics.body_accelerations`).
    """

    name = "thruster_position"

    def __init__(self, n_thrusters: int = 8):
        self.parameters = {f"z{i}": Parameter(0.0, -0.3, 0.3, "m", plausible=(-1.0, 1.0))
                           for i in range(1, n_thrusters + 1)}


class ThrusterLag(Effect):
    """First-order lag of every thruster (time constant ``tau``); applied by the simulators.

    At t = 0 each thruster already delivers its first command (a run starts in equilibrium).
    """

    name = "thruster_lag"
    parameters = {"tau": Parameter(0.0, 0.0, 3.0, "s", plausible=(0.0, 10.0))}


class Buoyancy(Effect):
    """Extra net upward force (earth frame), N."""

    name = "buoyancy"
    parameters = {"delta": Parameter(0.0, -40.0, 40.0, "N", plausible=(-200.0, 200.0))}

    def wrench(self, x, thrust, p):
        up = rotation(x[3], x[4], x[5]).T @ ca.vertcat(0, 0, -p["delta"])
        return ca.vertcat(up, 0, 0, 0)


class YawMoment(Effect):
    """Constant body-frame yaw moment (a tether, an asymmetry), N m."""

    name = "yaw_moment"
    parameters = {"n": Parameter(0.0, -3.0, 3.0, "N m", plausible=(-20.0, 20.0))}

    def wrench(self, x, thrust, p):
        return ca.vertcat(0, 0, 0, 0, 0, p["n"])


class Trim(Effect):
    """Offset of the centre of gravity: the weight m g acting at r_G = (x, y, z) adds the
    body moment r_G x R^T (m g k).

    ODIN's restoring moment is only rho g V |z_B| = 12.5 N m per unit sine of the
    angle, and m g = 1241 N: at rest tan(theta) = -x m g / (rho g V |z_B|), so 1 mm of
    offset trims it by 5.7 deg and 1 cm by 45 deg. ``z`` (optional, not fitted unless
    asked): the CG lies z lower than the vehicle file says (positive z stiffens roll and
    pitch, as a larger CB offset would).
    """

    name = "trim"
    parameters = {a: Parameter(0.0, -0.01, 0.01, "m", plausible=(-0.05, 0.05)) for a in ("x", "y", "z")}

    def coefficients(self, c, p):
        c.cg = c.cg + ca.vertcat(p["x"], p["y"], p["z"])


class ReverseGain(Effect):
    """Every thruster delivers ``r`` times its thrust when that thrust is negative.

    Exact and continuous, ``t + (r - 1) min(t, 0)``; its slope in ``t`` jumps from
    r to 1 at zero thrust (a kink, no jump), which CVODES and the fixed-step
    integrators take as they are, and which does not move with ``r`` (derivatives
    in ``r`` are smooth). At r = 1 it is the identity.
    """

    name = "reverse_gain"
    parameters = {"r": Parameter(1.0, 0.2, 1.5, "1", plausible=(0.0, 2.0))}  # 0: no reverse thrust

    def thrust(self, command, p):
        return command + (p["r"] - 1) * ca.fmin(command, 0)


class ThrustScale(Effect):
    """Every thruster delivers ``k`` times its thrust (1 = nominal).

    What a supply voltage does to a thruster's whole curve: one factor for all, which
    changes from day to day with the battery (fitted per run, docs/spec.md section 6),
    where ``thruster_gain`` tells the thrusters apart.
    """

    name = "thrust_scale"
    parameters = {"k": Parameter(1.0, 0.5, 1.5, "1", plausible=(0.2, 3.0))}

    def thrust(self, command, p):
        return command * p["k"]


class ThrustDeadZone(Effect):
    """Every thruster delivers nothing while its thrust is within ``d`` newtons of zero, and ``d``
    less than it beyond: ``t - clip(t, -d, d)`` (0 = nominal).

    What an ESC's dead band round neutral does when the thrust-to-command map above it does not
    know of it: small commands do nothing, larger ones deliver a shifted curve. On the TAUV 2022
    runs a controller ramped its sway command by 8 N over 50 s with the vehicle at rest, which no
    drag, mass or constant force explains. Continuous in ``t`` (kinks at +-d, which the
    fixed-step integrators take as they are) with derivative -sign(t) in ``d`` outside the band,
    so a fit moves it from 0.
    """

    name = "thrust_dead_zone"
    parameters = {"d": Parameter(0.0, 0.0, 10.0, "N", plausible=(0.0, 20.0))}

    def thrust(self, command, p):
        return command - ca.fmax(ca.fmin(command, p["d"]), -p["d"])


class SupplySag(Effect):
    """Every thruster delivers ``s`` times its thrust, ``s = 1 / (1 + c S / 1000)`` with ``S`` the
    sum over the thrusters of the delivered thrusts' magnitudes, N (c in 1/kN; 0 = nominal).

    What a battery or a tethered supply does under load: its voltage falls with the current all
    thrusters draw together, and each thruster's thrust at a fixed command falls with the voltage.
    The load is the delivered thrust's, so ``s`` solves ``s (1 + b s) = 1`` with
    ``b = c sum|t| / 1000`` of the thrust ``t`` before the sag: ``s = 2 / (1 + sqrt(1 + 4 b))``.
    The delivered thrust grows with the command, ever more slowly, and a design's commands invert
    it in closed form, ``D (1 + c sum|D| / 1000)``. Its slope in ``c`` at 0 is ``-t sum|t| / 1000``,
    so a fit moves it from 0; a kink at zero thrust (``|t|``), as the reverse gain's. (The load
    as the delivered thrusts' ``|D|^1.5``, nearer a propeller's current, needs an iterative
    ``s``, whose sensitivities made every vehicle's compiled simulation three times larger.)
    """

    name = "supply_sag"
    parameters = {"c": Parameter(0.0, 0.0, 10.0, "1/kN", plausible=(0.0, 20.0))}

    def thrust(self, command, p):
        b = p["c"] * ca.sum1(ca.fabs(command)) / 1000
        return command * (2 / (1 + ca.sqrt(1 + 4 * b)))


class AddedMass(Effect):
    """Factor on the added mass M_f of each translation axis (1 = nominal)."""

    name = "added_mass"
    prefix = "added_mass.factor"
    parameters = {d: Parameter(1.0, 0.1, 5.0, "1", plausible=(0.05, 20.0)) for d in TRANSLATION}

    def coefficients(self, c, p):
        c.added_mass = c.added_mass * _vector(p, TRANSLATION)


class ThrusterDelay(Effect):
    """Pure transport delay between command and thrust, s; applied by the simulators.

    Before t = d each thruster delivers its first command (a run starts in equilibrium).
    """

    name = "thruster_delay"
    parameters = {"d": Parameter(0.0, 0.0, 2.0, "s", plausible=(0.0, 5.0))}


class Inertia(Effect):
    """Factor on the total moment of inertia (rigid body + added) about each rotation axis (1 = nominal)."""

    name = "inertia"
    prefix = "inertia.factor"
    parameters = {d: Parameter(1.0, 0.2, 5.0, "1", plausible=(0.05, 20.0)) for d in ROTATION}

    def coefficients(self, c, p):
        c.inertia = c.inertia * _vector(p, ROTATION)


class BodyForce(Effect):
    """Constant body-frame force (a tether, a mis-trimmed float), N."""

    name = "body_force"
    parameters = {a: Parameter(0.0, -30.0, 30.0, "N", plausible=(-200.0, 200.0)) for a in ("fx", "fy", "fz")}

    def wrench(self, x, thrust, p):
        return ca.vertcat(p["fx"], p["fy"], p["fz"], 0, 0, 0)


#: The sensors whose position :class:`SensorOffset` gives, and the channels each one reads.
OFFSET_SENSORS = {"depth": ("z",), "dvl": ("u", "v", "w")}


class SensorOffset(Effect):
    """Where a sensor sits in the body frame, m (0: at the centre of gravity).

    A depth sensor at r_s reads the depth of that point, ``z + (R r_s)_z``; a DVL at r_s
    reads the velocity of that point, ``nu + Omega x r_s``. It changes what the measured
    channels are compared with, not the motion: no hook, the comparison of measured
    channels applies it (:mod:`odin_ocp.validation.comparison.readings`).
    """

    name = "sensor_offset"
    parameters = {f"{sensor}.{a}": Parameter(0.0, -1.0, 1.0, "m", plausible=(-3.0, 3.0))
                  for sensor in OFFSET_SENSORS for a in "xyz"}


#: The built-in effects in their docs/spec.md section 6 order (the order of the
#: parameter vector; the thrust maps apply in it: gain, then reverse gain, then the scale,
#: the dead zone and the supply's sag).
BUILTIN_EFFECT_TYPES: tuple[type[Effect], ...] = (
    Drag, Current, ThrusterGain, ThrusterLag, Buoyancy, YawMoment,
    Trim, ReverseGain, AddedMass, ThrusterDelay, Inertia, BodyForce, SensorOffset, ThrusterPosition,
    ThrustScale, ThrustDeadZone, SupplySag,
)
#: The built-ins with one parameter per thruster (built for the vehicle's thruster count).
PER_THRUSTER_TYPES: tuple[type[Effect], ...] = (ThrusterGain, ThrusterPosition)
BUILTIN_NAMES: tuple[str, ...] = tuple(t.name for t in BUILTIN_EFFECT_TYPES)


def builtin_effects(n_thrusters: int = 8) -> tuple[Effect, ...]:
    """One instance of every built-in effect for a vehicle with ``n_thrusters``."""
    return tuple(t(n_thrusters) if t in PER_THRUSTER_TYPES else t() for t in BUILTIN_EFFECT_TYPES)


def effect_set(user_types=(), n_thrusters: int = 8) -> tuple[Effect, ...]:
    """The built-in effects followed by one instance of each user effect class."""
    return builtin_effects(n_thrusters) + tuple(t() for t in user_types)


def parameter_table(effects) -> dict[str, tuple[Effect, str, Parameter]]:
    """Full parameter name -> (effect, short name, Parameter), in vector order."""
    table = {}
    for effect in effects:
        for short, parameter in effect.parameters.items():
            table[effect.full_name(short)] = (effect, short, parameter)
    return table


__all__ = ["Effect", "Parameter", "Coefficients", "UnknownCoefficientError", "rotation", "vehicle_coefficients", "effect_views",
           "DOFS", "TRANSLATION", "ROTATION", "builtin_effects", "effect_set",
           "parameter_table", "BUILTIN_EFFECT_TYPES", "BUILTIN_NAMES", "OFFSET_SENSORS"]
