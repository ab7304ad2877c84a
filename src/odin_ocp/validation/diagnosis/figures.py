"""Figures of a diagnosis: the error after each added effect, the runs before and after."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ...common.fileio import write_json, write_text
from ...common.plots import Series, plt, save_figure, states_figure, xy_figure
from ..comparison.compare import measured_matrix
from ..comparison.panels import channels_figure, is_pose_run
from ..runs.checks import split_at_gaps
from ..runs.run_file import RATE_CHANNELS, VELOCITY_CHANNELS, Run
from .stages import diagnosis_stages, model_label  # noqa: F401 (the figures' labels)
from .verdict import Diagnosis, channel_names


def rmse_figure(diagnosis: Diagnosis):
    """RMSE per channel after each added effect (position in m, attitude in deg)."""
    stages = diagnosis_stages(diagnosis)
    channels = channel_names(diagnosis.baseline.rmse)
    groups = [("position", [c for c in channels if c in ("x", "y", "z")], "RMSE (m)"),
              ("attitude", [c for c in channels if c in ("phi", "theta", "psi")], "RMSE (deg)"),
              ("body velocity", [c for c in channels if c in VELOCITY_CHANNELS], "RMSE (m/s)"),
              ("body rates", [c for c in channels if c in RATE_CHANNELS], "RMSE (deg/s)")]
    groups = [g for g in groups if g[1]]
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 3.8), squeeze=False)
    width = 0.8 / len(stages)
    for ax, (title, names, unit) in zip(axes[0], groups):
        x = np.arange(len(names))
        for i, (label, fit) in enumerate(stages):
            ax.bar(x + (i - (len(stages) - 1) / 2) * width, [fit.rmse[c] for c in names], width, label=label)
        ax.set_xticks(x, names)
        ax.set_ylabel(unit)
        ax.set_yscale("log")
        ax.set_title(f"{title}: error after each added effect")
        ax.grid(alpha=0.3, axis="y")
    # One legend below the panels, over none of the bars.
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06 * (1 + (len(labels) - 1) // 4), 1, 1))
    return fig


def trajectory_figures(diagnosis: Diagnosis, runs: Sequence[Run]) -> dict[str, object]:
    """Per run: measured (solid markers) against the nominal (dotted) and the final model (dashed)."""
    figures = {}
    free = {e["run"]: e["predictions"] for e in diagnosis.estimation + diagnosis.validation}
    for run in runs:
        measured = measured_matrix(run)
        t = run.time - run.time[0]
        if run.name in free:  # fitted over segments, or left out: the free runs
            before, after = (_states(p) for p in free[run.name])
        elif run.name in diagnosis.final.predictions:
            before = _states(diagnosis.baseline.predictions[run.name])
            after = _states(diagnosis.final.predictions[run.name])
        else:
            continue
        label = model_label(diagnosis)
        series = [Series("measured", t, measured, style="-", marker="."),
                  Series("nominal model (start pose fitted)", t, before, style=":"),
                  Series(f"with {label}", t, after, style="--")]
        title = f"{run.name}: before and after the diagnosis"
        figures[run.name] = (states_figure(series, title=title) if is_pose_run(run.channels)
                             else channels_figure(series, run.channels, title=title))
    return figures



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
        series += [Series(f"{run.name} measured", t, measured, style="", marker="."),
                   Series("nominal model", t, before, style=":"),
                   Series("after diagnosis", t, after, style="--")]
    return xy_figure(series)


def write_diagnosis(diagnosis: Diagnosis, runs: Sequence[Run], directory) -> list[str]:
    """Write ``diagnosis.json``, ``verdict.txt`` and the figures into ``directory``."""
    directory = Path(directory)
    runs, _ = split_at_gaps(runs)  # the parts the diagnosis fitted
    written = []
    write_json(directory / "diagnosis.json", diagnosis.report())
    write_text(directory / "verdict.txt", diagnosis.verdict() + "\n\n" + "\n".join(diagnosis.summary_lines()) + "\n")
    save_figure(rmse_figure(diagnosis), directory / "rmse_steps.png")
    written += ["diagnosis.json", "verdict.txt", "rmse_steps.png"]
    for name, fig in trajectory_figures(diagnosis, runs).items():
        save_figure(fig, directory / f"trajectories_{name}.png")
        written.append(f"trajectories_{name}.png")
    if any("x" in r.measured and "y" in r.measured for r in runs):
        save_figure(paths_figure(diagnosis, runs), directory / "xy.png")
        written.append("xy.png")
    return written

