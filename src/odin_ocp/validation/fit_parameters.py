"""How each effect is fitted: its parameters, their resolution, bounds and starting values.

These are the fitting settings of the effects of docs/spec.md section 6, shared by the
evaluator (:mod:`odin_ocp.validation.residuals`), the screens
(:mod:`odin_ocp.validation.screening`) and the fits (:mod:`odin_ocp.validation.identify`).
"""

from __future__ import annotations

import math
from typing import Iterable

from ..common.errors import OdinError
from ..model.parameters import DOFS, EFFECTS, effect_of
from ..model.vehicle import N_THRUSTERS

#: Parameters each effect fits by default (``current.cz`` only when asked for).
FIT_PARAMETERS: dict[str, tuple[str, ...]] = {
    "drag": DOFS,
    "current": ("cx", "cy"),
    "thruster_gain": tuple(f"g{i}" for i in range(1, N_THRUSTERS + 1)),
    "thruster_lag": ("tau",),
    "buoyancy": ("delta",),
    "yaw_moment": ("n",),
}

#: The resolution each parameter must be known to for it to count as identified
#: (and the size a departure from neutral must reach to matter in practice).
RESOLUTION: dict[str, float] = {
    "drag": 0.10, "current": 0.005, "thruster_gain": 0.05, "thruster_lag": 0.10,
    "buoyancy": 0.5, "yaw_moment": 0.02,
}

#: Effects fitted with the fewest parameters that explain the runs (see screening.sparse_subset).
SPARSE_EFFECTS = ("thruster_gain",)

#: Bounds of every effect parameter (physically plausible ranges).
BOUNDS: dict[str, tuple[float, float]] = {
    "drag": (0.2, 5.0), "current": (-0.5, 0.5), "thruster_gain": (0.3, 1.7),
    "thruster_lag": (0.01, 3.0), "buoyancy": (-40.0, 40.0), "yaw_moment": (-3.0, 3.0),
}

#: Where a fit starts when the vehicle has no value yet. The lag starts away from
#: zero: at tau = 0 the delivered thrust does not depend on tau (zero gradient).
START: dict[str, float] = {"thruster_lag.tau": 0.3}

#: Initial-pose coordinates fitted as nuisance parameters of every run.
NUISANCE_CHANNELS = ("x", "y", "z", "psi")


def resolution(name: str) -> float:
    """Resolution of a parameter (see :data:`RESOLUTION`); initial poses: 1 cm / 0.2 deg."""
    effect = effect_of(name)
    if effect == "initial":
        return 0.01 if name[-1] in "xyz" else math.radians(0.2)
    return RESOLUTION[effect]


def effect_names(effects: Iterable[str]) -> list[str]:
    """Validate effect names and return them as a list (order kept, duplicates dropped)."""
    out: list[str] = []
    for effect in effects:
        if effect not in EFFECTS:
            raise OdinError(f"unknown effect '{effect}' (known: {', '.join(EFFECTS)})")
        if effect not in out:
            out.append(effect)
    return out



def plausible_ranges(vehicle) -> dict[str, tuple[float, float]]:
    """What the physics allows each built-in effect parameter, for ``vehicle``.

    Wider than any pool run shows, narrower than the fit's bounds: a fit outside is
    a parameter soaking up something else, not a measurement (a thruster delivering
    170 % of its rated thrust, a 40 cm/s current in a pool). Buoyancy and yaw moment
    scale with the vehicle: a tenth of its weight, a quarter of the yaw moment its
    thrusters make at full forward thrust.
    """
    from ..model.parameters import GRAVITY
    from ..model.thrusters import allocation_matrix
    import numpy as np

    weight = float(vehicle.values["mass"]) * GRAVITY
    yaw_arm = np.abs(np.asarray(allocation_matrix(vehicle), float)[5])
    yaw_authority = float(yaw_arm @ np.asarray(vehicle.thrust_forward, float))
    return {
        "drag": (0.4, 3.0), "current": (-0.3, 0.3), "thruster_gain": (0.5, 1.25),
        "thruster_lag": (0.0, 1.5), "buoyancy": (-0.1 * weight, 0.1 * weight),
        "yaw_moment": (-0.25 * yaw_authority, 0.25 * yaw_authority),
    }


def implausibility(effect: str, params: dict[str, float], plausible: dict[str, tuple[float, float]]) -> list[str]:
    """Why a fitted effect is not physics, in words (empty when it is plausible).

    A parameter at its fit bound (the optimum lies beyond what the fit allows), or
    outside the range the physics allows (:func:`plausible_ranges`).
    """
    flags = []
    bounds = BOUNDS.get(effect)
    low, high = plausible.get(effect, (-math.inf, math.inf))
    for name, value in params.items():
        if bounds is not None:
            span = bounds[1] - bounds[0]
            # A bound at the neutral value (no lag) is where a fit of no effect ends.
            at_neutral = [abs(b - EFFECTS[effect][name]) <= RESOLUTION[effect] for b in bounds]
            if (value <= bounds[0] + 1e-3 * span and not at_neutral[0]
                    or value >= bounds[1] - 1e-3 * span and not at_neutral[1]):
                flags.append(f"{effect}.{name} = {value:.4g}, at its bound [{bounds[0]:g}, {bounds[1]:g}]")
                continue
        if not low <= value <= high:
            flags.append(f"{effect}.{name} = {value:.4g}, outside what the physics allows [{low:.3g}, {high:.3g}]")
    return flags
