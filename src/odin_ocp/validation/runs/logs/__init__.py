"""Logs in, runs out: ``odin-ocp import`` (docs/spec.md section 13, docs/import.md).

Readers for ROS 1 and ROS 2 bags (``rosbags``), ArduSub dataflash and telemetry logs
(``pymavlink``) and ``rostopic echo -p`` CSV files, map files that name each run column's
source, the built-in ArduSub map, and the run file they make together.
"""

from .assemble import ImportedChannel, ImportedRun
from .importer import import_log, open_log
from .maps import LogMap, load_map

__all__ = ["ImportedChannel", "ImportedRun", "LogMap", "import_log", "load_map", "open_log"]
