"""ArduSub dataflash logs (``.BIN``), read with ``pymavlink``'s DFReader.

Every record carries ``TimeUS``, the autopilot's clock (µs since boot): that is the clock of
the run. pymavlink indexes the file once and unpacks only the message types asked for. A
log whose last record is cut off (the card pulled, the power lost mid-write) is refused as
truncated unless the import is told to take what is complete.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ....common.errors import LogFileError
from .formats import LogKind, log_library
from .sources import OpenedLog, SourceData, missing_source, progress_bar, quiet

#: Size above which indexing a dataflash log shows progress on stderr.
PROGRESS_BYTES = 20 << 20


#: Records written when something happens or at log close (parameters, text), not samples: their
#: TimeUS (a PARM record minutes after the last sample) does not bound the log.
_NOT_SAMPLES = {"FMT", "FMTU", "UNIT", "MULT", "PARM", "MSG", "MODE", "EV", "ARM", "ERR", "VER", "FILE"}


class DataflashLog(OpenedLog):
    """An open dataflash log (see :class:`OpenedLog`)."""

    def __init__(self, path: Path, kind: LogKind, allow_truncated: bool = False, progress: bool = True) -> None:
        DFReader = log_library("pymavlink.DFReader", path, kind)
        # pymavlink indexes the whole file first: on a large log that is the long part.
        bar = progress_bar(100, path, "%", progress and path.stat().st_size >= PROGRESS_BYTES, threshold=0)
        step = (lambda percent: bar.update(percent - bar.n)) if bar is not None else None
        heard: list[str] = []
        try:
            with quiet(heard):
                self._reader = DFReader.DFReader_binary(str(path), zero_time_base=False, progress_callback=step)
        except Exception as exc:
            message = " ".join(str(exc).split()) or type(exc).__name__
            raise LogFileError(f"{path}: cannot read the dataflash log, truncated or damaged ({message})") from None
        finally:
            if bar is not None:
                bar.close()
        reader = self._reader
        counts = {reader.id_to_name[i]: reader.counts[i] for i in reader.id_to_name if reader.counts[i]}
        notes: dict[str, str] = {}
        skipped = [line for line in heard if line.startswith("bad header")]
        if skipped:
            where = [line.rsplit(" at ", 1)[-1] for line in (skipped[0], skipped[-1])]
            notes["damaged"] = (f"{len(skipped)} byte{'s' if len(skipped) > 1 else ''} without a record header "
                                f"(bytes {where[0]}..{where[1]}) skipped: the records there are unreadable and "
                                "left out")
        cut = _cut_record(reader) or _cut_header(reader)
        if cut is not None:
            name, offset, have, length = cut
            if not allow_truncated:
                raise LogFileError(f"{path}: truncated: the last record ({name} at byte {offset}) stops after "
                                   f"{have} of its {length} bytes (--allow-truncated imports the complete ones)")
            if name in reader.name_to_id:  # a record the reader indexed (not a header cut short)
                counts[name] -= 1
                reader.offsets[reader.name_to_id[name]].pop()
                reader.counts[reader.name_to_id[name]] -= 1
            notes["truncated"] = f"the last record ({name} at byte {offset}) was cut off and is left out"
        tail = _unread_tail(reader) if cut is None else None
        if tail is not None:
            end, size = tail
            if not allow_truncated:
                raise LogFileError(f"{path}: damaged: the records stop at byte {end} of {size}: the last "
                                   f"{size - end} bytes hold no record the reader can read (--allow-truncated "
                                   "imports the ones before)")
            notes["truncated"] = f"the records stop at byte {end} of {size}: the last {size - end} bytes are left out"
        timed = [n for n in counts if "TimeUS" in reader.formats[reader.name_to_id[n]].columns
                 and n not in _NOT_SAMPLES]
        if not timed:
            raise LogFileError(f"{path}: the dataflash log holds no timed records (no message with TimeUS)")
        start, end = _first_and_last_time(reader, timed)
        parameters = self._parameters() if "PARM" in counts else {}
        super().__init__(path=path, kind=kind, clock="autopilot clock (TimeUS, since boot)", epoch=False,
                         start_ns=start, end_ns=end, counts=counts, parameters=parameters, notes=notes,
                         paths=(path,), message_fields={n: tuple(reader.formats[reader.name_to_id[n]].columns)
                                                        for n in counts})

    def _parameters(self) -> dict[str, float]:
        values: dict[str, float] = {}
        with quiet():
            self._reader.rewind()
            while (message := self._reader.recv_match(type="PARM")) is not None:
                values[message.Name] = float(message.Value)
        return values

    def read(self, requests: dict[str, set[str]], progress: bool = True) -> dict[str, SourceData]:
        for name in requests:
            if name not in self.counts:
                raise missing_source(self, name)
            columns = self._reader.formats[self._reader.name_to_id[name]].columns
            if "TimeUS" not in columns:
                raise LogFileError(f"{self.path}: {name}: its records carry no TimeUS, so they cannot be placed "
                                   "in time")
            for field_name in requests[name]:
                if field_name not in columns:
                    raise LogFileError(f"{self.path}: {name}: no field {field_name} (it has {', '.join(columns)})")
        stamps = {name: [] for name in requests}
        values = {name: {f: [] for f in fields} for name, fields in requests.items()}
        bar = progress_bar(sum(self.counts[n] for n in requests), self.path, " msgs", progress)
        try:
            with quiet():
                self._reader.rewind()
                wanted = list(requests)
                while (message := self._reader.recv_match(type=wanted)) is not None:
                    name = message.get_type()
                    stamps[name].append(message.TimeUS)
                    for field_name, column in values[name].items():
                        column.append(getattr(message, field_name))
                    if bar is not None:
                        bar.update()
        finally:
            if bar is not None:
                bar.close()
        return {name: SourceData(name, self._stamps(name, stamps[name]),
                                 {f: np.asarray(v, float) if all(isinstance(x, (int, float)) for x in v) else v
                                  for f, v in values[name].items()})
                for name in requests}

    def _stamps(self, name: str, times_us: list[int]) -> np.ndarray:
        """TimeUS as ns; a time no clock since boot reaches (beyond 100 years: a damaged record) is refused."""
        bad = next((k for k, t in enumerate(times_us) if not 0 <= t < _MAX_TIME_US), None)
        if bad is not None:
            raise LogFileError(f"{self.path}: {name}: record {bad + 1} has TimeUS {times_us[bad]}, no time since "
                               "boot (a damaged record?)")
        return np.asarray(times_us, np.int64) * 1000


#: 100 years in µs: a TimeUS beyond it is no autopilot's time since boot.
_MAX_TIME_US = 100 * 365 * 86400 * 10 ** 6


def _cut_record(reader) -> tuple[str, int, int, int] | None:
    """``(type, byte offset, bytes present, record length)`` of a last record the file cuts off."""
    last_offset, last_type = -1, None
    for type_id, offsets in enumerate(reader.offsets):
        if offsets and offsets[-1] > last_offset:
            last_offset, last_type = offsets[-1], type_id
    if last_type is None or last_type not in reader.formats:
        return None
    length = reader.formats[last_type].len
    if last_offset + length <= reader.data_len:
        return None
    return reader.formats[last_type].name, last_offset, reader.data_len - last_offset, length


def _cut_header(reader) -> tuple[str, int, int, int] | None:
    """Like :func:`_cut_record`, for a file that ends inside the 3-byte header of a record
    (``0xA3``, ``0xA3 0x95``): no padding begins with the header's first byte."""
    ends = [offsets[-1] + reader.formats[t].len for t, offsets in enumerate(reader.offsets)
            if offsets and t in reader.formats]
    end = max(ends, default=0)
    tail = bytes(reader.data_map[end:reader.data_len]) if end else b""
    if 0 < len(tail) < 3 and tail == b"\xa3\x95"[:len(tail)]:
        return "header", end, len(tail), 3
    return None


#: Bytes a complete log may hold after its last record (block logging pads to 256-byte pages;
#: pymavlink's own rule for a trailing gap it does not report).
_TRAILING_SLACK = 528


def _unread_tail(reader) -> tuple[int, int] | None:
    """``(end of the last record read, file size)`` when the reader stopped well before the end
    (an unknown record type in a damaged stretch ends its index there)."""
    ends = [offsets[-1] + reader.formats[t].len for t, offsets in enumerate(reader.offsets)
            if offsets and t in reader.formats]
    if not ends or max(ends) >= reader.data_len - _TRAILING_SLACK:
        return None
    return max(ends), reader.data_len


def _first_and_last_time(reader, timed: list[str]) -> tuple[int, int]:
    """The earliest and latest TimeUS (as ns) over the first and last record of each timed type."""
    import struct

    first, last = [], []
    for name in timed:
        fmt = reader.formats[reader.name_to_id[name]]
        offsets = reader.offsets[fmt.type]
        position = fmt.columns.index("TimeUS")
        for offset, bucket in ((offsets[0], first), (offsets[-1], last)):
            body = reader.data_map[offset + 3:offset + fmt.len]
            bucket.append(struct.unpack(fmt.msg_struct, body)[position])
    return int(min(first)) * 1000, int(max(last)) * 1000
