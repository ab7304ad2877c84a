"""Names of the model and effect parameters (docs/spec.md sections 6 and 10).

The symbolic dynamics take one flat parameter vector: the vehicle's own
parameters (:data:`MODEL_PARAMETERS`, docs/spec.md section 10), then every effect's,
built-in effects first (docs/spec.md section 6 order), then any user effects. A model's
vector therefore depends on its effects: ask the model
(:attr:`odin_ocp.model.dynamics.OdinModel.parameter_names`, ``.index``). The
module-level :data:`PARAMETERS` and :data:`INDEX` name the *built-in* vector of an
eight-thruster vehicle (ODIN), which is the first part of every such model's vector.
"""

from __future__ import annotations

from .effects import DOFS, ROTATION, TRANSLATION, builtin_effects, parameter_table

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

GRAVITY = 9.81

_TABLE = parameter_table(builtin_effects())

#: Built-in effect name -> (parameter short name -> neutral value).
EFFECTS: dict[str, dict[str, float]] = {
    e.name: {q: p.neutral for q, p in e.parameters.items()} for e in builtin_effects()}

EFFECT_PARAMETERS: tuple[str, ...] = tuple(_TABLE)

#: Every entry of the built-in flat parameter vector, in order.
PARAMETERS: tuple[str, ...] = MODEL_PARAMETERS + EFFECT_PARAMETERS

INDEX: dict[str, int] = {name: i for i, name in enumerate(PARAMETERS)}

#: Full effect parameter name -> neutral value.
NEUTRAL: dict[str, float] = {name: entry[2].neutral for name, entry in _TABLE.items()}


def effect_parameter_names(effect: str) -> tuple[str, ...]:
    """Return the full names of one built-in effect's parameters (``drag.surge`` ...).

    Raises
    ------
    KeyError
        If ``effect`` is not a built-in effect name.
    """
    for candidate in builtin_effects():
        if candidate.name == effect:
            return candidate.full_names
    known = ", ".join(EFFECTS)
    raise KeyError(f"unknown effect {effect!r} (known: {known})")


def effect_of(name: str) -> str:
    """Effect of a full parameter name: ``"current.cx"`` -> ``"current"``."""
    return name.split(".", 1)[0]


def neutral_value(name: str) -> float:
    """Neutral value of a built-in effect parameter (``"drag.surge"`` -> 1.0)."""
    if name not in NEUTRAL:
        raise KeyError(f"unknown effect parameter {name!r}")
    return NEUTRAL[name]


def parameter_index(name: str) -> int:
    """Position of a named parameter in the built-in vector, with a clear error."""
    try:
        return INDEX[name]
    except KeyError:
        raise KeyError(f"unknown parameter {name!r}") from None
