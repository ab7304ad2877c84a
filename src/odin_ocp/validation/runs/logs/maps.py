"""Map files: which topic or message, field and unit each run column comes from.

A map is YAML (docs/import.md)::

    kind: log_map
    name: bluerov_2016
    columns:
      pwm_1: {topic: /rovio/thrusters, field: data, index: 0}
      phi:   {topic: /sensor_fusion/states, field: data, index: 0, unit: rad}
      depth_pressure: {topic: /rovio/water_pressure/data, field: data, unit: Pa, rho: 1000, g: 9.82}

Each column's value is ``scale * converted + offset``, where ``converted`` is the raw value
turned from the map's ``unit`` into the unit the run file uses for that column (docs/spec.md
section 5: deg, deg/s, m, m/s, V, µs, N, N m); a pressure becomes a depth (m) with the
water density ``rho`` and gravity ``g`` given. An angle or a rate needs its ``unit`` (degrees
and radians differ 57-fold and both are common); any other column without one is taken as
already in the run's unit, and the listing says so. Columns the run format does not know are
kept under their own name (a depth from a second sensor, an earth-frame velocity).

A map may say, per topic, which time its messages get (``topics:``): the receive time (the
default), a stamp field of the message (``time: header.stamp``), or, for a fixed-rate source
whose messages arrive in bursts, its rate (``rate: 50``: re-timed onto a regular grid,
:mod:`.timing`). A topic is the same with or without its leading ``/``.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ....common.errors import MapFileError
from ....common.fileio import read_yaml

_MEASURED = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "voltage")
_WRENCH = ("F1", "F2", "F3", "tau1", "tau2", "tau3")
#: Input families: the column-name pattern of each, as in docs/spec.md section 5.
_NUMBERED = {"thrust": re.compile(r"^thrust_([1-9][0-9]*)$"), "volt": re.compile(r"^volt_([1-9][0-9]*)$"),
             "pwm": re.compile(r"^pwm_([1-9][0-9]*)$")}

#: quantity -> (the run file's unit, {unit a map may name: factor to the run file's unit}).
_QUANTITIES = {
    "angle": ("deg", {"deg": 1.0, "rad": 180.0 / math.pi, "cdeg": 0.01}),
    "rate": ("deg/s", {"deg/s": 1.0, "rad/s": 180.0 / math.pi, "mrad/s": 0.18 / math.pi, "cdeg/s": 0.01}),
    "length": ("m", {"m": 1.0, "cm": 0.01, "mm": 0.001}),
    "speed": ("m/s", {"m/s": 1.0, "cm/s": 0.01, "mm/s": 0.001}),
    "voltage": ("V", {"V": 1.0, "mV": 0.001, "cV": 0.01}),
    "pulse": ("us", {"us": 1.0, "µs": 1.0}),
    "force": ("N", {"N": 1.0}),
    "moment": ("N m", {"N m": 1.0, "Nm": 1.0}),
}
#: Pressures a map may give for a depth (factor to Pa).
_PRESSURES = {"Pa": 1.0, "hPa": 100.0, "mbar": 100.0, "kPa": 1000.0, "bar": 1e5}
_KEYS = ("topic", "message", "field", "index", "unit", "scale", "offset", "rho", "g", "surface_pressure",
         "where", "missing", "changes_only")
_TOPIC_KEYS = ("time", "rate")
#: A run column's name: one cell of the run file's CSV header (no comma, quote or unit bracket).
_COLUMN_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_FIELD_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def column_quantity(column: str) -> str | None:
    """The quantity a run column holds (``angle``, ``rate``...), None for a column the run format
    does not know (kept as read)."""
    if column in ("x", "y", "z"):
        return "length"
    if column in ("phi", "theta", "psi"):
        return "angle"
    if column in ("p", "q", "r"):
        return "rate"
    if column in ("u", "v", "w"):
        return "speed"
    if column == "voltage" or _NUMBERED["volt"].match(column):
        return "voltage"
    if _NUMBERED["pwm"].match(column):
        return "pulse"
    if _NUMBERED["thrust"].match(column) or column in ("F1", "F2", "F3"):
        return "force"
    if column in ("tau1", "tau2", "tau3"):
        return "moment"
    return None


def input_family(column: str) -> str | None:
    """``thrust``, ``volt``, ``pwm`` or ``wrench`` for an input column (held between samples), else None."""
    if column in _WRENCH:
        return "wrench"
    for family, pattern in _NUMBERED.items():
        if pattern.match(column):
            return family
    return None


def column_order(column: str) -> tuple[int, int, str]:
    """Sort key: measured channels in docs/spec.md order, then inputs by family and number, then the rest."""
    if column in _MEASURED:
        return 0, _MEASURED.index(column), ""
    family = input_family(column)
    if family == "wrench":
        return 2, _WRENCH.index(column), ""
    if family is not None:
        return 1, ("thrust", "volt", "pwm").index(family) * 10 ** 6 + int(column.rsplit("_", 1)[1]), ""
    return 3, 0, column


@dataclass(frozen=True)
class MappedColumn:
    """Where one run column comes from, and how its raw value becomes the run's unit.

    Attributes
    ----------
    column : str
        The run column (``phi``, ``pwm_3``, ``depth_pressure``).
    source : str
        The topic (bags, CSV files) or MAVLink message type (``ATTITUDE``, ``RCOU``).
    field : str
        Field of the message, dotted for nested ones (``data``, ``orientation.x``, ``roll``).
    index : int or None
        Element of an array field.
    unit : str or None
        Unit of the raw value (None: already in the run's unit).
    scale, offset : float
        ``value = scale * converted + offset``.
    rho, g, surface_pressure : float or None
        For a pressure: water density (kg/m^3), gravity (m/s^2), the pressure at the surface (Pa,
        0 for a gauge sensor).
    where : tuple of (field, value)
        Only messages whose fields hold these values (an ArduSub sensor instance ``I: 1``).
    missing : float or None
        A raw value that means "no sample" (65535 in ``SYS_STATUS.voltage_battery``).
    changes_only : bool
        Keep only the messages whose value differs from the message before: a sensor slower
        than its topic (a DVL at 6 Hz in a 15 Hz state message) repeats its last value, which
        is no new sample.
    """

    column: str
    source: str
    field: str
    index: int | None = None
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    rho: float | None = None
    g: float | None = None
    surface_pressure: float = 0.0
    where: tuple[tuple[str, Any], ...] = ()
    missing: float | None = None
    changes_only: bool = False

    @property
    def is_input(self) -> bool:
        return input_family(self.column) is not None

    def convert(self, raw: np.ndarray) -> np.ndarray:
        """The run-file values of raw samples (float array)."""
        raw = np.asarray(raw, float)
        if self.unit in _PRESSURES:
            value = (raw * _PRESSURES[self.unit] - self.surface_pressure) / (self.rho * self.g)
        elif self.unit is not None:
            value = raw * _factor(self.unit)
        else:
            value = raw
        if self.scale != 1.0:
            value = self.scale * value
        return value + self.offset if self.offset else value

    def describe(self) -> str:
        """``/sensor_fusion/states data[0] (rad -> deg)``, for the metadata and the listing."""
        text = f"{self.source} {self.field}" + (f"[{self.index}]" if self.index is not None else "")
        if self.where:
            text += " where " + " ".join(f"{k}={v}" for k, v in self.where)
        notes = []
        if self.unit in _PRESSURES:
            notes.append(f"{self.unit} -> m depth, rho {self.rho:g} kg/m^3, g {self.g:g} m/s^2"
                         + (f", surface {self.surface_pressure:g} Pa" if self.surface_pressure else ""))
        elif self.unit is not None:
            target = _QUANTITIES[_unit_quantity(self.unit)][0]
            if target != self.unit:
                notes.append(f"{self.unit} -> {target}")
        elif column_quantity(self.column) is not None:
            notes.append(f"no unit: taken as {_QUANTITIES[column_quantity(self.column)][0]}")
        else:
            notes.append("no unit: kept as logged")
        if self.scale != 1.0:
            notes.append("negated" if self.scale == -1.0 else f"x {self.scale:g}")
        if self.offset:
            notes.append(f"{self.offset:+g}")
        if self.changes_only:
            notes.append("changes only")
        return text + (f" ({', '.join(notes)})" if notes else "")


def _unit_quantity(unit: str) -> str | None:
    for quantity, (_, units) in _QUANTITIES.items():
        if unit in units:
            return quantity
    return None


def _factor(unit: str) -> float:
    return _QUANTITIES[_unit_quantity(unit)][1][unit]


@dataclass(frozen=True)
class TopicTime:
    """Which time one topic's messages get in the run (the map's ``topics:`` entry).

    Attributes
    ----------
    topic : str
    stamp : str or None
        A field of the message that holds its time (``header.stamp``: ns in a rostopic CSV, a
        ROS time in a bag); None for the receive time.
    rate : float or None
        Hz of a fixed-rate source: its messages are re-timed onto a regular grid (:mod:`.timing`).
    """

    topic: str
    stamp: str | None = None
    rate: float | None = None

    def describe(self) -> str:
        if self.stamp is not None:
            return f"{self.topic}: its messages' {self.stamp}"
        if self.rate is not None:
            return f"{self.topic}: receive times re-timed onto its {self.rate:g} Hz"
        return f"{self.topic}: receive time"


def same_topic(a: str, b: str) -> bool:
    """A topic is the same with or without its leading ``/`` (docs/spec.md section 13)."""
    return a.lstrip("/") == b.lstrip("/")


@dataclass
class LogMap:
    """A map: the run columns and their sources.

    Attributes
    ----------
    name : str
        The map's name for the metadata: its file name, or ``builtin-ardusub``.
    columns : dict
        Run column -> :class:`MappedColumn`, in the map's order.
    sha256 : str or None
        Of the map file.
    notes : dict
        Metadata lines the map adds to the run (which depth sensor the built-in map chose).
    times : dict
        Topic -> :class:`TopicTime`, for the topics whose time is not their receive time.
    """

    name: str
    columns: dict[str, MappedColumn]
    sha256: str | None = None
    notes: dict[str, str] = field(default_factory=dict)
    times: dict[str, TopicTime] = field(default_factory=dict)

    def topic_time(self, source: str) -> TopicTime | None:
        """The ``topics:`` entry of a column's source (with or without its leading ``/``), or None."""
        return next((t for name, t in self.times.items() if same_topic(name, source)), None)

    @property
    def commanded_by_wrench(self) -> bool:
        """The map's only input is a body wrench (F1..tau3): the run is commanded by it."""
        families = {input_family(c) for c in self.columns} - {None}
        return families == {"wrench"}

    @property
    def sources(self) -> list[str]:
        """The topics or messages the map reads, in the map's order."""
        return list(dict.fromkeys(c.source for c in self.columns.values()))

    def inputs(self) -> list[str]:
        return [name for name, c in self.columns.items() if c.is_input]


def load_map(path: str | Path) -> LogMap:
    """Read and check a map file.

    Raises
    ------
    MapFileError
        One line naming the file and the field (``map.yaml: columns.phi.index: ...``).
    """
    path = Path(path)
    document = read_yaml(path, MapFileError, "log map")
    if not isinstance(document, dict):
        raise MapFileError(f"{path}: a log map is a mapping with 'columns' (docs/import.md)")
    unknown = sorted(set(document) - {"kind", "name", "description", "topics", "columns"})
    if unknown:
        raise MapFileError(f"{path}: unknown field '{unknown[0]}' (expected kind, name, description, topics, "
                           "columns)")
    if document.get("kind", "log_map") != "log_map":
        raise MapFileError(f"{path}: field 'kind' is {document['kind']!r}, a log map has kind: log_map")
    columns = document.get("columns")
    if not isinstance(columns, dict) or not columns:
        raise MapFileError(f"{path}: field 'columns' must map run columns to their sources "
                           "(e.g. phi: {topic: /imu, field: data, index: 0, unit: rad})")
    mapped = {str(name): _column(path, str(name), entry) for name, entry in columns.items()}
    check_columns(path, mapped)
    times = _topic_times(path, document.get("topics", {}), mapped)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return LogMap(name=path.name, columns=mapped, sha256=digest, times=times)


def _topic_times(path: Path, topics: Any, columns: dict[str, MappedColumn]) -> dict[str, TopicTime]:
    """The map's ``topics:``: per topic, a stamp field or a fixed rate."""
    if not isinstance(topics, dict):
        raise MapFileError(f"{path}: field 'topics' must map topics to their time, e.g. "
                           "{navigation_state: {time: header.stamp}, wrench: {rate: 50}}")
    times = {}
    for topic, entry in topics.items():
        here = f"{path}: topics.{topic}"
        topic = str(topic).strip()
        if not isinstance(entry, dict):
            raise MapFileError(f"{here}: must be a mapping such as {{time: header.stamp}} or {{rate: 50}}")
        unknown = sorted(set(entry) - set(_TOPIC_KEYS))
        if unknown:
            raise MapFileError(f"{here}: unknown key '{unknown[0]}' (expected {', '.join(_TOPIC_KEYS)})")
        if not any(same_topic(topic, c.source) for c in columns.values()):
            raise MapFileError(f"{here}: no column of the map reads this topic")
        time = entry.get("time", "receive")
        if not isinstance(time, str) or not (time == "receive" or _FIELD_PATH.fullmatch(time.removeprefix("field."))):
            raise MapFileError(f"{here}.time: must be 'receive' or a stamp field of the message (header.stamp), "
                               f"got {time!r}")
        stamp = None if time == "receive" else time.removeprefix("field.")
        rate = None
        if "rate" in entry:
            rate = _number(here, "rate", entry["rate"])
            if not rate > 0:
                raise MapFileError(f"{here}.rate: must be the source's rate in Hz, above 0, got {entry['rate']!r}")
            if stamp is not None:
                raise MapFileError(f"{here}: give time: {stamp} or rate: {rate:g}, not both (a stamped message "
                                   "keeps its stamp; a rate re-times receive times)")
        if stamp is not None or rate is not None:
            times[topic] = TopicTime(topic, stamp, rate)
    return times


def check_columns(where: Path | str, columns: dict[str, MappedColumn]) -> None:
    """A map must give one complete input family or more, and a measured column.

    Raises
    ------
    MapFileError
        Naming the missing column.
    """
    numbered: dict[str, list[int]] = {}
    for name in columns:
        family = input_family(name)
        if family in _NUMBERED:
            numbered.setdefault(family, []).append(int(name.rsplit("_", 1)[1]))
    for family, numbers in numbered.items():
        gaps = sorted(set(range(1, max(numbers) + 1)) - set(numbers))
        if gaps:
            raise MapFileError(f"{where}: field 'columns': {family}_{gaps[0]} is missing "
                               f"(the map gives {family}_1..{family}_{max(numbers)} but not all of them)")
    if not any(input_family(n) for n in columns):
        raise MapFileError(f"{where}: field 'columns': no input column (need thrust_i, volt_i, pwm_i "
                           "or F1..tau3: the run's commands)")
    families = {input_family(n) for n in columns} - {None}
    missing = [c for c in _WRENCH if c not in columns]
    if families == {"wrench"} and missing:
        raise MapFileError(f"{where}: field 'columns': {missing[0]} is missing (the map's only input is the "
                           f"wrench, which then commands the run: give all of F1..tau3, a component left out "
                           "would be taken as 0)")
    if not any(n in _MEASURED for n in columns):
        raise MapFileError(f"{where}: field 'columns': no measured column (need one of {', '.join(_MEASURED)})")


def _column(path: Path, name: str, entry: Any) -> MappedColumn:
    here = f"{path}: columns.{name}"
    if name == "t":
        raise MapFileError(f"{here}: t is the run's time, made from the log's stamps; it is not mapped")
    if not _COLUMN_NAME.match(name):
        raise MapFileError(f"{path}: columns: {name!r} is not a run column name (letters, digits, _ . -, "
                           "starting with a letter: it is a cell of the run file's CSV header)")
    if not isinstance(entry, dict):
        raise MapFileError(f"{here}: must be a mapping such as {{topic: /imu, field: data, index: 0}}")
    unknown = sorted(set(entry) - set(_KEYS))
    if unknown:
        raise MapFileError(f"{here}: unknown key '{unknown[0]}' (expected {', '.join(_KEYS)})")
    if ("topic" in entry) == ("message" in entry):
        raise MapFileError(f"{here}: give its source as topic (a bag or CSV) or message (a MAVLink log), "
                           "one of them")
    source = entry.get("topic", entry.get("message"))
    if not isinstance(source, str) or not source.strip():
        raise MapFileError(f"{here}.{'topic' if 'topic' in entry else 'message'}: must be a name, got {source!r}")
    field_name = entry.get("field")
    if not isinstance(field_name, str) or not _FIELD_PATH.fullmatch(field_name):
        raise MapFileError(f"{here}.field: must be a field name (data, orientation.x, roll), got {field_name!r}")
    index = entry.get("index")
    if index is not None and (isinstance(index, bool) or not isinstance(index, int) or index < 0):
        raise MapFileError(f"{here}.index: must be a whole number >= 0, got {index!r}")
    numbers = {key: _number(here, key, entry[key]) for key in ("scale", "offset", "rho", "g", "surface_pressure",
                                                                "missing") if key in entry}
    if numbers.get("scale") == 0:
        raise MapFileError(f"{here}.scale: must not be 0 (every sample of {name} would read 0)")
    unit = entry.get("unit")
    quantity = column_quantity(name)
    if unit is None and quantity in ("angle", "rate"):
        units = ", ".join(_QUANTITIES[quantity][1])
        raise MapFileError(f"{here}.unit: give the unit the log holds {name} in ({units}): degrees and radians "
                           "differ 57-fold, and a map without the unit would guess")
    changes_only = entry.get("changes_only", False)
    if not isinstance(changes_only, bool):
        raise MapFileError(f"{here}.changes_only: must be true or false, got {changes_only!r}")
    if unit is not None:
        unit = str(unit)
        if unit in _PRESSURES:
            if quantity not in (None, "length"):
                raise MapFileError(f"{here}.unit: '{unit}' is a pressure, which gives a depth in m; "
                                   f"{name} is in {_QUANTITIES[quantity][0]}")
            for key in ("rho", "g"):
                if key not in numbers or not numbers[key] > 0:
                    raise MapFileError(f"{here}.{key}: a pressure in {unit} needs rho (kg/m^3) and g (m/s^2) "
                                       "above zero to give a depth")
        else:
            have = _unit_quantity(unit)
            if have is None:
                known = sorted({u for _, units in _QUANTITIES.values() for u in units} | set(_PRESSURES))
                raise MapFileError(f"{here}.unit: unknown unit '{unit}' (known: {', '.join(known)})")
            if quantity is not None and have != quantity:
                raise MapFileError(f"{here}.unit: '{unit}' is not a unit of {name}, which is in "
                                   f"{_QUANTITIES[quantity][0]}")
    where = entry.get("where", {})
    if not isinstance(where, dict) or not all(isinstance(v, (int, float, str)) for v in where.values()):
        raise MapFileError(f"{here}.where: must map fields to values, e.g. {{I: 0}}")
    return MappedColumn(column=name, source=source.strip(), field=field_name, index=index, unit=unit,
                        scale=numbers.get("scale", 1.0), offset=numbers.get("offset", 0.0),
                        rho=numbers.get("rho"), g=numbers.get("g"),
                        surface_pressure=numbers.get("surface_pressure", 0.0),
                        where=tuple((str(k), v) for k, v in where.items()), missing=numbers.get("missing"),
                        changes_only=changes_only)


def _number(here: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MapFileError(f"{here}.{key}: must be a finite number, got {value!r}")
    return float(value)
