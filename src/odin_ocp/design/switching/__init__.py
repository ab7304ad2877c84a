"""The switching-time schedule: its structure, the arc NLP and the schedule from a direct optimum."""

from .schedule import SwitchingResult, switching_schedule
from .structure import Structure

__all__ = ["switching_schedule", "SwitchingResult", "Structure"]
