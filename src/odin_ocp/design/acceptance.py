"""When a solution counts: Ipopt's verdict, then an accurate re-simulation.

Both transcriptions accept a solution the same way:

1. :func:`ipopt_outcome` reads Ipopt's return status. ``Solve_Succeeded`` is a clean
   solve; ``Solved_To_Acceptable_Level`` converged only to Ipopt's looser acceptable
   tolerances and is reported as such (``acceptable``), never as a clean success;
   anything else did not converge and raises :class:`~odin_ocp.common.errors.SolverError`.
2. :func:`resimulate` integrates the solution's piecewise-constant controls with the
   accurate CVODES simulator and measures the final-state miss (:func:`final_error`) and
   the attitude-bound excess between nodes (:func:`bound_violation`); a miss beyond the
   problem's tolerance (:func:`within_tolerance`) fails the solution.

Solvers run inside :func:`solver_console`, which keeps CasADi's "NLP is overconstrained"
warning off the console: fixed start and end states make some equality constraints
redundant (consistent by construction), which CasADi counts as too many; Ipopt solves
them, and its verdict above is what counts.
"""

from __future__ import annotations

import contextlib
import io
import sys
from dataclasses import dataclass

import numpy as np

from ..common.errors import SolverError
from ..common.interrupts import raise_if_interrupted
from ..model.schedule import Schedule
from ..model.simulate import Trajectory, simulate
from .problem import Problem

#: Ipopt return statuses that count as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: The clean one.
SUCCEEDED = "Solve_Succeeded"
#: CasADi console lines that say nothing to a user of a fixed-end-state problem.
MEANINGLESS_WARNINGS = ("NLP is overconstrained",)


class _LineFilter(io.TextIOBase):
    """A text stream that passes whole lines to ``target`` unless they hold a meaningless warning."""

    def __init__(self, target):
        self.target = target
        self.pending = ""

    def write(self, text: str) -> int:
        # CasADi writes one warning in many small pieces: decide on whole lines.
        self.pending += text
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            if not any(w in line for w in MEANINGLESS_WARNINGS):
                self.target.write(line + "\n")
        return len(text)

    def flush(self) -> None:
        if self.pending and not any(w in self.pending for w in MEANINGLESS_WARNINGS):
            self.target.write(self.pending)
        self.pending = ""
        self.target.flush()


@contextlib.contextmanager
def solver_console():
    """Run a CasADi solver with :data:`MEANINGLESS_WARNINGS` kept off stderr (all else passes)."""
    stream = _LineFilter(sys.stderr)
    try:
        with contextlib.redirect_stderr(stream):
            yield
    finally:
        stream.flush()


@dataclass(frozen=True)
class IpoptOutcome:
    """Ipopt's verdict on one solve.

    Attributes
    ----------
    status : str
        Ipopt's return status.
    iterations : int
    converged : bool
        ``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``.
    acceptable : bool
        Converged only to the acceptable level (not a clean success).
    """

    status: str
    iterations: int
    converged: bool

    @property
    def acceptable(self) -> bool:
        return self.converged and self.status != SUCCEEDED


def ipopt_outcome(stats: dict, what: str, raise_on_failure: bool = True) -> IpoptOutcome:
    """Ipopt's verdict from ``solver.stats()``.

    Parameters
    ----------
    stats : dict
    what : str
        Names the NLP in the error (e.g. ``"problem 'surge': Ipopt"``).
    raise_on_failure : bool

    Raises
    ------
    SolverError
        Ipopt did not converge (its status and iterations are in the message).
    """
    status = str(stats.get("return_status", "unknown"))
    iterations = int(stats.get("iter_count", -1))
    if not 0 <= iterations < 10 ** 7:  # Ipopt stopped before its first iteration: no count
        iterations = 0
    converged = bool(stats.get("success", False)) or status in CONVERGED
    if not converged and raise_on_failure:
        # Ctrl-C inside an Ipopt callback ends the solve as an exception of Ipopt's own
        # (NonIpopt_Exception_Thrown): that is the user's interrupt, not a solver failure.
        raise_if_interrupted()
        cause = {"Invalid_Number_Detected": ": the model gives NaN or infinity where the solver looked (an effect "
                                            "outside the states it is defined for?)",
                 "Not_Enough_Degrees_Of_Freedom": ": more equalities than the controls can meet (the problem "
                                                  "fixes what the thrusters cannot move?)"}.get(status, "")
        raise SolverError(f"{what} did not converge (status {status}, {iterations} iterations){cause}")
    return IpoptOutcome(status, iterations, converged)


def final_error(problem: Problem, final_state: np.ndarray) -> dict:
    """Distance between the target and a final state (fixed components only).

    Returns ``position`` (m, Euclidean), ``attitude`` (deg, largest angle error),
    ``velocity`` (m/s, Euclidean) and ``angular_rate`` (deg/s, Euclidean).
    """
    target = problem.final
    diff = np.where(np.isfinite(target), final_state - np.nan_to_num(target), 0.0)
    angles = diff[3:6]
    angles = (angles + np.pi) % (2 * np.pi) - np.pi
    return {
        "position": float(np.linalg.norm(diff[0:3])),
        "attitude": float(np.degrees(np.max(np.abs(angles)))),
        "velocity": float(np.linalg.norm(diff[6:9])),
        "angular_rate": float(np.degrees(np.linalg.norm(diff[9:12]))),
    }


def within_tolerance(problem: Problem, error: dict) -> bool:
    """True when a :func:`final_error` is within the problem's tolerance."""
    tol = problem.tolerance
    return (error["position"] <= tol.position and error["attitude"] <= tol.attitude
            and error["velocity"] <= tol.velocity)


def bound_violation(problem: Problem, states: np.ndarray, controls: np.ndarray) -> dict:
    """Largest excess over the attitude bounds (deg) along ``states`` and over the control bounds."""
    over = np.abs(states[:, 3:5]) - problem.attitude_bounds
    c = problem.controls
    excess = np.maximum(controls - c.upper, c.lower - controls)
    if c.type == "wrench":
        excess = excess[:, list(np.flatnonzero(c.boxed))] if any(c.boxed) else np.zeros((1, 1))
    return {"attitude_deg": float(max(0.0, np.degrees(over.max()))),
            "controls": float(max(0.0, excess.max()))}


@dataclass(frozen=True)
class Resimulation:
    """An accurate re-simulation of a solution and its checks.

    Attributes
    ----------
    trajectory : Trajectory
    final_error : dict
        :func:`final_error` of its end state.
    bound_violation : dict
        :func:`bound_violation` along it.
    within_tolerance : bool
        The miss is within the problem's tolerance.
    ok : bool
        Within tolerance and no attitude excess beyond the attitude tolerance.
    """

    trajectory: Trajectory
    final_error: dict
    bound_violation: dict
    within_tolerance: bool
    ok: bool


def _miss(error: dict) -> str:
    return f"{error['position']:.4g} m, {error['attitude']:.4g} deg, {error['velocity']:.4g} m/s"


def failure_text(problem: Problem, direct, switching=None) -> str:
    """One sentence naming the stage whose re-simulation decides the failure.

    The switching-time schedule is what a user uploads (re-simulated with every effect,
    the command-history ones included), so its miss is named first; the direct solution's
    (checked without a thruster delay or lag, which its NLP does not model) follows when it
    misses too, or stands alone when only it misses or there is no schedule.
    """
    tol = problem.tolerance
    tolerance = f"(tolerance {tol.position:g} m, {tol.attitude:g} deg, {tol.velocity:g} m/s)"
    if switching is None or switching.success:
        return f"direct solution re-simulated misses the target: {_miss(direct.resim_final_error)} {tolerance}"
    text = f"schedule re-simulated misses the target: {_miss(switching.resim_final_error)} {tolerance}"
    if not direct.success:
        text += f"; the direct solution misses it too: {_miss(direct.resim_final_error)}"
    return text


def history_neutral(model, p: np.ndarray) -> np.ndarray:
    """``p`` without the command-history effects (``thruster_delay.d`` = ``thruster_lag.tau`` = 0):
    what the direct stage's grid is checked with, since its NLP models neither."""
    neutral = model.without_delay(p)
    neutral[model.index["thruster_lag.tau"]] = 0.0
    return neutral


def resimulate(problem: Problem, model, schedule: Schedule, x0: np.ndarray, p: np.ndarray, dt: float,
               controls: np.ndarray | None = None) -> Resimulation:
    """Re-simulate ``schedule`` from ``x0`` with CVODES and check it against ``problem``.

    ``controls`` (the decision controls, N / N m) are checked against the control bounds;
    by default none are (a schedule's arcs are checked at export). With a lag the thrust
    at t = 0 is ``problem.initial_thrust`` (default the first command).
    """
    trajectory = simulate(model, schedule, x0=x0, p=p, dt=dt, method="cvodes",
                          initial_thrust=getattr(problem, "initial_thrust", None))
    error = final_error(problem, trajectory.final_state)
    if controls is None:
        controls = np.zeros((1, problem.controls.size)) + problem.controls.lower
    violation = bound_violation(problem, trajectory.states, controls)
    within = within_tolerance(problem, error)
    ok = within and violation["attitude_deg"] <= problem.tolerance.attitude
    return Resimulation(trajectory, error, violation, within, ok)


__all__ = ["CONVERGED", "SUCCEEDED", "IpoptOutcome", "ipopt_outcome", "final_error", "within_tolerance",
           "bound_violation", "Resimulation", "resimulate", "history_neutral",
           "failure_text"]
