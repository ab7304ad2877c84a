"""One odin-ocp command at a time per output directory (``--out DIR``).

Two commands writing into one directory at once would both say "wrote" while one
result overwrote the other. A command therefore holds an exclusive ``fcntl.flock`` on a
lock file beside its output directory, ``.<DIR name>.odin-ocp.lock`` in DIR's parent,
from before its checks until its files are in place; a second command waits
:data:`LOCK_WAIT` seconds for it, then refuses in one line. Beside, not inside: DIR
may not exist yet, and a new DIR is made by renaming the finished staging directory.
When the parent cannot be written (``--out .`` in a read-only parent), DIR exists
(else the command is refused anyway) and the lock file is ``DIR/.odin-ocp.lock``.

The holder removes the lock file as it finishes, and a waiting command that then
finds its locked file gone takes the new one, so that no two commands ever hold
different files for one directory. The lock file is never counted as a user's file
(:func:`is_lock_file`); one left by a killed command holds no lock and is harmless.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from pathlib import Path
from typing import Iterator

from .errors import OutputError

#: Seconds a command waits for another one writing the same directory before refusing.
LOCK_WAIT = 3.0
#: How often (s) a waiting command tries the lock again.
_RETRY = 0.05
#: The end of every lock file's name.
LOCK_SUFFIX = ".odin-ocp.lock"

#: (thread, lock file) this process holds -> [descriptor, depth]: a command that locked its
#: ``--out`` early takes the same lock again when it writes, without waiting on itself
#: (another thread's lock is another holder: flock locks exclude each other by descriptor).
_HELD: dict[tuple, list] = {}


def is_lock_file(name: str) -> bool:
    """Whether a directory entry's name is an odin-ocp lock file."""
    return name.endswith(LOCK_SUFFIX)


def lock_path(directory: str | os.PathLike) -> Path:
    """The lock file of the output directory ``directory`` (see the module docstring)."""
    final = Path(os.path.abspath(directory))
    parent = final.parent
    if final == parent:  # the root: nothing beside it
        return final / LOCK_SUFFIX
    beside = parent / f".{final.name}{LOCK_SUFFIX}"
    nearest = next((p for p in [parent, *parent.parents] if p.exists()), Path("/"))
    if nearest.is_dir() and not os.access(nearest, os.W_OK | os.X_OK) and final.is_dir():
        return final / LOCK_SUFFIX
    return beside


@contextlib.contextmanager
def output_lock(directory: str | os.PathLike, wait: float | None = None) -> Iterator[None]:
    """Hold the lock of the output directory ``directory`` for the block.

    Parameters
    ----------
    directory : path-like
        The output directory (it need not exist).
    wait : float, optional
        Seconds to wait for another holder (default :data:`LOCK_WAIT`).

    Raises
    ------
    OutputError
        ``"<DIR>: another odin-ocp command is writing it ..."`` after ``wait`` seconds.
        When the lock file cannot be made at all (a parent that is a file or read-only),
        the block runs unlocked: the output checks then refuse the directory with their
        own reason.
    """
    path = lock_path(directory)
    key = (threading.get_ident(), str(path))
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield
        finally:
            _HELD[key][1] -= 1
        return
    made = _missing_parents(path)
    descriptor = _acquire(path, directory, LOCK_WAIT if wait is None else wait)
    if descriptor is None:
        _remove_empty(made)
        yield
        return
    _HELD[key] = [descriptor, 1]
    try:
        yield
    finally:
        del _HELD[key]
        # Unlink before unlocking: a waiter that then locks the old file sees it gone.
        with contextlib.suppress(OSError):
            path.unlink()
        os.close(descriptor)
        _remove_empty(made)


def _remove_empty(made: list[Path]) -> None:
    """Remove the directories made for the lock file alone (a failed command leaves nothing)."""
    for parent in made:
        with contextlib.suppress(OSError):
            parent.rmdir()


def _missing_parents(path: Path) -> list[Path]:
    """The directories above ``path`` that do not exist yet, innermost first."""
    missing = []
    for parent in path.parents:
        if parent.exists():
            break
        missing.append(parent)
    return missing


def _acquire(path: Path, directory, wait: float) -> int | None:
    """An open descriptor holding the lock on ``path``, None if no lock file can be made."""
    import fcntl

    deadline = time.monotonic() + wait
    while True:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            return None
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(descriptor)
            if time.monotonic() >= deadline:
                raise OutputError(f"{directory}: another odin-ocp command is writing it (waited {wait:g} s); "
                                  f"let it finish or give another --out") from None
            time.sleep(_RETRY)
            continue
        try:
            current = os.stat(path).st_ino
        except OSError:
            current = None
        if current == os.fstat(descriptor).st_ino:
            return descriptor
        os.close(descriptor)  # its holder removed it as it finished: lock the new one


__all__ = ["LOCK_WAIT", "LOCK_SUFFIX", "is_lock_file", "lock_path", "output_lock"]
