"""User effect files (docs/spec.md section 11): import, check, and report what is wrong in one line.

A file passed with ``--effect-file`` (or recorded in a vehicle file) is imported as
a module of its own; every subclass of :class:`odin_ocp.Effect` it defines is an
effect. Before any model uses them each effect is checked: a name that is new, a
parameter table with bounds, hooks that build with CasADi symbols, return the right
number of values, stay finite on a few probe states, and leave the model unchanged
at the neutral parameter values. Every failure is an :class:`EffectFileError` naming
the file and, where there is one, the line.
"""

from __future__ import annotations

import importlib.util
import inspect
import itertools
import re
import sys
import traceback
from pathlib import Path

import casadi as ca
import numpy as np

from ..common.errors import OdinError
from .effects import BUILTIN_NAMES, Effect, Parameter, vehicle_coefficients
from .parameters import MODEL_PARAMETERS


class EffectFileError(OdinError, ValueError):
    """A user effect file cannot be used: names the file, the line and the fault."""


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_counter = itertools.count()
#: (resolved path, mtime, size, thrusters) -> the checked classes: a file loaded again
#: unchanged gives the same classes (so models share compiled functions).
_loaded: dict[tuple, tuple[type[Effect], ...]] = {}


def load_effect_file(path: str | Path, n_thrusters: int = 8) -> tuple[type[Effect], ...]:
    """Import a user effect file and check every effect it defines.

    Parameters
    ----------
    path : path-like
    n_thrusters : int
        Thrusters of the vehicle the effects will act on (the ``thrust`` hook's length).

    Returns
    -------
    tuple of Effect subclasses
        In the order the file defines them.

    Raises
    ------
    EffectFileError
        One line: ``FILE:LINE: what is wrong``.
    """
    path = Path(path)
    if not path.is_file():
        raise EffectFileError(f"{path}: effect file not found")
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size, n_thrusters)
    if key in _loaded:
        return _loaded[key]
    module = _import(path)
    classes = [obj for obj in vars(module).values()
               if isinstance(obj, type) and issubclass(obj, Effect) and obj.__module__ == module.__name__]
    if not classes:
        raise EffectFileError(f"{path}: defines no effect (a subclass of odin_ocp.Effect with a name and "
                              f"parameters)")
    classes.sort(key=lambda cls: _line_of(cls))
    names = set()
    for cls in classes:
        check_effect_class(cls, path, n_thrusters)
        if cls.name in names:
            raise EffectFileError(f"{path}:{_line_of(cls)}: a second effect named '{cls.name}'")
        names.add(cls.name)
    _loaded[key] = tuple(classes)
    return _loaded[key]


def _import(path: Path):
    name = f"odin_ocp_user_effects_{next(_counter)}_{re.sub(r'[^A-Za-z0-9_]', '_', path.stem)}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise EffectFileError(f"{path}: cannot import: not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look the module up by name
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        sys.modules.pop(name, None)
        raise EffectFileError(f"{path}:{exc.lineno}: cannot import: SyntaxError: {exc.msg}") from None
    except Exception as exc:  # anything the user's code raises while importing
        sys.modules.pop(name, None)
        raise EffectFileError(f"{path}:{_line_in(path, exc)}: cannot import: {type(exc).__name__}: {exc}") from None
    return module


def _line_in(path: Path, exc: BaseException) -> str:
    """The last line of ``path`` in the exception's traceback ('?' when none)."""
    target = str(path.resolve())
    line = "?"
    for frame in traceback.extract_tb(exc.__traceback__):
        try:
            if str(Path(frame.filename).resolve()) == target:
                line = str(frame.lineno)
        except OSError:
            continue
    return line


def _line_of(obj) -> int:
    try:
        return inspect.getsourcelines(obj)[1]
    except (OSError, TypeError):
        return 0


def check_effect_class(cls: type[Effect], path: Path | str = "<effect>", n_thrusters: int = 8) -> None:
    """Check one user effect class (see the module docstring); raise :class:`EffectFileError`."""
    where = f"{path}:{_line_of(cls)}"
    name = getattr(cls, "name", "")
    if not isinstance(name, str) or not _NAME.match(name):
        raise EffectFileError(f"{where}: effect class {cls.__name__} needs a name (letters, digits, '_'), "
                              f"got {name!r}")
    if name in BUILTIN_NAMES:
        raise EffectFileError(f"{where}: effect '{name}' has the name of a built-in effect; choose another")
    if any(m.split(".", 1)[0] == name for m in MODEL_PARAMETERS):
        raise EffectFileError(f"{where}: effect '{name}' clashes with the vehicle's parameters '{name}.*'")
    parameters = getattr(cls, "parameters", None)
    if not isinstance(parameters, dict):
        raise EffectFileError(f"{where}: effect '{name}': 'parameters' must be a dict of name -> Parameter(...)")
    for pname, parameter in parameters.items():
        if not isinstance(pname, str) or not _NAME.match(pname):
            raise EffectFileError(f"{where}: effect '{name}': parameter name {pname!r} must be letters, digits, '_'")
        if not isinstance(parameter, Parameter):
            raise EffectFileError(f"{where}: effect '{name}': parameter '{pname}' must be a Parameter(neutral, "
                                  f"lower, upper, unit), got {parameter!r}")
        if parameter.lower is None or parameter.upper is None:
            raise EffectFileError(f"{where}: effect '{name}': parameter '{pname}' has no bounds "
                                  f"(Parameter(neutral, lower, upper, unit); fits stay within them)")
        if not parameter.bounded:
            raise EffectFileError(f"{where}: effect '{name}': parameter '{pname}' needs finite bounds lower < "
                                  f"upper around its neutral value, got neutral {parameter.neutral!r}, "
                                  f"lower {parameter.lower!r}, upper {parameter.upper!r}")
    try:
        effect = cls()
    except Exception as exc:
        raise EffectFileError(f"{path}:{_line_in(Path(path), exc)}: effect '{name}' cannot be created: "
                              f"{type(exc).__name__}: {exc}") from None
    hooks = [h for h in ("wrench", "thrust", "coefficients") if effect.has_hook(h)]
    if not hooks:
        raise EffectFileError(f"{where}: effect '{name}' defines neither wrench(self, x, thrust, p) nor "
                              f"thrust(self, command, p)")
    _check_outputs(effect, hooks, Path(path), n_thrusters)


def _as_column(value, length: int, what: str, where: str):
    if isinstance(value, (list, tuple)):
        try:
            value = ca.vertcat(*value)
        except Exception:
            raise EffectFileError(f"{where}: {what} must return a CasADi expression of length {length}") from None
    if isinstance(value, (int, float, np.ndarray)):
        value = ca.DM(value)
    if not isinstance(value, (ca.SX, ca.MX, ca.DM)):
        raise EffectFileError(f"{where}: {what} must return a CasADi expression of length {length}, "
                              f"got {type(value).__name__}")
    if value.numel() != length or min(value.shape) > 1:
        raise EffectFileError(f"{where}: {what} returns shape {value.shape[0]}x{value.shape[1]}, needs "
                              f"{length} values")
    return ca.reshape(ca.SX(value) if isinstance(value, ca.DM) else value, length, 1)


def _check_outputs(effect: Effect, hooks: list[str], path: Path, n_thrusters: int) -> None:
    """Build each hook on symbols, then evaluate it on probe points: shape and finiteness."""
    name = effect.name
    x = ca.SX.sym("x", 12)  # the state of docs/spec.md section 1
    thrust = ca.SX.sym("thrust", n_thrusters)
    p = {q: ca.SX.sym(q) for q in effect.parameters}
    psym = ca.vertcat(*p.values()) if p else ca.SX(0, 1)
    outputs, labels = [], []

    def call(hook, *args):
        where = f"{path}:{_line_of(getattr(type(effect), hook))}"
        try:
            return getattr(effect, hook)(*args), where
        except EffectFileError:
            raise
        except Exception as exc:
            raise EffectFileError(f"{path}:{_line_in(path, exc)}: effect '{name}': {hook}() fails on CasADi "
                                  f"symbols: {type(exc).__name__}: {exc}") from None

    if "wrench" in hooks:
        value, where = call("wrench", x, thrust, p)
        outputs.append(_as_column(value, 6, f"effect '{name}': wrench()", where) if value is not None
                       else ca.SX.zeros(6))
        labels.append(("wrench", where, 6))
    if "thrust" in hooks:
        value, where = call("thrust", thrust, p)
        outputs.append(_as_column(value, n_thrusters, f"effect '{name}': thrust() (one per thruster)", where))
        labels.append(("thrust", where, n_thrusters))
    if "coefficients" in hooks:
        vector = ca.SX.sym("v", len(MODEL_PARAMETERS))
        c = vehicle_coefficients(vector, {n: i for i, n in enumerate(MODEL_PARAMETERS)})
        value, where = call("coefficients", c, p)
        terms = [getattr(c, t) for t in ("mass", "added_mass", "inertia", "drag_linear", "drag_quadratic",
                                         "buoyancy_force", "cb", "cg", "water_velocity")]
        outputs.append(ca.vertcat(*[ca.reshape(ca.SX(t), -1, 1) for t in terms]))
        labels.append(("coefficients", where, outputs[-1].numel()))
        psym = ca.vertcat(psym, vector)
    try:
        function = ca.Function(f"check_{name}", [x, thrust, psym], outputs)
    except Exception as exc:
        raise EffectFileError(f"{path}: effect '{name}': its hooks use symbols other than x, thrust and p: "
                              f"{exc}".splitlines()[0]) from None
    _probe(function, effect, labels, path, n_thrusters)


def _probe(function: ca.Function, effect: Effect, labels, path: Path, n_thrusters: int) -> None:
    neutral = np.array([float(q.neutral) for q in effect.parameters.values()])
    upper = np.array([float(q.upper) for q in effect.parameters.values()])
    lower = np.array([float(q.lower) for q in effect.parameters.values()])
    extra = np.array([])
    if any(label[0] == "coefficients" for label in labels):
        extra = np.ones(function.size1_in(2) - len(neutral))  # a vehicle of unit coefficients
    moving = np.array([1.0, -0.5, 1.5, 0.1, -0.1, 0.5, 0.5, -0.2, 0.1, 0.1, -0.1, 0.2])
    thrust = np.linspace(-10.0, 10.0, n_thrusters)
    points = [("at rest, neutral parameters", np.zeros(12), np.zeros(n_thrusters), neutral),
              ("moving, neutral parameters", moving, thrust, neutral),
              ("moving, parameters at their upper bounds", moving, thrust, upper),
              ("moving, parameters at their lower bounds", moving, thrust, lower)]
    reference = None
    for words, state, command, values in points:
        try:
            results = function(state, command, np.concatenate([values, extra]))
        except Exception as exc:
            raise EffectFileError(f"{path}: effect '{effect.name}' cannot be evaluated {words}: "
                                  f"{str(exc).splitlines()[0]}") from None
        results = [np.array(r).ravel() for r in (results if isinstance(results, (list, tuple)) else [results])]
        for (hook, where, _), value in zip(labels, results):
            if not np.all(np.isfinite(value)):
                raise EffectFileError(f"{where}: effect '{effect.name}': {hook}() returns a non-finite value "
                                      f"({value[~np.isfinite(value)][0]}) {words}")
        if words == "moving, neutral parameters":
            reference = results
    _check_neutral(function, effect, labels, path, moving, thrust, neutral, extra, reference)


def _check_neutral(function, effect, labels, path, moving, thrust, neutral, extra, reference) -> None:
    """At the neutral values the effect must leave the model as it is (docs/spec.md section 11)."""
    for (hook, where, _), value in zip(labels, reference):
        if hook == "wrench" and np.max(np.abs(value)) > 1e-9:
            raise EffectFileError(f"{where}: effect '{effect.name}': wrench() is not zero at the neutral "
                                  f"parameter values (the neutral value must leave the model unchanged)")
        if hook == "thrust" and np.max(np.abs(value - thrust)) > 1e-9 * max(1.0, np.max(np.abs(thrust))):
            raise EffectFileError(f"{where}: effect '{effect.name}': thrust() changes the command at the "
                                  f"neutral parameter values (the neutral value must leave the model unchanged)")
