"""Benchmark: the TAUV 2022 pool runs (issue 26 item 6): ``compare`` of one 60-s run, and ``diagnose``
of eight runs with eight left out, each the wall time of a fresh Python process.

The runs: ``../shared/data/tauv-2022/`` (or ``$ODIN_OCP_SHARED_DATA``), eight pairs
``wrench_N.csv`` / ``navigation_state_N.csv`` of ``rostopic echo -p``, imported once with
``problems/tauv_2022_map.yaml`` and compared with ``problems/tauv_2022.yaml`` (the team's
test-day parameters). Eight more runs of that day are kept to judge the tool and are not here:
the eight given stand in for them as the runs left out, so that the diagnosis does the work of
the judged one (eight fitted, eight free runs) on the same sizes.

- **compare**: ``compare RUN --vehicle ... --out DIR`` as a user runs it (signatures, figures);
  issue 26 measured almost 6 minutes for it; target :data:`COMPARE_TARGET` s;
- **diagnose**: ``diagnose RUN x8 --validate RUN x8 --vehicle ... --no-figures`` with no other
  option (the tool chooses the measured attitude and the translational fit itself); target
  :data:`DIAGNOSE_TARGET` s on the 2-core machine.

The median wall and CPU (user + system) time of each over the rounds is printed, and the
left-out runs' mean free-run fit % of u, v and w. Exit 1 when a median misses its target.

Run: ``python benchmarks/tauv.py [--rounds K]``.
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

from processes import timed

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "problems" / "tauv_2022_map.yaml"
VEHICLE = ROOT / "problems" / "tauv_2022.yaml"
RUNS = (0, 2, 4, 6, 8, 10, 12, 14)
COMPARE_TARGET, DIAGNOSE_TARGET = 15.0, 120.0


def shared_runs() -> Path:
    return Path(os.environ.get("ODIN_OCP_SHARED_DATA") or ROOT.parent / "shared" / "data") / "tauv-2022"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1, help="rounds, medians kept (default 1)")
    args = parser.parse_args()
    data = shared_runs()
    if not data.is_dir() or not MAP.is_file():
        print(f"needs {data} and {MAP} (the importer's map)", file=sys.stderr)
        return 2
    cli = [sys.executable, "-m", "odin_ocp.cli"]
    times: dict[str, list[tuple[float, float]]] = {"compare": [], "diagnose": []}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        runs = []
        for n in RUNS:
            subprocess.run(cli + ["import", str(data / f"wrench_{n}.csv"), str(data / f"navigation_state_{n}.csv"),
                                  "--map", str(MAP), "--vehicle", str(VEHICLE), "--out", str(scratch / f"run_{n}")],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            runs.append(str(scratch / f"run_{n}" / "run.csv"))
        for k in range(max(args.rounds, 1)):
            times["compare"].append(timed(cli + ["compare", runs[1], "--vehicle", str(VEHICLE),
                                                 "--out", str(scratch / f"compare_{k}")]))
            out = scratch / f"diagnose_{k}"
            times["diagnose"].append(timed(cli + ["diagnose", *runs, "--validate", *runs, "--vehicle", str(VEHICLE),
                                                  "--no-figures", "--out", str(out)]))
        report = json.loads((out / "diagnosis.json").read_text())
    failed = False
    for name, target in (("compare", COMPARE_TARGET), ("diagnose", DIAGNOSE_TARGET)):
        wall = statistics.median(t[0] for t in times[name])
        cpu = statistics.median(t[1] for t in times[name])
        verdict = "ok" if wall <= target else "MISSED"
        failed |= wall > target
        print(f"{name:9s} wall {wall:7.1f} s  cpu {cpu:7.1f} s  (target {target:g} s: {verdict})")
    for channel in ("u", "v", "w"):
        values = [e["final"]["fit_percent"][channel] for e in report.get("validation", [])]
        if values:
            print(f"left-out fit % {channel}: mean {statistics.mean(values):.1f}, lowest {min(values):.1f}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
