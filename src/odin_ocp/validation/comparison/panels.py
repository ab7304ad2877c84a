"""Figures of the channels a run measures: one panel per channel, grouped in rows.

A run from a real vehicle may hold any subset of the twelve states (depth, attitude
and body rates from a gyro, no x and y). The seed-style figure of
:func:`odin_ocp.common.plots.states_figure` always draws the six pose panels; runs that
measure exactly those keep it, every other run gets these panels: its position and
attitude channels, then a row of body velocities, then a row of body rates.
"""

from __future__ import annotations

import textwrap
from typing import Sequence

import numpy as np

from ...common.plots import Series, legend_location, plt, readable_limits
from ..runs.run_file import MEASURED_CHANNELS, POSE_CHANNELS, RATE_CHANNELS, VELOCITY_CHANNELS, display_scale, \
    display_unit

_SYMBOLS = {"phi": "φ", "theta": "θ", "psi": "ψ"}


def panel_rows(channels: Sequence[str]) -> list[list[str]]:
    """The channels in rows of at most three: position and attitude, velocities, rates."""
    channels = [c for c in MEASURED_CHANNELS if c in channels]
    rows: list[list[str]] = []
    for group in (POSE_CHANNELS, VELOCITY_CHANNELS, RATE_CHANNELS):
        members = [c for c in channels if c in group]
        rows += [members[k:k + 3] for k in range(0, len(members), 3)]
    return rows


def is_pose_run(channels: Sequence[str]) -> bool:
    """Whether a run measures exactly the six pose channels (the seed's figure fits it)."""
    return tuple(c for c in MEASURED_CHANNELS if c in channels) == POSE_CHANNELS


def channel_axes(channels: Sequence[str], height: float = 2.6):
    """A figure with one axis per channel: ``(fig, {channel: ax})``; unused cells are hidden."""
    rows = panel_rows(channels)
    fig, axes = plt.subplots(len(rows), 3, figsize=(12, height * len(rows)), sharex=True, squeeze=False)
    found = {}
    for i, row in enumerate(rows):
        for k in range(3):
            if k < len(row):
                found[row[k]] = axes[i, k]
            else:
                axes[i, k].axis("off")
        for k in range(len(row)):
            # The lowest panel of each column shows the time axis.
            if i == len(rows) - 1 or k >= len(rows[i + 1]):
                axes[i, k].tick_params(labelbottom=True)
                axes[i, k].set_xlabel("t (s)")
    return fig, found


def channels_figure(series: Sequence[Series], channels: Sequence[str], title: str = ""):
    """Each measured channel over time for every series (columns of ``Series.states`` in state order)."""
    fig, axes = channel_axes(channels)
    for channel, ax in axes.items():
        j = MEASURED_CHANNELS.index(channel)
        scale = display_scale(channel)
        shown = []
        for s in series:
            values = s.states[:, j] * scale
            mask = np.isfinite(values)
            ax.plot(s.time[mask], values[mask], s.style if len(values[mask]) > 1 else "o", color=s.color,
                    marker=s.marker, markersize=2 if mask.sum() > 1 else 5, label=s.label)
            shown.append(values[mask])
        readable_limits(ax, np.concatenate(shown) if shown else np.array([]))
        ax.set_ylabel(f"{_SYMBOLS.get(channel, channel)} ({display_unit(channel)})")
        ax.grid(alpha=0.3)
    first = next(iter(axes.values()))
    if len(series) > 1 or series[0].label:
        channels_legend(fig, first)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


#: Characters of a legend entry per line: a model named by its effects runs to a hundred.
LEGEND_WIDTH = 42


def channels_legend(fig, source) -> None:
    """The legend of ``source``'s lines (and bands) in a panel the channels leave empty, or
    inside ``source`` when none is; long entries are wrapped so that it fits either way.
    Called again after more labelled artists are drawn, it replaces the first."""
    handles, labels = source.get_legend_handles_labels()
    for ax in fig.axes:  # a band drawn on another panel only (one channel's stretch)
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    if not handles:
        return
    labels = [textwrap.fill(label, LEGEND_WIDTH) for label in labels]
    for ax in fig.axes:
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    spare = [ax for ax in fig.axes if not ax.axison]
    if spare:
        spare[0].legend(handles, labels, loc="center", fontsize=9, frameon=False)
    else:
        source.legend(handles, labels, fontsize=8, loc=legend_location(source))
