"""Concatenated motions: a list of legs solved one after the other, rests between them.

A problem file with ``legs`` (see :mod:`odin_ocp.design.problem`) gives each leg's target;
a leg starts, at rest, where the previous one ended. Every leg is solved on its own
(direct solution, then switching-time schedule) and the schedules are joined with
``rest`` seconds of hold (the wrench that keeps the vehicle at rest) between them.
With a thruster delay the joined schedule is advanced by it as a whole (the legs' own
uploads are not joined: each one's extra last d s would hold a leg's last command
into the rest).
With a thruster lag every leg ends with a settling arc that brings the delivered thrust
to the hold (so that the vehicle stays at its corner during the rest; the last leg's by
:func:`odin_ocp.design.pipeline.settled_problem`, as a single motion's), and
every leg after the first is designed from the thrust the legs and rests before it leave
(:func:`thrust_after`), not from equilibrium with its own first command.
The joined schedule is re-simulated as one with CVODES from the first leg's start,
so errors of early legs carry into later ones as they would on the vehicle; the
report gives the miss at every corner (leg end).

Example (``problems/rectangle_5x4.yaml``)::

    kind: problem
    name: rectangle_5x4
    rest: 3
    controls: {type: wrench, box: {F1: 13, F2: 13}}
    legs:
      - {pure: surge, final: {x: 5}}
      - {pure: sway, final: {x: 5, y: 4}}
      - {pure: surge, final: {x: 0, y: 4}}
      - {pure: sway, final: {x: 0, y: 0}}
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .acceptance import final_error
from ..model.dynamics import LAG_FLOOR, lag_end_thrust, vehicle_hold_wrench
from .problem import LegsProblem
from ..model.schedule import Arc, Schedule
from ..model.schedule import delay_compensated
from ..model.simulate import Trajectory, simulate
from .switching.schedule import count_switchings, delay_report
from ..model.thrusters import wrench_to_commands


@dataclass
class LegsResult:
    """Solutions of every leg, the joined schedule and its re-simulation.

    Attributes
    ----------
    problem : LegsProblem
    reports : list of dict
        Per-leg solve reports.
    schedule : Schedule
        Joined schedule (legs and rests).
    resim : Trajectory
        CVODES re-simulation of the joined schedule.
    corner_errors : list of dict
        ``final_error`` at the end of every leg.
    leg_end_arcs : list of int
        Index of the last arc of every leg in ``schedule``.
    delivered_schedule : Schedule
        The joined arcs the thrusters receive (``schedule`` before a thruster delay's
        compensation, see :func:`odin_ocp.model.schedule.delay_compensated`).
    """

    problem: LegsProblem
    reports: list
    schedule: Schedule
    resim: Trajectory
    corner_errors: list
    leg_end_arcs: list
    direct_results: list = field(default_factory=list)
    delivered_schedule: Schedule | None = None

    @property
    def success(self) -> bool:
        tol = [leg.tolerance for leg in self.problem.legs]
        corners_ok = all(e["position"] <= t.position and e["velocity"] <= t.velocity
                         for e, t in zip(self.corner_errors, tol))
        return corners_ok and all(r["status"] == "solved" for r in self.reports)

    @property
    def report(self) -> dict:
        """Solve report (docs/spec.md section 8) of the whole concatenated motion."""
        rest_total = self.problem.rest * (len(self.problem.legs) - 1)
        directs = [r["direct"] for r in self.reports]
        statuses = [d["ipopt_status"] for d in directs]
        worst = max((d["resim_final_error"] for d in directs), key=lambda e: e["position"])
        report = {
            "problem": self.problem.name,
            "status": "solved" if self.success else "failed",
            "direct": {
                "final_time": sum(d["final_time"] for d in directs) + rest_total,
                "ipopt_status": next((s for s in statuses if s != "Solve_Succeeded"), "Solve_Succeeded"),
                "iterations": sum(d["iterations"] for d in directs),
                "solve_seconds": sum(d["solve_seconds"] for d in directs),
                "resim_final_error": worst,
                "note": "sums over the legs (rests included in final_time); resim_final_error: worst leg",
            },
            "schedule": {
                "final_time": self.schedule.total_duration,
                "arcs": len(self.schedule.arcs),
                "switchings": count_switchings(self.schedule, self.problem.vehicle),
                "resim_final_error": self.corner_errors[-1],
                "corner_errors": self.corner_errors,
                "rest": self.problem.rest,
            },
            "legs": self.reports,
        }
        delay = self.schedule.compensated_delay
        if delay > 0:
            report["schedule"]["thruster_delay"] = delay_report(delay, self.delivered_schedule)
        return report


def solve_legs(problem: LegsProblem, model, progress=None, parallel: bool = False) -> LegsResult:
    """Solve every leg and join the schedules; see the module docstring.

    Raises
    ------
    SolverError
        A leg's direct or switching-time solve failed.
    """
    from .pipeline import solve_single

    reports, pieces, directs = [], [], []
    vehicle = problem.vehicle
    hold = vehicle_hold_wrench(vehicle)
    tau = float(model.lag_time_constant(model.p_nominal))
    carried = None
    hold_commands = wrench_to_commands(vehicle, hold)
    for k, leg in enumerate(problem.legs):
        if tau > LAG_FLOOR and k + 1 < len(problem.legs):
            # With a lag a leg that a rest follows must end on the hold thrust (else the
            # lagging thrust moves the vehicle off its corner during the rest) ...
            leg = replace(leg, final_thrust=hold_commands)
        if carried is not None:
            # ... and the next one starts from the thrust the rest (and the legs before) left.
            leg = replace(leg, initial_thrust=carried)
        report, direct, switching = solve_single(leg, model, True, progress, parallel=parallel)
        reports.append(report)
        directs.append(direct)
        # What the thrusters must receive; a thruster delay is compensated on the joined schedule.
        pieces.append(switching.delivered_schedule if switching is not None else direct.schedule())
        if tau > LAG_FLOOR:
            carried = thrust_after(pieces[-1], vehicle, leg.initial_thrust, tau, problem.rest, hold_commands)
    all_wrench = all(arc.kind == "wrench" for piece in pieces for arc in piece.arcs)
    rest_arc = (Arc(problem.rest, wrench=hold) if all_wrench
                else Arc(problem.rest, thrusts=wrench_to_commands(vehicle, hold)))
    arcs, leg_end = [], []
    for k, piece in enumerate(pieces):
        arcs.extend(piece.arcs if all_wrench else piece.as_thrusts(vehicle).arcs)
        leg_end.append(len(arcs) - 1)
        if k < len(pieces) - 1 and problem.rest > 0:
            arcs.append(rest_arc)
    delivered = Schedule(tuple(arcs), name=f"{problem.name}_schedule",
                         description=problem.description,
                         metadata={"problem": problem.name, "source": "concatenated legs",
                                   "rest": problem.rest})
    x0 = problem.legs[0].initial
    schedule = delay_compensated(delivered, float(model.transport_delay(model.p_nominal))).with_design(vehicle,
                                                                                                    initial=x0)
    trajectory = simulate(model, schedule, x0=x0, dt=0.05, method="cvodes")
    # A leg ends when the thrusters stop receiving its last arc (d s late with a delay).
    ends = trajectory.info.get("received_arc_end_states", trajectory.arc_end_states)
    corners = [final_error(leg, ends[i]) for leg, i in zip(problem.legs, leg_end)]
    return LegsResult(problem, reports, schedule, trajectory, corners, leg_end, directs, delivered)


def thrust_after(piece: Schedule, vehicle, start, tau: float, rest: float, hold: np.ndarray) -> np.ndarray:
    """Thrust that lagged thrusters deliver after ``piece`` (from ``start``; None: its first
    command) and ``rest`` s of the ``hold`` commands (closed form, as the simulators carry it)."""
    commands = piece.thrusts(vehicle)
    thrust = commands[0] if start is None else np.asarray(start, float)
    for command, duration in zip(commands, piece.durations):
        thrust = lag_end_thrust(command, thrust, duration, tau)
    return lag_end_thrust(hold, thrust, rest, tau) if rest > 0 else thrust


def write_legs_results(stage: Path, legs: LegsResult, figures: bool = True, worker=None) -> None:
    """report.json, schedule.yaml, trajectory.csv and figures of a concatenated motion."""
    from .pipeline import write_figures
    from ..common.fileio import write_json

    legs.schedule.save(stage / "schedule.yaml")
    write_json(stage / "report.json", legs.report)
    (stage / "trajectory.csv").write_text(legs.resim.to_csv(include_inputs=True))
    if figures:
        marks = np.array([[leg.initial[0], leg.initial[1]] for leg in legs.problem.legs]
                         + [[legs.problem.legs[-1].final[0], legs.problem.legs[-1].final[1]]])
        extra = adhoc_series(legs)
        write_figures(stage, legs.problem.name, legs.problem.vehicle, None, legs.schedule, legs.resim,
                      extra_series=extra, marks=marks, worker=worker)


def adhoc_series(legs: LegsResult):
    """The seed's ad hoc rectangle, simulated, for the x-y figure of a rectangle problem."""
    from ..common.series import Series
    from ..model.schedule import load_schedule

    if "rectangle" not in legs.problem.name or legs.problem.source is None:
        return []
    path = Path(legs.problem.source).parent / "rectangle_adhoc.yaml"
    if not path.exists():
        return []
    from ..model.dynamics import OdinModel

    adhoc = load_schedule(path)
    trajectory = simulate(OdinModel(legs.problem.vehicle), adhoc, dt=0.05)
    return [Series("seed's ad hoc rectangle (simulated)", trajectory.time, trajectory.states, style="--")]
