"""Parameters fitted per run: what changes from one day to the next (docs/spec.md section 6).

A vehicle's net buoyancy is not the same two days running (a float, the water's temperature),
nor is its thrust (the battery's voltage): one shared value leaves each day's depth drifting its
own way and each day's rates too fast or too slow. After the model
is chosen, each run's value of :data:`PER_RUN` is fitted on that run alone, everything else
held at the chosen model's values; a day's value is the random-effects mean of its runs'
(their errors and their scatter about it, :func:`between_run_variance`).
A run left out of the fit (``--validate``) is predicted with its day's value when the fit saw
that day, else with the mean over every day (a new day's buoyancy cannot be known in advance:
the report says which was used). The spread of the values says whether the parameter
changes from run to run at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ...common.errors import IdentifiabilityError, OdinError
from ...model.dynamics import OdinModel
from ...model.vehicle import Vehicle
from ..fitting.effect_fitter import EffectFitter, unidentified
from ..runs.run_file import Run
from .method import run_day

#: The parameters fitted per run (effect, parameter): the net buoyancy, the thrust scale (what a
#: battery's voltage does to every thruster) and, when the model has one, the constant yaw moment
#: (a tether's pull, a trim that changes with the day's set-up). Measured on the sixteen 2016
#: BlueROV runs (benchmarks/realdata.py, each half fitted and the other judged), the yaw moment
#: per run took the other days' left-out rates from -4.7 to -1.9 points against the better
#: published set (stepAllAttitude r -36 -> -12, sinRA1F05 r -22 -> -4; sinQA1F05 r +39 -> +11).
PER_RUN = (("buoyancy", "delta"), ("thrust_scale", "k"), ("yaw_moment", "n"))
UNITS = {"buoyancy.delta": "N", "thrust_scale.k": "", "yaw_moment.n": "N m"}
#: Iterations of one run's fit (it starts at the chosen model, close to its answer).
PER_RUN_NFEV = 40


@dataclass
class PerRunValues:
    """Per-run values of one parameter, and what each run (fitted or left out) is predicted with.

    Attributes
    ----------
    name : str
        ``effect.parameter``.
    runs : dict
        Fitted run -> (value, standard error).
    days : dict
        Day -> random-effects mean of its runs' values (runs without a day are their own day).
    used : dict
        Every run judged -> (value used, where it comes from: ``"its own fit"``, ``"day
        YYYY-MM-DD"`` or ``"mean of every day"``).
    """

    name: str
    runs: dict[str, tuple[float, float]] = field(default_factory=dict)
    days: dict[str, float] = field(default_factory=dict)
    day_of: dict[str, str] = field(default_factory=dict)
    used: dict[str, tuple[float, str]] = field(default_factory=dict)

    @property
    def mean(self) -> float:
        return float(np.mean(list(self.days.values())))

    @property
    def spread(self) -> float:
        """Standard deviation of the runs' values."""
        values = [v for v, _ in self.runs.values()]
        return float(np.std(values)) if len(values) > 1 else 0.0

    def value_for(self, run: Run) -> tuple[float, str]:
        """The value ``run`` is predicted with, and where it comes from."""
        if run.name in self.runs:
            return self.runs[run.name][0], "its own fit"
        day = _day(run)
        if day in self.days:
            return self.days[day], f"day {day}"
        return self.mean, "mean of every day"

    def to_dict(self) -> dict:
        return {"parameter": self.name,
                "runs": {r: {"value": _round(v), "stderr": _round(s), "day": self.day_of[r]}
                         for r, (v, s) in self.runs.items()},
                "days": {d: _round(v) for d, v in self.days.items()},
                "spread": _round(self.spread),
                "used": {r: {"value": _round(v), "from": why} for r, (v, why) in self.used.items()}}

    def words(self) -> str:
        unit = UNITS.get(self.name, "")
        days = ", ".join(f"{d} {v:+.2f}" for d, v in sorted(self.days.items()))
        return (f"{self.name} spreads {self.spread:.2f} {unit} over {len(self.runs)} run(s); by day {days} {unit}"
                .replace("  ", " ").rstrip())


def fit_per_run(whole: Sequence[Run], parts: Mapping[str, Sequence[Run]], vehicle: Vehicle,
                values: Mapping[str, float], noise: Mapping[str, float] | None, model: OdinModel | None,
                channels: Sequence[str] | None, loss: str) -> list[PerRunValues]:
    """Each run's values of the :data:`PER_RUN` parameters its channels show, the rest at ``values``.

    The net buoyancy shows only in depth: it is fitted on runs that measure it. The thrust
    scale is fitted on every run given thrusts, volts or pulse widths, the yaw moment on runs
    that measure the yaw rate when ``values`` has one (the chosen model kept it). They are
    fitted together on each run alone; a run whose fit fails or does not determine a value
    leaves it to its day's.
    """
    found = {f"{effect}.{short}": PerRunValues(f"{effect}.{short}") for effect, short in PER_RUN}
    for run in whole:
        shows = [(effect, short) for effect, short in PER_RUN if _shows(run, effect, channels)
                 and (effect != "yaw_moment" or f"{effect}.{short}" in values)]
        if not shows:
            continue
        fitter = EffectFitter(list(parts[run.name]), vehicle, noise, model, channels=channels, loss=loss)
        fit, shows = _fit_one_run(fitter, shows, values)
        if fit is None:
            continue
        for effect, short in shows:
            # A value at its bound or outside physics stands for something else: the run keeps its day's.
            if short not in fit.params.get(effect, {}) or fitter.settings.implausibility(effect, fit.params[effect]):
                continue
            entry = found[f"{effect}.{short}"]
            entry.runs[run.name] = (float(fit.params[effect][short]),
                                    float(fit.stderr[effect].get(short, math.nan)))
            entry.day_of[run.name] = _day(run)
    out = []
    for entry in found.values():
        if entry.runs:
            entry.days = _day_means(entry)
            out.append(entry)
    return out


def _fit_one_run(fitter: EffectFitter, shows: list[tuple[str, str]], values: Mapping[str, float]):
    """The converged fit of ``shows`` on the fitter's one run and the parameters it kept, or (None, []).

    A parameter the run does not determine (a yaw moment on a run that barely turns) is held at
    ``values`` and the others fitted without it, not the whole run's values given up.
    """
    while shows:
        base = {k: v for k, v in values.items() if k not in {f"{e}.{q}" for e, q in shows}}
        try:
            fit = fitter.fit([e for e, _ in shows], parameters={e: [q] for e, q in shows}, base=base,
                             max_nfev=PER_RUN_NFEV, final_jacobian="chord")
        except IdentifiabilityError as exc:
            culprit = unidentified(exc, [e for e, _ in shows])
            if culprit is None:
                break
            shows = [pair for pair in shows if pair[0] != culprit]
            continue
        except OdinError:
            break
        return (fit, shows) if fit.success else (None, [])
    return None, []


def _shows(run: Run, effect: str, channels: Sequence[str] | None) -> bool:
    """Whether ``run``'s fitted channels show ``effect`` (see :func:`fit_per_run`)."""
    if effect == "buoyancy":
        return "z" in run.measured and (channels is None or "z" in channels)
    if effect == "yaw_moment":
        return "r" in run.measured and (channels is None or "r" in channels)
    return run.has_applied


def _day(run: Run) -> str:
    return run_day(run) or f"run {run.name}"


def _day_means(found: PerRunValues) -> dict[str, float]:
    """Each day's random-effects mean of its runs' values (DerSimonian and Laird, 1986).

    A run's standard error assumes white residuals, and the runs of one day differ by far more
    than their errors say (the 04-18 buoyancy: -2.2 +- 0.06, -0.5 +- 0.1 and +2.0 +- 0.4 N).
    Inverse-variance weights would then hand the day to its one most precise run; weights
    1 / (se^2 + tau^2), with tau^2 the scatter of the runs about their day's mean beyond their
    errors (estimated over every day at once), predict another run of that day from all of them.
    """
    by_day: dict[str, list[tuple[float, float]]] = {}
    for run, (value, error) in found.runs.items():
        by_day.setdefault(found.day_of[run], []).append((value, error if math.isfinite(error) and error > 0 else 1.0))
    tau2 = between_run_variance(list(by_day.values()))
    means = {}
    for day, cells in by_day.items():
        weights = [1.0 / (e ** 2 + tau2) for _, e in cells]
        means[day] = float(np.average([v for v, _ in cells], weights=weights))
    return means


def between_run_variance(groups: Sequence[Sequence[tuple[float, float]]]) -> float:
    """DerSimonian and Laird's moment estimate of the variance between runs of one group.

    ``groups``: per day, each run's (value, standard error). Cochran's Q about each group's
    inverse-variance mean, pooled over the groups (N runs, G groups: N - G degrees of freedom),
    gives tau^2 = max(0, (Q - (N - G)) / C), C = sum over groups of (S1 - S2 / S1), S1 and S2
    the sums of the weights and of their squares. 0 when no group has two runs.
    """
    q, c, dof = 0.0, 0.0, 0
    for cells in groups:
        if len(cells) < 2:
            continue
        values = np.array([v for v, _ in cells])
        weights = np.array([1.0 / e ** 2 for _, e in cells])
        mean = float(np.average(values, weights=weights))
        q += float(np.sum(weights * (values - mean) ** 2))
        c += float(weights.sum() - np.sum(weights ** 2) / weights.sum())
        dof += len(cells) - 1
    return max(0.0, (q - dof) / c) if dof and c > 0 else 0.0


def values_for(run: Run, values: Mapping[str, float], per_run: Sequence[PerRunValues]) -> dict[str, float]:
    """``values`` with ``run``'s own per-run values (recorded in each :attr:`PerRunValues.used`)."""
    out = dict(values)
    for found in per_run:
        value, why = found.value_for(run)
        out[found.name] = value
        found.used[run.name] = (value, why)
    return out


def _round(value: float) -> float:
    return float(f"{value:.4g}") if math.isfinite(value) else value
