"""What a notebook sees of a run: its columns by name, a table, a figure, a summary.

:class:`RunViews` is the part of :class:`~odin_ocp.validation.runs.run_file.Run` that
docs/api.md describes: ``run["r"]`` (docs/spec.md section 5 units: m, deg, m/s, deg/s),
``run.to_pandas()``, ``run.plot()``, ``run.summary()`` and ``run.to_dict()``.
"""

from __future__ import annotations

import numpy as np

from ...model.thrusters import WRENCH_NAMES
from .columns import MEASURED_CHANNELS, THRUSTER_PREFIXES, display_scale, display_unit


class RunViews:
    """Columns, table, figure and summary of a run (mixed into ``Run``)."""

    #: The :class:`~odin_ocp.validation.runs.logs.assemble.ImportedRun` the run was imported from
    #: (:func:`odin_ocp.import_log`); None for a run read from its file.
    source_log = None
    #: The hidden truth of a synthetic run (:func:`odin_ocp.synthesize`: effects, seed, noise,
    #: ``true_states``); None for a measured run.
    truth = None

    def columns(self) -> dict[str, np.ndarray]:
        """Column name -> values per row, in run-file units (``t``, channels, inputs, other columns; NaN: no sample)."""
        columns = {"t": self.time}
        columns.update((c, self.measured[c] * display_scale(c)) for c in MEASURED_CHANNELS if c in self.measured)
        for family, prefix in THRUSTER_PREFIXES.items():
            block = getattr(self, family)
            if block is not None:
                columns.update((f"{prefix}{k + 1}", block[:, k]) for k in range(block.shape[1]))
        if self.wrench is not None:
            columns.update(zip(WRENCH_NAMES, self.wrench.T))
        if self.voltage is not None:
            columns["voltage"] = self.voltage
        columns.update(self.extra)  # columns the reader does not know (``depth_pressure``), as read
        return columns

    def __getitem__(self, name: str) -> np.ndarray:
        """One column by name, in run-file units (``run["r"]``: deg/s; ``run["t"]``: s)."""
        columns = self.columns()
        if name not in columns:
            raise KeyError(f"{name!r}: not a column of run {self.name} (columns: {' '.join(columns)})")
        return columns[name]

    def to_pandas(self):
        """A pandas.DataFrame, one row per sample time, a column per channel and input (run-file units)."""
        from ...common.series import data_frame

        return data_frame(self.columns())

    def to_dict(self) -> dict:
        """The run file as JSON: name, metadata and the columns (lists, NaN as None)."""
        return {"name": self.name, "metadata": dict(self.metadata),
                "columns": {n: [None if v != v else float(v) for v in values.tolist()]
                            for n, values in self.columns().items()}}

    def summary(self) -> str:
        """What ``odin-ocp import`` prints for an imported run; otherwise the run's channels and inputs."""
        if self.source_log is not None:
            from .logs.assemble import summary_lines

            return "\n".join(summary_lines(self.source_log))
        lines = [f"{self.name}: {len(self.time)} rows over {self.duration:.3f} s"]
        for channel in (c for c in MEASURED_CHANNELS if c in self.measured):
            count = int(np.count_nonzero(np.isfinite(self.measured[channel])))
            lines.append(f"  {channel:<6} {count:7d} samples  measured ({display_unit(channel)})")
        inputs = [f for f in ("thrusts", "volts", "pwm", "wrench") if getattr(self, f) is not None]
        lines.append(f"  inputs: {', '.join(inputs) or 'none'}")
        return "\n".join(lines)

    def plot(self, ax=None, channels=None):
        """The measured channels over time, one panel each (or all on ``ax``); returns the figure.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Draw every channel on this axes (default: a new figure, one panel per channel).
        channels : sequence of str, optional
            Channels drawn (default: every measured one).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ...common.plots import plt

        names = [c for c in (channels or MEASURED_CHANNELS) if c in self.measured]
        if ax is not None:
            for name in names:
                valid = np.isfinite(self[name])
                ax.plot(self.time[valid], self[name][valid], label=f"{name} ({display_unit(name)})")
            ax.set_xlabel("t (s)")
            ax.legend()
            return ax.figure
        fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.8 * len(names) + 0.6), sharex=True, squeeze=False)
        for name, panel in zip(names, axes[:, 0]):
            valid = np.isfinite(self[name])
            panel.plot(self.time[valid], self[name][valid], ".", markersize=2)
            panel.set_ylabel(f"{name} ({display_unit(name)})")
        axes[-1, 0].set_xlabel("t (s)")
        fig.suptitle(self.name)
        return fig
