"""CSV files written by ``rostopic echo -p TOPIC > FILE.csv``: one topic per file.

The header is ``%time,field.data0,field.data1,...``: ``%time`` is the receive time (ns, Unix
time), nested fields are dotted (``field.header.stamp``) and array elements numbered
(``field.data3``). A file stands for the topic its name spells with ``_`` for ``/``:
``rovio_thrusters.csv`` holds ``/rovio/thrusters``, so a map written for the bag reads the
CSV files made from it.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from ....common.errors import LogFileError
from ....common.fileio import read_text
from .formats import ROSTOPIC_CSV
from .sources import OpenedLog, SourceData


def topic_file_stem(topic: str) -> str:
    """The file name (without ``.csv``) that holds ``topic``: ``/rovio/thrusters`` -> ``rovio_thrusters``."""
    return topic.strip("/").replace("/", "_")


class RostopicCsvLog(OpenedLog):
    """One or more ``rostopic echo -p`` files, read as one log (see :class:`OpenedLog`)."""

    def __init__(self, paths: list[Path]) -> None:
        self._tables: dict[str, tuple[Path, list[str], list[list[str]]]] = {}
        counts: dict[str, int] = {}
        first, last = [], []
        for path in paths:
            header, rows = _table(path)
            stem = path.stem
            if stem in self._tables:
                raise LogFileError(f"{path}: a second file for topic /{stem.replace('_', '/')} "
                                   f"(also {self._tables[stem][0]})")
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
        entry = self._tables.get(topic_file_stem(source))
        return entry[0] if entry else self.path

    def read(self, requests: dict[str, set[str]], progress: bool = True) -> dict[str, SourceData]:
        result = {}
        for topic, fields in requests.items():
            stem = topic_file_stem(topic)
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
    for number, row in enumerate(body, start=2):
        if len(row) != len(header):
            at_end = number == len(body) + 1
            raise LogFileError(f"{path}: {'truncated: the last line' if at_end else f'line {number}'} holds "
                               f"{len(row)} of the header's {len(header)} cells")
    return header, body


def _stamp(path: Path, cell: str, line: int) -> int:
    try:
        return int(cell)
    except ValueError:
        raise LogFileError(f"{path}: line {line}: %time {cell!r} is not a time in ns") from None


def _field(path: Path, topic: str, header: list[str], rows: list[list[str]], name: str):
    """A field's numbers: one column for a number, the numbered columns of an array as (n, k)."""
    if f"field.{name}" in header:
        columns = [header.index(f"field.{name}")]
        scalar = True
    else:
        pattern = re.compile(rf"^field\.{re.escape(name)}(\d+)$")
        numbered = sorted((int(m.group(1)), k) for k, h in enumerate(header) if (m := pattern.match(h)))
        if not numbered:
            fields = sorted({re.sub(r"\d+$", "", h[6:]) for h in header if h.startswith("field.")})
            raise LogFileError(f"{path}: {topic}: no field {name} (it has {', '.join(fields) or 'none'})")
        columns = [k for _, k in numbered]
        scalar = False
    values = np.empty((len(rows), len(columns)))
    for n, row in enumerate(rows):
        for j, k in enumerate(columns):
            try:
                values[n, j] = float(row[k])
            except ValueError:
                raise LogFileError(f"{path}: line {n + 2}, column {k + 1} ({header[k]}): {row[k]!r} is not a "
                                   "number") from None
    return values[:, 0] if scalar else values
