"""odin_ocp: time-optimal thrust schedules for the ODIN AUV and validation of its model.

Data flow: vehicle model -> problem -> direct solve -> switching-time schedule ->
re-simulation -> export; runs -> comparison -> effects -> fit -> report.

Modules are named after the stage they implement (``odin_ocp.model.simulate.simulate``,
``odin_ocp.model.dynamics.OdinModel``...); the package exports only the core types, so that
no function shadows its module.
"""

from .model.dynamics import STATE_NAMES, OdinModel
from .model.effects import Effect, Parameter, rotation
from .common.errors import OdinError
from .model.schedule import Arc, Schedule, load_schedule
from .model.simulate import Trajectory
from .model.vehicle import Vehicle, default_vehicle_path, load_vehicle

__version__ = "0.1.0"

__all__ = [
    "Arc", "Effect", "OdinError", "OdinModel", "Parameter", "STATE_NAMES", "Schedule", "Trajectory",
    "Vehicle", "default_vehicle_path", "load_schedule", "load_vehicle", "rotation",
]
