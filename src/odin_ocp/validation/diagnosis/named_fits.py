"""Named effects fitted in the order a diagnosis adds them (``odin-ocp fit``).

:func:`fit_named_effects` adds the effects one at a time, each round the one that lowers the
BIC most, as the stepwise selection of :func:`~odin_ocp.validation.diagnosis.diagnose.diagnose`
does, so that ``fit`` and ``diagnose`` give the same model for the same effects;
:func:`fit_supported_effects` then keeps only those the runs support.
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from ..fitting.effect_fitter import EffectFitter, fit_identifiable
from ..fitting.parameters import GREY_SHORT, is_grey
from ..fitting.result import Fit
from ..runs.run_file import Run
from ...common.errors import IdentifiabilityError
from .method import choose_method
from .preparation import cut_into_segments, prepare_runs
from .significance import BIC_MARGIN


def fit_named_effects(runs: Sequence[Run], vehicle: Vehicle, effects: Sequence[str],
                      noise: Mapping[str, float] | None = None, model: OdinModel | None = None,
                      progress: Callable[[str], None] | None = None) -> tuple[Fit, Fit, list[str]]:
    """Fit exactly ``effects``, added one at a time in the order a diagnosis adds them.

    The effects are not fitted all at once from the nominal model: two that confound
    each other (a current along the track and a drag factor) then split the
    residual between them as the identifiability screen allows, so that the same
    effects fitted by ``fit`` and selected by :func:`diagnose` would disagree. Here,
    as in the stepwise selection, each round fits every remaining effect on top of
    the ones already in and adds the one with the lowest BIC, whether significant or
    not: with the effects a diagnosis selects, the result is the diagnosis's own fit.

    Returns
    -------
    nominal, fit : Fit
        The nominal model and the model with every effect of ``effects``, polished to
        the optimum (:meth:`EffectFitter.polish`), with exact standard errors.
    order : list of str
        The order the effects were added in.

    Raises
    ------
    IdentifiabilityError
        If an effect cannot be identified from the runs, even with the others in.
    """
    fitter, nominal, steps, order = _add_in_order(runs, vehicle, effects, noise, model, progress)
    # At the optimum itself: a diagnosis selecting these effects reports the same values.
    return nominal, fitter.polish(steps[-1] if steps else nominal), order


def fit_supported_effects(runs: Sequence[Run], vehicle: Vehicle, effects: Sequence[str],
                          noise: Mapping[str, float] | None = None, model: OdinModel | None = None,
                          progress: Callable[[str], None] | None = None, segments: float | None = None,
                          loss: str | None = None, channels: Sequence[str] | None = None, parallel: bool = False
                          ) -> tuple[Fit, Fit, list[str], dict[str, float]]:
    """:func:`fit_named_effects`, keeping only the effects the runs support.

    ``segments``, ``loss``, ``channels`` and ``parallel`` as in :func:`diagnose`; ``effects``
    may name vehicle parameters (grey box).

    An effect is supported when adding it, in the order :func:`fit_named_effects` adds
    them, lowers the BIC by :data:`~odin_ocp.validation.diagnosis.significance.BIC_MARGIN`
    or more. The others are left out and the supported ones fitted again without them:
    what a vehicle file is given must be what the runs show.

    Returns
    -------
    nominal, fit : Fit
        The nominal model and the model with the supported effects (polished).
    order : list of str
        The order the supported effects were added in.
    unsupported : dict
        Effect left out -> the BIC drop it brought (under the margin).

    Raises
    ------
    IdentifiabilityError
        If an effect cannot be identified, or the runs support none of ``effects``.
    """
    options = dict(segments=segments, loss=loss, channels=channels, parallel=parallel)
    fitter, nominal, steps, order = _add_in_order(runs, vehicle, effects, noise, model, progress, **options)
    bics = [nominal.bic] + [step.bic for step in steps]
    drops = {effect: bics[i] - bics[i + 1] for i, effect in enumerate(order)}
    grey = [e for e in order if is_grey(e)]
    if grey:
        # Refined together: the block's drop is each one's (a grey box is kept whole).
        drops.update({e: nominal.bic - steps[len(grey) - 1].bic for e in grey})
    unsupported = {e: drop for e, drop in drops.items() if drop < BIC_MARGIN}
    if len(unsupported) == len(order):
        raise IdentifiabilityError(
            f"the runs {fitter.names} do not support {', '.join(order)} (BIC {nominal.bic:.1f} -> "
            f"{steps[-1].bic:.1f}; an effect the runs show lowers it by {BIC_MARGIN:g} or more): "
            f"nothing to write")
    if unsupported:
        supported = [e for e in order if e not in unsupported]
        left_out = getattr(fitter, "left_out", {})
        fitter, nominal, steps, order = _add_in_order(runs, vehicle, supported, noise, model, progress, **options)
        fitter.left_out = left_out
    final = fitter.polish(steps[-1])
    # Vehicle parameters the runs do not determine: kept at the file's values, listed.
    final.dropped.update({name: [GREY_SHORT] for name in getattr(fitter, "left_out", {})})
    return nominal, final, order, unsupported


def _add_in_order(runs, vehicle, effects, noise, model, progress, segments=None, loss=None,
                  channels=None, parallel=False) -> tuple[EffectFitter, Fit, list[Fit], list[str]]:
    """The fits of :func:`fit_named_effects`: the fitter, the nominal fit, the fit after each addition, the order.

    The runs are prepared as :func:`diagnose` prepares them (stretches left out, pauses
    split) and fitted by the method :func:`~odin_ocp.validation.diagnosis.method.choose_method`
    chooses for them (``segments`` and ``loss`` override it).
    """
    tick = progress or (lambda label: None)
    prepared = prepare_runs(runs, vehicle, model, channels=channels)
    channels = channels if channels is not None else prepared.channels
    method = choose_method(prepared.runs, channels, segments=segments, loss=loss, refine=())
    runs = [piece for pieces in cut_into_segments(prepared.runs, method.segments_s).values() for piece in pieces]
    loss = method.loss
    fitter = EffectFitter(runs, vehicle, noise, model, channels=channels, loss=loss, parallel=parallel)
    effects = fitter.settings.check(effects)
    tick("nominal model")
    nominal = fitter.fit([], final_jacobian="exact")
    fitter.residuals.prime(effects, warm=nominal)
    current, order, steps = nominal, [], []
    remaining = list(effects)
    # The vehicle's own parameters (grey box) are refined together first, as MATLAB's
    # greyest does; the effects are then added on top one at a time.
    grey = [e for e in remaining if is_grey(e)]
    if grey:
        tick(" + ".join(grey))
        current, left_out = fit_identifiable(fitter, grey, current, final_jacobian="moved", max_nfev=100)
        fitter.left_out = left_out
        remaining = [e for e in remaining if e not in grey]
        grey = [e for e in grey if e not in left_out]
        order, steps = list(grey), [current] * len(grey)
    while remaining:
        fits, failures = [], {}
        for effect in remaining:
            tick(" + ".join(order + [effect]))
            try:
                fits.append((fitter.fit(order + [effect], warm=current,
                                        final_jacobian="moved" if not order else "chord"), effect))
            except IdentifiabilityError as exc:
                failures[effect] = exc
        if not fits:
            raise failures[remaining[0]]
        current, effect = min(fits, key=lambda item: item[0].bic)
        order.append(effect)
        steps.append(current)
        remaining.remove(effect)
    return fitter, nominal, steps, order
