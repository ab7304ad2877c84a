"""Benchmark: ``odin-ocp import`` of a 2016 BlueROV bag, as a user runs it, against named baselines.

The bag: ``pitch_roll_2_2016-04-18-13-25-02.bag`` (the largest of the six, 2.3 MB, 44 s,
19,331 messages on five topics) from ``../shared/data/bluerov-2016/`` (or ``--bag``), with
``problems/bluerov_2016_map.yaml``. Every timing is the wall time of a fresh Python process:

- **ours**: ``python -m odin_ocp.cli import BAG --map MAP --out DIR`` (detects the format,
  reads and checks the three mapped topics, writes DIR/run.csv with its 14 columns);
- **start-up**: ``python -c "import odin_ocp"``: what any odin-ocp command pays first;
- **rosbags, every message**: a process that opens the bag with rosbags' AnyReader and
  deserialises every message, as a user converting the bag by hand would (no run written).

Rounds interleave the three so that the other load on the machine falls on all of them; the
median wall and CPU (user + system) time of each is printed, and ours against each baseline.
Target (issue 20): under 2 s per bag; on a shared, loaded machine the wall time waits for a
core, and the CPU time says what the import costs on a quiet one. The imported run is checked (exit 1 if wrong): 14 columns, pwm within 1100-1900 us.

Run: ``python benchmarks/import_log.py [--rounds K] [--bag BAG]``.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import tempfile
from pathlib import Path

from processes import shared_bag, timed

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "problems" / "bluerov_2016_map.yaml"
BAG = "pitch_roll_2_2016-04-18-13-25-02.bag"
TARGET = 2.0
ROSBAGS_ALL = ("import sys; from pathlib import Path; from rosbags.highlevel import AnyReader\n"
               "with AnyReader([Path(sys.argv[1])]) as reader:\n"
               "    count = sum(1 for c, t, raw in reader.messages() if reader.deserialize(raw, c.msgtype) is not None)\n"
               "print(count)\n")


def default_bag() -> Path:
    return shared_bag(BAG)


def check(run_csv: Path) -> list[str]:
    """What is wrong with the imported run (empty when it is right)."""
    lines = [line for line in run_csv.read_text().splitlines() if not line.startswith("#")]
    rows = list(csv.DictReader(lines))
    problems = []
    if len(rows[0]) != 15:  # t and 14 columns
        problems.append(f"{len(rows[0]) - 1} columns, expected 14")
    pwm = [float(row[f"pwm_{i}"]) for row in rows for i in range(1, 7)]
    if not 1100 <= min(pwm) <= max(pwm) <= 1900:
        problems.append(f"pwm from {min(pwm)} to {max(pwm)} us")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds, medians kept (default 5)")
    parser.add_argument("--bag", type=Path, default=None, help=f"the bag (default: ../shared/data/bluerov-2016/{BAG})")
    args = parser.parse_args()
    bag = args.bag or default_bag()
    if not bag.is_file():
        print(f"no bag at {bag}: give --bag or set ODIN_OCP_SHARED_DATA", file=sys.stderr)
        return 2
    python = sys.executable
    times: dict[str, list[tuple[float, float]]] = {"ours": [], "start-up": [], "rosbags, every message": []}
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(max(args.rounds, 1)):
            out = Path(scratch) / f"run{k}"
            times["ours"].append(timed([python, "-m", "odin_ocp.cli", "import", str(bag), "--map", str(MAP),
                                        "--out", str(out)]))
            times["start-up"].append(timed([python, "-c", "import odin_ocp"]))
            times["rosbags, every message"].append(timed([python, "-c", ROSBAGS_ALL, str(bag)]))
        problems = check(Path(scratch) / "run0" / "run.csv")
    medians = {name: statistics.median(w for w, _ in values) for name, values in times.items()}
    cpu = {name: statistics.median(c for _, c in values) for name, values in times.items()}
    print(f"odin-ocp import of {bag.name} ({bag.stat().st_size / 1e6:.1f} MB), {args.rounds} rounds, medians "
          f"(os.getloadavg: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores):")
    for name, value in medians.items():
        print(f"  {name:<24} wall {value:6.3f} s (min {min(w for w, _ in times[name]):.3f} s), "
              f"CPU {cpu[name]:6.3f} s")
    ours = medians["ours"]
    print(f"ours / start-up: {ours / medians['start-up']:.2f} wall, {cpu['ours'] / cpu['start-up']:.2f} CPU; "
          f"the import beyond start-up: {ours - medians['start-up']:.3f} s wall, {cpu['ours'] - cpu['start-up']:.3f} s CPU")
    print(f"ours / rosbags reading every message: {ours / medians['rosbags, every message']:.2f} wall, "
          f"{cpu['ours'] / cpu['rosbags, every message']:.2f} CPU")
    # On a loaded machine a process waits for a core: its CPU time is what it costs on a quiet one.
    print(f"target: under {TARGET:g} s per bag: wall {'met' if ours < TARGET else 'MISSED'} ({ours:.3f} s), "
          f"CPU {'met' if cpu['ours'] < TARGET else 'MISSED'} ({cpu['ours']:.3f} s)")
    if problems:
        print("imported run is wrong: " + "; ".join(problems), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
