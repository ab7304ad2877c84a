"""Switching-time parameterization: from direct controls to a few constant-thrust arcs.

1. **Read the structure** (:mod:`odin_ocp.design.switching.structure`): each control channel of the
   direct solution is classified interval by interval (at a bound, at zero, in between),
   short runs are merged, and the union of the channels' run boundaries makes the arcs.
   With the eight thrusters on a 6-DOF problem the arcs come from a per-thruster
   least-squares piecewise-constant fit instead; the class reading is then the fallback.
2. **Fix the arc sequence**: on each arc a channel is at a bound, at zero, or at a free level.
3. **Optimise** (:mod:`odin_ocp.design.switching.arc_nlp`). Arc durations (>= 0) and interior
   levels are chosen for minimum total time with the final state met. Each arc is cut into
   segments of about one direct interval, each integrated by the direct transcription's own
   RK4 interval with its start state a decision variable; the exact derivatives come from the
   direct transcription's compiled blocks. The guess is the direct solution's arcs. Arcs
   that shrink to zero are dropped. With a thruster lag (``thruster_lag.tau``) the nodes
   also carry the delivered thrust and the arcs integrate the lag's closed form, so the
   schedule is designed with the lag, which the direct stage leaves out.
4. **Verify** (:mod:`odin_ocp.design.acceptance`). The schedule is re-simulated with CVODES;
   its final-state error is reported (docs/spec.md section 8, ``schedule`` block). With a
   thruster delay (``thruster_delay.d``) the optimised arcs are what the thrusters must
   receive: the schedule to upload sends every command d s early
   (:func:`odin_ocp.model.schedule.delay_compensated`: first arc shorter by d, last one
   longer by d, same total), and that upload is re-simulated *with* the delay. Nothing
   sent arrives before t = d, so the arc NLP keeps the first arc at least d long. A lag is
   re-simulated as it is (the first command delivered at t = 0).

If the structure read cannot reach the target (Ipopt fails), the stage retries with a
richer structure (half the dwell, then every channel at a free level) before raising
:class:`~odin_ocp.common.errors.SolverError`. If a thruster switches more than
``max_switchings`` times, or there are more than ``max_arcs`` arcs, the dwell grows.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...common.errors import SolverError
from ...model.schedule import Schedule
from ...model.dynamics import LAG_FLOOR, lag_end_thrust
from ...model.schedule import delay_compensated
from ...model.simulate import Trajectory
from ...model.thrusters import wrench_to_commands
from .. import acceptance
from ..direct.transcription import DirectTranscription
from .arc_nlp import ScheduleNLP
from ..direct.solution import DirectResult
from .structure import Structure, fitted_structure, mean_structure, read_structure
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
    max_bound_violation : dict
    attempts : list of dict
        Every structure tried (dwell, arcs, final time or error).
    time_sensitivity : numpy.ndarray
        d T / d p of the schedule's own optimal time with its switching structure held, from
        the multipliers of the arc NLP (``-lam_p``), one entry per model parameter.
    delivered_schedule : Schedule or None
        The arcs the thrusters receive (``schedule`` before the delay compensation; the same
        schedule without a thruster delay).
    thruster_delay : float
        The delay ``schedule`` was advanced for, s (0: none).
    thruster_lag : float
        The lag ``tau`` the arcs were designed and re-simulated with, s (0: none).
    lag_end_offset : float
        With a lag, the largest difference (N) at the end between the thrust delivered and
        the commands that hold the vehicle at rest: what keeps pushing it once the schedule
        hands over to the hold.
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
    time_sensitivity: np.ndarray | None = None
    delivered_schedule: Schedule | None = None
    thruster_delay: float = 0.0
    thruster_lag: float = 0.0
    lag_end_offset: float = 0.0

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
            **({"thruster_delay": delay_report(self.thruster_delay, self.delivered_schedule)}
               if self.thruster_delay > 0 else {}),
            **({"thruster_lag": lag_report(self.thruster_lag, self.lag_end_offset)} if self.thruster_lag > 0 else {}),
        }


def delay_report(delay: float, delivered: Schedule) -> dict:
    """The ``thruster_delay`` block of a report: the delay the upload was advanced for, and
    whether the first arc had to be held at the delay (then the delay costs time)."""
    held = bool(delivered.durations[0] <= delay + 1e-9)
    return {"d": float(delay), "first_arc_shortened_by": float(delay), "last_arc_lengthened_by": float(delay),
            "delivered_first_arc": float(delivered.durations[0]), "first_arc_held_at_delay": held,
            "note": "every command is sent d s early, so the delayed thrusters receive the optimised arcs; "
                    + ("nothing sent arrives before t = d, so the first arc was held at d s and the delay "
                       "costs time" if held else
                       "the first arc is longer than d, so the delay costs no time")}


def lag_report(tau: float, end_offset: float) -> dict:
    """The ``thruster_lag`` block of a schedule report: the arcs are designed and re-simulated
    with the lag, and at the end the delivered thrust is still ``end_offset`` N off the hold."""
    if end_offset <= SETTLED_THRUST:
        note = ("the last arc settles the delivered thrust onto the commands that hold the vehicle at "
                "rest: handed over to the hold, the vehicle stays at the target")
    else:
        note = (f"the target is met at the end, where the thrusters still deliver up to {end_offset:.3g} N "
                f"off the commands that hold the vehicle at rest: handed over to the hold, the lagging "
                f"thrust moves the vehicle on for a few tau")
    return {"tau": float(tau), "modelled": True, "resim": "with the lag (the first command delivered at t = 0)",
            "end_thrust_off_hold": float(end_offset), "note": note}


#: Delivered thrust (N) off the hold commands below which a lagged schedule's end is settled.
SETTLED_THRUST = 1e-6


def lag_end_offset(model, schedule: Schedule, p: np.ndarray) -> float:
    """Largest |delivered - hold command| (N) at the end of ``schedule`` (the arcs the thrusters
    receive, the first command delivered at t = 0) for a lag ``tau`` of ``p``."""
    tau = float(model.lag_time_constant(p))
    commands = schedule.thrusts(model.vehicle)
    thrust = commands[0]
    for command, duration in zip(commands, schedule.durations):
        thrust = lag_end_thrust(command, thrust, duration, tau)
    hold = wrench_to_commands(model.vehicle, np.array(model.hold(p)).ravel())
    return float(np.max(np.abs(thrust - hold)))


# ------------------------------------------------------------- optimising
#: Longest RK4 step of the arc NLP, s: the schedule is the exact structure, so its time is
#: held to the integrator's accuracy (1e-6 relative on the BlueROV2's fast surge).
TARGET_STEP = 0.05


def segment_length(problem, result: DirectResult) -> float:
    """Segment length of the arc NLP: one direct interval, at most ``transcription.substeps``
    RK4 steps of :data:`TARGET_STEP` but at least a quarter interval (``schedule.substeps`` = 0), or
    ``transcription.substeps / schedule.substeps`` s (``schedule.substeps`` RK4 steps per second)."""
    if problem.schedule.substeps:
        return problem.substeps / problem.schedule.substeps
    # At most four segments per direct interval: a motion far longer than the transcription
    # is tuned for keeps a bounded NLP (its re-simulation then says whether it was accurate).
    return max(min(result.interval, TARGET_STEP * problem.substeps), result.interval / 4)


#: First try of the arc NLP: the monotone barrier near the direct arcs converges in ~10-30
#: iterations when it converges at all; beyond this many the adaptive barrier takes over.
MONOTONE_FIRST = {"ipopt.max_iter": 60}


def optimise(direct: DirectTranscription, result: DirectResult, structure: Structure,
             p: np.ndarray | None = None, ipopt_options: dict | None = None) -> tuple[Schedule, dict]:
    """Optimise durations and levels of a fixed structure (:class:`~odin_ocp.design.switching.arc_nlp.ScheduleNLP`);
    returns the schedule and Ipopt's information (``ipopt_status``, ``iterations``,
    ``solve_seconds``, ``acceptable``, ``time_sensitivity``).

    Raises
    ------
    SolverError
        Ipopt did not converge on this structure.
    """
    p = result.p if p is None else p
    durations = np.diff(structure.boundaries) * result.interval
    segment = segment_length(direct.problem, result)
    lag = float(direct.model.lag_time_constant(p))
    if lag > LAG_FLOOR and direct.problem.final_thrust is not None:
        structure, durations = settling_structure(direct.parameterisation, structure, durations, lag)
    by_wrench = not direct.model.thrust_maps_neutral(p)
    try:
        nlp = ScheduleNLP(direct, structure, durations, segment, {**MONOTONE_FIRST, **(ipopt_options or {})},
                          lag=lag, final_by_wrench=by_wrench)
        arcs = nlp.solve(result, durations, p)
    except SolverError:
        # Measured on surge_6dof_4m: the monotone barrier from the direct arcs can stall on a
        # structure (300 iterations) that the adaptive one solves in ~100.
        nlp = ScheduleNLP(direct, structure, durations, segment,
                          {"ipopt.mu_strategy": "adaptive", **(ipopt_options or {})}, lag=lag,
                          final_by_wrench=by_wrench)
        arcs = nlp.solve(result, durations, p)
    return arcs.schedule, {"ipopt_status": arcs.outcome.status, "iterations": arcs.outcome.iterations,
                           "solve_seconds": arcs.solve_seconds, "acceptable": arcs.outcome.acceptable,
                           "time_sensitivity": arcs.time_sensitivity}


def settling_structure(param, structure: Structure, durations: np.ndarray, tau: float
                       ) -> tuple[Structure, np.ndarray]:
    """``structure`` with one more arc at the end, every channel at a free level: with a lag
    it brings the delivered thrust to ``problem.final_thrust`` as the motion ends (a
    first-order lag only approaches a constant command; a command beyond the target reaches
    it in finite time). Guessed at the mirror of the last arc's level about zero thrust, for
    tau ln 2 s (the time a full reversal takes to cross zero)."""
    if structure.fixed is not None:
        raise SolverError(f"problem '{param.problem.name}': a settling arc for a lagged leg needs free levels "
                          f"(a pure motion with thrusters fixes every arc's controls)")
    zero = param.zero_scaled()
    last = []
    for i, cls in enumerate(structure.classes[-1]):
        last.append({"U": 1.0, "L": -1.0, "Z": zero[i]}.get(cls, structure.level_guess[structure.level_index[-1][i]]
                                                             if structure.level_index[-1][i] >= 0 else 0.0))
    first = len(structure.level_guess)
    guess = list(np.clip(2 * zero - np.array(last), -1.0, 1.0))
    settled = Structure(list(structure.boundaries) + [structure.boundaries[-1]],
                        [list(c) for c in structure.classes] + [["I"] * len(zero)],
                        [list(k) for k in structure.level_index] + [list(range(first, first + len(zero)))],
                        list(structure.level_guess) + guess, structure.min_dwell, None)
    return settled, np.append(durations, tau * np.log(2.0))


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


def _verify(direct, result, delivered, info, structure, p, switchings, attempts) -> SwitchingResult:
    delay = float(direct.model.transport_delay(p))
    schedule = delay_compensated(delivered, delay)
    check = acceptance.resimulate(direct.problem, direct.model, schedule, result.states[0], p, dt=0.02)
    return SwitchingResult(schedule=schedule, final_time=schedule.total_duration,
                           direct_final_time=result.final_time, switchings=switchings, resim=check.trajectory,
                           resim_final_error=check.final_error, success=check.ok,
                           ipopt_status=info["ipopt_status"], iterations=info["iterations"],
                           solve_seconds=info["solve_seconds"], structure=structure,
                           max_bound_violation=check.bound_violation, attempts=attempts,
                           time_sensitivity=info["time_sensitivity"], delivered_schedule=delivered,
                           thruster_delay=delay, thruster_lag=float(direct.model.lag_time_constant(p)),
                           lag_end_offset=lag_end_offset(direct.model, delivered, p)
                           if float(direct.model.lag_time_constant(p)) > 0 else 0.0)
