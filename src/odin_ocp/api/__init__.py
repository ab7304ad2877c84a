"""The Python API: one function per command, each returning a result object (docs/api.md).

:func:`solve`, :func:`simulate`, :func:`import_log`, :func:`read_run`, :func:`synthesize`,
:func:`compare`, :func:`diagnose`, :func:`fit` and :func:`calibrate` give the same numbers
as the commands of the same name: the commands parse their options, call these and print
the results' ``summary()``. Every argument that names a vehicle, a run or a schedule takes
a path or the object alike. Results have ``.summary()``, ``.to_dict()``, ``.to_pandas()``
(pandas optional) and ``.plot(ax=None)``; a run and a trajectory index by column name.

This stage sits above :mod:`odin_ocp.demo` and below :mod:`odin_ocp.commands` (tests/test_layers.py).
"""

import importlib

#: Where each name lives: a command imports only the module it calls (``odin-ocp import`` need
#: not load the diagnosis, scipy.stats and matplotlib: about 1.2 s of its 1.6 s).
_HOME = {"Solution": "design", "simulate": "design", "solve": "design", "FitResult": "fitting",
         "diagnose": "identify", "fit": "identify", "compare": "runs", "import_log": "runs", "read_run": "runs",
         "synthesize": "runs", "Calibration": "studies", "calibrate": "studies"}

__all__ = sorted(_HOME)


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOME))
