"""Fitting missing effects to measured runs: weighted least squares with exact Jacobians.

The pieces: :mod:`~odin_ocp.validation.fitting.sensitivities` (a run and its prediction
with sensitivities), :mod:`~odin_ocp.validation.fitting.residuals` (the evaluator),
:mod:`~odin_ocp.validation.fitting.screening` (identifiability, sparse and score screens),
:mod:`~odin_ocp.validation.fitting.result` (the result); here the fit itself.

The engine simulates every run on its own sample grid with fixed-step RK4 (the
thrust command held over each sample interval, the thruster lag carried across
command changes in closed form) and propagates, in the same pass, the forward
sensitivities of the state with respect to every effect parameter and every
initial pose coordinate (CasADi forward mode, one ``mapaccum`` per run length).
One evaluation therefore gives the predicted channels *and* the exact Jacobian
of all of them, and every candidate effect is fitted from the same function.

Fitting (:func:`fit_effects`):

- residuals ``(predicted - measured) / sigma`` per channel, NaN samples skipped,
  sigma the sensor noise (:data:`~odin_ocp.validation.runs.sensors.SENSOR_NOISE`, overridable);
- bounded Levenberg-Marquardt (:meth:`EffectFitter.fit`) on Jacobians kept current by
  Broyden updates between exact ones, so that most iterations cost a plain simulation;
- the initial pose of every run is a nuisance parameter, fitted in every model
  (the nominal one too), started from the first samples; runs start at rest;
- standard errors ``cov = s^2 (J^T J)^-1`` with ``s^2 = 2 cost / (n - k)``;
  ``BIC = n ln(RSS / n) + k ln(n)``;
- only parameters the runs determine are fitted: after projecting out the
  nuisance (and already-accepted) columns, a pivoted QR of the Jacobian columns
  scaled by each parameter's resolution
  (:data:`~odin_ocp.validation.fitting.parameters.RESOLUTION`, :mod:`~odin_ocp.validation.fitting.screening`) keeps a parameter
  only if the runs fix it to a third of its resolution or better (a user parameter:
  or to a third of its estimated departure from neutral). An effect with
  no such parameter raises :class:`~odin_ocp.common.errors.IdentifiabilityError`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from datetime import datetime, timezone
from typing import Mapping, Sequence

import numpy as np

from . import least_squares, screening
from ...common.blas import single_threaded_blas
from ...common.errors import IdentifiabilityError, SolverError
from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from .parameters import GREY_SHORT, INITIAL_TILT_REACH, is_grey
from .result import Fit, bic, position_rmse  # noqa: F401  (the fit's result types)
from .residuals import RunResiduals
from ..runs.run_file import POSE_CHANNELS, Run


class EffectFitter:
    """Weighted least-squares fits of effects over a set of runs for one vehicle.

    One fitter serves every fit of a diagnosis: they share its evaluator
    (:attr:`residuals`), so that Jacobians computed for one fit start the next.

    Parameters
    ----------
    runs : sequence of Run
    vehicle : Vehicle
        The model to start from: its own effects stay in and are held fixed unless refitted.
    noise : mapping, optional
        Channel -> noise standard deviation (SI, radians), overriding
        :data:`~odin_ocp.validation.runs.sensors.SENSOR_NOISE`.
    model : OdinModel, optional
        The vehicle's model, built once by the caller.
    channels, loss, parallel : optional
        The channels fitted (default: all), the loss ("l2", "huber"), two processes or one:
        see :class:`~odin_ocp.validation.fitting.residuals.RunResiduals`.
    """

    def __init__(self, runs: Sequence[Run], vehicle: Vehicle, noise: Mapping[str, float] | None = None,
                 model: OdinModel | None = None, channels: Sequence[str] | None = None, loss: str = "l2",
                 parallel: bool = False):
        self.residuals = RunResiduals(runs, vehicle, noise, model, channels=channels, loss=loss, parallel=parallel)
        #: How each of the model's effects is fitted (its candidates, resolutions, bounds).
        self.settings = self.residuals.settings

    @property
    def names(self) -> str:
        return self.residuals.names

    @property
    def simulations(self) -> int:
        """Simulations of the runs so far, with and without sensitivities."""
        return self.residuals.simulations

    def fit(self, effects: Sequence[str] = (), parameters: Mapping[str, Sequence[str]] | None = None,
            base: Mapping[str, float] | None = None, check: bool = True, max_nfev: int = 40,
            warm: Fit | None = None, final_jacobian: str = "exact") -> Fit:
        """Fit ``effects`` (each with its default parameters or ``parameters[effect]``).

        Parameters
        ----------
        parameters : mapping, optional
            Effect -> the short names of the parameters to fit
            (default: :meth:`~odin_ocp.validation.fitting.parameters.FitSettings.fit_parameters`).
        base : mapping, optional
            Parameter values held fixed (not fitted) on top of the vehicle.
        check : bool
            Fit only the parameters the runs determine (:func:`odin_ocp.validation.fitting.screening.identifiable`).
        warm : Fit, optional
            An earlier fit: its parameters start this one and, with ``check``, its
            fitted effects are accepted first (only the new ones are screened).
        final_jacobian : {"exact", "moved", "chord"}
            Where the standard errors come from (see :meth:`_solve`): the exact
            Jacobian at the solution; the exact one only if the effect parameters moved
            by more than half their resolution from the start (otherwise the starting
            Jacobian, equal to first order); or the quasi-Newton one.

        Raises
        ------
        IdentifiabilityError
            If an effect has no parameter the runs determine.
        """
        if final_jacobian not in ("exact", "moved", "chord"):
            raise ValueError(f"final_jacobian must be exact, moved or chord, not {final_jacobian!r}")
        with single_threaded_blas():
            return self._fit(effects, parameters, base, check, max_nfev, warm, final_jacobian)

    def refine(self, fit: Fit, base: Mapping[str, float] | None = None, max_nfev: int = 40) -> Fit:
        """``fit`` continued to the exact Jacobian at its solution (same parameters)."""
        if fit.jacobian == "exact":
            return fit
        names = [n for n in fit.fitted_names if ":" not in n]
        with single_threaded_blas():
            # From the exact Jacobian at the solution, as a fit that ends on it goes on.
            self.residuals.evaluate(names, self.residuals.start(names, base, fit), True, base)
            refined = self._solve(fit.effects, names, fit.dropped, base, max_nfev, warm=fit,
                                  final_jacobian="exact")
        refined.not_needed = fit.not_needed
        return refined

    def _fit(self, effects, parameters, base, check, max_nfev, warm, final_jacobian) -> Fit:
        settings = self.settings
        effect_of, resolution = settings.effect_of, settings.resolution
        effects = settings.check(effects)
        requested: list[str] = []
        for effect in effects:
            if warm is not None and effect in warm.params and parameters is None:
                # An accepted effect keeps the parameters it was fitted with.
                requested += [settings.full_name(effect, p) for p in warm.params[effect]]
            elif parameters is not None and effect in parameters:
                requested += [settings.full_name(effect, p) for p in parameters[effect]]
            else:
                requested += list(settings.fit_parameters(effect))
        dropped: dict[str, list[str]] = {}
        names = requested
        if check and requested:
            keep = [n for n in (warm.values() if warm is not None else {}) if n in requested]
            screen = screening.identifiable(self.residuals, requested, keep=keep, base=base, warm=warm)
            names, spreads = screen.names, screen.spreads
            for effect in effects:
                mine = [n for n in requested if effect_of(n) == effect]
                kept = [n for n in names if effect_of(n) == effect]
                dropped[effect] = [settings.short(n) for n in mine if n not in kept]
                if not kept:
                    def need(n):
                        return screen.needs.get(n, resolution(n) / 3)

                    best = min(mine, key=lambda n: spreads.get(n, math.inf) / need(n))
                    spread = spreads.get(best, math.inf)
                    known = "not at all" if not math.isfinite(spread) else f"only to +-{spread:.3g}"
                    raise IdentifiabilityError(
                        f"effect '{effect}' cannot be identified from run(s) {self.names}: "
                        f"the measured channels fix {best} {known}, it needs +-{need(best):.3g} "
                        f"(run too short or without the motion that excites it)")
            not_needed: dict[str, list[str]] = {}
            sparse: dict[str, list[str]] = {}
            for effect in effects:
                kept = [n for n in names if effect_of(n) == effect]
                accepted = any(effect_of(n) == effect for n in keep)
                if settings.sparse(effect) and len(kept) > 1 and not accepted:
                    others = [n for n in names if effect_of(n) != effect]
                    chosen = screening.sparse_subset(screen.linearisation, kept, others)
                    names = [n for n in names if effect_of(n) != effect or n in chosen]
                    not_needed[effect] = [settings.short(n) for n in kept if n not in chosen]
                    sparse[effect] = kept
            if warm is not None:
                for effect, params in warm.dropped.items():
                    dropped.setdefault(effect, list(params))
            fit = self._solve(effects, names, dropped, base, max_nfev, warm, final_jacobian)
            fit.not_needed = not_needed
            for effect, kept in sparse.items():
                fit = self._recheck_sparse(fit, effect, kept, screen.linearisation, base, max_nfev, final_jacobian)
            return fit
        return self._solve(effects, names, dropped, base, max_nfev, warm, final_jacobian)

    def _recheck_sparse(self, fit: Fit, effect: str, kept: list[str], start: screening.Linearisation,
                        base, max_nfev: int, final_jacobian: str) -> Fit:
        """``fit`` or, where its start was too far from linear to choose by, a better subset.

        The sparse subset of ``effect`` (among its identified parameters ``kept``) is
        chosen on the linearisation at the start of the fit. A model far off there (a
        weak thruster that turns the vehicle round, the heading tens of degrees out)
        is not linear: when the fit's residual is far from what that linearisation
        predicted, the subset is chosen again on the secant linearisation from the
        fit of every identified parameter, near the answer, and the better of the two
        subsets by BIC is kept.
        """
        names = list(fit.parameters)
        chosen = [n for n in names if n in kept]
        if len(chosen) == len(kept) or not screening.far_from_linear(start, names, fit.rss):
            return fit
        settings = self.settings
        every = [n for n in names if n not in kept] + kept
        full = self._solve(fit.effects, every, fit.dropped, base, max_nfev, fit, "exact")
        res, jac, _ = self.residuals.evaluate(every, self.residuals.start(every, base, full), True, base)
        values = full.values()
        moved = {n: values[n] - settings.neutral(n) for n in kept}
        secant = screening.secant_linearisation(every, res, jac, moved)
        again = screening.sparse_subset(secant, kept, [n for n in every if n not in kept])
        if sorted(again) == sorted(chosen):
            return fit
        refit = self._solve(fit.effects, [n for n in every if n not in kept or n in again], fit.dropped, base,
                            max_nfev, full, final_jacobian)
        if refit.bic >= fit.bic:
            return fit
        refit.not_needed = dict(fit.not_needed)
        refit.not_needed[effect] = [settings.short(n) for n in kept if n not in again]
        return refit

    def _solve(self, effects, names, dropped, base, max_nfev, warm=None, final_jacobian="exact") -> Fit:
        """Bounded Levenberg-Marquardt with Broyden-updated Jacobians (:func:`least_squares.solve`).

        A simulation with sensitivities costs four to eight plain ones, so the
        Jacobian is not recomputed at every iterate: the fit starts from the exact
        Jacobian columns already known (:meth:`RunResiduals.linearisation`), takes each step with
        plain simulations only and corrects the Jacobian by Broyden's update. An
        exact Jacobian is computed again only when a step fails to lower the
        residual, and, with ``final_jacobian="exact"``, once at the solution, where
        one more Gauss-Newton step must predict no improvement: the answer is then
        the exact least-squares optimum, and the covariance ``s^2 (J^T J)^-1`` uses
        the exact Jacobian there. Converged when the Gauss-Newton step predicts a
        decrease below a hundredth of the residual variance (the parameters are
        then within about a tenth of a standard error of the optimum).
        """
        resolution = self.settings.resolution
        theta0 = self.residuals.start(names, base, warm)
        nuisance = self.residuals.nuisance_names()
        lower, upper = self._limits(names)
        theta = np.clip(theta0, lower, upper)
        scale = np.array([resolution(n) for n in names] + [resolution(n) for _, n in nuisance])
        start_evals = self.residuals.evaluations
        res, jac, poses, exact = self.residuals.linearisation(names, theta, base)

        def plain(x):
            r, _, pose = self.residuals.evaluate(names, x, jacobian=False, base=base)
            return r, pose

        def exact_jacobian(x):
            return self.residuals.evaluate(names, x, jacobian=True, base=base)

        # The initial position enters as a pure translation (the Jacobian does not
        # depend on it); the heading turns the whole run (its Jacobian changes over
        # degrees, not over the 0.2 deg resolution).
        jacobian_scale = np.array([resolution(n) for n in names]
                                  + [np.inf if n[-1] in "xyz" else 5 * resolution(n) for _, n in nuisance])
        if not len(theta):  # nothing free (no effect, no pose channel fitted): the model as it is
            solution = least_squares.LeastSquaresSolution(theta, res, jac, exact, poses, True, "nothing to fit")
        else:
            solution = least_squares.solve(plain, exact_jacobian, theta, res, jac, exact, poses, lower, upper,
                                           scale, final=final_jacobian, moved_rows=len(names),
                                           max_iterations=max_nfev, jacobian_scale=jacobian_scale)
        return self._result(effects, names, dropped, solution, self.residuals.evaluations - start_evals)

    def polish(self, fit: Fit, base: Mapping[str, float] | None = None) -> Fit:
        """``fit`` taken to the least-squares optimum itself (:func:`least_squares.polish`).

        The model two commands report for the same runs and effects (the final model
        of a diagnosis, ``fit``'s) is polished, so that both give the same values and
        standard errors whatever path their fits took.
        """
        names = [n for n in fit.fitted_names if ":" not in n]
        nuisance = self.residuals.nuisance_names()
        resolution = self.settings.resolution
        lower, upper = self._limits(names)
        scale = np.array([resolution(n) for n in names] + [resolution(n) for _, n in nuisance])
        start_evals = self.residuals.evaluations
        with single_threaded_blas():
            theta = np.clip(self.residuals.start(names, base, fit), lower, upper)
            res, jac, poses, exact = self.residuals.linearisation(names, theta, base)
            solution = least_squares.polish(
                lambda x: self.residuals.evaluate(names, x, jacobian=True, base=base), theta, lower, upper, scale,
                start=(res, jac, poses) if exact else None)
        if not fit.success:
            solution.success, solution.message = False, fit.message
        elif not solution.success and solution.message != least_squares.OVERFLOW:
            # Converged by the fit's own test, only not to the polish's: still a success.
            solution.success, solution.message = True, fit.message
        polished = self._result(fit.effects, names, fit.dropped, solution, self.residuals.evaluations - start_evals)
        polished.not_needed = fit.not_needed
        return polished

    def _limits(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the effect parameters ``names`` and of every nuisance parameter, just inside."""
        lower, upper = [], []
        for name in names:
            lo, hi = self.settings.bounds(name)
            lower.append(lo)
            upper.append(hi)
        for r, name in self.residuals.nuisance_names():
            # Roll and pitch stay within what the first samples allow (a misfit model
            # would otherwise tilt the start to absorb a depth drift); position and
            # heading are free.
            coordinate = name.split(".")[1]
            channel = POSE_CHANNELS.index(coordinate)
            pr = self.residuals.prepared[r]
            reach = INITIAL_TILT_REACH * pr.initial_spread[channel] if coordinate in ("phi", "theta") else np.inf
            lower.append(pr.initial_pose[channel] - reach)
            upper.append(pr.initial_pose[channel] + reach)
        lower, upper = np.array(lower), np.array(upper)
        margin = np.where(np.isfinite(upper - lower), 1e-9 * (upper - lower), 0.0)
        return lower + margin, upper - margin

    def _result(self, effects, names, dropped, solution: least_squares.LeastSquaresSolution, evaluations: int) -> Fit:
        """The :class:`Fit` of a solution over ``names`` and the nuisance parameters."""
        settings = self.settings
        nuisance = self.residuals.nuisance_names()
        theta, res, jac, poses, exact = solution.x, solution.res, solution.jac, solution.payload, solution.exact
        success, message = solution.success, solution.message
        n, k = len(res), len(theta)
        # A fit stopped by an overflow still makes a (failed) result, without numpy's warnings.
        with np.errstate(all="ignore"):
            rss = float(res @ res)
            cov = least_squares.covariance(jac, res)
            se = np.sqrt(np.clip(np.diag(cov), 0, None))
            corr = cov / np.outer(se, se)
        params: dict[str, dict[str, float]] = {e: {} for e in effects}
        stderr: dict[str, dict[str, float]] = {e: {} for e in effects}
        keys = {}
        for name, value, error in zip(names, theta, se):
            effect, short = settings.effect_of(name), settings.short(name)
            params[effect][short] = float(value)
            stderr[effect][short] = float(error)
            keys[name] = (effect, short, settings.neutral(name))
        prepared = self.residuals.prepared
        predictions = {pr.run.name: pr.between_nodes(pose) for pr, pose in zip(prepared, poses)}
        initial = {pr.run.name: pr.initial_pose.copy() for pr in prepared}
        for (r, name), value in zip(nuisance, theta[len(names):]):
            initial[prepared[r].run.name][POSE_CHANNELS.index(name.split(".")[1])] = value
        rmse, run_rmse = self.residuals.rmse(poses)
        fitted_names = list(names) + [f"{prepared[r].run.name}:{n}" for r, n in nuisance]
        return Fit(effects=list(effects), params=params, stderr=stderr, rmse=rmse, run_rmse=run_rmse,
                   bic=bic(rss, n, k), rss=rss, n=n, k=k, success=success,
                   message=message, dropped=dropped, predictions=predictions,
                   initial_poses=initial, correlation=corr, fitted_names=fitted_names,
                   evaluations=evaluations, covariance=cov,
                   jacobian="exact" if exact else "chord", parameters=keys,
                   fit_percent=self.residuals.fit_percent(poses))


def fit_effects(runs: Sequence[Run], vehicle: Vehicle, effects: Sequence[str],
                noise: Mapping[str, float] | None = None) -> Fit:
    """Fit ``effects`` to ``runs`` on top of ``vehicle`` (see :class:`EffectFitter`)."""
    return EffectFitter(runs, vehicle, noise).fit(effects)


def checked_fit(fit: Fit) -> Fit:
    """``fit``, if it may be written: converged, with finite values and standard errors.

    Raises
    ------
    SolverError
        One line naming the effects (and the parameter that is not a number).
    """
    effects = ", ".join(fit.effects) or "the nominal model"
    if not fit.success:
        hint = " (bounds too wide for the fit's steps?)" if fit.message == least_squares.OVERFLOW else ""
        raise SolverError(f"the fit of {effects} did not converge: {fit.message}{hint}; nothing written")
    for name, (effect, short, _) in fit.parameters.items():
        value, error = fit.params[effect][short], fit.stderr[effect][short]
        if not (math.isfinite(value) and math.isfinite(error)):
            raise SolverError(f"the fit of {effects} gives {name} = {value:g} +- {error:g}, not a number: "
                              f"nothing written (check the bounds of {name})")
    return fit


def fitted_vehicle(vehicle: Vehicle, fit: Fit, date: str | None = None) -> Vehicle:
    """``vehicle`` with the fitted effects added and the fit appended to its history.

    The file's ``fitted:`` section is the list of every fit that made it, oldest
    first, each with its ``date`` (UTC, ISO 8601), ``effects``, ``values``, ``stderr``
    and ``correlation`` (by full parameter name; the covariance is
    ``stderr_i stderr_j correlation_ij``), ``runs`` and ``rmse``: refitting a fitted vehicle keeps
    the earlier fits' record. (A file written before the history holds one such record
    as a mapping; it becomes the first entry.) Only the fitted parameters are written;
    the others keep their values.
    """
    if date is None:
        date = datetime.now(timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    record = {
        "date": date,
        "effects": [e for e in fit.effects if fit.params.get(e)],
        "values": fit.values(),
        "stderr": {name: fit.stderr[effect][short] for name, (effect, short, _) in fit.parameters.items()},
        "correlation": fit.parameter_correlation(),
        "runs": list(fit.run_rmse),
        "rmse": fit.rmse,
    }
    earlier = vehicle.document.get("fitted")
    history = list(earlier) if isinstance(earlier, list) else [earlier] if isinstance(earlier, dict) else []
    grey = {e: p[GREY_SHORT] for e, p in fit.params.items() if p and is_grey(e)}
    if grey:
        record["parameters"] = sorted(grey)
        record["effects"] = [e for e in record["effects"] if not is_grey(e)]
    fitted = vehicle.with_effects({e: p for e, p in fit.params.items() if p and not is_grey(e)},
                                  fitted=history + [record])
    return with_parameters(fitted, grey)


def with_parameters(vehicle: Vehicle, values: Mapping[str, float]) -> Vehicle:
    """``vehicle`` with its own parameters (docs/spec.md section 10 names) set to ``values``.

    The values go into the vehicle's own fields (``drag: linear: roll:`` ...), not into
    its effects: the file reads as the vehicle with these values.
    """
    if not values:
        return vehicle
    document = copy.deepcopy(vehicle.document)
    merged = dict(vehicle.values)
    for name, value in values.items():
        if not is_grey(name):
            raise KeyError(f"{name!r} is not a vehicle parameter (docs/spec.md section 10)")
        merged[name] = float(value)
        keys = name.split(".")
        node = document
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = float(value)
    return replace(vehicle, values=merged, document=document)


def unidentified(exc: IdentifiabilityError, names: Sequence[str]) -> str | None:
    """The one of ``names`` that ``exc`` says the runs cannot identify (None: it names none)."""
    return next((n for n in names if f"effect '{n}' cannot" in str(exc)), None)


def fit_identifiable(fitter: EffectFitter, names: Sequence[str], warm: Fit, none_left: bool = False,
                     **options) -> tuple[Fit, dict[str, str]]:
    """Fit ``names`` together, leaving out those the runs cannot identify (one at a time); with
    ``none_left`` also the last (``warm`` is then the fit), else that one raises.

    Returns
    -------
    fit : Fit
    left_out : dict
        Name -> why the runs do not determine it.
    """
    names, left_out = list(names), {}
    while True:
        try:
            return fitter.fit(names, warm=warm, **options), left_out
        except IdentifiabilityError as exc:
            culprit = unidentified(exc, names)
            if culprit is None or (len(names) == 1 and not none_left):
                raise
            names.remove(culprit)
            left_out[culprit] = str(exc).split(": ", 1)[-1]
            if not names:
                return warm, left_out
