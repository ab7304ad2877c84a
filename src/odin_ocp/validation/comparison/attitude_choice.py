"""The ``--attitude auto`` decision (docs/spec.md section 14): whether a run's rotation can be simulated.

Where it cannot (torque commands at a controller's limit, a simulated rotation that runs away from
the measured one), the translation is driven by the measured attitude
(:mod:`~odin_ocp.validation.comparison.measured_attitude`); :func:`choose_attitude` says which, and
why, in words the diagnosis ``method`` gives.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...common.errors import OdinError
from ...model.dynamics import N_STATES, OdinModel
from ..runs.run_file import ANGLE_CHANNELS, RATE_CHANNELS, Run, unwrapped
from .measured_attitude import ATTITUDE_MODES, TRANSLATIONAL_CHANNELS, with_attitude
from .simulation import simulate_run


#: Share of a run a torque command must sit at its largest magnitude to count as at a limit.
LIMIT_SHARE = 0.2
#: Roll or pitch (rad) beyond which a simulated rotation has run away, when the measured one
#: stays within half of it: the vehicle turned over in the model and not in the pool.
RUNAWAY = np.radians(90.0)


@dataclass
class AttitudeChoice:
    """What ``--attitude`` comes to for a set of runs.

    Attributes
    ----------
    mode : {"measured", "simulated"}
    why : str
        In plain words (for ``method`` and the reports).
    given : bool
        Whether the user chose (``--attitude measured|simulated``) rather than ``auto``.
    """

    mode: str
    why: str
    given: bool = False

    def apply(self, runs: Sequence[Run]) -> list[Run]:
        """The runs marked with this mode (:func:`with_attitude`)."""
        return [with_attitude(run, self.mode) for run in runs]

    def to_dict(self) -> dict:
        return {"attitude": self.mode, "why": self.why, "chosen_by": "user" if self.given else "auto"}


def torque_at_limit(run: Run, vehicle, share: float = LIMIT_SHARE) -> str | None:
    """Why the commanded torques of ``run`` sit at a limit, or None.

    Only a run commanded by a body wrench (a controller's output) is judged: a torque axis
    that holds its largest magnitude for ``share`` of the run or more is clipped there, and
    what the vehicle then turns with is not the command.
    """
    if run.wrench is None or (run.has_applied and not getattr(run, "commanded_by_wrench", False)):
        return None
    time = np.asarray(run.time, float)
    weights = np.diff(time, append=time[-1])
    for k, name in enumerate(("tau1", "tau2", "tau3")):
        torque = np.abs(np.asarray(run.wrench[:, 3 + k], float))
        peak = float(torque.max())
        if peak <= 1e-9:
            continue
        at_peak = float(weights[torque >= peak * (1 - 1e-3)].sum() / max(weights.sum(), 1e-12))
        if at_peak >= share:
            return f"{name} sits at its limit {peak:.3g} N m for {100 * at_peak:.0f} % of run '{run.name}'"
    return None


def rotation_runs_away(run: Run, vehicle, model: OdinModel | None = None) -> str | None:
    """Why the rotation simulated from ``run``'s commands runs away from its measured attitude, or None.

    Judged only on runs without measured body rates (a run that measures them is one to study
    the rotation on): the vehicle's model, free from the measured start, turns roll or pitch
    beyond :data:`RUNAWAY` (or stops being a number) where the measured stays within half of it.
    """
    if any(c in run.measured for c in RATE_CHANNELS):
        return None
    source = "applied" if run.has_applied else "wrench"
    x0 = np.zeros(N_STATES)
    for k, channel in enumerate(ANGLE_CHANNELS):
        values = unwrapped(np.asarray(run.measured[channel], float))
        x0[3 + k] = values[np.isfinite(values)][0]
    states = simulate_run(run, vehicle, source, x0=x0, model=model, method="rk4")
    for k, channel in enumerate(("phi", "theta")):
        measured = np.asarray(run.measured[channel], float)
        simulated = states[:, 3 + k]
        reach = float(np.nanmax(np.abs(measured)))
        if reach > RUNAWAY / 2:
            continue
        if not np.all(np.isfinite(simulated)) or np.max(np.abs(simulated)) > RUNAWAY:
            worst = np.nanmax(np.abs(simulated)) if np.isfinite(simulated).any() else np.inf
            return (f"the simulated {channel} of run '{run.name}' runs away (to {np.degrees(worst):.0f} deg; "
                    f"the measured stays within {np.degrees(reach):.0f} deg)")
    return None


def choose_attitude(runs: Sequence[Run], vehicle, mode: str = "auto", model: OdinModel | None = None
                    ) -> AttitudeChoice:
    """The ``--attitude`` decision for ``runs`` (docs/spec.md section 14); ``mode`` an
    :class:`AttitudeChoice` already made is returned as it is.

    ``auto`` chooses ``measured`` when every run measures its attitude and some translation,
    and the rotation of a run cannot be simulated: its torque commands sit at a controller's
    limit (:func:`torque_at_limit`), or, on a run without body rates, the model's rotation
    runs away from the measured one (:func:`rotation_runs_away`). Otherwise ``simulated``.
    """
    if isinstance(mode, AttitudeChoice):
        return mode  # decided already (a command that needed it before the fit)
    if mode not in ATTITUDE_MODES:
        raise OdinError(f"--attitude {mode}: not one of {', '.join(ATTITUDE_MODES)}")
    if mode == "simulated":
        return AttitudeChoice("simulated", "the rotation is simulated (--attitude simulated)", given=True)
    if mode == "measured":
        for run in runs:
            with_attitude(run, "measured")  # refuses a run without attitude or translation
        return AttitudeChoice("measured", "the translation is driven by the measured attitude (--attitude measured); "
                              "the angular channels are not compared", given=True)
    for run in runs:
        if any(c not in run.measured for c in ANGLE_CHANNELS):
            return AttitudeChoice("simulated", f"the rotation is simulated: run '{run.name}' does not measure "
                                  "the whole attitude to drive the translation with")
        if not any(c in run.measured for c in TRANSLATIONAL_CHANNELS):
            return AttitudeChoice("simulated", f"the rotation is simulated: run '{run.name}' measures no "
                                  "translation")
    model = model if model is not None else OdinModel(vehicle)
    for run in runs:
        reason = torque_at_limit(run, vehicle) or rotation_runs_away(run, vehicle, model)
        if reason:
            rates = "" if any(c in run.measured for c in RATE_CHANNELS) else (
                "; the runs measure no body rates, so they come from the attitude's derivative")
            return AttitudeChoice("measured", f"the translation is driven by the measured attitude, since the "
                                  f"rotation cannot be simulated: {reason}{rates}; the angular channels are "
                                  "not compared")
    return AttitudeChoice("simulated", "the rotation is simulated: the runs' rotation can be (no torque at a "
                          "limit, no runaway)")
