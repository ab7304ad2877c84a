"""Studies from Python: :func:`calibrate` a parameter to an observation (``odin-ocp calibrate``)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..studies.calibrate import CalibrationResult
from .inputs import as_vehicle, run_vehicle

#: States reported in degrees (and deg/s).
ANGLES = ("phi", "theta", "psi", "p", "q", "r")


@dataclass
class Calibration:
    """A calibrated parameter and what it was calibrated on (``odin-ocp calibrate``).

    Attributes
    ----------
    result : CalibrationResult
        Values, the simulated final states before and after, the sensitivities.
    label : str
        What was observed (``schedule NAME`` or ``run NAME at t = T s``).
    vehicle : Vehicle
    model : OdinModel
    schedule : Schedule
        The schedule simulated (a run's applied inputs as a schedule).
    x0 : numpy.ndarray or None
        The run's measured initial state (None for a schedule: rest at the origin).
    """

    result: CalibrationResult
    label: str
    vehicle: object
    model: object
    schedule: object
    x0: np.ndarray | None = None

    @property
    def values(self) -> dict[str, float]:
        """Parameter name -> calibrated value."""
        return dict(zip(self.result.parameters, map(float, self.result.values)))

    def to_dict(self) -> dict:
        """``calibration.json`` (docs/spec.md section 10)."""
        return self.result.to_dict()

    def summary(self) -> str:
        """What ``odin-ocp calibrate`` prints (without ``--json``)."""
        def unit(name):
            return "deg" if name in ANGLES else "m" if name in "xyz" else "m/s"

        result, report = self.result, self.to_dict()
        lines = [f"calibration of {', '.join(result.parameters)} on {self.label} ({self.vehicle.name})"]
        lines += [f"  {name}: observed {report['targets'][name]:.6g} {unit(name)}, nominal model "
                  f"{report['nominal_achieved'][name]:.6g}, calibrated {report['achieved'][name]:.6g}"
                  for name in result.targets]
        lines += [f"  {name} = {report['parameters'][name]:.6f}  (nominal {report['nominal'][name]:g})"
                  for name in result.parameters]
        lines += [f"  the answer moves by {slope:+.4g} per {unit(name)} of error in the observed {name}"
                  for name, slope in report["d_parameter_d_observation"].items()]
        lines.append(f"  {result.method}, {result.evaluations} simulations")
        return "\n".join(lines)

    def to_pandas(self):
        """A pandas.DataFrame, one row per parameter: calibrated and nominal value."""
        from ..common.series import data_frame

        report = self.to_dict()
        return data_frame([{"parameter": n, "value": report["parameters"][n], "nominal": report["nominal"][n]}
                           for n in self.result.parameters])

    def plot(self, ax=None):
        """``calibration.png`` (returned): the target states over time, nominal and calibrated.

        With ``ax``: each target's observed, nominal and calibrated value as bars on that axes.
        """
        if ax is None:
            from ..studies.calibrate import calibration_figure

            return calibration_figure(self.model, self.schedule, self.result, self.x0)
        report = self.to_dict()
        names = list(self.result.targets)
        x = np.arange(len(names))
        for offset, key, label in ((-0.25, "targets", "observed"), (0.0, "nominal_achieved", "nominal model"),
                                   (0.25, "achieved", "calibrated")):
            ax.bar(x + offset, [report[key][n] for n in names], 0.25, label=label)
        ax.set_xticks(x, names)
        ax.legend()
        return ax.figure

    def save(self, directory, figures: bool = True) -> None:
        """Write ``calibration.json`` (and ``calibration.png``) into ``directory``."""
        from ..common.fileio import write_json
        from ..common.plots import save_figure

        write_json(Path(directory) / "calibration.json", self.to_dict())
        if figures:
            save_figure(self.plot(), Path(directory) / "calibration.png")


def is_run_file(path: Path) -> bool:
    """Whether ``path`` is a run file (CSV with a ``t`` column and no ``duration``), not a schedule."""
    from ..common.errors import RunFileError
    from ..common.fileio import read_text

    if path.suffix.lower() != ".csv":
        return False
    for line in read_text(path, RunFileError, "run or schedule file").splitlines():
        if line.startswith("#") or not line.strip():
            continue
        header = [h.strip() for h in next(csv.reader([line]))]
        return "t" in header and "duration" not in header
    return False


def calibrate(source, params: Sequence[str], targets: Mapping[str, float | None], vehicle=None, *,
              at: float | None = None, bracket: tuple[float, float] | None = None, run: bool | None = None,
              effect_files: Sequence = ()) -> Calibration:
    """Find the parameter values that make the model match an observation (``odin-ocp calibrate``).

    Parameters
    ----------
    source : path, Schedule or Run
        A schedule (with target values), or a measured run whose samples of the target channels
        are matched.
    params : sequence of str
        Parameters adjusted (docs/spec.md section 10 names, e.g. ``drag.surge``).
    targets : dict
        State -> observed value (SI units, radians); for a run None takes the measured value.
    vehicle : Vehicle or path, optional
        Default: the shipped ODIN (for a run: the vehicle it records).
    at : float, optional
        Time of the observation, s (default: the end of the schedule, the run's last sample).
    bracket : (float, float), optional
        Interval holding the answer (one parameter).
    run : bool, optional
        ``source`` is a run file (default: told from its ``t`` column).
    effect_files : sequence of path
        User effect files (docs/spec.md section 11).

    Returns
    -------
    Calibration
        ``.values``, ``.result``; ``.summary()``, ``.to_dict()`` as the command prints and writes.

    Raises
    ------
    OdinError
        A missing file, or a target that is not a state.
    """
    from ..common.errors import OdinError
    from ..model.dynamics import OdinModel
    from ..model.schedule import Schedule, load_schedule
    from ..model.vehicle import load_vehicle
    from ..studies.calibrate import calibrate as calibrate_parameters, run_observation
    from ..validation.runs.run_file import Run, read_run

    recorded = source if isinstance(source, Run) else None
    if recorded is None and not isinstance(source, Schedule):
        path = Path(source)
        if not path.exists():
            raise OdinError(f"{path}: no such file")
        if run or (run is None and is_run_file(path)):
            recorded = read_run(path)
    x0, end_time = None, at
    if recorded is not None:
        chosen, _ = run_vehicle(vehicle, [recorded], effect_files)
        measured, end_time, x0 = run_observation(recorded, list(targets), at=at)
        # A value given overrides the measurement.
        targets = {k: (v if v is not None else measured[k]) for k, v in targets.items()}
        schedule = recorded.schedule(chosen)
        label = f"run {recorded.name} at t = {end_time:g} s"
    else:
        chosen = as_vehicle(vehicle, effect_files) or load_vehicle(None).with_effect_files(effect_files)
        schedule = source if isinstance(source, Schedule) else load_schedule(source)
        label = f"schedule {schedule.name}"
    model = OdinModel(chosen)
    result = calibrate_parameters(model, schedule, targets, list(params), x0=x0, end_time=end_time,
                                  bracket=bracket, source=label)
    return Calibration(result, label, chosen, model, schedule, x0)
