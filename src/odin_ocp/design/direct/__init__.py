"""The direct transcription: parameterisation, initial guess, the NLP and its solution."""

from .solution import DirectResult
from .transcription import DirectTranscription

__all__ = ["DirectTranscription", "DirectResult"]
