"""Benchmark: the whole ``odin-ocp solve`` process against two whole rockit processes.

Problem: problems/bench_surge_6dof.yaml (rest-to-rest 4 m surge, every thruster
|gamma_i| <= 5 N, |phi|, |theta| <= 1.2 rad, N = 100, one RK4 step per interval, final
state exact). Every timing is the wall time of a fresh Python process, start-up included:

- **ours**: ``python -m odin_ocp.cli solve problems/bench_surge_6dof.yaml --out DIR``: direct
  solve, switching-time schedule, CVODES re-simulations, report, CSV, schedule and the three
  figures;
- **rockit (users)**: rockit as its users write it: ``x = ocp.state(12)``,
  ``u = ocp.control(8)``, ``ocp.set_der(x, f(x, u))`` with the dynamics as CasADi expressions
  of rockit's own symbols, ``MultipleShooting(N=100, M=1, intg='rk')``, Ipopt with default
  options and tol 1e-8;
- **rockit (tuned)**: the same with the model passed as an SX Function and ``expand=True``.

Rounds interleave the three so that the other load on the machine falls on all of them;
ratios are per round, then the median. "warm": our compiled derivative blocks are in the
cache (``~/.cache/odin_ocp``); the last run is "cold": ours with an empty cache (it compiles
the blocks at -O0 in the run), rockit's first process of the benchmark is printed as its cold.

Checks (exit 1 if one fails): our direct status Solve_Succeeded and T no worse than rockit's
by 0.1 %; schedule within 0.5 % of our direct T, at most 4 switchings per thruster,
re-simulated miss at most 1 cm. Targets printed beside the ratios: >= 6x (users), >= 3x (tuned).

Run: ``python benchmarks/solve.py [--rounds K] [--no-cold]``;
``python benchmarks/solve.py --rockit users|tuned`` runs one rockit process (what the
benchmark times).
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "bench_surge_6dof.yaml"


def rockit_process(style: str) -> int:
    """One rockit solve of the benchmark problem; prints a JSON line (T, iterations, status)."""
    import casadi as ca
    import rockit

    from odin_ocp.design.problem import load_problem
    from odin_ocp.model.dynamics import OdinModel, equations_of_motion

    problem = load_problem(PROBLEM)
    model = OdinModel(problem.vehicle)
    ocp = rockit.Ocp(T=rockit.FreeTime(20.0))
    x = ocp.state(12)
    u = ocp.control(8)
    p = ca.DM(model.p_nominal)
    if style == "users":
        ocp.set_der(x, equations_of_motion(x, u, p, model.allocation))
        options = {"ipopt.tol": 1e-8}
    else:
        ocp.set_der(x, model.rhs(x, u, p))
        options = {"ipopt.tol": 1e-8, "expand": True}
    ocp.subject_to(ocp.at_t0(x) == problem.initial)
    ocp.subject_to(ocp.at_tf(x) == problem.final)
    ocp.subject_to(problem.controls.lower <= (u <= problem.controls.upper))
    ocp.subject_to(-problem.attitude_bounds[0] <= (x[3] <= problem.attitude_bounds[0]))
    ocp.subject_to(-problem.attitude_bounds[1] <= (x[4] <= problem.attitude_bounds[1]))
    ocp.add_objective(ocp.T)
    ocp.solver("ipopt", options)
    ocp.method(rockit.MultipleShooting(N=problem.intervals, M=problem.substeps, intg="rk"))
    sol = ocp.solve()
    print(json.dumps({"final_time": float(sol.value(ocp.T)), "iterations": int(sol.stats["iter_count"]),
                      "status": str(sol.stats["return_status"])}))
    return 0


def timed(command: list[str], env: dict | None = None) -> tuple[float, str]:
    """Wall time of one whole process and its stdout."""
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"benchmark: {' '.join(command[:4])} failed:\n{done.stderr[-2000:]}")
    return wall, done.stdout


def ours(out: Path, env: dict | None = None) -> tuple[float, dict]:
    wall, _ = timed([sys.executable, "-m", "odin_ocp.cli", "solve", str(PROBLEM), "--out", str(out)], env)
    return wall, json.loads((out / "report.json").read_text())


def rockit_run(style: str) -> tuple[float, dict]:
    wall, stdout = timed([sys.executable, str(Path(__file__).resolve()), "--rockit", style])
    return wall, json.loads(stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds (default 2)")
    parser.add_argument("--no-cold", action="store_true", help="skip the cold (empty cache) run of ours")
    parser.add_argument("--rockit", choices=("users", "tuned"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.rockit:
        return rockit_process(args.rockit)

    scratch = Path(tempfile.mkdtemp(prefix="odin_bench_"))
    # Warm-up: fills our cache if empty (not timed as warm) and the file-system caches.
    ours(scratch / "warmup")
    rows = []
    for k in range(max(1, args.rounds)):
        wall_ours, report = ours(scratch / f"ours{k}")
        wall_users, users = rockit_run("users")
        wall_tuned, tuned = rockit_run("tuned")
        rows.append((wall_ours, wall_users, wall_tuned))
        d, s = report["direct"], report.get("schedule", {})
        print(f"round {k + 1}: ours {wall_ours:.2f} s (direct T = {d['final_time']:.6f} s {d['ipopt_status']}, "
              f"{d['iterations']} iterations; schedule T = {s.get('final_time', float('nan')):.6f} s), "
              f"rockit users {wall_users:.2f} s (T = {users['final_time']:.6f} s, {users['iterations']} "
              f"iterations, {users['status']}), rockit tuned {wall_tuned:.2f} s (T = {tuned['final_time']:.6f} s, "
              f"{tuned['iterations']} iterations); ratios {wall_users / wall_ours:.2f}x, "
              f"{wall_tuned / wall_ours:.2f}x", flush=True)
    rows = np.array(rows)
    users_ratio = float(np.median(rows[:, 1] / rows[:, 0]))
    tuned_ratio = float(np.median(rows[:, 2] / rows[:, 0]))
    print(f"warm, whole processes (median of {len(rows)} rounds): ours {np.median(rows[:, 0]):.2f} s, "
          f"rockit users {np.median(rows[:, 1]):.2f} s, rockit tuned {np.median(rows[:, 2]):.2f} s")
    print(f"speed-up vs rockit as users write it: {users_ratio:.2f}x (target >= 6x)")
    print(f"speed-up vs rockit tuned (SX Function, expand=True): {tuned_ratio:.2f}x (target >= 3x)")
    if not args.no_cold:
        env = {**os.environ, "ODIN_OCP_CACHE": str(scratch / "empty_cache")}
        wall_cold, _ = ours(scratch / "cold", env)
        print(f"cold: ours with an empty compile cache {wall_cold:.2f} s (compiles its blocks in the run); "
              f"rockit has no cache: its processes above are all it costs")

    failures = []
    d, s = report["direct"], report["schedule"]
    rockit_time = min(users["final_time"], tuned["final_time"])
    worse = (d["final_time"] - rockit_time) / rockit_time
    ratio = s["final_time"] / d["final_time"] - 1
    print(f"direct: {d['ipopt_status']}, T = {d['final_time']:.6f} s, {worse * 100:+.4f} % against rockit's "
          f"{rockit_time:.6f} s; schedule {ratio * 100:+.3f} % above direct, switchings {s['switchings']}, "
          f"miss {s['resim_final_error']['position'] * 100:.4f} cm")
    if d["ipopt_status"] != "Solve_Succeeded":
        failures.append("direct status is not Solve_Succeeded")
    if worse > 1e-3:
        failures.append("our direct T is worse than rockit's by more than 0.1 %")
    if ratio > 5e-3:
        failures.append("schedule more than 0.5 % above the direct optimum")
    if max(s["switchings"]) > 4:
        failures.append("a thruster switches more than 4 times")
    if s["resim_final_error"]["position"] > 0.01:
        failures.append("schedule re-simulation misses by more than 1 cm")
    for failure in failures:
        print(f"FAIL: {failure}")
    if not failures:
        print("OK: every optimum check holds")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
