"""One problem from file to schedule: the direct solve, then the switching-time schedule.

:func:`solve_single` is what ``odin-ocp solve`` runs for a problem without legs
(:mod:`odin_ocp.design.legs` runs it once per leg); :func:`write_figures` draws the
figures the command leaves in its result directory (the node CSV is
:meth:`odin_ocp.design.direct.solution.DirectResult.to_csv`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..common.series import Series, is_planar
from ..model.thrusters import thruster_groups


@dataclass
class SolutionFigures:
    """What ``states.png``, ``thrusts.png`` and ``xy.png`` draw: plain arrays, so that a
    figure process (:func:`figure_worker`) can be handed them."""

    name: str
    vehicle_name: str
    series: list
    wrench_time: np.ndarray
    wrench: np.ndarray
    thrust_time: np.ndarray
    thrusts: np.ndarray
    limits: tuple
    marks: np.ndarray | None = None
    groups: list | None = None

    def draw(self, stage: Path, parallel: bool = False) -> None:
        """Write the figures into ``stage``; ``parallel``: the states figure, the slowest,
        in a forked process beside the others."""
        from ..common.forked import ForkedCall

        states = ForkedCall(lambda: self._states(stage), parallel=parallel, what="states figure")
        try:
            self._thrusts_and_path(stage)
        finally:
            states.result()

    def _states(self, stage: Path) -> None:
        from ..common.plots import save_figure, states_figure

        figure = states_figure(self.series, self.wrench_time, self.wrench,
                               title=f"{self.name} ({self.vehicle_name})")
        save_figure(figure, stage / "states.png", tight=False)

    def _thrusts_and_path(self, stage: Path) -> None:
        from ..common.plots import save_figure, thrusts_figure, xy_figure

        save_figure(thrusts_figure(self.thrust_time, self.thrusts, self.limits, title=self.name, groups=self.groups),
                    stage / "thrusts.png", tight=False)
        if any(is_planar(s.states) for s in self.series) or self.marks is not None:
            save_figure(xy_figure(self.series, title=self.name, marks=self.marks), stage / "xy.png", tight=False)


def solution_figures(name: str, vehicle, direct_result=None, schedule=None, trajectory=None,
                     extra_series=(), marks=None) -> SolutionFigures:
    """The figures of a direct result and/or a schedule's re-simulation (nothing drawn yet)."""
    series = []
    if direct_result is not None:
        series.append(Series("direct (nodes)", direct_result.time, direct_result.states, style="-."))
        if direct_result.resim is not None:
            series.append(Series("direct, CVODES re-simulation", direct_result.resim.time,
                                 direct_result.resim.states, style=":"))
    if trajectory is not None:
        series.append(Series("schedule, CVODES re-simulation", trajectory.time, trajectory.states, style="-"))
    series.extend(extra_series)
    if trajectory is not None:
        wrench_time, wrench = trajectory.time, trajectory.wrench
        thrust_time = np.append(schedule.start_times, schedule.total_duration)
        thrusts = schedule.thrusts(vehicle)
        thrusts = np.vstack([thrusts, thrusts[-1]])
    else:
        wrench_time = direct_result.time
        wrench = np.vstack([direct_result.wrench, direct_result.wrench[-1]])
        thrust_time = direct_result.time
        thrusts = np.vstack([direct_result.thrusts, direct_result.thrusts[-1]])
    return SolutionFigures(name, vehicle.name, series, np.asarray(wrench_time), np.asarray(wrench),
                           np.asarray(thrust_time), np.asarray(thrusts),
                           (np.asarray(vehicle.thrust_forward), np.asarray(vehicle.thrust_reverse)), marks,
                           thruster_groups(vehicle))


def _import_plots() -> None:
    from ..common import plots  # noqa: F401 - matplotlib's import is the slow part of a figure


def _draw_in_worker(figures: SolutionFigures, stage: Path, parallel: bool) -> None:
    figures.draw(stage, parallel=parallel)


def figure_worker(parallel: bool = True):
    """A :class:`~odin_ocp.common.forked.WarmWorker` that imports matplotlib now, while the
    caller solves; hand it to :func:`write_figures`. Without ``parallel`` (or fork) a
    stand-in that draws in the caller."""
    from ..common.forked import WarmWorker

    return WarmWorker(_import_plots, parallel=parallel, what="figure")


def write_figures(stage: Path, name: str, vehicle, direct_result=None, schedule=None, trajectory=None,
                  extra_series=(), marks=None, worker=None) -> None:
    """states.png, thrusts.png, xy.png of a direct result and/or a schedule's re-simulation.

    With a :func:`figure_worker`, drawn there (two processes); otherwise here.
    """
    figures = solution_figures(name, vehicle, direct_result, schedule, trajectory, extra_series, marks)
    if worker is None:
        figures.draw(stage)
    else:
        worker.call(_draw_in_worker, figures, stage, worker.forked)


#: Interval length (s) beyond which a solve is warned to be long: the motions the
#: transcription is tuned for take 0.1-0.2 s per interval at N = 100.
LONG_INTERVAL = 2.0


def settled_problem(problem, model, whatever_the_lag: bool = False):
    """``problem`` asking, with a thruster lag, to end on the hold thrust when it ends at rest.

    A first-order lag only approaches a command: a rest-to-rest schedule that ends on its
    braking arc hands the hold a thrust still braking, and the vehicle moves on for a few
    tau. With ``final_thrust`` set to the hold commands the switching-time schedule ends
    with a settling arc instead (:func:`odin_ocp.design.switching.schedule.settling_structure`,
    as every leg a rest follows). Unchanged without a lag, with a given ``final_thrust``,
    a final velocity left free or not zero, or a pure motion with thrusters (its arcs'
    controls are fixed: no free level to settle with). ``whatever_the_lag``: settle also
    when the model's own lag is zero (a sweep that gives the lag other values; without a
    lag the target thrust is ignored).
    """
    from dataclasses import replace

    from ..model.dynamics import LAG_FLOOR, station_keeping_wrench
    from ..model.thrusters import wrench_to_commands
    from .problem import DOF_STATES

    lagged = whatever_the_lag or float(model.lag_time_constant(model.p_nominal)) > LAG_FLOOR
    if not lagged or problem.final_thrust is not None:
        return problem
    if problem.pure and problem.controls.type == "thrusters":
        return problem
    velocities = [DOF_STATES[problem.pure][1]] if problem.pure else list(range(6, 12))
    final = np.asarray(problem.final, float)[velocities]
    if not (np.all(np.isfinite(final)) and np.all(final == 0)):
        return problem
    hold = np.array(station_keeping_wrench(problem.vehicle.parameter_vector())).ravel()
    return replace(problem, final_thrust=wrench_to_commands(problem.vehicle, hold))


def solve_single(problem, model, with_schedule: bool = True, progress=None, parallel: bool = False,
                 settle: bool = True):
    """Direct solution, and the switching-time schedule; returns (report, direct, switching).

    With a thruster lag a rest-to-rest schedule ends on the hold thrust (:func:`settled_problem`;
    ``settle=False``: on its last arc, the thrust handed over still lagging).

    Pure motions (two states) solve with the exact Hessian from the bang-bang guess
    (~15 iterations). Full 12-state problems run
    :meth:`~odin_ocp.design.direct.transcription.DirectTranscription.solve_quasi_newton_first` (a
    limited-memory phase, then the exact Hessian to ``Solve_Succeeded``) and the exact
    Hessian from the same guess: two local optima, the better reported, the schedule read
    off both and the faster kept. All on the compiled derivative blocks (docs/solving.md). A stop at Ipopt's acceptable level is kept in the
    report (``ipopt_status``, ``warnings``) and never passes as a clean solve.

    ``parallel=True`` runs the second local solve and its schedule in a forked process
    beside the first (:class:`~odin_ocp.common.forked.ForkedCall`), with the same results;
    only a caller that knows it runs no threads (the ``solve`` command) asks for it.
    """
    from ..common.forked import ForkedCall
    from .direct.transcription import DirectTranscription

    started = time.perf_counter()
    if settle and with_schedule:
        problem = settled_problem(problem, model)
    direct = DirectTranscription(problem, model)
    guess = direct.bang_bang_guess()
    horizon = direct.guess_final_time(guess)
    if progress:
        progress(f"{problem.name}: NLP built ({time.perf_counter() - started:.1f} s), solving")
        if horizon / problem.intervals > LONG_INTERVAL:
            progress(f"{problem.name}: warning: the bang-bang guess takes {horizon:.4g} s, "
                     f"{horizon / problem.intervals:.3g} s per interval at N = {problem.intervals}: expect a "
                     f"long solve (minutes) or a failure; a shorter motion or more --intervals helps")
    schedule_wanted = with_schedule and problem.schedule.enabled and problem.objective == "time"
    second = None
    if not problem.pure:
        # The NLP is not convex: the exact Hessian from the same guess reaches another local
        # optimum, better on surge_6dof_4m (10.4605 s against 10.4709 s), and its arcs can
        # carry the faster schedule (bench_surge_6dof: 17.3272 s against 17.3486 s;
        # docs/solving.md). Both are solved; the best direct optimum is reported, the
        # fastest schedule kept.
        second = ForkedCall(lambda: _second_optimum(direct, guess, schedule_wanted, problem.name, progress),
                            parallel=parallel, what="second direct solve")
    try:
        if problem.pure:
            result = direct.solve(initial_guess=guess)
        else:
            result = direct.solve_quasi_newton_first(initial_guess=guess)
        if progress:
            progress(f"{problem.name}: direct T = {result.final_time:.6f} s ({result.ipopt_status}, "
                     f"{result.iterations} iterations, {result.solve_seconds:.2f} s)")
        stages = [(result, _schedule_or_error(direct, result) if schedule_wanted else None)]
    except BaseException:
        if second is not None:
            second.cancel()
        raise
    if second is not None:
        other, other_stage = second.result()
        if other is not None:
            stages.append((other, other_stage))
        clean = [c for c, _ in stages if c.success and c.ipopt_status == "Solve_Succeeded"] or [result]
        result = min(clean, key=lambda c: c.final_time)
    switching = None
    if schedule_wanted:
        switching = _fastest_schedule([stage for _, stage in stages])
        switching.direct_final_time = result.final_time
        # export and simulate take the vehicle (and voltage) it was designed for from the file,
        # simulate the initial state.
        switching.schedule = switching.schedule.with_design(problem.vehicle, initial=problem.initial)
        if progress:
            progress(f"{problem.name}: schedule T = {switching.final_time:.6f} s, "
                     f"{len(switching.schedule.arcs)} arcs ({switching.ipopt_status}, "
                     f"{switching.solve_seconds:.2f} s)")
    ok = result.success and (switching is None or switching.success)
    report = {"problem": problem.name, "status": "solved" if ok else "failed", "direct": result.report}
    if switching is not None:
        report["schedule"] = switching.report
    report["vehicle"] = problem.vehicle.name
    report["tolerance"] = vars(problem.tolerance)
    report["wall_seconds"] = time.perf_counter() - started
    warnings = [f"{stage}: Ipopt stopped at its acceptable level ({status}), not a clean Solve_Succeeded"
                for stage, status in (("direct", result.ipopt_status),
                                      ("schedule", switching.ipopt_status if switching else None))
                if status == "Solved_To_Acceptable_Level"]
    if switching is None and result.unmodelled_lag_warning:
        warnings.append(result.unmodelled_lag_warning)
    if warnings:
        report["warnings"] = warnings
    if not ok:
        report["failure"] = _failure_text(problem, result, switching)
    return report, result, switching


def _second_optimum(direct, guess, schedule_wanted: bool, name: str, progress):
    """(direct result, schedule or SolverError) of the exact-Hessian solve, or (None, None)
    when it does not reach Solve_Succeeded."""
    other = direct.solve(initial_guess=guess, raise_on_failure=False)
    if not (other.success and other.ipopt_status == "Solve_Succeeded"):
        return None, None
    if progress:
        progress(f"{name}: second direct optimum T = {other.final_time:.6f} s "
                 f"({other.ipopt_status}, {other.iterations} iterations)")
    return other, _schedule_or_error(direct, other) if schedule_wanted else None


def _schedule_or_error(direct, candidate):
    """The switching-time schedule read off one direct result, or the SolverError it raised."""
    from ..common.errors import SolverError
    from .switching.schedule import switching_schedule

    try:
        return switching_schedule(direct, candidate)
    except SolverError as exc:
        return exc


def _fastest_schedule(stages):
    """The fastest successful schedule among ``stages`` (schedules or SolverErrors), ties to
    the first; the last error when none was found."""
    schedules = [stage for stage in stages if not isinstance(stage, Exception)]
    if not schedules:
        raise stages[-1]
    best = schedules[0]
    for stage in schedules[1:]:
        if (stage.success, -stage.final_time) > (best.success, -best.final_time):
            best = stage
    return best


def _failure_text(problem, result, switching) -> str:
    from .acceptance import failure_text

    return failure_text(problem, result, switching)
