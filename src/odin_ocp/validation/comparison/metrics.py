"""Per-channel agreement of a model with a run: noise levels, fit %, failing windows.

Everything here compares two arrays sampled at the run's times; nothing simulates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..runs.run_file import (ANGLE_CHANNELS, Run, aligned_measurement, channel_difference, display_scale,
                             display_unit, unwrapped)

#: Smallest noise level assumed per channel (SI, rad), so that noiseless runs stay sane.
NOISE_FLOOR = {"x": 1e-3, "y": 1e-3, "z": 1e-3, "phi": np.radians(0.01), "theta": np.radians(0.01),
               "psi": np.radians(0.01), "u": 1e-4, "v": 1e-4, "w": 1e-4, "p": np.radians(0.01),
               "q": np.radians(0.01), "r": np.radians(0.01)}
#: A failing window needs the residual above this much (SI, rad) as well as above 4 noise levels.
WINDOW_FLOOR = {"x": 0.05, "y": 0.05, "z": 0.03, "phi": np.radians(0.5), "theta": np.radians(0.5),
                "psi": np.radians(1.0), "u": 0.01, "v": 0.01, "w": 0.01, "p": np.radians(0.5),
                "q": np.radians(0.5), "r": np.radians(0.5)}


def continuous(values: np.ndarray, channel: str) -> np.ndarray:
    """A channel's samples with an angle's wraps through +-180 deg removed (NaN kept).

    Unchanged where nothing wraps, so that a run that never wraps gives the same numbers.
    """
    return unwrapped(values) if channel in ANGLE_CHANNELS else np.asarray(values, float)


def noise_levels(run: Run) -> dict[str, float]:
    """White-noise level of each measured channel (SI, rad), from its own samples.

    The second difference of a smooth signal is nearly zero, of white noise of
    standard deviation s it has a deviation of s sqrt(6)/2 per sample
    (``y_k - (y_{k-1} + y_{k+1})/2``); the median absolute deviation makes the
    estimate robust to manoeuvres.
    """
    levels = {}
    for channel in run.channels:
        values = continuous(run.measured[channel], channel)
        valid = np.isfinite(values)
        y = values[valid]
        if len(y) < 5:
            levels[channel] = NOISE_FLOOR[channel]
            continue
        second = y[1:-1] - 0.5 * (y[:-2] + y[2:])
        mad = np.median(np.abs(second - np.median(second))) * 1.4826
        levels[channel] = max(float(mad / np.sqrt(1.5)), NOISE_FLOOR[channel])
    return levels


# ------------------------------------------------------------------ metrics
@dataclass
class ChannelMetrics:
    """Agreement of one channel (report units: m or deg).

    ``fit_percent`` is MATLAB ``compare``'s 100 (1 - |y - yhat| / |y - mean(y)|)
    over the free-run horizon; ``max_error`` is the largest |measured - model|
    and ``max_error_time`` when (s from the run start); ``final_error`` is
    measured - model at the last sample.
    """

    rmse: float
    fit_percent: float
    max_error: float
    max_error_time: float
    final_error: float
    samples: int

    def to_dict(self) -> dict:
        return {"rmse": self.rmse, "fit_percent": self.fit_percent, "max_error": self.max_error,
                "max_error_time": self.max_error_time, "final_error": self.final_error,
                "samples": self.samples}


def channel_metrics(time: np.ndarray, measured: np.ndarray, model: np.ndarray, channel: str) -> ChannelMetrics:
    """Metrics of one channel at its own samples (inputs SI/rad; output in report units).

    An angle's residual is the wrapped difference; its spread (the fit %'s reference)
    is that of the unwrapped measurement.
    """
    scale = display_scale(channel)
    valid = np.isfinite(measured) & np.isfinite(model)
    yhat = model[valid]
    y = aligned_measurement(measured[valid], yhat, channel)
    y, yhat, t = y * scale, yhat * scale, time[valid]
    residual = y - yhat
    spread = np.linalg.norm(y - np.mean(y))
    # A channel that never moves (to rounding) has no fit %: reported as null.
    fit = (100.0 * (1.0 - np.linalg.norm(residual) / spread) if spread > 1e-9 * np.sqrt(len(y))
           else float("nan"))
    worst = int(np.argmax(np.abs(residual)))
    return ChannelMetrics(rmse=float(np.sqrt(np.mean(residual ** 2))), fit_percent=float(fit),
                          max_error=float(abs(residual[worst])), max_error_time=float(t[worst]),
                          final_error=float(residual[-1]), samples=int(valid.sum()))


# ------------------------------------------------------------------ failing windows
@dataclass
class FailingWindow:
    """A time window where one channel's post-theoretical residual is large.

    Attributes
    ----------
    channel : str
    start, end : float
        s from the run start; ``reaches_end`` when it lasts to the last sample.
    peak : float
        Largest |measured - model| in the window (m or deg), at ``peak_time``.
    sign : int
        +1 when the vehicle is above the model (measured > model), -1 below.
    growth : float
        Mean growth rate of |residual| over the window (m/s or deg/s).
    words : str
        The window in plain words.
    """

    channel: str
    start: float
    end: float
    peak: float
    peak_time: float
    sign: int
    growth: float
    reaches_end: bool
    words: str

    def to_dict(self) -> dict:
        return {"channel": self.channel, "start": self.start, "end": self.end, "peak": self.peak,
                "peak_time": self.peak_time, "growth_per_s": self.growth, "words": self.words}


#: Runs up to this many samples get the running mean by direct sums.
_DIRECT_MEAN = 5000


def running_mean(time: np.ndarray, values: np.ndarray, width: float) -> np.ndarray:
    """Centred running mean over ``width`` seconds (values without NaN)."""
    if len(time) > _DIRECT_MEAN:
        # Long runs (a gyro at 200 Hz): prefix sums, linear in the samples rather than
        # quadratic; short ones keep the direct sums (the same digits as ever).
        low = np.searchsorted(time, time - width / 2 - 1e-12 * max(1.0, abs(width)), side="left")
        high = np.searchsorted(time, time + width / 2 + 1e-12 * max(1.0, abs(width)), side="right")
        sums = np.concatenate([[0.0], np.cumsum(values)])
        return (sums[high] - sums[low]) / (high - low)
    out = np.empty_like(values)
    for i, t in enumerate(time):
        window = np.abs(time - t) <= width / 2
        out[i] = np.mean(values[window])
    return out


def failing_windows(time: np.ndarray, measured: np.ndarray, model: np.ndarray, channel: str,
                    noise: float, min_length: float = 1.0, merge_gap: float = 2.0) -> list[FailingWindow]:
    """Windows where the smoothed residual exceeds max(4 noise, a floor, a quarter of its peak)."""
    valid = np.isfinite(measured) & np.isfinite(model)
    if valid.sum() < 3:
        return []
    t = time[valid]
    residual = running_mean(t, channel_difference(measured[valid], model[valid], channel), 1.0)
    size = np.abs(residual)
    threshold = max(4 * noise, WINDOW_FLOOR[channel])
    if size.max() <= threshold:
        return []
    threshold = max(threshold, 0.25 * size.max())
    # Runs of consecutive samples above the threshold, as [first, last] index pairs.
    edges = np.diff(np.concatenate([[0], (size > threshold).astype(int), [0]]))
    spans = [[int(first), int(end) - 1] for first, end in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]
    merged = []
    for span in spans:
        if merged and t[span[0]] - t[merged[-1][1]] <= merge_gap:
            merged[-1][1] = span[1]
        else:
            merged.append(span)
    scale, unit = display_scale(channel), display_unit(channel)
    start_model = model[valid][0]
    aligned = aligned_measurement(measured[valid], model[valid], channel)
    smooth_measured = running_mean(t, aligned, 1.0)
    start_measured = aligned[0]
    name = {"phi": "roll", "theta": "pitch", "psi": "heading", "p": "roll rate", "q": "pitch rate",
            "r": "yaw rate", "u": "surge speed", "v": "sway speed", "w": "heave speed"}.get(channel, channel)
    windows = []
    for i, j in merged:
        if t[j] - t[i] < min_length and not (i == 0 and j == len(t) - 1):
            continue
        segment = slice(i, j + 1)
        k = i + int(np.argmax(size[segment]))
        sign = 1 if residual[k] > 0 else -1
        growth = float((size[j] - size[i]) / max(t[j] - t[i], 1e-9)) * scale
        reaches_end = j == len(t) - 1
        model_travel = abs(model[valid][k] - start_model)
        measured_travel = abs(smooth_measured[k] - start_measured)
        if max(model_travel, measured_travel) < 2 * threshold:
            how = (f"the vehicle drifts {'above' if sign > 0 else 'below'} the model "
                   f"(the model has it nearly still)")
        elif model_travel > measured_travel:
            how = "the model runs ahead of the vehicle"
        else:
            how = "the vehicle runs ahead of the model"
        when = f"from {t[i]:.1f} s on" if reaches_end else f"from {t[i]:.1f} s to {t[j]:.1f} s"
        words = (f"{channel}: {when} {how} ({name} measured {'above' if sign > 0 else 'below'} "
                 f"the model), by up to {size[k] * scale:.2f} {unit} at {t[k]:.1f} s")
        if growth > 0 and (size[j] - size[i]) > threshold:
            words += f", growing {growth:.3g} {unit}/s"
        windows.append(FailingWindow(channel, float(t[i]), float(t[j]), float(size[k] * scale), float(t[k]),
                                     sign, growth, reaches_end, words))
    return windows
