"""When is a fitted effect significant against the model it would be added to?

A candidate is *significant* when all three hold:

1. its BIC is lower by at least :data:`BIC_MARGIN` (10: "very strong" evidence on
   the Kass & Raftery scale);
2. its parameters differ from their neutral values beyond noise: Wald statistic
   above the chi-square quantile at level :data:`WALD_LEVEL` (0.999) for its number
   of fitted parameters;
3. the departure matters in practice: at least one parameter is off its neutral
   value by half its resolution (:meth:`odin_ocp.validation.fitting.parameters.FitSettings.resolution`),
   so a statistically detectable but negligible effect (a 1 mm/s current) is not
   reported as missing physics. A user parameter has no resolution the tool could
   know (its bounds are the user's guess, not a size that matters,
   :meth:`~odin_ocp.validation.fitting.parameters.FitSettings.judged_by_runs`): any
   departure the first two tests find counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

from scipy.stats import chi2

from ..fitting.parameters import FitSettings
from ..fitting.result import Fit

BIC_MARGIN = 10.0
WALD_LEVEL = 0.999


@dataclass
class Candidate:
    """One effect fitted on top of a reference model.

    Attributes
    ----------
    effect : str
    fit : Fit
        The fit with this effect added.
    delta_bic : float
        BIC of the reference minus BIC with the effect (positive: better).
    wald : float
        Wald statistic of the effect's parameters against neutral.
    wald_threshold : float
    largest_departure : float
        Largest |value - neutral| / resolution over the effect's parameters (infinite
        for a user parameter off neutral: it has no resolution, see the module notes).
    significant : bool
        Statistically significant (the three tests of the module notes).
    flags : list of str
        Why the fit is not physics (a parameter at its bound or outside what the
        physics allows, :meth:`~odin_ocp.validation.fitting.parameters.FitSettings.implausibility`),
        for any effect of the fit; empty when plausible.
    """

    effect: str
    fit: Fit
    delta_bic: float
    wald: float
    wald_threshold: float
    largest_departure: float
    significant: bool
    flags: list[str] = field(default_factory=list)

    @property
    def plausible(self) -> bool:
        return not self.flags

    def why(self) -> str:
        """Plain-words reason for the significance decision."""
        checks = [f"BIC drop {self.delta_bic:.1f} (needs {BIC_MARGIN:g})",
                  f"Wald {self.wald:.1f} (needs {self.wald_threshold:.1f})" if self.wald < 1e6
                  else f"Wald {self.wald:.3g} (needs {self.wald_threshold:.1f})",
                  f"departure {self.largest_departure:.2f} resolution (needs 0.5)"
                  if math.isfinite(self.largest_departure) else "departure of a user parameter"]
        return ", ".join(checks)


@lru_cache(maxsize=64)
def _wald_threshold(k: int) -> float:
    return float(chi2.ppf(WALD_LEVEL, k))


def assess(effect: str, fit: Fit, reference: Fit, settings: FitSettings, refine=()) -> Candidate:
    """Decide whether ``effect`` (fitted in ``fit`` on top of ``reference``) is significant.

    ``settings``: the model's fit settings (resolutions; every fitted effect is also
    checked against its bounds and what the physics allows, except the refined
    parameters named in ``refine``: they are not on trial).
    """
    k = fit.n_fitted([effect])
    wald = fit.wald([effect])
    threshold = _wald_threshold(max(k, 1))
    departures = [math.inf if settings.judged_by_runs(name) and v != neutral
                  else abs(v - neutral) / settings.resolution(name)
                  for name, (e, short, neutral) in fit.parameters.items()
                  for v in [fit.params[e][short]] if e == effect]
    largest = max(departures) if departures else 0.0
    delta_bic = reference.bic - fit.bic
    significant = delta_bic >= BIC_MARGIN and wald >= threshold and largest >= 0.5
    flags = [flag for name, params in fit.params.items() if name not in refine
             for flag in settings.implausibility(name, params)]
    return Candidate(effect=effect, fit=fit, delta_bic=delta_bic, wald=wald, wald_threshold=threshold,
                     largest_departure=largest, significant=significant, flags=flags)


def implausible_effects(fit: Fit, settings: FitSettings, effects) -> dict[str, list[str]]:
    """The ``effects`` of ``fit`` whose fitted parameters are not physics, and why
    (:meth:`~odin_ocp.validation.fitting.parameters.FitSettings.implausibility`)."""
    found = {effect: settings.implausibility(effect, fit.params[effect]) for effect in effects if effect in fit.params}
    return {effect: flags for effect, flags in found.items() if flags}
