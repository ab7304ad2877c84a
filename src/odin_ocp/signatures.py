"""Residual signatures that point to missing physics (work in progress)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Signature:
    """One residual-signature check.

    Attributes
    ----------
    effect : str
        SPEC section 6 effect name.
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
        out = {"effect": self.effect, "evidence": self.evidence}
        if full:
            out.update({"fired": self.fired, "params": self.params, "explained": self.explained})
        return out


def check_signatures(comparison, model=None) -> list[Signature]:
    return []
