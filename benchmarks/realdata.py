"""Benchmark: the 2016 BlueROV's sixteen runs of four days, imported and diagnosed with no options.

The whole chain as a user runs it (issue 25), each step a fresh ``odin-ocp`` process:

1. ``odin-ocp import BAG --map MAP --vehicle problems/bluerov_2016.yaml`` of the sixteen bags in
   ``../shared/data/bluerov-2016/`` and ``../shared/data/bluerov-2016-days/`` (or
   ``$ODIN_OCP_SHARED_DATA``), each day with its map (:data:`MAPS`);
2. ``odin-ocp diagnose`` of all sixteen runs, no option but ``--vehicle`` (the timed chain);
3. the table: two folds, each ``diagnose FOLD --validate OTHER`` with no options, every run left
   out once; the runs of each fold mix the days and regimes (:data:`FOLDS`), never tuned to one.
   With ``--leave-one-out``, instead, each run is judged by a diagnosis of the other fifteen (16
   processes, about an hour on the 2-core machine; the chain is not timed): the nearest this set
   comes to fitting on every given run and judging runs of the same days it never saw.

Baseline, measured in the same run: one free-run simulation of one run (pitch_roll_2, 40.7 s,
8,552 rate samples) with the published model, in-process, after the model is built (what any fit
pays per evaluation), and the start-up of a process (``import odin_ocp``).

Prints, per left-out run and excited channel: the published sets' free-run fit % (final, PEM, as
this tool simulates them on the same stretch), ours, and ours minus the better published set;
the 5-s horizon fit % against holding the measured value; the summaries the issue asks for
(same-day 04-18 runs, other days, depth horizon against hold); the times.
Target: import of sixteen bags and the diagnosis of sixteen runs under 120 s on the 2-core machine.

Run: ``python benchmarks/realdata.py [--out DIR] [--leave-one-out [NAME,...]]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from processes import ROOT

sys.path.insert(0, str(ROOT / "src"))
PROBLEMS = ROOT / "problems"
VEHICLE = PROBLEMS / "bluerov_2016.yaml"
#: Each day's map (docs/import.md): the 04-18 map also reads the May bags.
MAPS = {"2016-03-21": "bluerov_2016_map_0321.yaml", "2016-04-04": "bluerov_2016_map_0404.yaml",
        "2016-04-18": "bluerov_2016_map.yaml", "2016-05-25": "bluerov_2016_map.yaml"}
BAGS = {
    "yaw_1": "bluerov-2016/yaw_1_2016-04-18-13-44-26", "yaw_2": "bluerov-2016/yaw_2_2016-04-18-13-46-47",
    "pitch_roll_1": "bluerov-2016/pitch_roll_1_2016-04-18-13-11-33",
    "pitch_roll_2": "bluerov-2016/pitch_roll_2_2016-04-18-13-25-02",
    "all_3": "bluerov-2016/all_3_2016-04-18-15-04-50", "all_4": "bluerov-2016/all_4_2016-04-18-15-06-06",
    "act_3_4": "bluerov-2016-days/act_3_4_test_2_2016-03-21-15-06-06",
    "act_1_2_5_6": "bluerov-2016-days/act_1_2_5_6_test_1_2016-03-21-15-23-37",
    "test1_t3_t4": "bluerov-2016-days/test1_t3_t4_2016-04-04-14-57-52",
    "test1_roll_pitch": "bluerov-2016-days/test1_roll_pitch_2016-04-04-15-11-53",
    "test1_all": "bluerov-2016-days/test1_all_2016-04-04-15-23-32",
    "sinPA1F05": "bluerov-2016-days/sinPA1F05_2016-05-25-08-24-36",
    "sinQA1F05": "bluerov-2016-days/sinQA1F05_2016-05-25-08-26-38",
    "sinRA1F05": "bluerov-2016-days/sinRA1F05_2016-05-25-08-30-43",
    "stepAllAttitude": "bluerov-2016-days/stepAllAttitude_2016-05-25-09-15-24",
    "sinDepthA05F01": "bluerov-2016-days/sinDepthA05F01_2016-05-25-09-37-41",
}
#: Two folds, each holding every day and, per day, one run of each regime it has.
FOLDS = (["yaw_1", "pitch_roll_1", "all_3", "act_3_4", "test1_roll_pitch", "sinRA1F05", "stepAllAttitude",
          "sinQA1F05"],
         ["yaw_2", "pitch_roll_2", "all_4", "act_1_2_5_6", "test1_t3_t4", "test1_all", "sinPA1F05",
          "sinDepthA05F01"])
SAME_DAY = ("yaw_1", "yaw_2", "pitch_roll_1", "pitch_roll_2", "all_3", "all_4")
TARGET = 120.0


def day_of(stem: str) -> str:
    return stem.rsplit("_", 1)[-1][:10]


def odin(*args: str) -> float:
    """Wall time of one ``odin-ocp`` process (exit 1 on failure)."""
    start = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    done = subprocess.run([sys.executable, "-m", "odin_ocp.cli", *args], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"odin-ocp {args[0]} failed: {done.stderr.strip().splitlines()[-1:]}")
    return time.perf_counter() - start


def published(runs: dict[str, Path], windows: dict[str, tuple[float, float]]) -> dict:
    """The published sets' free-run and horizon fit % on each run's judged stretch."""
    import numpy as np

    from odin_ocp.model.dynamics import OdinModel
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.diagnosis.free_run import simulate_free
    from odin_ocp.validation.runs.checks import run_part
    from odin_ocp.validation.runs.run_file import read_run

    out = {}
    for label, file in (("final", "bluerov_2016.yaml"), ("pem", "bluerov_2016_pem.yaml")):
        vehicle = load_vehicle(PROBLEMS / file)
        model = OdinModel(vehicle)
        out[label] = {}
        for name, path in runs.items():
            run = read_run(path)
            t0, t1 = windows.get(name, (run.time[0], run.time[-1]))
            run = run_part(run, np.flatnonzero((run.time >= t0 - 1e-9) & (run.time <= t1 + 1e-9)), name)
            residuals, poses = simulate_free([run], vehicle, None, None, model, ("z", "p", "q", "r"))
            out[label][name] = residuals.fit_percent(poses)
    return out


def baseline_simulation(path: Path) -> float:
    """Seconds of one free-run simulation of one run (model built and warm), median of 5."""
    from odin_ocp.model.dynamics import OdinModel
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.fitting.residuals import RunResiduals
    from odin_ocp.validation.runs.run_file import read_run

    vehicle = load_vehicle(VEHICLE)
    residuals = RunResiduals([read_run(path)], vehicle, model=OdinModel(vehicle), channels=("p", "q", "r"))
    theta = residuals.start([])
    times = []
    for _ in range(6):
        residuals.forget_plain()
        start = time.perf_counter()
        residuals.evaluate([], theta, jacobian=False)
        times.append(time.perf_counter() - start)
    return sorted(times[1:])[2]


def excited(name: str, vehicle_runs: dict[str, Path], channels) -> list[str]:
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.diagnosis.method import excited_channels
    from odin_ocp.validation.runs.run_file import read_run

    return excited_channels(read_run(vehicle_runs[name]), load_vehicle(VEHICLE), channels)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="directory for the runs and diagnoses (default: a temporary one)")
    parser.add_argument("--leave-one-out", nargs="?", const=",".join(BAGS), default=None, metavar="NAME,...",
                        help="judge each run (or each run named) by a diagnosis of the other fifteen, "
                             "instead of the two folds; the chain is not timed")
    args = parser.parse_args()
    alone = args.leave_one_out.split(",") if args.leave_one_out else []
    if unknown := [n for n in alone if n not in BAGS]:
        sys.exit(f"--leave-one-out: unknown run(s) {', '.join(unknown)} (known: {', '.join(BAGS)})")
    shared = Path(os.environ.get("ODIN_OCP_SHARED_DATA") or ROOT.parent / "shared" / "data")
    if not (shared / "bluerov-2016-days").is_dir():
        sys.exit(f"no bags in {shared} (set ODIN_OCP_SHARED_DATA)")
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="realdata_"))
    startup = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import odin_ocp"], env=dict(os.environ, PYTHONPATH=str(ROOT / "src")),
                   check=True)
    startup = time.perf_counter() - startup

    chain = time.perf_counter()
    runs = {}
    for name, stem in BAGS.items():
        odin("import", str(shared / f"{stem}.bag"), "--map", str(PROBLEMS / MAPS[day_of(stem)]),
             "--vehicle", str(VEHICLE), "--out", str(out / "runs" / name))
        runs[name] = out / "runs" / name / "run.csv"
    imports = time.perf_counter() - chain
    print(f"imported 16 bags in {imports:.1f} s", file=sys.stderr)
    if not alone:
        whole = odin("diagnose", *(str(p) for p in runs.values()), "--vehicle", str(VEHICLE), "--no-figures",
                     "--out", str(out / "all16"))
        chain = time.perf_counter() - chain
        print(f"diagnosed 16 runs in {whole:.1f} s", file=sys.stderr)

    splits = ([([n for n in BAGS if n != name], [name]) for name in alone] if alone
              else [FOLDS, FOLDS[::-1]])
    entries, folds = {}, []
    for k, (fitted, left_out) in enumerate(splits):
        directory = out / (f"alone_{left_out[0]}" if alone else f"fold{k + 1}")
        seconds = odin("diagnose", *(str(runs[n]) for n in fitted), "--validate", *(str(runs[n]) for n in left_out),
                       "--vehicle", str(VEHICLE), "--no-figures", "--out", str(directory))
        report = json.loads((directory / "diagnosis.json").read_text())
        folds.append((seconds, report.get("method", {}), [e["effect"] for e in report["selected"]]))
        entries.update({e["run"]: e for e in report["validation"]})
        print(f"fold {k + 1} of {len(splits)}: {seconds:.1f} s", file=sys.stderr)
    windows = {name: tuple(e.get("window", (-1e9, 1e9))) for name, e in entries.items()}
    theirs = published(runs, windows)

    print("fit % of each run left out (free run from its measured start; the published sets on the same stretch)")
    print(f"{'run':17s} {'ch':2s} {'final':>7s} {'PEM':>7s} {'ours':>7s} {'- best':>7s}   {'5-s horizon':>11s} {'hold':>6s}")
    gains = {"same day": [], "other days": []}
    depth = []
    for name in (n for n in BAGS if n in entries):
        entry = entries[name]
        channels = list(entry["final"]["fit_percent"])
        for channel in excited(name, runs, channels):
            final, pem = theirs["final"][name][channel], theirs["pem"][name][channel]
            ours = entry["final"]["fit_percent"][channel]
            horizon, hold = entry["horizon_fit_percent"][channel], entry["hold_fit_percent"][channel]
            gain = ours - max(final, pem)
            if channel == "z":
                depth.append((horizon, hold))
            else:
                gains["same day" if name in SAME_DAY else "other days"].append(gain)
            left = "; ".join(f"{s['from']:.1f}-{s['to']:.1f} s" for s in entry.get("left_out", []))
            print(f"{name:17s} {channel:2s} {final:7.1f} {pem:7.1f} {ours:7.1f} {gain:+7.1f}   {horizon:11.1f} {hold:6.1f}"
                  + (f"   left out {left}" if left else ""))
    for group, values in ((g, v) for g, v in gains.items() if v):
        below = sum(1 for g in values if g < -3.0)
        print(f"{group}: rates, ours - better published set: mean {sum(values) / len(values):+.1f}, "
              f"{below} of {len(values)} channels more than 3 points below it")
    if depth:
        print(f"depth: 5-s horizon fit % {sum(h for h, _ in depth) / len(depth):.1f} against "
              f"{sum(h for _, h in depth) / len(depth):.1f} holding the measured value (mean of {len(depth)} runs)")
    for k, (seconds, method, selected) in enumerate(folds):
        label = f"without {splits[k][1][0]}" if alone else f"fold {k + 1}"
        print(f"{label}: {seconds:.1f} s; segments {method.get('segments_s')}, loss {method.get('loss')}, "
              f"selection {method.get('selection')}; kept {', '.join(selected) or 'nothing'}")
    if alone:
        return 0
    simulation = baseline_simulation(runs["pitch_roll_2"])
    print()
    print(f"chain (import 16 bags + diagnose 16 runs): {chain:.1f} s wall (target {TARGET:.0f} s: "
          f"{'met' if chain < TARGET else 'NOT met'}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"  import: {imports:.1f} s; diagnose: {whole:.1f} s = {whole / simulation:,.0f} x the baseline")
    print(f"baseline: one free-run simulation of pitch_roll_2: {simulation * 1000:.1f} ms; "
          f"process start-up: {startup:.2f} s")
    return 0 if chain < TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
