"""Reading a switching structure off a direct solution.

Each control channel (a thruster, or a boxed wrench component) of the direct solution is
classified interval by interval: at its upper bound ``U``, at its lower bound ``L``, at
zero ``Z`` or in between ``I`` (within 2 % of the channel's range). Runs of one class
shorter than the minimum dwell time are merged into their longer neighbour, then equal
neighbours are joined (:func:`read_structure`). The union of every channel's run
boundaries cuts the horizon into global arcs; on each arc a channel is at a bound, at
zero, or at a free level (one level per interior run of that channel).

With the thrusters on a 6-DOF problem the arcs come instead from a least-squares
piecewise-constant fit of each thruster (:func:`fitted_structure`): at most
``max_switchings + 1`` pieces per thruster, placed by dynamic programming where its direct
control changes most, so a chattering singular arc (a thruster holding the pitch) gets
pieces at its mean rather than being merged away. Pure motions with thrusters fix the most
typical direct control on each arc (:func:`mean_structure`).

:mod:`odin_ocp.design.switching.schedule` optimises the durations and levels of a structure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Class tolerance, fraction of a channel's range.
CLASS_TOLERANCE = 0.02


@dataclass
class Structure:
    """A fixed arc sequence.

    Attributes
    ----------
    boundaries : list of int
        Interval indices where global arcs start (first 0), plus N at the end.
    classes : list of list of str
        ``classes[arc][channel]`` in ``U L Z I``.
    level_index : list of list of int
        For ``I`` entries, the index of the free level (shared over one run), else -1.
    level_guess : list of float
        Initial scaled level of each free level.
    min_dwell : float
    fixed : list of numpy.ndarray or None
        Per arc, fixed scaled controls (one of the direct controls of the arc) instead of
        bounds and levels. Used for pure motions with thrusters, where every direct control
        holds the other degrees of freedom exactly.
    """

    boundaries: list
    classes: list
    level_index: list
    level_guess: list
    min_dwell: float
    fixed: list | None = None

    @property
    def n_arcs(self) -> int:
        return len(self.boundaries) - 1

    @property
    def max_changes(self) -> int:
        """Most command changes any channel can make over the arcs (before optimising)."""
        if self.n_arcs < 2:
            return 0
        changes = [sum((self.classes[a][i], self.level_index[a][i]) != (self.classes[a + 1][i], self.level_index[a + 1][i])
                       for a in range(self.n_arcs - 1)) for i in range(len(self.classes[0]))]
        return max(changes)



# ------------------------------------------------------------- structure
def classify(scaled: np.ndarray, zero: np.ndarray) -> np.ndarray:
    """Class letters (N, n_channels) of scaled controls in [-1, 1]; ``zero`` is 0 N scaled."""
    tol = 2 * CLASS_TOLERANCE
    out = np.full(scaled.shape, "I", dtype="<U1")
    out[np.abs(scaled - zero) < tol] = "Z"
    out[scaled >= 1 - tol] = "U"
    out[scaled <= -1 + tol] = "L"
    return out


def _runs(labels: np.ndarray) -> list[list]:
    """[[label, start, stop], ...] of consecutive equal labels."""
    runs = []
    for k, lab in enumerate(labels):
        if runs and runs[-1][0] == lab:
            runs[-1][2] = k + 1
        else:
            runs.append([lab, k, k + 1])
    return runs


def _merge_short(runs: list[list], min_len: int) -> list[list]:
    runs = [list(r) for r in runs]
    # Neighbouring short runs of different classes are chattering around a singular
    # arc: they become one interior run (a free level) first.
    coalesced = []
    for r in runs:
        short = r[2] - r[1] < min_len
        if short and coalesced and coalesced[-1][3]:
            last = coalesced[-1]
            if last[0] != r[0]:
                last[0] = "I"
            last[2] = r[2]
        else:
            coalesced.append([r[0], r[1], r[2], short])
    runs = [r[:3] for r in coalesced]
    runs = _join_equal(runs)
    while len(runs) > 1:
        lengths = [r[2] - r[1] for r in runs]
        short = [i for i, n in enumerate(lengths) if n < min_len]
        if not short:
            break
        i = min(short, key=lambda j: lengths[j])
        # Give the short run to its longer neighbour.
        if i == 0:
            j = 1
        elif i == len(runs) - 1:
            j = i - 1
        else:
            j = i - 1 if lengths[i - 1] >= lengths[i + 1] else i + 1
        runs[j][1] = min(runs[j][1], runs[i][1])
        runs[j][2] = max(runs[j][2], runs[i][2])
        del runs[i]
        runs = _join_equal(runs)
    return runs


def _join_equal(runs: list[list]) -> list[list]:
    joined = [runs[0]]
    for r in runs[1:]:
        if r[0] == joined[-1][0] and r[0] != "I":
            joined[-1][2] = r[2]
        else:
            joined.append(r)
    return joined


def read_structure(scaled: np.ndarray, zero: np.ndarray, interval: float, min_dwell: float,
                   all_free: bool = False, max_changes: int | None = None) -> Structure:
    """The arc structure of scaled direct controls (N, n_channels); see the module docstring.

    With ``max_changes``, a channel whose runs would change more often than that gets a
    longer dwell of its own (the other channels keep theirs).
    """
    n, n_ch = scaled.shape
    labels = classify(scaled, zero)
    min_len = max(1, int(math.ceil(min_dwell / interval - 1e-9)))
    channel_runs = []
    for i in range(n_ch):
        length = min_len
        runs = _merge_short(_runs(labels[:, i]), length)
        while max_changes is not None and len(runs) - 1 > max_changes and length < n:
            length = max(length + 1, int(length * 1.2))
            runs = _merge_short(_runs(labels[:, i]), length)
        channel_runs.append(runs)
    if all_free:
        # Same arcs, but every run at a free level (bounded by the channel's limits).
        for runs in channel_runs:
            for r in runs:
                r[0] = "I"
    cuts = sorted({r[1] for runs in channel_runs for r in runs} | {n})
    classes, level_index, level_guess = [], [], []
    run_level = {}
    for a in range(len(cuts) - 1):
        start = cuts[a]
        row_c, row_l = [], []
        for i, runs in enumerate(channel_runs):
            run = next(r for r in runs if r[1] <= start < r[2])
            row_c.append(run[0])
            if run[0] == "I":
                key = (i, run[1])
                if key not in run_level:
                    run_level[key] = len(level_guess)
                    level_guess.append(float(np.mean(scaled[run[1]:run[2], i])))
                row_l.append(run_level[key])
            else:
                row_l.append(-1)
        classes.append(row_c)
        level_index.append(row_l)
    return Structure(cuts, classes, level_index, level_guess, min_dwell)


def piecewise_fit(values: np.ndarray, max_pieces: int, min_len: int) -> list[tuple[float, list[int]]]:
    """Least-squares piecewise-constant fits of one channel with 1..``max_pieces`` pieces.

    Dynamic programming over the cut positions (each piece at least ``min_len`` intervals):
    the exact optimum of the squared misfit, so a chattering singular arc is cut where its
    mean changes most and each piece's level is the mean of the direct controls on it
    (the same impulse).

    Returns
    -------
    list of (float, list of int)
        For ``k = 1..max_pieces`` pieces (as many as fit), the squared misfit and the cuts
        ``[0, ..., n]``.
    """
    values = np.asarray(values, float)
    n = len(values)
    c1 = np.concatenate([[0.0], np.cumsum(values)])
    c2 = np.concatenate([[0.0], np.cumsum(values ** 2)])
    best = np.full((max_pieces + 1, n + 1), np.inf)
    arg = np.zeros((max_pieces + 1, n + 1), dtype=int)
    best[0, 0] = 0.0
    fits = []
    for k in range(1, max_pieces + 1):
        for j in range(k * min_len, n + 1):
            i = np.arange((k - 1) * min_len, j - min_len + 1)
            total = c1[j] - c1[i]
            cost = best[k - 1, i] + (c2[j] - c2[i]) - total * total / (j - i)
            m = int(np.argmin(cost))
            best[k, j], arg[k, j] = cost[m], i[m]
        if not np.isfinite(best[k, n]):
            break
        cuts, j = [n], n
        for kk in range(k, 0, -1):
            j = int(arg[kk, j])
            cuts.append(j)
        fits.append((max(float(best[k, n]), 0.0), cuts[::-1]))
    return fits


#: A channel gets one more piece (one more switching) only if it lowers the squared misfit
#: of its scaled direct controls by at least this much (about one interval off by 0.7).
PIECE_GAIN = 0.5


def fitted_structure(scaled: np.ndarray, interval: float, min_dwell: float, max_switchings: int,
                     max_arcs: int | None = None, gain: float = PIECE_GAIN) -> Structure:
    """Arcs from a per-channel piecewise-constant fit of the direct controls, every piece a free level.

    Each channel spends its switching budget where its direct control changes most: it is
    fitted by :func:`piecewise_fit` with at most ``max_switchings + 1`` pieces of at least
    ``min_dwell``, adding a piece only while that lowers the misfit by ``gain``. Bang arcs
    come out as pieces at the bound, singular (chattering) arcs as pieces at their mean.
    Each piece is one free level, warm-started at its mean. The union of the channels' cuts
    makes the global arcs, so channels switch at their own times; while that gives more
    than ``max_arcs`` arcs, the two closest cuts are snapped into one.
    """
    n, n_ch = scaled.shape
    min_len = max(1, int(math.ceil(min_dwell / interval - 1e-9)))
    channel_cuts = []
    for i in range(n_ch):
        fits = piecewise_fit(scaled[:, i], max_switchings + 1, min_len)
        chosen = fits[0]
        for fit in fits[1:]:
            if chosen[0] - fit[0] < gain:
                break
            chosen = fit
        channel_cuts.append(chosen[1])
    cuts = sorted({c for cc in channel_cuts for c in cc})
    while max_arcs is not None and len(cuts) - 1 > max_arcs:
        # Too many arcs: the two closest cuts (of different channels) become one.
        gaps = np.diff(cuts)
        k = int(np.argmin(gaps))
        del cuts[k + 1 if k + 1 < len(cuts) - 1 else k]
    # Each channel's runs on the (snapped) global cuts.
    classes, level_index, level_guess = [], [], []
    for a in range(len(cuts) - 1):
        classes.append(["I"] * n_ch)
        level_index.append([-1] * n_ch)
    for i, cc in enumerate(channel_cuts):
        snapped = sorted({max(c for c in cuts if c <= x) for x in cc[:-1]}) + [n]
        for start, stop in zip(snapped[:-1], snapped[1:]):
            level = len(level_guess)
            level_guess.append(float(np.mean(scaled[start:stop, i])))
            for a in range(len(cuts) - 1):
                if start <= cuts[a] < stop:
                    level_index[a][i] = level
    return Structure(list(cuts), classes, level_index, level_guess, min_dwell)


def mean_structure(scaled: np.ndarray, zero: np.ndarray, interval: float, min_dwell: float) -> Structure:
    """Arcs read as in :func:`read_structure`, each with its most typical direct control fixed on it."""
    structure = read_structure(scaled, zero, interval, min_dwell)
    b = structure.boundaries
    fixed = []
    for a in range(structure.n_arcs):
        block = scaled[b[a]:b[a + 1]]
        # The direct control most typical of the arc (closest to its median): it holds the
        # other degrees of freedom exactly, and a bang arc keeps its bound (a mean would
        # be pulled off it by the interval that holds the switch).
        typical = np.argmin(np.linalg.norm(block - np.median(block, axis=0), axis=1))
        fixed.append(block[typical])
    structure.fixed = fixed
    structure.level_guess = []
    return structure


__all__ = ["Structure", "classify", "read_structure", "piecewise_fit", "fitted_structure",
           "mean_structure", "PIECE_GAIN", "CLASS_TOLERANCE"]
