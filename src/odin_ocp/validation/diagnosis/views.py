"""What a notebook sees of a diagnosis (docs/api.md): its summary, report, table and figure.

:class:`DiagnosisViews` is mixed into :class:`~odin_ocp.validation.diagnosis.verdict.Diagnosis`;
:func:`rmse_figure` (``rmse_steps.png``, the error per channel after each added effect) lives
here, apart from :mod:`~odin_ocp.validation.diagnosis.figures`, so that the diagnosis draws it
without an import cycle.

:func:`headline_lines` gives the first lines of the verdict, what a person reads before
anything else (docs/spec.md section 7): at most :data:`MAX_LINES` lines, in this order: whether
the fitted model predicts the runs left out better than the vehicle given (said first when it
does not), whether the runs are explained down to their noise, the model kept, the
cross-validation and validation numbers (free run, and the k-step horizon against holding the
measured value), the stretches left out, the channels not fitted, the file written and what is
still missing.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..runs.run_file import MEASURED_CHANNELS, RATE_CHANNELS, VELOCITY_CHANNELS, display_unit
from .cross_validation import SCORE_FLOOR


class DiagnosisViews:
    """Summary, report, table and figure of a diagnosis (mixed into ``Diagnosis``)."""

    def summary(self, written: str | None = None) -> str:
        """What ``odin-ocp diagnose`` prints: the verdict, then the table of candidates and selection."""
        return self.verdict(written) + "\n\n" + "\n".join(self.summary_lines())

    def to_dict(self, written: str | None = None) -> dict:
        """``diagnosis.json``: the docs/spec.md section 7 report (:meth:`report`)."""
        return self.report(written)

    def to_pandas(self):
        """A pandas.DataFrame, one row per run and channel: RMSE of the nominal and of the final model."""
        from ...common.series import data_frame

        rows = [{"run": run, "channel": c, "unit": display_unit(c), "rmse_nominal": rmse[c],
                 "rmse_fitted": self.final.run_rmse.get(run, {}).get(c, float("nan"))}
                for run, rmse in self.baseline.run_rmse.items() for c in MEASURED_CHANNELS if c in rmse]
        return data_frame(rows)

    def plot(self, ax=None):
        """``rmse_steps.png`` (returned): the error per channel after each added effect.

        With ``ax``: the RMSE of each channel, nominal and final model, as bars on that axes.
        """
        if ax is None:
            return rmse_figure(self)
        names = self._channels()
        x = np.arange(len(names))
        for offset, (label, fit) in zip((-0.2, 0.2), (("nominal", self.baseline), ("fitted", self.final))):
            ax.bar(x + offset, [fit.rmse.get(c, np.nan) for c in names], 0.4, label=label)
        ax.set_xticks(x, names)
        ax.set(ylabel="RMSE (m, deg, m/s, deg/s)", yscale="log")
        ax.legend()
        return ax.figure


def rmse_figure(diagnosis):
    """RMSE per channel after each added effect (position in m, attitude in deg)."""
    stages = [("nominal", diagnosis.baseline)]
    n_refined = len([n for n in diagnosis.refined if n in diagnosis.selected])
    if n_refined:
        # The refined block is one fit: one bar, not one per parameter.
        stages.append((f"+ {n_refined} refined", diagnosis.steps[n_refined - 1]))
    for effect, step in list(zip(diagnosis.selected, diagnosis.steps))[n_refined:]:
        stages.append(("+ " + effect.replace("_", " "), step))
    channels = [c for c in MEASURED_CHANNELS if c in diagnosis.baseline.rmse]
    groups = [("position", [c for c in channels if c in ("x", "y", "z")], "RMSE (m)"),
              ("attitude", [c for c in channels if c in ("phi", "theta", "psi")], "RMSE (deg)"),
              ("body velocity", [c for c in channels if c in VELOCITY_CHANNELS], "RMSE (m/s)"),
              ("body rates", [c for c in channels if c in RATE_CHANNELS], "RMSE (deg/s)")]
    groups = [g for g in groups if g[1]]
    from ...common.plots import plt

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
    # Below the panels, in columns: a long path of effects never squeezes the bars.
    handles, labels = axes[0, 0].get_legend_handles_labels()
    columns = min(len(labels), 6)
    rows = -(-len(labels) // columns)
    fig.legend(handles, labels, loc="lower center", ncol=columns, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06 * rows, 1, 1))
    return fig


#: Most lines a headline has.
MAX_LINES = 10
#: Stretches and channels named in a line before "and N more".
NAMED = 4


def _mean(entries: Sequence[dict], key: str, side: str | None = None, channels=None) -> float:
    """Mean clipped fit % over the entries' channels (``side``: "baseline"/"final", else the entry itself)."""
    values = []
    for entry in entries:
        cells = entry[side][key] if side else entry.get(key, {})
        for channel, value in cells.items():
            if (channels is None or channel in channels.get(entry["run"], cells)) and math.isfinite(value):
                values.append(min(100.0, max(SCORE_FLOOR, value)))
    return float(np.mean(values)) if values else math.nan


def _excited(diagnosis, entries: Sequence[dict]) -> dict[str, list[str]] | None:
    """Run -> its excited channels (None when the runs are not at hand)."""
    from .method import excited_channels

    if diagnosis.settings is None:
        return None
    out = {}
    for entry in entries:
        window = diagnosis.windows.get(entry["run"])
        if window is None:
            return None
        out[entry["run"]] = excited_channels(window.run, diagnosis.settings.vehicle, list(entry["final"]["fit_percent"]))
    return out


def _model_words(diagnosis) -> str:
    if not diagnosis.selected:
        return "the vehicle given, unchanged"
    refined = [n for n in diagnosis.refined]
    effects = [e for e in diagnosis.selected if e not in refined]
    parts = []
    if refined:
        parts.append(f"{len(refined)} refined ({', '.join(refined[:6])}{', ...' if len(refined) > 6 else ''})")
    if effects:
        parts.append("effects " + ", ".join(effects))
    return "the vehicle given with " + "; ".join(parts)


def headline_lines(diagnosis, written: str | None = None) -> list[str]:
    """The headline of ``diagnosis`` (see the module notes); ``written``: the file written, if any."""
    lines: list[str] = []
    validation = diagnosis.validation
    worse = False
    if validation:
        excited = _excited(diagnosis, validation)
        before = _mean(validation, "fit_percent", "baseline", excited)
        after = _mean(validation, "fit_percent", "final", excited)
        if diagnosis.selected and math.isfinite(after) and after < before:
            worse = True
            lines.append(f"WORSE: the fitted model predicts the {len(validation)} runs left out worse than the vehicle "
                         f"given (mean fit % {after:.1f} against {before:.1f}).")
    scored = diagnosis.cross_validation
    if scored and not worse:
        best, given = scored[diagnosis.cross_validation_chosen], scored[0]
        if diagnosis.cross_validation_chosen == 0:
            lines.append(f"No fitted model predicts runs left out of its fit better than the vehicle given "
                         f"(cross-validation by {diagnosis.cross_validation_kind}, mean fit % {given.score:.1f}): "
                         f"the answer is the vehicle given.")
        else:
            lines.append(f"The fitted model predicts runs left out of its fit better than the vehicle given: mean "
                         f"fit % {best.score:.1f} against {given.score:.1f} (cross-validation by "
                         f"{diagnosis.cross_validation_kind}, {diagnosis.cross_validation_folds} folds).")
    plural, verb, their = ("s", "are", "their") if len(diagnosis.runs) > 1 else ("", "is", "its")
    if diagnosis.explained:
        lines.append(f"The run{plural} fitted {verb} explained down to {their} noise.")
    else:
        bad = diagnosis.adequacy.unexplained if diagnosis.adequacy is not None else []
        worst = sorted(bad, key=lambda c: -c.ratio)[:3]
        named = ", ".join(f"{c.run} {c.channel} {c.ratio:.1f}x" for c in worst)
        lines.append(f"The run{plural} fitted {verb} NOT explained down to {their} noise: {len(bad)} channel(s) above it"
                     + (f" (worst: {named} the noise)" if named else "") + ".")
    lines.append(f"Model: {_model_words(diagnosis)}.")
    method = diagnosis.method
    if method is not None and method.kind == "logged" and method.selection == "bic" and diagnosis.selected:
        lines.append("One logged run (or day): its effects are chosen by BIC, which counts a filter's correlated "
                     "samples as evidence; judge the model on another run (--validate) before using it.")
    if diagnosis.per_run:  # one line for them all: the headline has ten
        lines.append("Per run: " + "; ".join(found.words() for found in diagnosis.per_run) + ".")
    if validation:
        excited = _excited(diagnosis, validation)
        before = _mean(validation, "fit_percent", "baseline", excited)
        after = _mean(validation, "fit_percent", "final", excited)
        horizon = _mean(validation, "horizon_fit_percent", None, excited)
        hold = _mean(validation, "hold_fit_percent", None, excited)
        explained = sum(1 for e in validation if e["explained"])
        lines.append(f"Validation on {len(validation)} run(s) left out: free-run fit % {after:.1f} (vehicle given "
                     f"{before:.1f}); {validation[0].get('horizon_s', 5.0):g}-s horizon {horizon:.1f} against "
                     f"{hold:.1f} holding the measured value; {explained} of {len(validation)} explained.")
    stretches = [(name, s) for name, w in diagnosis.windows.items() for s in w.left_out]
    if stretches:
        named = ", ".join(f"{name} {s.start:.1f}-{s.end:.1f} s ({', '.join(s.channels) if s.channels else s.kind})"
                          for name, s in stretches[:NAMED])
        more = f" and {len(stretches) - NAMED} more" if len(stretches) > NAMED else ""
        lines.append(f"Left out: {named}{more}.")
    distrusted = sorted({c for checks in diagnosis.sensor_checks for c in checks.distrusted})
    if distrusted and diagnosis.method is not None:
        runs = sum(1 for checks in diagnosis.sensor_checks if checks.distrusted)
        lines.append(f"Not fitted: {', '.join(distrusted)} of {runs} run(s), which the other channels contradict "
                     f"(sensor checks).")
    if written is not None:
        lines.append(f"Written: {written}.")
    elif diagnosis.selected and not diagnosis.final.success:
        lines.append(f"Nothing written: the final fit did not converge ({diagnosis.final.message or 'stopped'}); "
                     f"its values are the report's, not a vehicle file's.")
    elif diagnosis.selected and worse:
        lines.append("Nothing written: a model that predicts the runs left out worse is no answer.")
    elif diagnosis.selected:
        lines.append("Nothing written (the report only).")
    missing = _missing(diagnosis)
    if missing:
        lines.append(missing)
    return lines[:MAX_LINES]


def _missing(diagnosis) -> str:
    """What is still missing, in one line (empty when the runs are explained)."""
    if diagnosis.explained or diagnosis.adequacy is None:
        return ""
    follows = {}
    for channel in diagnosis.adequacy.unexplained:
        if channel.input_name and abs(channel.input_correlation) >= 0.5:
            follows.setdefault((channel.channel, channel.input_name), []).append(channel.run)
    if follows:
        (channel, source), runs = max(follows.items(), key=lambda item: len(item[1]))
        return (f"Still missing: physics no candidate covers; e.g. the {channel} residual follows the {source} "
                f"in {len(runs)} run(s).")
    return "Still missing: physics no candidate covers (the residuals are not white)."
