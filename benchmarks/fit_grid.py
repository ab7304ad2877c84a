"""Benchmark: fits of a fast log on the joined grid against the sample grid (issue 25 item 9).

The 2016 BlueROV logs sample at about 270 Hz. A fit now integrates them on the nodes it needs
(each channel's first sample and the first command change in every 20 ms,
``odin_ocp.validation.fitting.sensitivities.MIN_STEP``) instead of one step per sample. Timed here,
each as a fresh process as a user runs it: ``odin-ocp diagnose`` of the six 2016-04-18 runs with
three runs of other days left out (act_3_4, test1_all, sinPA1F05), no other option,

- **baseline**: the sample grid (the same command with ``MIN_STEP`` set to 0 before it runs),
- **joined**: the command as shipped,

and their ratio, with each one's cross-validated score and the left-out runs' free-run fit %
(the mean over their excited channels, from the report), so that the speed is not bought with
the model. The bags: ``../shared/data/bluerov-2016*/`` (or ``$ODIN_OCP_SHARED_DATA``), imported
once with their day's map.

Run: ``python benchmarks/fit_grid.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from realdata import BAGS, MAPS, PROBLEMS, SAME_DAY, VEHICLE, day_of, odin

ROOT = Path(__file__).resolve().parents[1]
LEFT_OUT = ("act_3_4", "test1_all", "sinPA1F05")
BASELINE = ("import odin_ocp.validation.fitting.sensitivities as s; s.MIN_STEP = 0.0; "
            "from odin_ocp.cli import main; raise SystemExit(main(sys.argv[1:]))")


def diagnosed(arguments: list[str], baseline: bool) -> float:
    """Wall time of ``odin-ocp diagnose ARGUMENTS`` (``baseline``: on the sample grid)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    start = time.perf_counter()
    command = ([sys.executable, "-c", "import sys; " + BASELINE, *arguments] if baseline
               else [sys.executable, "-m", "odin_ocp.cli", *arguments])
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"diagnose failed: {done.stderr.strip().splitlines()[-1:]}")
    return time.perf_counter() - start


def scores(report: Path) -> tuple[float, float]:
    """(cross-validated score of the model kept, mean left-out free-run fit % over excited channels)."""
    diagnosis = json.loads(report.read_text())
    cv = diagnosis.get("cross_validation", {})
    kept = cv.get("models", [])[cv.get("chosen", 0)]["score"] if cv.get("models") else float("nan")
    cells = [v for entry in diagnosis.get("validation", []) for c, v in entry["final"]["fit_percent"].items()
             if c in ("p", "q", "r")]
    return kept, sum(cells) / len(cells) if cells else float("nan")


def main() -> int:
    shared = Path(os.environ.get("ODIN_OCP_SHARED_DATA") or ROOT.parent / "shared" / "data")
    if not (shared / "bluerov-2016").is_dir():
        sys.exit(f"no bags in {shared} (set ODIN_OCP_SHARED_DATA)")
    out = Path(tempfile.mkdtemp(prefix="fit_grid_"))
    runs = {}
    for name in (*SAME_DAY, *LEFT_OUT):
        stem = BAGS[name]
        odin("import", str(shared / f"{stem}.bag"), "--map", str(PROBLEMS / MAPS[day_of(stem)]),
             "--vehicle", str(VEHICLE), "--out", str(out / "runs" / name))
        runs[name] = str(out / "runs" / name / "run.csv")
    results = {}
    for label, baseline in (("baseline: the sample grid", True), ("joined grid", False)):
        target = out / ("sample" if baseline else "joined")
        arguments = ["diagnose", *(runs[n] for n in SAME_DAY), "--validate", *(runs[n] for n in LEFT_OUT),
                     "--vehicle", str(VEHICLE), "--no-figures", "--out", str(target)]
        wall = diagnosed(arguments, baseline)
        results[label] = (wall, *scores(target / "diagnosis.json"))
        print(f"{label}: {wall:.1f} s", file=sys.stderr)
    print(f"{'diagnose 6 runs, 3 left out':32s} {'wall s':>8s} {'ratio':>7s} {'CV score':>9s} {'left-out p q r':>15s}")
    base = results["baseline: the sample grid"][0]
    for label, (wall, cv, left_out) in results.items():
        print(f"{label:32s} {wall:8.1f} {base / wall:6.2f}x {cv:9.1f} {left_out:15.1f}")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
