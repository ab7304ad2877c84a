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

A lag and a delay remove the same thrust impulse and differ only in the shape
of the rise (:data:`TWINS`): on smooth or slow commands their fits come within
noise of each other. When the one kept beats its twin by less than
:data:`TWIN_MARGIN` in chi-square, both fire, each with its own size and words
saying this run cannot tell them apart, rather than naming the one a coin
toss of the noise favoured.

A fast-sampled channel (a gyro at 200 Hz, a navigation filter's output at every sensor
message) adds simulation time but no evidence a slower sample of it would not give: the
signature checks see each channel at most :data:`SIGNATURE_RATE` samples a second (the
first sample of each 1 / :data:`SIGNATURE_RATE` s, every command change kept), each sample
weighted as the samples it stands for, so that chi-square and its noise floor keep their
scale (:func:`thinned_comparison`). A run no channel of which is faster is checked on all
its samples, as before; the fit % and the RMSE of ``compare`` always are.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .evidence import UNUSED_THRUST, effect_evidence, measured_residual
from .simulation import simulate_run
from ...model.dynamics import OdinModel
from ...common.errors import OdinError
from ...model.parameters import DOFS, EFFECTS, effect_of, neutral_value
from ...model.dynamics import drifting_velocity
from ..runs.run_file import MEASURED_CHANNELS, POSE_CHANNELS

#: Fraction of what is left of the residual beyond noise a parameter must explain to be kept.
MIN_SHARE = 0.2
#: Reduction of the noise-weighted squared residual (chi-square) a kept parameter must bring.
MIN_CHI2 = 30.0

#: Effect parameter -> the amount whose response serves as its template.
PROBES: dict[str, float] = {
    **{f"drag.{d}": 1.4 for d in DOFS},
    "current.cx": 0.03, "current.cy": 0.03,
    **{f"thruster_gain.g{i}": 0.8 for i in range(1, 9)},
    "thruster_lag.tau": 0.5,
    "buoyancy.delta": 3.0,
    "yaw_moment.n": 0.2,
    "trim.x": 0.001, "trim.y": 0.001,
    "reverse_gain.r": 0.7,
    **{f"added_mass.factor.{d}": 1.5 for d in DOFS[:3]},
    "added_mass.factor.horizontal": 1.5,
    "thruster_delay.d": 0.3,
}
#: Parameters moved together as one: unequal surge and sway added masses give a Munk
#: moment (M_u - M_v) u v that turns a vehicle driven at an angle, so on a run with
#: surge and sway legs one factor alone makes the model worse, both together do not.
LINKED = {"added_mass.factor.horizontal": ("added_mass.factor.surge", "added_mass.factor.sway")}
NEUTRAL = {name: neutral_value(LINKED.get(name, (name,))[0]) for name in PROBES}
#: Sizes an effect may plausibly have; a fit outside them is not that effect's signature.
PLAUSIBLE = {"drag": (0.3, 3.0), "current": (-0.5, 0.5), "thruster_gain": (0.5, 1.5),
             "thruster_lag": (0.02, 3.0), "buoyancy": (-50.0, 50.0), "yaw_moment": (-5.0, 5.0),
             "trim": (-0.01, 0.01), "reverse_gain": (0.2, 1.5), "added_mass": (0.2, 5.0),
             "thruster_delay": (0.02, 2.0)}
#: Sizes too small to report (distance from neutral): crumbs of a fit, not an effect.
NEGLIGIBLE = {"drag": 0.03, "current": 0.003, "thruster_gain": 0.02, "thruster_lag": 0.05,
              "buoyancy": 0.2, "yaw_moment": 0.01, "trim": 5e-5, "reverse_gain": 0.03, "added_mass": 0.1,
              "thruster_delay": 0.03}
#: Effects a run may not tell apart (the same thrust impulse, a different shape), and the
#: chi-square margin below which the evidence says this run cannot tell them apart.
TWINS = {"thruster_lag.tau": "thruster_delay.d", "thruster_delay.d": "thruster_lag.tau"}
TWIN_MARGIN = 10.0
#: Nuisance parameter of every nonlinear fit: start-heading correction, rad (and its scale).
START_HEADING = "start.psi"
PROBES_NUISANCE = {START_HEADING: np.radians(2.0)}
#: docs/spec.md section 6 order.
EFFECT_ORDER = tuple(EFFECTS)
#: Samples a second of one channel the signature checks use (module text), Hz: twice the seed's pool
#: sensors' rate. Only a channel sampled more than :data:`THIN_MARGIN` times faster is thinned.
SIGNATURE_RATE = 20.0
THIN_MARGIN = 1.5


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
        if name.startswith("thruster_gain."):
            thruster = int(name.rpartition("g")[2]) - 1
            # A vehicle with fewer thrusters has no such gain; an unused thruster shows nothing.
            if thruster >= applied.shape[1] or np.max(np.abs(applied[:, thruster])) < UNUSED_THRUST:
                continue
        trial = dict(values)
        trial[name] = values.get(name, NEUTRAL[name]) + (probe - NEUTRAL[name])
        templates[name] = nonlinear.states(trial) - base
    return base, templates


# ------------------------------------------------------------------ regression
class _Regression:
    """Noise-weighted least squares of the residual on templates plus per-channel offsets."""

    def __init__(self, residual: np.ndarray, noise: np.ndarray, templates: dict[str, np.ndarray],
                 counts: np.ndarray | None = None):
        valid = np.isfinite(residual)
        self.mask = valid
        templates = {name: t for name, t in templates.items() if np.all(np.isfinite(t[valid]))}
        weights = 1.0 / noise
        self.y = (residual * weights)[valid]
        self.columns = {name: (t * weights)[valid] for name, t in templates.items()}
        offsets = []
        # Offsets of the pose only (the start pose is estimated); a body velocity or
        # rate starts where it is measured.
        for j in range(min(residual.shape[1], len(POSE_CHANNELS))):
            column = np.zeros(residual.shape)
            column[:, j] = weights[j]
            if valid[:, j].any():
                offsets.append(column[valid])
        self.offsets = np.column_stack(offsets) if offsets else np.zeros((len(self.y), 0))
        # Samples the weighted ones stand for (:func:`thinned_comparison`): the noise floor.
        self.n = len(self.y) if counts is None else float(np.sum(np.where(valid, counts[None, :], 0.0)))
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

    def __init__(self, comparison, model: OdinModel, counts: np.ndarray | None = None):
        self.comparison = comparison
        self.model = model
        self.counts = counts
        self.noise = np.array([comparison.noise.get(c, 1.0) for c in MEASURED_CHANNELS])
        if counts is not None:
            # A sample standing for k samples weighs as k of them.
            self.noise = self.noise / np.sqrt(counts)
        self.measured = comparison.measured
        self.mask = np.isfinite(self.measured)

    def states(self, values: dict[str, float]) -> np.ndarray:
        """Model states (n, 12) with the given effect values (start drifting with any current).

        ``start.psi`` in ``values`` shifts the start heading (rad): it is always
        refitted, because a heading estimated from the first second is biased when
        the model is wrong from the start, and a wrong heading turns the whole path.
        """
        c = self.comparison
        effects = expand_linked({k: v for k, v in values.items() if k != START_HEADING})
        p = self.model.parameters(effects)
        if c.parts is None:
            return self._simulate(c.run, c.initial_state, 0, values, effects, p)
        # A run that pauses: part by part, each from its own start.
        out = np.full((len(c.time), 12), np.nan)
        for rows, start, part in c.parts:
            out[rows] = self._simulate(part, start, rows[0], values, effects, p)
        return out

    def _simulate(self, run, initial_state, first_row: int, values, effects, p) -> np.ndarray:
        """One run (or part) from ``initial_state`` with the effect values (see :meth:`states`)."""
        c = self.comparison
        start = initial_state.copy()
        start[5] += values.get(START_HEADING, 0.0)
        water = np.array([values.get("current.cx", 0.0), values.get("current.cy", 0.0), 0.0])
        start[6:9] += drifting_velocity(start[3:6], water)
        if any(k.startswith("trim.") for k in effects):
            # A trimmed vehicle starts at rest tilted (docs/spec.md section 6): not at the pose
            # estimated for the untrimmed model, which sees it relax from the first sample on.
            start[3:5] = self.model.rest_attitude(c.post_thrusts[first_row], p, start)
        try:
            return simulate_run(run, c.vehicle, c.post_source, x0=start, p=p, model=self.model, method="rk4")
        except OdinError:
            # A trial step far out (the fit probes it) may diverge: that is a bad fit, not an error.
            return np.full((len(run.time), 12), np.nan)

    def residual(self, values: dict[str, float]) -> np.ndarray:
        states = self.states(values)
        weighted = measured_residual(self.measured, states) / self.noise
        parts = []
        for j in range(len(MEASURED_CHANNELS)):
            column = weighted[self.mask[:, j], j]
            if column.size:
                # Constant offsets are free (the start pose is estimated), except the
                # heading's: that is the start heading, which turns the whole path;
                # velocities and rates start where they are measured.
                free = MEASURED_CHANNELS[j] in POSE_CHANNELS and MEASURED_CHANNELS[j] != "psi"
                parts.append(column - column.mean() if free else column)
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


def expand_linked(values: dict[str, float]) -> dict[str, float]:
    """``values`` with every linked parameter (:data:`LINKED`) replaced by its members."""
    out = {}
    for name, value in values.items():
        for member in LINKED.get(name, (name,)):
            out[member] = value
    return out


@dataclass
class _Selection:
    """The outcome of one stepwise search (see :func:`_stepwise`)."""

    selected: list
    values: dict
    gains: dict
    alone: dict
    remaining: dict
    twins: dict
    sse: float
    sse_start: float
    floor: float
    at_noise: bool

    @property
    def left_at_noise(self) -> bool:
        return self.sse - self.floor < max(MIN_CHI2, 0.1 * self.floor)

    def score(self) -> float:
        """Bayesian information criterion of the search's final model (weighted residuals)."""
        return self.sse + len(self.selected) * np.log(max(self.floor, 2.0))


def _stepwise(comparison, nonlinear, templates, forbidden=()) -> _Selection:
    """Explain the residual one parameter at a time (module docstring); ``forbidden``
    effects are not tried."""
    noise = nonlinear.noise
    screen = _Regression(comparison.residual("post"), noise, templates, nonlinear.counts)
    # The start heading is refitted first (see _NonlinearFit.states): the baseline.
    values, sse_start = nonlinear.refine({}, [])
    # What noise alone leaves: about one per weighted sample. Shares are of the excess.
    floor = float(screen.n)
    excess_start = max(sse_start - floor, 1e-12)
    at_noise = sse_start - floor < max(MIN_CHI2, 0.1 * floor)
    out = _Selection([], values, {}, {}, {}, {}, sse_start, sse_start, floor, at_noise)
    while not at_noise:
        if out.selected:
            # Linearise about the effects found: their marks can be far from linear.
            base, local = _templates_at(comparison, nonlinear, out.values)
            screen = _Regression(measured_residual(comparison.measured, base), noise, local, nonlinear.counts)
        screen_sse = screen.fit([])[0]
        excess_now = max(out.sse - floor, 1e-12)
        linear = []
        for name in screen.names:
            if name in out.selected or effect_of(name) in forbidden:
                continue
            sse, coef = screen.fit([name])
            linear.append((screen_sse - sse, name, float(coef[0])))
        linear.sort(reverse=True)
        out.remaining = {}
        best = None
        tried: dict[str, tuple[float, dict]] = {}
        # The best few of the linear screen are fitted on the full model, with the
        # parameters already kept, since large effects are far from linear.
        for linear_gain, name, coef in linear[:4]:
            effect = effect_of(name)
            start = dict(out.values)
            if not out.selected:
                start[START_HEADING] = 0.0  # the baseline's heading fit is no start for an effect
            low, high = PLAUSIBLE[effect]
            start[name] = float(np.clip(out.values.get(name, NEUTRAL[name]) + coef * (PROBES[name] - NEUTRAL[name]),
                                        low, high))
            fitted, sse = nonlinear.refine(start, out.selected + [name])
            gain = out.sse - sse
            if not (low <= fitted[name] <= high) or abs(fitted[name] - NEUTRAL[name]) < NEGLIGIBLE[effect]:
                continue
            tried[name] = (gain, fitted)
            if best is None or gain > best[1]:
                best = (name, gain, sse, fitted)
        for linear_gain, name, _ in linear:
            effect = effect_of(name)
            out.remaining[effect] = max(out.remaining.get(effect, 0.0), min(max(linear_gain, 0.0) / excess_now, 1.0))
            if not out.selected:
                out.alone[effect] = max(out.alone.get(effect, 0.0), min(max(linear_gain, 0.0) / excess_start, 1.0))
        if best is None:
            break
        name, gain, sse, fitted = best
        if gain < max(MIN_CHI2, MIN_SHARE * max(out.sse - floor, 0.0)):
            break
        members = [m for m in LINKED.get(name, ()) if m in tried and gain - tried[m][0] < TWIN_MARGIN]
        if members:
            # One member explains as much as the linked set: the run says nothing of the others.
            name = max(members, key=lambda m: tried[m][0])
            gain, fitted = tried[name]
            sse = out.sse - gain
        twin = TWINS.get(name)
        if twin in tried and gain - tried[twin][0] < TWIN_MARGIN:
            out.twins[effect_of(name)] = (twin, tried[twin][1], gain - tried[twin][0])
        out.selected.append(name)
        out.values, out.gains[name], out.sse = fitted, gain, sse
    return out


def check_signatures(comparison, model: OdinModel | None = None) -> list[Signature]:
    """Run every signature check on a :class:`~odin_ocp.validation.comparison.compare.Comparison`.

    Stepwise, one parameter at a time: each round linearises the model about
    the effects found so far, screens every remaining parameter's template on
    the residual, refits the best few on the full model together with those
    already found (Gauss-Newton), and keeps the best if it passes the
    thresholds. An effect fires when one of its parameters is kept. Greedy
    choices can be fooled by effects that mimic a sum of others (a weaker
    reverse thrust looks like extra buoyancy plus drag on ODIN, whose vertical
    thrusters hold depth in reverse): when the search leaves a residual above
    noise it is run again without its first effect, and the search with the
    better information criterion is kept.

    Returns
    -------
    list of Signature
        One per effect of the model (docs/spec.md section 6 and user effects), fired or not,
        fired ones first in the order they were found.
    """
    model = model if model is not None else OdinModel(comparison.vehicle)
    comparison, counts = thinned_comparison(comparison, SIGNATURE_RATE)
    nonlinear = _NonlinearFit(comparison, model, counts)
    _, templates = _templates_at(comparison, nonlinear, {})
    found = _stepwise(comparison, nonlinear, templates)
    if found.selected and not found.left_at_noise:
        retry = _stepwise(comparison, nonlinear, templates, forbidden=(effect_of(found.selected[0]),))
        if retry.score() < found.score():
            retry.alone = found.alone  # shares alone are of the first round, every effect tried
            found = retry
    return _report(comparison, nonlinear, templates, found)


def thinned_comparison(comparison, rate: float = SIGNATURE_RATE):
    """The comparison as the signature checks see it: each channel at most ``rate`` samples a second.

    Returns
    -------
    comparison : Comparison
        ``comparison`` itself when no channel is faster (or the run pauses), else its rows
        that keep the first sample of each channel in every 1 / ``rate`` s and every command
        change, the other samples of the thinned channels blank.
    counts : numpy.ndarray (12,) or None
        Samples of each channel (state order) per sample kept; None with ``comparison`` itself.
    """
    run = comparison.run
    if comparison.parts is not None:
        return comparison, None
    time = comparison.time
    keep = np.zeros(len(time), bool)
    keep[[0, -1]] = True
    chosen, counts = {}, np.ones(len(MEASURED_CHANNELS))
    for j, channel in enumerate(MEASURED_CHANNELS):
        if channel not in run.measured:
            continue
        finite = np.flatnonzero(np.isfinite(run.measured[channel]))
        if len(finite) > 2 and (time[finite[-1]] - time[finite[0]]) * rate * THIN_MARGIN < len(finite) - 1:
            bucket = np.floor(time[finite] * rate)
            first = finite[np.concatenate([[True], np.diff(bucket) > 0])]
            counts[j] = len(finite) / len(first)
            finite = first
        chosen[channel] = finite
        keep[finite] = True
    if np.all(counts == 1.0):
        return comparison, None
    for block in (run.thrusts, run.volts, run.pwm, run.wrench, run.voltage):
        if block is not None:
            values = np.asarray(block, float).reshape(len(time), -1)
            keep[1:] |= np.any(values[1:] != values[:-1], axis=1)
    rows = np.flatnonzero(keep)
    measured = {}
    for channel, samples in chosen.items():
        column = np.full(len(time), np.nan)
        column[samples] = run.measured[channel][samples]
        measured[channel] = column[rows]

    def cut(block):
        return None if block is None else np.asarray(block)[rows]

    thin = replace(run, time=run.time[rows], measured=measured, thrusts=cut(run.thrusts), volts=cut(run.volts),
                   wrench=cut(run.wrench), extra={k: v[rows] for k, v in run.extra.items()}, pwm=cut(run.pwm),
                   voltage=cut(run.voltage), input_rows=cut(run.input_rows))
    matrix = np.full((len(rows), len(MEASURED_CHANNELS)), np.nan)
    for j, channel in enumerate(MEASURED_CHANNELS):
        if channel in measured:
            matrix[:, j] = measured[channel]
    return replace(comparison, run=thin, time=time[rows], measured=matrix, post=comparison.post[rows],
                   pre=None if comparison.pre is None else comparison.pre[rows], windows=[], checks=[],
                   signatures=[]), counts


def _report(comparison, nonlinear, templates, found: _Selection) -> list[Signature]:
    """Signatures (fired, then quiet) with their evidence in plain words."""
    values = found.values
    excess_start = max(found.sse_start - found.floor, 1e-12)
    # Effects in the order their first parameter was kept; parameters refitted
    # together may end up negligible, and are then not reported.
    fired: dict[str, list[str]] = {}
    for name in found.selected:
        effect = effect_of(name)
        if abs(values[name] - NEUTRAL[name]) >= NEGLIGIBLE[effect]:
            fired.setdefault(effect, []).append(name)
    checks = []
    for effect, names in fired.items():
        share = min(sum(found.gains[n] for n in names if n in found.gains) / excess_start, 1.0)
        params = {n.rsplit(".", 1)[1]: float(v) for n, v in expand_linked({n: values[n] for n in names}).items()}
        # The evidence is read off the partial residual: the model with every other
        # effect found, so that one effect's mark is not blurred by another's.
        others = {k: v for k, v in values.items() if effect_of(k) != effect}
        partial_model = nonlinear.states(others) if others else comparison.post
        evidence = effect_evidence(effect, names, values, share, comparison, templates, partial_model)
        twin = found.twins.get(effect)
        if twin is not None and effect_of(twin[0]) in fired:
            twin = None  # both kept: the run told them apart after all
        if twin is not None:
            other, fit, margin = twin
            evidence += _twin_words(other, fit[other], f"almost as well (chi-square only {margin:.1f} worse)")
        checks.append(Signature(effect, True, evidence, params, float(share)))
        if twin is not None:
            # The runner-up is reported too: choosing on a margin the noise can give or
            # take would name one of two equally good answers as the answer.
            checks.append(_twin_signature(comparison, nonlinear, templates, found, names[0], twin, partial_model))
    reported = [c.effect for c in checks]
    alone, at_noise = found.alone, found.at_noise
    for effect in EFFECT_ORDER:
        if effect in reported:
            continue
        names = ", ".join(reported)
        verb = "explains" if len(reported) == 1 else "explain"
        pronoun = "it" if len(reported) == 1 else "them"
        if effect not in alone and not at_noise:
            words = "quiet: this run gives it nothing to act on (e.g. the thrusters it concerns are never used)"
        elif at_noise:
            words = "quiet: the residual is at noise level"
        elif fired and found.left_at_noise:
            words = (f"quiet: alone it would explain {100 * alone[effect]:.0f} % of the residual beyond noise, "
                     f"but {names} {verb} it better; with {pronoun} in the model what is left is at noise level")
        elif fired:
            words = (f"quiet: alone it would explain {100 * alone[effect]:.0f} % of the residual beyond noise, "
                     f"but {names} {verb} it better; with {pronoun} in the model it adds "
                     f"{100 * found.remaining.get(effect, 0.0):.0f} % of what is left "
                     f"(fires at {100 * MIN_SHARE:.0f} %)")
        else:
            words = (f"quiet: its signature explains {100 * alone[effect]:.0f} % of the residual beyond noise "
                     f"(fires at {100 * MIN_SHARE:.0f} % and well above noise)")
        checks.append(Signature(effect, False, words, {}, float(alone.get(effect, 0.0))))
    return checks


def _twin_words(other: str, value: float, how: str) -> str:
    """The clause that names the twin fit (:data:`TWINS`) a run cannot tell apart; ``how`` it fits."""
    return (f"; but {effect_of(other)} {other.rsplit('.', 1)[1]} = {value:.2f} s fits {how}: this run cannot "
            f"tell a lag from a delay (a chi-square margin of {TWIN_MARGIN:g} would), so both are reported "
            f"(fast steps, as of the yaw torque, can tell them)")


def _twin_signature(comparison, nonlinear, templates, found: _Selection, kept: str, twin, partial_model) -> Signature:
    """The signature of the twin of ``kept`` (its own fit, in place of ``kept``), fired, with
    words naming ``kept`` as fitting slightly better."""
    name, fitted, margin = twin
    effect = effect_of(name)
    excess_start = max(found.sse_start - found.floor, 1e-12)
    share = min(max(found.gains[kept] - margin, 0.0) / excess_start, 1.0)
    evidence = effect_evidence(effect, [name], fitted, share, comparison, templates, partial_model)
    evidence += _twin_words(kept, found.values[kept], f"slightly better (chi-square {margin:.1f} lower)")
    return Signature(effect, True, evidence, {name.rsplit(".", 1)[1]: float(fitted[name])}, float(share))
