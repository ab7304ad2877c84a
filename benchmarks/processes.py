"""Helpers the benchmarks share: where the shared bags are, and the cost of one whole process."""

from __future__ import annotations

import os
import resource
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# A benchmark runs from a clone, installed or not: the odin-ocp processes it starts import this src.
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))


def shared_bag(name: str) -> Path:
    """A 2016 BlueROV bag: ``$ODIN_OCP_SHARED_DATA`` or ``shared/data`` beside the clone."""
    shared = Path(os.environ.get("ODIN_OCP_SHARED_DATA") or ROOT.parent / "shared" / "data")
    return shared / "bluerov-2016" / name


def timed(command: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
