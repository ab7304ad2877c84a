"""Atomic file output: results are written to a temporary path and renamed.

A command that fails half-way never leaves a half-written result behind.
"""

from __future__ import annotations

import contextlib
import contextvars
import fnmatch
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import OutputError
from .locks import is_lock_file, output_lock


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary file path beside ``path``; rename it to ``path`` on success.

    Parameters
    ----------
    path : path-like
        Final location of the file.

    Yields
    ------
    pathlib.Path
        Where to write. It is removed if the block raises.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file 0600 so that nobody reads it half-written; the result
        # gets the mode any other tool would give it (0666 less the umask).
        os.chmod(tmp_path, _mode_allowed_by_umask(0o666))
        os.replace(tmp_path, final)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _mode_allowed_by_umask(mode: int) -> int:
    """``mode`` less the process's umask: what ``open`` or ``mkdir`` would have given."""
    umask = os.umask(0o022)  # reading the umask means setting it: set it straight back
    os.umask(umask)
    return mode & ~umask


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically (NaN and infinities as null)."""
    return write_text(path, json.dumps(plain_data(data, json_safe=True), indent=2) + "\n")


def plain_data(value: Any, json_safe: bool = False) -> Any:
    """``value`` with numpy scalars and arrays, tuples and paths turned into plain Python.

    Parameters
    ----------
    value : object
        Nested mappings, sequences, numpy values, paths.
    json_safe : bool
        Also turn NaN and infinities into None (JSON has no NaN): e.g. the fit % of a
        channel that never moves and is matched exactly.
    """
    if isinstance(value, Mapping):
        return {str(k): plain_data(v, json_safe) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_data(v, json_safe) for v in value]
    if isinstance(value, np.ndarray):
        return plain_data(value.tolist(), json_safe)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, os.PathLike):
        return str(value)
    if json_safe and isinstance(value, float) and not math.isfinite(value):
        return None
    return value


#: Suffixes that name a file, refused as an output directory (``--out run.csv``).
_FILE_SUFFIXES = {".csv", ".json", ".yaml", ".yml", ".png", ".txt", ".pdf"}
#: Prefix of the staging directory a command writes into before its result is complete.
_STAGING_PREFIX = ".odin-staging-"


def _matches(relative: str, patterns: Sequence[str]) -> bool:
    return any(fnmatch.fnmatchcase(relative, pattern) for pattern in patterns)


def _under(relative: str, patterns: Sequence[str]) -> bool:
    """Whether some pattern names a file inside the directory ``relative``."""
    return any(pattern.startswith(relative + "/") for pattern in patterns)


def _foreign(directory: Path, patterns: Sequence[str], prefix: str = "") -> str | None:
    """The first entry of ``directory`` that no pattern names (a user's file), or None."""
    for entry in sorted(directory.iterdir()):
        relative = prefix + entry.name
        if not prefix and entry.name.startswith(_STAGING_PREFIX):
            continue  # left by a command that was killed: ours
        if is_lock_file(entry.name):
            continue  # another output directory's lock (common.locks): ours
        if entry.is_dir() and not entry.is_symlink():
            if not _under(relative, patterns):
                return relative + "/"
            inner = _foreign(entry, patterns, relative + "/")
            if inner is not None:
                return inner
        elif not _matches(relative, patterns):
            return relative
    return None


def _nearest_existing(path: Path) -> Path:
    for candidate in [path, *path.absolute().parents]:
        if candidate.exists():
            return candidate
    return Path("/")  # pragma: no cover - the root exists


def check_output_directory(path: str | os.PathLike, writes: Sequence[str],
                           keeps: Sequence[str] = ()) -> None:
    """Refuse an output directory that would lose a user's file, before any work is done.

    ``path`` may be new (its nearest existing parent must be a writable directory) or
    an existing writable directory holding nothing but files this command writes
    (``writes``, replaced) and files other commands write there (``keeps``, left alone).

    Parameters
    ----------
    path : path-like
        The output directory (``--out``).
    writes, keeps : sequence of str
        Relative paths, ``fnmatch`` patterns allowed (``trajectories_*.png``,
        ``compare/compare.json``).

    Raises
    ------
    OutputError
        One line naming the path and the reason; nothing has been changed.
    """
    final = Path(path)
    if final.exists() or final.is_symlink():
        if not final.is_dir():
            raise OutputError(f"{final}: exists and is not a directory (--out names a directory)")
        foreign = _foreign(final, list(writes) + list(keeps))
        if foreign is not None:
            raise OutputError(f"{final}: holds '{foreign}', which this command does not write; "
                              "give a new or empty directory (nothing was changed)")
        if not os.access(final, os.W_OK | os.X_OK):
            raise OutputError(f"{final}: directory is not writable")
        return
    if final.suffix.lower() in _FILE_SUFFIXES:
        raise OutputError(f"{final}: --out names a directory, not a file (e.g. {final.with_suffix('')})")
    check_writable_below(final)


def check_writable_below(path: str | os.PathLike) -> None:
    """Refuse a ``path`` that cannot be made: its nearest existing parent is a file or read-only.

    Raises
    ------
    OutputError
        ``"<path>: cannot create it, <parent> is not writable"``.
    """
    final = Path(path)
    ancestor = final if final.is_dir() else _nearest_existing(final.parent)
    if not ancestor.is_dir():
        raise OutputError(f"{final}: cannot create it, {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"{final}: cannot create it, {ancestor} is not writable")


@contextlib.contextmanager
def staged_directory(path: str | os.PathLike, writes: Sequence[str],
                     keeps: Sequence[str] = ()) -> Iterator[Path]:
    """Yield a staging directory whose files land in ``path`` when the block succeeds.

    The directory is checked first (:func:`check_output_directory`). If the block
    raises, ``path`` is left exactly as it was and the staging directory removed. On
    success a new ``path`` is the staging directory renamed; into an existing one each
    file written is moved over its earlier version, files this command wrote before
    and did not write now are removed, and every other file is left alone. ``path``
    itself is never renamed or removed (``--out .`` works). The directory's lock
    (:func:`odin_ocp.common.locks.output_lock`) is held throughout: a second command
    writing the same directory at once is refused.

    Parameters
    ----------
    path : path-like
        The output directory.
    writes : sequence of str
        What the command may write there (patterns allowed); the block writes nothing else.
    keeps : sequence of str
        Other commands' files that may share the directory (left alone).
    """
    final = Path(path)
    check_output_directory(final, writes, keeps)  # before the lock makes a missing parent
    with output_lock(final):
        with _staged(final, writes, keeps) as staging:
            yield staging


@contextlib.contextmanager
def _staged(final: Path, writes: Sequence[str], keeps: Sequence[str]) -> Iterator[Path]:
    """:func:`staged_directory` once its directory's lock is held."""
    check_output_directory(final, writes, keeps)
    fresh = not final.exists()
    where = _nearest_existing(final.parent) if fresh else final
    try:
        staging = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=where))
    except OSError as exc:
        raise OutputError(f"{final}: cannot write in {where} ({exc.strerror or exc})") from None
    held = False
    try:
        yield staging
        written = sorted(p.relative_to(staging).as_posix() for p in staging.rglob("*") if p.is_file())
        unnamed = [name for name in written if not _matches(name, writes)]
        if unnamed:  # a programming error: every command names what it writes
            raise OutputError(f"{final}: internal error, '{unnamed[0]}' is not among the files "
                              "this command names")
        pending = _HELD.get()
        if pending is not None:  # moved into place when the whole command has succeeded
            pending.append((staging, lambda: _move_into_place(staging, final, fresh, written, writes)))
            held = True
            return
        _move_into_place(staging, final, fresh, written, writes)
    finally:
        if not held and staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def _move_into_place(staging: Path, final: Path, fresh: bool, written: list[str], writes: Sequence[str]) -> None:
    """A staged directory's files into ``final`` (:func:`staged_directory`)."""
    try:
        if fresh:
            final.parent.mkdir(parents=True, exist_ok=True)
            # mkdtemp's 0700 kept the stage private; the result is a normal directory.
            os.chmod(staging, _mode_allowed_by_umask(0o777))
            os.replace(staging, final)
            return
        _merge(staging, final, written, writes)
    except OSError as exc:
        raise OutputError(f"{final}: cannot write the results ({exc.strerror or exc})") from None
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


#: The staged directories of :func:`results_held` waiting to be moved into place (None: none held).
_HELD: contextvars.ContextVar = contextvars.ContextVar("odin_ocp_held_results", default=None)


@contextlib.contextmanager
def results_held(keep_on: tuple[type[BaseException], ...] = ()) -> Iterator[None]:
    """Hold every :func:`staged_directory` completed in the block until the block ends.

    A command prints its report after its files are staged; when that report cannot be
    written (``--json > /dev/full``) the command fails, and its files must not be left
    behind. In this block a completed staged directory is moved into place only when
    the whole block succeeds, or raises one of ``keep_on`` (a reader of stdout that went
    away early: the results are whole); on any other exception it is removed.
    """
    pending: list = []
    token = _HELD.set(pending)
    keep = False
    try:
        yield
        keep = True
    except keep_on:
        keep = True
        raise
    finally:
        _HELD.reset(token)
        failure = None
        for staging, move in pending:
            if not keep:
                shutil.rmtree(staging, ignore_errors=True)
                continue
            try:
                move()
            except OutputError as exc:
                failure = failure or exc
        if failure is not None:
            raise failure


def _merge(staging: Path, final: Path, written: list[str], writes: Sequence[str]) -> None:
    """Move the staged files into ``final``, then drop this command's stale ones."""
    for name in written:
        target = final / name
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / name, target)
    produced = set(written)
    for entry in sorted(final.rglob("*"), reverse=True):
        relative = entry.relative_to(final).as_posix()
        if relative.split("/")[0].startswith(_STAGING_PREFIX):
            continue
        if entry.is_file() and relative not in produced and _matches(relative, writes):
            entry.unlink()
        elif entry.is_dir() and not entry.is_symlink() and _under(relative, writes) and not any(entry.iterdir()):
            entry.rmdir()


def read_text(path: str | os.PathLike, error: type[Exception], what: str) -> str:
    """The text of a UTF-8 file (a byte-order mark, as Excel writes, is dropped).

    Parameters
    ----------
    path : path-like
        The file.
    error : exception class
        Raised with one line ``"<path>: ..."`` when the file cannot be read or is not text.
    what : str
        What the file is, for the message ("vehicle file", "run").
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not a text file (byte {exc.start + 1} is not UTF-8); "
                    f"expected a {what}") from None
    if "\x00" in text:
        raise error(f"{path}: not a text file (it holds NUL bytes); expected a {what}")
    return text


class DuplicateKeyError(ValueError):
    """A YAML mapping that holds the same key twice (see :class:`UniqueKeyLoader`)."""

    def __init__(self, key: Any, first_line: int, second_line: int):
        super().__init__(f"key {key!r} appears twice in one mapping (lines {first_line} and {second_line}); "
                         "keep one")
        self.key, self.first_line, self.second_line = key, first_line, second_line


def _unique_key_loader():
    """The SafeLoader subclass of :func:`parse_yaml` (built on first use: yaml is imported lazily)."""
    global _UniqueKeyLoader
    if _UniqueKeyLoader is None:
        import yaml

        class UniqueKeyLoader(yaml.SafeLoader):
            """PyYAML's safe loader, refusing a key given twice in one mapping.

            PyYAML keeps the last of two equal keys without a word, so ``mass: 13.5`` followed
            later by ``mass: 99`` silently reads 99. A merge (``<<: *base``) may still be
            overridden by the mapping's own keys: that is what merges are for.
            """

            def construct_mapping(self, node, deep=False):
                if isinstance(node, yaml.MappingNode):
                    seen: dict = {}
                    for key_node, _ in node.value:
                        if key_node.tag == "tag:yaml.org,2002:merge":
                            continue
                        key = self.construct_object(key_node, deep=True)
                        try:
                            first = seen.get(key)
                        except TypeError:
                            continue  # an unhashable key: SafeLoader refuses it itself
                        line = key_node.start_mark.line + 1
                        if first is not None:
                            raise DuplicateKeyError(key, first, line)
                        seen[key] = line
                return super().construct_mapping(node, deep)

        # YAML 1.2 (and every YAML user) reads 1e-3, 1e3 and 1.5e3 as numbers; PyYAML follows
        # YAML 1.1, where an exponent needs a dot and a sign (1.0e-3), and hands the others on
        # as strings, which a file's checks then refuse as "not a number".
        UniqueKeyLoader.add_implicit_resolver(
            "tag:yaml.org,2002:float",
            re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
            list("-+0123456789."))
        _UniqueKeyLoader = UniqueKeyLoader
    return _UniqueKeyLoader


_UniqueKeyLoader = None


def parse_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, except that a key given twice in one mapping is refused.

    Every YAML file odin_ocp reads goes through here (vehicle, problem, schedule, a
    synthetic run's truth, fitted vehicles), so none keeps the last of two equal keys.

    Raises
    ------
    DuplicateKeyError
        Naming the key and both lines (1-based).
    yaml.YAMLError
        Not valid YAML.
    """
    import yaml

    return yaml.load(text, Loader=_unique_key_loader())  # noqa: S506 - a SafeLoader subclass


def read_yaml(path: str | os.PathLike, error: type[Exception], what: str) -> Any:
    """Parse a YAML file, turning a read or syntax failure into one line of ``error``.

    Parameters
    ----------
    path : path-like
        The file.
    error : exception class
        Raised with ``"<path>: ..."`` (e.g. :class:`~odin_ocp.common.errors.VehicleFileError`).
    what : str
        What the file is, for the message ("vehicle file", "schedule").
    """
    import yaml

    text = read_text(path, error, what)
    try:
        return parse_yaml(text)
    except DuplicateKeyError as exc:
        raise error(f"{path}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise error(f"{path}: not valid YAML{where}") from None
    except RecursionError:
        raise error(f"{path}: not valid YAML (nested too deeply)") from None
