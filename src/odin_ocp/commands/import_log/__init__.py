"""Turn a vehicle's own log into a run file (docs/spec.md section 13, docs/import.md).

Reads ROS 1 and ROS 2 bags, ArduSub dataflash (.BIN) and telemetry (.tlog) logs, and CSV files
written by rostopic echo -p (several at once, one topic each); the format is told from the
content. A map file (YAML) names each run column's topic or message, field and unit; ArduSub
logs need none (the built-in map). Commands are held between their messages, each measured
channel keeps its own sample times; the run's metadata names the log (and its sha256), the
map and the window. Writes DIR/run.csv and lists the channels it wrote. Example:
odin-ocp import yaw_2.bag --map problems/bluerov_2016_map.yaml --out runs/yaw_2
"""

# A package, not a module: commands/ holds its twelve modules already (tests/test_layers.py).
from .command import add_arguments, run

__all__ = ["add_arguments", "run"]
