"""Which kind of log a path holds, told from its content, and the libraries that read it.

A file's extension is a hint that users get wrong (a dataflash log saved as ``.bag``, a
telemetry log renamed ``.BIN``), so the content decides: the magic bytes of a ROS 1 bag,
an SQLite or MCAP file of a ROS 2 bag, the dataflash header, the 8-byte timestamps before
MAVLink frames of a telemetry log, the ``%time`` header of ``rostopic echo -p``. When the
extension promises another kind than the content holds, that is the error.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from ....common.errors import LogFileError

#: The optional dependency group that holds the log libraries (pyproject.toml).
LOGS_EXTRA = 'pip install "odin_ocp[logs]"'


@dataclass(frozen=True)
class LogKind:
    """One kind of log odin-ocp reads.

    Attributes
    ----------
    key : str
        Short identifier (``ros1``, ``ros2``, ``dataflash``, ``tlog``, ``rostopic_csv``).
    label : str
        What a user calls it, after "a"/"an" (``ROS 1 bag``).
    noun : str
        What the extension promises, in "not a <noun>" (``ROS bag``).
    """

    key: str
    label: str
    noun: str

    @property
    def is_mavlink(self) -> bool:
        return self.key in ("dataflash", "tlog")

    @property
    def is_bag(self) -> bool:
        return self.key in ("ros1", "ros2")


ROS1 = LogKind("ros1", "ROS 1 bag", "ROS bag")
ROS2 = LogKind("ros2", "ROS 2 bag", "ROS 2 bag")
DATAFLASH = LogKind("dataflash", "dataflash log", "dataflash log")
TLOG = LogKind("tlog", "telemetry log", "telemetry log")
ROSTOPIC_CSV = LogKind("rostopic_csv", "rostopic echo -p CSV file", "rostopic echo -p CSV file")

_BY_EXTENSION = {".bag": ROS1, ".db3": ROS2, ".mcap": ROS2, ".bin": DATAFLASH, ".tlog": TLOG,
                 ".csv": ROSTOPIC_CSV}
_READ = ("ROS 1 and 2 bags, ArduSub dataflash .BIN and telemetry .tlog logs, rostopic echo -p CSV "
         "files")
#: A telemetry log's timestamps are Unix time in µs: a first stamp between 1990 and 2200.
_TLOG_STAMPS = (631_152_000 * 10 ** 6, 7_258_118_400 * 10 ** 6)


def _article(label: str) -> str:
    return ("an " if label[0] in "aeiou" else "a ") + label


def _content_kind(path: Path) -> LogKind | None:
    """The kind of log the bytes of ``path`` hold, or None."""
    if path.is_dir():
        return ROS2 if (path / "metadata.yaml").is_file() else None
    with path.open("rb") as handle:
        head = handle.read(4096)
    if head.startswith(b"#ROSBAG V2.0"):
        return ROS1
    if head.startswith(b"SQLite format 3\x00") or head.startswith(b"\x89MCAP"):
        return ROS2
    if head[:2] == b"\xa3\x95":
        return DATAFLASH
    if len(head) > 9 and head[8] in (0xFD, 0xFE) \
            and _TLOG_STAMPS[0] <= int.from_bytes(head[:8], "big") <= _TLOG_STAMPS[1]:
        return TLOG
    if head.lstrip(b"\xef\xbb\xbf").startswith(b"%time"):
        return ROSTOPIC_CSV
    return None


def detect_kind(path: Path) -> LogKind:
    """The kind of log at ``path``, from its content; the extension must not contradict it.

    Raises
    ------
    LogFileError
        ``"x.bag: not a ROS bag (looks like a dataflash log)"``; a missing or empty file;
        content that is no log odin-ocp reads.
    """
    if not path.exists():
        raise LogFileError(f"{path}: no such file or folder")
    if path.is_file() and path.stat().st_size == 0:
        raise LogFileError(f"{path}: empty file (0 bytes), not a log")
    try:
        found = _content_kind(path)
    except OSError as exc:
        raise LogFileError(f"{path}: cannot read the log ({exc.strerror or exc})") from None
    promised = ROS2 if path.is_dir() else _BY_EXTENSION.get(path.suffix.lower())
    if found is None:
        if path.is_dir():
            raise LogFileError(f"{path}: a folder without metadata.yaml, not a ROS 2 bag")
        what = f"not {_article(promised.noun)}" if promised else "not a log odin-ocp import reads"
        raise LogFileError(f"{path}: {what} (its content matches none of the formats read: {_READ})")
    if promised is not None and promised.key != found.key:
        raise LogFileError(f"{path}: not {_article(promised.noun)} (looks like {_article(found.label)})")
    return found


def log_library(module: str, path: Path, kind: LogKind) -> ModuleType:
    """Import one of the log libraries (``rosbags``, ``pymavlink``) when a log needs it.

    Raises
    ------
    LogFileError
        When the library is not installed, naming the extra that brings it.
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        package = module.split(".")[0]
        raise LogFileError(f"{path}: reading {_article(kind.label)} needs the {package} package, which is "
                           f"not installed: {LOGS_EXTRA}") from None
