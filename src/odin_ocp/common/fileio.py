"""Atomic file output: results are written to a temporary path and renamed.

A command that fails half-way never leaves a half-written result behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterator

import numpy as np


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
        os.replace(tmp_path, final)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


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


@contextlib.contextmanager
def staged_directory(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a fresh temporary directory that replaces ``path`` when the block succeeds.

    Files of an earlier result in ``path`` are replaced only if the new result is
    complete; if the block raises, ``path`` is left as it was.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent))
    try:
        yield staging
        if final.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=final.parent))
            os.replace(final, old / "previous")
            os.replace(staging, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, final)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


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
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise error(f"{path}: not valid YAML{where}") from None
    except RecursionError:
        raise error(f"{path}: not valid YAML (nested too deeply)") from None
