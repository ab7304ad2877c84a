"""Benchmark: ``odin-ocp compare`` of an imported 2016 BlueROV run, against named baselines.

The run: ``yaw_2_2016-04-18-13-46-47.bag`` from ``../shared/data/bluerov-2016/`` (or
``--bag``), imported once with ``problems/bluerov_2016_map.yaml`` (20 s, 4,531 rows: the
navigation filter's output at about 210 Hz), compared with ``problems/bluerov_2016.yaml``.
Every timing is the wall time of a fresh Python process:

- **ours**: ``compare RUN --vehicle ... --out DIR`` as a user runs it (signatures on at most
  :data:`~odin_ocp.validation.comparison.signatures.SIGNATURE_RATE` samples a second of a
  fast channel, figures);
- **every sample**: the same with the signature checks on every sample (the module's
  ``SIGNATURE_RATE`` set to infinity first): what compare cost before;
- **no signatures**: ``compare --no-signatures``: the simulation, the sensor checks, the
  fit % and the figures alone.

Rounds interleave the three; the median wall and CPU (user + system) time of each is printed.
The effects whose signature fired must be the same for ours and every sample (exit 1 if not),
and the fit % table (all samples) must be the same to the digit in all three.

Run: ``python benchmarks/compare_real.py [--rounds K] [--bag BAG]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from processes import shared_bag, timed

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "problems" / "bluerov_2016_map.yaml"
VEHICLE = ROOT / "problems" / "bluerov_2016.yaml"
BAG = "yaw_2_2016-04-18-13-46-47.bag"
TARGET = 10.0
EVERY_SAMPLE = ("import sys; import odin_ocp.validation.comparison.signatures as s; s.SIGNATURE_RATE = float('inf'); "
                "from odin_ocp.cli import main; sys.exit(main(sys.argv[1:]))")


def default_bag() -> Path:
    return shared_bag(BAG)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds, medians kept (default 3)")
    parser.add_argument("--bag", type=Path, default=None, help=f"the bag (default: ../shared/data/bluerov-2016/{BAG})")
    args = parser.parse_args()
    bag = args.bag or default_bag()
    if not bag.is_file():
        print(f"no bag at {bag}: give --bag or set ODIN_OCP_SHARED_DATA", file=sys.stderr)
        return 2
    python = sys.executable
    cli = [python, "-m", "odin_ocp.cli"]
    names = ("ours", "every sample", "no signatures")
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in names}
    reports: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        subprocess.run(cli + ["import", str(bag), "--map", str(MAP), "--out", str(scratch / "run")], check=True,
                       stdout=subprocess.DEVNULL)
        run = scratch / "run" / "run.csv"
        for k in range(max(args.rounds, 1)):
            for name in names:
                out = scratch / f"{name.replace(' ', '_')}_{k}"
                common = ["compare", str(run), "--vehicle", str(VEHICLE), "--out", str(out)]
                if name == "ours":
                    command = cli + common
                elif name == "every sample":
                    command = [python, "-c", EVERY_SAMPLE] + common
                else:
                    command = cli + common + ["--no-signatures"]
                times[name].append(timed(command))
                reports[name] = json.loads((out / "compare.json").read_text())
    medians = {name: statistics.median(w for w, _ in values) for name, values in times.items()}
    cpu = {name: statistics.median(c for _, c in values) for name, values in times.items()}
    print(f"odin-ocp compare of {bag.stem} (imported), {args.rounds} rounds, medians "
          f"(os.getloadavg: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores):")
    for name in names:
        print(f"  {name:<14} wall {medians[name]:6.2f} s (min {min(w for w, _ in times[name]):.2f} s), "
              f"CPU {cpu[name]:6.2f} s")
    print(f"ours / every sample: {medians['ours'] / medians['every sample']:.2f} wall, "
          f"{cpu['ours'] / cpu['every sample']:.2f} CPU; the signatures beyond no signatures: "
          f"{cpu['ours'] - cpu['no signatures']:.2f} s CPU (every sample: "
          f"{cpu['every sample'] - cpu['no signatures']:.2f} s)")
    fired = {name: [s["effect"] for s in reports[name]["signatures"]] for name in ("ours", "every sample")}
    print(f"signatures fired: ours {', '.join(fired['ours']) or 'none'}; every sample "
          f"{', '.join(fired['every sample']) or 'none'}")
    print(f"target: under {TARGET:g} s: wall {'met' if medians['ours'] < TARGET else 'MISSED'} "
          f"({medians['ours']:.2f} s), CPU {'met' if cpu['ours'] < TARGET else 'MISSED'} ({cpu['ours']:.2f} s)")
    problems = []
    if sorted(fired["ours"]) != sorted(fired["every sample"]):
        problems.append("the signatures fired differ")
    if len({json.dumps(reports[name]["post"]["fit_percent"], sort_keys=True) for name in names}) != 1:
        problems.append("the fit % differ")
    if problems:
        print("; ".join(problems), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
