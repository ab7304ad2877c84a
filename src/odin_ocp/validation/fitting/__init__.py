"""Fitting: parameters, least squares, residuals and their sensitivities, screening, the effect fitter."""

from .effect_fitter import EffectFitter, fitted_vehicle
from .parameters import FitSettings
from .result import Fit

__all__ = ["EffectFitter", "fitted_vehicle", "FitSettings", "Fit"]
