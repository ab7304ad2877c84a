"""The result of a diagnosis, and the diagnosis in words and as the docs/spec.md section 7 report."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .fit_parameters import RESOLUTION
from .fit_result import Fit
from .runs import ANGLE_CHANNELS, POSE_CHANNELS, display_unit
from .significance import Candidate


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



def channel_names(rmse: Mapping[str, float]) -> list[str]:
    """Channels of an RMSE mapping in pose order."""
    return [c for c in POSE_CHANNELS if c in rmse]

