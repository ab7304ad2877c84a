"""Residual signatures that point to missing physics (field notes, docs/spec.md section 6 names).

Each effect leaves its own mark on the residual (measured - post-theoretical):

- ``drag``: a residual of one degree of freedom that grows with its speed; the
  model overshoots the distance;
- ``current``: an earth-fixed drift, linear in time, present also at zero thrust;
- ``thruster_gain``: an off-axis residual (yaw, sway, roll, pitch) that follows
  one thruster's command and flips sign with it;
- ``thruster_lag``: a residual concentrated right after command steps;
- ``buoyancy``: a constant heave force: rise or sink at zero thrust;
- ``yaw_moment``: heading drifting steadily with no yaw command.

How the checks decide. For every effect parameter the model's own response to
a typical amount of it (drag x1.4, a 3 cm/s current, a thruster 20 % weak, a
0.5 s lag, 3 N of buoyancy, 0.2 N m of yaw moment) is simulated with the run's
applied thrusts: that response is the parameter's *signature template*. The
residual, weighted by each channel's noise level, is explained stepwise, one
parameter at a time: each round linearises about the effects found so far,
screens the templates (constant offsets per channel are always allowed, since
the start pose is estimated), refits the best few on the full model together
with the parameters kept and the start heading, and keeps the best if it
explains at least :data:`MIN_SHARE` of what is left of the residual beyond
noise (the weighted squared residual above its noise expectation of one per
sample), lowers the weighted squared residual by more than :data:`MIN_CHI2`,
and has a plausible, not negligible size (:data:`PLAUSIBLE`,
:data:`NEGLIGIBLE`). An effect fires when one of its parameters is kept. Then
the evidence is put in plain words from the partial residual (the model with
the other effects found): travel overshoot, drift rate in the earth frame and
at zero thrust, correlation with a thruster's command, share after command
steps, heave and heading drift rates, with the rough size of the effect.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .metrics import running_mean
from .run_simulation import simulate_run
from ..model.dynamics import OdinModel
from ..common.errors import OdinError
from ..model.parameters import DOFS, EFFECTS, effect_of, neutral_value
from .run_simulation import drifting_velocity
from .runs import POSE_CHANNELS, display_scale, display_unit

#: Fraction of what is left of the residual beyond noise a parameter must explain to be kept.
MIN_SHARE = 0.2
#: Reduction of the noise-weighted squared residual (chi-square) a kept parameter must bring.
MIN_CHI2 = 30.0
#: Commands below this (N) count as "thruster unused".
UNUSED_THRUST = 0.05

#: Effect parameter -> the amount whose response serves as its template.
PROBES: dict[str, float] = {
    **{f"drag.{d}": 1.4 for d in DOFS},
    "current.cx": 0.03, "current.cy": 0.03,
    **{f"thruster_gain.g{i}": 0.8 for i in range(1, 9)},
    "thruster_lag.tau": 0.5,
    "buoyancy.delta": 3.0,
    "yaw_moment.n": 0.2,
}
NEUTRAL = {name: neutral_value(name) for name in PROBES}
#: Sizes an effect may plausibly have; a fit outside them is not that effect's signature.
PLAUSIBLE = {"drag": (0.3, 3.0), "current": (-0.5, 0.5), "thruster_gain": (0.5, 1.5),
             "thruster_lag": (0.02, 3.0), "buoyancy": (-50.0, 50.0), "yaw_moment": (-5.0, 5.0)}
#: Sizes too small to report (distance from neutral): crumbs of a fit, not an effect.
NEGLIGIBLE = {"drag": 0.03, "current": 0.003, "thruster_gain": 0.02, "thruster_lag": 0.05,
              "buoyancy": 0.2, "yaw_moment": 0.01}
#: Nuisance parameter of every nonlinear fit: start-heading correction, rad (and its scale).
START_HEADING = "start.psi"
PROBES_NUISANCE = {START_HEADING: np.radians(2.0)}
#: docs/spec.md section 6 order.
EFFECT_ORDER = tuple(EFFECTS)


@dataclass
class Signature:
    """One residual-signature check.

    Attributes
    ----------
    effect : str
        docs/spec.md section 6 effect name.
    fired : bool
    evidence : str
        Plain words.
    params : dict
        Rough size of the effect the residual suggests (``{"surge": 1.4}``).
    explained : float
        Fraction of the (noise-weighted) residual the effect explains.
    """

    effect: str
    fired: bool
    evidence: str
    params: dict = field(default_factory=dict)
    explained: float = 0.0

    def to_dict(self, full: bool = False) -> dict:
        """docs/spec.md section 9 entry (``effect``, ``evidence``) plus the rough size and the
        share explained; ``full`` adds whether it fired (for the list of every check)."""
        out = {"effect": self.effect, "evidence": self.evidence, "params": self.params,
               "explained": self.explained}
        if full:
            out["fired"] = self.fired
        return out


# ------------------------------------------------------------------ templates
def signature_templates(comparison, model: OdinModel | None = None) -> dict[str, np.ndarray]:
    """Each effect parameter's template: model response to :data:`PROBES`, (n, 6), SI/rad.

    Thrusters the run never uses get no template.
    """
    model = model if model is not None else OdinModel(comparison.vehicle)
    return _templates_at(comparison, _NonlinearFit(comparison, model), {})[1]


def _templates_at(comparison, nonlinear, values: dict[str, float]):
    """Model states with ``values`` and each parameter's template about them (probe step added).

    About the nominal model (``values`` empty) the templates are the responses to
    :data:`PROBES` themselves (:func:`signature_templates`).
    """
    base = nonlinear.states(values)
    applied = comparison.post_thrusts
    templates = {}
    for name, probe in PROBES.items():
        if name.startswith("thruster_gain.") and np.max(np.abs(applied[:, int(name[-1]) - 1])) < UNUSED_THRUST:
            continue
        trial = dict(values)
        trial[name] = values.get(name, NEUTRAL[name]) + (probe - NEUTRAL[name])
        templates[name] = nonlinear.states(trial)[:, :6] - base[:, :6]
    return base, templates


# ------------------------------------------------------------------ regression
class _Regression:
    """Noise-weighted least squares of the residual on templates plus per-channel offsets."""

    def __init__(self, residual: np.ndarray, noise: np.ndarray, templates: dict[str, np.ndarray]):
        valid = np.isfinite(residual)
        self.mask = valid
        templates = {name: t for name, t in templates.items() if np.all(np.isfinite(t[valid]))}
        weights = 1.0 / noise
        self.y = (residual * weights)[valid]
        self.columns = {name: (t * weights)[valid] for name, t in templates.items()}
        offsets = []
        for j in range(residual.shape[1]):
            column = np.zeros(residual.shape)
            column[:, j] = weights[j]
            if valid[:, j].any():
                offsets.append(column[valid])
        self.offsets = np.column_stack(offsets) if offsets else np.zeros((len(self.y), 0))
        self.n = len(self.y)
        # Normal equations once; every subset fit is then a tiny solve.
        self.names = list(self.columns)
        full = np.column_stack([self.offsets] + [self.columns[n][:, None] for n in self.names])
        scale = np.sqrt(np.sum(full ** 2, axis=0))
        scale[scale == 0] = 1.0
        self._scale = scale
        full = full / scale
        self._gram = full.T @ full
        self._rhs = full.T @ self.y
        self._yy = float(self.y @ self.y)
        self._n_offsets = self.offsets.shape[1]
        self._position = {n: self._n_offsets + k for k, n in enumerate(self.names)}

    def fit(self, names: list[str]) -> tuple[float, np.ndarray]:
        """SSE and template coefficients for the given templates (plus offsets)."""
        index = list(range(self._n_offsets)) + [self._position[n] for n in names]
        gram = self._gram[np.ix_(index, index)]
        rhs = self._rhs[index]
        coef = np.linalg.lstsq(gram, rhs, rcond=1e-12)[0]
        sse = max(self._yy - float(rhs @ coef), 0.0)
        return sse, (coef / self._scale[index])[self._n_offsets:]


class _NonlinearFit:
    """Weighted residual of the model with given effect values, offsets removed, by simulation."""

    def __init__(self, comparison, model: OdinModel):
        self.comparison = comparison
        self.model = model
        self.noise = np.array([comparison.noise.get(c, 1.0) for c in POSE_CHANNELS])
        self.measured = comparison.measured
        self.mask = np.isfinite(self.measured)

    def states(self, values: dict[str, float]) -> np.ndarray:
        """Model states (n, 12) with the given effect values (start drifting with any current).

        ``start.psi`` in ``values`` shifts the start heading (rad): it is always
        refitted, because a heading estimated from the first second is biased when
        the model is wrong from the start, and a wrong heading turns the whole path.
        """
        c = self.comparison
        start = c.initial_state.copy()
        start[5] += values.get(START_HEADING, 0.0)
        water = np.array([values.get("current.cx", 0.0), values.get("current.cy", 0.0), 0.0])
        start[6:9] += drifting_velocity(start[3:6], water)
        effects = {k: v for k, v in values.items() if k != START_HEADING}
        try:
            return simulate_run(c.run, c.vehicle, c.post_source, x0=start, p=self.model.parameters(effects),
                                model=self.model, method="rk4")
        except OdinError:
            # A trial step far out (the fit probes it) may diverge: that is a bad fit, not an error.
            return np.full((len(c.time), 12), np.nan)

    def residual(self, values: dict[str, float]) -> np.ndarray:
        states = self.states(values)
        weighted = (self.measured - states[:, :6]) / self.noise
        parts = []
        for j in range(6):
            column = weighted[self.mask[:, j], j]
            if column.size:
                # Constant offsets are free (the start pose is estimated), except the
                # heading's: that is the start heading, which turns the whole path.
                parts.append(column if POSE_CHANNELS[j] == "psi" else column - column.mean())
        out = np.concatenate(parts) if parts else np.zeros(0)
        return np.clip(np.where(np.isfinite(out), out, 1e6), -1e6, 1e6)

    def sse(self, values: dict[str, float]) -> float:
        r = self.residual(values)
        return float(r @ r)

    def refine(self, values: dict[str, float], names: list[str], iterations: int = 10):
        """Gauss-Newton on ``names`` and the start heading from ``values`` (finite-difference Jacobian)."""
        values = dict(values)
        names = list(names) + [START_HEADING]
        r = self.residual(values)
        sse = float(r @ r)
        for _ in range(iterations):
            columns = []
            for n in names:
                h = 0.1 * (PROBES[n] - NEUTRAL[n]) if n in PROBES else 0.1 * PROBES_NUISANCE[n]
                trial = dict(values)
                trial[n] = values.get(n, NEUTRAL.get(n, 0.0)) + h
                columns.append((self.residual(trial) - r) / h)
            jac = np.column_stack(columns)
            step = np.linalg.lstsq(jac, -r, rcond=None)[0]
            # Trust region: no more than three probe sizes per step.
            reach = np.array([3 * abs(PROBES[n] - NEUTRAL[n]) if n in PROBES else 3 * PROBES_NUISANCE[n]
                              for n in names])
            step = step * min(1.0, float(np.min(reach / np.maximum(np.abs(step), 1e-300))))
            improved = False
            for shrink in (1.0, 0.5, 0.25):
                trial = dict(values)
                for n, d in zip(names, step):
                    trial[n] = values.get(n, NEUTRAL.get(n, 0.0)) + shrink * d
                r_trial = self.residual(trial)
                sse_trial = float(r_trial @ r_trial)
                if sse_trial < sse:
                    values, r, improved = trial, r_trial, True
                    relative = (sse - sse_trial) / max(sse, 1e-12)
                    sse = sse_trial
                    break
            if not improved or relative < 1e-6:
                break
        return values, sse


def check_signatures(comparison, model: OdinModel | None = None) -> list[Signature]:
    """Run every signature check on a :class:`~odin_ocp.validation.compare.Comparison`.

    Stepwise, one parameter at a time: each round linearises the model about
    the effects found so far, screens every remaining parameter's template on
    the residual, refits the best few on the full model together with those
    already found (Gauss-Newton), and keeps the best if it passes the
    thresholds. An effect fires when one of its parameters is kept.

    Returns
    -------
    list of Signature
        One per effect of docs/spec.md section 6, fired or not, fired ones first in the
        order they were found.
    """
    model = model if model is not None else OdinModel(comparison.vehicle)
    nonlinear = _NonlinearFit(comparison, model)
    noise = nonlinear.noise
    _, templates = _templates_at(comparison, nonlinear, {})
    screen = _Regression(comparison.residual("post"), noise, templates)
    # The start heading is refitted first (see _NonlinearFit.states): the baseline.
    values, sse_start = nonlinear.refine({}, [])
    # What noise alone leaves: about one per weighted sample. Shares are of the excess.
    floor = float(screen.n)
    excess_start = max(sse_start - floor, 1e-12)
    at_noise = sse_start - floor < max(MIN_CHI2, 0.1 * floor)
    selected: list[str] = []
    sse_now = sse_start
    gains: dict[str, float] = {}      # parameter -> reduction it brought when kept
    alone: dict[str, float] = {}      # effect -> share of the whole excess on its own (first round)
    remaining: dict[str, float] = {}  # effect -> share of what is left (last round)
    while not at_noise:
        if values:
            # Linearise about the effects found: their marks can be far from linear.
            base, local = _templates_at(comparison, nonlinear, values)
            screen = _Regression(comparison.measured - base[:, :6], noise, local)
        screen_sse = screen.fit([])[0]
        excess_now = max(sse_now - floor, 1e-12)
        linear = []
        for name in screen.names:
            if name in selected:
                continue
            sse, coef = screen.fit([name])
            linear.append((screen_sse - sse, name, float(coef[0])))
        linear.sort(reverse=True)
        remaining = {}
        best = None
        # The best few of the linear screen are fitted on the full model, with the
        # parameters already kept, since large effects are far from linear.
        for linear_gain, name, coef in linear[:4]:
            effect = effect_of(name)
            start = dict(values)
            if not selected:
                start[START_HEADING] = 0.0  # the baseline's heading fit is no start for an effect
            low, high = PLAUSIBLE[effect]
            start[name] = float(np.clip(values.get(name, NEUTRAL[name]) + coef * (PROBES[name] - NEUTRAL[name]),
                                        low, high))
            fitted, sse = nonlinear.refine(start, selected + [name])
            gain = sse_now - sse
            if not (low <= fitted[name] <= high) or abs(fitted[name] - NEUTRAL[name]) < NEGLIGIBLE[effect]:
                continue
            if best is None or gain > best[1]:
                best = (name, gain, sse, fitted)
        for linear_gain, name, _ in linear:
            effect = effect_of(name)
            share = min(max(linear_gain, 0.0) / excess_now, 1.0)
            remaining[effect] = max(remaining.get(effect, 0.0), share)
            if not selected:
                alone[effect] = max(alone.get(effect, 0.0), min(max(linear_gain, 0.0) / excess_start, 1.0))
        if best is None:
            break
        name, gain, sse, fitted = best
        if gain < max(MIN_CHI2, MIN_SHARE * max(sse_now - floor, 0.0)):
            break
        selected.append(name)
        values = fitted
        gains[name] = gain
        sse_now = sse

    # Effects in the order their first parameter was kept; parameters refitted
    # together may end up negligible, and are then not reported.
    fired: dict[str, list[str]] = {}
    for name in selected:
        effect = effect_of(name)
        if abs(values[name] - NEUTRAL[name]) >= NEGLIGIBLE[effect]:
            fired.setdefault(effect, []).append(name)
    checks = []
    for effect, names in fired.items():
        share = min(sum(gains[n] for n in names if n in gains) / excess_start, 1.0)
        params = {n.split(".", 1)[1]: float(values[n]) for n in names}
        # The evidence is read off the partial residual: the model with every other
        # effect found, so that one effect's mark is not blurred by another's.
        others = {k: v for k, v in values.items() if effect_of(k) != effect}
        partial_model = nonlinear.states(others) if others else comparison.post
        evidence = _evidence(effect, names, values, share, comparison, templates, partial_model)
        checks.append(Signature(effect, True, evidence, params, float(share)))
    left_at_noise = sse_now - floor < max(MIN_CHI2, 0.1 * floor)
    for effect in EFFECT_ORDER:
        if effect in fired:
            continue
        names = ", ".join(fired)
        verb = "explains" if len(fired) == 1 else "explain"
        pronoun = "it" if len(fired) == 1 else "them"
        if effect not in alone and not at_noise:
            words = "quiet: this run gives it nothing to act on (e.g. the thrusters it concerns are never used)"
        elif at_noise:
            words = "quiet: the residual is at noise level"
        elif fired and left_at_noise:
            words = (f"quiet: alone it would explain {100 * alone[effect]:.0f} % of the residual beyond noise, "
                     f"but {names} {verb} it better; with {pronoun} in the model what is left is at noise level")
        elif fired:
            words = (f"quiet: alone it would explain {100 * alone[effect]:.0f} % of the residual beyond noise, "
                     f"but {names} {verb} it better; with {pronoun} in the model it adds "
                     f"{100 * remaining.get(effect, 0.0):.0f} % of what is left (fires at {100 * MIN_SHARE:.0f} %)")
        else:
            words = (f"quiet: its signature explains {100 * alone[effect]:.0f} % of the residual beyond noise "
                     f"(fires at {100 * MIN_SHARE:.0f} % and well above noise)")
        checks.append(Signature(effect, False, words, {}, float(alone.get(effect, 0.0))))
    return checks


def _smoothed(time, values, width=2.0):
    """The finite samples' times and their centred running mean over ``width`` s."""
    valid = np.isfinite(values)
    return time[valid], running_mean(time[valid], values[valid], width)


def _slope(time, values):
    valid = np.isfinite(values)
    if valid.sum() < 3:
        return 0.0, 0.0
    t, v = time[valid], values[valid]
    a = np.column_stack([np.ones_like(t), t])
    coef, *_ = np.linalg.lstsq(a, v, rcond=None)
    fitted = a @ coef
    spread = np.sum((v - v.mean()) ** 2)
    r2 = 1 - np.sum((v - fitted) ** 2) / spread if spread > 0 else 0.0
    return float(coef[1]), float(r2)


def _evidence(effect, names, values, share, comparison, templates, post) -> str:
    time = comparison.time
    residual = comparison.measured - post[:, :6]
    pct = f"{100 * share:.0f} %"
    if effect == "drag":
        parts = []
        for name in names:
            dof = name.split(".")[1]
            j = int(np.argmax([np.nansum(templates[name][:, k] ** 2) / comparison.noise.get(c, 1.0) ** 2
                               for k, c in enumerate(POSE_CHANNELS)]))
            channel = POSE_CHANNELS[j]
            scale, unit = display_scale(channel), display_unit(channel)
            _, measured = _smoothed(time, comparison.measured[:, j])
            valid = np.isfinite(comparison.measured[:, j])
            model_travel = np.ptp(post[valid, j]) * scale
            measured_travel = np.ptp(measured) * scale
            verb = "overshoots" if model_travel > measured_travel else "falls short of"
            parts.append(f"{dof} drag about x{values[name]:.2f}: the residual of {channel} grows "
                         f"with the {dof} speed and the model {verb} the distance ({model_travel:.2f} {unit} "
                         f"of {channel} travel predicted, {measured_travel:.2f} {unit} measured)")
        return "; ".join(parts) + f"; the speed-dependent drag response explains {pct} of the residual beyond noise"
    if effect == "current":
        vx, r2x = _slope(time, residual[:, 0])
        vy, r2y = _slope(time, residual[:, 1])
        speed = np.hypot(vx, vy)
        heading = np.degrees(np.arctan2(vy, vx))
        applied = comparison.post_thrusts
        from ..model.thrusters import thrusts_to_wrench

        wrench = thrusts_to_wrench(comparison.vehicle, applied)
        idle = np.hypot(wrench[:, 0], wrench[:, 1]) < 0.5
        idle_words = ""
        if idle.sum() * np.median(np.diff(time)) >= 3.0:
            ix, _ = _slope(time[idle], np.where(idle, residual[:, 0], np.nan)[idle])
            iy, _ = _slope(time[idle], np.where(idle, residual[:, 1], np.nan)[idle])
            idle_words = (f"; during the {idle.sum() * np.median(np.diff(time)):.0f} s with no horizontal "
                          f"thrust it drifts at {100 * np.hypot(ix, iy):.1f} cm/s")
        cx, cy = values.get("current.cx", 0.0), values.get("current.cy", 0.0)
        return (f"the x-y residual drifts at {100 * speed:.1f} cm/s towards {round(heading) % 360:.0f} deg in the earth "
                f"frame, linear in time (R^2 {max(r2x, r2y):.2f}){idle_words}; a current of about "
                f"cx = {cx:.3f}, cy = {cy:.3f} m/s explains {pct} of the residual beyond noise")
    if effect == "thruster_gain":
        applied = comparison.post_thrusts
        parts = []
        for name in names:
            i = int(name[-1])
            gain = values[name]
            off_axis = [3, 4, 5, 1] if i <= 4 else [3, 4]
            j = max(off_axis, key=lambda k: np.nansum(templates[name][:, k] ** 2)
                    / comparison.noise.get(POSE_CHANNELS[k], 1.0) ** 2)
            channel = POSE_CHANNELS[j]
            t, smooth = _smoothed(time, residual[:, j])
            rate = np.gradient(smooth, t) if len(t) > 2 else np.zeros_like(t)
            command = np.interp(t, time, applied[:, i - 1])
            corr = float(np.corrcoef(rate, command)[0, 1]) if np.std(rate) > 0 and np.std(command) > 0 else 0.0
            flips = np.min(applied[:, i - 1]) < -UNUSED_THRUST < UNUSED_THRUST < np.max(applied[:, i - 1])
            flip_words = (" and flips sign with it" if flips else
                          " (its command keeps one sign in this run)")
            parts.append(f"thruster {i} delivers about {100 * gain:.0f} % of its command: the off-axis "
                         f"{channel} residual follows thruster {i}'s command (correlation of its rate with "
                         f"the command {corr:+.2f}){flip_words}")
        return "; ".join(parts) + f"; the single-thruster response explains {pct} of the residual beyond noise"
    if effect == "thruster_lag":
        tau = values["thruster_lag.tau"]
        applied = comparison.post_thrusts
        step_size = np.abs(np.diff(applied, axis=0)).sum(axis=1)
        steps = time[1:][step_size > max(1.0, 5 * np.median(step_size))]
        after = np.zeros(len(time), bool)
        for ts in steps:
            after |= (time >= ts) & (time <= ts + 1.0)
        template = templates["thruster_lag.tau"]
        weights = np.array([comparison.noise.get(c, 1.0) for c in POSE_CHANNELS])
        # The lag's force deficit shows in the residual's curvature (an acceleration).
        change = np.nansum(np.abs(np.diff(np.nan_to_num(template / weights), n=2, axis=0)), axis=1)
        share_after = float(change[after[1:-1]].sum() / max(change.sum(), 1e-12)) if steps.size else 0.0
        step_words = (f"{len(steps)} command step{'s' if len(steps) > 1 else ''}; {100 * share_after:.0f} % of the residual's curvature "
                      f"(an acceleration deficit) comes in the second after them ({100 * after.mean():.0f} % "
                      f"of the run)"
                      if steps.size else "the residual follows the command changes with a delay")
        return (f"residual concentrated right after command steps, decaying within about a second, steady "
                f"parts fine: {step_words}; a first-order lag of about {tau:.2f} s explains {pct} of the residual beyond noise")
    if effect == "buoyancy":
        delta = values["buoyancy.delta"]
        rate, r2 = _slope(time, residual[:, 2])
        motion = "rises" if rate < 0 else "sinks"
        return (f"constant heave force residual: the vehicle {motion} {100 * abs(rate):.1f} cm/s relative to "
                f"the model on average (z residual, R^2 {r2:.2f}), whatever the heading; about {delta:+.1f} N "
                f"of extra net upward force explains {pct} of the residual beyond noise")
    if effect == "yaw_moment":
        n = values["yaw_moment.n"]
        rate, r2 = _slope(time, residual[:, 5])
        wrench_tau3 = comparison.run.wrench[:, 5] if comparison.run.wrench is not None else None
        planned = ("with no yaw command in the plan" if wrench_tau3 is not None
                   and np.max(np.abs(wrench_tau3)) < 1e-6 else "beyond what the yaw commands give")
        return (f"heading drifts steadily at {np.degrees(rate):+.2f} deg/s relative to the model (linear in time, "
                f"R^2 {r2:.2f}) {planned}; a constant yaw moment of about {n:+.2f} N m explains {pct} "
                f"of the residual")
    return f"explains {pct} of the residual beyond noise"
