"""MAVLink telemetry logs (``.tlog``), as QGroundControl and MAVProxy write them.

A tlog is a stream of MAVLink 1 and 2 frames, each after the 8-byte big-endian Unix time
(µs) at which the ground station received it. The frames are walked here (a frame's length
is in its header), which makes a cut-off last frame or a damaged stretch exact to the byte;
only the frames of the message types a map reads are decoded, by pymavlink.

Clock: receive times repeat (a ground station stamps a burst of frames with one time) and
carry the link's jitter, so the run uses the vehicle's own clock, ``time_boot_ms`` (and the
µs of ``SERVO_OUTPUT_RAW.time_usec``), where a message carries it. A message without one
(``SYS_STATUS``, ``VFR_HUD``) gets its receive time moved onto the vehicle's clock by the
smallest receive delay seen (receive time minus vehicle time over every timed frame).
Only frames from the autopilot (the system and component whose heartbeat names an
autopilot) are read, so a camera or a second vehicle on the link does not mix in.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ....common.errors import LogFileError
from .formats import LogKind, log_library
from .sources import OpenedLog, SourceData, missing_source, progress_bar

#: Size above which walking a tlog's frames shows progress on stderr.
PROGRESS_BYTES = 50 << 20

_V1, _V2 = 0xFE, 0xFD
#: MAV_AUTOPILOT_INVALID: a heartbeat from something that is not a flight controller (a GCS).
_NOT_AN_AUTOPILOT = 8


class TelemetryLog(OpenedLog):
    """An open telemetry log (see :class:`OpenedLog`)."""

    def __init__(self, path: Path, kind: LogKind, allow_truncated: bool = False, progress: bool = True) -> None:
        dialect = log_library("pymavlink.dialects.v20.ardupilotmega", path, kind)
        self._dialect = dialect
        self._data = path.read_bytes()
        notes: dict[str, str] = {}
        frames, cut = _walk(self._data, path, progress)
        if cut is not None:
            if not allow_truncated:
                of = f" of its {cut[2]}" if cut[2] else ""
                raise LogFileError(f"{path}: truncated: the last frame (at byte {cut[0]}) stops after {cut[1]}{of} "
                                   "bytes (--allow-truncated imports the complete ones)")
            notes["truncated"] = f"the last frame (at byte {cut[0]}) was cut off and is left out"
        if not len(frames["offset"]):
            raise LogFileError(f"{path}: the telemetry log holds no complete MAVLink frame")
        self._frames = frames
        names = {mid: cls.msgname for mid, cls in dialect.mavlink_map.items()}
        self._ids = {name: mid for mid, name in names.items()}
        self._source = self._autopilot()
        mine = self._mine()
        ids, counted = np.unique(frames["msgid"][mine], return_counts=True)
        counts = {names.get(int(i), f"#{int(i)}"): int(c) for i, c in zip(ids, counted)}
        if self._source is not None:
            notes["mavlink_source"] = (f"system {self._source[0]}, component {self._source[1]} "
                                       "(the autopilot's heartbeat)")
        receive = frames["receive_ns"]
        timed, vehicle = self._vehicle_times(mine)
        if not len(timed):
            self._offset_ns = None
            clock, epoch, start, end = "telemetry receive time (Unix time)", True, receive[0], receive[-1]
        else:
            self._offset_ns = int(np.min(receive[timed] - vehicle))
            clock, epoch = ("vehicle clock (time_boot_ms, since boot); messages without it at their receive "
                            "time less the smallest receive delay"), False
            start = min(vehicle.min(), receive[0] - self._offset_ns)
            end = max(vehicle.max(), receive[-1] - self._offset_ns)
        super().__init__(path=path, kind=kind, clock=clock, epoch=epoch, start_ns=int(start), end_ns=int(end),
                         counts=counts, notes=notes, paths=(path,))
        self.parameters = self._parameters()

    def _mine(self) -> np.ndarray:
        frames = self._frames
        if self._source is None:
            return np.ones(len(frames["offset"]), bool)
        return (frames["system"] == self._source[0]) & (frames["component"] == self._source[1])

    def _decode(self, index: int):
        start = int(self._frames["offset"][index])
        frame = self._data[start:start + int(self._frames["length"][index])]
        mav = self._dialect.MAVLink(None)
        try:
            return mav.decode(bytearray(frame))
        except Exception as exc:
            message = " ".join(str(exc).split()) or type(exc).__name__
            raise LogFileError(f"{self.path}: damaged MAVLink frame at byte {start} ({message})") from None

    def _autopilot(self) -> tuple[int, int] | None:
        heartbeat = self._dialect.MAVLINK_MSG_ID_HEARTBEAT
        for index in np.flatnonzero(self._frames["msgid"] == heartbeat):
            message = self._decode(int(index))
            if message.autopilot != _NOT_AN_AUTOPILOT:
                return int(self._frames["system"][index]), int(self._frames["component"][index])
        return None

    def _parameters(self) -> dict[str, float]:
        chosen = np.flatnonzero(self._mine() & (self._frames["msgid"] == self._dialect.MAVLINK_MSG_ID_PARAM_VALUE))
        values = {}
        for index in chosen:
            message = self._decode(int(index))
            values[message.param_id] = float(message.param_value)
        return values

    def _vehicle_times(self, mine: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(frame indices, vehicle time ns)`` of the frames whose payload starts with the vehicle's
        clock: ``time_boot_ms``, or the µs of ``SERVO_OUTPUT_RAW``, read from the bytes (no decoding)."""
        millis = [mid for mid, cls in self._dialect.mavlink_map.items()
                  if cls.ordered_fieldnames and cls.ordered_fieldnames[0] == "time_boot_ms"]
        indices, times = [], []
        for ids, scale in ((millis, 1_000_000), ([self._ids["SERVO_OUTPUT_RAW"]], 1000)):
            timed = np.flatnonzero(mine & np.isin(self._frames["msgid"], ids))
            starts, sizes = self._frames["payload"][timed], self._frames["payload_length"][timed]
            # MAVLink 2 drops a payload's trailing zero bytes: a short payload's missing bytes are zeros.
            ticks = np.array([int.from_bytes(self._data[p:p + min(n, 4)].ljust(4, b"\0"), "little")
                              for p, n in zip(starts, sizes)], np.int64)
            if scale == 1000 and len(ticks):
                ticks = ticks + np.concatenate([[0], np.cumsum(np.diff(ticks) < -(2 ** 31))]) * 2 ** 32
            indices.append(timed)
            times.append(ticks * scale)
        return np.concatenate(indices), np.concatenate(times)

    def read(self, requests: dict[str, set[str]], progress: bool = True) -> dict[str, SourceData]:
        for name in requests:
            if name not in self.counts:
                raise missing_source(self, name)
        mine = self._mine()
        result = {}
        bar = progress_bar(sum(self.counts[n] for n in requests), self.path, " msgs", progress)
        try:
            for name, fields in requests.items():
                chosen = np.flatnonzero(mine & (self._frames["msgid"] == self._ids[name]))
                messages = [self._decode(int(i)) for i in chosen]
                if bar is not None:
                    bar.update(len(chosen))
                for field_name in fields:
                    if messages and not hasattr(messages[0], field_name):
                        raise LogFileError(f"{self.path}: {name}: no field {field_name} (it has "
                                           f"{', '.join(messages[0].fieldnames)})")
                stamps = self._stamps(name, messages, self._frames["receive_ns"][chosen])
                values = {f: [getattr(m, f) for m in messages] for f in fields}
                result[name] = SourceData(name, stamps, {f: _numbers(v) for f, v in values.items()})
        finally:
            if bar is not None:
                bar.close()
        return result

    def _stamps(self, name: str, messages: list, receive_ns: np.ndarray) -> np.ndarray:
        """Each message's time on the run's clock (see the module's notes), ns."""
        if self._offset_ns is None:
            return receive_ns.astype(np.int64)
        if messages and hasattr(messages[0], "time_boot_ms"):
            return np.array([m.time_boot_ms for m in messages], np.int64) * 1_000_000
        if name == "SERVO_OUTPUT_RAW":
            # A 32-bit µs counter: it wraps after 71.6 min of running.
            micros = np.array([m.time_usec for m in messages], np.int64)
            wraps = np.concatenate([[0], np.cumsum(np.diff(micros) < -(2 ** 31))])
            return (micros + wraps * 2 ** 32) * 1000
        return (receive_ns - self._offset_ns).astype(np.int64)


def _numbers(values: list):
    if values and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.asarray(values, float)
    return values


def _walk(data: bytes, path: Path, progress: bool) -> tuple[dict[str, np.ndarray], tuple | None]:
    """Every frame's position, length, id, sender and receive time; and ``(offset, present, length)``
    of a last frame the file cuts off (else None).

    Raises
    ------
    LogFileError
        Where the bytes are not a frame after its 8-byte stamp (a damaged log).
    """
    size = len(data)
    offsets, lengths, ids, systems, components, stamps, payloads = [], [], [], [], [], [], []
    payload_lengths = []
    position = 0
    cut = None
    bar = progress_bar(size, path, "B", progress, threshold=PROGRESS_BYTES)
    shown = 0
    while position < size:
        if size - position < 8 + 3:
            cut = (position, size - position, None)
            break
        magic = data[position + 8]
        if magic == _V2:
            payload_length, incompat = data[position + 9], data[position + 10]
            length = 12 + payload_length + (13 if incompat & 1 else 0)
            header = 10
        elif magic == _V1:
            length = 8 + data[position + 9]
            header = 6
        else:
            raise LogFileError(f"{path}: damaged telemetry log: no MAVLink frame starts at byte {position + 8} "
                               f"(byte 0x{magic:02x})")
        if position + 8 + length > size:
            cut = (position, size - position, 8 + length)
            break
        frame = position + 8
        if magic == _V2:
            systems.append(data[frame + 5])
            components.append(data[frame + 6])
            ids.append(data[frame + 7] | data[frame + 8] << 8 | data[frame + 9] << 16)
        else:
            systems.append(data[frame + 3])
            components.append(data[frame + 4])
            ids.append(data[frame + 5])
        stamps.append(int.from_bytes(data[position:position + 8], "big"))
        offsets.append(frame)
        lengths.append(length)
        payloads.append(frame + header)
        payload_lengths.append(data[frame + 1])
        position = frame + length
        if bar is not None and position - shown > 1 << 20:
            bar.update(position - shown)
            shown = position
    if bar is not None:
        bar.close()
    frames = {"offset": np.asarray(offsets, np.int64), "length": np.asarray(lengths, np.int64),
              "msgid": np.asarray(ids, np.int64), "system": np.asarray(systems, np.int64),
              "component": np.asarray(components, np.int64), "payload": np.asarray(payloads, np.int64),
              "payload_length": np.asarray(payload_lengths, np.int64),
              "receive_ns": np.asarray(stamps, np.int64) * 1000}
    return frames, cut
