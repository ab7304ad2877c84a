"""Benchmark: the 2016 BlueROV's real runs, imported, diagnosed on three, validated on three.

The whole chain as a user runs it (issue 21), each step a fresh ``odin-ocp`` process:

1. ``odin-ocp import BAG --map problems/bluerov_2016_map.yaml`` of the six bags in
   ``../shared/data/bluerov-2016/`` (or ``$ODIN_OCP_SHARED_DATA``);
2. ``odin-ocp diagnose yaw_1 pitch_roll_1 all_3 --validate yaw_2 pitch_roll_2 all_4
   --vehicle problems/bluerov_2016.yaml`` with the recommended options for real runs
   (:data:`OPTIONS`, docs/validation.md "Real runs"), which fits the estimation runs over 3 s
   segments and simulates every run free from its measured start.

Baseline, measured in the same run: one free-run simulation of one run (pitch_roll_2, 40.7 s,
8,552 rate samples, the longest) with the published model, in-process, after the model is
built (what any fit pays per evaluation), and the start-up of a process (``import odin_ocp``).

Prints the fit table (published final, published PEM, ours, per run and channel; estimation
runs marked ``est``, validation runs ``val``; the published sets as this tool simulates them,
and in brackets the independent reproduction of issue 20 for the validation cells) and the
times (wall, and the CPU time of the processes: what the chain costs on a quiet machine).
Target: the chain under 60 s on the 2-core machine.

Run: ``python benchmarks/realdata.py [--out DIR]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
PROBLEMS = ROOT / "problems"
MAP = PROBLEMS / "bluerov_2016_map.yaml"
BAGS = {"yaw_1": "yaw_1_2016-04-18-13-44-26", "pitch_roll_1": "pitch_roll_1_2016-04-18-13-11-33",
        "all_3": "all_3_2016-04-18-15-04-50", "yaw_2": "yaw_2_2016-04-18-13-46-47",
        "pitch_roll_2": "pitch_roll_2_2016-04-18-13-25-02", "all_4": "all_4_2016-04-18-15-06-06"}
ESTIMATION = ["yaw_1", "pitch_roll_1", "all_3"]
VALIDATION = ["yaw_2", "pitch_roll_2", "all_4"]
#: Excited channels of each run (the thesis's fit % cells).
EXCITED = {"yaw_1": "r", "yaw_2": "r", "pitch_roll_1": "pq", "pitch_roll_2": "pq", "all_3": "pqr", "all_4": "pqr"}
#: Issue 20's independent reproduction of the published sets on the validation runs: final, PEM.
REPRODUCED = {("yaw_2", "r"): (49.5, 63.2), ("pitch_roll_2", "p"): (54.4, 48.9), ("pitch_roll_2", "q"): (56.2, 60.6),
              ("all_4", "p"): (52.0, 50.0), ("all_4", "q"): (57.9, 63.3), ("all_4", "r"): (37.2, 51.9)}
OPTIONS = ["--refine", "grey-box,thruster_delay,reverse_gain", "--segments", "3", "--loss", "huber",
           "--channels", "p,q,r"]
TARGET = 60.0


def cpu_children() -> float:
    """CPU time (user + system) of every finished child process so far, s."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def odin(*args: str) -> float:
    """Wall time of one ``odin-ocp`` process (exit 1 on failure)."""
    start = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    done = subprocess.run([sys.executable, "-m", "odin_ocp.cli", *args], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"odin-ocp {args[0]} failed: {done.stderr.strip().splitlines()[-1:]}")
    return time.perf_counter() - start


def published_fits(runs: dict[str, Path]) -> dict[str, dict[str, dict[str, float]]]:
    """Free-run fit % of the two published sets on every run, as this tool simulates them."""
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.diagnosis.free_run import simulate_free
    from odin_ocp.validation.runs.run_file import read_run

    out = {}
    for label, file in (("final", "bluerov_2016.yaml"), ("pem", "bluerov_2016_pem.yaml")):
        vehicle = load_vehicle(PROBLEMS / file)
        out[label] = {}
        for name, path in runs.items():
            residuals, poses = simulate_free([read_run(path)], vehicle, channels=("p", "q", "r"))
            out[label][name] = residuals.fit_percent(poses)
    return out


def baseline_simulation(path: Path) -> float:
    """Seconds of one free-run simulation of one run (model built and warm), median of 5."""
    from odin_ocp.model.dynamics import OdinModel
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.fitting.residuals import RunResiduals
    from odin_ocp.validation.runs.run_file import read_run

    vehicle = load_vehicle(PROBLEMS / "bluerov_2016.yaml")
    residuals = RunResiduals([read_run(path)], vehicle, model=OdinModel(vehicle), channels=("p", "q", "r"))
    theta = residuals.start([])
    times = []
    for _ in range(6):
        residuals.forget_plain()
        start = time.perf_counter()
        residuals.evaluate([], theta, jacobian=False)
        times.append(time.perf_counter() - start)
    return sorted(times[1:])[2]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None,
                        help="directory for the runs and the diagnosis (default: a temporary one)")
    args = parser.parse_args()
    shared = Path(os.environ.get("ODIN_OCP_SHARED_DATA") or ROOT.parent / "shared" / "data") / "bluerov-2016"
    if not shared.is_dir():
        sys.exit(f"no bags in {shared} (set ODIN_OCP_SHARED_DATA)")
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="realdata_"))
    startup = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import odin_ocp"], env=dict(os.environ, PYTHONPATH=str(ROOT / "src")),
                   check=True)
    startup = time.perf_counter() - startup
    chain, chain_cpu = time.perf_counter(), cpu_children()
    imports = 0.0
    runs = {}
    for name, stem in BAGS.items():
        imports += odin("import", str(shared / f"{stem}.bag"), "--map", str(MAP), "--out", str(out / name))
        runs[name] = out / name / "run.csv"
    diagnosis_dir = out / "diagnosis"
    diagnose = odin("diagnose", *(str(runs[n]) for n in ESTIMATION), "--validate", *(str(runs[n]) for n in VALIDATION),
                    "--vehicle", str(PROBLEMS / "bluerov_2016.yaml"), *OPTIONS, "--no-figures",
                    "--out", str(diagnosis_dir))
    chain, chain_cpu = time.perf_counter() - chain, cpu_children() - chain_cpu
    report = json.loads((diagnosis_dir / "diagnosis.json").read_text())
    ours = {e["run"]: e["final"]["fit_percent"] for e in report["estimation"] + report["validation"]}
    simulation = baseline_simulation(runs["pitch_roll_2"])
    published = published_fits(runs)

    print("fit % (free run from the measured start; est = fitted on, val = left out)")
    print(f"{'run':14s} {'':3s} {'ch':2s} {'final':>7s} {'PEM':>7s} {'ours':>7s} {'ours - best':>12s}")
    gains = []
    for name in ESTIMATION + VALIDATION:
        kind = "est" if name in ESTIMATION else "val"
        for channel in EXCITED[name]:
            final, pem = published["final"][name][channel], published["pem"][name][channel]
            reproduced = REPRODUCED.get((name, channel))
            best = max(reproduced) if reproduced else max(final, pem)
            cell = f"{name:14s} {kind:3s} {channel:2s} {final:7.1f} {pem:7.1f} {ours[name][channel]:7.1f} " \
                   f"{ours[name][channel] - best:+12.1f}"
            if reproduced:
                cell += f"   (issue 20: final {reproduced[0]:.1f}, PEM {reproduced[1]:.1f})"
                gains.append(ours[name][channel] - best)
            print(cell)
    print(f"validation channels: ours - best published, mean {sum(gains) / len(gains):+.1f}, worst {min(gains):+.1f}")
    print()
    print(f"chain (import 6 bags + diagnose 3 + validate 3): {chain:.1f} s wall, {chain_cpu:.1f} s CPU "
          f"(target {TARGET:.0f} s: {'met' if chain < TARGET else 'NOT met'}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"  import, 6 processes: {imports:.1f} s; diagnose with --validate: {diagnose:.1f} s")
    print(f"baseline: one free-run simulation of pitch_roll_2: {simulation * 1000:.1f} ms; "
          f"process start-up: {startup:.2f} s")
    return 0 if chain < TARGET and min(gains) > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
