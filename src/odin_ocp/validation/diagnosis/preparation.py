"""The runs of a diagnosis as the fits take them: checked, sensor-checked, stretches left out, cut.

:func:`prepare_runs` does, for the runs to fit and the runs to validate on alike:

- the vehicle: the one the runs record, or the one given, which they must record;
- the run checks (:func:`~odin_ocp.validation.runs.checks.check_run`), a run given twice taken once;
- the sensor checks (docs/spec.md section 7 ``sensor_checks``): the channels that contradict the
  others are left out of the fit (the runs keep them, to start each run and segment from);
- the stretches no model can be asked to explain (docs/spec.md section 7 ``left_out``:
  :mod:`odin_ocp.validation.fitting.stretches`), cut off;
- a run that pauses, split into parts.

The cut into multiple-shooting segments is the method's (:mod:`odin_ocp.validation.diagnosis.method`)
and is made by the caller, per run (:func:`cut_into_segments`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from ..comparison.sensor_checks import check_sensors, fitted_channels
from ..fitting.stretches import RunWindow, find_stretches
from ..runs.checks import check_run, distinct_runs, input_limit_warnings, split_at_gaps, split_into_segments
from ..runs.recorded_vehicle import check_run_vehicle, run_vehicle
from ..runs.run_file import Run


@dataclass
class PreparedRuns:
    """Runs ready for the fits.

    Attributes
    ----------
    vehicle : Vehicle
    runs : list of Run
        The whole runs as fitted and judged: stretches left out, parts of pausing runs.
    given : list of str
        The names as given.
    notes, warnings : list of str
    sensor_checks : list
        One :class:`~odin_ocp.validation.comparison.sensor_checks.SensorChecks` per run given.
    channels : tuple of str or None
        The channels every fit uses (None: every measured one).
    windows : dict
        Run name (as given) -> its :class:`~odin_ocp.validation.fitting.stretches.RunWindow`.
    """

    vehicle: Vehicle
    runs: list[Run]
    given: list[str]
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    sensor_checks: list = field(default_factory=list)
    channels: tuple[str, ...] | None = None
    windows: dict[str, RunWindow] = field(default_factory=dict)


def prepare_runs(runs: Sequence[Run], vehicle: Vehicle | None, model: OdinModel | None = None,
                 trust_all: bool = False, channels: Sequence[str] | None = None,
                 what: str = "the vehicle given") -> PreparedRuns:
    """The runs to fit (see the module notes).

    Raises
    ------
    RunFileError
        If the runs record two vehicles, or another vehicle than ``vehicle``.
    """
    if vehicle is None:
        vehicle = run_vehicle(runs)
    else:
        check_run_vehicle(runs, vehicle, what)
    for run in runs:
        check_run(run)
    sensor_checks = [check_sensors(run, trust_all, channels) for run in runs]
    fitted = fitted_channels(sensor_checks, channels, trust_all)
    given = [r.name for r in runs]
    runs, notes = distinct_runs(runs)
    warnings = [w for run in runs for w in input_limit_warnings(run, vehicle)]
    model = model if model is not None else OdinModel(vehicle)
    windows = {run.name: find_stretches(run, vehicle, model) for run in runs}
    runs, pauses = split_at_gaps([windows[run.name].run for run in runs])
    return PreparedRuns(vehicle, runs, given, notes, warnings + pauses, sensor_checks, fitted, windows)


def prepare_validation(runs: Sequence[Run], vehicle: Vehicle, model: OdinModel | None = None
                       ) -> tuple[list[Run], dict[str, RunWindow]]:
    """Runs to validate on, checked as the fitted runs are, stretches left out."""
    if not runs:
        return [], {}
    check_run_vehicle(runs, vehicle, "the vehicle fitted (--validate)")
    for run in runs:
        check_run(run)
    model = model if model is not None else OdinModel(vehicle)
    windows = {run.name: find_stretches(run, vehicle, model) for run in runs}
    return [windows[run.name].run for run in runs], windows


def cut_into_segments(runs: Sequence[Run], seconds: float | None) -> dict[str, list[Run]]:
    """Run name -> the pieces it is fitted as (itself, or its multiple-shooting segments)."""
    return {run.name: split_into_segments([run], seconds) for run in runs}
