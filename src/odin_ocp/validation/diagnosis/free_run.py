"""Free runs of a fitted model on whole runs: the fit % on runs fitted and on runs left out.

A fit over segments (multiple shooting) judges each segment from its own measured
start; what a model is for is the *free run*: the whole run simulated from its
measured initial state (attitude from the first samples, body rates from the first
0.1 s, nothing fitted). :func:`free_runs` gives, per run, the RMSE and fit % of the
nominal and the fitted model and whether the fitted one explains the run down to its
noise (the residual tests of :mod:`odin_ocp.validation.diagnosis.adequacy`): a run its
model fits far above the noise is never called explained. docs/spec.md section 7
(``validation``).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from .adequacy import adequacy
from ..fitting.residuals import RunResiduals
from ..runs.run_file import Run


def simulate_free(runs: Sequence[Run], vehicle: Vehicle, values: Mapping[str, float] | None = None,
                  noise: Mapping[str, float] | None = None, model: OdinModel | None = None,
                  channels: Sequence[str] | None = None) -> tuple[RunResiduals, list[np.ndarray]]:
    """Every run simulated free from its measured initial state with ``values`` on top of ``vehicle``.

    Returns
    -------
    residuals : RunResiduals
        The evaluator of the runs (its :meth:`~RunResiduals.rmse` and
        :meth:`~RunResiduals.fit_percent` read the predictions).
    poses : list of numpy.ndarray
        Per run, the predicted state at its samples.
    """
    residuals = RunResiduals(runs, vehicle, noise, model, channels=channels)
    theta = residuals.start([], dict(values or {}))
    _, _, poses = residuals.evaluate([], theta, jacobian=False, base=dict(values or {}))
    return residuals, poses


def free_runs(runs: Sequence[Run], vehicle: Vehicle, values: Mapping[str, float],
              noise: Mapping[str, float] | None = None, model: OdinModel | None = None,
              channels: Sequence[str] | None = None) -> list[dict]:
    """The docs/spec.md section 7 ``validation`` entries of ``runs``: nominal against fitted, free runs.

    Returns
    -------
    list of dict
        Per run: ``run``, ``baseline`` and ``final`` (``rmse``, ``fit_percent`` per channel,
        report units), ``explained`` (the fitted model at the run's noise in every
        channel compared), ``unexplained`` (the channels that are not, in words) and
        ``predictions`` (the nominal and the fitted free run, for the figures).
    """
    out = []
    for run in runs:
        before, before_poses = simulate_free([run], vehicle, None, noise, model, channels)
        after, after_poses = simulate_free([run], vehicle, values, noise, model, channels)
        compared = after.prepared[0].channels
        tests = adequacy([run], {run.name: after_poses[0]}, vehicle, noise, fitted=compared)
        out.append({
            "run": run.name,
            "baseline": {"rmse": before.rmse(before_poses)[0], "fit_percent": before.fit_percent(before_poses)},
            "final": {"rmse": after.rmse(after_poses)[0], "fit_percent": after.fit_percent(after_poses)},
            "explained": bool(tests.explained),
            "unexplained": [c.words() for c in tests.unexplained],
            "predictions": (before_poses[0], after_poses[0]),
        })
    return out


def table_lines(entries: Sequence[dict], title: str) -> list[str]:
    """The fit % of :func:`free_runs` entries as a table (nominal -> fitted, per channel)."""
    lines = [title]
    for entry in entries:
        cells = []
        for channel, after in entry["final"]["fit_percent"].items():
            before = entry["baseline"]["fit_percent"].get(channel, float("nan"))
            cells.append(f"{channel} {before:6.1f} -> {after:6.1f}")
        lines.append(f"  {entry['run']:16s} fit % " + "  ".join(cells)
                     + ("  explained" if entry["explained"] else "  not explained"))
    return lines
