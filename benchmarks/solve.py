"""Benchmark: bench_surge_6dof with our direct solver and with rockit.

Solves problems/bench_surge_6dof.yaml (rest-to-rest 4 m surge, |gamma_i| <= 5 N,
|phi|, |theta| <= 1.2 rad, N = 100, one RK4 step per interval, final state exact)
with ``odin_ocp.design.direct.DirectTranscription`` and with rockit
(``MultipleShooting(N=100, M=1, intg='rk')``, default options) in one run, then
prints both final times, both wall times and their ratio.

Checks that our final time is no worse than rockit's by more than 0.1 %. Exit 1 if not.

Ours (default variant "compiled") compiles its per-interval derivative blocks once and
caches them on disk (``~/.cache/odin_ocp``): the first run on a machine prints "cold"
(a ~2 s -O0 compile in the run, the -O3 library is built in the background), later runs
"warm". Both are honest wall times, build included; rockit is timed in the same run.

Run: ``python benchmarks/solve.py [--repeat K] [--variant compiled|sx|map|map+lbfgs|all]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "bench_surge_6dof.yaml"


def solve_rockit(problem, model):
    """The same problem through rockit with its default options; (final time, wall s)."""
    import rockit

    started = time.perf_counter()
    ocp = rockit.Ocp(T=rockit.FreeTime(20.0))
    x = ocp.state(12)
    u = ocp.control(8)
    p = ca.DM(model.p_nominal)
    ocp.set_der(x, model.rhs(x, u, p))
    ocp.subject_to(ocp.at_t0(x) == problem.initial)
    ocp.subject_to(ocp.at_tf(x) == problem.final)
    ocp.subject_to(problem.controls.lower <= (u <= problem.controls.upper))
    ocp.subject_to(-problem.attitude_bounds[0] <= (x[3] <= problem.attitude_bounds[0]))
    ocp.subject_to(-problem.attitude_bounds[1] <= (x[4] <= problem.attitude_bounds[1]))
    ocp.add_objective(ocp.T)
    ocp.solver("ipopt")
    ocp.method(rockit.MultipleShooting(N=problem.intervals, M=problem.substeps, intg="rk"))
    sol = ocp.solve()
    wall = time.perf_counter() - started
    return float(sol.value(ocp.T)), wall, ipopt_own_seconds(sol.stats), int(sol.stats["iter_count"])


def ipopt_own_seconds(stats: dict, total: float | None = None) -> float:
    """Ipopt's time outside the NLP function evaluations (its linear algebra, mostly MUMPS)."""
    functions = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))
    return float((stats["t_wall_total"] if total is None else total) - functions)


VARIANTS = ("compiled", "sx", "map", "map+lbfgs")


def solve_ours(problem, model, variant="sx"):
    """Our direct solver: 'compiled' (MX map, exact Hessian from compiled per-interval
    blocks, cached on disk: the first run compiles), 'sx' (one SX graph, exact Hessian),
    'map' (MX map of one SX interval, exact Hessian) or 'map+lbfgs' (the map with a
    limited-memory Hessian)."""
    from odin_ocp.design.direct import FAST_OPTIONS, DirectTranscription

    started = time.perf_counter()
    backend = variant.split("+")[0]
    options = FAST_OPTIONS if variant.endswith("lbfgs") else None
    direct = DirectTranscription(problem, model, ipopt_options=options, backend=backend)
    built = time.perf_counter()
    result = direct.solve()
    wall = time.perf_counter() - started
    result.ipopt_own = ipopt_own_seconds(direct.solver.stats(), result.solve_seconds)
    if backend == "compiled":
        from odin_ocp.common.compiled import compiling_enabled

        state = ("not compiled (no gcc or ODIN_OCP_NO_COMPILE): blocks in CasADi's virtual machine"
                 if not compiling_enabled() else
                 "cold: compiled in this run" if direct.compiled_cold else "warm: compiled blocks from the cache")
        print(f"ours ({variant}): {state}, {direct.compile_seconds:.3f} s of the build", flush=True)
    return result, wall, built - started


def main(argv=None) -> int:
    from odin_ocp.model.dynamics import OdinModel
    from odin_ocp.design.problem import load_problem

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-rockit", action="store_true", help="time our solver only")
    parser.add_argument("--variant", choices=(*VARIANTS, "all"), default="compiled",
                        help="our solver variant (default: compiled; all: every variant, the fastest "
                             "is compared)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="build and solve ours this many times (each from scratch; the ratio "
                             "uses the first, the others are printed for information)")
    args = parser.parse_args(argv)
    problem = load_problem(PROBLEM)
    model = OdinModel(problem.vehicle)
    backends = VARIANTS if args.variant == "all" else (args.variant,)
    best = None
    for backend in backends:
        walls = []
        for repeat in range(max(1, args.repeat)):
            result, ours_wall, ours_build = solve_ours(problem, model, backend)
            walls.append(ours_wall)
            print(f"ours ({backend}): T = {result.final_time:.6f} s, wall {ours_wall:.3f} s (build {ours_build:.3f} s, "
                  f"Ipopt {result.solve_seconds:.3f} s, {result.iterations} iterations, {result.ipopt_status}), "
                  f"re-simulation miss {result.resim_final_error['position'] * 1000:.3f} mm", flush=True)
            if repeat == 0:
                first = (result, ours_wall, backend)
        if len(walls) > 1:
            print(f"ours ({backend}): {len(walls)} runs, wall min {min(walls):.3f} s, median "
                  f"{float(np.median(walls)):.3f} s, max {max(walls):.3f} s")
        if best is None or first[1] < best[1]:
            best = first
    result, ours_wall, backend = best
    if args.skip_rockit:
        return 0
    rockit_time, rockit_wall, rockit_own, rockit_iterations = solve_rockit(problem, model)
    print(f"rockit: T = {rockit_time:.6f} s, wall {rockit_wall:.3f} s")
    ratio = rockit_wall / ours_wall
    print(f"speed-up (rockit wall / ours ({backend}) wall, first run): {ratio:.2f}x (target >= 30x)")
    # What no function evaluation speed can remove: Ipopt's own work (MUMPS factorisations,
    # about two per iteration with inertia corrections, and its vector algebra).
    print(f"Ipopt outside the function evaluations: ours {result.ipopt_own:.3f} s ({result.iterations} "
          f"iterations), rockit {rockit_own:.3f} s ({rockit_iterations} iterations); 30x leaves "
          f"{rockit_wall / 30:.3f} s for the whole solve")
    worse = (result.final_time - rockit_time) / rockit_time
    print(f"final time: ours - rockit = {result.final_time - rockit_time:+.6f} s ({worse * 100:+.4f} %)")
    if worse > 1e-3:
        print("FAIL: our final time is worse than rockit's by more than 0.1 %")
        return 1
    print("OK: our final time is no worse than rockit's by more than 0.1 %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
