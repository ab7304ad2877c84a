"""Switching-time parameterization: from direct controls to a few constant-thrust arcs.

1. **Read the structure.** Each control channel (a thruster, or a boxed wrench
   component) of the direct solution is classified interval by interval: at its upper
   bound ``U``, at its lower bound ``L``, at zero ``Z`` or in between ``I``
   (within 2 % of the channel's range). Runs of one class shorter than the minimum
   dwell time are merged into their longer neighbour, then equal neighbours are joined.
2. **Fix the arc sequence.** The union of every channel's run boundaries cuts the
   horizon into global arcs; on each arc a channel is at a bound, at zero, or at a free
   level (one level per interior run of that channel).
   With the eight thrusters on a 6-DOF problem the arcs come instead from a
   least-squares piecewise-constant fit of each thruster (:func:`fitted_structure`): at
   most ``max_switchings + 1`` pieces per thruster, placed by dynamic programming where
   its direct control changes most, so a chattering singular arc (a thruster holding the
   pitch) gets pieces at its mean rather than being merged away; every piece is a free
   level and each thruster switches at its own times (the union of the cuts). The class
   reading is then the fallback.
3. **Optimise.** Arc durations (>= 0) and interior levels are chosen for minimum total
   time with the final state met. Each arc is integrated with many RK4 steps (about
   one per 0.05 s of its initial length), with the state at each arc start a
   decision variable (multiple shooting across arcs). Arcs that shrink to zero are dropped.
4. **Verify.** The schedule is re-simulated with CVODES; its final-state error is
   reported (docs/spec.md section 8, ``schedule`` block).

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

from .direct import CONVERGED, DirectResult, DirectTranscription, bound_violation, final_error, within_tolerance
from ..common.errors import SolverError
from ..model.schedule import Schedule
from ..model.simulate import Trajectory, simulate

#: Class tolerance, fraction of a channel's range.
CLASS_TOLERANCE = 0.02
#: RK4 step aimed at inside an arc, s.
TARGET_STEP = 0.05
#: Arcs are cut into segments of about this length, each with its own start state.
SEGMENT = 1.0
#: Distinct admissible structures optimised per problem (the fastest schedule is kept).
CANDIDATES = 2


@dataclass
class Structure:
    """A fixed arc sequence.

    Attributes
    ----------
    boundaries : list of int
        Interval indices where global arcs start (first 0), plus N at the end.
    classes : list of list of str
        ``classes[arc][channel]`` in ``U L Z I``.
    level_index : list of list of int
        For ``I`` entries, the index of the free level (shared over one run), else -1.
    level_guess : list of float
        Initial scaled level of each free level.
    min_dwell : float
    fixed : list of numpy.ndarray or None
        Per arc, fixed scaled controls (one of the direct controls of the arc) instead of
        bounds and levels. Used for pure motions with thrusters, where every direct control
        holds the other degrees of freedom exactly.
    """

    boundaries: list
    classes: list
    level_index: list
    level_guess: list
    min_dwell: float
    fixed: list | None = None

    @property
    def n_arcs(self) -> int:
        return len(self.boundaries) - 1

    @property
    def max_changes(self) -> int:
        """Most command changes any channel can make over the arcs (before optimising)."""
        if self.n_arcs < 2:
            return 0
        changes = [sum((self.classes[a][i], self.level_index[a][i]) != (self.classes[a + 1][i], self.level_index[a + 1][i])
                       for a in range(self.n_arcs - 1)) for i in range(len(self.classes[0]))]
        return max(changes)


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


# ------------------------------------------------------------- structure
def classify(scaled: np.ndarray, zero: np.ndarray) -> np.ndarray:
    """Class letters (N, n_channels) of scaled controls in [-1, 1]; ``zero`` is 0 N scaled."""
    tol = 2 * CLASS_TOLERANCE
    out = np.full(scaled.shape, "I", dtype="<U1")
    out[np.abs(scaled - zero) < tol] = "Z"
    out[scaled >= 1 - tol] = "U"
    out[scaled <= -1 + tol] = "L"
    return out


def _runs(labels: np.ndarray) -> list[list]:
    """[[label, start, stop], ...] of consecutive equal labels."""
    runs = []
    for k, lab in enumerate(labels):
        if runs and runs[-1][0] == lab:
            runs[-1][2] = k + 1
        else:
            runs.append([lab, k, k + 1])
    return runs


def _merge_short(runs: list[list], min_len: int) -> list[list]:
    runs = [list(r) for r in runs]
    # Neighbouring short runs of different classes are chattering around a singular
    # arc: they become one interior run (a free level) first.
    coalesced = []
    for r in runs:
        short = r[2] - r[1] < min_len
        if short and coalesced and coalesced[-1][3]:
            last = coalesced[-1]
            if last[0] != r[0]:
                last[0] = "I"
            last[2] = r[2]
        else:
            coalesced.append([r[0], r[1], r[2], short])
    runs = [r[:3] for r in coalesced]
    runs = _join_equal(runs)
    while len(runs) > 1:
        lengths = [r[2] - r[1] for r in runs]
        short = [i for i, n in enumerate(lengths) if n < min_len]
        if not short:
            break
        i = min(short, key=lambda j: lengths[j])
        # Give the short run to its longer neighbour.
        if i == 0:
            j = 1
        elif i == len(runs) - 1:
            j = i - 1
        else:
            j = i - 1 if lengths[i - 1] >= lengths[i + 1] else i + 1
        runs[j][1] = min(runs[j][1], runs[i][1])
        runs[j][2] = max(runs[j][2], runs[i][2])
        del runs[i]
        runs = _join_equal(runs)
    return runs


def _join_equal(runs: list[list]) -> list[list]:
    joined = [runs[0]]
    for r in runs[1:]:
        if r[0] == joined[-1][0] and r[0] != "I":
            joined[-1][2] = r[2]
        else:
            joined.append(r)
    return joined


def read_structure(scaled: np.ndarray, zero: np.ndarray, interval: float, min_dwell: float,
                   all_free: bool = False, max_changes: int | None = None) -> Structure:
    """The arc structure of scaled direct controls (N, n_channels); see the module docstring.

    With ``max_changes``, a channel whose runs would change more often than that gets a
    longer dwell of its own (the other channels keep theirs).
    """
    n, n_ch = scaled.shape
    labels = classify(scaled, zero)
    min_len = max(1, int(math.ceil(min_dwell / interval - 1e-9)))
    channel_runs = []
    for i in range(n_ch):
        length = min_len
        runs = _merge_short(_runs(labels[:, i]), length)
        while max_changes is not None and len(runs) - 1 > max_changes and length < n:
            length = max(length + 1, int(length * 1.2))
            runs = _merge_short(_runs(labels[:, i]), length)
        channel_runs.append(runs)
    if all_free:
        # Same arcs, but every run at a free level (bounded by the channel's limits).
        for runs in channel_runs:
            for r in runs:
                r[0] = "I"
    cuts = sorted({r[1] for runs in channel_runs for r in runs} | {n})
    classes, level_index, level_guess = [], [], []
    run_level = {}
    for a in range(len(cuts) - 1):
        start = cuts[a]
        row_c, row_l = [], []
        for i, runs in enumerate(channel_runs):
            run = next(r for r in runs if r[1] <= start < r[2])
            row_c.append(run[0])
            if run[0] == "I":
                key = (i, run[1])
                if key not in run_level:
                    run_level[key] = len(level_guess)
                    level_guess.append(float(np.mean(scaled[run[1]:run[2], i])))
                row_l.append(run_level[key])
            else:
                row_l.append(-1)
        classes.append(row_c)
        level_index.append(row_l)
    return Structure(cuts, classes, level_index, level_guess, min_dwell)


def piecewise_fit(values: np.ndarray, max_pieces: int, min_len: int) -> list[tuple[float, list[int]]]:
    """Least-squares piecewise-constant fits of one channel with 1..``max_pieces`` pieces.

    Dynamic programming over the cut positions (each piece at least ``min_len`` intervals):
    the exact optimum of the squared misfit, so a chattering singular arc is cut where its
    mean changes most and each piece's level is the mean of the direct controls on it
    (the same impulse).

    Returns
    -------
    list of (float, list of int)
        For ``k = 1..max_pieces`` pieces (as many as fit), the squared misfit and the cuts
        ``[0, ..., n]``.
    """
    values = np.asarray(values, float)
    n = len(values)
    c1 = np.concatenate([[0.0], np.cumsum(values)])
    c2 = np.concatenate([[0.0], np.cumsum(values ** 2)])
    best = np.full((max_pieces + 1, n + 1), np.inf)
    arg = np.zeros((max_pieces + 1, n + 1), dtype=int)
    best[0, 0] = 0.0
    fits = []
    for k in range(1, max_pieces + 1):
        for j in range(k * min_len, n + 1):
            i = np.arange((k - 1) * min_len, j - min_len + 1)
            total = c1[j] - c1[i]
            cost = best[k - 1, i] + (c2[j] - c2[i]) - total * total / (j - i)
            m = int(np.argmin(cost))
            best[k, j], arg[k, j] = cost[m], i[m]
        if not np.isfinite(best[k, n]):
            break
        cuts, j = [n], n
        for kk in range(k, 0, -1):
            j = int(arg[kk, j])
            cuts.append(j)
        fits.append((max(float(best[k, n]), 0.0), cuts[::-1]))
    return fits


#: A channel gets one more piece (one more switching) only if it lowers the squared misfit
#: of its scaled direct controls by at least this much (about one interval off by 0.7).
PIECE_GAIN = 0.5


def fitted_structure(scaled: np.ndarray, interval: float, min_dwell: float, max_switchings: int,
                     max_arcs: int | None = None, gain: float = PIECE_GAIN) -> Structure:
    """Arcs from a per-channel piecewise-constant fit of the direct controls, every piece a free level.

    Each channel spends its switching budget where its direct control changes most: it is
    fitted by :func:`piecewise_fit` with at most ``max_switchings + 1`` pieces of at least
    ``min_dwell``, adding a piece only while that lowers the misfit by ``gain``. Bang arcs
    come out as pieces at the bound, singular (chattering) arcs as pieces at their mean.
    Each piece is one free level, warm-started at its mean. The union of the channels' cuts
    makes the global arcs, so channels switch at their own times; while that gives more
    than ``max_arcs`` arcs, the two closest cuts are snapped into one.
    """
    n, n_ch = scaled.shape
    min_len = max(1, int(math.ceil(min_dwell / interval - 1e-9)))
    channel_cuts = []
    for i in range(n_ch):
        fits = piecewise_fit(scaled[:, i], max_switchings + 1, min_len)
        chosen = fits[0]
        for fit in fits[1:]:
            if chosen[0] - fit[0] < gain:
                break
            chosen = fit
        channel_cuts.append(chosen[1])
    cuts = sorted({c for cc in channel_cuts for c in cc})
    while max_arcs is not None and len(cuts) - 1 > max_arcs:
        # Too many arcs: the two closest cuts (of different channels) become one.
        gaps = np.diff(cuts)
        k = int(np.argmin(gaps))
        del cuts[k + 1 if k + 1 < len(cuts) - 1 else k]
    # Each channel's runs on the (snapped) global cuts.
    classes, level_index, level_guess = [], [], []
    for a in range(len(cuts) - 1):
        classes.append(["I"] * n_ch)
        level_index.append([-1] * n_ch)
    for i, cc in enumerate(channel_cuts):
        snapped = sorted({max(c for c in cuts if c <= x) for x in cc[:-1]}) + [n]
        for start, stop in zip(snapped[:-1], snapped[1:]):
            level = len(level_guess)
            level_guess.append(float(np.mean(scaled[start:stop, i])))
            for a in range(len(cuts) - 1):
                if start <= cuts[a] < stop:
                    level_index[a][i] = level
    return Structure(list(cuts), classes, level_index, level_guess, min_dwell)


def mean_structure(scaled: np.ndarray, zero: np.ndarray, interval: float, min_dwell: float) -> Structure:
    """Arcs read as in :func:`read_structure`, each with its most typical direct control fixed on it."""
    structure = read_structure(scaled, zero, interval, min_dwell)
    b = structure.boundaries
    fixed = []
    for a in range(structure.n_arcs):
        block = scaled[b[a]:b[a + 1]]
        # The direct control most typical of the arc (closest to its median): it holds the
        # other degrees of freedom exactly, and a bang arc keeps its bound (a mean would
        # be pulled off it by the interval that holds the switch).
        typical = np.argmin(np.linalg.norm(block - np.median(block, axis=0), axis=1))
        fixed.append(block[typical])
    structure.fixed = fixed
    structure.level_guess = []
    return structure


# ------------------------------------------------------------- optimising
def _segments(duration: float, segment: float = SEGMENT) -> int:
    return max(1, int(math.ceil(duration / segment - 1e-9)))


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
    prob = direct.problem
    p = result.p if p is None else p
    zero = _zero_scaled(direct)
    n_arcs = structure.n_arcs
    nx = len(direct.reduced_states)
    red = list(direct.reduced_states)
    h = result.interval
    d0 = np.diff(structure.boundaries) * h
    levels = ca.MX.sym("levels", len(structure.level_guess))
    durations = ca.MX.sym("d", n_arcs)
    segments = [_segments(d, prob.schedule.segment) for d in d0]
    xs = [[ca.MX.sym(f"x{a}_{s}", nx) for s in range(segments[a])] for a in range(n_arcs)]
    xs.append([ca.MX.sym("x_end", nx)])
    psym = ca.MX.sym("p", direct.model.n_params)
    gaps, extra = [], []
    arc_controls = []
    substeps = prob.schedule.substeps or int(math.ceil(prob.schedule.segment / TARGET_STEP))
    segment_fn = direct.arc_function(substeps, symbolic="SX")
    vsym = ca.SX.sym("v", direct.n_controls)
    psx = ca.SX.sym("p", direct.model.n_params)
    residual = direct.held_wrench_residual(vsym, psx)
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
    lo_state, hi_state = direct._state_bounds()
    lbw, ubw, w0 = [], [], []
    bounds = structure.boundaries
    for a in range(n_arcs + 1):
        for s_ in range(len(xs[a])):
            lo, hi = lo_state.copy(), hi_state.copy()
            if a == 0 and s_ == 0:
                fixed = np.isfinite(prob.initial)[red]
                lo[fixed] = hi[fixed] = prob.initial[red][fixed]
            if a == n_arcs:
                fixed = np.isfinite(prob.final)[red]
                lo[fixed] = hi[fixed] = prob.final[red][fixed]
                node = result.states[-1, red]
            else:
                # Guess: the direct nodes at the same fraction of the arc.
                k = bounds[a] + (bounds[a + 1] - bounds[a]) * s_ / len(xs[a])
                node = np.array([np.interp(k, np.arange(len(result.states)), result.states[:, i]) for i in red])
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
    stats = solver.stats()
    status = str(stats.get("return_status"))
    if not (stats.get("success") or status in CONVERGED):
        raise SolverError(f"problem '{prob.name}': switching-time NLP on {n_arcs} arcs did not converge "
                          f"(status {status})")
    x = np.array(sol["x"]).ravel()
    off = n_state_vars
    dur = x[off:off + n_arcs]
    lev = x[off + n_arcs:]
    control_fn = ca.Function("arc_controls", [levels], arc_controls)
    scaled_arcs = [np.array(vk).ravel() for vk in control_fn.call([ca.DM(lev)])]
    thrust_fn = direct._control_function()
    thrusts, wrenches = [], []
    for v in scaled_arcs:
        th, wr = thrust_fn(v, p)
        thrusts.append(np.array(th).ravel())
        wrenches.append(np.array(wr).ravel())
    keep = dur > 1e-7
    meta = {"problem": prob.name, "source": "switching-time optimisation",
            "direct_final_time": float(result.final_time)}
    name = f"{prob.name}_schedule"
    if prob.controls.type == "wrench":
        schedule = Schedule.from_wrenches(dur[keep], np.array(wrenches)[keep], name=name, metadata=meta)
    else:
        schedule = Schedule.from_thrusts(dur[keep], np.array(thrusts)[keep], name=name, metadata=meta)
    schedule = merge_equal_arcs(schedule)
    return schedule, {"ipopt_status": status, "iterations": int(stats.get("iter_count", -1)),
                      "solve_seconds": seconds}


def _zero_scaled(direct: DirectTranscription) -> np.ndarray:
    c = direct.problem.controls
    centre, half = (c.upper + c.lower) / 2, (c.upper - c.lower) / 2
    zero = np.where(half > 0, -centre / np.where(half > 0, half, 1.0), 0.0)
    if c.type == "wrench" and direct.problem.pure:
        from ..model.parameters import DOFS
        return zero[[DOFS.index(direct.problem.pure)]]
    return zero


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
    scaled = direct.scaled(result.controls)
    zero = _zero_scaled(direct)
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
    prob = direct.problem
    x0 = result.states[0]
    trajectory = simulate(direct.model, schedule, x0=x0, p=p, dt=0.02, method="cvodes")
    error = final_error(prob, trajectory.final_state)
    violation = bound_violation(prob, trajectory.states, np.zeros((1, prob.controls.size)) + prob.controls.lower)
    ok = within_tolerance(prob, error) and violation["attitude_deg"] <= prob.tolerance.attitude
    return SwitchingResult(schedule=schedule, final_time=schedule.total_duration,
                           direct_final_time=result.final_time, switchings=switchings, resim=trajectory,
                           resim_final_error=error, success=ok, ipopt_status=info["ipopt_status"],
                           iterations=info["iterations"], solve_seconds=info["solve_seconds"],
                           structure=structure, max_bound_violation=violation, attempts=attempts)
