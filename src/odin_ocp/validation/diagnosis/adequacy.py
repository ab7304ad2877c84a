"""Does a fitted model explain a run down to its sensor noise? Residual tests, as in MATLAB's ``resid``.

After a diagnosis has selected its effects, every measured channel of every run is
tested on the residual that remains (measured - model, at the samples):

- **size against the noise**: the residual's RMS over the channel's noise level.
  The noise is the one given, or else estimated from the residual itself: the
  second difference of a smooth model error is nearly zero, of white noise of
  deviation s it has deviation s sqrt(3/2); the median absolute deviation keeps the
  estimate robust to the few samples where a model error changes quickly;
- **whiteness**: the Ljung-Box portmanteau statistic of the residual's
  autocorrelation over the first :data:`WHITENESS_SECONDS` of lags (Ljung & Box
  1978; Ljung, *System Identification*, section 16.6): a model that explains the
  run leaves white noise;
- **cross-correlation with the inputs**: the largest correlation between the
  residual and each applied body-wrench component at lags 0 to
  :data:`WHITENESS_SECONDS` (the residual follows the input it responds to when the
  model gets that response wrong).

A channel is *unexplained* when its RMS exceeds :data:`RATIO_LIMIT` noise levels
and its residual is not white (Ljung-Box p-value below :data:`WHITENESS_LEVEL`): a
white residual is noise, whatever its size (a sensor noisier than stated), and a
residual at the noise level is explained even when a trace of structure shows. An unexplained channel is then
described: when (the windows where the smoothed residual stands out), by how much
against the noise, and what it looks like (a steady offset, a drift, an input it
follows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy.stats import chi2

from ...model.thrusters import thrusts_to_wrench
from ...model.vehicle import Vehicle
from ..comparison.metrics import NOISE_FLOOR, running_mean
from ..runs.run_file import ANGLE_CHANNELS, MEASURED_CHANNELS, Run, display_scale, display_unit

#: A channel whose residual is not white and whose RMS exceeds this many noise levels is
#: unexplained (a systematic part of at least 0.75 noise levels, RMS).
RATIO_LIMIT = 1.25
#: Ljung-Box p-value below which a residual is not white.
WHITENESS_LEVEL = 1e-3
#: Lags of the whiteness and cross-correlation tests, s.
WHITENESS_SECONDS = 2.0
#: Width of the running mean that shows the systematic part of a residual, s.
SMOOTHING_SECONDS = 2.0
#: Names of the body-wrench inputs in words.
WRENCH_NAMES = ("surge force F1", "sway force F2", "heave force F3",
                "roll moment tau1", "pitch moment tau2", "yaw moment tau3")
_CHANNEL_WORDS = {"x": "x", "y": "y", "z": "depth z", "phi": "roll phi", "theta": "pitch theta",
                  "psi": "heading psi", "u": "surge speed u", "v": "sway speed v", "w": "heave speed w",
                  "p": "roll rate p", "q": "pitch rate q", "r": "yaw rate r"}


@dataclass
class ChannelAdequacy:
    """The residual test of one measured channel of one run (report units: m, deg).

    Attributes
    ----------
    run, channel : str
    rmse, noise : float
        Residual RMS and the channel's noise level.
    noise_source : str
        ``"given"`` or ``"estimated"`` (from the residual's second differences).
    ljung_box, whiteness_p : float
        Ljung-Box statistic and its p-value (small: the residual is not white).
    input_name : str or None
        The applied wrench component the residual correlates with most, and
    input_correlation : float
        that correlation (0 when no input varies).
    trend_correlation : float
        The residual's correlation with time (a drift correlates with every input
        that changes once; an input is named only when it does better).
    offset, drift : float
        Mean of the residual (unit) and its least-squares slope (unit/s).
    peak, peak_time : float
        Largest smoothed residual (measured - model, unit) and when (s).
    windows : list of [start, end]
        s from the run start, where the smoothed residual stands out.
    explained : bool
    """

    run: str
    channel: str
    rmse: float
    noise: float
    noise_source: str
    ljung_box: float
    whiteness_p: float
    input_name: str | None
    input_correlation: float
    trend_correlation: float
    offset: float
    drift: float
    duration: float
    peak: float = 0.0
    peak_time: float = 0.0
    windows: list[list[float]] = field(default_factory=list)
    explained: bool = True

    @property
    def ratio(self) -> float:
        """Residual RMS in noise levels."""
        return self.rmse / self.noise if self.noise > 0 else math.inf

    def shape(self) -> str:
        """What the remaining residual looks like, in words."""
        unit = display_unit(self.channel)
        power = self.rmse ** 2
        parts = []
        offset_share = self.offset ** 2 / power if power > 0 else 0.0
        drift_span = abs(self.drift) * self.duration
        if offset_share >= 0.5:
            parts.append(f"a steady offset of {self.offset:+.3g} {unit} (measured "
                         f"{'above' if self.offset > 0 else 'below'} the model)")
        elif drift_span >= 2 * self.rmse:
            parts.append(f"a drift of {self.drift:+.3g} {unit}/s")
        if (self.input_name is not None and abs(self.input_correlation) >= 0.5
                and abs(self.input_correlation) > abs(self.trend_correlation) + 0.1):
            parts.append(f"follows the {self.input_name} (correlation {self.input_correlation:+.2f})")
        if not parts:
            parts.append("neither a steady offset, a drift nor an input pattern")
        return (" and ".join(parts) + f"; the measured {self.channel} is {abs(self.peak):.3g} {unit} "
                f"{'above' if self.peak > 0 else 'below'} the model at {self.peak_time:.1f} s")

    def words(self) -> str:
        """This channel's failure in one phrase."""
        unit = display_unit(self.channel)
        when = ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in self.windows)
        return (f"{_CHANNEL_WORDS[self.channel]} at {self.ratio:.1f} times its noise "
                f"(RMSE {self.rmse:.3g} {unit} against {self.noise:.3g} {unit} {self.noise_source}), "
                f"during {when}: {self.shape()}")

    def to_dict(self) -> dict:
        """The docs/spec.md section 7 ``unexplained`` entry."""
        return {"run": self.run, "channel": self.channel, "rmse": _round(self.rmse), "noise": _round(self.noise),
                "windows": [[round(a, 2), round(b, 2)] for a, b in self.windows]}


@dataclass
class Adequacy:
    """Residual tests of every measured channel of every run (see the module notes)."""

    channels: list[ChannelAdequacy]

    @property
    def explained(self) -> bool:
        """Every channel of every run at its noise."""
        return all(c.explained for c in self.channels)

    @property
    def unexplained(self) -> list[ChannelAdequacy]:
        """The channels still above the noise, worst first."""
        return sorted((c for c in self.channels if not c.explained), key=lambda c: -c.ratio)

    def report(self) -> list[dict]:
        return [c.to_dict() for c in self.unexplained]

    def words(self, n_runs: int) -> str:
        """The unexplained channels in words ("run 'a': depth z at 3.1 times its noise ...")."""
        phrases = []
        for c in self.unexplained:
            phrases.append((f"run '{c.run}': " if n_runs > 1 else "") + c.words())
        return "; ".join(phrases)


def _round(value: float, digits: int = 6) -> float:
    return float(f"{value:.{digits}g}") if math.isfinite(value) else value


def estimate_noise(residual: np.ndarray) -> float:
    """White-noise deviation of a residual from its second differences (robust, see module notes)."""
    if len(residual) < 5:
        return 0.0
    second = residual[1:-1] - 0.5 * (residual[:-2] + residual[2:])
    mad = np.median(np.abs(second - np.median(second))) * 1.4826
    return float(mad / math.sqrt(1.5))


def ljung_box(residual: np.ndarray, lags: int) -> tuple[float, float]:
    """Ljung-Box statistic of ``residual`` over ``lags`` lags, and its chi-square p-value."""
    n = len(residual)
    lags = int(min(lags, n // 4))
    if lags < 1:
        return 0.0, 1.0
    e = residual - residual.mean()
    denominator = float(e @ e)
    if denominator <= 0:
        return 0.0, 1.0
    rho = np.array([float(e[k:] @ e[:-k]) / denominator for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, lags + 1))))
    return q, float(chi2.sf(q, lags))


def input_correlation(residual: np.ndarray, inputs: np.ndarray, lags: int) -> tuple[int | None, float]:
    """Index of the input column the residual correlates with most (residual lagging), and the correlation."""
    e = residual - residual.mean()
    e_norm = float(np.linalg.norm(e))
    best, best_rho = None, 0.0
    if e_norm <= 0:
        return best, best_rho
    for j in range(inputs.shape[1]):
        u = inputs[:, j] - inputs[:, j].mean()
        u_norm = float(np.linalg.norm(u))
        if u_norm <= 1e-9 * max(1.0, float(np.abs(inputs[:, j]).max())):
            continue
        # A channel sampled for less than the lags (a distrusted channel's first second) stops at its length.
        for k in range(0, min(max(lags, 0), len(e) - 1) + 1):
            rho = float(e[k:] @ u[:len(u) - k]) / (e_norm * u_norm)
            if abs(rho) > abs(best_rho):
                best, best_rho = j, rho
    return best, best_rho


def residual_windows(time: np.ndarray, smooth: np.ndarray, threshold: float,
                     min_length: float = 1.0, merge_gap: float = 2.0) -> list[list[float]]:
    """Spans where ``|smooth|`` exceeds ``threshold`` (merged over short gaps; the whole run if none)."""
    above = np.abs(smooth) > threshold
    edges = np.diff(np.concatenate([[0], above.astype(int), [0]]))
    spans = [[int(a), int(b) - 1] for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]
    merged: list[list[int]] = []
    for span in spans:
        if merged and time[span[0]] - time[merged[-1][1]] <= merge_gap:
            merged[-1][1] = span[1]
        else:
            merged.append(span)
    windows = [[float(time[i]), float(time[j])] for i, j in merged if time[j] - time[i] >= min_length]
    return windows or [[float(time[0]), float(time[-1])]]


def channel_adequacy(run: Run, channel: str, time: np.ndarray, residual: np.ndarray, inputs: np.ndarray,
                     noise: float | None) -> ChannelAdequacy:
    """Test one channel's residual (SI, rad; finite samples only) against the noise."""
    scale = display_scale(channel)
    source = "given" if noise is not None else "estimated"
    sigma = float(noise) if noise is not None else max(estimate_noise(residual), NOISE_FLOOR[channel])
    rmse = float(np.sqrt(np.mean(residual ** 2)))
    spacing = float(np.median(np.diff(time))) if len(time) > 1 else 1.0
    # At most one lag short of the samples (a short segment of a multiple-shooting fit).
    lags = min(max(1, int(round(WHITENESS_SECONDS / max(spacing, 1e-9)))), max(len(time) - 1, 1))
    q, p = ljung_box(residual, lags)
    which, rho = input_correlation(residual, inputs, lags)
    drift = float(np.polyfit(time, residual, 1)[0]) if len(time) > 2 else 0.0
    _, trend = input_correlation(residual, (time - time[0])[:, None], 0)
    ratio = rmse / sigma
    explained = not (ratio > RATIO_LIMIT and p < WHITENESS_LEVEL)
    windows: list[list[float]] = []
    if not explained:
        smooth = running_mean(time, residual, SMOOTHING_SECONDS)
        per_window = max(1.0, SMOOTHING_SECONDS / max(spacing, 1e-9))
        threshold = max(3 * sigma / math.sqrt(per_window), 0.3 * float(np.abs(smooth).max()))
        windows = residual_windows(time, smooth, threshold)
        k = int(np.argmax(np.abs(smooth)))
        peak, peak_time = float(smooth[k]) * scale, float(time[k])
    else:
        peak, peak_time = 0.0, 0.0
    return ChannelAdequacy(run=run.name, channel=channel, rmse=rmse * scale, noise=sigma * scale,
                           noise_source=source, ljung_box=q, whiteness_p=p,
                           input_name=WRENCH_NAMES[which] if which is not None else None,
                           input_correlation=rho, trend_correlation=trend, offset=float(np.mean(residual)) * scale, drift=drift * scale,
                           duration=float(time[-1] - time[0]), peak=peak, peak_time=peak_time,
                           windows=windows, explained=explained)


def adequacy(runs: Sequence[Run], predictions: Mapping[str, np.ndarray], vehicle: Vehicle,
             noise: Mapping[str, float] | None = None, fitted: Sequence[str] | None = None) -> Adequacy:
    """Residual tests of the model whose predicted poses are ``predictions`` (run name -> (n, 12), SI).

    Parameters
    ----------
    noise : mapping, optional
        Channel -> noise level (SI, rad); channels not given are estimated from the residual.
    fitted : sequence of str, optional
        The channels tested (default: every channel of each run).
    """
    channels = []
    for run in runs:
        predicted = predictions[run.name]
        time = np.asarray(run.time, float) - float(run.time[0])
        source = "applied" if run.has_applied else "wrench"
        wrench = thrusts_to_wrench(vehicle, np.asarray(run.inputs(vehicle, source), float))
        for channel in run.channels:
            if fitted is not None and channel not in fitted:
                continue
            j = MEASURED_CHANNELS.index(channel)
            measured = np.asarray(run.measured[channel], float)
            finite = np.flatnonzero(np.isfinite(measured) & np.isfinite(predicted[:, j]))
            if len(finite) < 5:
                continue
            residual = measured[finite] - predicted[finite, j]
            if channel in ANGLE_CHANNELS:
                residual = (residual + math.pi) % (2 * math.pi) - math.pi
            given = (noise or {}).get(channel)
            channels.append(channel_adequacy(run, channel, time[finite], residual, wrench[finite], given))
    return Adequacy(channels)
