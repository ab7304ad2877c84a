"""Figures of a diagnosis: the error after each added effect, the runs before and after."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ...common.fileio import write_json, write_text
from ...common.plots import Series, save_figure, states_figure, xy_figure
from ..comparison.compare import measured_matrix
from ..comparison.panels import channels_figure, channels_legend, is_pose_run
from ..runs.checks import split_at_gaps
from ..runs.run_file import Run
from .views import rmse_figure  # noqa: F401 (re-exported)
from .verdict import Diagnosis


def trajectory_figures(diagnosis: Diagnosis, runs: Sequence[Run]) -> dict[str, object]:
    """Per run: measured (solid markers) against the nominal (dotted) and the final model (dashed)."""
    figures = {}
    free = {e["run"]: e["predictions"] for e in diagnosis.estimation + diagnosis.validation}
    for run in runs:
        measured = measured_matrix(run)
        t = run.time - run.time[0]
        window = diagnosis.windows.get(run.name)
        # Predictions cover the part of the run the model was asked to explain.
        tp = (window.run.time - run.time[0]) if window is not None else t
        if run.name in free:  # fitted over segments, or left out: the free runs
            before, after = (_states(p) for p in free[run.name])
        elif run.name in diagnosis.final.predictions:
            before = _states(diagnosis.baseline.predictions[run.name])
            after = _states(diagnosis.final.predictions[run.name])
        else:
            continue
        if len(tp) != len(after):
            continue  # a run cut at its pauses: its parts are drawn under their own names
        label = _model_label(diagnosis)
        series = [Series("measured", t, measured, style="-", marker="."),
                  Series("nominal model (start pose fitted)", tp, before, style=":"),
                  Series(f"with {label}", tp, after, style="--")]
        title = f"{run.name}: before and after the diagnosis"
        fig = (states_figure(series, title=title) if is_pose_run(run.channels)
               else channels_figure(series, run.channels, title=title))
        if window is not None:
            _shade_left_out(fig, window, float(run.time[0]))
        figures[run.name] = fig
    return figures


def _model_label(diagnosis: Diagnosis) -> str:
    """The final model in a few words (a long list of refined parameters is counted, not listed)."""
    refined = [n for n in diagnosis.refined if n in diagnosis.selected]
    effects = [e for e in diagnosis.selected if e not in refined]
    parts = ([f"{len(refined)} refined parameters"] if refined else []) + effects
    return " + ".join(parts) if parts else "nominal (nothing selected)"


def _shade_left_out(fig, window, t0: float) -> None:
    """Grey bands over the stretches left out (docs/spec.md section 7 ``left_out``), labelled once."""
    labelled = False
    kinds = ", ".join(dict.fromkeys(stretch.kind for stretch in window.left_out))
    for stretch in window.left_out:
        for ax in fig.axes:
            if not ax.has_data():
                continue
            if stretch.kind == "channel" and stretch.channels and \
                    not any(c in (ax.get_ylabel() or "") for c in stretch.channels):
                continue
            ax.axvspan(stretch.start - t0, stretch.end - t0, color="0.85", zorder=0,
                       label=None if labelled else f"left out ({kinds})")
            labelled = True
    data = [ax for ax in fig.axes if ax.has_data()]
    if labelled and data:
        channels_legend(fig, data[0])  # the bands are named beside the lines


def _states(predicted: np.ndarray) -> np.ndarray:
    """A prediction as the 12 states the figures draw (a pose-only prediction padded with NaN)."""
    out = np.full((len(predicted), 12), np.nan)
    out[:, :predicted.shape[1]] = predicted
    return out


def paths_figure(diagnosis: Diagnosis, runs: Sequence[Run]):
    """The x-y path of every run: measured, nominal and final model."""
    series = []
    for run in runs:
        if "x" not in run.measured or "y" not in run.measured:
            continue
        t = run.time - run.time[0]
        measured = np.full((len(t), 12), np.nan)
        measured[:, 0], measured[:, 1] = run.measured["x"], run.measured["y"]
        if run.name not in diagnosis.final.predictions:
            continue
        before = _states(diagnosis.baseline.predictions[run.name])
        after = _states(diagnosis.final.predictions[run.name])
        first = not series
        # The models' styles are named once: a legend of every run's three lines fills the figure.
        series += [Series(f"{run.name} measured", t, measured, style="", marker="."),
                   Series("nominal model" if first else "_nolegend_", t, before, style=":"),
                   Series("after diagnosis" if first else "_nolegend_", t, after, style="--")]
    return xy_figure(series)


def write_diagnosis(diagnosis: Diagnosis, runs: Sequence[Run], directory, vehicle_file: str | None = None) -> list[str]:
    """Write ``diagnosis.json``, ``verdict.txt`` and the figures into ``directory``.

    ``vehicle_file``: the fitted vehicle file the command writes beside them (named in the headline).
    """
    directory = Path(directory)
    runs, _ = split_at_gaps(runs)  # the parts the diagnosis fitted
    written = []
    write_json(directory / "diagnosis.json", diagnosis.report(vehicle_file))
    write_text(directory / "verdict.txt",
               diagnosis.verdict(vehicle_file) + "\n\n" + "\n".join(diagnosis.summary_lines()) + "\n")
    save_figure(rmse_figure(diagnosis), directory / "rmse_steps.png")
    written += ["diagnosis.json", "verdict.txt", "rmse_steps.png"]
    for name, fig in trajectory_figures(diagnosis, runs).items():
        save_figure(fig, directory / f"trajectories_{name}.png")
        written.append(f"trajectories_{name}.png")
    if any("x" in r.measured and "y" in r.measured for r in runs):
        save_figure(paths_figure(diagnosis, runs), directory / "xy.png")
        written.append("xy.png")
    return written

