"""Thrust schedules: a sequence of arcs, each a duration and a constant command.

A command is either a body wrench ``(F1, F2, F3, tau1, tau2, tau3)`` (turned into
thrusts by minimum-norm allocation) or the n thrusts of the vehicle's thrusters directly
(every ``thrusts`` list of a schedule has the same length; using the schedule with a
vehicle of another thruster count is refused). Schedules are
read and written as YAML and CSV.

YAML form::

    name: surge_15N
    description: 15 N of surge for 15 s, then 15 s of coasting, depth held
    arcs:
      - {duration: 15, wrench: {F1: 15, F3: 6.5445}}
      - {duration: 15, wrench: {F3: 6.5445}}
      - {duration: 2, thrusts: [0, 0, 0, 0, -1.64, -1.64, -1.64, -1.64]}

Wrench components left out are zero. A schedule that ``solve`` wrote for a vehicle with a
thruster delay says so, ``delay_compensation: {thruster_delay: 0.3, ...}``: its commands
are sent that many seconds early (:func:`odin_ocp.model.schedule.delay_compensated`).

A schedule that ``solve`` wrote also records what it was designed for (``designed_for``:
the vehicle file's path and sha256, the user effect files', the thruster lag and delay and
the supply voltage, :func:`design_record`); ``export`` and ``simulate`` use that vehicle
by default (:func:`designed_vehicle`, the rules in docs/export.md).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from ..common.checks import as_number, finite_number, reject_unknown
from ..common.errors import ScheduleError
from ..common.fileio import read_text, read_yaml, write_text
from .design_record import (DESIGN_FIELDS, _ANGLES, _STATES, check_design, design_record,  # noqa: F401 (re-exported)
                            designed_vehicle, file_sha256)
from .thrusters import WRENCH_NAMES, check_thrust_limits, thrust_names, thrusts_to_wrench, wrench_to_thrusts
from .vehicle import Vehicle


#: Top-level fields of a schedule file: its name and description, the arcs, and the
#: provenance the solver records (kept as :attr:`Schedule.metadata`; ``delay_compensation``:
#: the thruster delay the arcs were advanced for, see
#: :func:`odin_ocp.model.schedule.delay_compensated`). Others are refused.
SCHEDULE_FIELDS = ("kind", "name", "description", "arcs", "problem", "source", "direct_final_time", "rest",
                   "delay_compensation", "designed_for")


@dataclass(frozen=True)
class Arc:
    """One constant-command arc: ``duration`` s of either ``wrench`` (6) or ``thrusts`` (n)."""

    duration: float
    wrench: np.ndarray | None = None
    thrusts: np.ndarray | None = None

    def __post_init__(self):
        if (self.wrench is None) == (self.thrusts is None):
            raise ScheduleError("an arc needs exactly one of 'wrench' or 'thrusts'")
        if not math.isfinite(self.duration) or self.duration < 0:
            raise ScheduleError(f"arc duration must be a non-negative number, got {self.duration!r}")

    @property
    def kind(self) -> str:
        """``wrench`` (a body-wrench arc) or ``thrusts`` (per-thruster thrusts)."""
        return "wrench" if self.wrench is not None else "thrusts"


@dataclass(frozen=True)
class Schedule:
    """A thrust schedule.

    Attributes
    ----------
    arcs : tuple of Arc
    name : str
    description : str
    metadata : dict
        Free-form extra fields kept from the file (e.g. the problem a schedule solves).
    """

    arcs: tuple[Arc, ...]
    name: str = "schedule"
    description: str = ""
    metadata: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not self.arcs:
            raise ScheduleError(f"schedule '{self.name}' has no arcs")
        # What is written must read back: the reader refuses fields it does not know.
        unknown = sorted(set(self.metadata) - set(SCHEDULE_FIELDS))
        if unknown:
            raise ScheduleError(f"schedule '{self.name}': metadata field '{unknown[0]}' is not a schedule "
                                f"field (known: {', '.join(SCHEDULE_FIELDS)})")

    @classmethod
    def from_thrusts(cls, durations: Sequence[float], thrusts: np.ndarray, **kwargs) -> "Schedule":
        """Schedule of thrust arcs from durations (arcs,) and thrusts (arcs, n_thrusters)."""
        thrusts = np.atleast_2d(np.asarray(thrusts, float))
        return cls(tuple(Arc(float(d), thrusts=t.copy()) for d, t in zip(durations, thrusts)), **kwargs)

    @classmethod
    def from_wrenches(cls, durations: Sequence[float], wrenches: np.ndarray, **kwargs) -> "Schedule":
        """Schedule of wrench arcs from durations (n,) and wrenches (n, 6)."""
        wrenches = np.atleast_2d(np.asarray(wrenches, float))
        return cls(tuple(Arc(float(d), wrench=w.copy()) for d, w in zip(durations, wrenches)), **kwargs)

    @property
    def durations(self) -> np.ndarray:
        """Arc durations, s."""
        return np.array([a.duration for a in self.arcs])

    @property
    def start_times(self) -> np.ndarray:
        """Arc start times, s from the schedule's start."""
        return np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])

    @property
    def total_duration(self) -> float:
        """The schedule's duration, s."""
        return float(np.sum(self.durations))

    @property
    def compensated_delay(self) -> float:
        """The thruster delay (s) its commands were sent early for (``delay_compensation``), else 0."""
        return float(self.metadata.get("delay_compensation", {}).get("thruster_delay", 0.0))

    @property
    def design(self) -> dict:
        """The ``designed_for`` record (empty for a schedule written by hand or an older solve)."""
        return dict(self.metadata.get("designed_for") or {})

    @property
    def design_voltage(self) -> float | None:
        """The supply voltage the schedule was designed at (``designed_for.voltage``), V, or None."""
        value = self.design.get("voltage")
        return None if value is None else float(value)

    @property
    def initial_state(self) -> np.ndarray | None:
        """The state (12, SI and rad) the schedule was designed from (``designed_for.initial``), or None."""
        initial = self.design.get("initial")
        if initial is None:
            return None
        state = np.array([float(initial.get(n, 0.0)) for n in _STATES])
        state[list(_ANGLES)] = np.radians(state[list(_ANGLES)])
        return state

    def with_design(self, vehicle: Vehicle, initial: np.ndarray | None = None, vehicle_file: str | Path | None = None,
                    moved: tuple[Path, Path] | None = None) -> "Schedule":
        """The schedule with the ``designed_for`` record of ``vehicle`` (:func:`design_record`)."""
        return Schedule(self.arcs, self.name, self.description,
                        {**self.metadata, "designed_for": design_record(vehicle, initial, vehicle_file, moved)})

    @property
    def n_thrusters(self) -> int | None:
        """Thrusts per ``thrusts`` arc, or None for a schedule of wrench arcs only."""
        counts = {len(a.thrusts) for a in self.arcs if a.thrusts is not None}
        return counts.pop() if counts else None

    def check_vehicle(self, vehicle: Vehicle) -> None:
        """Refuse a vehicle whose thruster count differs from the schedule's thrust arcs."""
        n = self.n_thrusters
        if n is not None and n != vehicle.n_thrusters:
            raise ScheduleError(f"schedule '{self.name}' gives {n} thrusts per arc; vehicle {vehicle.name} has "
                                f"{vehicle.n_thrusters} thrusters (pass the vehicle it was made for, --vehicle)")

    def thrusts(self, vehicle: Vehicle) -> np.ndarray:
        """Commanded thrusts per arc (arcs, n_thrusters); wrench arcs by minimum-norm allocation."""
        self.check_vehicle(vehicle)
        return np.array([a.thrusts if a.thrusts is not None else wrench_to_thrusts(vehicle, a.wrench)
                         for a in self.arcs])

    def wrenches(self, vehicle: Vehicle) -> np.ndarray:
        """Body wrench per arc (arcs, 6) as the thrusters produce it (no effects)."""
        self.check_vehicle(vehicle)
        return np.array([a.wrench if a.wrench is not None else thrusts_to_wrench(vehicle, a.thrusts)
                         for a in self.arcs])

    def check_limits(self, vehicle: Vehicle) -> None:
        """Raise :class:`ScheduleError` naming the arc and thruster beyond the limits."""
        try:
            check_thrust_limits(vehicle, self.thrusts(vehicle), what="arc")
        except ScheduleError as exc:
            raise ScheduleError(f"schedule '{self.name}': {exc}") from None

    def without_empty_arcs(self, min_duration: float = 0.0) -> "Schedule":
        """The schedule with arcs of zero (or below ``min_duration``) length dropped."""
        kept = tuple(a for a in self.arcs if a.duration > min_duration)
        return Schedule(kept, self.name, self.description, dict(self.metadata))

    def command_at(self, vehicle: Vehicle, t: np.ndarray) -> np.ndarray:
        """Thrusts held at times ``t`` (k,) -> (k, n_thrusters); past the end the last arc holds."""
        edges = np.cumsum(self.durations)
        index = np.minimum(np.searchsorted(edges, np.asarray(t, float), side="right"), len(self.arcs) - 1)
        return self.thrusts(vehicle)[index]

    # ----------------------------------------------------------------- files
    def to_dict(self) -> dict:
        """The schedule file's document (docs/spec.md section 4)."""
        arcs = []
        for arc in self.arcs:
            entry: dict[str, Any] = {"duration": _clean(arc.duration)}
            if arc.wrench is not None:
                entry["wrench"] = {n: _clean(v) for n, v in zip(WRENCH_NAMES, arc.wrench) if v != 0.0}
            else:
                entry["thrusts"] = [_clean(v) for v in arc.thrusts]
            arcs.append(entry)
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        out.update(self.metadata)
        out["arcs"] = arcs
        return out

    def to_yaml(self) -> str:
        """The schedule file's text (YAML)."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)

    def to_csv(self) -> str:
        """CSV with columns ``arc,start,duration`` then the wrench or thrust columns."""
        kinds = {a.kind for a in self.arcs}
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        buffer.write(f"# name: {self.name}\n")
        if self.description:
            buffer.write(f"# description: {' '.join(self.description.split())}\n")
        columns = list(WRENCH_NAMES) if kinds == {"wrench"} else list(thrust_names(self.n_thrusters or 0))
        writer.writerow(["arc", "start", "duration", *columns])
        for i, (start, arc) in enumerate(zip(self.start_times, self.arcs), start=1):
            if kinds == {"wrench"}:
                values = arc.wrench
            else:
                values = arc.thrusts if arc.thrusts is not None else None
                if values is None:
                    raise ScheduleError("a schedule mixing wrench and thrust arcs is written to CSV "
                                        "with Schedule.as_thrusts(vehicle) first")
            writer.writerow([i, repr(_clean(start)), repr(_clean(arc.duration)),
                             *[repr(_clean(v)) for v in values]])
        return buffer.getvalue()

    def as_thrusts(self, vehicle: Vehicle) -> "Schedule":
        """The same schedule with every arc given as the vehicle's thrusts."""
        return Schedule.from_thrusts(self.durations, self.thrusts(vehicle), name=self.name,
                                     description=self.description, metadata=dict(self.metadata))

    def save(self, path: str | Path) -> Path:
        """Write as YAML or CSV (by the file's suffix), atomically."""
        path = Path(path)
        text = self.to_csv() if path.suffix.lower() == ".csv" else self.to_yaml()
        return write_text(path, text)


def _clean(value: float) -> float | int:
    value = float(value)
    return int(value) if value.is_integer() and abs(value) < 1e15 else value


def load_schedule(path: str | Path) -> Schedule:
    """Read a schedule from a YAML or CSV file.

    Raises
    ------
    ScheduleError
        One line naming the file, the arc and the field at fault.
    """
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return _schedule_from_csv(read_text(path, ScheduleError, "schedule"), path)
    return schedule_from_dict(read_yaml(path, ScheduleError, "schedule"), path)


def schedule_from_dict(document: Any, path: str | Path = "<schedule>") -> Schedule:
    """Validate a parsed schedule document (see :func:`load_schedule`)."""
    if not isinstance(document, dict) or "arcs" not in document:
        raise ScheduleError(f"{path}: a schedule file needs an 'arcs' list")
    reject_unknown(document, SCHEDULE_FIELDS, ScheduleError, path)
    if document.get("kind", "schedule") != "schedule":
        raise ScheduleError(f"{path}: field 'kind' must be 'schedule', got {document['kind']!r}")
    arcs_doc = document["arcs"]
    if not isinstance(arcs_doc, list) or not arcs_doc:
        raise ScheduleError(f"{path}: field 'arcs' must be a non-empty list")
    arcs = []
    count = None    # thrusts per arc, fixed by the first thrust arc
    for i, entry in enumerate(arcs_doc, start=1):
        where = f"{path}: arc {i}"
        if not isinstance(entry, dict):
            raise ScheduleError(f"{where}: must be a mapping with 'duration' and 'wrench' or 'thrusts'")
        reject_unknown(entry, ("duration", "wrench", "thrusts", "label"), ScheduleError, path, f"arcs[{i}].")
        duration = _number(entry.get("duration"), f"{where}: field 'duration'")
        if duration < 0:
            raise ScheduleError(f"{where}: field 'duration' must not be negative, got {duration:g}")
        has_w, has_t = "wrench" in entry, "thrusts" in entry
        if has_w == has_t:
            raise ScheduleError(f"{where}: needs exactly one of 'wrench' or 'thrusts'")
        if has_w:
            arcs.append(Arc(duration, wrench=_wrench(entry["wrench"], where)))
        else:
            thrusts = entry["thrusts"]
            if not isinstance(thrusts, list) or not thrusts:
                raise ScheduleError(f"{where}: field 'thrusts' must list one number per thruster")
            if count is not None and len(thrusts) != count:
                raise ScheduleError(f"{where}: field 'thrusts' lists {len(thrusts)} numbers, an earlier arc "
                                    f"{count} (one per thruster in every arc)")
            count = len(thrusts)
            arcs.append(Arc(duration, thrusts=np.array(
                [_number(v, f"{where}: field 'thrusts[{k + 1}]'") for k, v in enumerate(thrusts)])))
    if "delay_compensation" in document:
        entry = document["delay_compensation"]
        if not isinstance(entry, dict) or "thruster_delay" not in entry:
            raise ScheduleError(f"{path}: field 'delay_compensation' must map 'thruster_delay' to the delay (s) "
                                f"the arcs were advanced for")
        if _number(entry["thruster_delay"], f"{path}: field 'delay_compensation.thruster_delay'") < 0:
            raise ScheduleError(f"{path}: field 'delay_compensation.thruster_delay' must not be negative")
    if "designed_for" in document:
        check_design(document["designed_for"], path)
    name = str(document.get("name", Path(str(path)).stem))
    metadata = {k: v for k, v in document.items() if k not in ("kind", "name", "description", "arcs")}
    return Schedule(tuple(arcs), name=name, description=str(document.get("description", "")),
                    metadata=metadata)


def _number(value: Any, where: str) -> float:
    return finite_number(value, ScheduleError, where)


def _wrench(value: Any, where: str) -> np.ndarray:
    if isinstance(value, list):
        if len(value) != 6:
            raise ScheduleError(f"{where}: field 'wrench' as a list needs 6 numbers (F1 F2 F3 tau1 tau2 tau3)")
        return np.array([_number(v, f"{where}: field 'wrench[{k + 1}]'") for k, v in enumerate(value)])
    if not isinstance(value, dict):
        raise ScheduleError(f"{where}: field 'wrench' must map F1..tau3 to numbers")
    unknown = set(value) - set(WRENCH_NAMES)
    if unknown:
        raise ScheduleError(f"{where}: field 'wrench.{sorted(unknown)[0]}' is not one of {', '.join(WRENCH_NAMES)}")
    return np.array([_number(value.get(n, 0.0), f"{where}: field 'wrench.{n}'") for n in WRENCH_NAMES])


def _schedule_from_csv(text: str, path: Path) -> Schedule:
    meta: dict[str, str] = {}
    lines = text.splitlines()
    body_start = 0
    for body_start, line in enumerate(lines):
        if line.startswith("#"):
            key, _, value = line[1:].partition(":")
            meta[key.strip()] = value.strip()
        else:
            break
    reader = csv.reader(lines[body_start:])
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ScheduleError(f"{path}: no header row") from None
    if "duration" not in header:
        raise ScheduleError(f"{path}: column 'duration' is missing")
    count = 0
    while f"thrust_{count + 1}" in header:
        count += 1
    if count:
        columns, kind = thrust_names(count), "thrusts"
    elif any(n in header for n in WRENCH_NAMES):
        columns, kind = WRENCH_NAMES, "wrench"
    else:
        raise ScheduleError(f"{path}: needs columns {', '.join(WRENCH_NAMES)} or thrust_1 .. thrust_n")
    arcs = []
    for row_number, row in enumerate(reader, start=body_start + 2):
        if not row or all(not c.strip() for c in row):
            continue
        cells = dict(zip(header, row))

        def value(col: str) -> float:
            cell = cells.get(col, "").strip()
            if cell == "" and kind == "wrench" and col != "duration":
                return 0.0
            number = as_number(cell)
            if number is None or not math.isfinite(number):
                raise ScheduleError(f"{path}: line {row_number}, column '{col}': "
                                    f"not a finite number ({cell!r})")
            return number

        duration = value("duration")
        if duration < 0:
            raise ScheduleError(f"{path}: line {row_number}: duration must not be negative, got {duration:g}")
        vector = np.array([value(c) for c in columns])
        arcs.append(Arc(duration, wrench=vector) if kind == "wrench" else Arc(duration, thrusts=vector))
    if not arcs:
        raise ScheduleError(f"{path}: no arcs")
    return Schedule(tuple(arcs), name=meta.get("name", path.stem), description=meta.get("description", ""))


# ------------------------------------------------------------------ transport delays
#: Times closer than this (s) count as one piece boundary.
_DELAY_TOL = 1e-9


def delayed_segments(commands: np.ndarray, durations: np.ndarray, delay: float):
    """Constant-thrust pieces of a schedule whose commands arrive ``delay`` s late.

    Yields ``(thrust, start, end, arc_end)``: the thrust the thrusters receive (after
    the delay, before any lag) from ``start`` to ``end``, and whether ``end`` closes an
    arc of the schedule. Before t = ``delay`` the first command is received (a run
    starts in equilibrium); commands later than the end of the schedule never arrive.
    """
    for piece in delay_pieces(durations, delay):
        yield commands[piece.command], piece.start, piece.end, piece.arc_end


@dataclass(frozen=True)
class DelayPiece:
    """One constant-thrust piece of a delayed schedule (see :func:`delay_pieces`).

    ``start`` and ``end`` are times (s); ``start_moves`` / ``end_moves`` say whether
    that boundary is the arrival of a delayed command change (it moves one for one with
    the delay) or an arc boundary of the schedule itself (fixed).
    """

    command: int
    start: float
    end: float
    start_moves: bool
    end_moves: bool
    arc_end: bool


def delay_pieces(durations: np.ndarray, delay: float) -> list[DelayPiece]:
    """The pieces of :func:`delayed_segments`, with the index of the command each one
    receives and which of its boundaries move with the delay (for derivatives in it)."""
    durations = np.asarray(durations, float)
    ends = np.cumsum(durations)
    if delay <= _DELAY_TOL:
        starts = np.concatenate([[0.0], ends[:-1]])
        return [DelayPiece(k, float(starts[k]), float(ends[k]), False, False, True) for k in range(len(durations))]
    total = float(ends[-1]) if len(ends) else 0.0
    arrivals = ends[:-1] + delay  # when each later command starts to arrive
    # Boundaries: the arc ends (fixed) and the arrivals before the end (moving); an
    # arrival that falls on an arc end is taken as the fixed end.
    points = sorted([(float(e), False) for e in ends] + [(float(a), True) for a in arrivals if a < total - _DELAY_TOL])
    cuts: list[tuple[float, bool]] = []
    for time, moves in points:
        if cuts and time - cuts[-1][0] <= _DELAY_TOL:
            cuts[-1] = (cuts[-1][0], cuts[-1][1] and moves)
            continue
        cuts.append((time, moves))
    pieces, start, start_moves = [], 0.0, False
    for end, end_moves in cuts:
        if end - start <= _DELAY_TOL:
            continue
        received = int(np.searchsorted(arrivals, start + _DELAY_TOL, side="right"))
        arc_end = bool(np.min(np.abs(ends - end)) <= _DELAY_TOL)
        pieces.append(DelayPiece(received, float(start), float(end), start_moves, end_moves, arc_end))
        start, start_moves = float(end), end_moves
    return pieces


def delay_compensated(schedule: Schedule, delay: float) -> Schedule:
    """The schedule to upload so that thrusters with a transport delay receive ``schedule``.

    Every command is sent ``delay`` s early: the first arc is shortened by the delay and
    the last one lengthened by it, so the total duration is unchanged. With the delay of
    :func:`delayed_segments` (the first command is received before t = ``delay``) the
    thrusters then receive exactly ``schedule``; the last ``delay`` s of the upload never
    arrive. A pure transport delay therefore costs no time, as long as the first arc
    lasts at least the delay: before t = ``delay`` nothing the schedule sends can arrive.

    Raises
    ------
    ScheduleError
        The first arc is shorter than the delay (delay and arc named).
    """
    if delay <= _DELAY_TOL:
        return schedule
    arcs = list(schedule.arcs)
    first = arcs[0].duration
    if first < delay - _DELAY_TOL:
        raise ScheduleError(f"schedule '{schedule.name}': its first arc lasts {first:.6g} s, less than the thruster "
                            f"delay of {delay:g} s (thruster_delay.d), so no upload can make the thrusters "
                            f"follow it; the delay can only be compensated by a first arc of at least {delay:g} s")
    arcs[0] = replace(arcs[0], duration=max(0.0, first - delay))
    arcs[-1] = replace(arcs[-1], duration=arcs[-1].duration + delay)
    metadata = {**schedule.metadata,
                "delay_compensation": {"thruster_delay": float(delay), "first_arc_shortened_by": float(delay),
                                       "last_arc_lengthened_by": float(delay)}}
    return Schedule(tuple(arcs), schedule.name, schedule.description, metadata)
