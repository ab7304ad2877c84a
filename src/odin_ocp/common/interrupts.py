"""Ctrl-C that is not lost inside a solver.

Ipopt's CasADi interface catches the KeyboardInterrupt that Ctrl-C raises in one of its
callbacks, prints a warning and carries on: the solve finishes and the command would
write its results and exit 0 as if nothing had happened. While a command runs, the
SIGINT handler here also remembers the interrupt, and :func:`raise_if_interrupted`
raises it again at the next safe point (a progress message, a forked child's result,
before results are moved into place), so that Ctrl-C ends the command with
"interrupted", exit 130 and nothing written. Forked children inherit the handler.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

_pending = False


def _remember_and_raise(signum, frame):
    global _pending
    _pending = True
    raise KeyboardInterrupt


@contextlib.contextmanager
def interrupts_remembered() -> Iterator[None]:
    """Install the remembering SIGINT handler for the block (main thread only), then restore."""
    global _pending
    _pending = False
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, _remember_and_raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _pending = False


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came while a solver swallowed it."""
    if _pending:
        raise KeyboardInterrupt


def interrupted() -> bool:
    """Whether Ctrl-C came during the current command."""
    return _pending


__all__ = ["interrupts_remembered", "raise_if_interrupted", "interrupted"]
