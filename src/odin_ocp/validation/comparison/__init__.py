"""Comparison: a run simulated with the model, its metrics, signatures and the comparison."""

from .compare import Comparison, compare_run
from .signatures import check_signatures
from .simulation import simulate_run

__all__ = ["Comparison", "compare_run", "check_signatures", "simulate_run"]
