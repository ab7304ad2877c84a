"""Diagnosis: significance, adequacy, the verdict, ``diagnose`` and its figures."""

from .diagnose import diagnose
from .named_fits import fit_named_effects
from .figures import write_diagnosis
from .verdict import Diagnosis

__all__ = ["diagnose", "fit_named_effects", "write_diagnosis", "Diagnosis"]
