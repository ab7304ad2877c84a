"""Switching-time parameterization: from direct controls to a few constant-thrust arcs.

1. **Read the structure** (:mod:`odin_ocp.design.structure`): each control channel of the
   direct solution is classified interval by interval (at a bound, at zero, in between),
   short runs are merged, and the union of the channels' run boundaries makes the arcs.
   With the eight thrusters on a 6-DOF problem the arcs come from a per-thruster
   least-squares piecewise-constant fit instead; the class reading is then the fallback.
2. **Fix the arc sequence**: on each arc a channel is at a bound, at zero, or at a free level.
3. **Optimise.** Arc durations (>= 0) and interior levels are chosen for minimum total
   time with the final state met. Each arc is integrated with many RK4 steps (about
   one per 0.05 s of its initial length), with the state at each arc start a
   decision variable (multiple shooting across arcs). Arcs that shrink to zero are dropped.
4. **Verify** (:mod:`odin_ocp.design.acceptance`). The schedule is re-simulated with CVODES;
   its final-state error is reported (docs/spec.md section 8, ``schedule`` block).

If the structure read cannot reach the target (Ipopt fails), the stage retries with a
richer structure (half the dwell, then every channel at a free level) before raising
:class:`~odin_ocp.common.errors.SolverError`. If a thruster switches more than
``max_switchings`` times, or there are more than ``max_arcs`` arcs, the dwell grows.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..common.errors import SolverError
from ..model.schedule import Schedule
from ..model.simulate import Trajectory
from . import acceptance
from .direct import DirectTranscription
from .solution import DirectResult
from .structure import Structure, fitted_structure, mean_structure, read_structure
#: RK4 step aimed at inside an arc, s.
TARGET_STEP = 0.05
#: Arcs are cut into segments of about this length, each with its own start state.
SEGMENT = 1.0
#: Distinct admissible structures optimised per problem (the fastest schedule is kept).
CANDIDATES = 2


@dataclass
class SwitchingResult:
    """A switching-time schedule and its checks.

    Attributes
    ----------
    schedule : Schedule
    final_time : float
    direct_final_time : float
    switchings : list of int
        Thrust changes per thruster (eight entries).
    resim : Trajectory
    resim_final_error : dict
    success : bool
    ipopt_status : str
    iterations : int
    solve_seconds : float
    structure : Structure
    """

    schedule: Schedule
    final_time: float
    direct_final_time: float
    switchings: list
    resim: Trajectory
    resim_final_error: dict
    success: bool
    ipopt_status: str
    iterations: int
    solve_seconds: float
    structure: Structure
    max_bound_violation: dict = field(default_factory=dict)
    attempts: list = field(default_factory=list)

    @property
    def report(self) -> dict:
        """The ``schedule`` block of the solve report (docs/spec.md section 8, plus extras)."""
        return {
            "final_time": self.final_time,
            "arcs": len(self.schedule.arcs),
            "switchings": self.switchings,
            "resim_final_error": self.resim_final_error,
            "direct_final_time": self.direct_final_time,
            "ratio_to_direct": self.final_time / self.direct_final_time,
            "switch_times": [float(t) for t in self.schedule.start_times[1:]],
            "ipopt_status": self.ipopt_status,
            "iterations": self.iterations,
            "solve_seconds": self.solve_seconds,
            "min_dwell": self.structure.min_dwell,
            "max_bound_violation": self.max_bound_violation,
            "success": self.success,
        }


# ------------------------------------------------------------- optimising
def _segments(duration: float) -> int:
    return max(1, int(math.ceil(duration / SEGMENT - 1e-9)))


#: Ipopt options of the arc NLP. The guess (read off the direct solution) is close to
#: the optimum: a small initial barrier keeps Ipopt near it instead of re-centring.
SWITCHING_IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                   "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-8, "ipopt.max_iter": 300,
                   "ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-4,
                   "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6}


def optimise(direct: DirectTranscription, result: DirectResult, structure: Structure,
             p: np.ndarray | None = None, ipopt_options: dict | None = None) -> tuple[Schedule, dict]:
    """Optimise durations and levels of a fixed structure; returns the schedule and Ipopt info.

    Raises
    ------
    SolverError
        Ipopt did not converge on this structure.
    """
    prob, param = direct.problem, direct.parameterisation
    p = result.p if p is None else p
    zero = param.zero_scaled()
    n_arcs = structure.n_arcs
    nx = param.n_states
    h = result.interval
    d0 = np.diff(structure.boundaries) * h
    levels = ca.MX.sym("levels", len(structure.level_guess))
    durations = ca.MX.sym("d", n_arcs)
    segments = [_segments(d) for d in d0]
    xs = [[ca.MX.sym(f"x{a}_{s}", nx) for s in range(segments[a])] for a in range(n_arcs)]
    xs.append([ca.MX.sym("x_end", nx)])
    psym = ca.MX.sym("p", direct.model.n_params)
    gaps, extra = [], []
    arc_controls = []
    substeps = prob.schedule.substeps or int(math.ceil(SEGMENT / TARGET_STEP))
    segment_fn = param.arc_function(substeps, symbolic="SX")
    vsym = ca.SX.sym("v", param.n_controls)
    psx = ca.SX.sym("p", direct.model.n_params)
    residual = param.held_wrench_residual(vsym, psx)
    residual_fn = ca.Function("held", [vsym, psx], [residual]) if residual.numel() else None
    seen_controls: set = set()
    for a in range(n_arcs):
        v = []
        for i, cls in enumerate(structure.classes[a] if structure.fixed is None else ()):
            if cls == "U":
                v.append(1.0)
            elif cls == "L":
                v.append(-1.0)
            elif cls == "Z":
                v.append(float(zero[i]))
            else:
                v.append(levels[structure.level_index[a][i]])
        v = ca.vertcat(*v) if structure.fixed is None else ca.DM(structure.fixed[a])
        arc_controls.append(v)
        nodes = xs[a] + [xs[a + 1][0]]
        for s_ in range(segments[a]):
            gaps.append(nodes[s_ + 1] - segment_fn(nodes[s_], v, durations[a] / segments[a], psym))
        # Identical arc controls (a level shared over arcs) would repeat the held-wrench
        # equalities: keep one copy, or Ipopt sees a rank-deficient Jacobian.
        key = (tuple(structure.classes[a]), tuple(structure.level_index[a]))
        if residual_fn is not None and key not in seen_controls and structure.fixed is None:
            seen_controls.add(key)
            extra.append(residual_fn(v, psym))
    w = ca.vertcat(*[x for arc in xs for x in arc], durations, levels)
    lbw, ubw, w0 = [], [], []
    bounds = structure.boundaries
    for a in range(n_arcs + 1):
        for s_ in range(len(xs[a])):
            lo, hi = param.node_bounds(first=a == 0 and s_ == 0, last=a == n_arcs)
            if a == n_arcs:
                node = param.reduce(result.states[-1])
            else:
                # Guess: the direct nodes at the same fraction of the arc.
                k = bounds[a] + (bounds[a + 1] - bounds[a]) * s_ / len(xs[a])
                node = np.array([np.interp(k, np.arange(len(result.states)), result.states[:, i])
                                 for i in param.reduced_states])
            lbw.append(lo)
            ubw.append(hi)
            w0.append(np.clip(node, lo, hi))
    n_state_vars = sum(len(arc) for arc in xs) * nx
    lbw.append(np.zeros(n_arcs))
    ubw.append(np.full(n_arcs, 10 * result.final_time + 10))
    w0.append(d0)
    lbw.append(-np.ones(len(structure.level_guess)))
    ubw.append(np.ones(len(structure.level_guess)))
    w0.append(np.clip(structure.level_guess, -1, 1))
    g = ca.vertcat(*gaps, *extra)
    objective = ca.sum1(durations)
    solver = ca.nlpsol("switching", "ipopt", {"x": w, "p": psym, "f": objective, "g": g},
                       {**SWITCHING_IPOPT, **(ipopt_options or {})})
    started = _time.perf_counter()
    sol = solver(x0=np.concatenate(w0), lbx=np.concatenate(lbw), ubx=np.concatenate(ubw),
                 lbg=0.0, ubg=0.0, p=p)
    seconds = _time.perf_counter() - started
    outcome = acceptance.ipopt_outcome(solver.stats(), f"problem '{prob.name}': switching-time NLP on "
                                       f"{n_arcs} arcs")
    x = np.array(sol["x"]).ravel()
    off = n_state_vars
    dur = x[off:off + n_arcs]
    lev = x[off + n_arcs:]
    control_fn = ca.Function("arc_controls", [levels], arc_controls)
    scaled_arcs = [np.array(vk).ravel() for vk in control_fn.call([ca.DM(lev)])]
    thrusts, wrenches = param.physical_controls(np.array(scaled_arcs), p)
    keep = dur > 1e-7
    meta = {"problem": prob.name, "source": "switching-time optimisation",
            "direct_final_time": float(result.final_time)}
    name = f"{prob.name}_schedule"
    if prob.controls.type == "wrench":
        schedule = Schedule.from_wrenches(dur[keep], np.array(wrenches)[keep], name=name, metadata=meta)
    else:
        schedule = Schedule.from_thrusts(dur[keep], np.array(thrusts)[keep], name=name, metadata=meta)
    schedule = merge_equal_arcs(schedule)
    return schedule, {"ipopt_status": outcome.status, "iterations": outcome.iterations,
                      "solve_seconds": seconds}


def merge_equal_arcs(schedule: Schedule, tolerance: float = 1e-9) -> Schedule:
    """Join neighbouring arcs with the same command."""
    arcs = list(schedule.arcs)
    out = [arcs[0]]
    for arc in arcs[1:]:
        last = out[-1]
        a = last.wrench if last.wrench is not None else last.thrusts
        b = arc.wrench if arc.wrench is not None else arc.thrusts
        if last.kind == arc.kind and np.max(np.abs(a - b)) <= tolerance:
            out[-1] = type(arc)(last.duration + arc.duration, wrench=last.wrench, thrusts=last.thrusts)
        else:
            out.append(arc)
    return Schedule(tuple(out), schedule.name, schedule.description, dict(schedule.metadata))


def count_switchings(schedule: Schedule, vehicle, tolerance: float = 1e-6) -> list[int]:
    """Thrust changes between neighbouring arcs, per thruster (eight counts)."""
    thrusts = schedule.thrusts(vehicle)
    if len(thrusts) < 2:
        return [0] * thrusts.shape[1]
    return [int(n) for n in np.sum(np.abs(np.diff(thrusts, axis=0)) > tolerance, axis=0)]


# ------------------------------------------------------------- the stage
def switching_schedule(direct: DirectTranscription, result: DirectResult,
                       p: np.ndarray | None = None) -> SwitchingResult:
    """Derive, optimise and verify a switching-time schedule from a direct result.

    Parameters
    ----------
    direct : DirectTranscription
        The transcription that produced ``result`` (its model and control mapping are reused).
    result : DirectResult
    p : array, optional
        Parameter vector (default: the one ``result`` was solved for).

    Returns
    -------
    SwitchingResult

    Raises
    ------
    SolverError
        No structure tried reaches the target.
    """
    prob = direct.problem
    options = prob.schedule
    if prob.objective != "time":
        raise SolverError(f"problem '{prob.name}': the switching-time stage needs objective 'time'")
    p = result.p if p is None else np.asarray(p, float)
    scaled = direct.parameterisation.scaled(result.controls)
    zero = direct.parameterisation.zero_scaled()
    means = bool(prob.pure and prob.controls.type == "thrusters")
    # With the eight thrusters on a 6-DOF problem, thrusters can ride singular arcs
    # (holding an attitude): every run gets a free level, bounded by the limits.
    free = bool(not prob.pure and prob.controls.type == "thrusters")
    reader = (lambda dw, richer=False: mean_structure(scaled, zero, result.interval, dw)) if means else \
        (lambda dw, richer=False: read_structure(scaled, zero, result.interval, dw, free or richer,
                                                 options.max_switchings))
    attempts = []
    admissible, seen = [], set()
    dwell = max(options.min_dwell, 1e-9)
    coarsest = None
    # The finest structures within the caps (arcs, command changes per thruster): the dwell
    # grows by 1.2x; up to CANDIDATES distinct ones are optimised and the fastest kept.
    while len(admissible) < CANDIDATES and dwell < result.final_time:
        structure = reader(dwell)
        coarsest = structure
        key = (tuple(structure.boundaries), tuple(map(tuple, structure.classes)))
        if (structure.n_arcs <= options.max_arcs and structure.max_changes <= options.max_switchings
                and key not in seen):
            admissible.append(structure)
            seen.add(key)
        dwell *= 1.2
    if not admissible:
        admissible = [coarsest]
    fitted = None
    if free:
        # Six-DOF thrusters first get the per-channel fit, which spends each thruster's
        # switching budget on the runs where its direct control changes most.
        fitted = fitted_structure(scaled, result.interval, max(options.min_dwell, 1e-9),
                                  options.max_switchings, options.max_arcs)
        admissible.insert(0, fitted)
    best, last_error = None, None
    for structure in admissible + [None]:
        if best is not None and best.success and best.structure is fitted:
            # Measured on every 6-DOF problem: the fit beats the class reading (0.3-0.5 %
            # against 1.9-3 % over the direct time), so the class structures are only a fallback.
            break
        if structure is None:
            if best is not None:
                break
            # Nothing reached the target: the richer structure, every channel at a free level.
            structure = reader(admissible[0].min_dwell, True)
        try:
            schedule, info = optimise(direct, result, structure, p)
        except SolverError as exc:
            attempts.append({"min_dwell": structure.min_dwell, "arcs": structure.n_arcs, "error": str(exc)})
            last_error = exc
            continue
        switchings = count_switchings(schedule, prob.vehicle)
        verified = _verify(direct, result, schedule, info, structure, p, switchings, attempts)
        attempts.append({"min_dwell": structure.min_dwell, "arcs": structure.n_arcs,
                         "final_time": verified.final_time, "switchings": switchings})
        if best is None or (verified.success, -verified.final_time) > (best.success, -best.final_time):
            best = verified
    if best is not None:
        best.attempts = attempts
        return best
    raise SolverError(f"problem '{prob.name}': no switching structure reaches the target "
                      f"({len(attempts)} tried; last: {last_error})")


def _verify(direct, result, schedule, info, structure, p, switchings, attempts) -> SwitchingResult:
    check = acceptance.resimulate(direct.problem, direct.model, schedule, result.states[0], p, dt=0.02)
    return SwitchingResult(schedule=schedule, final_time=schedule.total_duration,
                           direct_final_time=result.final_time, switchings=switchings, resim=check.trajectory,
                           resim_final_error=check.final_error, success=check.ok,
                           ipopt_status=info["ipopt_status"], iterations=info["iterations"],
                           solve_seconds=info["solve_seconds"], structure=structure,
                           max_bound_violation=check.bound_violation, attempts=attempts)
