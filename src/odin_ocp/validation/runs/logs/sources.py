"""What every log reader hands on: the stamped messages of each topic a map reads.

A reader (a bag, a dataflash log, a telemetry log, rostopic CSV files) opens the log, says
which topics or messages it holds (:class:`OpenedLog`) and reads the fields a map asks for
(:class:`SourceData`). Turning those fields into one column's samples, and refusing what no
run can be made of (an array shorter than the map's index, a NaN, a stamp that repeats or
runs backwards), is the same for every kind of log and lives here.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ....common.errors import LogFileError
from .formats import LogKind
from .maps import MappedColumn, same_topic

#: Messages (of the topics a map reads) above which reading shows progress on stderr.
PROGRESS_MESSAGES = 50_000


@dataclass
class SourceData:
    """The messages of one topic or MAVLink message type.

    Attributes
    ----------
    source : str
        Topic or message type.
    stamps : numpy.ndarray of int64, (n,)
        Time of each message on the log's clock, ns.
    fields : dict
        Field path -> the values of every message: a float array (n,) for a number, a float
        array (n, k) for an array of equal length, or a list of arrays otherwise.
    """

    source: str
    stamps: np.ndarray
    fields: dict[str, Any] = field(default_factory=dict)


@dataclass
class NumberedColumns:
    """An array field a CSV file writes as numbered columns (``field.data0``, ``field.data1`` ...).

    Attributes
    ----------
    prefix : str
        The columns' name before the number (``field.data``).
    values : numpy.ndarray, (n, k)
        Column j holds the file's column ``prefix + j`` (NaN where the file has no such column).
    present : tuple of int
        The numbers the file has: a column missing from the middle shifts no other.
    """

    prefix: str
    values: np.ndarray
    present: tuple[int, ...]

    def listing(self) -> str:
        """``field.data0..field.data2, field.data4..field.data9``: the numbered columns the file has."""
        runs, start = [], None
        for k, number in enumerate(self.present):
            if start is None:
                start = number
            if k + 1 == len(self.present) or self.present[k + 1] != number + 1:
                runs.append(f"{self.prefix}{start}" + (f"..{self.prefix}{number}" if number != start else ""))
                start = None
        return ", ".join(runs)


@dataclass
class OpenedLog:
    """An open log: what it holds, before any field is read.

    Attributes
    ----------
    path : Path
        The log (a file, or a ROS 2 bag folder); ``paths`` holds every file of a multi-file log.
    kind : LogKind
    clock : str
        What its stamps are (``bag receive time``), for the metadata.
    epoch : bool
        The stamps are Unix time (else time since the vehicle booted).
    start_ns, end_ns : int
        First and last stamp of the log, ns.
    counts : dict
        Topic or message type -> number of messages.
    parameters : dict
        The vehicle's parameters recorded in the log (ArduSub ``PARM`` / ``PARAM_VALUE``).
    notes : dict
        Metadata lines the reader adds (which MAVLink system it read).
    paths : tuple of Path
        Every file of the log (several for rostopic CSV files).
    message_fields : dict
        Message type -> its fields, where the log's own format says so (dataflash).
    """

    path: Path
    kind: LogKind
    clock: str
    epoch: bool
    start_ns: int
    end_ns: int
    counts: dict[str, int]
    parameters: dict[str, float] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    paths: tuple[Path, ...] = ()
    message_fields: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def read(self, requests: dict[str, set[str]], progress: bool = True) -> dict[str, SourceData]:
        """The fields ``requests`` names (source -> field paths) of every message of those sources
        (the log's names of them, :meth:`resolve`)."""
        raise NotImplementedError

    def resolve(self, sources: list[str]) -> dict[str, str]:
        """The log's name of each source a map names: a topic is the same with or without its
        leading ``/`` (a MAVLink message type is matched as it is).

        Raises
        ------
        LogFileError
            A source the log does not hold, naming what it holds.
        """
        names = {}
        for source in sources:
            if source in self.counts:
                names[source] = source
                continue
            found = [] if self.kind.is_mavlink else [t for t in self.counts if same_topic(t, source)]
            if not found:
                raise missing_source(self, source)
            names[source] = found[0]
        return names

    def close(self) -> None:
        """Release the file (a reader that holds one open overrides this)."""

    def source_path(self, source: str) -> Path:
        """The file that holds ``source`` (for errors: a multi-file log overrides it)."""
        return self.path

    def seconds(self, stamp_ns: int) -> float:
        """A stamp as seconds from the log's start (for messages a user can look up)."""
        return (int(stamp_ns) - self.start_ns) / 1e9


def attribute(message: Any, path: str) -> Any:
    """The value of a dotted field path of a deserialised message (``orientation.x``)."""
    value = message
    for part in path.split("."):
        value = getattr(value, part)
    return value


def column_samples(log: OpenedLog, data: SourceData, column: MappedColumn) -> tuple[np.ndarray, np.ndarray]:
    """One run column's samples from its source: ``(stamps ns, values in the run's unit)``.

    Raises
    ------
    LogFileError
        Naming the log, the source and the field: an array shorter than the map's index, a
        field that is not a number, a NaN, a stamp that repeats or runs backwards.
    """
    where = log.source_path(data.source)
    keep = np.ones(len(data.stamps), bool)
    for name, wanted in column.where:
        values = data.fields[name]
        keep &= np.asarray([v == wanted for v in values]) if isinstance(values, list) else values == wanted
    stamps = data.stamps[keep]
    raw = _field_column(log, data, column, keep)
    if column.missing is not None:
        present = raw != column.missing
        stamps, raw = stamps[present], raw[present]
    if column.changes_only and len(raw) > 1:
        fresh = np.ones(len(raw), bool)
        fresh[1:] = raw[1:] != raw[:-1]
        stamps, raw = stamps[fresh], raw[fresh]
    what = f"{column.field}[{column.index}]" if column.index is not None else column.field
    bad = np.flatnonzero(~np.isfinite(raw))
    if len(bad):
        raise LogFileError(f"{where}: {data.source}: {what} is {raw[bad[0]]} at {log.seconds(stamps[bad[0]]):.6f} s "
                           f"of the log ({len(bad)} such sample{'s' if len(bad) > 1 else ''}): not a measurement")
    check_stamps(log, data.source, stamps)
    with np.errstate(over="ignore", invalid="ignore"):  # said below, in words
        values = column.convert(raw)
    bad = np.flatnonzero(~np.isfinite(values))
    if len(bad):  # finite in the log, beyond any float in the run's unit (a damaged byte's 1e307 rad)
        raise LogFileError(f"{where}: {data.source}: {what} is {raw[bad[0]]:.6g} at {log.seconds(stamps[bad[0]]):.6f} "
                           f"s of the log, {values[bad[0]]} as {column.column} ({len(bad)} such "
                           f"sample{'s' if len(bad) > 1 else ''}): not a measurement (a damaged record?)")
    return stamps, values


def _field_column(log: OpenedLog, data: SourceData, column: MappedColumn, keep: np.ndarray) -> np.ndarray:
    """The raw numbers of ``column``'s field (and index) in the messages ``keep`` selects."""
    path = log.source_path(data.source)
    values = data.fields[column.field]
    if not keep.any():
        return np.zeros(0)
    if isinstance(values, NumberedColumns):
        if column.index is None:
            raise LogFileError(f"{path}: {data.source}: field {column.field} is an array ({values.listing()}): "
                               "give the map an index")
        if column.index not in values.present:
            raise LogFileError(f"{path}: {data.source}: column {values.prefix}{column.index} missing (the map reads "
                               f"{column.field}[{column.index}]; the file has {values.listing()})")
        return values.values[keep, column.index].astype(float)
    if isinstance(values, list):
        values = [v for v, k in zip(values, keep) if k]
        stamps = data.stamps[keep]
        if column.index is None:
            try:
                return np.asarray(values, float).reshape(len(values))
            except (TypeError, ValueError):
                raise LogFileError(f"{path}: {data.source}: field {column.field} is not a number "
                                   f"(an array? give its index in the map)") from None
        lengths = np.fromiter((np.size(v) for v in values), int, len(values))
        short = np.flatnonzero(lengths <= column.index)
        if len(short):
            i = int(short[0])
            raise LogFileError(f"{path}: {data.source}: {column.field} holds {lengths[i]} value"
                               f"{'s' if lengths[i] != 1 else ''} at {log.seconds(stamps[i]):.6f} s of the log, "
                               f"shorter than the map's index {column.index}")
        return np.fromiter((np.ravel(v)[column.index] for v in values), float, len(values))
    values = np.asarray(values)[keep]
    if values.ndim == 1:
        if column.index is not None:
            raise LogFileError(f"{path}: {data.source}: field {column.field} is a number, not an array "
                               f"(the map reads index {column.index})")
        return values.astype(float)
    if column.index is None:
        raise LogFileError(f"{path}: {data.source}: field {column.field} is an array of {values.shape[1]}: "
                           "give the map an index")
    if values.shape[1] <= column.index:
        raise LogFileError(f"{path}: {data.source}: {column.field} holds {values.shape[1]} value"
                           f"{'s' if values.shape[1] != 1 else ''} at {log.seconds(data.stamps[keep][0]):.6f} s "
                           f"of the log, shorter than the map's index {column.index}")
    return values[:, column.index].astype(float)


def check_stamps(log: OpenedLog, source: str, stamps: np.ndarray) -> None:
    """Refuse stamps of one source that run backwards or repeat.

    Raises
    ------
    LogFileError
        Naming the log, the source and the time.
    """
    path = log.source_path(source)
    steps = np.diff(stamps)
    backwards = np.flatnonzero(steps < 0)
    if len(backwards):
        i = int(backwards[0]) + 1
        raise LogFileError(f"{path}: {source}: time runs backwards at message {i + 1}, "
                           f"{log.seconds(stamps[i]):.6f} s of the log after {log.seconds(stamps[i - 1]):.6f} s "
                           "(a reboot, or a clock reset?)")
    repeated = np.flatnonzero(steps == 0)
    if len(repeated):
        i = int(repeated[0]) + 1
        raise LogFileError(f"{path}: {source}: messages {i} and {i + 1} share the stamp "
                           f"{log.seconds(stamps[i]):.6f} s of the log ({len(repeated)} duplicated stamp"
                           f"{'s' if len(repeated) > 1 else ''})")


def missing_source(log: OpenedLog, source: str) -> LogFileError:
    """The error for a topic or message the map names and the log does not hold."""
    what = "message" if log.kind.is_mavlink else "topic"
    held = sorted(log.counts, key=lambda s: (-log.counts[s], s))
    listed = ", ".join(f"{s} ({log.counts[s]})" for s in held[:12]) + (", ..." if len(held) > 12 else "")
    return LogFileError(f"{log.path}: no {what} {source} in the log; it holds {listed or 'no messages'}")


@contextlib.contextmanager
def quiet(heard: list[str] | None = None) -> Iterator[None]:
    """Keep a log library's own prints (pymavlink's "bad header at ...", some from its C
    indexer straight to the process's stderr) off the terminal: the import reports faults
    itself, in one line. ``heard``, when given, receives the lines the library printed."""
    import os
    import sys
    import tempfile

    saved = []
    try:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # no such descriptor (an embedding without a terminal)
                continue
        with tempfile.TemporaryFile() as sink:
            for fd, _ in saved:
                os.dup2(sink.fileno(), fd)
            said = io.StringIO()
            try:
                with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
                    yield
            finally:
                if heard is not None:
                    sink.seek(0)
                    heard.extend(sink.read().decode(errors="replace").splitlines() + said.getvalue().splitlines())
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


def progress_bar(total: int, path: Path, unit: str, enabled: bool, threshold: int | None = None):
    """A tqdm bar on stderr for a large log: ``total`` at least ``threshold`` (default
    :data:`PROGRESS_MESSAGES`); None for a small one or when disabled. The bar writes to a
    copy of the stderr descriptor, so that :func:`quiet` silences the library, not the bar."""
    if not enabled or total < (PROGRESS_MESSAGES if threshold is None else threshold):
        return None
    import os
    import sys

    from tqdm import tqdm

    try:
        stream = os.fdopen(os.dup(sys.stderr.fileno()), "w")
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        stream = None

    class Bar(tqdm):
        def close(self) -> None:
            super().close()
            if stream is not None:
                stream.close()

    return Bar(total=total, desc=f"reading {path.name}", unit=unit, unit_scale=True, file=stream or sys.stderr,
               leave=False, disable=None, mininterval=0.5)
