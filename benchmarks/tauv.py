"""Benchmark: the TAUV 2022 pool runs (issue 26 item 6): ``compare`` of one 60-s run, and ``diagnose``
of eight runs with eight left out, each the wall time of a fresh Python process.

The runs: ``../shared/data/tauv-2022/`` (or ``$ODIN_OCP_SHARED_DATA``), eight pairs
``wrench_N.csv`` / ``navigation_state_N.csv`` of ``rostopic echo -p``, imported once with
``problems/tauv_2022_map.yaml`` and compared with ``problems/tauv_2022.yaml`` (the team's
test-day parameters). Eight more runs of that day are kept to judge the tool and are not here.

- **compare**: ``compare RUN --vehicle ... --out DIR`` as a user runs it (signatures, figures);
  issue 26 measured almost 6 minutes for it; target :data:`COMPARE_TARGET` s;
- **diagnose**: ``diagnose RUN x8 --validate RUN x8 --vehicle ... --no-figures`` with no other
  option (the tool chooses the measured attitude and the translational fit itself); target
  :data:`DIAGNOSE_TARGET` s on the 2-core machine. A run the fit saw is refused as a run left out,
  so the eight left out are stand-ins of the same sizes: each given run mirrored port to starboard
  (y, v, phi, psi, F2, tau1 and tau3 negated, :func:`mirrored`). They time the work of the judged
  diagnosis (eight fitted, eight free runs); their fit % judges nothing;
- **splits**: what a fit % means on these runs: ``diagnose`` with no option of four runs with the
  other four left out, both ways round (0, 2, 4, 6 fitted and 8, 10, 12, 14 left out, and the
  reverse), and the left-out runs' free-run fit % of u, v and w, beside the best of the team's four
  published parameter sets (:data:`PUBLISHED`, each run ``compare``-d with each) on every run and
  channel.

The median wall and CPU (user + system) time of compare and diagnose over the rounds is printed,
and per split its times and the left-out runs' fit % of u, v and w (each run, and their mean).
Exit 1 when a median misses its target.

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

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
from odin_ocp.validation.runs.run_file import read_run, write_run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "problems" / "tauv_2022_map.yaml"
VEHICLE = ROOT / "problems" / "tauv_2022.yaml"
RUNS = (0, 2, 4, 6, 8, 10, 12, 14)
#: The team's published parameter sets: the test-day one and the three later ones.
PUBLISHED = {"2022-11-30": VEHICLE, **{name: ROOT / "problems" / f"tauv_2022_set_{tag}.yaml" for name, tag in
                                       (("2023-02-27", "20230227"), ("2023-02-28", "20230228"), ("2024", "2024"))}}
SPLITS = ((0, 2, 4, 6), (8, 10, 12, 14))
#: What a port-to-starboard mirror negates: the lateral position and speed, roll, yaw, the sway force
#: and the roll and yaw torques.
MIRRORED = ("y", "v", "phi", "psi")
MIRRORED_WRENCH = (1, 3, 5)
COMPARE_TARGET, DIAGNOSE_TARGET = 15.0, 120.0


def shared_runs() -> Path:
    return Path(os.environ.get("ODIN_OCP_SHARED_DATA") or ROOT.parent / "shared" / "data") / "tauv-2022"


def mirrored(path: Path, out: Path) -> str:
    """The run at ``path`` mirrored port to starboard (a stand-in of its sizes), written to ``out``."""
    from dataclasses import replace

    import numpy as np

    run = read_run(path)
    measured = {c: (-v if c in MIRRORED else v) for c, v in run.measured.items()}
    wrench = np.array(run.wrench, float)
    wrench[:, list(MIRRORED_WRENCH)] *= -1.0
    return str(write_run(replace(run, name=f"{run.name}_mirrored", measured=measured, wrench=wrench), out))


def split_fit(cli: list[str], runs: dict[int, str], fitted, left_out, out: Path) -> dict:
    """``diagnose`` of ``fitted`` with ``left_out`` left out, no option: wall and CPU time, the report."""
    wall = timed(cli + ["diagnose", *(runs[n] for n in fitted), "--validate", *(runs[n] for n in left_out),
                        "--vehicle", str(VEHICLE), "--no-figures", "--out", str(out)])
    return {"time": wall, "report": json.loads((out / "diagnosis.json").read_text())}


def published_fit(run: str) -> dict[str, float]:
    """The best free-run fit % of u, v, w that any published set gets on ``run`` (``compare``)."""
    import odin_ocp

    best: dict[str, float] = {}
    for path in PUBLISHED.values():
        percent = odin_ocp.compare(run, str(path), signatures=False).to_dict()["post"]["fit_percent"]
        for channel in ("u", "v", "w"):
            best[channel] = max(best.get(channel, -float("inf")), float(percent[channel]))
    return best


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
        runs, stand_ins = {}, []
        for n in RUNS:
            subprocess.run(cli + ["import", str(data / f"wrench_{n}.csv"), str(data / f"navigation_state_{n}.csv"),
                                  "--map", str(MAP), "--vehicle", str(VEHICLE), "--out", str(scratch / f"run_{n}")],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            runs[n] = str(scratch / f"run_{n}" / "run.csv")
            stand_ins.append(mirrored(Path(runs[n]), scratch / f"run_{n}" / "mirrored.csv"))
        for k in range(max(args.rounds, 1)):
            times["compare"].append(timed(cli + ["compare", runs[2], "--vehicle", str(VEHICLE),
                                                 "--out", str(scratch / f"compare_{k}")]))
            times["diagnose"].append(timed(cli + ["diagnose", *runs.values(), "--validate", *stand_ins, "--vehicle",
                                                  str(VEHICLE), "--no-figures", "--out", str(scratch / f"diagnose_{k}")]))
        splits = [(fitted, left_out, split_fit(cli, runs, fitted, left_out, scratch / f"split_{fitted[0]}"))
                  for fitted, left_out in (SPLITS, SPLITS[::-1])]
        published = {n: published_fit(runs[n]) for n in RUNS}
    failed = False
    for name, target in (("compare", COMPARE_TARGET), ("diagnose", DIAGNOSE_TARGET)):
        wall = statistics.median(t[0] for t in times[name])
        cpu = statistics.median(t[1] for t in times[name])
        verdict = "ok" if wall <= target else "MISSED"
        failed |= wall > target
        print(f"{name:9s} wall {wall:7.1f} s  cpu {cpu:7.1f} s  (target {target:g} s: {verdict})")
    for fitted, left_out, split in splits:
        wall, cpu = split["time"]
        print(f"diagnose of runs {', '.join(map(str, fitted))} with {', '.join(map(str, left_out))} left out "
              f"(wall {wall:.1f} s, cpu {cpu:.1f} s): left-out free-run fit %")
        validation = split["report"].get("validation", [])
        for channel in ("u", "v", "w"):
            values = [e["final"]["fit_percent"][channel] for e in validation]
            best = [published[int(e["run"].rsplit("_", 1)[1])][channel] for e in validation]
            if values:
                print(f"  {channel}: " + " / ".join(f"{v:.1f}" for v in values) + f"  mean {statistics.mean(values):.1f}"
                      f"   (best published set: " + " / ".join(f"{b:.1f}" for b in best)
                      + f"; beaten on {sum(v > b for v, b in zip(values, best))} of {len(values)})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
