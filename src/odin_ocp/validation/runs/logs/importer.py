"""``odin-ocp import``: a vehicle's log and a map in, a run file out (docs/spec.md section 13).

The log is opened by the reader its content calls for, the map (a file, or the built-in
ArduSub map) names the topics and fields, only those are read, each column is checked and
converted on its own samples, and :mod:`.assemble` lays the columns out as the run's rows.
The run's metadata records where everything came from: the log's name and sha256, the map,
the vehicle, the clock, the window and each column's source.
"""

from __future__ import annotations

import datetime
import hashlib
from pathlib import Path
from typing import Sequence

import numpy as np

from ....common.errors import LogFileError, MapFileError
from .ardusub import NAME as BUILTIN_NAME
from .ardusub import builtin_map
from .assemble import ImportedRun, assemble, window_of
from .formats import ROSTOPIC_CSV, detect_kind
from .maps import LogMap, check_columns, input_family, load_map
from .plausible import implausible_samples
from .sources import OpenedLog, column_samples
from .timing import retimed, stamped_times


def open_log(paths: Sequence[str | Path], allow_truncated: bool = False, progress: bool = True) -> OpenedLog:
    """Open a log with the reader its content calls for.

    Parameters
    ----------
    paths : sequence of path
        One log (a file, or a ROS 2 bag folder), or several ``rostopic echo -p`` CSV files.
    allow_truncated : bool
        Read a MAVLink log whose last record is cut off, without that record.

    Raises
    ------
    LogFileError
        A missing, empty, unreadable or truncated log, or one whose extension lies.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise LogFileError("no log given")
    kinds = [detect_kind(p) for p in paths]
    if len(paths) > 1 or kinds[0] is ROSTOPIC_CSV:
        for path, kind in zip(paths, kinds):
            if kind is not ROSTOPIC_CSV:
                raise LogFileError(f"{path}: several logs are read together only as rostopic echo -p CSV files "
                                   f"(one topic each); this is {'an' if kind.label[0] in 'aeiou' else 'a'} "
                                   f"{kind.label}")
        from .rostopic_csv import RostopicCsvLog

        return RostopicCsvLog(paths)
    path, kind = paths[0], kinds[0]
    if kind.is_bag:
        from .bags import BagLog

        return BagLog(path, kind)
    if kind.key == "dataflash":
        from .dataflash import DataflashLog

        return DataflashLog(path, kind, allow_truncated=allow_truncated, progress=progress)
    from .telemetry import TelemetryLog

    return TelemetryLog(path, kind, allow_truncated=allow_truncated, progress=progress)


def import_log(paths: Sequence[str | Path], map_path: str | Path | None = None, vehicle=None,
               start: float | None = None, end: float | None = None, name: str | None = None,
               allow_truncated: bool = False, progress: bool = True) -> ImportedRun:
    """Make a run from a log.

    Parameters
    ----------
    paths : sequence of path
        The log (see :func:`open_log`).
    map_path : path, optional
        The map file; without it an ArduSub log takes the built-in map.
    vehicle : Vehicle, optional
        Sets the number of thrusters (``pwm_1`` .. ``pwm_n``) and is named in the metadata.
    start, end : float, optional
        The window, s from the log's start.
    name : str, optional
        The run's name (default: the log's file name without its extension).
    allow_truncated : bool
        See :func:`open_log`.
    progress : bool
        Show progress on stderr for a large log.

    Raises
    ------
    LogFileError, MapFileError
        One line naming the log (or map) and the topic or message.
    """
    logmap = load_map(map_path) if map_path is not None else None
    if logmap is not None:
        _check_thruster_count(Path(map_path), logmap, vehicle)
    log = open_log(paths, allow_truncated=allow_truncated, progress=progress)
    try:
        thrusters = vehicle.n_thrusters if vehicle is not None else None
        if logmap is None and log.kind.is_mavlink:
            logmap = builtin_map(log, thrusters)
            check_columns(f"{log.path}: {BUILTIN_NAME}", logmap.columns)
        elif logmap is None:
            raise LogFileError(f"{log.path}: {'a' if log.kind.label[0] not in 'aeiou' else 'an'} {log.kind.label} "
                               "needs --map MAP.yaml naming each run column's topic (the built-in map is for "
                               "ArduSub logs); see docs/import.md")
        if logmap.times and log.kind.is_mavlink:
            raise LogFileError(f"{log.path}: the map's topics: name times of topics, and a {log.kind.label} has "
                               "messages on the vehicle's clock already")
        names = log.resolve(logmap.sources)
        requests: dict[str, set[str]] = {}
        for column in logmap.columns.values():
            requests.setdefault(names[column.source], set()).update({column.field, *(k for k, _ in column.where)})
        for source in logmap.sources:
            topic_time = logmap.topic_time(source)
            if topic_time is not None and topic_time.stamp is not None:
                requests[names[source]].add(topic_time.stamp)
        data = log.read(requests, progress=progress)
        times = _message_times(log, logmap, names, data)
        samples = {}
        for column, mapped in logmap.columns.items():
            stamps, values = column_samples(log, data[names[mapped.source]], mapped)
            if input_family(column) and not len(stamps):
                selected = " with " + " ".join(f"{k}={v}" for k, v in mapped.where) if mapped.where else ""
                raise LogFileError(f"{log.source_path(names[mapped.source])}: {names[mapped.source]}: no command "
                                   f"samples{selected} (the map takes {column} from it)")
            samples[column] = stamps, values  # a measurement without samples is left out, and said so
        _span_of_samples(log, samples)
        window = window_of(log.path, log.start_ns, log.end_ns, start, end)
        implausible = _implausible(log, samples, {c: names[m.source] for c, m in logmap.columns.items()})
        rows, columns, channels, left_out = assemble(
            log.path, samples, {c: names[m.source] for c, m in logmap.columns.items()},
            {c: m.describe() for c, m in logmap.columns.items()}, window, log.seconds)
    finally:
        log.close()
    run_name = name or (log.paths[0].name if log.paths[0].is_dir() else log.paths[0].stem)
    metadata = _metadata(log, logmap, vehicle, window, channels, left_out, times, implausible)
    return ImportedRun(name=run_name, metadata=metadata, time=(rows - window.t0_ns) / 1e9, columns=columns,
                       channels=channels, map_name=logmap.name)


def _message_times(log: OpenedLog, logmap: LogMap, names: dict[str, str], data: dict) -> dict[str, str]:
    """Give the topics the map names a time for (``topics:``) that time; their metadata lines."""
    words = {}
    for source in logmap.sources:
        topic_time = logmap.topic_time(source)
        if topic_time is None or names[source] in words:
            continue
        topic = data[names[source]]
        if topic_time.stamp is not None:
            topic.stamps, words[names[source]] = stamped_times(log, topic, topic_time)
        else:
            topic.stamps, words[names[source]] = retimed(log, topic, topic_time)
    return words


def _span_of_samples(log: OpenedLog, samples: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """The log's first and last message on the times the run uses: a stamp or a re-timed tick may
    come before the first receive time (messages that waited in a queue)."""
    firsts = [int(s[0]) for s, _ in samples.values() if len(s)]
    lasts = [int(s[-1]) for s, _ in samples.values() if len(s)]
    if firsts:
        log.start_ns, log.end_ns = min(log.start_ns, min(firsts)), max(log.end_ns, max(lasts))


def _check_thruster_count(path: Path, logmap: LogMap, vehicle) -> None:
    """A map's thruster columns must run to the vehicle's thruster count."""
    if vehicle is None:
        return
    for family in ("pwm", "thrust", "volt"):
        numbers = [int(c.rsplit("_", 1)[1]) for c in logmap.columns if input_family(c) == family]
        if numbers and max(numbers) != vehicle.n_thrusters:
            raise MapFileError(f"{path}: field 'columns': gives {family}_1..{family}_{max(numbers)}, but vehicle "
                               f"{vehicle.name} has {vehicle.n_thrusters} thrusters")


def _implausible(log: OpenedLog, samples: dict, sources: dict[str, str]) -> list[str]:
    """Leave out the samples of measured columns that the vehicle cannot have reached (a spike no
    vehicle makes, from a damaged byte); their words for the metadata."""
    words = []
    for column, (stamps, values) in list(samples.items()):
        if input_family(column) or not len(stamps):
            continue
        keep, said = implausible_samples(column, stamps, values, log.seconds, f"{log.source_path(sources[column])}: "
                                         f"{sources[column]}")
        if said:
            samples[column] = stamps[keep], values[keep]
            words.append(said)
    return words


def _metadata(log: OpenedLog, logmap: LogMap, vehicle, window, channels, left_out, times: dict[str, str],
              implausible: list[str]) -> dict[str, str]:
    from .... import __version__
    from ..recorded_vehicle import vehicle_metadata

    files = [p for p in log.paths]
    metadata = {
        "imported_by": f"odin-ocp import (odin_ocp {__version__})",
        "source_log": ", ".join(p.name for p in files),
        "source_format": log.kind.label,
        "source_sha256": "; ".join(f"{p.name} {_sha256(p)}" for p in files) if len(files) > 1 else _sha256(files[0]),
        "map": logmap.name if logmap.sha256 is None else f"{logmap.name} (sha256 {logmap.sha256})",
    }
    if vehicle is not None:
        # What compare, diagnose and fit look up (docs/spec.md section 5): the name, file and hash.
        metadata.update(vehicle_metadata(vehicle))
    if logmap.commanded_by_wrench:
        metadata["command"] = "wrench"
    metadata["time_source"] = log.clock + ("; per topic as below" if times else "")
    for topic, words in times.items():
        metadata[f"time.{topic}"] = words
    metadata["start_time"] = _absolute(log, window.t0_ns)
    why = "the first command" if window.t0_ns > window.start_ns else "the window's start"
    until = " (the last command)" if window.ended_at_last_command else ""
    metadata["window"] = (f"{log.seconds(window.t0_ns):.6f} s ({why}, t = 0) to {log.seconds(window.end_ns):.6f} s"
                          f"{until} of the log, which is {log.seconds(log.end_ns):.3f} s long")
    if window.held_note:
        metadata["held"] = window.held_note
    if window.dropped:
        metadata["dropped"] = (f"{window.dropped} row{'s' if window.dropped > 1 else ''} of measurements before the "
                               "first command (every row holds a command)")
    for key, value in {**log.notes, **logmap.notes}.items():
        metadata[key] = value
    for channel in channels:
        metadata[f"source.{channel.column}"] = channel.source + (", held between messages" if channel.held else "")
    if left_out:
        metadata["left_out"] = f"{', '.join(left_out)}: no sample in the window"
    if implausible:
        metadata["implausible"] = "; ".join(implausible)
    return metadata


def _absolute(log: OpenedLog, stamp_ns: int) -> str:
    """The time of ``t = 0`` in words: Unix time and UTC, or the vehicle's time since boot."""
    seconds = stamp_ns / 1e9
    if not log.epoch:
        return f"{seconds:.6f} s since the vehicle booted"
    utc = datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc)
    return f"{seconds:.6f} s Unix time ({utc.strftime('%Y-%m-%dT%H:%M:%S.%f')}Z)"


def _sha256(path: Path) -> str:
    """Of a file; of a ROS 2 bag folder, over its files' names and bytes in name order."""
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        if path.is_dir():
            digest.update(file.relative_to(path).as_posix().encode() + b"\0")
        with file.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()
