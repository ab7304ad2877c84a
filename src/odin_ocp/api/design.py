"""Design from Python: :func:`solve` a minimum-time problem, :func:`simulate` a schedule.

The same numbers as ``odin-ocp solve`` and ``odin-ocp simulate`` (docs/api.md): the
commands call these functions and print their results' :meth:`summary`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from ..model.schedule import Schedule
from ..model.simulate import Trajectory
from .inputs import as_vehicle, warn


@dataclass
class Solution:
    """A solved minimum-time problem: what ``odin-ocp solve`` prints and writes.

    Attributes
    ----------
    problem : Problem or LegsProblem
        The problem solved (its vehicle, its transcription).
    report : dict
        The solve report, docs/spec.md section 8 (``report.json``).
    direct : DirectResult or None
        The direct multiple-shooting solution (None for a problem with legs).
    switching : SwitchingResult or None
        The switching-time schedule and its re-simulation (None with ``schedule=False``).
    legs : LegsResult or None
        A problem with legs: every leg, the joined schedule and its re-simulation.
    robust_schedule : Schedule or None
        With ``robust=P``: the schedule written (the robust one, or the nominal one kept).
    end_points : dict or None
        With ``uncertainty``: the Monte Carlo samples' end states by schedule (``uncertainty.png``).
    """

    problem: object
    report: dict
    direct: object | None = None
    switching: object | None = None
    legs: object | None = None
    robust_schedule: Schedule | None = None
    end_points: dict | None = None

    @property
    def final_time(self) -> float:
        """T*, s: the schedule's duration (the direct solution's without a schedule)."""
        part = self.report.get("schedule") or self.report["direct"]
        return float(part["final_time"])

    @property
    def schedule(self) -> Schedule | None:
        """The implementable thrust schedule (``schedule.yaml``), or None."""
        if self.legs is not None:
            return self.legs.schedule
        if self.robust_schedule is not None:
            return self.robust_schedule
        return self.switching.schedule if self.switching is not None else None

    @property
    def trajectory(self) -> Trajectory | None:
        """The accurate (CVODES) re-simulation of the schedule, or None without a schedule."""
        if self.legs is not None:
            return self.legs.resim
        return self.switching.resim if self.switching is not None else None

    @property
    def success(self) -> bool:
        """Whether the solve passed its checks (the report's ``status`` is ``solved``)."""
        return self.report["status"] == "solved"

    def summary(self) -> str:
        """What ``odin-ocp solve`` prints on stdout: the direct and the schedule's T."""
        direct = self.report["direct"]
        lines = [f"{self.report['problem']}: {self.report['status']}; direct T = {direct['final_time']:.6f} s "
                 f"({direct['ipopt_status']}, {direct['iterations']} iterations, {direct['solve_seconds']:.2f} s)"]
        if "schedule" in self.report:
            s = self.report["schedule"]
            lines.append(f"schedule: T = {s['final_time']:.6f} s, {s['arcs']} arcs, switchings {s['switchings']}, "
                         f"re-simulation miss {s['resim_final_error']['position'] * 100:.3f} cm")
        lines.extend(_uncertainty_lines(self.report))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """``report.json`` (docs/spec.md section 8)."""
        return self.report

    def to_pandas(self):
        """The schedule's re-simulation, one row per sample (:meth:`Trajectory.to_pandas`)."""
        return self._trajectory().to_pandas()

    def plot(self, ax=None, states=("x", "y", "z")):
        """The re-simulated schedule's figure (:meth:`Trajectory.plot`), returned."""
        return self._trajectory().plot(ax, states)

    def _trajectory(self) -> Trajectory:
        from ..common.errors import OdinError

        if self.trajectory is None:
            raise OdinError(f"{self.report['problem']}: solved without a schedule: no trajectory to show")
        return self.trajectory

    def save(self, directory, figures: bool = True, worker=None) -> None:
        """Write what ``odin-ocp solve`` writes into ``directory`` (report.json, nodes.csv, schedule.yaml,
        figures; a problem with legs: report.json, schedule.yaml, trajectory.csv, figures)."""
        from ..common.fileio import write_json, write_text
        from ..design.legs import write_legs_results
        from ..design.pipeline import write_figures

        directory = Path(directory)
        if self.legs is not None:
            write_legs_results(directory, self.legs, figures=figures, worker=worker)
            return
        write_text(directory / "nodes.csv", self.direct.to_csv())
        if self.switching is not None:
            self.schedule.save(directory / "schedule.yaml")
        write_json(directory / "report.json", self.report)
        if figures:
            write_figures(directory, self.problem.name, self.problem.vehicle, self.direct, self.switching.schedule
                          if self.switching is not None else None, self.trajectory, worker=worker)
        if figures and self.end_points:
            from ..common.plots import save_figure
            from ..studies.robust import end_points_figure

            title = f"{self.problem.name}: end points of {self.report['uncertainty']['samples']} parameter samples"
            save_figure(end_points_figure(self.problem, self.end_points, title), directory / "uncertainty.png")


def load(problem, vehicle=None, voltage: float | None = None, intervals: int | None = None,
         effect_files: Sequence = ()):
    """The problem of :func:`solve`: a problem file, a problem document (dict) or a loaded problem."""
    from ..design.problem import LegsProblem, Problem

    if isinstance(problem, (Problem, LegsProblem)):
        loaded = problem
    else:
        vehicle = as_vehicle(vehicle, effect_files)
        if vehicle is None and effect_files:  # the problem's own vehicle, with the user effects
            vehicle = _document(problem, None).vehicle.with_effect_files(effect_files)
        loaded = _document(problem, vehicle, voltage)
    if intervals:
        if isinstance(loaded, LegsProblem):
            loaded = LegsProblem(loaded.name, tuple(leg.with_intervals(intervals) for leg in loaded.legs),
                                 loaded.rest, loaded.description, loaded.source)
        else:
            loaded = loaded.with_intervals(intervals)
    return loaded


def _document(problem, vehicle, voltage=None):
    from ..design.problem import load_problem, problem_from_dict

    if isinstance(problem, dict):
        return problem_from_dict(problem, "<problem>", vehicle, voltage)
    return load_problem(problem, vehicle, voltage=voltage)


def solve(problem, vehicle=None, *, voltage: float | None = None, intervals: int | None = None,
          schedule: bool = True, effect_files: Sequence = (), parallel: bool = False,
          progress: Callable[[str], None] | None = None, uncertainty: bool = False, samples: int | None = None,
          seed: int = 0, robust: float | None = None) -> Solution:
    """Solve a minimum-time problem and derive its implementable schedule (``odin-ocp solve``).

    Parameters
    ----------
    problem : path, dict or Problem
        A problem file (YAML, ``kind: problem``, docs/spec.md section 3), its document, or a
        problem already loaded.
    vehicle : Vehicle or path, optional
        Overrides the problem's vehicle (``--vehicle``).
    voltage : float, optional
        Battery voltage, V: thrust limits from the vehicle's command tables (``--voltage``).
    intervals : int, optional
        Overrides the problem's number of intervals N (``--intervals``).
    schedule : bool
        Derive the switching-time schedule (False: ``--no-schedule``, the direct solution only).
    effect_files : sequence of path
        User effect files (``--effect-file``, docs/spec.md section 11).
    parallel : bool
        Run the second local solve in a forked process (the command's default with two or more cores;
        the same results).
    progress : callable, optional
        Called with one line per stage (the command prints them on stderr).
    uncertainty : bool
        Add the ``uncertainty`` block (docs/spec.md section 8, ``--uncertainty``) from the fit's
        covariance in the vehicle file's ``fitted:`` record.
    samples, seed : int, optional
        Monte Carlo samples (default 300; 1000 with ``robust``) and their seed (``--samples``, ``--seed``).
    robust : float, optional
        P: also design a schedule that arrives with probability P (``--robust P``; the ``robust``
        block; :attr:`Solution.schedule` is then that schedule).

    Returns
    -------
    Solution
        ``.final_time`` (T*, s), ``.schedule``, ``.trajectory``, ``.report``; ``.success`` is
        False (and ``.report["failure"]`` says why) when a re-simulation misses the problem's
        tolerance, which the command reports with exit status 1. The report's ``warnings``
        are also issued as :class:`~odin_ocp.common.errors.OdinWarning`.

    Raises
    ------
    OdinError
        A problem or vehicle file at fault, or a solver failure (one line).

    Examples
    --------
    >>> import odin_ocp
    >>> round(odin_ocp.solve("problems/surge_pure_4m.yaml").final_time, 6)  # doctest: +SKIP
    17.957813
    """
    from ..design.problem import LegsProblem
    from ..model.dynamics import OdinModel

    loaded = load(problem, vehicle, voltage, intervals, effect_files)
    model = OdinModel(loaded.vehicle)
    wanted = uncertainty or robust is not None
    if wanted:
        from ..common.errors import OdinError
        from ..studies.fitted import fitted_distribution

        if isinstance(loaded, LegsProblem):
            raise OdinError(f"{loaded.name}: --uncertainty and --robust take a problem without legs")
        fitted_distribution(loaded.vehicle)  # before solving: a vehicle without a fit is refused at once
    if isinstance(loaded, LegsProblem):
        from ..design.legs import solve_legs

        legs = solve_legs(loaded, model, progress=progress, parallel=parallel)
        warn(*legs.report.get("warnings", []))
        return Solution(loaded, legs.report, legs=legs)
    from ..design.pipeline import solve_single

    report, direct, switching = solve_single(loaded, model, schedule, progress, parallel=parallel)
    warn(*report.get("warnings", []))
    solution = Solution(loaded, report, direct=direct, switching=switching)
    if wanted:
        _add_uncertainty(solution, model, samples, seed, robust, parallel, progress)
    return solution


def _add_uncertainty(solution: Solution, model, samples, seed: int, robust, parallel: bool, progress) -> None:
    """The ``uncertainty`` (and ``robust``) blocks, the schedule to write and the end points."""
    from ..common.errors import OdinError
    from ..studies.robust import uncertainty_report

    if solution.switching is None or not solution.success:
        raise OdinError(f"{solution.problem.name}: --uncertainty and --robust need a solved switching-time "
                        f"schedule (not --no-schedule, and the solve must succeed)")
    samples = samples or (1000 if robust is not None else 300)
    if progress:
        progress(f"{solution.problem.name}: uncertainty from the fit's covariance, {samples} Monte Carlo samples")
    blocks, schedule, points = uncertainty_report(solution.problem, model, solution.direct, solution.switching,
                                                  samples, seed, robust, workers=None if parallel else 1)
    solution.report.update(blocks)
    solution.end_points = points
    if robust is not None:
        solution.robust_schedule = schedule


def _uncertainty_lines(report: dict) -> list[str]:
    lines = []
    block = report.get("uncertainty")
    if block:
        t, miss, mc = block["final_time"], block["miss"]["position"], block["monte_carlo"]
        lines.append(f"uncertainty: T = {t['value']:.4f} +- {t['std']:.4f} s; end position std "
                     f"{miss['std'] * 100:.3f} cm (first order), {mc['position_std'] * 100:.3f} cm (Monte Carlo, "
                     f"{block['samples']} samples, {mc['seconds']:.2f} s); within tolerance "
                     f"{mc['p_within_tolerance']:.1%}")
        if "attitude_ranking" in block:
            lines.append(f"uncertainty: end attitude std {block['miss']['attitude']['std']:.3f} deg (first order), "
                         f"{mc['attitude_std']:.3f} deg (Monte Carlo), most from "
                         f"{block['attitude_ranking'][0]['parameter']}")
    robust = report.get("robust")
    if robust:
        lines.append(f"robust (P = {robust['probability']:g}): T = {robust['final_time']:.4f} s against "
                     f"{robust['nominal_final_time']:.4f} s; within tolerance {robust['p_within_tolerance']:.1%} "
                     f"against {robust['nominal_p_within_tolerance']:.1%} ({robust['samples']} fresh samples, "
                     f"{robust['scenarios']} scenarios, {robust['solve_seconds']:.1f} s)")
        if robust.get("note"):
            lines.append(f"robust: {robust['note']}")
    return lines


def simulate(schedule, vehicle=None, *, dt: float = 0.05, method: str = "cvodes",
             effect_files: Sequence = ()) -> Trajectory:
    """Simulate a thrust schedule with the accurate simulator (``odin-ocp simulate``).

    Parameters
    ----------
    schedule : Schedule or path
        A schedule, or its file (YAML or CSV, docs/spec.md section 4).
    vehicle : Vehicle or path, optional
        Default: the vehicle the schedule was designed for (its ``designed_for`` record), else
        the shipped ODIN.
    dt : float
        Output grid spacing, s.
    method : {"cvodes", "rk4"}
        Integrator: CVODES (accurate) or fixed-step RK4 (fast).
    effect_files : sequence of path
        User effect files (docs/spec.md section 11).

    Returns
    -------
    Trajectory
        Indexed by column (``trajectory["x"]``, docs/spec.md units); ``.info["warnings"]``
        holds the warnings, each also issued as an :class:`~odin_ocp.common.errors.OdinWarning`
        (another vehicle than designed for, a thruster delay the schedule was not advanced for).

    Raises
    ------
    OdinError
        A schedule beyond the vehicle's limits, or a file at fault.
    """
    from ..model.dynamics import OdinModel
    from ..model.schedule import designed_vehicle, load_schedule
    from ..model.simulate import simulate as simulate_schedule
    from ..model.vehicle import Vehicle

    schedule = schedule if isinstance(schedule, Schedule) else load_schedule(schedule)
    if isinstance(vehicle, Vehicle):
        chosen, warnings = as_vehicle(vehicle, effect_files), []
    else:
        chosen, warnings = designed_vehicle(schedule, vehicle, effect_files)
    warn(*warnings)
    schedule.check_limits(chosen)
    model = OdinModel(chosen)
    delay = float(model.transport_delay(model.p_nominal))
    early = schedule.compensated_delay - delay
    if abs(early) > 1e-9:
        warnings.append(f"schedule '{schedule.name}' was advanced for a thruster delay of "
                        f"{schedule.compensated_delay:g} s, vehicle {chosen.name} has {delay:g} s (thruster_delay.d): "
                        f"its thrust arrives {abs(early):g} s {'early' if early > 0 else 'late'}")
        warn(warnings[-1])
    # From the state it was designed from (a solved schedule records it), else at rest at the origin.
    trajectory = simulate_schedule(model, schedule, x0=schedule.initial_state, dt=dt, method=method)
    trajectory.info.update(schedule=schedule.name, arcs=len(schedule.arcs), duration=schedule.total_duration,
                           vehicle=chosen.name, warnings=warnings)
    return trajectory
