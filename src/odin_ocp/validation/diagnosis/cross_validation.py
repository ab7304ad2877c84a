"""Choosing a model by how well it predicts runs it was not fitted on (cross-validation by run).

On logged runs the residuals of every model are far from white (a filter's drifts, physics
no model has), so a likelihood criterion such as BIC, which counts every sample as an
independent piece of evidence, keeps whatever lowers the residual by a hair ("BIC drops of
thousands"). What a user needs of a model is that it predicts the next run. So each model
on the diagnosis's path (the vehicle given, the refined structure, then every effect the
stepwise selection adds) is fitted again without the runs of one fold and judged on them,
simulated free from their measured start (:func:`~odin_ocp.validation.diagnosis.free_run.simulate_free`):

- the folds hold out one **day** each when the runs come from two days or more (the honest
  test of "another day": net buoyancy, trim and the tether change between days), else one
  **run** each, at most :data:`MAX_FOLDS` folds (runs dealt round-robin);
- a model's score is the mean, over the held-out runs and their excited channels
  (:func:`~odin_ocp.validation.diagnosis.method.excited_channels`), of the free-run fit %
  (depth: its 5-s horizon fit %, since a whole run's depth drifts with a net buoyancy that
  changes from run to run), each clipped to [:data:`SCORE_FLOOR`, 100] so that one run a
  model loses entirely does not outweigh everything else;
- the model kept is the best-scoring one, a more complex one only when it gains at least
  :data:`CV_MARGIN` points on the best simpler one; a model whose fit on a fold cannot be made
  is not kept (a fold fit stopped at :data:`FOLD_NFEV` iterations scores with the values it
  reached, and is named); the vehicle given is the answer when nothing beats it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from ...common.errors import IdentifiabilityError
from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from .free_run import horizon_fit, simulate_free
from .method import excited_channels, run_day
from ..fitting.effect_fitter import EffectFitter
from ..fitting.result import Fit
from ..runs.run_file import Run

#: Most folds a cross-validation makes (runs are dealt round-robin beyond).
MAX_FOLDS = 6
#: A fit % below this counts as this much in a score.
SCORE_FLOOR = -100.0
#: A more complex model must gain this many points of score on the one before.
CV_MARGIN = 0.5
#: Iterations of a fold's fit (it starts from the fit on every run, close to its answer).
FOLD_NFEV = 25


@dataclass
class ScoredModel:
    """One model of the path with its cross-validated score.

    Attributes
    ----------
    structure : list of str
        The effects and vehicle parameters fitted (empty: the vehicle given).
    fit : Fit or None
        The fit on every run (None for the vehicle given).
    score : float
        Mean clipped free-run fit % on the held-out runs' excited channels.
    held_out : dict
        Run -> channel -> free-run fit % when that run was held out.
    failed : list of str
        Folds whose fit could not be made (named by their runs): the model is not kept.
    stopped : list of str
        Folds whose fit stopped at :data:`FOLD_NFEV` iterations before converging: scored with
        the values reached.
    """

    structure: list[str]
    fit: Fit | None
    score: float
    held_out: dict[str, dict[str, float]] = field(default_factory=dict)
    failed: list[str] = field(default_factory=list)
    stopped: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"structure": list(self.structure), "score": _round(self.score),
                "held_out": {run: {c: _round(v) for c, v in cells.items()} for run, cells in self.held_out.items()},
                **({"failed": list(self.failed)} if self.failed else {}),
                **({"stopped": list(self.stopped)} if self.stopped else {})}


def folds(runs: Sequence[Run]) -> tuple[list[list[str]], str]:
    """The runs held out in each fold (their names), and ``"day"`` or ``"run"``."""
    days = [run_day(run) for run in runs]
    names = [run.name for run in runs]
    if None not in days and len(set(days)) >= 2:
        by_day: dict[str, list[str]] = {}
        for name, day in zip(names, days):
            by_day.setdefault(day, []).append(name)
        return [by_day[d] for d in sorted(by_day)], "day"
    k = min(MAX_FOLDS, len(names))
    return [names[i::k] for i in range(k)], "run"


def score(cells: Mapping[str, Mapping[str, float]]) -> float:
    """Mean clipped fit % over every (run, channel) cell (NaN cells skipped)."""
    values = [min(100.0, max(SCORE_FLOOR, v)) for run in cells.values() for v in run.values() if math.isfinite(v)]
    return float(np.mean(values)) if values else -math.inf


def cross_validate(path: Sequence[tuple[list[str], Fit | None]], whole: Sequence[Run],
                   parts: Mapping[str, Sequence[Run]], vehicle: Vehicle, model: OdinModel | None,
                   noise: Mapping[str, float] | None, channels: Sequence[str] | None, loss: str,
                   tick: Callable[[str], None] | None = None, parallel: bool = False
                   ) -> tuple[list[ScoredModel], str]:
    """Score every model of ``path`` by the runs held out of each fold.

    Parameters
    ----------
    path : sequence of (structure, fit)
        The models to score: their structures and fits on every run (the first, with an
        empty structure and no fit, the vehicle given).
    whole : sequence of Run
        The runs (each judged whole, free from its measured start, when held out).
    parts : mapping
        Run name -> the pieces it is fitted as (segments, parts between pauses).
    parallel : bool
        Fit two folds at a time, one in a forked process (:mod:`odin_ocp.common.forked`):
        each fold's fit starts from its own fitter, so the scores are the same either way.

    Returns
    -------
    scored : list of ScoredModel
    kind : str
        ``"day"`` or ``"run"``: what a fold holds out.
    """
    from ...common.forked import shared_map

    tick = tick or (lambda label: None)
    held, kind = folds(whole)
    fitted = list(channels) if channels is not None else None
    excited = {run.name: excited_channels(run, vehicle, fitted or run.channels) for run in whole}
    tasks = [(m, names) for m in range(len(path)) for names in held]

    def run(task):
        m, names = task
        return _held_out(path[m], names, whole, parts, vehicle, model, noise, fitted, loss, excited)

    def announce(task):
        if path[task[0]][0]:
            tick(f"cross-validation: {' + '.join(path[task[0]][0])} without {', '.join(task[1])}")

    # This process and one forked child take the next fold in turn: one fork, neither idle.
    outcomes = shared_map(run, tasks, parallel, "cross-validation folds", announce)
    out = []
    for m, (structure, full) in enumerate(path):
        cells: dict[str, dict[str, float]] = {}
        failed: list[str] = []
        stopped: list[str] = []
        for (task_model, names), (status, held_cells) in zip(tasks, outcomes):
            if task_model != m:
                continue
            {"failed": failed, "stopped": stopped}.get(status, []).append(", ".join(names))
            cells.update(held_cells)
        out.append(ScoredModel(list(structure), full, score(cells), cells, failed, stopped))
    return out, kind


def _held_out(model_path: tuple[list[str], Fit | None], names: Sequence[str], whole: Sequence[Run],
              parts: Mapping[str, Sequence[Run]], vehicle: Vehicle, model: OdinModel | None,
              noise: Mapping[str, float] | None, fitted: list[str] | None, loss: str,
              excited: Mapping[str, list[str]]) -> tuple[str, dict[str, dict[str, float]]]:
    """One fold of :func:`cross_validate`: ``model_path`` fitted without the runs ``names``, and
    their fit % (``"ok"``, ``"stopped"`` or ``"failed"``; no cells when failed)."""
    structure, full = model_path
    values: dict[str, float] = {}
    status = "ok"
    if structure:
        training = [piece for run in whole if run.name not in names for piece in parts[run.name]]
        try:
            fitter = EffectFitter(training, vehicle, noise, model, channels=fitted, loss=loss)
            fold = fitter.fit(structure, warm=full, max_nfev=FOLD_NFEV, final_jacobian="chord")
        except IdentifiabilityError:
            return "failed", {}
        if not fold.success:
            # Stopped at FOLD_NFEV from the all-runs fit: the values it reached still predict
            # the held-out runs (pessimistically); named, not dropped.
            status = "stopped"
        values = fold.values()
    cells: dict[str, dict[str, float]] = {}
    by_name = {run.name: run for run in whole}
    for name in names:
        run = by_name[name]
        residuals, poses = simulate_free([run], vehicle, values, noise, model, fitted)
        percent = residuals.fit_percent(poses)
        if "z" in excited[name] and "z" in percent:
            # Depth by its 5-s horizon: a whole run's depth drifts with a net buoyancy
            # that changes from run to run and that no shared model holds.
            percent["z"] = horizon_fit(run, vehicle, values, noise, model, fitted)[0].get("z", math.nan)
        cells[name] = {c: float(percent[c]) for c in excited[name] if c in percent}
    return status, cells


def chosen(scored: Sequence[ScoredModel]) -> int:
    """Index of the model kept (see the module notes): 0, the vehicle given, unless one beats it."""
    best = 0
    for i in range(1, len(scored)):
        if scored[i].failed:
            continue
        if scored[i].score >= scored[best].score + CV_MARGIN:
            best = i
    return best


def _round(value: float) -> float:
    return float(f"{value:.4g}") if math.isfinite(value) else value


def select_by_cross_validation(diagnosis, fitter: EffectFitter, whole: Sequence[Run],
                               parts: Mapping[str, Sequence[Run]], vehicle: Vehicle, model: OdinModel | None,
                               noise: Mapping[str, float] | None, channels: Sequence[str] | None, loss: str,
                               tick: Callable[[str], None] | None = None, parallel: bool = False) -> None:
    """Cut ``diagnosis``'s selection back to the model of its path that predicts held-out runs best.

    The path: the vehicle given, the refined structure, then each effect in the order the
    stepwise selection added it (:class:`~odin_ocp.validation.diagnosis.verdict.Diagnosis`
    ``selected`` and ``steps``). Fills ``diagnosis.cross_validation``.
    """
    n_refined = len(diagnosis.refined)
    path: list[tuple[list[str], Fit | None]] = [([], None)]
    if n_refined:
        path.append((list(diagnosis.selected[:n_refined]), diagnosis.steps[n_refined - 1]))
    for k in range(n_refined, len(diagnosis.selected)):
        path.append((list(diagnosis.selected[:k + 1]), diagnosis.steps[k]))
    scored, kind = cross_validate(path, whole, parts, vehicle, model, noise, channels, loss, tick, parallel)
    best = chosen(scored)
    diagnosis.cross_validation = scored
    diagnosis.cross_validation_kind = kind
    diagnosis.cross_validation_folds = len(folds(whole)[0])
    diagnosis.cross_validation_chosen = best
    keep = len(path[best][0])
    if keep < len(diagnosis.selected):
        diagnosis.cross_validation_dropped = cut_path(diagnosis, fitter, keep)


def cut_path(diagnosis, fitter: EffectFitter, keep: int) -> list[str]:
    """Cut ``diagnosis``'s selection path to its first ``keep`` names, the last fit polished; the names cut.

    The cross-validation's choice follows (a cut is to an earlier model of the path it scored).
    """
    dropped = diagnosis.selected[keep:]
    del diagnosis.selected[keep:], diagnosis.steps[keep:]
    n_refined = len(diagnosis.refined)
    diagnosis.refined[:] = [n for n in diagnosis.refined if n in diagnosis.selected]
    if diagnosis.cross_validation and keep >= n_refined:
        diagnosis.cross_validation_chosen = min(diagnosis.cross_validation_chosen,
                                                (1 if n_refined else 0) + keep - n_refined)
    if diagnosis.steps:
        diagnosis.steps[-1] = fitter.polish(diagnosis.steps[-1])
    return dropped


def holdout_check(runs: Sequence[Run], vehicle: Vehicle, selected: Sequence[str],
                  noise: Mapping[str, float] | None, final: Fit, model: OdinModel | None = None) -> dict:
    """Fit ``selected`` without the last run and predict it (only its start pose fitted).

    Returns
    -------
    dict
        ``run``, ``before`` / ``after`` (position RMSE, m, nominal / fitted effects),
        ``rmse_before`` / ``rmse_after`` per channel, ``params`` and ``confirmed``
        (the fitted effects at least halve the held-out position RMSE, or the
        nominal model already fits it to noise level and stays there).
    """
    held, training = runs[-1], list(runs[:-1])
    held_problem = EffectFitter([held], vehicle, noise, model)
    nominal = held_problem.fit([])
    values: dict[str, float] = {}
    borrowed: list[str] = []
    if selected:
        train_problem = EffectFitter(training, vehicle, noise, model)
        full = final.values()
        try:
            # Parameters the training runs cannot determine keep their values from
            # the fit on all runs (listed as 'borrowed').
            trained = train_problem.fit(selected, base=full)
            values = dict(full)
            values.update(trained.values())
            borrowed = [n for n in full if n not in trained.values()]
        except IdentifiabilityError:
            values, borrowed = dict(full), list(full)
    predicted = held_problem.fit([], base=values) if values else nominal
    confirmed = (predicted.position_rmse <= 0.5 * nominal.position_rmse
                 or predicted.position_rmse <= nominal.position_rmse * 1.05 and not selected)
    return {"run": held.name, "before": nominal.position_rmse, "after": predicted.position_rmse,
            "rmse_before": nominal.rmse, "rmse_after": predicted.rmse, "params": values,
            "borrowed": borrowed, "confirmed": bool(confirmed)}
