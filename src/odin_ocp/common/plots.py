"""Figures in the style of the seed paper (experimental solid, pre-theoretical
dotted, post-theoretical dashed), written atomically as PNG.

This is the one module that configures matplotlib: every stage's figures take
``plt`` from here (``from ..common.plots import plt``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import sys

import matplotlib

# Figures are written to files, never shown: the non-interactive backend, unless the
# caller (a notebook) has already chosen one by importing pyplot.
if "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .fileio import atomic_path  # noqa: E402
from .series import Series, is_planar  # noqa: E402,F401 (drawn here, built without matplotlib)

#: Line styles of the seed's figures.
SEED_STYLES = {"experimental": "-", "pre-theoretical": ":", "post-theoretical": "--"}

_POSE = (("x", "m", 0, 1.0), ("y", "m", 1, 1.0), ("z", "m", 2, 1.0),
         ("φ", "deg", 3, 180 / np.pi), ("θ", "deg", 4, 180 / np.pi), ("ψ", "deg", 5, 180 / np.pi))


#: Thruster lines drawn widest first, each with its own dashes, so that lines on top of
#: each other (thrusters 2 and 3 of a pure surge) all stay visible.
_THRUSTER_STYLES = ((4.0, "-"), (2.8, (0, (6, 2))), (1.8, (0, (3, 2, 1, 2))), (1.0, (0, (1, 1.5))))


def readable_limits(ax, values: np.ndarray, unit_floor: float = 1e-6) -> None:
    """Keep a panel whose data barely change from magnifying round-off into steps.

    Matplotlib stretches any range to fill the axis: 1e-17 N of allocation round-off
    then reads as a step. When the data span less than ``unit_floor`` times their size
    (and less than ``unit_floor`` absolute), the axis is centred on them with a span of
    at least 1 unit (or 20 % of their size).
    """
    finite = np.asarray(values, float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return
    low, high = float(finite.min()), float(finite.max())
    size = max(abs(low), abs(high))
    if high - low <= unit_floor * max(size, 1.0):
        middle = 0.0 if size < unit_floor else 0.5 * (low + high)
        half = max(0.5, 0.1 * abs(middle))
        ax.set_ylim(middle - half, middle + half)
        ax.ticklabel_format(axis="y", useOffset=False)


#: Points an axes may draw for a legend placed where it hides the least (matplotlib's
#: ``best``): it tests every point against every place (35 s for the legends of a
#: 1,000,000-sample run).
LEGEND_BEST_POINTS = 50_000


def legend_location(ax) -> str:
    """``"best"`` for an axes of at most :data:`LEGEND_BEST_POINTS` points, else ``"upper right"``."""
    points = sum(len(line.get_xdata()) for line in ax.get_lines())
    return "best" if points <= LEGEND_BEST_POINTS else "upper right"


def _points(ax, x: np.ndarray, y: np.ndarray, style, **kwargs) -> None:
    """``ax.plot`` that still shows a single sample (a marker instead of an invisible line)."""
    if len(x) < 2 and kwargs.get("marker") is None:
        kwargs["marker"] = "o"
    ax.plot(x, y, style, **kwargs)


def axes_of(ax=None):
    """``(figure, ax)``: ``ax`` and its figure, or a new figure with one axes when ``ax`` is None
    (what every result's ``.plot(ax=None)`` shares, docs/api.md)."""
    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(figsize=(8, 4))
    return fig, ax


def save_figure(fig, path: str | Path, dpi: int = 110, tight: bool = True) -> Path:
    """Save ``fig`` as PNG atomically and close it.

    ``tight=False`` for a figure already laid out (:func:`fixed_layout`): ``bbox_inches="tight"``
    draws the whole figure twice, once to measure it.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight" if tight else None)
    plt.close(fig)
    return path


def fixed_layout(fig, left: float = 0.8, right: float = 0.15, top: float = 0.2, bottom: float = 0.55,
                 wspace: float = 0.3, hspace: float = 0.2) -> None:
    """Margins in inches (the labels' size does not scale with the figure), gaps as
    fractions of a panel. A fixed layout instead of ``tight_layout``, which draws every
    text once more to measure it (a quarter of a figure's time); the margins fit tick
    labels of up to seven characters."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(left=left / width, right=1 - right / width, top=1 - top / height,
                        bottom=bottom / height, wspace=wspace, hspace=hspace)


def states_figure(series: Sequence[Series], wrench_time: np.ndarray | None = None,
                  wrench: np.ndarray | None = None, title: str = ""):
    """The six pose channels over time, and the body wrench, as in the seed's Figs. 2-3."""
    rows = 3 if wrench is not None else 2
    fig, axes = plt.subplots(rows, 3, figsize=(12, 3.0 * rows), sharex=True)
    for k, (name, unit, column, scale) in enumerate(_POSE):
        ax = axes[k // 3, k % 3]
        shown = []
        for s in series:
            values = s.states[:, column] * scale
            mask = np.isfinite(values)
            _points(ax, s.time[mask], values[mask], s.style, color=s.color, marker=s.marker,
                    markersize=2 if mask.sum() > 1 else 5, label=s.label)
            shown.append(values[mask])
        readable_limits(ax, np.concatenate(shown) if shown else np.array([]))
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(alpha=0.3)
    if wrench is not None:
        labels = (("F1", "F2", "F3"), ("τ1", "τ2", "τ3"))
        for j, (group, unit) in enumerate(zip(labels, ("N", "N m"))):
            ax = axes[2, j]
            for i, lab in enumerate(group):
                width, dashes = _THRUSTER_STYLES[i]
                ax.step(wrench_time, wrench[:, 3 * j + i], where="post", label=lab, lw=width * 0.6,
                        linestyle=dashes)
            readable_limits(ax, wrench[:, 3 * j:3 * j + 3])
            ax.set_ylabel(f"wrench ({unit})")
            ax.legend(fontsize=8, loc=legend_location(ax))
            ax.grid(alpha=0.3)
            ax.set_xlabel("t (s)")
        # The sixth panel holds the legend of the trajectories; the panel above it shows
        # its own time axis.
        axes[2, 2].axis("off")
        axes[1, 2].tick_params(labelbottom=True)
        axes[1, 2].set_xlabel("t (s)")
    for ax in axes[-1, :]:
        ax.set_xlabel("t (s)")
    if len(series) > 1 or series[0].label:
        if wrench is not None:
            handles, labels = axes[0, 0].get_legend_handles_labels()
            axes[2, 2].legend(handles, labels, loc="center", fontsize=9, frameon=False)
        else:
            axes[0, 0].legend(fontsize=8, loc=legend_location(axes[0, 0]))
    if title:
        fig.suptitle(title)
    fixed_layout(fig, top=0.5 if title else 0.2, hspace=0.12 if wrench is None else 0.25)
    return fig


def xy_figure(series: Sequence[Series], title: str = "", marks: np.ndarray | None = None):
    """x-y path (x up the page, as the seed's Figs. 4-5 draw y against x)."""
    fig, ax = plt.subplots(figsize=(6, 5))
    for s in series:
        mask = np.isfinite(s.states[:, 0]) & np.isfinite(s.states[:, 1])
        _points(ax, s.states[mask, 0], s.states[mask, 1], s.style, color=s.color, marker=s.marker,
                markersize=2 if mask.sum() > 1 else 5, label=s.label)
    if marks is not None:
        ax.plot(marks[:, 0], marks[:, 1], "k+", markersize=10, label="targets")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc=legend_location(ax))
    if title:
        ax.set_title(title)
    fixed_layout(fig, top=0.4 if title else 0.2)
    return fig


def thrusts_figure(time: np.ndarray, thrusts: np.ndarray, limits: tuple[np.ndarray, np.ndarray] | None = None,
                   title: str = "", groups: list[tuple[str, list[int]]] | None = None):
    """Every thruster's command over time, at most four thrusters a panel.

    ``groups``: the panels as ``[(name, thruster indices)]``, e.g. the vehicle's horizontal and
    vertical thrusters (:func:`odin_ocp.model.thrusters.thruster_groups`); without them, thrusters
    1-4, 5-8, ...
    """
    n = thrusts.shape[1]
    if groups is None:
        groups = [(f"thrusters {k + 1}-{min(k + 4, n)}" if min(k + 4, n) > k + 1 else f"thruster {k + 1}",
                   list(range(k, min(k + 4, n)))) for k in range(0, n, 4)]
    names = [name for name, _ in groups]
    groups = [members for _, members in groups]
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 2.5 * max(len(groups), 2)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for group, ax in zip(groups, axes):
        for k, i in enumerate(group):
            width, dashes = _THRUSTER_STYLES[k]
            ax.step(time, thrusts[:, i], where="post", label=f"γ{i + 1}", lw=width, linestyle=dashes,
                    alpha=0.85)
        readable_limits(ax, thrusts[:, list(group)])
        if limits is not None:
            ax.axhline(max(limits[0][list(group)]), color="k", lw=0.5, ls="--")
            ax.axhline(-max(limits[1][list(group)]), color="k", lw=0.5, ls="--")
        ax.set_ylabel("thrust (N)")
        ax.legend(fontsize=8, ncol=4, loc=legend_location(ax))
        ax.grid(alpha=0.3)
    for ax, name in zip(axes, names):
        ax.set_title(name)
    if title:
        axes[0].set_title(f"{title}: {names[0]}")
    axes[-1].set_xlabel("t (s)")
    fixed_layout(fig, top=0.35, hspace=0.3)
    return fig


