"""The models a diagnosis went through, in words: what its tables and figures list.

The effects and parameters refined in every model (``diagnose --refine``) are fitted
together, once: one model with one error, listed as one stage, not a stepwise step each
(:attr:`~odin_ocp.validation.diagnosis.verdict.Diagnosis.steps` repeats that model once per
refined name). No matplotlib here: the verdict's tables can use it too.
"""

from __future__ import annotations

from typing import Sequence


def _refined_words(refined: Sequence[str]) -> str:
    """The refined names in a legend: all of them when few, else their count and the first ones."""
    if len(refined) <= 3:
        return ", ".join(refined)
    return f"{len(refined)} together ({', '.join(refined[:2])}, ...)"


def diagnosis_stages(diagnosis) -> list[tuple[str, object]]:
    """The models a diagnosis went through, as ``(label, fit)``: the nominal one, the refined one
    (every refined effect and parameter fitted together: one model, one error, not a step each),
    then one per effect the stepwise selection added."""
    refined = [name for name in diagnosis.refined if name in diagnosis.selected]
    stages = [("nominal", diagnosis.baseline)]
    if refined:
        stages.append(("refined: " + _refined_words(refined), diagnosis.steps[len(refined) - 1]))
    for effect, step in list(zip(diagnosis.selected, diagnosis.steps))[len(refined):]:
        stages.append(("+ " + effect.replace("_", " "), step))
    return stages


def model_label(diagnosis) -> str:
    """The final model in a legend (the refined ones counted, the added effects named)."""
    refined = [name for name in diagnosis.refined if name in diagnosis.selected]
    added = [name for name in diagnosis.selected if name not in refined]
    parts = (["refined " + _refined_words(refined)] if refined else []) + added
    return " + ".join(parts) if parts else "nominal (nothing selected)"
