"""What a notebook sees of a diagnosis (docs/api.md): its summary, report, table and figure.

:class:`DiagnosisViews` is mixed into :class:`~odin_ocp.validation.diagnosis.verdict.Diagnosis`;
:func:`rmse_figure` (``rmse_steps.png``, the error per channel after each added effect) lives
here, apart from :mod:`~odin_ocp.validation.diagnosis.figures`, so that the diagnosis draws it
without an import cycle.
"""

from __future__ import annotations

import numpy as np

from ..runs.run_file import MEASURED_CHANNELS, RATE_CHANNELS, VELOCITY_CHANNELS, display_unit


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
