"""Which time a topic's messages get: their receive time, their own stamp, or a fixed-rate grid.

A log stamps each message with the time the recorder received it. That is the right clock
when the messages arrive as they are made (the 2016 BlueROV bags); it is not when they wait
in a queue. Two cures, chosen per topic by the map (``topics:``, docs/import.md):

- **the message's own stamp** (``time: header.stamp``): the time the publisher gave it,
  on the same computer's clock (a stamp that is not, or was never set, is refused);
- **re-timing onto the source's rate** (``rate: 50``): a fixed-rate source (a controller's
  50 Hz timer) sends message k at ``a + k T``. A message cannot arrive before it was sent,
  and the earliest arrivals are the ones that waited least, so the grid is the regular one
  that runs along the lower envelope of the receive times: its period is fitted to the
  earliest arrival of each second of messages (Theil-Sen, robust to seconds in which every
  message waited), and it is moved down until no message arrives before its tick. The
  transport's smallest delay stays in (the log cannot tell it), and a message the recorder
  dropped would move every later one by one period: the grid assumes none is lost, and the
  metadata says how late the messages arrived after their ticks.
"""

from __future__ import annotations

import numpy as np

from ....common.errors import LogFileError
from .maps import TopicTime
from .sources import OpenedLog, SourceData

#: How far the rate fitted to the receive times may lie from the map's (a larger gap means
#: dropped or extra messages, or another rate than the map says).
RATE_TOLERANCE = 0.01
#: A stamp this far (median) from the receive times is on another clock (sim time, another computer).
CLOCK_GAP_S = 10.0


def stamped_times(log: OpenedLog, data: SourceData, topic_time: TopicTime) -> tuple[np.ndarray, str]:
    """The messages' own stamps (ns on the log's clock) and the metadata line that says so.

    Raises
    ------
    LogFileError
        A field that is not a time, stamps that were never set (0), or stamps on another clock.
    """
    where = f"{log.source_path(data.source)}: {data.source}"
    stamps = _as_ns(where, topic_time.stamp, data.fields[topic_time.stamp])
    if not len(stamps):
        return stamps, f"its messages' {topic_time.stamp}"
    unset = np.flatnonzero(stamps <= 0)
    if len(unset):
        raise LogFileError(f"{where}: {topic_time.stamp} is 0 in {len(unset)} of {len(stamps)} messages (the "
                           "publisher never set it): give the topic its receive time")
    lag = (data.stamps - stamps) / 1e9
    median = float(np.median(lag))
    if abs(median) > CLOCK_GAP_S:
        raise LogFileError(f"{where}: {topic_time.stamp} lies {abs(median):.1f} s {'before' if median > 0 else 'after'}"
                           " the receive times (median): not the log's clock (sim time, or another computer's?); "
                           "give the topic its receive time")
    return stamps, (f"its messages' {topic_time.stamp}; received {lag.min():.3f} to {lag.max():.3f} s after it "
                    f"(median {median:.3f} s)")


def _as_ns(where: str, name: str, values) -> np.ndarray:
    """A stamp field's values as ns: integers (a rostopic CSV's ns), ROS times (sec, nanosec) or seconds."""
    if isinstance(values, np.ndarray) and values.ndim == 1 and values.dtype.kind in "iu":
        return values.astype(np.int64)
    if isinstance(values, np.ndarray) and values.ndim == 1 and values.dtype.kind == "f":
        finite = values[np.isfinite(values)]
        seconds = len(finite) and np.max(np.abs(finite)) < 1e11  # s (Unix time is 1.7e9 s); else ns
        if len(finite) < len(values):
            raise LogFileError(f"{where}: {name} is not a number in every message, not a time")
        return np.rint(values * 1e9 if seconds else values).astype(np.int64)
    if isinstance(values, list):
        try:
            return np.array([int(v.sec) * 10 ** 9 + int(v.nanosec) for v in values], np.int64)
        except (AttributeError, TypeError, ValueError):
            pass
    raise LogFileError(f"{where}: field {name} is not a time (a ROS time, or ns)")


def retimed(log: OpenedLog, data: SourceData, topic_time: TopicTime) -> tuple[np.ndarray, str]:
    """Receive times re-timed onto the regular grid of a fixed-rate source (module docstring).

    Returns
    -------
    stamps : numpy.ndarray of int64
        The grid tick of each message, ns on the log's clock.
    words : str
        For the metadata: the rate found, and how late the messages arrived after their ticks.

    Raises
    ------
    LogFileError
        When the receive times run backwards, or their lower envelope runs at another rate than the map's.
    """
    received = np.asarray(data.stamps, np.int64)
    n = len(received)
    backwards = np.flatnonzero(np.diff(received) < 0)
    if len(backwards):  # the grid numbers the messages in their order: that order must be the log's
        i = int(backwards[0]) + 1
        raise LogFileError(f"{log.source_path(data.source)}: {data.source}: receive time runs backwards at message "
                           f"{i + 1}, {log.seconds(received[i]):.6f} s of the log after "
                           f"{log.seconds(received[i - 1]):.6f} s (messages out of order: a damaged or edited log?)")
    if n < 3:
        return received, f"receive time ({n} message{'s' if n != 1 else ''}: too few to re-time)"
    nominal = 1e9 / topic_time.rate  # ns
    period = _envelope_period(received, nominal, max(1, min(int(round(topic_time.rate)), n // 3)))
    ratio = nominal / period
    if abs(ratio - 1) > RATE_TOLERANCE:
        raise LogFileError(f"{log.source_path(data.source)}: {data.source}: the earliest arrivals of its {n} "
                           f"messages come at {1e9 / period:.3f} Hz, not the map's {topic_time.rate:g} Hz "
                           f"(dropped or extra messages, or another rate?): check topics.{topic_time.topic}.rate")
    index = np.arange(n, dtype=np.float64)
    relative = (received - received[0]).astype(np.float64)
    offset = np.min(relative - period * index)
    stamps = received[0] + np.floor(offset + period * index).astype(np.int64)
    late = (received - stamps) / 1e9
    words = (f"receive times re-timed onto a regular {1e9 / period:.3f} Hz grid (the map's {topic_time.rate:g} Hz; "
             f"period fitted to the lower envelope of the receive times); its {n} messages arrived "
             f"{late.min():.3f} to {late.max():.3f} s after their ticks (median {np.median(late):.3f} s)")
    return stamps, words


def _envelope_period(received: np.ndarray, nominal: float, block: int) -> float:
    """The period (ns) of the lower envelope: Theil-Sen slope through each block's earliest arrival."""
    index = np.arange(len(received), dtype=np.float64)
    relative = (received - received[0]).astype(np.float64) - nominal * index
    blocks = len(received) // block
    starts = np.arange(blocks) * block
    earliest = starts + np.array([np.argmin(relative[s:s + block]) for s in starts])
    if blocks < 2:
        return nominal
    first, second = np.triu_indices(blocks, 1)
    slopes = (relative[earliest[second]] - relative[earliest[first]]) / (earliest[second] - earliest[first])
    return nominal + float(np.median(slopes))
