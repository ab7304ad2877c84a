"""Export a schedule as the file a vehicle operator uploads.

Per arc (or per control tick at a given rate): the start time, the duration, the
body wrench, the eight thruster thrusts and the eight thruster voltages from the
inverse of each thruster's voltage-to-thrust table. A schedule beyond a thruster's
limit or outside its table is refused with the arc (or tick) and the thruster named.

CSV layout (``docs/export.md``)::

    # schedule: surge_pure_4m_schedule
    # vehicle: ODIN
    # rate: per arc
    arc,start,duration,F1,F2,F3,tau1,tau2,tau3,thrust_1,...,thrust_8,volt_1,...,volt_8
    1,0,15.030366,15,0,6.5445,0,0,0,-5.30,...

With ``--rate HZ`` the rows are ticks (column ``tick`` instead of ``arc``) of
``1/HZ`` s each, holding the command in force at the tick's start (zero-order hold);
``max_boundary_offset`` in the header says how far an arc boundary lies from the
nearest tick.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..common.errors import ScheduleError, ThrusterTableError
from ..model.schedule import Schedule
from ..model.thrusters import (THRUST_NAMES, VOLT_NAMES, WRENCH_NAMES, check_thrust_limits, thrust_to_volts,
                        thrusts_to_wrench)
from ..model.vehicle import Vehicle


@dataclass
class ExportTable:
    """Rows of an export.

    Attributes
    ----------
    kind : {"arc", "tick"}
    start, duration : numpy.ndarray (n,)
    wrench : numpy.ndarray (n, 6)
    thrusts, volts : numpy.ndarray (n, 8)
    rate : float or None
    max_boundary_offset : float
        Largest distance between an arc boundary and the nearest tick (0 per arc), s.
    """

    schedule_name: str
    vehicle_name: str
    kind: str
    start: np.ndarray
    duration: np.ndarray
    wrench: np.ndarray
    thrusts: np.ndarray
    volts: np.ndarray
    rate: float | None = None
    max_boundary_offset: float = 0.0

    @property
    def columns(self) -> list[str]:
        return [self.kind, "start", "duration", *WRENCH_NAMES, *THRUST_NAMES, *VOLT_NAMES]

    def to_csv(self) -> str:
        buffer = io.StringIO()
        buffer.write(f"# schedule: {self.schedule_name}\n# vehicle: {self.vehicle_name}\n")
        buffer.write(f"# rate: {'per arc' if self.rate is None else f'{self.rate:g} Hz'}\n")
        buffer.write(f"# max_boundary_offset: {self.max_boundary_offset:.6g} s\n")
        buffer.write("# units: s, N, N m, V\n")
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        for i in range(len(self.start)):
            writer.writerow([i + 1, *(_fmt(v) for v in (self.start[i], self.duration[i])),
                             *(_fmt(v) for v in self.wrench[i]), *(_fmt(v) for v in self.thrusts[i]),
                             *(_fmt(v) for v in self.volts[i])])
        return buffer.getvalue()

    def to_json(self) -> str:
        rows = [{self.kind: i + 1, "start": float(self.start[i]), "duration": float(self.duration[i]),
                 "wrench": dict(zip(WRENCH_NAMES, map(float, self.wrench[i]))),
                 "thrusts": [float(v) for v in self.thrusts[i]], "volts": [float(v) for v in self.volts[i]]}
                for i in range(len(self.start))]
        return json.dumps({"schedule": self.schedule_name, "vehicle": self.vehicle_name, "rate": self.rate,
                           "max_boundary_offset": self.max_boundary_offset,
                           "units": {"time": "s", "force": "N", "moment": "N m", "voltage": "V"},
                           "rows": rows}, indent=2) + "\n"

    def save(self, path: str | Path, fmt: str | None = None) -> Path:
        from ..common.fileio import write_text

        path = Path(path)
        fmt = fmt or ("json" if path.suffix.lower() == ".json" else "csv")
        return write_text(path, self.to_json() if fmt == "json" else self.to_csv())


def _fmt(value: float) -> str:
    return repr(float(value)) if abs(value) > 1e-12 else "0"


def export_schedule(schedule: Schedule, vehicle: Vehicle, rate: float | None = None) -> ExportTable:
    """Export table of a schedule (per arc, or per tick at ``rate`` Hz).

    Raises
    ------
    ScheduleError
        An arc asks a thruster for more than its limit (arc and thruster named).
    ThrusterTableError
        A thrust lies outside a thruster's table (arc and thruster named).
    """
    thrusts = schedule.thrusts(vehicle)
    try:
        check_thrust_limits(vehicle, thrusts, what="arc")
    except ScheduleError as exc:
        raise ScheduleError(f"schedule '{schedule.name}': {exc}") from None
    volts = np.empty_like(thrusts)
    for k, row in enumerate(thrusts, start=1):
        try:
            volts[k - 1] = thrust_to_volts(vehicle, row)
        except ThrusterTableError as exc:
            raise ThrusterTableError(f"schedule '{schedule.name}': arc {k}: {exc}") from None
    wrench = thrusts_to_wrench(vehicle, thrusts)
    if rate is None:
        return ExportTable(schedule.name, vehicle.name, "arc", schedule.start_times, schedule.durations,
                           wrench, thrusts, volts)
    if not (rate > 0 and math.isfinite(rate)):
        raise ScheduleError(f"export rate must be a positive number of Hz, got {rate!r}")
    tick = 1.0 / rate
    total = schedule.total_duration
    n = int(math.ceil(total / tick - 1e-9))
    starts = np.arange(n) * tick
    durations = np.minimum(tick, total - starts)
    edges = np.cumsum(schedule.durations)
    index = np.minimum(np.searchsorted(edges, starts + 1e-12, side="right"), len(schedule.arcs) - 1)
    boundaries = edges[:-1]
    offset = float(np.max(np.abs(boundaries / tick - np.round(boundaries / tick))) * tick) if len(boundaries) else 0.0
    return ExportTable(schedule.name, vehicle.name, "tick", starts, durations, wrench[index], thrusts[index],
                       volts[index], rate=rate, max_boundary_offset=offset)


def read_export(path: str | Path) -> dict:
    """Read an export file (CSV or JSON) back: ``start``, ``duration``, ``thrusts``, ``volts``, ``wrench``."""
    path = Path(path)
    text = path.read_text()
    if path.suffix.lower() == ".json":
        doc = json.loads(text)
        rows = doc["rows"]
        return {"start": np.array([r["start"] for r in rows]), "duration": np.array([r["duration"] for r in rows]),
                "thrusts": np.array([r["thrusts"] for r in rows]), "volts": np.array([r["volts"] for r in rows]),
                "wrench": np.array([[r["wrench"][n] for n in WRENCH_NAMES] for r in rows])}
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    reader = csv.DictReader(lines)
    rows = list(reader)
    col = lambda names: np.array([[float(r[n]) for n in names] for r in rows])  # noqa: E731
    return {"start": col(["start"])[:, 0], "duration": col(["duration"])[:, 0], "thrusts": col(THRUST_NAMES),
            "volts": col(VOLT_NAMES), "wrench": col(WRENCH_NAMES)}
