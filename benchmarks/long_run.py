"""Memory and time of diagnosing a long run: 10 minutes at 200 Hz on four channels (issue 22 item 16).

Real logs are long and fast: a gyro at 200 Hz for ten minutes is 120,000 samples a
channel. A synthetic ODIN run shaped like that (body rates p, q, r and heading psi, all
at 200 Hz, yaw telegraph commands, 30 % more yaw drag hidden) is written by ``odin-ocp
synth --channels --rates``, then ``odin-ocp diagnose`` runs on it under ``/usr/bin/time -v``;
its peak resident memory and wall time are printed against a baseline measured in the
same run: the diagnosis of the seed's 66 s rectangle run (``synth problems/rectangle_adhoc.yaml``).
Target: the long run diagnoses within 2 GB of peak memory.

``/usr/bin/time`` is GNU time (Debian: ``apt-get install -y time``); without it the
benchmark says so and stops.

Usage: python benchmarks/long_run.py [--minutes M] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

TARGET_BYTES = 2 * 1024 ** 3
GNU_TIME = "/usr/bin/time"
REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "import sys; from odin_ocp.cli import main; sys.exit(main())"]


def yaw_telegraph(minutes: float) -> str:
    """A schedule of yaw torque steps (+-3 N m, 10 s each, a rest every fourth) lasting ``minutes``."""
    levels = [3.0, -3.0, 0.0, -3.0, 3.0, 0.0]
    arcs = [f"  - {{duration: 10, wrench: {{tau3: {levels[k % len(levels)]}}}}}"
            for k in range(int(round(minutes * 6)))]
    return "name: yaw_telegraph_long\narcs:\n" + "\n".join(arcs) + "\n"


def measured(command: list[str], label: str) -> tuple[float, float]:
    """Run ``command`` under GNU time: (peak resident memory in bytes, wall time in s)."""
    result = subprocess.run([GNU_TIME, "-v"] + command, capture_output=True, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO / "src")})
    if result.returncode != 0:
        tail = result.stderr.strip().splitlines()[-25:]
        raise SystemExit(f"{label} failed (exit {result.returncode}):\n" + "\n".join(tail))
    peak = re.search(r"Maximum resident set size \(kbytes\): (\d+)", result.stderr)
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", result.stderr)
    seconds = 0.0
    for part in wall.group(1).split(":"):
        seconds = 60 * seconds + float(part)
    return int(peak.group(1)) * 1024.0, seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the long run (default 10)")
    parser.add_argument("--keep", default=None, metavar="DIR", help="keep the runs and diagnoses in DIR")
    args = parser.parse_args()
    if not (Path(GNU_TIME).exists() and os.access(GNU_TIME, os.X_OK)):
        print(f"{GNU_TIME} (GNU time) is missing: install it (apt-get install -y time) to measure peak memory",
              file=sys.stderr)
        return 2
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="odin_long_run_"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        schedule = work / "yaw_telegraph_long.yaml"
        schedule.write_text(yaw_telegraph(args.minutes))
        rate = 200
        channels = "p,q,r,psi"
        print(f"synthesising a {args.minutes:g}-minute run at {rate} Hz on {channels} ...", file=sys.stderr)
        subprocess.run(CLI + ["synth", str(schedule), "--channels", channels, "--rates",
                              ",".join(f"{c}={rate}" for c in channels.split(",")), "--effect", "drag:yaw=1.3",
                              "--seed", "16", "--out", str(work / "long")],
                       check=True, env={**os.environ, "PYTHONPATH": str(REPO / "src")}, stdout=subprocess.DEVNULL)
        subprocess.run(CLI + ["synth", str(REPO / "problems" / "rectangle_adhoc.yaml"), "--effect", "current:cx=0.02",
                              "--effect", "drag:surge=1.3", "--seed", "2007", "--out", str(work / "rectangle")],
                       check=True, env={**os.environ, "PYTHONPATH": str(REPO / "src")}, stdout=subprocess.DEVNULL)
        rows = sum(1 for line in (work / "long" / "run.csv").read_text().splitlines() if line[:1].isdigit())
        print("diagnosing the 66 s rectangle run (baseline) ...", file=sys.stderr)
        base_peak, base_wall = measured(CLI + ["diagnose", str(work / "rectangle" / "run.csv"), "--no-figures",
                                               "--out", str(work / "rectangle_diagnosis")], "baseline")
        print(f"diagnosing the long run ({rows:,} samples) ...", file=sys.stderr)
        peak, wall = measured(CLI + ["diagnose", str(work / "long" / "run.csv"), "--no-figures",
                                     "--out", str(work / "long_diagnosis")], "long run")
        verdict = (work / "long_diagnosis" / "verdict.txt").read_text().splitlines()[0]
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    mb = 1024.0 ** 2
    print(f"{'diagnose':44s} {'peak RSS':>10s} {'wall':>9s}")
    print(f"{'baseline: 66 s rectangle run (661 rows)':44s} {base_peak / mb:8.0f} MB {base_wall:8.1f} s")
    print(f"{f'long: {args.minutes:g} min, {rate} Hz, 4 channels ({rows:,} rows)':44s} {peak / mb:8.0f} MB "
          f"{wall:8.1f} s")
    print(f"ratio to the baseline: {peak / base_peak:.1f}x memory, {wall / base_wall:.1f}x time")
    print(f"verdict: {verdict}")
    ok = peak <= TARGET_BYTES
    print(f"target: peak RSS <= {TARGET_BYTES / mb:.0f} MB: {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
