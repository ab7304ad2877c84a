"""Checks of measured runs before a comparison or a diagnosis trusts them.

A run file can be well-formed and still not be what it claims: too short to say
anything, positions in the wrong unit, inputs the vehicle could never have
delivered, the same run given twice. These checks either refuse the run with a
one-line error (:class:`~odin_ocp.common.errors.OdinError`) or return warnings in
words for the verdict.
"""

from __future__ import annotations

import hashlib
from typing import Sequence

import numpy as np

from ...common.errors import OdinError
from ...model.vehicle import Vehicle
from .run_file import Run

#: Fewest samples a comparison or diagnosis works on.
MIN_SAMPLES = 5
#: Largest position a pool run can hold, m (beyond it the unit is wrong).
MAX_POSITION = 1000.0
#: Fastest an underwater vehicle moves between samples, m/s (beyond it the unit is wrong).
MAX_SPEED = 20.0
#: Thrust beyond its limit by more than this fraction is reported.
LIMIT_TOLERANCE = 0.02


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
    for inputs in (run.thrusts, run.volts, run.wrench):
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


def input_limit_warnings(run: Run, vehicle: Vehicle) -> list[str]:
    """Thrusts the run commands beyond what the vehicle's thrusters deliver, in words."""
    if run.thrusts is None and run.volts is None:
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
