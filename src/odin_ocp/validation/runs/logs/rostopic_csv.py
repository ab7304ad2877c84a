"""CSV files written by ``rostopic echo -p TOPIC > FILE.csv``: one topic per file.

The header is ``%time,field.data0,field.data1,...``: ``%time`` is the receive time (ns, Unix
time), nested fields are dotted (``field.header.stamp``) and array elements numbered
(``field.data3``: element 3, whatever other columns are missing). A file stands for the topic
its name spells with ``_`` for ``/``, also with a run number: ``rovio_thrusters.csv`` holds
``/rovio/thrusters``, ``wrench_3.csv`` the topic ``wrench`` (docs/spec.md section 13), so a map
written for the bag reads the CSV files made from it, and one map reads every run. The files
of one import must be of one run (one number).
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from ....common.errors import LogFileError
from ....common.fileio import read_text
from .formats import ROSTOPIC_CSV
from .sources import NumberedColumns, OpenedLog, SourceData


def topic_file_stem(topic: str) -> str:
    """The file name (without ``.csv``) that holds ``topic``: ``/rovio/thrusters`` -> ``rovio_thrusters``."""
    return topic.strip("/").replace("/", "_")


class RostopicCsvLog(OpenedLog):
    """One or more ``rostopic echo -p`` files, read as one log (see :class:`OpenedLog`)."""

    def __init__(self, paths: list[Path]) -> None:
        self._tables: dict[str, tuple[Path, list[str], list[list[str]]]] = {}
        self._files: dict[str, str] = {}  # topic -> the stem of its file (set by resolve)
        counts: dict[str, int] = {}
        first, last = [], []
        for path in paths:
            header, rows = _table(path)
            stem = path.stem
            if stem in self._tables:
                if Path(path).resolve() == Path(self._tables[stem][0]).resolve():
                    raise LogFileError(f"{path}: given twice: give each file once")
                raise LogFileError(f"{path}: a second file named {path.name} (also {self._tables[stem][0]}): "
                                   "give one file per topic")
            self._tables[stem] = (path, header, rows)
            counts[stem] = len(rows)
            if rows:
                first.append(_stamp(path, rows[0][0], 2))
                last.append(_stamp(path, rows[-1][0], len(rows) + 1))
        if not first:
            raise LogFileError(f"{paths[0]}: no rows after the %time header")
        super().__init__(path=paths[0] if len(paths) == 1 else Path(", ".join(str(p) for p in paths)),
                         kind=ROSTOPIC_CSV, clock="rostopic receive time (%time, Unix time)", epoch=True,
                         start_ns=min(first), end_ns=max(last), counts=counts, paths=tuple(paths))

    def source_path(self, source: str) -> Path:
        entry = self._tables.get(self._files.get(source, topic_file_stem(source)))
        return entry[0] if entry else self.path

    def resolve(self, sources: list[str]) -> dict[str, str]:
        """Each topic's file: ``rovio_thrusters.csv`` for ``/rovio/thrusters``, or with a run number,
        ``wrench_3.csv`` for ``wrench``; every numbered file of one run.

        Raises
        ------
        LogFileError
            No file for a topic, two files for one, or files of two runs.
        """
        numbers: dict[str, str] = {}
        for topic in sources:
            stem = topic_file_stem(topic)
            if stem in self._tables:
                self._files[topic] = stem
                continue
            numbered = sorted(s for s in self._tables if re.fullmatch(rf"{re.escape(stem)}_(\d+)", s))
            if not numbered:
                given = ", ".join(p.name for p, _, _ in self._tables.values())
                raise LogFileError(f"{self.path}: no file for topic {topic} (expected {stem}.csv, or {stem}_N.csv "
                                   f"with a run number N; given {given})")
            if len(numbered) > 1:
                raise LogFileError(f"{self._tables[numbered[1]][0]}: a second file for topic {topic} (also "
                                   f"{self._tables[numbered[0]][0].name}): give the files of one run")
            self._files[topic] = numbered[0]
            numbers[numbered[0]] = numbered[0].rsplit("_", 1)[1]
        runs = sorted(set(numbers.values()), key=int)
        if len(runs) > 1:
            first, second = (next(s for s, k in numbers.items() if k == run) for run in runs[:2])
            raise LogFileError(f"{self._tables[second][0]}: run {runs[1]}, but {self._tables[first][0].name} is of "
                               f"run {runs[0]}: give the files of one run")
        return {topic: topic for topic in sources}

    def read(self, requests: dict[str, set[str]], progress: bool = True) -> dict[str, SourceData]:
        result = {}
        for topic, fields in requests.items():
            stem = self._files.get(topic) or topic_file_stem(topic)
            if stem not in self._tables:
                given = ", ".join(p.name for p, _, _ in self._tables.values())
                raise LogFileError(f"{self.path}: no file for topic {topic} (expected {stem}.csv; given {given})")
            path, header, rows = self._tables[stem]
            stamps = np.array([_stamp(path, row[0], n) for n, row in enumerate(rows, start=2)], np.int64)
            result[topic] = SourceData(topic, stamps, {f: _field(path, topic, header, rows, f) for f in fields})
        return result


def _table(path: Path) -> tuple[list[str], list[list[str]]]:
    text = read_text(path, LogFileError, "rostopic echo -p CSV file")
    try:
        rows = list(csv.reader(text.splitlines()))
    except csv.Error as exc:
        raise LogFileError(f"{path}: not a CSV file ({exc})") from None
    if not rows or not rows[0] or rows[0][0] != "%time":
        raise LogFileError(f"{path}: not a rostopic echo -p CSV file (its first cell is not %time)")
    header, body = rows[0], [r for r in rows[1:] if r]
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise LogFileError(f"{path}: the header names {twice[0]} twice (columns "
                           f"{', '.join(str(k + 1) for k, h in enumerate(header) if h == twice[0])}): "
                           "which one holds the field is not known")
    for number, row in enumerate(body, start=2):
        if len(row) != len(header):
            at_end = number == len(body) + 1
            raise LogFileError(f"{path}: {'truncated: the last line' if at_end else f'line {number}'} holds "
                               f"{len(row)} of the header's {len(header)} cells")
    if body and not text.endswith(("\n", "\r")):
        raise LogFileError(f"{path}: truncated: the last line has no line end, so its last cell "
                           f"{body[-1][-1]!r} may be cut (a file cut while it was written; end the file with a "
                           "line break if the line is complete)")
    return header, body


def _stamp(path: Path, cell: str, line: int) -> int:
    try:
        return int(cell)
    except ValueError:
        raise LogFileError(f"{path}: line {line}: %time {cell!r} is not a time in ns") from None


def _field(path: Path, topic: str, header: list[str], rows: list[list[str]], name: str):
    """A field's numbers: one column for a number (integers exactly, as int64: a stamp in ns needs
    all its digits), the numbered columns of an array by their own numbers."""
    if f"field.{name}" in header:
        k = header.index(f"field.{name}")
        cells = [row[k] for row in rows]
        try:
            return np.array(cells, dtype=np.int64) if cells else np.zeros(0)
        except (ValueError, OverflowError):
            return _numbers(path, header, cells, k)
    pattern = re.compile(rf"^field\.{re.escape(name)}(\d+)$")
    numbered = sorted((int(m.group(1)), k) for k, h in enumerate(header) if (m := pattern.match(h)))
    if not numbered:
        fields = sorted({re.sub(r"\d+$", "", h[6:]) for h in header if h.startswith("field.")})
        raise LogFileError(f"{path}: {topic}: no field {name} (it has {', '.join(fields) or 'none'})")
    values = np.full((len(rows), numbered[-1][0] + 1), np.nan)
    for number, k in numbered:
        values[:, number] = _numbers(path, header, [row[k] for row in rows], k)
    return NumberedColumns(f"field.{name}", values, tuple(number for number, _ in numbered))


def _numbers(path: Path, header: list[str], cells: list[str], k: int) -> np.ndarray:
    values = np.empty(len(cells))
    for n, cell in enumerate(cells):
        try:
            values[n] = float(cell)
        except ValueError:
            raise LogFileError(f"{path}: line {n + 2}, column {k + 1} ({header[k]}): {cell!r} is not a "
                               "number") from None
    return values
