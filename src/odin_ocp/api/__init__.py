"""The Python API: one function per command, each returning a result object (docs/api.md).

:func:`solve`, :func:`simulate`, :func:`import_log`, :func:`read_run`, :func:`synthesize`,
:func:`compare`, :func:`diagnose`, :func:`fit` and :func:`calibrate` give the same numbers
as the commands of the same name: the commands parse their options, call these and print
the results' ``summary()``. Every argument that names a vehicle, a run or a schedule takes
a path or the object alike. Results have ``.summary()``, ``.to_dict()``, ``.to_pandas()``
(pandas optional) and ``.plot(ax=None)``; a run and a trajectory index by column name.

This stage sits above :mod:`odin_ocp.demo` and below :mod:`odin_ocp.commands` (tests/test_layers.py).
"""

from .design import Solution, simulate, solve
from .fitting import FitResult
from .identify import diagnose, fit
from .runs import compare, import_log, read_run, synthesize
from .studies import Calibration, calibrate

__all__ = ["Calibration", "FitResult", "Solution", "calibrate", "compare", "diagnose", "fit", "import_log",
           "read_run", "simulate", "solve", "synthesize"]
