"""Small logs written by the tests themselves: ROS 1 and ROS 2 bags (rosbags), telemetry logs
(pymavlink frames after 8-byte receive stamps), rostopic echo -p CSV files.

Every fixture knows its own numbers, so a test can check the imported run against them:
``T0`` is the Unix time of the first message, stamps are whole nanoseconds.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

#: Unix time (ns) of the first message of every fixture log: 2023-11-14T22:13:20Z.
T0 = 1_700_000_000 * 10 ** 9
MS = 10 ** 6
#: A rostopic CSV's state messages (100 Hz for 1.5 s) and its three thruster commands, Unix ns.
STATES = [T0 + k * 10 * MS for k in range(150)]
COMMANDS = [T0 + (50 + 500 * k) * MS for k in range(3)]


def typestores():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC), get_typestore(Stores.ROS2_HUMBLE)


def multiarray(store, kind: str, values):
    """A std_msgs ``UInt16MultiArray`` or ``Float64MultiArray`` (``kind``: ``UInt16`` or ``Float64``)."""
    layout = store.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    dtype = np.uint16 if kind == "UInt16" else np.float64
    return store.types[f"std_msgs/msg/{kind}MultiArray"](layout=layout, data=np.asarray(values, dtype))


def pool_messages(store, states_length: int = 10, nan_at: int | None = None, duplicate_at: int | None = None,
                  commands: bool = True):
    """The messages of the standard fixture run, as ``{topic: (msgtype, [(stamp ns, message)])}``.

    ``/state`` (Float64MultiArray) at 100 Hz from T0 for 1.5 s: data[0] = 0.1 (t - T0) rad (roll),
    data[3] = 0.2 rad/s (p), data[9] = 1 + t/10 m (depth); ``/thrusters`` (UInt16MultiArray, six
    PWM) at T0 + 50, 550 and 1050 ms: 1500 + 100 k + i for thruster i; ``/pressure`` (Float32) at 10 Hz
    from T0 + 25 ms: 9810 (1 + t) Pa.
    """
    states = []
    for k in range(150):
        stamp = T0 + k * 10 * MS
        seconds = k * 0.01
        data = np.zeros(states_length)
        data[0] = 0.1 * seconds
        if states_length > 3:
            data[3] = 0.2
        if states_length > 9:
            data[9] = 1.0 + seconds / 10
        if nan_at == k:
            data[0] = np.nan
        states.append((stamp, multiarray(store, "Float64", data)))
        if duplicate_at == k:
            states.append((stamp, multiarray(store, "Float64", data)))
    thrusters = [(T0 + (50 + 500 * k) * MS, multiarray(store, "UInt16", [1500 + 100 * k + i for i in range(1, 7)]))
                 for k in range(3)] if commands else []
    pressure = [(T0 + (25 + 100 * k) * MS, store.types["std_msgs/msg/Float32"](data=9810.0 * (1 + 0.1 * k)))
                for k in range(15)]
    return {"/state": ("std_msgs/msg/Float64MultiArray", states),
            "/thrusters": ("std_msgs/msg/UInt16MultiArray", thrusters),
            "/pressure": ("std_msgs/msg/Float32", pressure)}


POOL_MAP = """kind: log_map
columns:
  pwm_1: {topic: /thrusters, field: data, index: 0}
  pwm_2: {topic: /thrusters, field: data, index: 1}
  pwm_3: {topic: /thrusters, field: data, index: 2}
  pwm_4: {topic: /thrusters, field: data, index: 3}
  pwm_5: {topic: /thrusters, field: data, index: 4}
  pwm_6: {topic: /thrusters, field: data, index: 5}
  phi: {topic: /state, field: data, index: 0, unit: rad}
  p: {topic: /state, field: data, index: 3, unit: rad/s}
  z: {topic: /state, field: data, index: 9}
  depth_pressure: {topic: /pressure, field: data, unit: Pa, rho: 1000, g: 9.81}
"""


def write_ros1_bag(path: Path, topics: dict) -> Path:
    from rosbags.rosbag1 import Writer

    ros1, _ = typestores()
    with Writer(path) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=ros1)
                       for topic, (msgtype, _) in topics.items()}
        stamped = sorted((stamp, topic, message) for topic, (_, messages) in topics.items()
                         for stamp, message in messages)
        for stamp, topic, message in stamped:
            writer.write(connections[topic], stamp, ros1.serialize_ros1(message, topics[topic][0]))
    return path


def write_ros2_bag(path: Path, topics: dict, storage: str = "sqlite3") -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer

    _, ros2 = typestores()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=ros2)
                       for topic, (msgtype, _) in topics.items()}
        for topic, (msgtype, messages) in topics.items():
            for stamp, message in messages:
                writer.write(connections[topic], stamp, ros2.serialize_cdr(message, msgtype))
    return path


def pool_bag(path: Path, **options) -> Path:
    ros1, _ = typestores()
    return write_ros1_bag(path, pool_messages(ros1, **options))


# ---------------------------------------------------------------------- telemetry logs
def mavlink(system: int = 1, component: int = 1, version: int = 1):
    """A MAVLink packer: ``mavutil.mavlink`` (MAVLink 1 frames) or the v2.0 dialect."""
    if version == 2:
        from pymavlink.dialects.v20 import ardupilotmega as dialect
    else:
        from pymavlink import mavutil

        dialect = mavutil.mavlink
    return dialect, dialect.MAVLink(None, srcSystem=system, srcComponent=component)


def write_tlog(path: Path, frames: list[tuple[int, bytes]]) -> Path:
    """A tlog: each frame after its receive time (µs, big-endian)."""
    path.write_bytes(b"".join(struct.pack(">Q", stamp) + frame for stamp, frame in frames))
    return path


#: Receive delay of every fixture frame (ms) beyond the smallest, which is DELAY_MS.
DELAY_MS = 20


def pool_tlog(path: Path, version: int = 1, boot_times=None, motors: int = 6, parameters: bool = True) -> Path:
    """A telemetry log of an ArduSub vehicle: heartbeats, parameters, SERVO_OUTPUT_RAW at 2 Hz, ATTITUDE at
    10 Hz, SYS_STATUS at 1 Hz, frames from a ground station and a camera that the import must skip.

    The vehicle booted ``T0 - 100 s`` before: its clock reads 100 s at T0. Every frame arrives
    ``DELAY_MS`` ms after the vehicle sent it, a few extra ms for some. ATTITUDE's roll is
    0.01 k rad for message k; SERVO_OUTPUT_RAW's servo i is 1500 + 10 k + i; SYS_STATUS's
    voltage 15000 + k mV, 65535 (not measured) for k = 2.
    """
    dialect, vehicle = mavlink(1, 1, version)
    _, ground = mavlink(255, 190, version)
    _, camera = mavlink(1, 100, version)
    frames = []

    def send(sent_ms, packer, message, extra_ms=0):
        """``sent_ms``: when the vehicle sent it, on a clock that reads 100 s at T0 (never reset)."""
        receive_us = T0 // 1000 + (sent_ms - 100_000 + DELAY_MS + extra_ms) * 1000
        frames.append((receive_us, message.pack(packer)))

    send(0 + 100_000, ground, dialect.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    send(1 + 100_000, vehicle, dialect.MAVLink_heartbeat_message(12, 3, 0, 19, 4, 3))
    if parameters:
        for k in range(1, motors + 1):
            send(2 + 100_000, vehicle, dialect.MAVLink_param_value_message(
                f"SERVO{k}_FUNCTION".encode(), 32.0 + k, 9, motors, k))
    boot_times = boot_times or [100_000 + 100 * k for k in range(30)]
    for k, boot in enumerate(boot_times):
        sent = 100_000 + 100 * k
        send(sent, vehicle, dialect.MAVLink_attitude_message(boot, 0.01 * k, 0.0, 0.0, 0.05, 0.0, 0.0),
             extra_ms=k % 3)
        send(sent + 1, camera, dialect.MAVLink_attitude_message(boot, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0))
        if k % 5 == 0:
            j = k // 5
            pulses = [1500 + 10 * j + i for i in range(1, 9)]
            send(sent + 2, vehicle, dialect.MAVLink_servo_output_raw_message((boot + 2) * 1000, 0, *pulses),
                 extra_ms=5)
        if k % 10 == 5:
            j = k // 10
            send(sent + 3, vehicle, dialect.MAVLink_sys_status_message(
                0, 0, 0, 0, 65535 if j == 2 else 15000 + j, 0, 0, 0, 0, 0, 0, 0, 0), extra_ms=7)
    frames.sort(key=lambda f: f[0])
    return write_tlog(path, frames)


def write_rostopic_csv(path: Path, stamps_ns, columns: dict[str, list]) -> Path:
    """A ``rostopic echo -p`` file: ``%time`` then ``field.<name>`` columns."""
    lines = [",".join(["%time", *(f"field.{name}" for name in columns)])]
    for k, stamp in enumerate(stamps_ns):
        lines.append(",".join([str(stamp), *(repr(values[k]) for values in columns.values())]))
    path.write_text("\n".join(lines) + "\n")
    return path
