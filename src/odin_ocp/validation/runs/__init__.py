"""Runs: the run file and its checks, the sensors, synthetic runs and their feedback loops."""

from .checks import check_run
from .run_file import Run, read_run, write_run
from .synthetic import synthesize

__all__ = ["Run", "read_run", "write_run", "check_run", "synthesize"]
