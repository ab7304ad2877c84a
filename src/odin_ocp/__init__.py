"""odin_ocp: time-optimal thrust schedules for the ODIN AUV and validation of its model.

Data flow: vehicle model -> problem -> direct solve -> switching-time schedule ->
re-simulation -> export; runs -> comparison -> effects -> fit -> report.

From Python (a notebook, docs/api.md) every command is a function of the same name that
returns a result object: :func:`solve` -> :class:`Solution`, :func:`simulate` ->
:class:`Trajectory`, :func:`import_log` and :func:`read_run` -> :class:`Run`,
:func:`compare` -> :class:`Comparison`, :func:`diagnose` -> :class:`Diagnosis`,
:func:`fit` -> :class:`FitResult`, :func:`synthesize` -> :class:`Run`, :func:`calibrate`
-> :class:`Calibration`. They are imported when first used (``odin_ocp.api``), so that
``import odin_ocp`` stays fast.

Modules are named after the stage they implement (``odin_ocp.model.simulate.simulate``,
``odin_ocp.model.dynamics.OdinModel``...); the package's own names are the core types and
the API, and no name here is also a module of the package.
"""

from .model.dynamics import STATE_NAMES, OdinModel
from .model.effects import Effect, Parameter, rotation
from .common.errors import OdinError
from .model.schedule import Arc, Schedule, load_schedule
from .model.simulate import Trajectory
from .model.vehicle import Vehicle, default_vehicle_path, load_vehicle

__version__ = "0.1.0"

#: Names imported on first use: name -> the module holding it.
_LAZY = {
    **{name: "odin_ocp.api" for name in ("Calibration", "FitResult", "Solution", "calibrate", "compare", "diagnose",
                                         "fit", "import_log", "read_run", "simulate", "solve", "synthesize")},
    "Run": "odin_ocp.validation.runs.run_file",
    "Comparison": "odin_ocp.validation.comparison.compare",
    "Diagnosis": "odin_ocp.validation.diagnosis.verdict",
}

__all__ = [
    "Arc", "Effect", "OdinError", "OdinModel", "Parameter", "STATE_NAMES", "Schedule", "Trajectory",
    "Vehicle", "default_vehicle_path", "load_schedule", "load_vehicle", "rotation", *sorted(_LAZY),
]


def __getattr__(name: str):
    """The API's names (:data:`_LAZY`), imported when first asked for."""
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'odin_ocp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
