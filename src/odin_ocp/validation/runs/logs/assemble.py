"""From each column's own samples to the rows of a run file (docs/spec.md section 5).

The rows are the union of every column's sample times within the window. A command (an
input column: ``pwm_i``, ``thrust_i``, ``volt_i``, the wrench) fills every row with the
value of its latest message, as the vehicle held it; a measurement fills only the rows of
its own samples and leaves the others blank, so that nothing is resampled. Rows before the
first command are dropped (with no command there is nothing to simulate from): every row has
a command. ``t`` counts from the start of the window, or from the first command when that
comes later. Without ``--end`` the run ends at the last command message: a command is held
until the next one, and after the last there is none, so what the thrusters did then is not
in the log (on the 2016 BlueROV bags the vehicle behaves as if they went neutral there, while
the log runs on for seconds).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ....common.errors import LogFileError
from ....common.fileio import write_text
from .maps import column_order, input_family

#: Fewest rows a run needs (as ``read_run`` asks).
MIN_ROWS = 3


@dataclass(frozen=True)
class ImportedChannel:
    """One column of an imported run, for the listing and the metadata.

    Attributes
    ----------
    column : str
    samples : int
        Messages that gave this column a value within the run (for a command, its messages).
    rate : float
        Mean sample rate, Hz (NaN with fewer than two samples).
    source : str
        Where it came from, in words (``/rovio/thrusters data[0]``).
    held : bool
        A command, held between its messages.
    """

    column: str
    samples: int
    rate: float
    source: str
    held: bool


@dataclass
class ImportedRun:
    """A run made from a log: rows, columns and the metadata that says where they came from.

    Attributes
    ----------
    name : str
    metadata : dict
        ``# key: value`` lines (after ``# name:``), in order.
    time : numpy.ndarray
        ``t`` of each row, s.
    columns : dict
        Column -> values per row (NaN: a blank cell), in the run file's order.
    channels : list of ImportedChannel
    map_name : str
        The map's file name, or ``builtin-ardusub``.
    """

    name: str
    metadata: dict[str, str]
    time: np.ndarray
    columns: dict[str, np.ndarray]
    channels: list[ImportedChannel] = field(default_factory=list)
    map_name: str = ""

    def text(self) -> str:
        """The run file: metadata lines, the header, one row per sample, blank cells for no sample."""
        buffer = io.StringIO()
        buffer.write(f"# name: {_one_line(self.name)}\n")
        for key, value in self.metadata.items():
            buffer.write(f"# {_one_line(key)}: {_one_line(value)}\n")
        buffer.write(",".join(["t", *self.columns]) + "\n")
        cells = [_time_cells(self.time)] + [_value_cells(v) for v in self.columns.values()]
        buffer.writelines(",".join(row) + "\n" for row in zip(*cells))
        return buffer.getvalue()

    def write(self, path: str | Path) -> Path:
        """Write the run file atomically."""
        return write_text(path, self.text())


def summary_lines(imported: ImportedRun) -> list[str]:
    """What ``odin-ocp import`` prints of an imported run: its log, one line per channel, the notes."""
    metadata = imported.metadata
    lines = [f"{metadata['source_log']} ({metadata['source_format']}), map {imported.map_name}: "
             f"{len(imported.time)} rows over {imported.time[-1]:.3f} s"]
    width = max(len(c.column) for c in imported.channels)
    for channel in imported.channels:
        rate = f"{channel.rate:8.2f} Hz" if channel.rate == channel.rate else "       - Hz"
        role = "command, held" if channel.held else "measured"
        lines.append(f"  {channel.column:<{width}}  {channel.samples:7d} samples {rate}  {role:<13}  {channel.source}")
    for key in ("dropped", "left_out", "held", "implausible", "truncated", "damaged"):
        if key in metadata:
            lines.append(f"note: {key.replace('_', ' ')}: {metadata[key]}")
    return lines


def _one_line(value) -> str:
    return " ".join(str(value).split())


def _time_cells(time: np.ndarray) -> list[str]:
    # ns resolution (the stamps'), without trailing zeros
    return [f"{t:.9f}".rstrip("0").rstrip(".") if t else "0" for t in np.round(time, 9)]


def _value_cells(values: np.ndarray) -> list[str]:
    order = np.argsort(values, kind="stable")
    ordered = values[order]
    first = np.ones(len(values), bool)
    first[1:] = ordered[1:] != ordered[:-1]
    if 4 * np.count_nonzero(first) < len(values):  # a held command: each level formatted once
        texts = np.array(["" if v != v else f"{v:.10g}" for v in ordered[first].tolist()], dtype=object)
        where = np.empty(len(values), np.int64)
        where[order] = np.cumsum(first) - 1
        return texts[where].tolist()
    return ["" if v != v else f"{v:.10g}" for v in values.tolist()]


def _sorted_unique(values: np.ndarray) -> np.ndarray:
    # not np.unique: its first call imports numpy.ma, a tenth of a second of every import
    ordered = np.sort(values)
    keep = np.ones(len(ordered), bool)
    keep[1:] = ordered[1:] != ordered[:-1]
    return ordered[keep]


@dataclass
class Window:
    """The part of the log a run covers, on the log's clock (ns).

    Attributes
    ----------
    start_ns, end_ns : int
        From ``--start`` and ``--end`` (the whole log without them).
    t0_ns : int
        ``t = 0``: the window's start or the first command, whichever is later.
    end_given : bool
        Whether ``--end`` set ``end_ns``; otherwise the window ends at the last command.
    ended_at_last_command : bool
        Whether the last command message ended the window (set by :func:`assemble`).
    dropped : int
        Sample times of measured channels in the window before the first command (rows not written).
    held_note : str
        Said when ``--end`` holds the last command beyond its message (set by :func:`assemble`).
    """

    start_ns: int
    end_ns: int
    t0_ns: int = 0
    dropped: int = 0
    end_given: bool = False
    ended_at_last_command: bool = False
    held_note: str = ""


def window_of(path: Path, log_start_ns: int, log_end_ns: int, start: float | None, end: float | None) -> Window:
    """The window ``--start`` .. ``--end`` (s from the log's start) on the log's clock.

    Raises
    ------
    LogFileError
        A window that ends before it starts or lies beyond the log.
    """
    length = (log_end_ns - log_start_ns) / 1e9
    if length <= 0:
        raise LogFileError(f"{path}: the log spans no time (its messages share one stamp): no run to make")
    begin = 0.0 if start is None else float(start)
    finish = length if end is None else float(end)
    if begin >= length:
        raise LogFileError(f"{path}: --start {begin:g} s is at or beyond the log's end ({length:.3f} s)")
    if finish <= begin:
        raise LogFileError(f"{path}: --end {finish:g} s is not after --start {begin:g} s")
    return Window(start_ns=log_start_ns + int(round(begin * 1e9)),
                  end_ns=min(log_end_ns, log_start_ns + int(round(finish * 1e9))), end_given=end is not None)


def assemble(path: Path, samples: dict[str, tuple[np.ndarray, np.ndarray]], sources: dict[str, str],
             describe: dict[str, str], window: Window, seconds) -> tuple[np.ndarray, dict[str, np.ndarray],
                                                                         list[ImportedChannel], list[str]]:
    """The rows of a run from each column's samples.

    Parameters
    ----------
    path : Path
        The log, for errors.
    samples : dict
        Column -> ``(stamps ns, values)``, stamps strictly increasing.
    sources : dict
        Column -> its topic or message (for errors).
    describe : dict
        Column -> its source in words (for the listing).
    window : Window
        Filled in: ``t0_ns`` and ``dropped``.
    seconds : callable
        Stamp (ns) -> s from the log's start, for messages.

    Returns
    -------
    rows_ns, columns, channels, left_out
        Row stamps; column -> values per row (NaN blank); the listing; measured columns without a
        sample in the window.

    Raises
    ------
    LogFileError
        No command sample in the window, no measured sample, too few rows.
    """
    inputs = [c for c in samples if input_family(c)]
    measured = [c for c in samples if not input_family(c)]
    first_command = 0
    for column in inputs:
        stamps = samples[column][0]
        if not len(stamps) or stamps[0] > window.end_ns:
            after = f" (the first is at {seconds(stamps[0]):.3f} s of the log)" if len(stamps) else ""
            raise LogFileError(f"{path}: {sources[column]}: no command samples in the window "
                               f"{seconds(window.start_ns):.3f}-{seconds(window.end_ns):.3f} s{after}")
        first_command = max(first_command, int(stamps[0]))
    window.t0_ns = max(window.start_ns, first_command)
    lasts = {c: int(samples[c][0][samples[c][0] <= window.end_ns][-1]) for c in inputs}
    last_command = min(lasts.values())
    if not window.end_given:
        if last_command <= window.t0_ns:
            # One message (or none after the one held into the window) would hold for the whole run.
            column = min(lasts, key=lasts.get)
            raise LogFileError(f"{path}: {sources[column]}: no command message after the one at "
                               f"{seconds(last_command):.3f} s of the log within the window: a command holds "
                               "until the next, and after the last one the log does not say what the thrusters did "
                               "(give --end S to hold it to S)")
        if last_command < window.end_ns:
            window.end_ns, window.ended_at_last_command = last_command, True
    elif last_command < window.end_ns:
        column = min(lasts, key=lasts.get)
        window.held_note = (f"the last command of {sources[column]} (at {seconds(last_command):.3f} s of the log) is "
                            f"held for the last {(window.end_ns - max(last_command, window.t0_ns)) / 1e9:.3f} s, to "
                            "--end: the log has no later command")
    early = [samples[c][0][(samples[c][0] >= window.start_ns) & (samples[c][0] < window.t0_ns)] for c in measured]
    window.dropped = len(_sorted_unique(np.concatenate(early))) if early else 0
    inside = {c: (samples[c][0] >= window.t0_ns) & (samples[c][0] <= window.end_ns) for c in samples}
    left_out = [c for c in measured if not inside[c].any()]
    measured = [c for c in measured if c not in left_out]
    if not measured:
        raise LogFileError(f"{path}: no measured sample between the first command "
                           f"({seconds(window.t0_ns):.3f} s of the log) and the window's end "
                           f"({seconds(window.end_ns):.3f} s)")
    rows = _sorted_unique(np.concatenate([samples[c][0][inside[c]] for c in measured + inputs]))
    if len(rows) < MIN_ROWS:
        raise LogFileError(f"{path}: the window holds {len(rows)} sample time{'s' if len(rows) != 1 else ''}; "
                           f"a run needs at least {MIN_ROWS}")
    columns: dict[str, np.ndarray] = {}
    channels: list[ImportedChannel] = []
    for column in sorted(measured + inputs, key=column_order):
        stamps, values = samples[column]
        if column in measured:
            filled = np.full(len(rows), np.nan)
            filled[np.searchsorted(rows, stamps[inside[column]])] = values[inside[column]]
            count = int(np.count_nonzero(inside[column]))
            span = stamps[inside[column]]
        else:
            filled = values[np.searchsorted(stamps, rows, side="right") - 1]
            span = stamps[inside[column]]
            count = len(span)
        columns[column] = filled
        rate = (len(span) - 1) / ((span[-1] - span[0]) / 1e9) if len(span) > 1 and span[-1] > span[0] else np.nan
        channels.append(ImportedChannel(column, count, float(rate), describe[column], column in inputs))
    return rows, columns, channels, left_out
