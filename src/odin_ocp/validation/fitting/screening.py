"""Screens that decide, from a linearisation and without fitting, what a fit should hold.

- :func:`identifiable`: which parameters the runs determine (pivoted QR of the
  Jacobian columns scaled by each parameter's resolution, after the nuisance and
  the already-accepted columns are projected out). It returns the linearisation
  it used, so that the next screen works on the same one.
- :func:`sparse_subset`: which few parameters of a sparse effect (a thruster gain)
  explain the residual, by forward selection on the Gram matrix.
- :func:`score_screen`: Rao's score test of candidate effects on top of a fitted
  reference model.

Every screen works on the Gram matrix ``J^T J`` and ``J^T r`` of the weighted
residuals (:class:`~odin_ocp.validation.fitting.residuals.RunResiduals`); no screen
simulates when the Jacobian columns it needs are known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from . import least_squares
from ...common.blas import single_threaded_blas
from .parameters import START
from .result import Fit
from .residuals import RunResiduals


#: Share of a user parameter's column (norm squared, after the nuisance and the kept
#: columns are projected out) that the better-determined candidates must leave for its
#: own estimate to count: below it the column is collinear with theirs.
INDEPENDENT = 1e-4


@dataclass(frozen=True)
class Linearisation:
    """The weighted residual linearised at a point, as the screens use it.

    Attributes
    ----------
    names : list of str
        Effect parameters of the first columns (the nuisance columns follow).
    gram, rhs : numpy.ndarray
        ``J^T J`` and ``J^T r``.
    rss : float
        ``r^T r``.
    n : int
        Number of residuals.
    """

    names: list[str]
    gram: np.ndarray
    rhs: np.ndarray
    rss: float
    n: int


@dataclass(frozen=True)
class Screen:
    """Result of :func:`identifiable`.

    Attributes
    ----------
    names : list of str
        The kept parameters, then the identifiable candidates (in the order asked).
    spreads : dict
        Candidate -> its conditional standard error (the spread left after the
        nuisance, the kept and the better-determined candidates are fitted).
    linearisation : Linearisation
        Where the screen was made (the start of the fit).
    needs : dict
        Candidate -> the spread it had to reach to be identified.
    """

    names: list[str]
    spreads: dict[str, float]
    linearisation: Linearisation
    needs: dict[str, float] = field(default_factory=dict)


def identifiable(residuals: RunResiduals, effect_names: Sequence[str], keep: Sequence[str] = (),
                 base: Mapping[str, float] | None = None, warm: Fit | None = None) -> Screen:
    """Which of ``effect_names`` the runs determine, given ``keep`` (always fitted).

    A parameter is identified when the runs fix it to a third of its resolution
    (:meth:`odin_ocp.validation.fitting.parameters.FitSettings.resolution`) or better. A
    parameter without a resolution of its own (a user parameter,
    :meth:`~odin_ocp.validation.fitting.parameters.FitSettings.judged_by_runs`) is judged
    from the runs alone: identified also when its spread is a third of its estimated
    departure from neutral or less (the one-step estimate given the columns before it),
    provided its column is not collinear with those (at least :data:`INDEPENDENT` of its
    norm squared left), so that the width of its bounds does not decide. The
    parameters of a sparse effect are screened one by one: which few of them
    explain the run is decided afterwards (:func:`sparse_subset`).
    """
    settings = residuals.settings
    names = list(keep) + [n for n in effect_names if n not in keep]
    theta = residuals.start(names, base, warm)
    res, jac, _, _ = residuals.linearisation(names, theta, base)
    n_keep, n_eff = len(keep), len(names)
    gram, rhs = jac.T @ jac, jac.T @ res
    linear = Linearisation(names=names, gram=gram, rhs=rhs, rss=float(res @ res), n=len(res))
    fixed = np.r_[np.arange(n_keep), np.arange(n_eff, jac.shape[1])]
    free = np.arange(n_keep, n_eff)
    if len(free) == 0:
        return Screen(list(keep), {}, linear)
    # The pivoted QR of the candidate columns (scaled by their resolutions) after
    # the fixed ones are projected out, done on their Gram matrix.
    projected = least_squares.Projector(gram, rhs, fixed).gram(free)
    scales = np.array([settings.resolution(n) for n in names[n_keep:]])
    diag, piv = least_squares.pivoted_cholesky(projected * np.outer(scales, scales))
    spreads: dict[str, float] = {}
    needs: dict[str, float] = {}
    chosen: list[str] = []
    for i, j in enumerate(piv):
        name = names[n_keep + j]
        spread = scales[j] / diag[i] if diag[i] > 0 else math.inf
        spreads[name] = spread
        needs[name] = scales[j] / 3.0
        if (settings.judged_by_runs(name) and math.isfinite(spread)
                and diag[i] ** 2 >= INDEPENDENT * projected[j, j] * scales[j] ** 2):
            needs[name] = max(needs[name], _departure(gram, rhs, np.r_[fixed, n_keep + piv[:i]], n_keep + j) / 3.0)
        if spread <= needs[name]:
            chosen.append(name)
    for j, name in enumerate(names[n_keep:]):
        if settings.sparse(settings.effect_of(name)) and name not in chosen:
            norm = math.sqrt(max(float(projected[j, j]), 0.0))
            spread = 1.0 / norm if norm > 0 else math.inf
            spreads[name] = spread
            if spread <= scales[j] / 3.0:
                chosen.append(name)
    ordered = [n for n in names[n_keep:] if n in chosen]
    return Screen(list(keep) + ordered, spreads, linear, needs)


def _departure(gram: np.ndarray, rhs: np.ndarray, fixed: np.ndarray, column: int) -> float:
    """|one Gauss-Newton step| of ``column`` with the ``fixed`` columns fitted too (its estimated departure)."""
    projector = least_squares.Projector(gram, rhs, np.asarray(fixed, int))
    g = float(projector.gram(np.array([column]))[0, 0])
    return abs(float(projector.rhs(np.array([column]))[0])) / g if g > 0 else 0.0


def sparse_subset(linear: Linearisation, candidates: list[str], fixed_names: list[str]) -> list[str]:
    """The fewest of ``candidates`` that explain the residual (forward selection by BIC).

    Works on the linearisation of the identifiability screen (at the start of the
    fit): a thruster gain is added only while it lowers the BIC, so one weak
    thruster is fitted as one gain, not as a compensating pattern over every
    thruster (a surge run, for instance, determines only three combinations of
    four gains).
    """
    names, gram, rhs, n = linear.names, linear.gram, linear.rhs, linear.n
    nuisance = np.arange(len(names), len(gram))
    fixed = np.r_[[names.index(f) for f in fixed_names], nuisance].astype(int)
    index = np.array([names.index(c) for c in candidates])
    # |target|^2: the residual after the fixed columns are projected out.
    rss = linear.rss - least_squares.Projector(gram, rhs, fixed).fixed_decrease
    chosen: list[int] = []
    while len(chosen) < len(candidates):
        # With the chosen columns projected out too, adding column c lowers the
        # residual by b_c^2 / G_cc (its projected rhs and Gram diagonal).
        projector = least_squares.Projector(gram, rhs, np.r_[fixed, index[chosen]].astype(int))
        others = [j for j in range(len(candidates)) if j not in chosen]
        columns = index[others]
        g_diag = np.diag(projector.gram(columns))
        b = projector.rhs(columns)
        with np.errstate(divide="ignore", invalid="ignore"):
            gains = np.where(g_diag > 1e-12 * np.diag(gram)[columns], b ** 2 / g_diag, 0.0)
        pick = int(np.argmax(gains))
        best_rss = rss - float(gains[pick])
        if chosen and n * math.log(max(rss, 1e-300) / max(best_rss, 1e-300)) <= math.log(n):
            break
        chosen.append(others[pick])
        rss = best_rss
    chosen_names = [candidates[j] for j in chosen]
    return [c for c in candidates if c in chosen_names]


def far_from_linear(linear: Linearisation, fitted: Sequence[str], rss: float) -> bool:
    """Whether a fit's residual sum of squares ``rss`` is far from what ``linear`` predicted.

    ``linear`` is the linearisation at the start of the fit, ``fitted`` the fit's
    effect parameters (all among its columns). Far: more than a tenth of ``rss``
    and more than ``log n`` (a BIC unit) apart.
    """
    nuisance = np.arange(len(linear.names), len(linear.gram))
    columns = np.r_[[linear.names.index(f) for f in fitted], nuisance].astype(int)
    predicted = linear.rss - least_squares.Projector(linear.gram, linear.rhs, columns).fixed_decrease
    return abs(predicted - rss) > max(0.1 * rss, math.log(max(linear.n, 2)))


def secant_linearisation(names: Sequence[str], res: np.ndarray, jac: np.ndarray,
                         moved: Mapping[str, float]) -> Linearisation:
    """The residual with the ``moved`` parameters back at neutral, linearised near a fit.

    ``res`` and ``jac`` are taken at a fit's solution (columns: ``names``, then the
    nuisance parameters), and ``moved`` maps parameters to their departure from
    neutral there: the residual at neutral is extrapolated along the Jacobian, so
    that a choice among them is made on the linearisation near the answer, not at
    a start too far from it to be linear.
    """
    names = list(names)
    r0 = res - sum((jac[:, names.index(n)] * d for n, d in moved.items()), np.zeros_like(res))
    return Linearisation(names=names, gram=jac.T @ jac, rhs=jac.T @ r0, rss=float(r0 @ r0), n=len(r0))


def score_screen(residuals: RunResiduals, candidates: Sequence[str], reference: Fit) -> dict[str, float]:
    """Rao's score test of each candidate effect on top of ``reference``, without fitting.

    The reference residual is projected on each candidate's Jacobian columns
    (after the reference's own and the nuisance columns are projected out): the
    decrease of the residual sum of squares one Gauss-Newton step from the
    reference would give, and from it the BIC drop the candidate would bring,
    ``n ln(RSS / (RSS - decrease)) - k ln n``. A sparse effect
    (:data:`~odin_ocp.validation.fitting.parameters.SPARSE_EFFECTS`) is screened by its
    best single parameter. The columns are the exact Jacobian at the reference (one
    simulation with sensitivities, none when that point was evaluated with them).

    An effect whose fit starts away from neutral
    (:data:`~odin_ocp.validation.fitting.parameters.START`, the lag: its Jacobian
    vanishes at neutral) has no score there; it is screened from where its fit
    starts instead: the residual there (one plain simulation) and the Gauss-Newton
    decrease over every column give the RSS one step would reach, against the
    reference's.

    Returns
    -------
    dict
        Effect -> estimated BIC drop (positive: the candidate would help).
    """
    settings = residuals.settings
    reference_names = [n for n in reference.fitted_names if ":" not in n]
    columns_of = {e: [n for n in settings.fit_parameters(e) if n not in reference_names]
                  for e in settings.check(candidates)}
    started = {e: c for e, c in columns_of.items() if c and any(n in START for n in c)}
    columns_of = {e: c for e, c in columns_of.items() if c and e not in started}
    names = reference_names + [n for c in columns_of.values() for n in c]
    with single_threaded_blas():
        # The exact Jacobian at the reference (one simulation unless remembered): columns pooled
        # from other points would make the scores depend on which fits ran before, and where.
        res, jac, _ = residuals.evaluate(names, residuals.start(names, warm=reference), jacobian=True)
    n_ref = len(reference_names)
    projector = least_squares.Projector(jac.T @ jac, jac.T @ res,
                                        np.r_[np.arange(n_ref), np.arange(len(names), jac.shape[1])])
    rss, n = float(res @ res), len(res)
    out: dict[str, float] = {}
    for effect, cols in columns_of.items():
        index = [names.index(c) for c in cols]
        groups = [[j] for j in index] if settings.sparse(effect) else [index]
        best = -math.inf
        for group in groups:
            decrease = projector.decrease(np.array(group))
            remaining = max(rss - decrease, 1e-300)
            best = max(best, n * math.log(max(rss, 1e-300) / remaining) - len(group) * math.log(n))
        out[effect] = best
    for effect, cols in started.items():
        joint = reference_names + cols
        with single_threaded_blas():
            res, jac, _, _ = residuals.linearisation(joint, residuals.start(joint, warm=reference))
        reached = float(res @ res) - least_squares.Projector(jac.T @ jac, jac.T @ res,
                                                             np.arange(jac.shape[1])).fixed_decrease
        out[effect] = n * math.log(max(reference.rss, 1e-300) / max(reached, 1e-300)) - len(cols) * math.log(n)
    return out
