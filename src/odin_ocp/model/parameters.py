"""Names of the model and effect parameters (docs/spec.md sections 6 and 10).

The symbolic dynamics take one flat parameter vector. Its entries are named here,
once, so that fitting, sensitivities and reports all speak the same names.
"""

from __future__ import annotations

DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
TRANSLATION = DOFS[:3]
ROTATION = DOFS[3:]

MODEL_PARAMETERS: tuple[str, ...] = (
    "mass",
    "buoyancy_force",
    *(f"added_mass.{d}" for d in TRANSLATION),
    *(f"inertia.{d}" for d in ROTATION),
    *(f"added_inertia.{d}" for d in ROTATION),
    *(f"drag.linear.{d}" for d in DOFS),
    *(f"drag.quadratic.{d}" for d in DOFS),
    "cb_offset.z",
)

#: Effect name -> (parameter name -> neutral value). A neutral value leaves the
#: nominal model unchanged, so every effect can live in the dynamics at all times.
EFFECTS: dict[str, dict[str, float]] = {
    "drag": {d: 1.0 for d in DOFS},
    "current": {"cx": 0.0, "cy": 0.0, "cz": 0.0},
    "thruster_gain": {f"g{i}": 1.0 for i in range(1, 9)},
    "thruster_lag": {"tau": 0.0},
    "buoyancy": {"delta": 0.0},
    "yaw_moment": {"n": 0.0},
}

EFFECT_PARAMETERS: tuple[str, ...] = tuple(
    f"{effect}.{name}" for effect, params in EFFECTS.items() for name in params
)

#: Every entry of the flat parameter vector, in order.
PARAMETERS: tuple[str, ...] = MODEL_PARAMETERS + EFFECT_PARAMETERS

INDEX: dict[str, int] = {name: i for i, name in enumerate(PARAMETERS)}

GRAVITY = 9.81


def effect_parameter_names(effect: str) -> tuple[str, ...]:
    """Return the full names (``effect.param``) of one effect's parameters.

    Raises
    ------
    KeyError
        If ``effect`` is not a known effect name.
    """
    if effect not in EFFECTS:
        known = ", ".join(EFFECTS)
        raise KeyError(f"unknown effect {effect!r} (known: {known})")
    return tuple(f"{effect}.{p}" for p in EFFECTS[effect])


def effect_of(name: str) -> str:
    """Effect of a full parameter name: ``"current.cx"`` -> ``"current"``."""
    return name.split(".", 1)[0]


def neutral_value(name: str) -> float:
    """Neutral value of an effect parameter (``"drag.surge"`` -> 1.0, see :data:`EFFECTS`)."""
    effect, param = name.split(".", 1)
    return EFFECTS[effect][param]


def parameter_index(name: str) -> int:
    """Position of a named parameter in the flat vector, with a clear error."""
    try:
        return INDEX[name]
    except KeyError:
        raise KeyError(f"unknown parameter {name!r}") from None
