"""Work in forked processes: one call run beside the caller, and a worker warmed up early.

``odin-ocp solve`` spends its time in two independent local solves and in drawing
figures with a library that takes half a second to import. On a machine with more
than one core, :class:`ForkedCall` runs the second solve beside the first, and
:class:`WarmWorker` imports matplotlib while the solver runs, then draws.

Both fork (POSIX only), so that the child starts with the caller's compiled CasADi
functions and data instead of pickling them: only the result travels back, pickled,
through a pipe. Forking a process that runs threads is unsafe, so the library never
forks on its own: a caller asks for it (``parallel=True``), and :func:`can_fork`
says whether it may. Without fork, both classes run their work in the caller, with
the same results.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import sys
import threading
from typing import Any, Callable, Sequence

from .interrupts import raise_if_interrupted


def can_fork() -> bool:
    """Whether forking is available and worth it: POSIX, more than one usable core, one thread."""
    if not hasattr(os, "fork") or threading.active_count() > 1:
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return cores > 1


def _send(fd: int, payload: Any) -> None:
    data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(struct.pack("<Q", len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _receive(fd: int):
    """The next payload from ``fd``, or raise EOFError when the writer closed without one."""
    header = _read_exactly(fd, 8)
    return pickle.loads(_read_exactly(fd, struct.unpack("<Q", header)[0]))


def _read_exactly(fd: int, size: int) -> bytes:
    chunks, left = [], size
    while left:
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _outcome(fn: Callable, *args, **kwargs):
    """``("ok", value)`` or ``("error", exception)``, picklable either way."""
    try:
        return "ok", fn(*args, **kwargs)
    except BaseException as exc:  # noqa: BLE001 - every failure goes back to the caller
        try:
            pickle.dumps(exc)
            return "error", exc
        except Exception:  # noqa: BLE001
            return "error", RuntimeError(f"{type(exc).__name__}: {exc}")


def _stop(pid: int) -> None:
    """End a child whose result is no longer wanted, and reap it."""
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    try:
        _wait(pid)
    except ChildProcessError:
        pass


def _unwrap(outcome):
    status, value = outcome
    if status == "error":
        raise value
    return value


#: A child's exit status when Ctrl-C stopped it outside its work (the shell's 128 + SIGINT).
_INTERRUPTED = 130


def _child_exit(code: int = 0) -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001
            pass
    os._exit(code)


def _run_child(body: Callable[[], Any], ended: tuple = ()) -> None:
    """Run ``body`` in a child just forked, then exit it: 0, or :data:`_INTERRUPTED` on Ctrl-C;
    the exceptions of ``ended`` (a pipe the caller closed) end it quietly too. It never
    returns into the caller's code."""
    code = 0
    try:
        _release_interrupts()
        body()
    except ended:
        pass
    except KeyboardInterrupt:
        code = _INTERRUPTED
    finally:
        _child_exit(code)


#: Children forked here and not yet reaped (see :func:`stop_children`).
_children: set[int] = set()


def _fork() -> int:
    # Buffered output written before the fork would otherwise be written twice.
    sys.stdout.flush()
    sys.stderr.flush()
    # Ctrl-C is held while the child is made and recorded: an interrupt between the two
    # would leave a child nobody knows of, solving on and printing into the shell after
    # the command has said "interrupted". (A child does not inherit pending signals.)
    # The child keeps it held until it is inside its own try (see _release_interrupts): a
    # Ctrl-C just after the fork would otherwise unwind the child into the caller's code.
    _hold_interrupts()
    pid = -1
    try:
        pid = os.fork()
        if pid:
            _children.add(pid)
        else:
            _children.clear()
    finally:
        if pid != 0:
            _release_interrupts()
    return pid


def _hold_interrupts() -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


def _release_interrupts() -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _wait(pid: int) -> int:
    """``os.waitpid(pid, 0)``'s status; the child is forgotten."""
    try:
        return os.waitpid(pid, 0)[1]
    finally:
        _children.discard(pid)


def stop_children() -> None:
    """End every child forked here that has not been reaped (a command being interrupted)."""
    for pid in sorted(_children):
        _stop(pid)


def _reap(pid: int, what: str, received: bool) -> None:
    status = _wait(pid)
    if not received:
        if (os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGINT) or (
                os.WIFEXITED(status) and os.WEXITSTATUS(status) == _INTERRUPTED):
            raise KeyboardInterrupt  # Ctrl-C reached the child too: the user stopped the work
        if os.WIFSIGNALED(status):
            cause = f"killed by signal {os.WTERMSIG(status)}"
        else:
            cause = f"exit status {os.waitstatus_to_exitcode(status)}"
        raise RuntimeError(f"the {what} process ended without a result ({cause})")


class ForkedCall:
    """``fn()`` in a forked child, started at once; :meth:`result` waits for its value.

    Parameters
    ----------
    fn : callable
        Called without arguments in the child; its return value must pickle.
    parallel : bool
        Fork (when :func:`can_fork`); otherwise ``fn`` runs here, when :meth:`result` is called.
    what : str
        Names the work in the error raised when the child dies.
    """

    def __init__(self, fn: Callable[[], Any], parallel: bool = True, what: str = "background"):
        self._what, self._pid, self._fn = what, None, None
        if not (parallel and can_fork()):
            self._fn = fn
            return
        read, write = os.pipe()
        pid = _fork()
        if pid == 0:
            _run_child(lambda: (os.close(read), _send(write, _outcome(fn))))
        os.close(write)
        self._pid, self._read = pid, read

    def result(self):
        """The child's return value (or its exception, raised here)."""
        if self._pid is None:
            if self._fn is not None:
                self._outcome, self._fn = _outcome(self._fn), None
            return _unwrap(self._outcome)
        pid, self._pid = self._pid, None
        received = False
        try:
            self._outcome = _receive(self._read)
            received = True
        except EOFError:
            pass
        except BaseException:
            # Interrupted while waiting (Ctrl-C): stop the child and let the interrupt
            # through, rather than report that the child ended without a result.
            os.close(self._read)
            _stop(pid)
            raise
        os.close(self._read)
        _reap(pid, self._what, received)
        raise_if_interrupted()  # the child's solver may have swallowed the same Ctrl-C
        return _unwrap(self._outcome)

    def cancel(self) -> None:
        """Stop the child (when the caller no longer wants its result)."""
        self._fn = None
        if self._pid is not None:
            pid, self._pid = self._pid, None
            os.close(self._read)
            _stop(pid)
            self._outcome = ("error", RuntimeError(f"the {self._what} process was cancelled"))


def shared_map(fn: Callable[[Any], Any], items: Sequence[Any], parallel: bool = True,
               what: str = "background", announce: Callable[[Any], None] | None = None) -> list:
    """``[fn(item) for item in items]``, this process and one forked child taking the next item in turn.

    The items' indices wait in a pipe written before the fork; each process reads the next
    one when it is free (a pipe read of four bytes is atomic), so a slow item does not hold
    the other process idle. One fork for the whole list: the child starts with the caller's
    state, so ``fn`` must not depend on what the other items do to it; its results travel
    back pickled. Without fork (:func:`can_fork`, or ``parallel`` False) the items run here,
    in order.

    Parameters
    ----------
    announce : callable, optional
        Called with each item as its work starts here, and for the child's items when their
        results arrive (a progress bar's step).
    """
    items = list(items)
    announce = announce or (lambda item: None)
    if not (parallel and len(items) > 1 and can_fork()):
        out = []
        for item in items:
            announce(item)
            out.append(fn(item))
        return out
    read, write = os.pipe()
    # Every index is written before the fork and the write end closed: an empty pipe reads as its end.
    os.write(write, b"".join(struct.pack("<I", k) for k in range(len(items))))
    os.close(write)

    def taken():
        while token := os.read(read, 4):
            yield struct.unpack("<I", token)[0]

    beside = ForkedCall(lambda: {k: fn(items[k]) for k in taken()}, parallel=True, what=what)
    here = {}
    try:
        for k in taken():
            announce(items[k])
            here[k] = fn(items[k])
        there = beside.result()
    except BaseException:
        beside.cancel()
        raise
    finally:
        os.close(read)
    for k in sorted(there):
        announce(items[k])
    return [here[k] if k in here else there[k] for k in range(len(items))]


def _fork_talking(child: Callable[[int, int], None]) -> tuple[int, int, int]:
    """Fork a child that runs ``child(requests, answers)`` (two pipe ends) and exits.

    The child ends quietly when a pipe closes (the caller closed it or went away), with
    :data:`_INTERRUPTED` on Ctrl-C. Returns the child's pid and the caller's ends: the
    one to write requests to and the one to read answers from.
    """
    requests_read, requests_write = os.pipe()
    answers_read, answers_write = os.pipe()
    pid = _fork()
    if pid == 0:
        _run_child(lambda: (os.close(requests_write), os.close(answers_read), child(requests_read, answers_write)),
                   ended=(EOFError, BrokenPipeError))
    os.close(requests_read)
    os.close(answers_write)
    return pid, requests_write, answers_read


class WarmWorker:
    """A forked process that runs ``warm()`` at once, then one call sent to it later.

    Parameters
    ----------
    warm : callable
        Run in the child straight away (an import that takes a while).
    parallel : bool
        Fork (when :func:`can_fork`); otherwise ``warm`` and the call run here, when called.
    what : str
        Names the work in the error raised when the child dies.
    """

    def __init__(self, warm: Callable[[], Any], parallel: bool = True, what: str = "background"):
        self._warm, self._what, self._pid = warm, what, None
        if not (parallel and can_fork()):
            return

        def child(jobs: int, results: int) -> None:
            warmed = _outcome(warm)
            fn, args, kwargs = _receive(jobs)
            _send(results, _outcome(fn, *args, **kwargs) if warmed[0] == "ok" else warmed)

        self._pid, self._jobs, self._results = _fork_talking(child)

    @property
    def forked(self) -> bool:
        """Whether the work runs in a child process (and may fork further there)."""
        return self._pid is not None

    def call(self, fn: Callable, *args, **kwargs):
        """``fn(*args, **kwargs)`` in the warmed process (``fn`` and its arguments must pickle)."""
        if self._pid is None:
            self._warm()
            return fn(*args, **kwargs)
        pid, self._pid = self._pid, None
        received = False
        try:
            try:
                _send(self._jobs, (fn, args, kwargs))
            finally:
                os.close(self._jobs)
            outcome = _receive(self._results)
            received = True
        except (EOFError, BrokenPipeError):
            outcome = None
        except BaseException:  # interrupted while waiting: see ForkedCall.result
            os.close(self._results)
            _stop(pid)
            raise
        os.close(self._results)
        _reap(pid, self._what, received)
        raise_if_interrupted()
        return _unwrap(outcome)

    def close(self) -> None:
        """Let the child go without a call."""
        if self._pid is not None:
            pid, self._pid = self._pid, None
            os.close(self._jobs)
            os.close(self._results)
            _wait(pid)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ForkedServer:
    """A forked process that answers ``serve(request)`` for one request after another, until closed.

    The child is a copy of the caller at the fork: what ``serve`` reads (runs prepared for a
    fit, compiled functions) is there without pickling, and only requests and answers travel.
    Without fork (:func:`can_fork`) there is no child: :attr:`forked` is False.

    Parameters
    ----------
    serve : callable
        Called in the child with each request; its answers must pickle.
    what : str
        Names the work in the error raised when the child dies.
    """

    def __init__(self, serve: Callable[[Any], Any], what: str = "background"):
        self._what, self._pid = what, None
        if not can_fork():
            return

        def child(requests: int, answers: int) -> None:
            while True:
                _send(answers, _outcome(serve, _receive(requests)))

        self._pid, self._requests, self._answers = _fork_talking(child)

    @property
    def forked(self) -> bool:
        """Whether a child answers (False without fork, or once closed)."""
        return self._pid is not None

    def send(self, request) -> None:
        """Hand the child its next request (:meth:`receive` waits for the answer)."""
        try:
            _send(self._requests, request)
        except BrokenPipeError:
            self._died()

    def receive(self):
        """The answer to the request sent last (or its exception, raised here)."""
        try:
            outcome = _receive(self._answers)
        except EOFError:
            self._died()
        except BaseException:  # interrupted while waiting: see ForkedCall.result
            self.close()
            raise
        return _unwrap(outcome)

    def _died(self):
        pid, self._pid = self._pid, None
        os.close(self._requests)
        os.close(self._answers)
        _reap(pid, self._what, False)
        raise RuntimeError(f"the {self._what} process ended without a result")

    def close(self) -> None:
        """End the child (it may be in the middle of a request no one waits for)."""
        if self._pid is not None:
            pid, self._pid = self._pid, None
            os.close(self._requests)
            os.close(self._answers)
            _stop(pid)


__all__ = ["ForkedCall", "ForkedServer", "WarmWorker", "can_fork", "shared_map", "stop_children"]
