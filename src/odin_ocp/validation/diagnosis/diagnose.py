"""Which physical effect is the model missing? Candidate fits, BIC ranking, stepwise selection.

:func:`diagnose` fits every candidate effect of docs/spec.md section 6 on its own to the
given runs (:mod:`odin_ocp.validation.fitting.effect_fitter`), ranks them by BIC, then selects effects
stepwise: the best significant candidate is added, every remaining candidate is
refitted on top of it (all selected effects refitted together, so a current and a
drag factor, which confound each other, are always fitted jointly), until nothing
more is significant. ``exhaustive=False`` refits only the candidates still
significant in the round before: faster, but blind to an effect masked by another.
With two or more runs the selected model is fitted without the last run and checked on it.

When a candidate is significant: :mod:`odin_ocp.validation.diagnosis.significance`; the result
and its words: :mod:`odin_ocp.validation.diagnosis.verdict`; its figures:
:mod:`odin_ocp.validation.diagnosis.figures`.
"""

from __future__ import annotations

import contextlib
import math
from typing import Callable, Mapping, Sequence

from ...common.errors import IdentifiabilityError, OdinError
from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from .adequacy import adequacy
from .free_run import free_runs
from ..fitting.result import Fit
from ..fitting.effect_fitter import EffectFitter, fit_identifiable
from ..fitting.parameters import GREY_SHORT, default_candidates, is_grey
from ..runs.checks import check_left_out
from ..runs.run_file import Run
from ..fitting.screening import score_screen
from ..fitting.translational import translational_plan
from ..runs.recorded_vehicle import run_vehicle
from .cross_validation import cut_path, holdout_check, select_by_cross_validation
from .method import choose_method
from .per_run import fit_per_run, values_for
from .preparation import cut_into_segments, prepare_runs, prepare_validation
from .significance import BIC_MARGIN, Candidate, assess, implausible_effects
from .verdict import Diagnosis

#: A Wald statistic this many times its threshold decides significance on any Jacobian.
WALD_CLEAR = 4.0
#: Effects that are no default candidate: one thrust factor for every thruster trades off
#: against the inertias and drags exactly; it is fitted per run (per_run), where it tells days apart.
PER_RUN_ONLY = ("thrust_scale",)
#: Most effects a diagnosis of logged runs adds on top of the refined structure (the
#: cross-validation then keeps as many of them as predict held-out runs better).
LOGGED_PATH = 3
#: Iterations the final model's fit may continue where its step of the path stopped at the cap
#: (seven TAUV runs: a reverse gain and a thruster lag on top of the refined block stopped at 40).
FINISH_NFEV = 100
#: First-round fits within this share of the best one's BIC drop (plus the margin) are in contention.
CONTENTION = 0.25


def diagnose(runs: Sequence[Run], vehicle: Vehicle | None = None, effects: Sequence[str] | None = None,
             noise: Mapping[str, float] | None = None, holdout: bool = True,
             progress: Callable[[str], None] | None = None, exhaustive: bool = True,
             model: OdinModel | None = None, trust_all: bool = False, segments: float | None = None,
             loss: str | None = None, channels: Sequence[str] | None = None, validate: Sequence[Run] = (),
             refine: Sequence[str] | None = None, attitude="auto", parallel: bool = False) -> Diagnosis:
    """Find which effects the model of ``vehicle`` is missing, from ``runs``.

    How the runs are fitted is chosen from the runs themselves
    (:func:`~odin_ocp.validation.diagnosis.method.choose_method`, the report's ``method``):
    ``segments``, ``loss``, ``channels`` and ``refine`` override a choice when given.

    Parameters
    ----------
    runs : sequence of Run
    vehicle : Vehicle, optional
        The model to diagnose (default: the vehicle the runs record, else the shipped
        ODIN); its own effects stay in. It must be the vehicle the runs record.
    effects : sequence of str, optional
        Candidate effects (default: every effect of the vehicle's model: the built-ins of
        docs/spec.md section 6, then its user effects).
    noise : mapping, optional
        Sensor noise per channel (SI, rad), overriding the defaults.
    holdout : bool
        With two or more runs selected by BIC, check the selection on the last run, fitted
        without it.
    progress : callable, optional
        Called with a short label before each fit (for a progress bar).
    exhaustive : bool
        Refit every remaining candidate in each stepwise round (the default), not only
        those still significant in the round before. Pruning is faster but wrong when
        one effect masks another: with a yaw loop, a weak thruster dominates the heading
        residual so that a current is not significant on its own, yet it is the next
        effect once the gain is in.
    model : OdinModel, optional
        The vehicle's model, built once by the caller (and shared by every fit).
    trust_all : bool, optional
        Fit every measured channel, also those the sensor checks distrust
        (:mod:`odin_ocp.validation.comparison.sensor_checks`).
    segments : float, optional
        Multiple shooting over segments of about this many seconds (0: whole runs;
        :func:`~odin_ocp.validation.runs.checks.split_into_segments`); None: chosen.
    loss : {"l2", "huber"}, optional
        None: chosen.
    channels : sequence of str, optional
        The channels fitted (default: every one the sensor checks trust; the others still
        give each run's start, see :class:`~odin_ocp.validation.fitting.residuals.RunResiduals`).
    validate : sequence of Run
        Runs left out, simulated free from their measured start (``validation`` in the report).
    refine : sequence of str, optional
        Effects or vehicle parameters refined together in every model before any candidate
        is tried (the structure the user fixes, as ``greyest`` frees parameters): first in
        ``selected``, not on trial. None: chosen (on logged runs, the vehicle parameters the
        measured channels depend on and the thruster effects). Candidates may be vehicle
        parameters too (grey box: ``drag.linear.roll`` ..., neutral at the vehicle's value).
    attitude : {"auto", "measured", "simulated"} or AttitudeChoice
        The measured attitude as input (docs/spec.md section 14; :func:`translational_plan`).
    parallel : bool
        Simulate half the runs of a large evaluation in a forked process, and fit the
        first round's candidates and the cross-validation's folds two at a time (the same numbers).

    Raises
    ------
    IdentifiabilityError
        If none of the candidate effects can be identified from the runs.
    RunFileError
        If the runs record two vehicles, or another vehicle than ``vehicle``.
    """
    left_out = validate
    plan, prepared, method, effects = _planned(runs, vehicle, attitude, validate, model, trust_all, channels,
                                               dict(segments=segments, loss=loss, refine=refine), effects)
    validate, vehicle = plan.validate, prepared.vehicle
    check_left_out(runs, left_out, vehicle)  # as fitted runs are, before any fit (issue 27 items 3, 4, 12)
    model = model if model is not None else OdinModel(vehicle)
    validate, validation_windows = prepare_validation(validate, vehicle, model)
    parts = cut_into_segments(prepared.runs, method.segments_s)
    fitted_runs = [piece for run in prepared.runs for piece in parts[run.name]]
    tick = progress or (lambda label: None)
    fitter = EffectFitter(fitted_runs, vehicle, noise, model, channels=prepared.channels, loss=method.loss,
                          parallel=parallel)
    settings = fitter.settings
    candidates = settings.check(effects if effects is not None
                                else [e for e in default_candidates(settings.effects) if e not in PER_RUN_ONLY])
    _some_candidate_left(candidates, settings.check(method.parameters))
    tick("nominal model")
    # Then one simulation with the sensitivities of every candidate, at the nominal fit: every
    # candidate fit starts there, from these exact Jacobian columns (see EffectFitter._solve).
    baseline = fitter.fit([], final_jacobian="exact")
    structure = settings.check(method.parameters)
    candidates = [c for c in candidates if c not in structure]
    reference, structure = _refined(fitter, baseline, structure, prepared.warnings, tick)
    method.parameters = list(structure)
    fitter.residuals.prime(candidates, warm=reference)

    first_round, not_identifiable = _first_round(fitter, candidates, reference, structure, tick, parallel)
    if not first_round and not structure:
        if len(candidates) == 1:
            raise IdentifiabilityError(not_identifiable[candidates[0]])
        raise IdentifiabilityError(
            f"none of the effects {', '.join(candidates)} can be identified from run(s) {fitter.names}")
    first_round.sort(key=lambda c: c.fit.bic)

    diagnosis = Diagnosis(runs=[r.name for r in prepared.runs], baseline=baseline, candidates=first_round,
                          not_identifiable=not_identifiable, steps=[reference] * len(structure),
                          selected=list(structure), rounds=[first_round], warnings=prepared.warnings,
                          notes=prepared.notes, given_runs=prepared.given, settings=settings,
                          refined=list(structure), sensor_checks=prepared.sensor_checks, method=method,
                          windows={**prepared.windows, **validation_windows})
    data = (prepared.runs, parts, vehicle, model, noise, prepared.channels)
    _select(fitter, diagnosis, method, exhaustive, tick, parallel, data)
    # The hold-out check leaves out the last run; runs left out on purpose, segments or a CV say more.
    if holdout and len(prepared.runs) >= 2 and not validate and not method.segments_s and method.selection == "bic":
        tick("hold-out check")
        diagnosis.holdout = holdout_check(prepared.runs, vehicle, diagnosis.selected, noise, diagnosis.final, model)
    _judge(diagnosis, fitted_runs, prepared.runs, parts, vehicle, noise, model, prepared.channels, method,
           validate, tick)
    diagnosis.simulations = fitter.simulations
    diagnosis.attitude = plan.report(diagnosis.final)
    return diagnosis


def _select(fitter: EffectFitter, diagnosis: Diagnosis, method, exhaustive: bool, tick, parallel, data) -> None:
    """Stepwise selection, then (logged runs) the cross-validation that cuts the path back.

    ``data``: (whole runs, their pieces, vehicle, model, noise, channels) for the cross-validation.
    """
    logged = method.selection == "cross-validation"
    # Cross-validation judges the path: a short one, each round refitting only the
    # candidates still significant (on logged runs nearly all are), and no backward pass.
    _select_stepwise(fitter, diagnosis, exhaustive and not logged, tick, LOGGED_PATH if logged else None)
    if not logged:
        _eliminate_backwards(fitter, diagnosis, tick)
    if diagnosis.steps:
        # The final model is reported as fit writes it: at the optimum itself, not
        # wherever this path's last fit stopped (docs/spec.md section 7).
        diagnosis.steps[-1] = fitter.polish(diagnosis.steps[-1])
    if method.selection == "cross-validation":
        select_by_cross_validation(diagnosis, fitter, *data, method.loss, tick, parallel)
    while diagnosis.steps:
        if not diagnosis.steps[-1].success:
            # A path's fit stopped at its cap is a step, not an answer: the final model is continued.
            tick("the final model, continued")
            try:
                more = fitter.fit(diagnosis.selected, warm=diagnosis.steps[-1], max_nfev=FINISH_NFEV,
                                  final_jacobian="chord")
            except IdentifiabilityError:
                return
            if more.success:
                diagnosis.steps[-1] = fitter.polish(more)
        # Judged on the candidate's fit, an effect may end at its bound once fitted to the end
        # (a TAUV reverse gain 1.489 -> 1.5): that model is not written; the path is cut before it.
        flags = implausible_effects(diagnosis.steps[-1], fitter.settings, diagnosis.selected[len(diagnosis.refined):])
        if not flags:
            return
        cut = cut_path(diagnosis, fitter, min(diagnosis.selected.index(effect) for effect in flags))
        diagnosis.warnings.append(f"{', '.join(cut)} left out of the final model: fitted to the end, "
                                  f"its fit is not physics ({'; '.join(sum(flags.values(), []))})")


def _planned(runs, vehicle, attitude, validate, model, trust_all, channels, given, effects):
    """The attitude decision for ``runs`` and ``validate`` (:func:`translational_plan`), the marked
    runs prepared (on a driven plan's channels when the user chose none), the method chosen for
    them (``given``: the user's segments, loss and refine) and the candidate effects."""
    plan = translational_plan(runs, vehicle if vehicle is not None else run_vehicle(runs), attitude, validate,
                              model, channels)
    prepared = prepare_runs(plan.runs, vehicle, model, trust_all, plan.channels if plan.driven else channels)
    method = choose_method(prepared.runs, prepared.channels, **given, channels_given=channels is not None or trust_all)
    return plan, prepared, method, plan.drive(method, effects, given["segments"], given["refine"])


def _first_round(fitter: EffectFitter, candidates: list[str], reference: Fit, structure: list[str],
                 tick, parallel: bool = False) -> tuple[list[Candidate], dict[str, str]]:
    """Every candidate fitted on its own on top of ``structure``, from ``reference``; the
    contenders refitted to convergence. Also the candidates that cannot be identified, why.

    Each fit starts from the Jacobian primed at ``reference`` (:meth:`RunResiduals.checkpoint`),
    not from whatever the fit before it left, so that the candidates can be fitted two at a
    time (``parallel``: this process and a forked one take the next candidate in turn) with the
    same numbers.
    """
    from ...common.forked import can_fork, shared_map

    residuals = fitter.residuals
    start = residuals.checkpoint()
    counted = residuals.evaluations, residuals.plain_evaluations

    def one(effect):
        residuals.restore(start)
        before = residuals.evaluations, residuals.plain_evaluations
        try:
            outcome = fitter.fit(structure + [effect], warm=reference, final_jacobian="chord")
        except IdentifiabilityError as exc:
            outcome = str(exc)
        return outcome, residuals.evaluations - before[0], residuals.plain_evaluations - before[1]

    forked = parallel and len(candidates) > 1 and can_fork()
    with residuals.one_process() if forked else contextlib.nullcontext():
        outcomes = shared_map(one, candidates, forked, "candidate fits", tick)
    # The simulations of both processes count (the child's never reached this one's counters).
    residuals.evaluations = counted[0] + sum(o[1] for o in outcomes)
    residuals.plain_evaluations = counted[1] + sum(o[2] for o in outcomes)
    residuals.restore(start)  # what comes next starts from the same point, one process or two
    not_identifiable: dict[str, str] = {}
    first_round: list[Candidate] = []
    for effect, (outcome, _, _) in zip(candidates, outcomes):
        if isinstance(outcome, str):
            not_identifiable[effect] = outcome
        else:
            first_round.append(assess(effect, outcome, reference, fitter.settings, structure))
    _refine_contenders(fitter, first_round, reference, structure)
    return first_round, not_identifiable


def _some_candidate_left(candidates: Sequence[str], refined: Sequence[str]) -> None:
    """Refuse candidates that are all refined: nothing left to try (issue 27 item 5; it tried every effect)."""
    if not [c for c in candidates if c not in refined]:
        raise OdinError(f"every candidate of --effects is refined ({', '.join(refined)}): no effect is left to "
                        f"try; name other candidates, or fit the refined ones with fit")


def _refined(fitter: EffectFitter, baseline: Fit, refine: list[str], warnings: list[str],
             tick) -> tuple[Fit, list[str]]:
    """The model with ``refine`` fitted (``baseline`` without), and the names kept.

    Kept are the names the runs determine and whose fit is physics: a parameter that ends
    at its bound or outside what the physics allows (a quadratic damping at 0, a reverse
    gain at its upper bound) stands for something else the model lacks, and a model built
    on it predicts other runs badly; it is held at the vehicle's value and the rest fitted
    again.
    """
    if not refine:
        return baseline, refine
    tick(" + ".join(refine))
    # One the runs do not determine is left out and said so (a 47 ms run was refused for reverse_gain).
    reference, left_out = fit_identifiable(fitter, refine, baseline, none_left=True, max_nfev=100)
    _undetermined(warnings, left_out)
    names = [n for n in refine if n not in left_out]
    for _ in range(len(names)):
        flags = {name: fitter.settings.implausibility(name, reference.params[name])
                 for name in names if name in reference.params}
        flags = {name: f for name, f in flags.items() if f}
        if not flags:
            break
        warnings.append("not refined, their fit is not physics (held at the vehicle's value): "
                        + "; ".join(", ".join(f) for f in flags.values()))
        names = [n for n in names if n not in flags]
        if not names:
            return baseline, []
        tick(" + ".join(names))
        reference, more = fit_identifiable(fitter, names, baseline, none_left=True, max_nfev=100)
        _undetermined(warnings, more, " once those are held")
        names = [n for n in names if n not in more]
    return fitter.refine(reference), names


def _undetermined(warnings: list[str], left_out: dict[str, str], when: str = "") -> None:
    if left_out:
        warnings.append(f"not refined, the runs do not determine them{when}: "
                        + "; ".join(f"{name} ({why})" for name, why in left_out.items()))


def _judge(diagnosis: Diagnosis, runs, whole, parts, vehicle, noise, model, channels, method, validate,
           tick) -> None:
    """The per-run values, the free runs (``estimation``, ``validation``) and the residual tests of the final model.

    Over segments the tests judge what the model is for: the whole runs, free from their start.
    """
    segments = method.segments_s
    values = diagnosis.final.values()
    if method.kind == "logged" and diagnosis.selected and diagnosis.final.success:
        tick("per-run values")
        diagnosis.per_run = fit_per_run(whole, parts, vehicle, values, noise, model, channels, method.loss)
    tick("free runs")
    # Each run with its own per-run values (a run left out: its day's), one run at a time.
    diagnosis.estimation = [entry for run in whole for entry in free_runs(
        [run], vehicle, values_for(run, values, diagnosis.per_run), noise, model, channels)]
    diagnosis.validation = [entry for run in validate for entry in free_runs(
        [run], vehicle, values_for(run, values, diagnosis.per_run), noise, model, channels)]
    if segments:
        free = {e["run"]: e["predictions"][1] for e in diagnosis.estimation}
        diagnosis.adequacy = adequacy(whole, free, vehicle, noise, fitted=channels)
    else:
        diagnosis.adequacy = adequacy(runs, diagnosis.final.predictions, vehicle, noise, fitted=channels)


def _refine_contenders(fitter: EffectFitter, first_round: list[Candidate], baseline: Fit,
                       refine: Sequence[str] = ()) -> None:
    """Continue to the exact Jacobian the first-round fits whose standard errors decide or are reported.

    The first-round fits stop on their Broyden Jacobian. Continued to the exact one
    at their solution (:meth:`EffectFitter.refine`, the same path a fit ending on the
    exact Jacobian takes) are: every candidate whose Wald test is close enough to
    decide its significance, the best significant plausible one (selected, its
    standard errors reported), and every candidate whose BIC is within
    :data:`BIC_MARGIN` plus :data:`CONTENTION` of the best one's BIC drop of it or
    lower (its rivals, the implausible ones that fit better and are named in the
    verdict, and any a Broyden Jacobian might have stopped short of them). The others
    keep the Broyden covariance: their significance is not in doubt either way, and
    no decision depends on their standard errors.
    """
    while True:
        significant = [c for c in first_round if c.significant and c.plausible]
        best = min((c.fit.bic for c in significant), default=math.inf)
        # A Broyden Jacobian may stop a fit early: "within" reaches a quarter of the best's BIC drop.
        reach = BIC_MARGIN + CONTENTION * max(baseline.bic - best, 0.0) if math.isfinite(best) else math.inf
        todo = [i for i, c in enumerate(first_round) if c.fit.jacobian != "exact" and (
            c.delta_bic >= BIC_MARGIN and c.largest_departure >= 0.5 and c.wald < WALD_CLEAR * c.wald_threshold
            or c.delta_bic >= BIC_MARGIN and c.fit.bic < best + reach)]
        if not todo:
            return
        for i in todo:
            first_round[i] = assess(first_round[i].effect, fitter.refine(first_round[i].fit), baseline,
                                     fitter.settings, refine)


def _select_stepwise(fitter: EffectFitter, diagnosis: Diagnosis, exhaustive: bool,
                     tick: Callable[[str], None], limit: int | None = None) -> None:
    """Add the best significant, plausible candidate while there is one (fills ``diagnosis``).

    ``limit``: at most this many effects on top of the refined structure.

    A significant candidate whose fit is not physics (a parameter at its bound or
    outside what the physics allows) is not selected; it is kept in
    ``diagnosis.implausible`` for the verdict.
    """
    selected, steps, rounds = diagnosis.selected, diagnosis.steps, diagnosis.rounds
    refine = diagnosis.refined
    current_round = rounds[0]
    identifiable = [c.effect for c in current_round]
    while True:
        significant = [c for c in current_round if c.significant and c.plausible]
        # Better fits that are not physics are reported, never selected.
        beaten = min((c.fit.bic for c in significant), default=math.inf)
        diagnosis.implausible += [c for c in current_round if c.significant and not c.plausible
                                  and c.fit.bic < beaten and c.effect not in [i.effect for i in diagnosis.implausible]]
        if not significant:
            break
        best = min(significant, key=lambda c: c.fit.bic)
        selected.append(best.effect)
        steps.append(best.fit)
        if limit is not None and len(selected) - len(refine) >= limit:
            break
        # Candidates the runs cannot tell from the chosen one (a lag and a delay on
        # smooth commands): named in the verdict, not hidden behind the choice.
        diagnosis.rivals[best.effect] = [c for c in significant
                                         if c is not best and c.fit.bic - best.fit.bic < BIC_MARGIN]
        # Every remaining candidate is considered on top: one effect can mask another
        # (a weak thruster under a yaw loop hides a current until the gain is in).
        # Without ``exhaustive`` only the candidates significant in this round go on, and those
        # it deferred (not refuted: their score was only lower than a fit already reached).
        if exhaustive:
            remaining = [e for e in identifiable if e not in selected]
        else:
            remaining = [c.effect for c in current_round if c.effect != best.effect and c.significant]
            remaining += [e for e in (diagnosis.deferred[-1] if len(rounds) > 1 else {}) if e not in remaining]
        if not remaining:
            break
        # Rao's score test first (no fit): a candidate that one Gauss-Newton
        # step says cannot lower the BIC at all is not refitted; the others are
        # refitted most promising first, and one whose estimate is under half the
        # BIC drop a refitted significant candidate already reached cannot be this
        # round's best (it is screened again in the next round).
        scores = score_screen(fitter.residuals, remaining, best.fit)
        diagnosis.screened.append({e: v for e, v in scores.items() if v <= 0.0})
        diagnosis.deferred.append({})
        next_round = []
        reached = -math.inf
        for effect in sorted(remaining, key=lambda e: -scores.get(e, math.inf)):
            if scores.get(effect, math.inf) <= 0.0:
                continue
            if scores.get(effect, math.inf) < 0.5 * reached:
                diagnosis.deferred[-1][effect] = scores[effect]
                continue
            tick(f"{' + '.join(selected)} + {effect}")
            try:
                fit = fitter.fit(selected + [effect], warm=best.fit, final_jacobian="chord")
            except IdentifiabilityError:
                continue
            candidate = assess(effect, fit, best.fit, fitter.settings, refine)
            if candidate.delta_bic >= BIC_MARGIN and candidate.largest_departure >= 0.5:
                # The Wald test decides this one: on the exact covariance.
                candidate = assess(effect, fitter.refine(fit), best.fit, fitter.settings, refine)
            if candidate.significant and candidate.plausible:
                reached = max(reached, candidate.delta_bic)
            next_round.append(candidate)
        next_round.sort(key=lambda c: c.fit.bic)
        rounds.append(next_round)
        current_round = next_round


def _eliminate_backwards(fitter: EffectFitter, diagnosis: Diagnosis, tick: Callable[[str], None]) -> None:
    """Drop a selected effect that the later ones made redundant (bidirectional stepwise).

    An effect added early can stand in for part of one added later (a current for
    part of a weak thruster's turn); once the later one is in, the first may no
    longer lower the BIC by the margin. Each selected effect but the last is
    refitted out of the final model; the one whose removal costs least is dropped
    while that cost is under :data:`BIC_MARGIN`, and the steps are refitted in the
    order of the effects kept (recorded in ``diagnosis.removed``).
    """
    while len(diagnosis.selected) - len(diagnosis.refined) >= 2:
        final = diagnosis.final
        costs = {}
        for effect in diagnosis.selected[:-1]:
            if effect in diagnosis.refined:
                continue
            # The final fit's own covariance estimates the cost (Wald ~ RSS rise over the
            # residual variance), to first order: effects that confound nonlinearly (thrust
            # gains and drag at terminal speed) cost far less than it says, so only an effect
            # a thousand margins clear is kept without a refit.
            k = final.n_fitted([effect])
            if final.n / max(final.n - final.k, 1) * final.wald([effect]) - k * math.log(final.n) > 1000 * BIC_MARGIN:
                continue
            kept = [e for e in diagnosis.selected if e != effect]
            tick(f"{' + '.join(kept)} (without {effect})")
            try:
                without = fitter.fit(kept, warm=final, final_jacobian="chord")
            except IdentifiabilityError:
                continue
            costs[effect] = (without.bic - final.bic, without)
        if not costs:
            return
        effect, (cost, without) = min(costs.items(), key=lambda item: item[1][0])
        if cost >= BIC_MARGIN:
            return
        diagnosis.removed.append((effect, cost))
        kept = [e for e in diagnosis.selected if e != effect]
        n_refined = len(diagnosis.refined)
        steps = diagnosis.steps[:n_refined] + [fitter.fit(kept[:i + 1], warm=without, final_jacobian="chord")
                                               for i in range(n_refined, len(kept) - 1)]
        diagnosis.selected[:] = kept
        diagnosis.steps[:] = steps + [fitter.refine(without)]
