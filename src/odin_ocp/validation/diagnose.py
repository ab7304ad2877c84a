"""Which physical effect is the model missing? Candidate fits, BIC ranking, stepwise selection.

:func:`diagnose` fits every candidate effect of docs/spec.md section 6 on its own to the
given runs (:mod:`odin_ocp.validation.identify`), ranks them by BIC, then selects effects
stepwise: the best significant candidate is added, every remaining candidate is
refitted on top of it (all selected effects refitted together, so a current and a
drag factor, which confound each other, are always fitted jointly), until nothing
more is significant. ``exhaustive=False`` refits only the candidates still
significant in the round before: faster, but blind to an effect masked by another.
With two or more runs the selected model is fitted without the last run and checked on it.

A candidate is *significant* against the model it would be added to when all
three hold:

1. its BIC is lower by at least :data:`BIC_MARGIN` (10: "very strong" evidence on
   the Kass & Raftery scale);
2. its parameters differ from their neutral values beyond noise: Wald statistic
   above the chi-square quantile at level :data:`WALD_LEVEL` (0.999) for its number
   of fitted parameters;
3. the departure matters in practice: at least one parameter is off its neutral
   value by half its resolution (:data:`odin_ocp.validation.identify.RESOLUTION`), so a
   statistically detectable but negligible effect (a 1 mm/s current) is not
   reported as missing physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.stats import chi2

from ..common.errors import IdentifiabilityError
from .identify import FIT_PARAMETERS, RESOLUTION, Fit, Problem, check_effects, neutral
from .runs import ANGLE_CHANNELS, POSE_CHANNELS, Run, display_unit
from ..model.vehicle import Vehicle, load_vehicle

BIC_MARGIN = 10.0
WALD_LEVEL = 0.999
#: Candidate effects, in the order of docs/spec.md section 6.
CANDIDATES: tuple[str, ...] = tuple(FIT_PARAMETERS)


@dataclass
class Candidate:
    """One effect fitted on top of a reference model.

    Attributes
    ----------
    effect : str
    fit : Fit
        The fit with this effect added.
    delta_bic : float
        BIC of the reference minus BIC with the effect (positive: better).
    wald : float
        Wald statistic of the effect's parameters against neutral.
    wald_threshold : float
    largest_departure : float
        Largest |value - neutral| / resolution over the effect's parameters.
    significant : bool
    """

    effect: str
    fit: Fit
    delta_bic: float
    wald: float
    wald_threshold: float
    largest_departure: float
    significant: bool

    def why(self) -> str:
        """Plain-words reason for the significance decision."""
        checks = [f"BIC drop {self.delta_bic:.1f} (needs {BIC_MARGIN:g})",
                  f"Wald {self.wald:.1f} (needs {self.wald_threshold:.1f})",
                  f"departure {self.largest_departure:.2f} resolution (needs 0.5)"]
        return ", ".join(checks)


@dataclass
class Diagnosis:
    """The result of :func:`diagnose`.

    Attributes
    ----------
    runs : list of str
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
    holdout : dict or None
        With two or more runs: the held-out run and its RMSE before and after.
    """

    runs: list[str]
    baseline: Fit
    candidates: list[Candidate]
    not_identifiable: dict[str, str]
    steps: list[Fit]
    selected: list[str]
    rounds: list[list[Candidate]] = field(default_factory=list)
    screened: list[dict[str, float]] = field(default_factory=list)
    holdout: dict | None = None
    simulations: int = 0

    @property
    def final(self) -> Fit:
        return self.steps[-1] if self.steps else self.baseline

    def report(self) -> dict:
        """The diagnosis report of docs/spec.md section 7."""
        def rounded(values: Mapping[str, float]) -> dict:
            return {k: _round(v) for k, v in values.items()}

        return {
            "runs": list(self.runs),
            "baseline": {"rmse": rounded(self.baseline.rmse)},
            "candidates": [
                {"effect": c.effect, "params": rounded(c.fit.params[c.effect]),
                 "stderr": rounded(c.fit.stderr[c.effect]), "rmse": rounded(c.fit.rmse),
                 "bic": _round(c.fit.bic), "significant": bool(c.significant)}
                for c in self.candidates],
            "selected": [
                {"effect": effect, "params": rounded(step.params[effect]), "rmse": rounded(step.rmse)}
                for effect, step in zip(self.selected, self.steps)],
            "final": {"rmse": rounded(self.final.rmse)},
        }

    def verdict(self) -> str:
        """The diagnosis in plain words."""
        before = self.baseline.position_rmse
        if not self.selected:
            text = (f"The nominal model explains the run{'s' if len(self.runs) > 1 else ''} "
                    f"to the sensor noise: no candidate effect is significant "
                    f"(position RMSE {_m(before)}")
            attitude = _worst_attitude(self.baseline.rmse)
            if attitude:
                text += f", {attitude[0]} {attitude[1]:.2f} deg"
            text += ")."
        else:
            final = self.final
            parts = [describe_effect(e, final.params[e], final.stderr[e]) for e in self.selected]
            text = f"The model is missing {_join(parts)}; with {'it' if len(parts) == 1 else 'them'} " \
                   f"the position RMSE falls from {_m(before)} to {_m(final.position_rmse)}"
            worst = _worst_attitude(self.baseline.rmse)
            if worst and worst[1] > 1.0:
                channel = worst[0]
                text += f" and the {channel} RMSE from {worst[1]:.2f} deg to {final.rmse[channel]:.2f} deg"
            text += "."
        if self.holdout is not None:
            h = self.holdout
            if self.selected:
                text += (f" Checked on run '{h['run']}', which the fit did not use: position RMSE "
                         f"{_m(h['before'])} with the nominal model, {_m(h['after'])} with the fitted "
                         f"effects ({'confirmed' if h['confirmed'] else 'NOT confirmed'})")
                if h.get("borrowed"):
                    text += (f"; {', '.join(h['borrowed'])} taken from the fit on all runs, "
                             f"the other runs alone do not determine {'it' if len(h['borrowed']) == 1 else 'them'}")
                text += "."
            else:
                text += f" Run '{h['run']}' alone agrees: position RMSE {_m(h['before'])}."
        if self.not_identifiable:
            names = ", ".join(sorted(self.not_identifiable))
            text += f" Not identifiable from these runs: {names}."
        return text

    def summary_lines(self) -> list[str]:
        """A human-readable table of the candidates and the selection."""
        lines = [f"runs: {', '.join(self.runs)}",
                 f"baseline (nominal model): position RMSE {_m(self.baseline.position_rmse)}; "
                 + _rmse_text(self.baseline.rmse),
                 "candidates (each fitted on its own, best BIC first):"]
        for c in self.candidates:
            params = ", ".join(f"{k} = {_value(c.effect, k, v)} +- {_value(c.effect, k, c.fit.stderr[c.effect][k])}"
                               for k, v in c.fit.params[c.effect].items())
            flag = "SIGNIFICANT" if c.significant else "not significant"
            lines.append(f"  {c.effect:14s} BIC {c.fit.bic:10.1f}  pos RMSE {_m(c.fit.position_rmse):>8s}  "
                         f"{flag:15s} [{c.why()}]  {params}")
        for effect, reason in self.not_identifiable.items():
            lines.append(f"  {effect:14s} not identifiable: {reason}")
        if self.selected:
            lines.append("stepwise selection:")
            for i, (effect, step) in enumerate(zip(self.selected, self.steps), start=1):
                lines.append(f"  {i}. + {effect:12s} position RMSE {_m(step.position_rmse)}; "
                             + _rmse_text(step.rmse))
        else:
            lines.append("stepwise selection: nothing selected")
        return lines


def _round(value: float, digits: int = 6) -> float:
    if value is None or not math.isfinite(value):
        return value
    return float(f"{value:.{digits}g}")


def _m(value: float) -> str:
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


def _value(effect: str, name: str, value: float) -> str:
    if effect == "current":
        return f"{value * 100:.2f} cm/s"
    if effect == "thruster_lag":
        return f"{value:.3f} s"
    if effect == "buoyancy":
        return f"{value:.2f} N"
    if effect == "yaw_moment":
        return f"{value:.3f} N m"
    return f"{value:.3f}"


def describe_effect(effect: str, params: Mapping[str, float], stderr: Mapping[str, float] | None = None) -> str:
    """One effect in plain words ("a water current of 3.3 cm/s towards 69 deg")."""
    stderr = stderr or {}
    if effect == "current":
        cx, cy = params.get("cx", 0.0), params.get("cy", 0.0)
        speed = math.hypot(cx, cy)
        heading = math.degrees(math.atan2(cy, cx)) % 360
        return f"a water current of {speed * 100:.1f} cm/s towards {heading:.0f} deg"
    if effect == "drag":
        dofs = [(d, f) for d, f in params.items() if abs(f - 1) >= RESOLUTION["drag"] / 2] or list(params.items())
        factors = {round(f, 2) for _, f in dofs}
        if len(factors) == 1 or max(f for _, f in dofs) - min(f for _, f in dofs) < 0.05:
            mean = float(np.mean([f for _, f in dofs]))
            change = (mean - 1) * 100
            return (f"{abs(change):.0f} % {'more' if change > 0 else 'less'} drag in "
                    f"{_join([d for d, _ in dofs])}")
        return "drag factors of " + _join([f"{f:.2f} in {d}" for d, f in dofs])
    if effect == "thruster_gain":
        off = [(k, g) for k, g in params.items() if abs(g - 1) >= RESOLUTION["thruster_gain"] / 2]
        if not off:
            off = [max(params.items(), key=lambda item: abs(item[1] - 1))]
        return _join([f"thruster {k[1:]} delivering {g * 100:.0f} % of its command" for k, g in off])
    if effect == "thruster_lag":
        return f"a thruster lag of {params['tau']:.2f} s"
    if effect == "buoyancy":
        delta = params["delta"]
        return f"{abs(delta):.2f} N {'more' if delta > 0 else 'less'} buoyancy than the model has"
    if effect == "yaw_moment":
        return f"a constant yaw moment of {params['n']:.3f} N m"
    return effect


@lru_cache(maxsize=64)
def _wald_threshold(k: int) -> float:
    return float(chi2.ppf(WALD_LEVEL, k))


def assess(effect: str, fit: Fit, reference: Fit) -> Candidate:
    """Decide whether ``effect`` (fitted in ``fit`` on top of ``reference``) is significant."""
    k = fit.n_fitted([effect])
    wald = fit.wald([effect])
    threshold = _wald_threshold(max(k, 1))
    departures = [abs(v - neutral(f"{effect}.{p}")) / RESOLUTION[effect] for p, v in fit.params[effect].items()]
    largest = max(departures) if departures else 0.0
    delta_bic = reference.bic - fit.bic
    significant = delta_bic >= BIC_MARGIN and wald >= threshold and largest >= 0.5
    return Candidate(effect=effect, fit=fit, delta_bic=delta_bic, wald=wald, wald_threshold=threshold,
                     largest_departure=largest, significant=significant)


def diagnose(runs: Sequence[Run], vehicle: Vehicle | None = None, effects: Sequence[str] | None = None,
             noise: Mapping[str, float] | None = None, holdout: bool = True,
             progress: Callable[[str], None] | None = None, exhaustive: bool = True) -> Diagnosis:
    """Find which effects the model of ``vehicle`` is missing, from ``runs``.

    Parameters
    ----------
    runs : sequence of Run
    vehicle : Vehicle, optional
        The model to diagnose (the shipped ODIN by default); its own effects stay in.
    effects : sequence of str, optional
        Candidate effects (default: all of docs/spec.md section 6).
    noise : mapping, optional
        Sensor noise per channel (SI, rad), overriding the defaults.
    holdout : bool
        With two or more runs, check the selection on the last run, fitted without it.
    progress : callable, optional
        Called with a short label before each fit (for a progress bar).
    exhaustive : bool
        Refit every remaining candidate in each stepwise round (the default), not only
        those still significant in the round before. Pruning is faster but wrong when
        one effect masks another: with a yaw loop, a weak thruster dominates the heading
        residual so that a current is not significant on its own, yet it is the next
        effect once the gain is in.

    Raises
    ------
    IdentifiabilityError
        If none of the candidate effects can be identified from the runs.
    """
    vehicle = vehicle if vehicle is not None else load_vehicle()
    candidates = check_effects(effects if effects else CANDIDATES)
    tick = progress or (lambda label: None)
    problem = Problem(runs, vehicle, noise)
    tick("nominal model")
    # Then one simulation with the sensitivities of every candidate, at the nominal
    # fit: every candidate fit starts there, from these exact Jacobian columns (see
    # Problem._solve).
    baseline = problem.fit([], final_jacobian="exact")
    problem.prime(candidates, warm=baseline)

    not_identifiable: dict[str, str] = {}
    first_round: list[Candidate] = []
    for effect in candidates:
        tick(effect)
        try:
            # Reported with standard errors: exact Jacobian wherever the effect moved.
            fit = problem.fit([effect], warm=baseline, final_jacobian="moved")
        except IdentifiabilityError as exc:
            not_identifiable[effect] = str(exc)
            continue
        first_round.append(assess(effect, fit, baseline))
    if not first_round:
        if len(candidates) == 1:
            raise IdentifiabilityError(not_identifiable[candidates[0]])
        raise IdentifiabilityError(
            f"none of the effects {', '.join(candidates)} can be identified from run(s) {problem.names}")
    first_round.sort(key=lambda c: c.fit.bic)

    selected: list[str] = []
    steps: list[Fit] = []
    rounds = [first_round]
    screened: list[dict[str, float]] = []
    current_round = first_round
    identifiable = [c.effect for c in first_round]
    while True:
        significant = [c for c in current_round if c.significant]
        if not significant:
            break
        best = min(significant, key=lambda c: c.fit.bic)
        selected.append(best.effect)
        steps.append(best.fit)
        # Every remaining candidate is considered on top: one effect can mask another
        # (a weak thruster under a yaw loop hides a current until the gain is in).
        # Without ``exhaustive`` only the candidates significant in this round go on.
        if exhaustive:
            remaining = [e for e in identifiable if e not in selected]
        else:
            remaining = [c.effect for c in current_round if c.effect != best.effect and c.significant]
        if not remaining:
            break
        # Rao's score test first (no simulation): a candidate that one Gauss-Newton
        # step says cannot lower the BIC at all is not refitted.
        scores = problem.score_screen(remaining, best.fit)
        screened.append({e: v for e, v in scores.items() if v <= 0.0})
        next_round = []
        for effect in remaining:
            if scores.get(effect, math.inf) <= 0.0:
                continue
            tick(f"{' + '.join(selected)} + {effect}")
            try:
                fit = problem.fit(selected + [effect], warm=best.fit, final_jacobian="chord")
            except IdentifiabilityError:
                continue
            candidate = assess(effect, fit, best.fit)
            if candidate.delta_bic >= BIC_MARGIN and candidate.largest_departure >= 0.5:
                # The Wald test decides this one: on the exact covariance.
                candidate = assess(effect, problem.refine(fit), best.fit)
            next_round.append(candidate)
        next_round.sort(key=lambda c: c.fit.bic)
        rounds.append(next_round)
        current_round = next_round

    diagnosis = Diagnosis(runs=[r.name for r in runs], baseline=baseline, candidates=first_round,
                          not_identifiable=not_identifiable, steps=steps, selected=selected, rounds=rounds,
                          screened=screened)
    if holdout and len(runs) >= 2:
        tick("hold-out check")
        diagnosis.holdout = holdout_check(runs, vehicle, selected, noise, diagnosis.final)
    diagnosis.simulations = problem.evaluations + problem.plain_evaluations
    return diagnosis


def holdout_check(runs: Sequence[Run], vehicle: Vehicle, selected: Sequence[str],
                  noise: Mapping[str, float] | None, final: Fit) -> dict:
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
    held_problem = Problem([held], vehicle, noise)
    nominal = held_problem.fit([])
    values: dict[str, float] = {}
    borrowed: list[str] = []
    if selected:
        train_problem = Problem(training, vehicle, noise)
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


def channel_names(rmse: Mapping[str, float]) -> list[str]:
    """Channels of an RMSE mapping in pose order."""
    return [c for c in POSE_CHANNELS if c in rmse]


# ---------------------------------------------------------------- figures
def rmse_figure(diagnosis: Diagnosis):
    """RMSE per channel after each added effect (position in m, attitude in deg)."""
    from ..common.plots import plt

    stages = [("nominal", diagnosis.baseline)]
    for effect, step in zip(diagnosis.selected, diagnosis.steps):
        stages.append(("+ " + effect.replace("_", " "), step))
    channels = channel_names(diagnosis.baseline.rmse)
    groups = [("position", [c for c in channels if c in "xyz"], "RMSE (m)"),
              ("attitude", [c for c in channels if c not in "xyz"], "RMSE (deg)")]
    groups = [g for g in groups if g[1]]
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 3.8), squeeze=False)
    width = 0.8 / len(stages)
    for ax, (title, names, unit) in zip(axes[0], groups):
        x = np.arange(len(names))
        for i, (label, fit) in enumerate(stages):
            ax.bar(x + (i - (len(stages) - 1) / 2) * width, [fit.rmse[c] for c in names], width, label=label)
        ax.set_xticks(x, names)
        ax.set_ylabel(unit)
        ax.set_yscale("log")
        ax.set_title(f"{title}: error after each added effect")
        ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def trajectory_figures(diagnosis: Diagnosis, runs: Sequence[Run]) -> dict[str, object]:
    """Per run: measured (solid markers) against the nominal (dotted) and the final model (dashed)."""
    from .compare import measured_matrix
    from ..common.plots import Series, states_figure

    figures = {}
    for run in runs:
        measured = np.full((len(run.time), 12), np.nan)
        measured[:, :6] = measured_matrix(run)
        t = run.time - run.time[0]
        before = np.full((len(t), 12), np.nan)
        after = np.full((len(t), 12), np.nan)
        before[:, :6] = diagnosis.baseline.predictions[run.name]
        after[:, :6] = diagnosis.final.predictions[run.name]
        label = " + ".join(diagnosis.selected) if diagnosis.selected else "nominal (nothing selected)"
        series = [Series("measured", t, measured, style="-", marker="."),
                  Series("nominal model (start pose fitted)", t, before, style=":"),
                  Series(f"with {label}", t, after, style="--")]
        figures[run.name] = states_figure(series, title=f"{run.name}: before and after the diagnosis")
    return figures


def xy_figure(diagnosis: Diagnosis, runs: Sequence[Run]):
    """The x-y path of every run: measured, nominal and final model."""
    from ..common.plots import plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    for run in runs:
        if "x" not in run.measured or "y" not in run.measured:
            continue
        ax.plot(run.measured["x"], run.measured["y"], ".", markersize=3, label=f"{run.name} measured")
        b = diagnosis.baseline.predictions[run.name]
        a = diagnosis.final.predictions[run.name]
        ax.plot(b[:, 0], b[:, 1], ":", label="nominal model")
        ax.plot(a[:, 0], a[:, 1], "--", label="after diagnosis")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.axis("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_diagnosis(diagnosis: Diagnosis, runs: Sequence[Run], directory) -> list[str]:
    """Write ``diagnosis.json``, ``verdict.txt`` and the figures into ``directory``."""
    from pathlib import Path

    from ..common.fileio import write_json, write_text
    from ..common.plots import save_figure

    directory = Path(directory)
    written = []
    write_json(directory / "diagnosis.json", diagnosis.report())
    write_text(directory / "verdict.txt", diagnosis.verdict() + "\n\n" + "\n".join(diagnosis.summary_lines()) + "\n")
    save_figure(rmse_figure(diagnosis), directory / "rmse_steps.png")
    written += ["diagnosis.json", "verdict.txt", "rmse_steps.png"]
    for name, fig in trajectory_figures(diagnosis, runs).items():
        save_figure(fig, directory / f"trajectories_{name}.png")
        written.append(f"trajectories_{name}.png")
    if any("x" in r.measured and "y" in r.measured for r in runs):
        save_figure(xy_figure(diagnosis, runs), directory / "xy.png")
        written.append("xy.png")
    return written


__all__ = ["diagnose", "Diagnosis", "Candidate", "assess", "describe_effect", "holdout_check",
           "write_diagnosis", "BIC_MARGIN", "WALD_LEVEL", "CANDIDATES"]
