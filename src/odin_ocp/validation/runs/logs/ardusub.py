"""The built-in map for ArduSub logs: no map file needed for a dataflash or telemetry log.

========================  =============================================  ==========================================
run column                dataflash (``.BIN``)                           telemetry (``.tlog``)
========================  =============================================  ==========================================
``pwm_1`` .. ``pwm_n``    ``RCOU`` ``C<k>``                              ``SERVO_OUTPUT_RAW`` ``servo<k>_raw``
``phi theta psi`` (deg)   ``ATT`` ``Roll Pitch Yaw`` (deg)               ``ATTITUDE`` ``roll pitch yaw`` (rad)
``p q r`` (deg/s)         ``IMU`` ``GyrX GyrY GyrZ`` (rad/s), first IMU  ``ATTITUDE`` ``rollspeed ...`` (rad/s)
``z`` (m, down)           ``BARO`` ``Alt`` of the primary sensor,        the primary ``SCALED_PRESSURE``, else
                          negated                                        ``LOCAL_POSITION_NED z``, else ``VFR_HUD``
``voltage`` (V)           ``BAT`` ``Volt`` (first battery)               ``SYS_STATUS`` ``voltage_battery`` (mV)
``x y`` (m)               --                                             ``LOCAL_POSITION_NED x y``
========================  =============================================  ==========================================

Which output drives thruster i: the output k whose ``SERVOk_FUNCTION`` parameter is Motor i
(33-40 for motors 1-8, 82-85 for 9-12), as ArduSub itself assigns them; n is the number of
motors the parameters assign, and a ``--vehicle`` with another thruster count is refused (a
motor left out would be a thruster the run does not record). A log
without those parameters drives thruster i from output i, and n is then the number of leading
outputs that carry a pulse (non-zero) in every message.

The EKF's earth-frame velocity (``LOCAL_POSITION_NED vx vy vz``) is kept under those names,
not turned into body velocities u v w: rotating it would need the attitude at the velocity's
own times (a resampled measurement), and an estimate from the EKF is not the DVL measurement
that u v w stand for.
"""

from __future__ import annotations

import numpy as np

from ....common.errors import LogFileError
from .maps import LogMap, MappedColumn
from .sources import OpenedLog

NAME = "builtin-ardusub"
#: ArduPilot's SERVOn_FUNCTION values of Motor1..Motor12.
MOTOR_FUNCTIONS = tuple(range(33, 41)) + tuple(range(82, 86))
#: Gravity ArduPilot's barometer code uses to turn pressure into depth, m/s^2.
ARDUPILOT_GRAVITY = 9.80665
#: SYS_STATUS.voltage_battery when the battery is not measured (UINT16_MAX).
_UNKNOWN_VOLTAGE = 65535


def builtin_map(log: OpenedLog, thrusters: int | None = None) -> LogMap:
    """The built-in ArduSub map for this log (its messages and parameters decide the sources).

    Parameters
    ----------
    log : OpenedLog
        A dataflash or telemetry log.
    thrusters : int, optional
        The vehicle's thruster count (``--vehicle``).

    Raises
    ------
    LogFileError
        When the log does not hold the commands, or assigns another number of motors than the vehicle
        has thrusters.
    """
    dataflash = log.kind.key == "dataflash"
    command = "RCOU" if dataflash else "SERVO_OUTPUT_RAW"
    if command not in log.counts:
        raise LogFileError(f"{log.path}: no message {command} in the log: the built-in ArduSub map takes the "
                           "thruster commands from it (give a --map naming where they are)")
    outputs, how = _motor_outputs(log, command, thrusters, dataflash)
    channel = (lambda k: f"C{k}") if dataflash else (lambda k: f"servo{k}_raw")
    columns: dict[str, MappedColumn] = {}
    where = () if dataflash else (("port", 0),)
    for i, k in enumerate(outputs, start=1):
        columns[f"pwm_{i}"] = MappedColumn(f"pwm_{i}", command, channel(k), unit="us", where=where)
    notes = {"thrusters": f"{len(outputs)}, {how}"}
    if dataflash:
        _dataflash_channels(log, columns, notes)
    else:
        _telemetry_channels(log, columns, notes)
    return LogMap(name=NAME, columns=columns, notes=notes)


def _motor_outputs(log: OpenedLog, command: str, thrusters: int | None, dataflash: bool) -> tuple[list[int], str]:
    """The output driving each thruster (1-based), and the rule that chose them, in words."""
    functions = {}
    for name, value in log.parameters.items():
        if name.startswith("SERVO") and name.endswith("_FUNCTION") and name[5:-9].isdigit():
            functions[int(value)] = int(name[5:-9])
    assigned = []
    for function in MOTOR_FUNCTIONS:
        if function not in functions:
            break
        assigned.append(functions[function])
    if assigned:
        if thrusters is not None and thrusters > len(assigned):
            raise LogFileError(f"{log.path}: the vehicle has {thrusters} thrusters but the log's SERVOn_FUNCTION "
                               f"parameters assign motors 1..{len(assigned)} only")
        if thrusters is not None and thrusters < len(assigned):
            raise LogFileError(f"{log.path}: the log's SERVOn_FUNCTION parameters assign motors 1..{len(assigned)} "
                               f"but the vehicle has {thrusters} thrusters: the run would drop motors "
                               f"{thrusters + 1}..{len(assigned)} (give the vehicle the log was made with)")
        outputs = assigned
        pairs = ", ".join(f"{i} on output {k}" for i, k in enumerate(outputs, start=1))
        return outputs, f"motors {pairs} (the log's SERVOn_FUNCTION parameters)"
    if thrusters:
        return list(range(1, thrusters + 1)), "outputs 1..n as the vehicle's n thrusters (the log holds no " \
                                              "SERVOn_FUNCTION parameters)"
    prefix = "C" if dataflash else "servo"
    suffix = "" if dataflash else "_raw"
    fields = {f"{prefix}{k}{suffix}" for k in range(1, 17)}
    data = log.read({command: fields | ({"port"} if not dataflash else set())}, progress=False)[command]
    leading = 0
    for k in range(1, 17):
        values = data.fields.get(f"{prefix}{k}{suffix}")
        if values is None or not len(data.stamps) or not np.all(np.asarray(values, float) != 0):
            break
        leading = k
    if not leading:
        raise LogFileError(f"{log.path}: {command}: no output carries a pulse in every message, so the built-in "
                           "map finds no thruster (give --vehicle or a --map)")
    return list(range(1, leading + 1)), "the leading outputs that carry a pulse in every message (no " \
                                        "SERVOn_FUNCTION parameters in the log)"


def _dataflash_channels(log: OpenedLog, columns: dict, notes: dict) -> None:
    if "ATT" in log.counts:
        for column, name in (("phi", "Roll"), ("theta", "Pitch"), ("psi", "Yaw")):
            columns[column] = MappedColumn(column, "ATT", name, unit="deg")
    if "IMU" in log.counts:
        imu = (("I", 0),) if _has_instances(log, "IMU") else ()
        for column, name in (("p", "GyrX"), ("q", "GyrY"), ("r", "GyrZ")):
            columns[column] = MappedColumn(column, "IMU", name, unit="rad/s", where=imu)
    if "BARO" in log.counts:
        primary = int(log.parameters.get("BARO_PRIMARY", 0))
        baro = (("I", primary),) if _has_instances(log, "BARO") else ()
        columns["z"] = MappedColumn("z", "BARO", "Alt", unit="m", scale=-1.0, where=baro)
        notes["depth_source"] = f"BARO Alt of sensor {primary} (BARO_PRIMARY), negated"
    battery = "BAT" if "BAT" in log.counts else "CURR" if "CURR" in log.counts else None
    if battery:
        where = (("Instance", 0),) if battery == "BAT" and _has_instances(log, "BAT", "Instance") else ()
        columns["voltage"] = MappedColumn("voltage", battery, "Volt", unit="V", where=where)


def _has_instances(log: OpenedLog, message: str, field: str = "I") -> bool:
    """Whether a dataflash message has an instance field (newer logs; older ones log IMU2, BARO2)."""
    return field in log.message_fields.get(message, ())


def _telemetry_channels(log: OpenedLog, columns: dict, notes: dict) -> None:
    if "ATTITUDE" in log.counts:
        for column, name in (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw"), ("p", "rollspeed"),
                             ("q", "pitchspeed"), ("r", "yawspeed")):
            unit = "rad" if column in ("phi", "theta", "psi") else "rad/s"
            columns[column] = MappedColumn(column, "ATTITUDE", name, unit=unit)
    position = "LOCAL_POSITION_NED" in log.counts
    depth = _telemetry_depth(log, position)
    if depth is not None:
        columns["z"], notes["depth_source"] = depth
    if position:
        for column in ("x", "y"):
            columns[column] = MappedColumn(column, "LOCAL_POSITION_NED", column, unit="m")
        for column in ("vx", "vy", "vz"):
            columns[column] = MappedColumn(column, "LOCAL_POSITION_NED", column, unit="m/s")
        notes["position_source"] = ("LOCAL_POSITION_NED x y (the EKF's estimate); its earth-frame velocity is "
                                    "kept as vx vy vz, not rotated into u v w")
    if "SYS_STATUS" in log.counts:
        columns["voltage"] = MappedColumn("voltage", "SYS_STATUS", "voltage_battery", unit="mV",
                                          missing=_UNKNOWN_VOLTAGE)


def _telemetry_depth(log: OpenedLog, position: bool) -> tuple[MappedColumn, str] | None:
    primary = int(log.parameters.get("BARO_PRIMARY", 0))
    message = "SCALED_PRESSURE" + ("" if primary == 0 else str(primary + 1))
    ground = log.parameters.get(f"BARO{primary + 1}_GND_PRESS")
    if message in log.counts and ground:
        density = 1000.0 * log.parameters.get("BARO_SPEC_GRAV", 1.0)
        column = MappedColumn("z", message, "press_abs", unit="hPa", rho=density, g=ARDUPILOT_GRAVITY,
                              surface_pressure=ground)
        return column, (f"{message} press_abs (sensor {primary}, BARO_PRIMARY) less BARO{primary + 1}_GND_PRESS "
                        f"{ground:g} Pa, over rho {density:g} kg/m^3 (BARO_SPEC_GRAV) and g {ARDUPILOT_GRAVITY} m/s^2")
    if position:
        return MappedColumn("z", "LOCAL_POSITION_NED", "z", unit="m"), "LOCAL_POSITION_NED z (the EKF's estimate)"
    if "VFR_HUD" in log.counts:
        return MappedColumn("z", "VFR_HUD", "alt", unit="m", scale=-1.0), "VFR_HUD alt, negated"
    return None
