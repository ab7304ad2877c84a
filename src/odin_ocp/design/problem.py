"""Optimal-control problem files (``kind: problem``): parsing and validation.

A problem file states what to move where, with which controls, under which bounds,
and how to transcribe it. Angles in the file are in degrees (rates in deg/s);
inside the code everything is SI and radians. Every field is validated and an
error names the file and the field in one line.

Example (``problems/surge_pure_4m.yaml``)::

    kind: problem
    name: surge_pure_4m
    description: pure surge 4 m, |F1| <= 15 N, rest to rest
    final: {x: 4}                       # every other component: 0 (rest to rest)
    pure: surge                         # every other degree of freedom held at zero
    controls: {type: wrench, box: {F1: [-15, 15]}}
    transcription: {intervals: 100, substeps: 1}

Fields (all but ``kind`` optional):

``name``, ``description``
    Strings; ``name`` defaults to the file's stem.
``vehicle``
    Vehicle file, relative to the problem file; default: the shipped ODIN.
``voltage``
    Battery supply voltage, V: the thrusters' limits become what their command tables give
    at it (at most the vehicle file's; :meth:`odin_ocp.model.vehicle.Vehicle.at_voltage`),
    and the schedule records it, so that ``export`` writes its PWM at that voltage.
    ``solve --voltage V`` overrides it.
``initial``, ``final``
    State name (``x y z phi theta psi u v w p q r``) -> value or ``free``.
    Components left out are 0 (rest at the origin by default); ``final``
    components left out are 0 as well, so a problem is rest to rest unless it says otherwise.
``controls``
    ``type: thrusters`` (the vehicle's n thrusters; optional ``forward``/``reverse`` limits,
    a number or n numbers, within the vehicle's) or ``type: wrench`` with a ``box``
    mapping ``F1 .. tau3`` to ``[low, high]``. Wrench components outside the box are
    held at their hold value (F3 = the net buoyancy, others 0).
``attitude_bounds``
    ``{phi: deg, theta: deg}``: |phi|, |theta| at most these (default 80 deg; a value
    may be written ``"1.2 rad"``).
``pure``
    ``surge | sway | heave | roll | pitch | yaw``: every other degree of freedom held
    at its initial value by the other controls.
``objective``
    ``time`` (default) or ``energy`` (needs ``duration``, s).
``transcription``
    ``{intervals: N, substeps: M}`` (default 100 and 1): RK4 steps per interval.
``tolerance``
    Largest accepted re-simulation miss: ``{position: m, attitude: deg, velocity: m/s}``
    (default 0.01, 0.5, 0.01).
``schedule``
    Switching-time stage: ``{max_arcs: n, min_dwell: s, enabled: true}``.
``legs``
    A list of sub-problems (each a mapping of the fields above, top-level fields are
    their defaults) solved one after the other with ``rest`` seconds of hold between them;
    see :mod:`odin_ocp.design.legs`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..model.dynamics import ANGLE_STATES, N_STATES, STATE_NAMES, vehicle_hold_wrench
from ..common.checks import as_number, finite_number, reject_unknown
from ..common.errors import ProblemFileError, SizeError
from ..common.fileio import read_yaml
from ..model.parameters import DOFS
from ..model.thrusters import WRENCH_NAMES
from ..model.vehicle import Vehicle, load_vehicle
from .box_limits import maps_note, within_limits_only

#: Position state and velocity state of each degree of freedom.
DOF_STATES = {dof: (i, i + 6) for i, dof in enumerate(DOFS)}
DEFAULT_ATTITUDE_BOUND = math.radians(80.0)
_TOP_FIELDS = {"kind", "name", "description", "vehicle", "initial", "final", "controls",
               "attitude_bounds", "pure", "objective", "duration", "transcription", "tolerance",
               "schedule", "legs", "rest", "voltage"}
_LEG_FIELDS = _TOP_FIELDS - {"kind", "vehicle", "legs", "voltage"}


@dataclass(frozen=True)
class Tolerance:
    """Largest accepted distance between target and re-simulated end state."""

    position: float = 0.01      # m
    attitude: float = 0.5       # deg
    velocity: float = 0.01      # m/s


@dataclass(frozen=True)
class ScheduleOptions:
    """Options of the switching-time stage (:mod:`odin_ocp.design.switching.schedule`)."""

    enabled: bool = True
    max_arcs: int = 12
    min_dwell: float = 0.3       # s
    substeps: int = 0            # RK4 steps per arc in the NLP; 0: automatic
    max_switchings: int = 4      # per thruster; the dwell grows until no thruster switches more


@dataclass(frozen=True)
class Controls:
    """The control set.

    Attributes
    ----------
    type : {"thrusters", "wrench"}
    lower, upper : numpy.ndarray
        Bounds of the n thrusts (``thrusters``) or the six wrench components (``wrench``).
    boxed : tuple of bool
        For ``wrench``: which components are free within the box (the rest are held).
    """

    type: str
    lower: np.ndarray
    upper: np.ndarray
    boxed: tuple[bool, ...] = ()

    @property
    def size(self) -> int:
        return len(self.lower)


@dataclass(frozen=True)
class Problem:
    """A validated minimum-time (or minimum-energy) problem.

    Attributes
    ----------
    name, description : str
    vehicle : Vehicle
    initial, final : numpy.ndarray (12,)
        Endpoint states, SI and radians; NaN marks a free component.
    controls : Controls
    attitude_bounds : numpy.ndarray (2,)
        Largest |phi| and |theta|, rad.
    pure : str or None
        Degree of freedom of a pure motion.
    objective : {"time", "energy"}
    duration : float or None
        Fixed duration of an energy problem, s.
    intervals, substeps : int
    tolerance : Tolerance
    schedule : ScheduleOptions
    source : pathlib.Path or None
    initial_thrust : numpy.ndarray or None
        Commanded thrust the thrusters deliver at t = 0 with a thruster lag (a leg that
        follows another: what the lag carries over); None: the first command (a run starts
        in equilibrium, docs/spec.md section 6).
    final_thrust : numpy.ndarray or None
        With a thruster lag, the commanded thrust the thrusters must deliver at the end (a
        leg followed by a rest: the hold, so that the vehicle stays at its corner); the
        switching-time schedule then ends with a settling arc. None: free.
    """

    name: str
    vehicle: Vehicle
    initial: np.ndarray
    final: np.ndarray
    controls: Controls
    description: str = ""
    attitude_bounds: np.ndarray = field(default_factory=lambda: np.full(2, DEFAULT_ATTITUDE_BOUND))
    pure: str | None = None
    objective: str = "time"
    duration: float | None = None
    intervals: int = 100
    substeps: int = 1
    tolerance: Tolerance = Tolerance()
    schedule: ScheduleOptions = ScheduleOptions()
    source: Path | None = None
    initial_thrust: np.ndarray | None = None
    final_thrust: np.ndarray | None = None

    @property
    def fixed_final(self) -> np.ndarray:
        """Mask of the final-state components that are fixed."""
        return np.isfinite(self.final)

    @property
    def pure_states(self) -> tuple[int, int] | None:
        """(position index, velocity index) of the pure motion, or None."""
        return DOF_STATES[self.pure] if self.pure else None

    def with_intervals(self, intervals: int, substeps: int | None = None) -> "Problem":
        """The same problem with another transcription.

        Raises
        ------
        SizeError
            More than :data:`MAX_STEPS` RK4 steps.
        """
        substeps = int(substeps or self.substeps)
        if int(intervals) * substeps > MAX_STEPS:
            raise SizeError(f"problem '{self.name}': {int(intervals):,} intervals of {substeps} substep(s) make "
                            f"{int(intervals) * substeps:,} RK4 steps, more than the {MAX_STEPS:,} a solve takes")
        return replace(self, intervals=int(intervals), substeps=substeps)


@dataclass(frozen=True)
class LegsProblem:
    """A concatenated motion: legs solved one after the other, rests between them."""

    name: str
    legs: tuple[Problem, ...]
    rest: float
    description: str = ""
    source: Path | None = None

    @property
    def vehicle(self) -> Vehicle:
        return self.legs[0].vehicle


def load_problem(path: str | Path, vehicle: Vehicle | None = None,
                 voltage: float | None = None) -> Problem | LegsProblem:
    """Read and validate a problem file.

    Parameters
    ----------
    path : path-like
        YAML file with ``kind: problem``.
    vehicle : Vehicle, optional
        Overrides the file's ``vehicle`` field (the ``--vehicle`` option).
    voltage : float, optional
        Overrides the file's ``voltage`` field (the ``--voltage`` option), V.

    Raises
    ------
    ProblemFileError
        One line naming the file and the field at fault.
    """
    path = Path(path)
    return problem_from_dict(read_yaml(path, ProblemFileError, "problem file"), path, vehicle, voltage)


def problem_from_dict(document: Any, path: str | Path = "<problem>",
                      vehicle: Vehicle | None = None, voltage: float | None = None) -> Problem | LegsProblem:
    """Validate a parsed problem document (see :func:`load_problem`)."""
    path = Path(str(path))
    if not isinstance(document, dict):
        raise ProblemFileError(f"{path}: a problem file must be a mapping of fields")
    if document.get("kind") != "problem":
        raise ProblemFileError(f"{path}: field 'kind' must be 'problem', got {document.get('kind')!r}")
    _unknown(document, _TOP_FIELDS, path, "")
    if vehicle is None:
        vehicle = _vehicle(document.get("vehicle"), path)
    vehicle = _at_voltage(vehicle, document, path, voltage)
    name = str(document.get("name", path.stem))
    description = " ".join(str(document.get("description", "")).split())
    if "legs" in document:
        legs_doc = document["legs"]
        if not isinstance(legs_doc, list) or not legs_doc:
            raise ProblemFileError(f"{path}: field 'legs' must be a non-empty list of sub-problems")
        defaults = {k: v for k, v in document.items() if k not in ("legs", "kind", "vehicle", "name",
                                                                     "description", "rest", "initial", "voltage")}
        rest = _number(document.get("rest", 0.0), path, "rest", nonnegative=True)
        legs = []
        start = _state(document.get("initial", {}), path, "initial", allow_free=False)
        for k, leg_doc in enumerate(legs_doc, start=1):
            where = f"legs[{k}]"
            if not isinstance(leg_doc, dict):
                raise ProblemFileError(f"{path}: field '{where}' must be a mapping of problem fields")
            _unknown(leg_doc, _LEG_FIELDS, path, f"{where}.")
            merged = {**defaults, **leg_doc}
            if "initial" in leg_doc:
                raise ProblemFileError(f"{path}: field '{where}.initial': a leg starts where the last one "
                                       "ended; give only 'final'")
            leg = _single(merged, path, vehicle, f"{name}_leg{k}", str(leg_doc.get("description", "")),
                          prefix=f"{where}.", initial=start)
            if not np.all(leg.fixed_final):
                raise ProblemFileError(f"{path}: field '{where}.final': every component of a leg's final "
                                       "state must be fixed (the next leg starts there)")
            legs.append(leg)
            start = leg.final.copy()
        return LegsProblem(name=name, legs=tuple(legs), rest=rest, description=description, source=path)
    return _single(document, path, vehicle, name, description, prefix="")


def _single(doc: dict, path: Path, vehicle: Vehicle, name: str, description: str, prefix: str,
            initial: np.ndarray | None = None) -> Problem:
    if initial is None:
        initial = _state(doc.get("initial", {}), path, f"{prefix}initial", allow_free=True)
    final = _state(doc.get("final", {}), path, f"{prefix}final", allow_free=True)
    pure = doc.get("pure")
    if pure is not None and pure not in DOFS:
        raise ProblemFileError(f"{path}: field '{prefix}pure' must be one of {', '.join(DOFS)}, got {pure!r}")
    if pure is not None:
        if np.any(np.isnan(initial)):
            raise ProblemFileError(f"{path}: field '{prefix}initial': a pure motion needs a fixed initial state")
        held = [i for i in range(N_STATES) if i not in DOF_STATES[pure]]
        # The other degrees of freedom stay where they start.
        for i in held:
            if np.isfinite(final[i]) and abs(final[i] - initial[i]) > 1e-12:
                raise ProblemFileError(
                    f"{path}: field '{prefix}final.{STATE_NAMES[i]}': a pure {pure} motion holds "
                    f"{STATE_NAMES[i]} at its initial value")
            final[i] = initial[i]
    if np.all(np.isfinite(initial)) and np.all(np.where(np.isfinite(final), np.abs(final - initial) <= 1e-12, True)):
        raise ProblemFileError(f"{path}: field '{prefix}final': the final state equals the initial state, "
                               "so there is nothing to move (give a target, e.g. final: {x: 4})")
    controls = _controls(doc.get("controls"), path, vehicle, f"{prefix}controls", pure)
    if controls.type == "wrench":
        _check_wrench_box(controls, vehicle, pure, final, path, f"{prefix}controls")
    bounds = _attitude(doc.get("attitude_bounds", {}), path, f"{prefix}attitude_bounds")
    for j, angle in enumerate(("phi", "theta")):
        for which, state in (("initial", initial), ("final", final)):
            value = state[3 + j]
            if np.isfinite(value) and abs(value) > bounds[j] + 1e-12:
                raise ProblemFileError(f"{path}: field '{prefix}{which}.{angle}' = {math.degrees(value):g} deg "
                                       f"is outside attitude_bounds.{angle}")
    objective = doc.get("objective", "time")
    if objective not in ("time", "energy"):
        raise ProblemFileError(f"{path}: field '{prefix}objective' must be 'time' or 'energy', got {objective!r}")
    duration = None
    if objective == "energy":
        if "duration" not in doc:
            raise ProblemFileError(f"{path}: field '{prefix}duration' is needed by objective 'energy'")
        duration = _number(doc["duration"], path, f"{prefix}duration", positive=True)
    elif "duration" in doc:
        raise ProblemFileError(f"{path}: field '{prefix}duration' applies to objective 'energy' only")
    intervals, substeps = _transcription(doc.get("transcription", {}), path, f"{prefix}transcription")
    tolerance = _tolerance(doc.get("tolerance", {}), path, f"{prefix}tolerance")
    schedule = _schedule_options(doc.get("schedule", {}), path, f"{prefix}schedule")
    return Problem(name=name, vehicle=vehicle, initial=initial, final=final, controls=controls,
                   description=" ".join(description.split()), attitude_bounds=bounds, pure=pure,
                   objective=objective, duration=duration, intervals=intervals, substeps=substeps,
                   tolerance=tolerance, schedule=schedule, source=path)


# ---------------------------------------------------------------- fields
def _unknown(doc: dict, allowed: set, path: Path, prefix: str) -> None:
    reject_unknown(doc, sorted(allowed), ProblemFileError, path, prefix)


def _vehicle(value: Any, path: Path) -> Vehicle:
    if value is None:
        return load_vehicle()
    if not isinstance(value, str):
        raise ProblemFileError(f"{path}: field 'vehicle' must be a vehicle file path")
    candidate = Path(value)
    if not candidate.is_absolute():
        candidate = path.parent / candidate
    if not candidate.exists():
        raise ProblemFileError(f"{path}: field 'vehicle': no file {candidate}")
    return load_vehicle(candidate)


def _at_voltage(vehicle: Vehicle, document: dict, path: Path, override: float | None) -> Vehicle:
    """The vehicle at the problem's supply voltage (``--voltage`` first, then ``voltage:``)."""
    from ..common.errors import ThrusterTableError

    if override is not None:
        voltage, where = float(override), f"--voltage {float(override):g}"
    elif document.get("voltage") is not None:
        voltage = _number(document["voltage"], path, "voltage", positive=True)
        where = f"field 'voltage' = {voltage:g} V"
    else:
        return vehicle
    try:
        return vehicle.at_voltage(voltage)
    except ThrusterTableError as exc:
        raise ProblemFileError(f"{path}: {where}: {exc}") from None


def _number(value: Any, path: Path, name: str, positive: bool = False, nonnegative: bool = False) -> float:
    return finite_number(value, ProblemFileError, f"{path}: field '{name}'", positive, nonnegative)


def _angle(value: Any, path: Path, name: str) -> float:
    """An angle written in degrees, or as a string ``"<number> rad"`` / ``"<number> deg"``."""
    if isinstance(value, str) and as_number(value) is None:
        match = re.fullmatch(r"\s*([-+0-9.eE]+)\s*(rad|deg)\s*", value)
        if not match:
            raise ProblemFileError(f"{path}: field '{name}' must be degrees or '<number> rad', got {value!r}")
        number = float(match.group(1))
        return number if match.group(2) == "rad" else math.radians(number)
    return math.radians(_number(value, path, name))


def _state(value: Any, path: Path, name: str, allow_free: bool) -> np.ndarray:
    if value is None:
        value = {}
    if not isinstance(value, dict):
        raise ProblemFileError(f"{path}: field '{name}' must map state names ({' '.join(STATE_NAMES)}) to values")
    state = np.zeros(N_STATES)
    for key, entry in value.items():
        if key not in STATE_NAMES:
            raise ProblemFileError(f"{path}: field '{name}.{key}' is not a state ({' '.join(STATE_NAMES)})")
        i = STATE_NAMES.index(key)
        if entry == "free":
            if not allow_free:
                raise ProblemFileError(f"{path}: field '{name}.{key}' cannot be free here")
            state[i] = np.nan
        elif i in ANGLE_STATES:
            state[i] = _angle(entry, path, f"{name}.{key}")
        else:
            state[i] = _number(entry, path, f"{name}.{key}")
    return state


def _limit_vector(value: Any, path: Path, name: str, n: int) -> np.ndarray:
    if isinstance(value, list):
        if len(value) != n:
            raise ProblemFileError(f"{path}: field '{name}' must be one number or {n} numbers (one per thruster)")
        return np.array([_number(v, path, f"{name}[{k + 1}]", positive=True) for k, v in enumerate(value)])
    return np.full(n, _number(value, path, name, positive=True))


def _controls(value: Any, path: Path, vehicle: Vehicle, name: str, pure: str | None) -> Controls:
    if value is None:
        value = {"type": "thrusters"}
    if not isinstance(value, dict):
        raise ProblemFileError(f"{path}: field '{name}' must be a mapping with 'type'")
    kind = value.get("type")
    if kind == "thrusters":
        _unknown(value, {"type", "forward", "reverse", "limit"}, path, f"{name}.")
        forward = vehicle.thrust_forward.astype(float).copy()
        reverse = vehicle.thrust_reverse.astype(float).copy()
        if "limit" in value:
            forward = reverse = _limit_vector(value["limit"], path, f"{name}.limit", vehicle.n_thrusters)
        if "forward" in value:
            forward = _limit_vector(value["forward"], path, f"{name}.forward", vehicle.n_thrusters)
        if "reverse" in value:
            reverse = _limit_vector(value["reverse"], path, f"{name}.reverse", vehicle.n_thrusters)
        for k in range(vehicle.n_thrusters):
            if forward[k] > vehicle.thrust_forward[k] + 1e-12:
                raise ProblemFileError(f"{path}: field '{name}': thruster {k + 1} forward limit {forward[k]:g} N "
                                       f"exceeds the vehicle's {vehicle.thrust_forward[k]:g} N")
            if reverse[k] > vehicle.thrust_reverse[k] + 1e-12:
                raise ProblemFileError(f"{path}: field '{name}': thruster {k + 1} reverse limit {reverse[k]:g} N "
                                       f"exceeds the vehicle's {vehicle.thrust_reverse[k]:g} N")
        return Controls("thrusters", -np.asarray(reverse, float), np.asarray(forward, float))
    if kind == "wrench":
        _unknown(value, {"type", "box"}, path, f"{name}.")
        box = value.get("box")
        if not isinstance(box, dict) or not box:
            raise ProblemFileError(f"{path}: field '{name}.box' must map wrench components "
                                   f"({', '.join(WRENCH_NAMES)}) to [low, high]")
        # The unboxed components hold the vehicle at rest (net weight, a current's drag ...).
        hold = vehicle_hold_wrench(vehicle)
        lower, upper = hold.copy(), hold.copy()
        boxed = [False] * 6
        for key, entry in box.items():
            if key not in WRENCH_NAMES:
                raise ProblemFileError(f"{path}: field '{name}.box.{key}' is not one of {', '.join(WRENCH_NAMES)}")
            j = WRENCH_NAMES.index(key)
            if as_number(entry) is not None:
                bound = _number(entry, path, f"{name}.box.{key}", positive=True)
                low, high = -bound, bound
            elif isinstance(entry, list) and len(entry) == 2:
                low = _number(entry[0], path, f"{name}.box.{key}[1]")
                high = _number(entry[1], path, f"{name}.box.{key}[2]")
            else:
                raise ProblemFileError(f"{path}: field '{name}.box.{key}' must be [low, high] or a bound")
            if low >= high:
                raise ProblemFileError(f"{path}: field '{name}.box.{key}' needs low < high, got [{low:g}, {high:g}]")
            lower[j], upper[j], boxed[j] = low, high, True
        if pure is not None:
            named = _PURE_WRENCH[pure]
            if not boxed[named]:
                raise ProblemFileError(f"{path}: field '{name}.box' must bound {WRENCH_NAMES[named]}, "
                                       f"the component that drives the pure {pure} motion")
            for j in range(6):
                if j != named and boxed[j] and not (lower[j] - 1e-9 <= hold[j] <= upper[j] + 1e-9):
                    raise ProblemFileError(f"{path}: field '{name}.box.{WRENCH_NAMES[j]}' excludes the "
                                           f"value {hold[j]:g} that holds the pure {pure} motion")
        return Controls("wrench", lower, upper, tuple(boxed))
    raise ProblemFileError(f"{path}: field '{name}.type' must be 'thrusters' or 'wrench', got {kind!r}")


def _check_wrench_box(controls: Controls, vehicle: Vehicle, pure: str | None, final: np.ndarray,
                      path: Path, name: str) -> None:
    """A wrench box must brake a rest-to-rest pure motion and lie within what the thrusters deliver.

    The box bounds the wrench the body receives. Its thrusts come from the minimum-norm
    allocation and its commands from the inverse of the vehicle's thrust maps
    (:func:`odin_ocp.model.thrusters.wrench_to_commands`: a reverse gain r < 1 asks 1 / r
    times the reverse command); every corner of the box must need no command beyond its
    thruster's forward or reverse limit, or the solve would design a schedule that export
    and simulate then refuse.
    """
    from itertools import product

    from ..model.thrusters import wrench_to_commands

    hold = vehicle_hold_wrench(vehicle)
    if pure is not None:
        j = _PURE_WRENCH[pure]
        velocity = final[DOF_STATES[pure][1]]
        if np.isfinite(velocity) and velocity == 0 and not controls.lower[j] < hold[j] < controls.upper[j]:
            raise ProblemFileError(
                f"{path}: field '{name}.box.{WRENCH_NAMES[j]}' = [{controls.lower[j]:g}, {controls.upper[j]:g}] "
                f"cannot both push and brake a rest-to-rest {pure}: it must reach below and above "
                f"{hold[j] + 0.0:g} N, the value that holds the vehicle")
    boxed = [j for j in range(6) if controls.boxed[j]]
    for corner in product(*[(controls.lower[j], controls.upper[j]) for j in boxed]):
        wrench = hold.copy()
        wrench[boxed] = corner
        within_limits_only(vehicle, wrench, boxed, path, name)
        thrusts = wrench_to_commands(vehicle, wrench)
        over = np.maximum(thrusts - vehicle.thrust_forward, -vehicle.thrust_reverse - thrusts)
        # Symmetric thrusters tie to rounding: name the lowest-numbered of the worst ones.
        worst = over.max()
        tolerance = 1e-9 * max(1.0, abs(worst)) if np.isfinite(worst) else 0.0
        k = int(np.flatnonzero(over >= worst - tolerance)[0])
        if over[k] > 1e-9:
            limit = vehicle.thrust_forward[k] if thrusts[k] > 0 else vehicle.thrust_reverse[k]
            where = ", ".join(f"{WRENCH_NAMES[j]} = {wrench[j]:g}" for j in boxed)
            if not np.isfinite(thrusts[k]):  # a gain of 0 (r = 0: no reverse thrust at all)
                raise ProblemFileError(
                    f"{path}: field '{name}.box': {where} needs thruster {k + 1} to deliver "
                    f"{'reverse ' if thrusts[k] < 0 else ''}thrust that no command gives"
                    + maps_note(vehicle).replace("the command that delivers it with", "with"))
            raise ProblemFileError(
                f"{path}: field '{name}.box': {where} needs thruster {k + 1} at {thrusts[k]:.4g} N, beyond "
                f"its {limit:g} N {'forward' if thrusts[k] > 0 else 'reverse'} limit{maps_note(vehicle)}")


#: Wrench component driving each degree of freedom.
_PURE_WRENCH = {dof: j for j, dof in zip((0, 1, 2, 3, 4, 5), DOFS)}


def _attitude(value: Any, path: Path, name: str) -> np.ndarray:
    if not isinstance(value, dict):
        raise ProblemFileError(f"{path}: field '{name}' must map phi and theta to bounds")
    bounds = np.full(2, DEFAULT_ATTITUDE_BOUND)
    for key, entry in value.items():
        if key not in ("phi", "theta"):
            raise ProblemFileError(f"{path}: field '{name}.{key}': only phi and theta can be bounded")
        bound = _angle(entry, path, f"{name}.{key}")
        if not 0 < bound < math.pi / 2:
            raise ProblemFileError(f"{path}: field '{name}.{key}' must lie strictly between 0 and 90 deg")
        bounds[("phi", "theta").index(key)] = bound
    return bounds


#: The most intervals (times RK4 substeps) a direct transcription may have: 3,000 heave intervals
#: take 2 s of Ipopt, so 10,000 six-degree-of-freedom ones are minutes already, and a mistyped
#: 1e9 would never end (refused at once instead).
MAX_STEPS = 10_000


def _transcription(value: Any, path: Path, name: str) -> tuple[int, int]:
    if not isinstance(value, dict):
        raise ProblemFileError(f"{path}: field '{name}' must be a mapping {{intervals: N, substeps: M}}")
    _unknown(value, {"intervals", "substeps"}, path, f"{name}.")
    out = []
    for key, default in (("intervals", 100), ("substeps", 1)):
        entry = value.get(key, default)
        if isinstance(entry, bool) or not isinstance(entry, int) or entry < 1:
            raise ProblemFileError(f"{path}: field '{name}.{key}' must be a positive integer, got {entry!r}")
        out.append(entry)
    if out[0] < 2:
        raise ProblemFileError(f"{path}: field '{name}.intervals' must be at least 2")
    if out[0] * out[1] > MAX_STEPS:
        raise ProblemFileError(f"{path}: field '{name}': {out[0]} intervals of {out[1]} substep(s) make "
                               f"{out[0] * out[1]:,} RK4 steps, more than the {MAX_STEPS:,} a solve takes")
    return out[0], out[1]


def _tolerance(value: Any, path: Path, name: str) -> Tolerance:
    if not isinstance(value, dict):
        raise ProblemFileError(f"{path}: field '{name}' must be a mapping (position, attitude, velocity)")
    _unknown(value, {"position", "attitude", "velocity"}, path, f"{name}.")
    return Tolerance(**{k: _number(v, path, f"{name}.{k}", positive=True) for k, v in value.items()})


def _schedule_options(value: Any, path: Path, name: str) -> ScheduleOptions:
    if not isinstance(value, dict):
        raise ProblemFileError(f"{path}: field '{name}' must be a mapping (max_arcs, min_dwell, enabled)")
    _unknown(value, {"max_arcs", "min_dwell", "enabled", "substeps", "max_switchings"}, path, f"{name}.")
    options = {}
    if "enabled" in value:
        if not isinstance(value["enabled"], bool):
            raise ProblemFileError(f"{path}: field '{name}.enabled' must be true or false")
        options["enabled"] = value["enabled"]
    for key in ("max_arcs", "substeps", "max_switchings"):
        if key in value:
            entry = value[key]
            if isinstance(entry, bool) or not isinstance(entry, int) or entry < (1 if key == "max_arcs" else 0):
                raise ProblemFileError(f"{path}: field '{name}.{key}' must be a positive integer, got {entry!r}")
            options[key] = entry
    if "min_dwell" in value:
        options["min_dwell"] = _number(value["min_dwell"], path, f"{name}.min_dwell", nonnegative=True)
    return ScheduleOptions(**options)
