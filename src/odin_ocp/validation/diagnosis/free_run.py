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
from ..runs.checks import MIN_SAMPLES, run_part
from ..runs.run_file import MEASURED_CHANNELS, Run

#: Prediction horizon of ``horizon_fit_percent``, s (docs/spec.md section 7).
HORIZON_S = 5.0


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
    # Scored on every sample, as compare scores a run: one simulation, no Jacobian to spare.
    residuals = RunResiduals(runs, vehicle, noise, model, channels=channels, joined=False)
    theta = residuals.start([], dict(values or {}))
    _, _, poses = residuals.evaluate([], theta, jacobian=False, base=dict(values or {}))
    return residuals, poses


def horizon_rows(run: Run, horizon: float = HORIZON_S) -> list[np.ndarray]:
    """The row ranges of ``run`` cut every ``horizon`` s from its start (the last piece may be shorter).

    A piece of fewer than :data:`~odin_ocp.validation.runs.checks.MIN_SAMPLES` samples
    joins the one before.
    """
    time = np.asarray(run.time, float) - float(run.time[0])
    piece = np.floor(time / horizon + 1e-9).astype(int)
    cuts = [0] + [int(i) for i in np.flatnonzero(np.diff(piece)) + 1] + [len(time)]
    rows = [np.arange(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    merged: list[np.ndarray] = []
    for r in rows:
        if merged and len(r) < MIN_SAMPLES:
            merged[-1] = np.concatenate([merged[-1], r])
        else:
            merged.append(r)
    return merged


def horizon_fit(run: Run, vehicle: Vehicle, values: Mapping[str, float] | None = None,
                noise: Mapping[str, float] | None = None, model: OdinModel | None = None,
                channels: Sequence[str] | None = None, horizon: float = HORIZON_S
                ) -> tuple[dict[str, float], dict[str, float]]:
    """The k-step prediction fit % of a model and of holding the measured value (docs/spec.md section 7).

    The run is cut every ``horizon`` s; each piece is simulated from its own measured
    state (the start of a piece in motion read off a line through its first samples),
    and the predictions of all pieces together are scored as the free run is:
    100 (1 - |y - yhat| / |y - mean(y)|) per channel over the whole run, ``mean`` the
    whole run's. The hold prediction keeps each piece's starting value over the piece:
    the number a prediction must beat to mean anything.

    Returns
    -------
    horizon_fit_percent, hold_fit_percent : dict
        Channel -> fit % (NaN for a channel that never moves).
    """
    pieces = []
    for k, rows in enumerate(horizon_rows(run, horizon), start=1):
        part = run_part(run, rows, f"{run.name}_h{k}")
        if k > 1:
            part.metadata["segment_of"] = run.name  # starts in motion: a line through its first samples
        pieces.append(part)
    residuals, poses = simulate_free(pieces, vehicle, values, noise, model, channels)
    errors: dict[str, list[np.ndarray]] = {}
    holds: dict[str, list[np.ndarray]] = {}
    targets: dict[str, list[np.ndarray]] = {}
    for pr, pose in zip(residuals.prepared, poses):
        difference = pr.difference(pose[pr.cols, pr.rows])
        start = np.concatenate([pr.initial_pose, pr.initial_velocity])
        for channel in pr.channels:
            row = MEASURED_CHANNELS.index(channel)
            mine = pr.rows == row
            if not mine.any():
                continue
            errors.setdefault(channel, []).append(difference[mine])
            holds.setdefault(channel, []).append(start[row] - pr.targets[mine])
            targets.setdefault(channel, []).append(pr.targets[mine])
    predicted, held = {}, {}
    for channel in (c for c in MEASURED_CHANNELS if c in targets):
        y = np.concatenate(targets[channel])
        spread = float(np.sqrt(np.sum((y - y.mean()) ** 2)))
        for out, parts in ((predicted, errors), (held, holds)):
            e = np.concatenate(parts[channel])
            out[channel] = 100.0 * (1.0 - float(np.sqrt(e @ e)) / spread) if spread > 1e-9 else float("nan")
    return predicted, held


def free_runs(runs: Sequence[Run], vehicle: Vehicle, values: Mapping[str, float],
              noise: Mapping[str, float] | None = None, model: OdinModel | None = None,
              channels: Sequence[str] | None = None, horizon: float = HORIZON_S) -> list[dict]:
    """The docs/spec.md section 7 ``validation`` entries of ``runs``: nominal against fitted, free runs.

    Returns
    -------
    list of dict
        Per run: ``run``, ``baseline`` and ``final`` (``rmse``, ``fit_percent`` and
        ``horizon_fit_percent`` per channel, report units), ``horizon_s``, ``horizon_fit_percent``
        (the fitted model's, :func:`horizon_fit`), ``hold_fit_percent``, ``explained`` (the fitted model at the run's noise in every
        channel compared), ``unexplained`` (the channels that are not, in words) and
        ``predictions`` (the nominal and the fitted free run, for the figures).
    """
    out = []
    for run in runs:
        before, before_poses = simulate_free([run], vehicle, None, noise, model, channels)
        after, after_poses = simulate_free([run], vehicle, values, noise, model, channels)
        compared = after.prepared[0].channels
        tests = adequacy([run], {run.name: after_poses[0]}, vehicle, noise, fitted=compared)
        horizon_before, hold = horizon_fit(run, vehicle, None, noise, model, channels, horizon)
        horizon_after, _ = horizon_fit(run, vehicle, values, noise, model, channels, horizon)
        out.append({
            "run": run.name,
            "baseline": {"rmse": before.rmse(before_poses)[0], "fit_percent": before.fit_percent(before_poses),
                         "horizon_fit_percent": horizon_before},
            "final": {"rmse": after.rmse(after_poses)[0], "fit_percent": after.fit_percent(after_poses),
                      "horizon_fit_percent": horizon_after},
            "horizon_s": horizon,
            "horizon_fit_percent": horizon_after,
            "hold_fit_percent": hold,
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
