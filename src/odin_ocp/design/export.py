"""Export a schedule as the file a vehicle operator uploads.

Per arc (or per control tick at a given rate): the start time, the duration, the
body wrench, the thrust of every thruster, the thruster voltages from the inverse of
each thruster's voltage-to-thrust table (vehicles that have such tables, like ODIN) and,
at a supply voltage ``voltage``, the PWM pulse widths from the thrusters' command tables
(docs/spec.md section 12; vehicles with T200-like tables, like the BlueROV2 Heavy). A
schedule beyond a thruster's limit, outside its table, or beyond what its command table
gives at that voltage is refused with the arc and the thruster named.

CSV layout (``docs/export.md``)::

    # schedule: surge_pure_4m_schedule
    # vehicle: ODIN
    # rate: per arc
    arc,start,duration,F1,F2,F3,tau1,tau2,tau3,thrust_1,...,thrust_8,volt_1,...,volt_8
    1,0,15.030366,15,0,6.5445,0,0,0,-5.30,...

With ``rate`` the rows are ticks (column ``tick`` instead of ``arc``) of ``1/rate`` s
each. Every arc boundary moves to the nearest tick (each tick holds the command in force
at its midpoint), so a switch moves by at most half a tick; ``max_boundary_offset`` is
the largest such move, measured on the rows written. An arc shorter than half a tick may
vanish from the ticks; such arcs are listed in ``dropped_arcs`` (and the command warns).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..common.errors import ScheduleError, ThrusterTableError
from ..model.schedule import Schedule
from ..model.thrusters import (WRENCH_NAMES, check_thrust_limits, pwm_names, single_curve_tables, thrust_names,
                               thrust_to_pwm, thrust_to_volts, thrusts_to_wrench, volt_names)
from ..model.vehicle import Vehicle

#: Most rows a per-tick export writes (a rate beyond this is a mistake, not a schedule).
MAX_TICKS = 1_000_000


@dataclass
class ExportTable:
    """Rows of an export.

    Attributes
    ----------
    kind : {"arc", "tick"}
    start, duration : numpy.ndarray (rows,)
    wrench : numpy.ndarray (rows, 6)
    thrusts : numpy.ndarray (rows, n)
    volts : numpy.ndarray (rows, n) or None
        Thruster voltages (vehicles with voltage-to-thrust tables).
    pwm : numpy.ndarray (rows, n) or None
        PWM pulse widths at ``voltage``, µs (when a supply voltage was given).
    voltage : float or None
        Supply voltage of the PWM columns, V (None with single measured curves at no stated voltage).
    rate : float or None
    max_boundary_offset : float
        Largest distance an arc boundary moved to fall on a tick (0 per arc), s.
    dropped_arcs : list of (int, float)
        Arcs (number, duration s) that no tick holds (per tick only).
    thruster_delay : float or None
        The thruster delay the schedule's commands were advanced for, s (its
        ``delay_compensation``); None when it was not.
    """

    schedule_name: str
    vehicle_name: str
    kind: str
    start: np.ndarray
    duration: np.ndarray
    wrench: np.ndarray
    thrusts: np.ndarray
    volts: np.ndarray | None = None
    rate: float | None = None
    max_boundary_offset: float = 0.0
    pwm: np.ndarray | None = None
    voltage: float | None = None
    dropped_arcs: list = field(default_factory=list)
    thruster_delay: float | None = None

    @property
    def columns(self) -> list[str]:
        n = self.thrusts.shape[1]
        columns = [self.kind, "start", "duration", *WRENCH_NAMES, *thrust_names(n)]
        if self.volts is not None:
            columns += volt_names(n)
        if self.pwm is not None:
            columns += pwm_names(n)
        return columns

    def _blocks(self) -> list[np.ndarray]:
        blocks = [self.wrench, self.thrusts]
        return blocks + [b for b in (self.volts, self.pwm) if b is not None]

    def to_csv(self) -> str:
        buffer = io.StringIO()
        buffer.write(f"# schedule: {self.schedule_name}\n# vehicle: {self.vehicle_name}\n")
        buffer.write(f"# rate: {'per arc' if self.rate is None else f'{self.rate:g} Hz'}\n")
        buffer.write(f"# max_boundary_offset: {self.max_boundary_offset:.6g} s\n")
        if self.dropped_arcs:
            listed = ", ".join(f"{k} ({d:.4g} s)" for k, d in self.dropped_arcs)
            buffer.write(f"# dropped_arcs: {listed}\n")
        if self.pwm is not None and self.voltage is not None:
            buffer.write(f"# supply_voltage: {self.voltage:g} V\n")
        elif self.pwm is not None:
            buffer.write("# supply_voltage: not stated (single measured thrust curves)\n")
        if self.thruster_delay:
            buffer.write(f"# delay_compensation: every command sent {self.thruster_delay:g} s early "
                         f"(thruster_delay.d = {self.thruster_delay:g} s)\n")
        units = ["s", "N", "N m"] + (["V"] if self.volts is not None else []) + (["us"] if self.pwm is not None else [])
        buffer.write(f"# units: {', '.join(units)}\n")
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        blocks = self._blocks()
        for i in range(len(self.start)):
            writer.writerow([i + 1, _fmt(self.start[i]), _fmt(self.duration[i]),
                             *(_fmt(v) for block in blocks for v in block[i])])
        return buffer.getvalue()

    def to_json(self) -> str:
        rows = []
        for i in range(len(self.start)):
            row = {self.kind: i + 1, "start": float(self.start[i]), "duration": float(self.duration[i]),
                   "wrench": dict(zip(WRENCH_NAMES, map(float, self.wrench[i]))),
                   "thrusts": [float(v) for v in self.thrusts[i]]}
            if self.volts is not None:
                row["volts"] = [float(v) for v in self.volts[i]]
            if self.pwm is not None:
                row["pwm"] = [float(v) for v in self.pwm[i]]
            rows.append(row)
        units = {"time": "s", "force": "N", "moment": "N m"}
        if self.volts is not None:
            units["voltage"] = "V"
        if self.pwm is not None:
            units["pwm"] = "us"
        document = {"schedule": self.schedule_name, "vehicle": self.vehicle_name, "rate": self.rate,
                    "max_boundary_offset": self.max_boundary_offset,
                    "dropped_arcs": [{"arc": k, "duration": d} for k, d in self.dropped_arcs]}
        if self.pwm is not None:
            document["supply_voltage"] = self.voltage    # null: single curves at no stated voltage
        if self.thruster_delay:
            document["delay_compensation"] = {"thruster_delay": self.thruster_delay}
        document.update({"units": units, "rows": rows})
        return json.dumps(document, indent=2) + "\n"

    def save(self, path: str | Path, fmt: str | None = None) -> Path:
        from ..common.fileio import write_text

        path = Path(path)
        fmt = fmt or ("json" if path.suffix.lower() == ".json" else "csv")
        return write_text(path, self.to_json() if fmt == "json" else self.to_csv())


def _fmt(value: float) -> str:
    return repr(float(value)) if abs(value) > 1e-12 else "0"


def export_schedule(schedule: Schedule, vehicle: Vehicle, rate: float | None = None,
                    voltage: float | None = None) -> ExportTable:
    """Export table of a schedule (per arc, or per tick at ``rate`` Hz).

    Parameters
    ----------
    schedule : Schedule
    vehicle : Vehicle
    rate : float, optional
        Control rate, Hz: one row per tick instead of one per arc.
    voltage : float, optional
        Supply voltage, V: add the PWM pulse widths from the vehicle's command tables. A
        vehicle whose tables are single measured curves gets them without one (a voltage
        must then be the curves' stated one; none when they state none).

    Raises
    ------
    ScheduleError
        An arc asks a thruster for more than its limit (arc and thruster named), or a bad rate.
    ThrusterTableError
        A thrust lies outside a thruster's table, or beyond what its command table gives at
        ``voltage`` (arc and thruster named); the vehicle has no command tables.
    """
    single = single_curve_tables(vehicle)
    if voltage is not None:
        if not vehicle.command_tables:
            raise ThrusterTableError(f"vehicle {vehicle.name} has no PWM command tables (thrusters.commands): "
                                     "export without --voltage")
        _check_voltage(vehicle, voltage)
    thrusts = schedule.thrusts(vehicle)
    try:
        check_thrust_limits(vehicle, thrusts, what="arc")
    except ScheduleError as exc:
        raise ScheduleError(f"schedule '{schedule.name}': {exc}") from None
    volts = _per_arc(schedule, thrusts, lambda row: thrust_to_volts(vehicle, row)) if vehicle.thruster_tables else None
    pwm = None
    if voltage is not None or single:
        pwm = _per_arc(schedule, thrusts, lambda row: thrust_to_pwm(vehicle, row, voltage))
    wrench = thrusts_to_wrench(vehicle, thrusts)
    delay = schedule.compensated_delay or None
    if rate is None:
        return ExportTable(schedule.name, vehicle.name, "arc", schedule.start_times, schedule.durations,
                           wrench, thrusts, volts, pwm=pwm, voltage=voltage, thruster_delay=delay)
    starts, durations, index = tick_rows(schedule, rate)
    offset, dropped = boundary_moves(schedule, starts, index)
    pick = (lambda block: None if block is None else block[index])  # noqa: E731
    return ExportTable(schedule.name, vehicle.name, "tick", starts, durations, wrench[index], thrusts[index],
                       pick(volts), rate=rate, max_boundary_offset=offset, pwm=pick(pwm), voltage=voltage,
                       dropped_arcs=dropped, thruster_delay=delay)


def _per_arc(schedule: Schedule, thrusts: np.ndarray, convert) -> np.ndarray:
    out = np.empty_like(thrusts)
    for k, row in enumerate(thrusts, start=1):
        try:
            out[k - 1] = convert(row)
        except ThrusterTableError as exc:
            raise ThrusterTableError(f"schedule '{schedule.name}': arc {k}: {exc}") from None
    return out


def _check_voltage(vehicle: Vehicle, voltage: float) -> None:
    if single_curve_tables(vehicle):
        stated = {t.stated_voltage for t in vehicle.command_tables}
        if stated == {None}:
            raise ThrusterTableError(f"vehicle {vehicle.name}'s command tables are single measured curves at no "
                                     f"stated supply voltage: export without --voltage (got {voltage:g} V)")
        if any(s is None or abs(s - voltage) > 1e-9 for s in stated):
            shown = ", ".join(sorted(f"{s:g} V" for s in stated if s is not None))
            raise ThrusterTableError(f"vehicle {vehicle.name}'s command tables are single measured curves at "
                                     f"{shown}: export at that voltage or without --voltage (got {voltage:g} V)")
        return
    lows = [t.voltages[0] for t in vehicle.command_tables]
    highs = [t.voltages[-1] for t in vehicle.command_tables]
    if not (math.isfinite(voltage) and max(lows) - 1e-9 <= voltage <= min(highs) + 1e-9):
        raise ThrusterTableError(f"supply voltage {voltage:g} V is outside vehicle {vehicle.name}'s command tables "
                                 f"({max(lows):g} V .. {min(highs):g} V)")


def tick_rows(schedule: Schedule, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tick starts, durations and the arc each tick holds (the arc in force at its midpoint).

    Raises
    ------
    ScheduleError
        The rate is not a positive number, or gives more than :data:`MAX_TICKS` rows.
    """
    if isinstance(rate, bool) or not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise ScheduleError(f"export rate must be a positive number of Hz, got {rate!r}")
    tick = 1.0 / rate
    total = schedule.total_duration
    ticks = total / tick
    if ticks > MAX_TICKS:
        raise ScheduleError(f"export rate {rate:g} Hz gives {ticks:.3g} rows for {total:g} s "
                            f"(at most {MAX_TICKS:,}); use a lower --rate")
    n = max(1, int(math.ceil(ticks - 1e-9)))
    starts = np.arange(n) * tick
    durations = np.minimum(tick, total - starts)
    edges = np.cumsum(schedule.durations)
    middle = starts + durations / 2
    index = np.minimum(np.searchsorted(edges, middle, side="right"), len(schedule.arcs) - 1)
    return starts, durations, index


def boundary_moves(schedule: Schedule, starts: np.ndarray, index: np.ndarray) -> tuple[float, list]:
    """Largest move of an arc boundary in the tick rows, s, and the arcs no tick holds.

    The boundary after arc k lands where the rows first hold a later arc (the end of the
    schedule if none does).
    """
    total = schedule.total_duration
    edges = np.cumsum(schedule.durations)[:-1]
    moves = []
    for k, boundary in enumerate(edges):
        later = np.flatnonzero(index > k)
        landed = starts[later[0]] if len(later) else total
        moves.append(abs(landed - boundary))
    held = set(int(i) for i in index)
    dropped = [(k + 1, float(arc.duration)) for k, arc in enumerate(schedule.arcs)
               if k not in held and arc.duration > 0]
    return (float(max(moves)) if moves else 0.0), dropped


def read_export(path: str | Path) -> dict:
    """Read an export file (CSV or JSON) back.

    Returns ``start``, ``duration``, ``thrusts``, ``wrench`` and, where the file has them,
    ``volts``, ``pwm`` and ``supply_voltage`` (None otherwise).
    """
    path = Path(path)
    text = path.read_text()
    if path.suffix.lower() == ".json":
        doc = json.loads(text)
        rows = doc["rows"]
        optional = {key: (np.array([r[key] for r in rows]) if rows and key in rows[0] else None)
                    for key in ("volts", "pwm")}
        return {"start": np.array([r["start"] for r in rows]), "duration": np.array([r["duration"] for r in rows]),
                "thrusts": np.array([r["thrusts"] for r in rows]),
                "wrench": np.array([[r["wrench"][n] for n in WRENCH_NAMES] for r in rows]),
                "supply_voltage": doc.get("supply_voltage"), **optional}
    meta = {}
    for line in text.splitlines():
        if line.startswith("#"):
            key, _, value = line[1:].partition(":")
            meta[key.strip()] = value.strip()
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    rows = list(csv.DictReader(lines))
    header = lines[0].split(",") if lines else []
    col = lambda names: np.array([[float(r[n]) for n in names] for r in rows])  # noqa: E731
    n = sum(1 for h in header if h.startswith("thrust_"))
    optional = {key: (col(names) if names[0] in header else None)
                for key, names in (("volts", volt_names(n)), ("pwm", pwm_names(n)))}
    voltage = meta.get("supply_voltage")
    voltage = voltage if voltage and voltage.split()[0] != "not" else None
    return {"start": col(["start"])[:, 0], "duration": col(["duration"])[:, 0], "thrusts": col(thrust_names(n)),
            "wrench": col(WRENCH_NAMES), "supply_voltage": float(voltage.split()[0]) if voltage else None,
            **optional}
