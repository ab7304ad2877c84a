"""User effect files (docs/spec.md section 11): import, check, and report what is wrong in one line.

A file passed with ``--effect-file`` (or recorded in a vehicle file) is imported as
a module of its own; every subclass of :class:`odin_ocp.Effect` it defines is an
effect. Before any model uses them each effect is checked: a name that is new, a
parameter table with bounds, hooks that build with CasADi symbols, return the right
number of values, stay finite on a few probe states, leave the model unchanged
at the neutral parameter values, and whose every parameter changes something between
its bounds. Every failure is an :class:`EffectFileError` naming the file and, where
there is one, the line.

The user's code runs with ``sys.stdout`` sent to stderr (stdout carries ``--json``
reports), and a ``sys.exit`` in it is an error naming the file, not a silent exit.
"""

from __future__ import annotations

import contextlib
import functools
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
from .effects import BUILTIN_NAMES, Coefficients, Effect, Parameter, UnknownCoefficientError, vehicle_coefficients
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
        _guard_user_code(cls, path)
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
        with contextlib.redirect_stdout(sys.stderr):
            spec.loader.exec_module(module)
    except SystemExit as exc:
        sys.modules.pop(name, None)
        raise EffectFileError(f"{path}:{_line_in(path, exc)}: cannot import: it calls sys.exit({exc.code!r}); an "
                              f"effect file only defines effects") from None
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


#: The methods of a user effect that run the user's code (``__init__`` only when it defines one).
_USER_METHODS = ("__init__", "wrench", "thrust", "coefficients")


def _guard_user_code(cls: type[Effect], path: Path) -> None:
    """Wrap the user's methods of ``cls`` (see :func:`_guarded`), once."""
    for method in _USER_METHODS:
        function = getattr(cls, method)
        if getattr(function, "_odin_guarded", False):
            continue
        own = method != "__init__" or any("__init__" in vars(base) for base in cls.__mro__
                                          if base not in (Effect, object))
        if own and function is not getattr(Effect, method):
            setattr(cls, method, _guarded(function, method, path))


def _guarded(function, method: str, path: Path):
    """``function`` with its prints sent to stderr, ``sys.exit`` turned into an
    :class:`EffectFileError`, and its result normalised.

    ``wrench`` and ``thrust`` may return a list or tuple of numbers or CasADi scalars
    (stacked into a column here) but not None; ``coefficients`` changes ``c`` in place
    and must return None (a returned dict would change nothing).
    """
    where = f"{path}:{_line_of(function)}"

    @functools.wraps(function)
    def guarded(self, *args, **kwargs):
        try:
            with contextlib.redirect_stdout(sys.stderr):
                value = function(self, *args, **kwargs)
        except SystemExit as exc:
            raise EffectFileError(f"{path}:{_line_in(path, exc)}: effect '{self.name}': {method}() calls "
                                  f"sys.exit({exc.code!r})") from None
        if method in ("wrench", "thrust"):
            return _hook_result(value, method, f"{where}: effect '{self.name}'")
        if method == "coefficients" and value is not None:
            raise EffectFileError(f"{where}: effect '{self.name}': coefficients() returns a {type(value).__name__}; "
                                  f"it must change c in place (c.drag_linear = c.drag_linear * ...) and "
                                  f"return None")
        return value

    guarded._odin_guarded = True
    return guarded


def _hook_result(value, hook: str, where: str):
    """A ``wrench``/``thrust`` result as a CasADi column: lists and tuples stacked; None refused."""
    if value is None:
        needs = "6 values (F1, F2, F3, tau1, tau2, tau3)" if hook == "wrench" else "one thrust per thruster"
        raise EffectFileError(f"{where}: {hook}() returns None; it must return {needs}")
    if isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.dtype == object):
        try:
            return ca.vertcat(*np.asarray(value, dtype=object).ravel().tolist())
        except Exception:  # noqa: BLE001 - the shape check names what came back
            return value
    return value


@contextlib.contextmanager
def _symbols_refuse_numbers():
    """``float()`` of a symbolic SX/MX raises instead of giving NaN, within the block.

    ``math.sin(x[3])`` or ``float(x[3])`` inside a hook turns the symbol into a NaN
    number without a word (CasADi's ``__float__`` of a symbol is NaN); the check
    would then only see "non-finite at rest". Refusing it names the cause.
    """
    originals = {cls: cls.__float__ for cls in (ca.SX, ca.MX)}

    def refuse(original):
        def to_number(self):
            if self.is_constant():
                return original(self)
            raise _SymbolAsNumber("a CasADi symbol was turned into a number")
        return to_number

    try:
        for cls, original in originals.items():
            cls.__float__ = refuse(original)
        yield
    finally:
        for cls, original in originals.items():
            cls.__float__ = original


class _SymbolAsNumber(TypeError):
    """``float()`` of a CasADi symbol inside a hook (see :func:`_symbols_refuse_numbers`)."""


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
    except EffectFileError:
        raise
    except Exception as exc:
        raise EffectFileError(f"{path}:{_line_in(Path(path), exc)}: effect '{name}' cannot be created: "
                              f"{type(exc).__name__}: {exc}") from None
    hooks = [h for h in ("wrench", "thrust", "coefficients") if effect.has_hook(h)]
    if not hooks:
        raise EffectFileError(f"{where}: effect '{name}' defines neither wrench(self, x, thrust, p) nor "
                              f"thrust(self, command, p)")
    _check_outputs(effect, hooks, Path(path), n_thrusters)


def _as_column(value, length: int, what: str, where: str):
    if isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.dtype == object):
        try:
            value = ca.vertcat(*np.asarray(value, dtype=object).ravel().tolist())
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
            with _symbols_refuse_numbers():
                return getattr(effect, hook)(*args), where
        except EffectFileError:
            raise
        except _SymbolAsNumber as exc:
            raise EffectFileError(f"{path}:{_line_in(path, exc)}: effect '{name}': {hook}() uses math or numpy on a "
                                  f"CasADi symbol (math.sin(x[3]), float(p['k']), ...), which gives NaN; use "
                                  f"CasADi's functions (ca.sin, ca.sqrt, ca.fabs, ca.if_else)") from None
        except UnknownCoefficientError as exc:
            raise EffectFileError(f"{path}:{_line_in(path, exc)}: effect '{name}': {hook}() {exc}") from None
        except Exception as exc:
            raise EffectFileError(f"{path}:{_line_in(path, exc)}: effect '{name}': {hook}() fails on CasADi "
                                  f"symbols: {type(exc).__name__}: {exc}") from None

    if "wrench" in hooks:
        value, where = call("wrench", x, thrust, p)
        value = _hook_result(value, "wrench", f"{where}: effect '{name}'")
        outputs.append(_as_column(value, 6, f"effect '{name}': wrench()", where))
        labels.append(("wrench", where, 6))
    if "thrust" in hooks:
        value, where = call("thrust", thrust, p)
        value = _hook_result(value, "thrust", f"{where}: effect '{name}'")
        outputs.append(_as_column(value, n_thrusters, f"effect '{name}': thrust() (one per thruster)", where))
        labels.append(("thrust", where, n_thrusters))
    if "coefficients" in hooks:
        vector = ca.SX.sym("v", len(MODEL_PARAMETERS))
        c = vehicle_coefficients(vector, {n: i for i, n in enumerate(MODEL_PARAMETERS)})
        value, where = call("coefficients", c, p)
        if value is not None:
            raise EffectFileError(f"{where}: effect '{name}': coefficients() returns a {type(value).__name__}; it "
                                  f"must change c in place (c.drag_linear = c.drag_linear * ...) and return None")
        terms = [getattr(c, t) for t in Coefficients.FIELDS]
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
    _check_parameters_act(function, effect, labels, path, n_thrusters, lower, neutral, upper, extra)


def _check_neutral(function, effect, labels, path, moving, thrust, neutral, extra, reference) -> None:
    """At the neutral values the effect must leave the model as it is (docs/spec.md section 11)."""
    for (hook, where, _), value in zip(labels, reference):
        if hook == "wrench" and np.max(np.abs(value)) > 1e-9:
            raise EffectFileError(f"{where}: effect '{effect.name}': wrench() is not zero at the neutral "
                                  f"parameter values (the neutral value must leave the model unchanged)")
        if hook == "thrust" and np.max(np.abs(value - thrust)) > 1e-9 * max(1.0, np.max(np.abs(thrust))):
            raise EffectFileError(f"{where}: effect '{effect.name}': thrust() changes the command at the "
                                  f"neutral parameter values (the neutral value must leave the model unchanged)")


def _check_parameters_act(function, effect, labels, path, n_thrusters, lower, neutral, upper, extra) -> None:
    """Every parameter must change some hook's output somewhere between its bounds.

    A parameter that changes nothing (a hook that never reads ``p['k']``, or assigns
    its result where the model does not look) would be fitted, reported and written
    as if it meant something, and ``synth`` would make a nominal run while saying
    that it hides the effect. Each parameter is moved to its bounds and its neutral
    value with the others at their neutral values, at both bounds and at values in
    between (a parameter may act only through another, as a phase through an
    amplitude), on states and thrusts of several sizes.
    """
    rng = np.random.default_rng(0)  # fixed: the same file passes or fails every time
    scale = np.array([5.0, 5.0, 5.0, 0.5, 0.5, 3.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5])
    states = [np.zeros(12), *(scale * rng.uniform(-1.0, 1.0, 12) for _ in range(4))]
    thrusts = [np.zeros(n_thrusters), *(size * rng.uniform(-1.0, 1.0, n_thrusters) for size in (0.5, 5.0, 30.0, 80.0))]
    others = [neutral, lower, upper, *(lower + (upper - lower) * rng.uniform(0.0, 1.0, len(neutral)) for _ in range(2))]
    hooks = ", ".join(f"{hook}()" for hook, _, _ in labels)
    for k, name in enumerate(effect.parameters):
        if any(_changes(function, state, command, base, k, (lower[k], neutral[k], upper[k]), extra)
               for base in others for state, command in zip(states, thrusts)):
            continue
        raise EffectFileError(f"{path}:{_line_of(type(effect))}: effect '{effect.name}': parameter '{name}' changes "
                              f"nothing: {hooks} give the same values with it at {lower[k]:g}, {neutral[k]:g} and "
                              f"{upper[k]:g} on every probe state (does the hook use p['{name}'] in what it "
                              f"returns or sets?)")


def _changes(function, state, command, base, k, values, extra) -> bool:
    """Whether moving parameter ``k`` through ``values`` (the others at ``base``) changes an output."""
    results = []
    for value in values:
        p = base.copy()
        p[k] = value
        try:
            out = function(state, command, np.concatenate([p, extra]))
        except Exception:  # noqa: BLE001 - a state the effect cannot take says nothing about k
            return False
        out = out if isinstance(out, (list, tuple)) else [out]
        values = np.concatenate([np.array(r, float).ravel() for r in out])
        if not np.all(np.isfinite(values)):
            return False  # a state the effect cannot take (a root of a negative depth) says nothing
        results.append(values)
    return any(not np.allclose(results[0], other, rtol=1e-12, atol=1e-12) for other in results[1:])
