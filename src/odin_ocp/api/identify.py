"""Identification from Python: :func:`diagnose` which effect the model misses, :func:`fit` effects and
vehicle parameters (``odin-ocp diagnose``, ``odin-ocp fit``; docs/validation.md).

The workflow of both commands (candidate effects, grey-box parameters, sensor checks, free
runs of the fitted and the left-out runs) lives here; the commands parse their options,
call these functions and print the results' :meth:`summary`.
"""

from __future__ import annotations

from typing import Callable, Sequence

from ..common.errors import OdinError
from ..validation.diagnosis.verdict import Diagnosis
from .inputs import as_runs, run_vehicle, warn
from .fitting import FitResult


def names_of(items) -> list[str]:
    """Names from a sequence of names or of ``a,b,...`` lists (the commands' repeatable options)."""
    items = [items] if isinstance(items, str) else list(items or ())
    return [name.strip() for item in items for name in item.split(",") if name.strip()]


def grey_parameters(params, grey_box: bool, runs) -> list[str]:
    """The vehicle parameters fitted (grey box, docs/spec.md section 10): ``params``, checked, and with
    ``grey_box`` every one the measured channels of ``runs`` depend on."""
    from ..model.parameters import MODEL_PARAMETERS
    from ..validation.diagnosis.method import grey_box_parameters

    names = names_of(params)
    for name in names:
        if name not in MODEL_PARAMETERS:
            raise OdinError(f"--param {name}: not a vehicle parameter (docs/spec.md section 10: "
                            f"{', '.join(MODEL_PARAMETERS)})")
    if grey_box:
        names += [n for n in grey_box_parameters(runs) if n not in names]
    return list(dict.fromkeys(names))


def _channels(channels):
    from ..validation.comparison.sensor_checks import parse_channels

    return parse_channels(channels) if isinstance(channels, str) else (tuple(channels) if channels else None)


def diagnose(runs, validate=(), vehicle=None, *, effects: Sequence[str] | None = None, params: Sequence[str] = (),
             grey_box: bool = False, refine: Sequence[str] | None = None, segments: float | None = None,
             loss: str | None = None, channels: Sequence[str] | str | None = None, trust_all: bool = False,
             significant_only: bool = False, effect_files: Sequence = (), attitude: str = "auto",
             progress: Callable[[str], None] | None = None, parallel: bool = False) -> Diagnosis:
    """Find which physical effect the model is missing, from measured runs (``odin-ocp diagnose``).

    Parameters
    ----------
    runs : Run, path or sequence of them
        The runs fitted (run files, docs/spec.md section 5, or runs read already).
    validate : sequence of Run or path
        Runs left out of the fit: each simulated free from its measured start with the nominal
        and the fitted model (``--validate``; the report's ``validation``).
    vehicle : Vehicle or path, optional
        The model diagnosed; must be the vehicle the runs record (default: that one).
    effects : sequence of str, optional
        Candidate effects (``--effects``; default: the vehicle model's effects that are candidates,
        the built-ins of docs/spec.md section 6 but ``body_force``, ``sensor_offset``,
        ``thrust_dead_zone`` (a driven translation's own) and ``thrust_scale`` (fitted per run),
        then its user effects; an empty list is an error).
    params : sequence of str
        Vehicle parameters added as candidates (``--param``, grey box: ``drag.linear.roll``...).
    grey_box : bool
        Add every vehicle parameter the runs' measured channels depend on (``--grey-box``).
    refine : sequence of str, optional
        Effects or parameters fitted in every model before any candidate (``--refine``;
        ``"grey-box"`` stands for the grey-box parameters, ``"none"`` refines nothing; default:
        chosen from the runs).
    segments : float, optional
        Multiple shooting: fit segments of about this many s (0: whole runs; default: chosen).
    loss : {"l2", "huber"}, optional
        Default: chosen from the runs (huber for logged runs).
    channels : sequence of str or str, optional
        Fit exactly these channels (``"p,q,r"`` or a list), whatever the sensor checks say.
    trust_all : bool
        Fit every measured channel, also those the sensor checks distrust.
    significant_only : bool
        Faster stepwise rounds: refit only the candidates still significant.
    effect_files : sequence of path
        User effect files (docs/spec.md section 11).
    attitude : {"auto", "measured", "simulated"}
        Drive the translation by the runs' measured attitude, simulate the rotation, or choose
        (``--attitude``, docs/spec.md section 14).
    progress : callable, optional
        Called with a label after every fit (the command draws a progress bar).
    parallel : bool
        Fit the first round's candidates and the cross-validation's folds two at a time, in this
        process and a forked one (the command asks for it; the numbers are the same).

    Returns
    -------
    Diagnosis
        ``.selected`` (the effects kept), ``.validation`` (free runs of the left-out runs),
        ``.headline()`` (at most 10 lines), ``.method`` (how the runs were fitted),
        ``.fitted_vehicle()`` (None when the answer is the vehicle given); ``.summary()`` and
        ``.to_dict()`` are what the command prints and writes (diagnosis.json); its ``.warnings``
        are also issued as :class:`~odin_ocp.common.errors.OdinWarning`.

    Raises
    ------
    OdinError
        A file at fault, an effect or parameter that is not known, an empty ``effects``.
    """
    from ..model.dynamics import OdinModel
    from ..validation.diagnosis.diagnose import diagnose as diagnose_runs
    from ..validation.fitting.parameters import default_candidates
    from ..validation.fitting.translational import translational_plan
    from ..validation.diagnosis.method import grey_box_parameters

    runs = as_runs(runs)
    chosen, _ = run_vehicle(vehicle, runs, effect_files)
    model = OdinModel(chosen)
    validate = as_runs(validate) if validate else []
    # The attitude decision first (docs/spec.md section 14): --grey-box is what the compared channels depend on.
    plan = translational_plan(runs, chosen, attitude, validate, model, _channels(channels))
    runs, validate = plan.runs, plan.validate
    candidates = None if effects is None else names_of(effects)
    if candidates is not None and not candidates:
        raise OdinError(f"--effects {effects!r} names no effect; give a,b,... (known: {', '.join(model.effect_names)}) "
                        "or leave the option out for every effect")
    if candidates is None and (params or grey_box or refine is not None):
        candidates = [e for e in default_candidates(model.effect_names) if not plan.driven]
    fixed = None
    if refine is not None:
        fixed = []
        for name in names_of(refine):
            fixed += grey_box_parameters(runs) if name == "grey-box" else [] if name == "none" else [name]
        fixed = list(dict.fromkeys(fixed))
    if candidates is not None:
        candidates += [name for name in grey_parameters(params, grey_box, runs) if name not in candidates]
        candidates = [name for name in candidates if name not in (fixed or [])]
    diagnosis = diagnose_runs(runs, chosen, candidates, progress=progress, exhaustive=not significant_only,
                              model=model, validate=validate, refine=fixed, segments=segments, loss=loss,
                              channels=_channels(channels), trust_all=trust_all, attitude=plan.attitude,
                              parallel=parallel)
    warn(*diagnosis.warnings)
    return diagnosis


def diagnosis_fits(runs, effects, params: Sequence[str] = ()) -> int:
    """How many fits a diagnosis of ``effects`` (and ``params``) over ``runs`` runs at most (a progress total)."""
    n = len(names_of(effects)) + len(names_of(params))
    return 1 + n + n * (n - 1) // 2 + (1 if len(as_runs(runs)) > 1 else 0)


def fit(runs, effects: Sequence[str] = (), params: Sequence[str] = (), vehicle=None, validate=(), *,
        grey_box: bool = False, segments: float | None = None, loss: str | None = None,
        channels: Sequence[str] | str | None = None, trust_all: bool = False, effect_files: Sequence = (),
        attitude: str = "auto", progress: Callable[[str], None] | None = None, parallel: bool = False) -> FitResult:
    """Fit named effects and vehicle parameters to measured runs (``odin-ocp fit``).

    Parameters
    ----------
    runs : Run, path or sequence of them
        The runs fitted, all at once (weighted least squares).
    effects : sequence of str
        Effects to fit (docs/spec.md section 6 names, or user effects), added one at a time in
        the order a diagnosis adds them; ``"a,b"`` lists allowed.
    params : sequence of str
        Vehicle parameters to fit by their docs/spec.md section 10 name (grey box), refined
        together first, the effects added on top.
    vehicle : Vehicle or path, optional
        The vehicle fitted on (its own effects stay in); must be the one the runs record.
    validate : sequence of Run or path
        Runs left out of the fit, simulated free with the nominal and the fitted model.
    grey_box : bool
        Fit every vehicle parameter the runs' measured channels depend on.
    segments : float, optional
        Multiple shooting: segments of about this many s (0: whole runs free; default: chosen).
    loss : {"l2", "huber"}, optional
        Default: chosen from the runs.
    channels : sequence of str or str, optional
        Fit exactly these channels, whatever the sensor checks say.
    trust_all : bool
        Fit every measured channel, also those the sensor checks distrust.
    effect_files : sequence of path
        User effect files (docs/spec.md section 11).
    attitude : {"auto", "measured", "simulated"}
        Drive the translation by the runs' measured attitude (a driven fit fits its own channels
        over segments), simulate the rotation, or choose (``--attitude``, docs/spec.md section 14).
    progress : callable, optional
        Called with each line the command prints on stderr before the fit: ``sensor check: ...``
        (a channel left out), then ``fitting ... to N run(s)...``.
    parallel : bool
        Simulate half the runs of each large evaluation in a forked process (the same numbers).

    Returns
    -------
    FitResult
        ``.params``, ``.stderr``, ``.covariance`` (with ``.fitted_names``), ``.vehicle`` (the
        fitted vehicle, ``.save(path)``), ``.warnings`` (each also issued as an
        :class:`~odin_ocp.common.errors.OdinWarning`), ``.sensor_notes``; ``.summary()`` is what
        the command prints.

    Raises
    ------
    OdinError
        Nothing to fit, an unknown effect or parameter, runs that support none of the effects
        (IdentifiabilityError) or a fit that did not converge (SolverError).
    """
    from ..model.dynamics import OdinModel
    from ..validation.comparison.sensor_checks import check_sensors, fitted_channels
    from ..validation.diagnosis.named_fits import fit_supported_effects
    from ..validation.diagnosis.free_run import free_runs
    from ..validation.fitting.effect_fitter import checked_fit, fitted_vehicle
    from ..validation.fitting.parameters import FitSettings
    from ..validation.fitting.translational import translational_plan
    from ..validation.runs.checks import check_left_out, distinct_runs, input_limit_warnings, pause_warnings

    names = names_of(effects)
    if not names and not names_of(params) and not grey_box:
        raise OdinError("fit needs something to fit: --effect NAME, --param NAME or --grey-box")
    runs, repeats = distinct_runs(as_runs(runs))  # a run given twice would count its noise twice
    warn(*repeats)
    validate = as_runs(validate) if validate else []
    chosen, _ = run_vehicle(vehicle, runs, effect_files)
    check_left_out(runs, validate, chosen)
    model = OdinModel(chosen)
    channels = _channels(channels)
    # The attitude decision (docs/spec.md section 14): a driven translation fits its own channels over segments.
    plan = translational_plan(runs, chosen, attitude, validate, model, channels)
    runs, validate = plan.runs, plan.validate
    if plan.driven:
        if progress is not None:
            progress(plan.attitude.why)
        channels = plan.channels
        segments = plan.segments if segments is None else segments
    grey = grey_parameters(params, grey_box, runs)
    settings = FitSettings(model, chosen)
    names = grey + settings.check(names)
    warnings = [w for run in runs for w in input_limit_warnings(run, chosen) + pause_warnings(run)]
    warn(*warnings)
    checks = [check_sensors(run, trust_all, channels) for run in runs]
    fitted = fitted_channels(checks, channels, trust_all)
    sensor_notes = [words for run_checks in checks for words in run_checks.words()]
    windows, stretch_notes = _stretches([*runs, *validate], chosen, model)
    for line in ([f"sensor check: {words}" for words in sensor_notes] + stretch_notes
                 + [f"fitting {', '.join(names)} to {len(runs)} run(s)..."]):
        if progress is not None:
            progress(line)
    nominal, result, order, unsupported = fit_supported_effects(runs, chosen, names, model=model, segments=segments,
                                                                loss=loss, channels=fitted, parallel=parallel)
    checked_fit(result)
    flags = [flag for effect in result.effects for flag in settings.implausibility(effect, result.params[effect])]
    estimation, validation = [], []
    if segments != 0 or validate:
        estimation = free_runs([windows[run.name].run for run in runs], chosen, result.values(), model=model,
                               channels=fitted)
        validation = free_runs([windows[run.name].run for run in validate], chosen, result.values(), model=model,
                               channels=fitted) if validate else []
        for entry in estimation + validation:
            entry.update(windows[entry["run"]].report_fields())
    late = [f"not physics: {flag}; the fit is soaking up something else" for flag in flags]
    late += [f"the runs do not support {effect} (it lowers the BIC by only {drop:.1f}; a significant "
             "effect lowers it by 10 or more): not written" for effect, drop in unsupported.items()]
    warn(*late)
    return FitResult(fit=result, nominal=nominal, vehicle=fitted_vehicle(chosen, result), order=order,
                     unsupported=unsupported, grey=grey, settings=settings, estimation=estimation,
                     validation=validation, warnings=repeats + warnings + late, sensor_notes=sensor_notes,
                     runs=[run.name for run in runs])


def _stretches(runs, vehicle, model):
    """Each run's :class:`~odin_ocp.validation.fitting.stretches.RunWindow`, and a line per stretch left out.

    The fit leaves out what diagnose sets aside (a lead-in the thrusters did not act on, bottom
    contact); its free runs must judge that same stretch, not the whole run (a May lead-in put
    stepAllAttitude's q at -171 % in the table of a fit that never saw it).
    """
    from ..validation.fitting.stretches import find_stretches

    windows = {run.name: find_stretches(run, vehicle, model) for run in runs}
    return windows, [f"left out of {name}: {s.start:.1f}-{s.end:.1f} s, {s.why}"
                     for name, window in windows.items() for s in window.left_out]
