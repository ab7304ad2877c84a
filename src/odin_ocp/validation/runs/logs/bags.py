"""ROS 1 and ROS 2 bags, read with ``rosbags`` (no ROS install).

Every message is stamped with the bag's receive time (the time the recorder got it): the
2016 BlueROV's topics carry no header stamps, and one clock for every topic is what makes
their samples comparable. Only the topics a map reads are deserialised. A ROS 1 bag brings
its message definitions; a ROS 2 bag without them is read with the standard definitions
(std_msgs, sensor_msgs, geometry_msgs ...) of rosbags' type store.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ....common.errors import LogFileError
from .formats import LogKind, log_library
from .sources import OpenedLog, SourceData, attribute, missing_source, progress_bar


class BagLog(OpenedLog):
    """An open ROS 1 or ROS 2 bag (see :class:`OpenedLog`)."""

    def __init__(self, path: Path, kind: LogKind) -> None:
        highlevel = log_library("rosbags.highlevel", path, kind)
        self._reader = highlevel.AnyReader([path])
        try:
            try:
                self._reader.open()
            except highlevel.AnyReaderError as exc:
                if "no type definitions" not in str(exc):
                    raise
                # Building a type store costs half a second: only for a bag that lacks its own definitions.
                typesys = log_library("rosbags.typesys", path, kind)
                if not hasattr(typesys, "get_typestore"):
                    raise LogFileError(f"{path}: the {kind.label} holds no message definitions, and the installed "
                                       "rosbags has no type stores to read it with: pip install -U rosbags") from None
                store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
                self._reader = highlevel.AnyReader([path], default_typestore=store)
                self._reader.open()
        except LogFileError:
            raise
        except Exception as exc:  # rosbags raises its own error types, and struct/OS errors
            message = " ".join(str(exc).split()) or type(exc).__name__
            raise LogFileError(f"{path}: cannot read the {kind.label}, truncated or damaged ({message})") from None
        counts: dict[str, int] = {}
        for connection in self._reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        if not counts or not sum(counts.values()):
            self.close()
            raise LogFileError(f"{path}: the {kind.label} holds no messages")
        super().__init__(path=path, kind=kind, clock="bag receive time (Unix time)", epoch=True,
                         start_ns=int(self._reader.start_time), end_ns=int(self._reader.end_time),
                         counts=counts, paths=(path,))

    def close(self) -> None:
        try:
            self._reader.close()
        except Exception:  # closing a reader whose open failed half-way
            pass

    def read(self, requests: dict[str, set[str]], progress: bool = True) -> dict[str, SourceData]:
        for topic in requests:
            if topic not in self.counts:
                raise missing_source(self, topic)
        connections = [c for c in self._reader.connections if c.topic in requests]
        stamps: dict[str, list[int]] = {topic: [] for topic in requests}
        values: dict[str, dict[str, list]] = {topic: {f: [] for f in fields} for topic, fields in requests.items()}
        bar = progress_bar(sum(self.counts[t] for t in requests), self.path, " msgs", progress)
        deserialize = self._reader.deserialize
        fast = {} if self.kind.key != "ros1" else \
            {c.id: decoder for c in connections if (decoder := ros1_data_decoder(c.msgtype, requests[c.topic]))}
        topic = "?"
        try:
            for connection, stamp, raw in self._reader.messages(connections=connections):
                topic = connection.topic
                stamps[topic].append(stamp)
                decoder = fast.get(connection.id)
                if decoder is not None:
                    values[topic]["data"].append(decoder(raw))
                else:
                    message = deserialize(raw, connection.msgtype)
                    for name, column in values[topic].items():
                        column.append(attribute(message, name))
                if bar is not None:
                    bar.update()
        except AttributeError as exc:
            raise LogFileError(f"{self.path}: {topic}: its messages have no field {exc.name!r} "
                               f"(check the map's field)") from None
        except Exception as exc:
            message = " ".join(str(exc).split()) or type(exc).__name__
            raise LogFileError(f"{self.path}: {topic}: cannot read its messages, truncated or damaged "
                               f"({message})") from None
        finally:
            if bar is not None:
                bar.close()
        return {topic: SourceData(topic, np.asarray(stamps[topic], np.int64),
                                  {name: _stacked(column) for name, column in values[topic].items()})
                for topic in requests}


def _stacked(values: list):
    """Numbers as a float array, equal-length arrays as a 2-D float array, anything else as it is."""
    if not values:
        return np.zeros(0)
    first = values[0]
    if isinstance(first, np.ndarray) and first.ndim == 1:
        if all(isinstance(v, np.ndarray) and v.shape == first.shape for v in values):
            return np.vstack(values).astype(float) if first.dtype.kind in "biuf" else values
        return values
    if isinstance(first, (int, float, np.number)) and not isinstance(first, bool):
        return np.asarray(values, float)
    return values


#: Numbers of the std_msgs types that hold only ``data``, as numpy dtypes (ROS 1 is little-endian).
_STD_NUMBERS = {"Float32": "<f4", "Float64": "<f8", "Int8": "<i1", "Int16": "<i2", "Int32": "<i4", "Int64": "<i8",
                "UInt8": "<u1", "UInt16": "<u2", "UInt32": "<u4", "UInt64": "<u8"}


def ros1_data_decoder(msgtype: str, fields: set[str]):
    """A decoder of the raw ROS 1 bytes of a std_msgs number or ``*MultiArray``, when only its ``data``
    is read: numpy reads the bytes where rosbags' deserialiser would build a message object per
    message (a third of the time of a bag's import). None for every other type."""
    if fields != {"data"} or not msgtype.startswith("std_msgs/msg/"):
        return None
    name = msgtype.rsplit("/", 1)[1]
    if name in _STD_NUMBERS:
        dtype = np.dtype(_STD_NUMBERS[name])
        return lambda raw: float(np.frombuffer(raw, dtype, count=1)[0])
    if name.endswith("MultiArray") and name[:-len("MultiArray")] in _STD_NUMBERS:
        dtype = np.dtype(_STD_NUMBERS[name[:-len("MultiArray")]])
        return lambda raw: np.frombuffer(raw, dtype, count=_uint32(raw, _data_offset(raw)),
                                         offset=_data_offset(raw) + 4)
    return None


def _uint32(raw, offset: int) -> int:
    return int.from_bytes(raw[offset:offset + 4], "little")


def _data_offset(raw) -> int:
    """Where a ROS 1 MultiArray's data length is: after the layout's dims (label, size, stride each)
    and its data_offset."""
    position = 4
    for _ in range(_uint32(raw, 0)):
        position += 4 + _uint32(raw, position) + 8
    return position + 4
