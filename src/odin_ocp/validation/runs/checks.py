"""Checks of measured runs before a comparison or a diagnosis trusts them.

A run file can be well-formed and still not be what it claims: too short to say
anything, positions in the wrong unit, inputs the vehicle could never have
delivered, the same run given twice. These checks either refuse the run with a
one-line error (:class:`~odin_ocp.common.errors.OdinError`) or return warnings in
words for the verdict.
"""

from __future__ import annotations

import hashlib
import math
from typing import Sequence

import numpy as np

from ...common.errors import OdinError
from ...model.vehicle import Vehicle
from .recorded_vehicle import check_run_vehicle
from .run_file import RATE_CHANNELS, VELOCITY_CHANNELS, Run

#: Fewest samples a comparison or diagnosis works on.
MIN_SAMPLES = 5
#: Largest position a pool run can hold, m (beyond it the unit is wrong).
MAX_POSITION = 1000.0
#: Fastest an underwater vehicle moves between samples, m/s (beyond it the unit is wrong).
MAX_SPEED = 20.0
#: Thrust beyond its limit by more than this fraction is reported.
LIMIT_TOLERANCE = 0.02
#: Shortest run left out of a fit that can judge it, s: the residual tests look for
#: structure over lags of up to 2 s (``WHITENESS_SECONDS`` of the diagnosis).
MIN_LEFT_OUT_SECONDS = 2.0
#: A run left out sharing at least this share of its samples with a fitted run is no check of it.
SHARED_LIMIT = 0.5
#: A segment (and a run) starts from the mean or line through its first samples: rates and
#: velocities over this many seconds, the pose over this many samples.
START_RATE_WINDOW = 0.1
START_SAMPLES = 5
#: A segment is at least this many times as long as the samples its start is estimated from.
SEGMENT_START_RATIO = 4.0
#: Longest pause a run may make, s: no sample of any channel, or no command, for longer
#: than this splits the run into parts, each compared and fitted from its own start.
GAP_LIMIT = 10.0


def check_run(run: Run) -> None:
    """Refuse a run that is too short or whose positions are not metres.

    Raises
    ------
    OdinError
        Naming the run and the cause.
    """
    if len(run.time) < MIN_SAMPLES:
        raise OdinError(f"run '{run.name}' is too short: {len(run.time)} sample(s), "
                        f"a comparison needs at least {MIN_SAMPLES}")
    time = np.asarray(run.time, float)
    for channel in ("x", "y", "z"):
        values = run.measured.get(channel)
        if values is None:
            continue
        finite = np.isfinite(values)
        if not finite.any():
            continue
        largest = float(np.max(np.abs(values[finite])))
        if largest > MAX_POSITION:
            raise OdinError(f"run '{run.name}': {channel} reaches {largest:.3g} m, not a pool run in metres "
                            f"(check the column's unit)")
        if finite.sum() >= 3:
            steps = np.abs(np.diff(values[finite])) / np.maximum(np.diff(time[finite]), 1e-12)
            typical = float(np.median(steps))
            if typical > MAX_SPEED:
                raise OdinError(f"run '{run.name}': {channel} moves {typical:.3g} m/s between samples, "
                                f"faster than any underwater vehicle (check the column's unit)")


def _fingerprint(run: Run) -> str:
    digest = hashlib.sha1(np.ascontiguousarray(run.time, float).tobytes())
    for channel in sorted(run.measured):
        digest.update(channel.encode())
        digest.update(np.ascontiguousarray(run.measured[channel], float).tobytes())
    for inputs in (run.thrusts, run.volts, run.wrench) + ((run.pwm,) if run.pwm is not None else ()):
        digest.update(b"-" if inputs is None else np.ascontiguousarray(inputs, float).tobytes())
    return digest.hexdigest()


def distinct_runs(runs: Sequence[Run]) -> tuple[list[Run], list[str]]:
    """The runs with repeats dropped (same samples), and a note per repeat.

    A run given twice is one run: fitted twice it counts its noise twice, and held
    out it is no independent check of a fit that saw it.

    Raises
    ------
    OdinError
        If two different runs share a name (results are reported by run name).
    """
    kept: list[Run] = []
    seen: dict[str, Run] = {}
    notes: list[str] = []
    for run in runs:
        key = _fingerprint(run)
        if key in seen:
            notes.append(f"run '{run.name}' holds the same samples as run '{seen[key].name}': used once")
            continue
        if any(other.name == run.name for other in kept):
            raise OdinError(f"two different runs are named '{run.name}': rename one (the '# name:' "
                            f"line or the file name)")
        seen[key] = run
        kept.append(run)
    return kept, notes


def _sample_rows(run: Run, channels: Sequence[str]) -> np.ndarray:
    """The distinct rows of ``channels``' samples (rows with at least one), as bytes to compare."""
    rows = np.column_stack([np.asarray(run.measured[c], float) for c in channels])
    rows = np.ascontiguousarray(rows[np.isfinite(rows).any(axis=1)])
    return np.unique(rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel())


def check_left_out(runs: Sequence[Run], left_out: Sequence[Run], vehicle: Vehicle) -> None:
    """Refuse runs given as left out of a fit (``--validate``) that cannot check it.

    Each is checked as a fitted run is (:func:`check_run`, the vehicle it records, its
    thruster columns), before anything is fitted; and it must be another run: not a
    fitted run, a copy of one or a piece of one (half or more of its samples in a fitted
    run, as a log imported twice over overlapping windows), and long enough for the
    residual tests to judge (:data:`MIN_LEFT_OUT_SECONDS`).

    Raises
    ------
    OdinError
        One line naming the run left out and the cause.
    """
    left_out = list(left_out)
    if not left_out:
        return
    check_run_vehicle(left_out, vehicle, "the fitted runs")
    fingerprints = {_fingerprint(run): run.name for run in runs}
    for run in left_out:
        check_run(run)
        run.check_vehicle(vehicle)
        where = f"run '{run.name}' left out of the fit"
        if run.duration < MIN_LEFT_OUT_SECONDS:
            raise OdinError(f"run '{run.name}' left out lasts {run.duration:.2g} s ({len(run.time)} samples): "
                            f"too short to judge a model on (at least {MIN_LEFT_OUT_SECONDS:g} s, the residual "
                            f"tests' longest lag)")
        key = _fingerprint(run)
        if key in fingerprints:
            raise OdinError(f"{where} holds the same samples as the fitted run '{fingerprints[key]}': a run "
                            f"the fit saw is no check of it (leave it out of --validate or of the fitted runs)")
        for fitted in runs:
            channels = sorted(set(run.measured) & set(fitted.measured))
            if not channels:
                continue
            mine = _sample_rows(run, channels)
            if len(mine) < MIN_SAMPLES:
                continue
            share = float(np.isin(mine, _sample_rows(fitted, channels)).mean())
            if share >= SHARED_LIMIT:
                raise OdinError(f"run '{run.name}' left out shares {100 * share:.0f} % of its samples with the "
                                f"fitted run '{fitted.name}' (a piece or an overlapping import of it): no "
                                f"check of a fit that saw them")
    _, repeats = distinct_runs(left_out)
    if repeats:
        raise OdinError(f"runs left out: {repeats[0].split(': used once')[0]}: give each run once")


def input_limit_warnings(run: Run, vehicle: Vehicle) -> list[str]:
    """Thrusts the run commands beyond what the vehicle's thrusters deliver, in words."""
    if not run.has_applied:
        return []
    thrusts = np.asarray(run.inputs(vehicle, "applied"), float)
    forward = np.asarray(vehicle.thrust_forward, float)
    reverse = np.asarray(vehicle.thrust_reverse, float)
    warnings = []
    for i in range(thrusts.shape[1]):
        column = thrusts[:, i]
        high = column > forward[i] * (1 + LIMIT_TOLERANCE)
        low = column < -reverse[i] * (1 + LIMIT_TOLERANCE)
        if high.any() or low.any():
            worst = float(column[np.argmax(np.abs(column))])
            limit = forward[i] if worst > 0 else reverse[i]
            warnings.append(f"run '{run.name}' commands thruster {i + 1} up to {worst:.4g} N, beyond its "
                            f"{limit:.3g} N {'forward' if worst > 0 else 'reverse'} limit "
                            f"({int(high.sum() + low.sum())} of {len(column)} samples): the vehicle cannot "
                            f"have delivered it, and no fit of the model to this run can be trusted")
    return warnings


def run_part(run: Run, rows: np.ndarray, name: str) -> Run:
    """The samples ``rows`` (a contiguous range) of ``run`` as a run of their own."""
    rows = np.asarray(rows, int)

    def cut(block):
        return None if block is None else np.asarray(block)[rows]

    return Run(name=name, time=run.time[rows], measured={c: v[rows] for c, v in run.measured.items()},
               thrusts=cut(run.thrusts), volts=cut(run.volts), wrench=cut(run.wrench),
               metadata=dict(run.metadata), extra={k: v[rows] for k, v in run.extra.items()},
               pwm=cut(run.pwm), voltage=cut(run.voltage), input_rows=cut(run.input_rows))


def run_segments(run: Run, limit: float = GAP_LIMIT) -> tuple[list[np.ndarray], str | None]:
    """The row ranges of a run's parts between its pauses, and a one-line warning (None without).

    A pause is a time without a sample of any channel, or without a command, for
    more than ``limit`` s. Samples more than ``limit`` after the last command (what
    the vehicle was told is unknown) belong to no part, nor does a part with fewer
    than :data:`MIN_SAMPLES` samples.
    """
    time = np.asarray(run.time, float)
    commanded = np.ones(len(time), bool)
    if run.input_rows is not None and np.any(run.input_rows):
        command_times = time[np.asarray(run.input_rows, bool)]
        last = command_times[np.maximum(np.searchsorted(command_times, time, side="right") - 1, 0)]
        commanded = time - last <= limit
    breaks = np.flatnonzero(np.diff(time) > limit) + 1
    edges = np.flatnonzero(np.diff(commanded.astype(int)) != 0) + 1
    cuts = np.unique(np.concatenate([[0], breaks, edges, [len(time)]]))
    parts = [np.arange(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if commanded[a]]
    if len(parts) == 1 and len(parts[0]) == len(time):
        return parts, None
    kept = [p for p in parts if len(p) >= MIN_SAMPLES]
    pauses = []
    for a, b in zip(cuts[1:-1] - 1, cuts[1:-1]):
        if time[b] - time[a] > limit:
            pauses.append(f"no sample for {time[b] - time[a]:.1f} s from {time[a] - time[0]:.1f} s")
    if not commanded.all():
        idle = float(np.sum(np.diff(time)[~commanded[1:]]))
        pauses.append(f"no command for {idle:.1f} s in all")
    warning = (f"run '{run.name}' pauses ({'; '.join(pauses)}; more than the {limit:g} s a run may pause): "
               f"its {len(kept)} parts are compared and fitted as separate segments, each from its own "
               f"initial state" + (f" ({len(parts) - len(kept)} part(s) under {MIN_SAMPLES} samples left out)"
                                   if len(kept) < len(parts) else ""))
    if not kept:
        spacing = float(np.median(np.diff(time)))
        why = (f"its samples lie a median {spacing:g} s apart, more than the {limit:g} s a run may pause: is t "
               "in s (not ms)?" if spacing > limit else "; ".join(pauses))
        raise OdinError(f"run '{run.name}': no part between its pauses holds {MIN_SAMPLES} samples ({why})")
    return kept, warning


def split_at_gaps(runs: Sequence[Run], limit: float = GAP_LIMIT) -> tuple[list[Run], list[str]]:
    """Every run cut at its pauses (:func:`run_segments`): the parts, named ``RUN_part1`` ..., and the warnings."""
    parts: list[Run] = []
    warnings: list[str] = []
    for run in runs:
        rows, warning = run_segments(run, limit)
        if warning is None:
            parts.append(run)
            continue
        warnings.append(warning)
        parts += [run_part(run, r, f"{run.name}_part{k}") for k, r in enumerate(rows, start=1)]
    return parts, warnings


def pause_warnings(run: Run) -> list[str]:
    """The one-line warning of a run that pauses (:func:`run_segments`), or nothing."""
    _, warning = run_segments(run)
    return [warning] if warning else []


def _command_changes(run: Run) -> np.ndarray:
    """Times at which any of the run's inputs changes (empty without inputs)."""
    time = np.asarray(run.time, float)
    for block in (run.pwm, run.thrusts, run.volts, run.wrench):
        if block is None:
            continue
        values = np.nan_to_num(np.asarray(block, float), nan=0.0)
        changed = np.flatnonzero(np.any(np.diff(values, axis=0) != 0, axis=1)) + 1
        return time[changed]
    return np.zeros(0)


def segment_rows(run: Run, seconds: float) -> list[np.ndarray]:
    """The row ranges of ``run`` cut into segments of about ``seconds`` s.

    Each cut lies within a third of ``seconds`` of its nominal time, where the command
    has been constant longest: a segment restarted there carries no thruster delay or
    lag history it does not know (the model starts with the thrusters delivering the
    first command). A last piece shorter than half ``seconds`` joins the one before.
    """
    time = np.asarray(run.time, float)
    duration = float(time[-1] - time[0])
    pieces = int(round(duration / seconds)) if seconds > 0 else 1
    if pieces <= 1:
        return [np.arange(len(time))]
    step = duration / pieces
    changes = np.concatenate([[time[0]], _command_changes(run)])
    since = time - changes[np.maximum(np.searchsorted(changes, time, side="right") - 1, 0)]
    cuts = [0]
    for k in range(1, pieces):
        nominal = time[0] + k * step
        window = np.flatnonzero(np.abs(time - nominal) <= step / 3)
        if not len(window):
            continue
        row = int(window[np.argmax(since[window])])
        if row - cuts[-1] >= MIN_SAMPLES:
            cuts.append(row)
    cuts.append(len(time))
    return [np.arange(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b - a >= MIN_SAMPLES]


def start_window(run: Run) -> float:
    """Seconds of samples a segment's start is estimated from: :data:`START_RATE_WINDOW` of the
    rates and velocities, :data:`START_SAMPLES` samples of each pose channel (at its typical spacing)."""
    time = np.asarray(run.time, float)
    window = 0.0
    for channel, values in run.measured.items():
        finite = np.flatnonzero(np.isfinite(values))
        if len(finite) < 2:
            continue
        if channel in RATE_CHANNELS or channel in VELOCITY_CHANNELS:
            window = max(window, START_RATE_WINDOW)
        else:
            window = max(window, (START_SAMPLES - 1) * float(np.median(np.diff(time[finite]))))
    return window


def split_into_segments(runs: Sequence[Run], seconds: float | None) -> list[Run]:
    """Every run cut into segments of about ``seconds`` s (:func:`segment_rows`), named ``RUN_seg1`` ...

    Multiple shooting: each segment is simulated from its own measured start (rates,
    attitude), so that a fit of a long run of a tumbling vehicle does not depend on
    where the free run of its first seconds has drifted to. ``seconds`` of 0 or None
    leaves the runs whole.
    """
    if not seconds:
        return list(runs)
    if seconds < 0:
        raise OdinError(f"--segments {seconds:g}: a segment length must be positive seconds (0: whole runs)")
    for run in runs:
        start = start_window(run)
        shortest = SEGMENT_START_RATIO * start
        if seconds < shortest * (1 - 1e-6):
            digits = 10 ** (math.floor(math.log10(shortest)) - 1)  # two digits, rounded up: the advice holds
            raise OdinError(f"--segments {seconds:g}: run '{run.name}' starts each segment from its first "
                            f"{start:.2g} s of samples (rates over {START_RATE_WINDOW:g} s, the pose over "
                            f"{START_SAMPLES} samples); shorter segments than {SEGMENT_START_RATIO:g} times that "
                            f"leave the fit little but their starts to explain: give --segments "
                            f"{math.ceil(shortest / digits * (1 - 1e-6)) * digits:.2g} or more")
    out: list[Run] = []
    for run in runs:
        rows = segment_rows(run, seconds)
        if len(rows) == 1:
            out.append(run)
            continue
        for k, r in enumerate(rows, start=1):
            part = run_part(run, r, f"{run.name}_seg{k}")
            part.metadata["segment_of"] = run.name
            out.append(part)
    return out
