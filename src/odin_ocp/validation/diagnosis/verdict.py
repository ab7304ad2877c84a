"""The result of a diagnosis, and the diagnosis in words and as the docs/spec.md section 7 report."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .adequacy import Adequacy
from ..fitting.parameters import GREY_SHORT, RESOLUTION, FitSettings, is_grey
from ..fitting.result import Fit
from ..fitting.translational import trade_off_words
from ..runs.run_file import ANGLE_CHANNELS, MEASURED_CHANNELS, display_unit
from .significance import Candidate
from .views import DiagnosisViews


@dataclass
class Diagnosis(DiagnosisViews):
    """The result of :func:`~odin_ocp.validation.diagnosis.diagnose.diagnose`.

    Attributes
    ----------
    runs : list of str
        The runs diagnosed (a run given twice counts once).
    baseline : Fit
        The nominal model (initial poses fitted, no effect).
    candidates : list of Candidate
        Every identifiable effect fitted on its own, best BIC first.
    not_identifiable : dict
        Effect -> the reason it could not be fitted.
    steps : list of Fit
        The fit after each stepwise addition (``steps[i]`` has the first i + 1 selected effects).
    selected : list of str
    rounds : list of list of Candidate
        The candidates fitted in every stepwise round (round 0 is :attr:`candidates`).
    screened : list of dict
        For every stepwise round after the first: the candidates not refitted because
        Rao's score test gave them no BIC drop, with that estimate.
    deferred : list of dict
        For every stepwise round after the first: the candidates not refitted because
        their estimate was under half the BIC drop a refitted candidate reached.
    implausible : list of Candidate
        Significant candidates not selected because their fit is not physics.
    removed : list of (str, float)
        Effects selected, then dropped once later ones were in, with the BIC rise
        their removal cost (under the margin).
    rivals : dict
        Selected effect -> the significant candidates of its round whose BIC is within
        the significance margin of it: the runs cannot tell them apart.
    holdout : dict or None
        With two or more runs: the held-out run and its RMSE before and after.
    adequacy : Adequacy or None
        The residual tests of the final model (:mod:`odin_ocp.validation.diagnosis.adequacy`).
    warnings, notes : list of str
        What makes the runs suspect (inputs beyond the vehicle's limits), and how they
        were taken (a run given twice).
    given_runs : list of str
        The runs as given.
    """

    runs: list[str]
    baseline: Fit
    candidates: list[Candidate]
    not_identifiable: dict[str, str]
    steps: list[Fit]
    selected: list[str]
    rounds: list[list[Candidate]] = field(default_factory=list)
    screened: list[dict[str, float]] = field(default_factory=list)
    deferred: list[dict[str, float]] = field(default_factory=list)
    implausible: list[Candidate] = field(default_factory=list)
    rivals: dict[str, list[Candidate]] = field(default_factory=dict)
    removed: list[tuple[str, float]] = field(default_factory=list)
    holdout: dict | None = None
    adequacy: Adequacy | None = None
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    given_runs: list[str] = field(default_factory=list)
    settings: FitSettings | None = None
    simulations: int = 0
    #: Per run given: the sensor checks (:class:`~odin_ocp.validation.comparison.sensor_checks.SensorChecks`).
    sensor_checks: list = field(default_factory=list)
    #: Free runs of the whole fitted runs and of the runs left out
    #: (:func:`~odin_ocp.validation.diagnosis.free_run.free_runs`).
    estimation: list[dict] = field(default_factory=list)
    #: Effects and vehicle parameters refined in every model (``diagnose(refine=...)``), first in :attr:`selected`.
    refined: list[str] = field(default_factory=list)
    validation: list[dict] = field(default_factory=list)
    #: How the runs were fitted (:class:`~odin_ocp.validation.diagnosis.method.DiagnosisMethod`).
    method: object | None = None
    #: Run name -> its :class:`~odin_ocp.validation.fitting.stretches.RunWindow` (fitted and validation runs).
    windows: dict = field(default_factory=dict)
    #: The models of the path scored by cross-validation
    #: (:class:`~odin_ocp.validation.diagnosis.cross_validation.ScoredModel`), what a fold held
    #: out (``"day"``, ``"run"``), the index of the model kept and what that cut off.
    cross_validation: list = field(default_factory=list)
    per_run: list = field(default_factory=list)  # fitted per run: odin_ocp.validation.diagnosis.per_run
    cross_validation_kind: str = ""
    cross_validation_chosen: int = 0
    cross_validation_dropped: list[str] = field(default_factory=list)
    cross_validation_folds: int = 0
    attitude: dict = field(default_factory=dict)  # the attitude decision: see _attitude_words

    @property
    def final(self) -> Fit:
        """The final model: the last stepwise fit (the nominal one when nothing was selected)."""
        return self.steps[-1] if self.steps else self.baseline

    @property
    def explained(self) -> bool:
        """The final model explains every run down to its sensor noise (docs/spec.md section 7)."""
        return self.adequacy.explained if self.adequacy is not None else False

    def fitted_vehicle(self):
        """The vehicle with the final model's values, to be written; None when the answer is the vehicle given.

        Nothing is written when nothing was kept, when the fitted model predicts the
        validation runs worse than the vehicle given, or when its fit did not converge.
        """
        from ..fitting.effect_fitter import fitted_vehicle

        if not self.selected or self.settings is None or not self.final.success:
            return None
        if any(line.startswith("WORSE") for line in self.headline()):
            return None
        return fitted_vehicle(self.settings.vehicle, self.final)

    def report(self, written: str | None = None) -> dict:
        """The diagnosis report of docs/spec.md section 7 (``written``: the fitted vehicle file, if any)."""
        return _report(self, written)

    def _channels(self) -> list[str]:
        """The channels the fits used (those of the final fit's residuals)."""
        return [c for c in MEASURED_CHANNELS if c in self.final.rmse]

    def headline(self, written: str | None = None) -> list[str]:
        """At most 10 lines: what the verdict says first (docs/spec.md section 7 ``headline``)."""
        from .views import headline_lines

        return headline_lines(self, written)

    def verdict(self, written: str | None = None) -> str:
        """The diagnosis in plain words: the headline (:meth:`headline`), then the details."""
        return "\n".join(self.headline(written)) + "\n\n" + self.details()

    def details(self) -> str:
        """The diagnosis in plain words, after the headline."""
        plural = "s" if len(self.runs) > 1 else ""
        if self.explained:
            text = self._explained_words(plural)
        else:
            text = self._unexplained_words(plural)
        text += self._rival_words()
        if self.removed:
            text += " " + " ".join(
                f"{_capital(e)} was selected, then dropped: once the others were in, the model is "
                + (f"better without it (BIC {-cost:.1f} lower)." if cost < 0 else
                   f"hardly better with it (BIC only {cost:.1f} lower).") for e, cost in self.removed)
        if self.implausible:
            text += " " + " ".join(
                f"{_capital(c.effect)} would fit better, but only with {_join(c.flags)}: not physics, "
                f"so not selected." for c in self.implausible)
        if self.refined:
            text += f" Refined in every model (not on trial): {', '.join(self.refined)}."
            flags = [flag for name in self.refined if self.settings is not None and name in self.final.params
                     for flag in self.settings.implausibility(name, self.final.params[name])]
            if flags:
                text += (f" Of these, {_join(flags)}: not physics; {'it stands' if len(flags) == 1 else 'they stand'} "
                         f"for something no effect covers.")
        text += _attitude_words(self.attitude.get("method", {}), self.attitude.get("trade_offs", []))
        text += self._holdout_words()
        text += self._validation_words()
        if self.not_identifiable:
            text += f" Not identifiable from these runs: {', '.join(sorted(self.not_identifiable))}."
        sensors = ["Sensor check: " + w + "." for checks in self.sensor_checks for w in checks.words()]
        return " ".join(["Warning: " + w + "." for w in self.warnings] + ["Note: " + n + "." for n in self.notes]
                        + sensors + [text])

    def _explained_words(self, plural: str) -> str:
        if not self.selected:
            text = (f"The nominal model explains the run{plural} to the sensor noise: no candidate effect "
                    f"is significant (position RMSE {_m(self.baseline.position_rmse)}")
            attitude = _worst_attitude(self.baseline.rmse)
            if attitude:
                text += f", {attitude[0]} {attitude[1]:.2f} deg"
            return text + ")."
        return (f"The model is missing {self._effects_words()}; with {'it' if len(self.selected) == 1 else 'them'} "
                f"{self._change_words()}, and the model explains the run{plural} down to the sensor noise.")

    def _unexplained_words(self, plural: str) -> str:
        where = self.adequacy.words(len(self.runs)) if self.adequacy is not None else "not tested"
        text = f"The model does not explain the run{plural} down to the sensor noise: {where}."
        if self.selected:
            text += (f" Of the candidate effects, {self._effects_words()} "
                     f"{'helps' if len(self.selected) == 1 else 'help'} ({self._change_words()}), "
                     f"but that is not the whole answer: physics that none of the candidates "
                     f"covers is missing.")
        else:
            text += (" None of the candidate effects explains it: the missing physics is none of them "
                     "(write it as a user effect, --effect-file).")
        return text

    def _rival_words(self) -> str:
        words = []
        for effect, rivals in self.rivals.items():
            if not rivals or effect not in self.selected:
                continue
            step = self.steps[self.selected.index(effect)]
            chosen = describe_effect(effect, step.params[effect], step.stderr[effect], self._units(effect))
            others = _join([describe_effect(c.effect, c.fit.params[c.effect], c.fit.stderr[c.effect],
                                            self._units(c.effect)) for c in rivals])
            gap = max(c.fit.bic - step.bic for c in rivals)
            words.append(f" These runs cannot tell {chosen} from {others} (BIC within {gap:.1f}): a run with "
                         f"sharp command steps in a well-measured channel (heading, depth) tells them apart.")
        return "".join(words)

    def _effects_words(self) -> str:
        final = self.final
        return _join([describe_effect(e, final.params[e], final.stderr[e], self._units(e)) for e in self.selected])

    def _units(self, effect: str) -> dict[str, str]:
        if self.settings is None:
            return {}
        if is_grey(effect):
            return {GREY_SHORT: self.settings.unit(effect)}
        return {short: self.settings.unit(self.settings.full_name(effect, short))
                for short in self.settings.model.effect(effect).parameters}

    def _change_words(self) -> str:
        """How the error changes from the nominal to the final model, without contradicting itself."""
        before, after = self.baseline.position_rmse, self.final.position_rmse
        pieces = []
        if math.isfinite(before) and math.isfinite(after):  # a run without position says nothing of it
            pieces.append(_moves("the position RMSE", before, after, _m))
        worst = _worst_attitude(self.baseline.rmse)
        rates = [(c, self.baseline.rmse[c]) for c in ("p", "q", "r") if c in self.baseline.rmse]
        for found, unit in ((worst, "deg"), (max(rates, key=lambda cv: cv[1]) if rates else None, "deg/s")):
            if found and (found[1] > 1.0 or not pieces):
                channel = found[0]
                now = self.final.rmse[channel]
                pieces.append(_moves(f"the {channel} RMSE", found[1], now, lambda v, unit=unit: f"{v:.2f} {unit}"))
        return " and ".join(pieces)

    def _holdout_words(self) -> str:
        if self.holdout is None:
            if self.notes and len(self.runs) < 2 <= len(self.given_runs):
                return " No independent check: every run given is the same run."
            return ""
        h = self.holdout
        if not self.selected:
            return f" Run '{h['run']}' alone agrees: position RMSE {_m(h['before'])}."
        text = (f" Checked on run '{h['run']}', which the fit did not use: position RMSE "
                f"{_m(h['before'])} with the nominal model, {_m(h['after'])} with the fitted "
                f"effects ({'confirmed' if h['confirmed'] else 'NOT confirmed'})")
        if h.get("borrowed"):
            text += (f"; {', '.join(h['borrowed'])} taken from the fit on all runs, "
                     f"the other runs alone do not determine {'it' if len(h['borrowed']) == 1 else 'them'}")
        return text + "."

    def _validation_words(self) -> str:
        """Whether the runs left out are explained too (never a run fitted far above its noise)."""
        if not self.validation:
            return ""
        gains = []
        for entry in self.validation:
            cells = [f"{c} {entry['baseline']['fit_percent'].get(c, math.nan):.1f} -> {v:.1f} %"
                     for c, v in entry["final"]["fit_percent"].items() if math.isfinite(v)]
            gains.append(f"'{entry['run']}' ({', '.join(cells)})")
        text = f" On the runs left out, simulated free from their measured start, the fit % goes {_join(gains)}"
        explained = [e["run"] for e in self.validation if e["explained"]]
        if len(explained) == len(self.validation):
            return text + ": the validation runs are explained too, down to their noise."
        missing = [e for e in self.validation if not e["explained"]]
        words = "; ".join(f"run '{e['run']}': " + "; ".join(e["unexplained"][:3]) for e in missing)
        return (text + f". The validation run{'s' if len(missing) > 1 else ''} "
                f"{_join([repr(e['run']) for e in missing])} {'are' if len(missing) > 1 else 'is'} NOT explained "
                f"down to the noise: {words}.")

    def summary_lines(self) -> list[str]:
        """A human-readable table of the candidates and the selection."""
        lines = [f"runs: {', '.join(self.runs)}",
                 f"baseline (nominal model): position RMSE {_m(self.baseline.position_rmse)}; "
                 + _rmse_text(self.baseline.rmse),
                 "candidates (each fitted on its own, best BIC first):"]
        for c in self.candidates:
            units = self._units(c.effect)
            params = ", ".join(f"{k} = {_value(c.effect, k, v, units.get(k, ''))} "
                               f"+- {_value(c.effect, k, c.fit.stderr[c.effect][k], units.get(k, ''))}"
                               for k, v in c.fit.params[c.effect].items())
            flag = "SIGNIFICANT" if c.significant else "not significant"
            lines.append(f"  {c.effect:14s} BIC {c.fit.bic:10.1f}  pos RMSE {_m(c.fit.position_rmse):>8s}  "
                         f"{flag:15s} [{c.why()}]  {params}")
            if c.flags:
                lines.append(f"  {'':14s} IMPLAUSIBLE: {_join(c.flags)}")
        for effect, reason in self.not_identifiable.items():
            lines.append(f"  {effect:14s} not identifiable: {reason}")
        lines += _path_lines(self)
        from .free_run import table_lines

        if self.estimation:
            lines += table_lines(self.estimation, "free runs of the fitted runs (nominal -> fitted):")
        if self.validation:
            lines += table_lines(self.validation, "validation runs left out of the fit (nominal -> fitted):")
        if self.adequacy is not None:
            lines.append("residual tests of the final model (RMSE / noise, Ljung-Box p, largest input correlation):")
            for c in self.adequacy.channels:
                lines.append(f"  {c.run if len(self.runs) > 1 else '':s}{' ' if len(self.runs) > 1 else ''}"
                             f"{c.channel:6s} {c.ratio:6.2f}  p {c.whiteness_p:8.2g}  "
                             f"{c.input_correlation:+.2f}  {'explained' if c.explained else 'NOT EXPLAINED'}")
        return lines


def _path_lines(diagnosis: Diagnosis) -> list[str]:
    """The stepwise path of :meth:`Diagnosis.summary_lines`: the refined block as one fit (it is
    one), then each effect added on top."""
    if not diagnosis.selected:
        return ["stepwise selection: nothing selected"]
    n = len([e for e in diagnosis.refined if e in diagnosis.selected])
    path = ([(f"refined ({n} together)", diagnosis.steps[n - 1])] if n else []) + \
        list(zip(diagnosis.selected, diagnosis.steps))[n:]
    return ["stepwise selection:"] + [f"  {i}. + {effect:12s} position RMSE {_m(step.position_rmse)}; "
                                      + _rmse_text(step.rmse) for i, (effect, step) in
                                      enumerate(path, start=0 if n else 1)]


def _report(diagnosis: Diagnosis, written: str | None) -> dict:
    """:meth:`Diagnosis.report`."""
    def rounded(values: Mapping[str, float], digits: int = 6) -> dict:
        return {k: _round(v, digits) for k, v in values.items()}

    return {
        "runs": list(diagnosis.runs),
        "baseline": {"rmse": rounded(diagnosis.baseline.rmse), "fit_percent": rounded(diagnosis.baseline.fit_percent)},
        "candidates": [
            {"effect": c.effect, "params": rounded(c.fit.params[c.effect]),
             "stderr": rounded(c.fit.stderr[c.effect]), "rmse": rounded(c.fit.rmse),
             "bic": _round(c.fit.bic), "significant": bool(c.significant), "plausible": c.plausible}
            for c in diagnosis.candidates],
        # The final model's values, to the digits fit writes them; rmse after each step.
        "selected": [
            {"effect": effect, "params": rounded(diagnosis.final.params[effect], 12),
             "stderr": rounded(diagnosis.final.stderr[effect], 12), "rmse": rounded(step.rmse)}
            for effect, step in zip(diagnosis.selected, diagnosis.steps)],
        "final": {"rmse": rounded(diagnosis.final.rmse), "fit_percent": rounded(diagnosis.final.fit_percent)},
        "explained": diagnosis.explained,
        "unexplained": diagnosis.adequacy.report() if diagnosis.adequacy is not None else [],
        "sensor_checks": [checks.to_dict() for checks in diagnosis.sensor_checks],
        **({"estimation": [_window_entry(diagnosis, e) for e in diagnosis.estimation]} if diagnosis.estimation else {}),
        **({"validation": [_window_entry(diagnosis, e) for e in diagnosis.validation]} if diagnosis.validation else {}),
        **({"refined": list(diagnosis.refined)} if diagnosis.refined else {}),
        **({"method": {**diagnosis.method.to_dict(diagnosis._channels()), **diagnosis.attitude.get("method", {})}}
           if diagnosis.method is not None else {}),
        **({"trade_offs": [dict(p, correlation=_round(p["correlation"], 4)) for p in diagnosis.attitude["trade_offs"]]}
           if diagnosis.attitude.get("trade_offs") else {}),
        **({"cross_validation": {"folds": diagnosis.cross_validation_kind,
                                 "models": [m.to_dict() for m in diagnosis.cross_validation],
                                 "chosen": diagnosis.cross_validation_chosen}} if diagnosis.cross_validation else {}),
        **({"per_run": [found.to_dict() for found in diagnosis.per_run]} if diagnosis.per_run else {}),
        "headline": diagnosis.headline(written),
    }


def _attitude_words(attitude: dict, trade_offs: Sequence[dict]) -> str:
    """The verdict's words on the measured attitude as input (docs/spec.md section 14).

    ``attitude``: ``Diagnosis.attitude["method"]``, the decision and the translational fit it called
    for (:meth:`~odin_ocp.validation.fitting.translational.TranslationalPlan.method`; the whole
    ``Diagnosis.attitude`` is empty when the rotation is simulated); ``trade_offs``:
    ``Diagnosis.attitude["trade_offs"]``, the fitted parameters the runs cannot tell apart
    (:func:`~odin_ocp.validation.fitting.translational.correlated_parameters`).
    """
    text = ""
    if attitude.get("attitude") == "measured":
        why = attitude["attitude_why"]
        text += f" {why[:1].upper()}{why[1:]}."
    if trade_offs:
        text += " " + " ".join(trade_off_words(trade_offs))
    if attitude.get("translational"):
        text += " " + attitude["translational"]["trade_off"]
    return text


def _window_entry(diagnosis: Diagnosis, entry: dict) -> dict:
    """A free-run entry as the report writes it (docs/spec.md section 7 ``validation``)."""
    out = _free_entry(entry)
    window = diagnosis.windows.get(entry["run"])
    if window is not None:
        out.update(window.report_fields())
    return out


def _capital(effect: str) -> str:
    text = effect.replace("_", " ")
    return text[:1].upper() + text[1:]


def _round(value: float, digits: int = 6) -> float:
    if value is None or not math.isfinite(value):
        return value
    return float(f"{value:.{digits}g}")


def _m(value: float) -> str:
    if not math.isfinite(value):
        return "-"  # the runs measure no position
    return f"{value:.3f} m" if value < 10 else f"{value:.1f} m"


def _rmse_text(rmse: Mapping[str, float]) -> str:
    return ", ".join(f"{c} {v:.3f} {display_unit(c)}" for c, v in rmse.items())


def _worst_attitude(rmse: Mapping[str, float]):
    attitude = [(c, rmse[c]) for c in ANGLE_CHANNELS if c in rmse]
    return max(attitude, key=lambda item: item[1]) if attitude else None


def _join(parts: Sequence[str]) -> str:
    if len(parts) <= 1:
        return "".join(parts)
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def _value(effect: str, name: str, value: float, unit: str = "") -> str:
    if effect == "current":
        return f"{value * 100:.2f} cm/s"
    if effect in ("thruster_lag", "thruster_delay"):
        return f"{value:.3f} s"
    if effect == "buoyancy":
        return f"{value:.2f} N"
    if effect == "yaw_moment":
        return f"{value:.3f} N m"
    if effect == "trim":
        return f"{value * 1000:.2f} mm"
    if unit and unit != "1":
        return f"{value:.4g} {unit}"
    return f"{value:.3f}"


def _factors(params: Mapping[str, float], resolution: float, what: str) -> str:
    """Factors on several axes in words ("35 % more drag in surge and sway")."""
    axes = [(d, f) for d, f in params.items() if abs(f - 1) >= resolution / 2] or list(params.items())
    if max(f for _, f in axes) - min(f for _, f in axes) < 0.05:
        change = (float(np.mean([f for _, f in axes])) - 1) * 100
        return f"{abs(change):.0f} % {'more' if change > 0 else 'less'} {what} in {_join([d for d, _ in axes])}"
    return f"{what} factors of " + _join([f"{f:.2f} in {d}" for d, f in axes])


def describe_effect(effect: str, params: Mapping[str, float], stderr: Mapping[str, float] | None = None,
                    units: Mapping[str, str] | None = None) -> str:
    """One effect in plain words ("a water current of 3.3 cm/s towards 69 deg").

    A user effect (docs/spec.md section 11) is named with its fitted parameters, their
    standard errors and ``units``.
    """
    stderr = stderr or {}
    if effect == "current":
        cx, cy = params.get("cx", 0.0), params.get("cy", 0.0)
        speed = math.hypot(cx, cy)
        heading = round(math.degrees(math.atan2(cy, cx))) % 360
        return f"a water current of {speed * 100:.1f} cm/s towards {heading:.0f} deg"
    if effect == "drag":
        return _factors(params, RESOLUTION["drag"], "drag")
    if effect == "added_mass":
        return _factors(params, RESOLUTION["added_mass"], "added mass")
    if effect == "inertia":
        return _factors(params, RESOLUTION["inertia"], "moment of inertia")
    if effect == "thruster_gain":
        off = [(k, g) for k, g in params.items() if abs(g - 1) >= RESOLUTION["thruster_gain"] / 2]
        if not off:
            off = [max(params.items(), key=lambda item: abs(item[1] - 1))]
        return _join([f"thruster {k[1:]} delivering {g * 100:.0f} % of its command" for k, g in off])
    if effect == "thruster_lag":
        return f"a thruster lag of {params['tau']:.2f} s"
    if effect == "thruster_delay":
        return f"a thruster delay of {params['d']:.2f} s"
    if effect == "reverse_gain":
        return f"thrusters delivering {params['r'] * 100:.0f} % of their thrust in reverse"
    if effect == "buoyancy":
        delta = params["delta"]
        return f"{abs(delta):.2f} N {'more' if delta > 0 else 'less'} buoyancy than the model has"
    if effect == "yaw_moment":
        return f"a constant yaw moment of {params['n']:.3f} N m"
    if effect == "body_force":
        return "a constant body force of " + _join([f"{v:+.2f} N along {a[1]}" for a, v in params.items()])
    if effect == "sensor_offset":
        sensors = {}
        for name, value in params.items():
            sensors.setdefault(name.split(".")[0], []).append(f"{name[-1]} {value:+.3f} m")
        return _join([f"the {'DVL' if s == 'dvl' else 'depth sensor'} at {', '.join(v)} from the centre of gravity"
                      for s, v in sensors.items()])
    if effect == "thruster_position":
        return _join([f"thruster {k[1:]} {abs(v) * 100:.1f} cm {'lower' if v > 0 else 'higher'} than the file says"
                      for k, v in params.items()])
    if effect == "thrust_scale":
        return f"every thruster delivering {params['k'] * 100:.0f} % of its thrust"
    if effect == "thrust_dead_zone":
        return f"thrusters delivering nothing within {params['d']:.2f} N of zero thrust and that much less beyond"
    if effect == "supply_sag":
        return (f"a supply that sags under the thrusters' load, every thrust divided by 1 + {params['c']:.3g} x "
                f"the sum of the thrusts' magnitudes in kN")
    if effect == "trim":
        x, y = params.get("x", 0.0), params.get("y", 0.0)
        parts = [f"{abs(v) * 1000:.1f} mm {(fwd if v > 0 else aft)}" for v, fwd, aft in
                 ((x, "forward", "aft"), (y, "to starboard", "to port")) if abs(v) >= RESOLUTION["trim"] / 2]
        return "the centre of gravity " + (_join(parts) or "at the body origin") + " of the body origin"
    units = units or {}
    if is_grey(effect) and GREY_SHORT in params:
        unit = units.get(GREY_SHORT, "")
        error = f" +- {stderr[GREY_SHORT]:.2g}" if GREY_SHORT in stderr else ""
        return f"{effect} = {params[GREY_SHORT]:.4g}{error} {unit}".rstrip()
    values = ", ".join(f"{k} = {_value(effect, k, v, units.get(k, ''))}"
                       + (f" +- {_value(effect, k, stderr[k], units.get(k, ''))}" if k in stderr else "")
                       for k, v in params.items())
    return f"the user effect '{effect}' with {values}"


def _free_entry(entry: dict) -> dict:
    """A free-run entry as the report writes it (docs/spec.md section 7 ``validation``)."""
    keys = ("rmse", "fit_percent", "horizon_fit_percent")
    return {"run": entry["run"],
            "baseline": {k: {c: _round(v) for c, v in entry["baseline"][k].items()} for k in keys if k in entry["baseline"]},
            "final": {k: {c: _round(v) for c, v in entry["final"][k].items()} for k in keys if k in entry["final"]},
            "explained": entry["explained"],
            **({"horizon_s": entry["horizon_s"],
                "horizon_fit_percent": {c: _round(v) for c, v in entry["horizon_fit_percent"].items()},
                "hold_fit_percent": {c: _round(v) for c, v in entry["hold_fit_percent"].items()}}
               if "horizon_s" in entry else {})}


def channel_names(rmse: Mapping[str, float]) -> list[str]:
    """Channels of an RMSE mapping in state order."""
    return [c for c in MEASURED_CHANNELS if c in rmse]


def _moves(what: str, before: float, after: float, shown) -> str:
    """``what`` falls or rises from one value to the other, or stays at one (equal as printed)."""
    if shown(before) == shown(after):
        return f"{what} stays at {shown(after)}"
    return f"{what} {'falls' if after < before else 'rises'} from {shown(before)} to {shown(after)}"
