"""What a wrench box asks of the thrusters: the notes and refusals of a problem file's box check.

A wrench box bounds the wrench the body receives; :mod:`odin_ocp.design.problem` checks every
corner against the thruster limits through the vehicle's thrust maps. This module says which
maps a refusal went through (:func:`maps_note`) and refuses a corner that only the
within-limits allocation keeps in range when the motion would depend on it
(:func:`within_limits_only`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..common.errors import ProblemFileError
from ..model.thrusters import WRENCH_NAMES
from ..model.vehicle import Vehicle


def within_limits_only(vehicle: Vehicle, wrench: np.ndarray, boxed: list, path: Path, name: str) -> None:
    """Refuse a box corner that only ``allocation: within_limits`` keeps within the limits when
    the motion would depend on the allocation.

    The optimiser's commands are the minimum-norm ones; the schedule is sent with the
    within-limits ones (the same wrench). That is the same motion unless user effects see
    the thrusts, or a thruster lag acts before thrust maps (gains, reverse gain) that are
    not neutral (each thruster's lagged thrust is then mapped on its own).
    """
    from ..model.thrusters import (allocation_pseudoinverse, commands_for_thrusts, thrust_map_values,
                                   thrust_maps_identity)

    if vehicle.allocation != "within_limits":
        return
    gains, reverse, dead_zone, sag = thrust_map_values(vehicle)
    lag = float(vehicle.effects.get("thruster_lag", {}).get("tau", 0.0))
    neutral = thrust_maps_identity(gains, reverse, dead_zone, sag)
    if not vehicle.user_effects and (neutral or lag <= 0):
        return
    plain = commands_for_thrusts(allocation_pseudoinverse(vehicle) @ wrench, gains, reverse, dead_zone, sag)
    over = np.maximum(plain - vehicle.thrust_forward, -vehicle.thrust_reverse - plain)
    if over.max() > 1e-9:
        k = int(np.argmax(over))
        where = ", ".join(f"{WRENCH_NAMES[j]} = {wrench[j]:g}" for j in boxed)
        why = "user effects see the thrusts" if vehicle.user_effects else "a thruster lag acts before its thrust maps"
        raise ProblemFileError(
            f"{path}: field '{name}.box': {where} keeps thruster {k + 1} within its limits only by "
            f"allocation: within_limits, and {why}, so the motion would depend on the allocation the "
            f"optimiser does not model: give a smaller box or controls: {{type: thrusters}}")


def maps_note(vehicle: Vehicle) -> str:
    """`` (commanded, with the vehicle's thruster_gain / reverse_gain / thrust_dead_zone / supply_sag)`` when they are
    not neutral."""
    from ..model.thrusters import thrust_map_values

    gains, reverse, dead_zone, sag = thrust_map_values(vehicle)
    named = [f"thruster_gain.g{i + 1} = {g:g}" for i, g in enumerate(gains) if g != 1.0]
    named += [f"reverse_gain.r = {reverse:g}"] if reverse != 1.0 else []
    named += [f"thrust_dead_zone.d = {dead_zone:g}"] if dead_zone != 0.0 else []
    named += [f"supply_sag.c = {sag:g}"] if sag != 0.0 else []
    return f" (the command that delivers it with {', '.join(named)})" if named else ""
