"""Benchmark: ``odin-ocp compare`` of a log with rows microseconds apart, and of a 1,000,000-row run
(issue 27 items 25, 26).

- **small.BIN**: the shipped ArduSub dataflash log ``../shared/data/ardusub-logs/small.BIN``
  (a 23.6 s bench log of a six-thruster BlueROV2, ``clydemcqueen/ardusub_log_tools``), imported
  with the built-in map (1,535 rows, a median row spacing of 62.5 us: every message its own row),
  compared with ``problems/bluerov_2016.yaml`` (six thrusters). The simulation step used to be the
  median row spacing: 377,599 steps a simulation, about 200 s.
- **1,000,000 rows**: an ODIN run written here, 1000 s at 1 kHz (a gyro r on every row, heading
  and depth at 10 Hz, yaw thrust steps every 10 s at 10 Hz): the most rows a run file may hold.

Each is the wall time of a fresh process ``compare RUN --out DIR`` (figures and CSVs included).
Targets: small.BIN under 10 s, the 1,000,000-row run under 5 minutes.

Run: ``python benchmarks/compare_long.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from processes import ROOT, timed

LOG = Path(os.environ.get("ODIN_OCP_SHARED_DATA") or ROOT.parent / "shared" / "data") / "ardusub-logs" / "small.BIN"
VEHICLE = ROOT / "problems" / "bluerov_2016.yaml"
TARGETS = {"small.BIN": 10.0, "1,000,000 rows": 300.0}


def million_rows(path: Path, rows: int = 1_000_000, rate: float = 1000.0) -> None:
    """An ODIN run of ``rows`` rows at ``rate`` Hz: yaw thrust steps, a noisy yaw rate on every row."""
    t = np.arange(rows) / rate
    every = int(rate / 10)
    sign = np.where(np.floor(t / 10) % 2 == 0, 2.0, -2.0)
    r = np.random.default_rng(0).normal(0.0, 0.1, rows)
    lines = ["# vehicle: ODIN", "t,r,psi,z," + ",".join(f"thrust_{i}" for i in range(1, 9))]
    for k in range(rows):
        if k % every:
            lines.append(f"{t[k]:.4f},{r[k]:.3f},,,,,,,,,,")
        else:
            lines.append(f"{t[k]:.4f},{r[k]:.3f},0.0,0.5,{sign[k]:g},{-sign[k]:g},0,0,0,0,0,0")
    path.write_text("\n".join(lines) + "\n")


def main() -> int:
    if not LOG.is_file():
        print(f"no log at {LOG}: set ODIN_OCP_SHARED_DATA", file=sys.stderr)
        return 2
    cli = [sys.executable, "-m", "odin_ocp.cli"]
    walls = {}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        subprocess.run(cli + ["import", str(LOG), "--out", str(scratch / "bin")], check=True, stdout=subprocess.DEVNULL)
        walls["small.BIN"] = timed(cli + ["compare", str(scratch / "bin" / "run.csv"), "--vehicle", str(VEHICLE),
                                          "--out", str(scratch / "bin_compare")])[0]
        million_rows(scratch / "long.csv")
        walls["1,000,000 rows"] = timed(cli + ["compare", str(scratch / "long.csv"), "--out", str(scratch / "long")])[0]
    print(f"odin-ocp compare, wall time (os.getloadavg: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores):")
    missed = False
    for name, wall in walls.items():
        met = wall < TARGETS[name]
        missed |= not met
        print(f"  {name:<15} {wall:7.1f} s   target under {TARGETS[name]:g} s: {'met' if met else 'MISSED'}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
