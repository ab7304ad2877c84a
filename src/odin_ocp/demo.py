"""The whole validation loop on one example: design, pool run, diagnose, fit, redesign.

1. **Design.** Solve the minimum-time rest-to-rest surge of 4 m (:data:`DEMO_PROBLEM`,
   the seed's surge with |F1| <= 15 N) with the nominal model and export the
   schedule the vehicle uploads.
2. **Pool run.** Run the schedule, plus a rest after it, through a hidden truth:
   the model with a water current and more surge drag than the model has
   (:data:`HIDDEN`), seen through the pool's noisy sensors (:func:`odin_ocp.validation.runs.synthetic.synthesize`).
3. **Compare** the model with the run, **diagnose** which effect is missing and
   **fit** it: a vehicle file with the fitted effects.
4. **Redesign** the schedule with the fitted vehicle, run both schedules through
   the same hidden truth (accurate simulation) and measure how far each stops
   from the target.

The design stage is one function, :func:`design_schedule`, so another solver (or a
stored schedule) can take its place.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .model.dynamics import OdinModel
from .model.schedule import Arc, Schedule
from .model.simulate import simulate
from .model.vehicle import Vehicle, load_vehicle

#: The demo's minimum-time problem (as problems/surge_pure_4m.yaml).
DEMO_PROBLEM = {
    "kind": "problem",
    "name": "demo_surge_4m",
    "description": "Pure surge 4 m, rest to rest, |F1| <= 15 N; the other wrench components "
                   "hold every other degree of freedom (F3 = net buoyancy).",
    "final": {"x": 4},
    "pure": "surge",
    "controls": {"type": "wrench", "box": {"F1": [-15, 15]}},
    "transcription": {"intervals": 100, "substeps": 1},
}

#: The hidden truth of the pool: a 3 cm/s current against the motion and 30 % more surge drag.
HIDDEN = {"current": {"cx": -0.03}, "drag": {"surge": 1.3}}
#: Rest after the schedule in the pool run (zero horizontal thrust, depth held), s:
#: the drift at zero thrust is what tells a current from drag.
REST_AFTER = 12.0
SEED = 2007


@dataclass
class DemoResult:
    """Numbers of the demo (also written to ``summary.json``).

    Attributes
    ----------
    original, redesigned : Schedule
    miss_before, miss_after : float
        Distance between the target and where the hidden truth stops, m, with the
        original and with the redesigned schedule.
    verdict : str
        The diagnosis in plain words.
    fitted : dict
        Fitted effect parameters by name.
    """

    original: Schedule
    redesigned: Schedule
    miss_before: float
    miss_after: float
    verdict: str
    fitted: dict
    final_time_before: float
    final_time_after: float
    seconds: float
    files: list[str] = field(default_factory=list)
    stages: dict[str, float] = field(default_factory=dict)

    @property
    def improvement(self) -> float:
        return self.miss_before / max(self.miss_after, 1e-12)

    def to_dict(self) -> dict:
        return {
            "problem": DEMO_PROBLEM["name"],
            "hidden_effects": HIDDEN,
            "original": {"final_time": self.final_time_before, "miss_m": self.miss_before,
                         "switch_times": [float(t) for t in self.original.start_times[1:]]},
            "redesigned": {"final_time": self.final_time_after, "miss_m": self.miss_after,
                           "switch_times": [float(t) for t in self.redesigned.start_times[1:]]},
            "miss_ratio": self.improvement,
            "fitted": self.fitted,
            "verdict": self.verdict,
            "seconds": self.seconds,
            "stage_seconds": self.stages,
        }


def demo_problem(vehicle: Vehicle, initial_velocity: np.ndarray | None = None):
    """The demo's problem for ``vehicle``, optionally starting with a body velocity."""
    from .design.problem import problem_from_dict

    problem = problem_from_dict(DEMO_PROBLEM, "<demo>", vehicle)
    if initial_velocity is not None:
        initial = problem.initial.copy()
        initial[6:9] = initial_velocity
        problem = dataclasses.replace(problem, initial=initial)
    return problem


def design_schedule(vehicle: Vehicle, initial_velocity: np.ndarray | None = None) -> tuple[Schedule, dict]:
    """Minimum-time schedule of the demo problem for ``vehicle`` (the swappable design stage).

    Returns the schedule and the solve report (docs/spec.md section 8).

    Raises
    ------
    SolverError
        If the solver does not reach the target.
    """
    from .design.pipeline import solve_single
    from .common.errors import SolverError

    problem = demo_problem(vehicle, initial_velocity)
    report, _, switching = solve_single(problem, OdinModel(vehicle))
    if report["status"] != "solved" or switching is None:
        raise SolverError(f"demo: the design of '{problem.name}' failed: {report.get('failure', 'no schedule')}")
    return switching.schedule, report


def at_rest_in_water(vehicle: Vehicle) -> np.ndarray:
    """Body velocity of a vehicle holding station in the water (level, heading 0): the current."""
    return np.array([vehicle.effects.get("current", {}).get(f"c{a}", 0.0) for a in "xyz"])


def pool_schedule(schedule: Schedule, vehicle: Vehicle, rest: float = REST_AFTER) -> Schedule:
    """The schedule followed by ``rest`` s of depth hold and no horizontal thrust."""
    hold = np.zeros(6)
    hold[2] = vehicle.hold_force
    arcs = tuple(schedule.arcs) + (Arc(duration=rest, wrench=hold),)
    return Schedule(arcs, name=f"{schedule.name}_pool", description="schedule then rest",
                    metadata=dict(schedule.metadata))


def truth_miss(schedule: Schedule, truth: Vehicle, target: np.ndarray) -> tuple[float, np.ndarray, object]:
    """Run ``schedule`` through the hidden truth (accurate simulation): miss at the target, m."""
    x0 = np.zeros(12)
    x0[6:9] = at_rest_in_water(truth)
    trajectory = simulate(OdinModel(truth), schedule, x0=x0, method="cvodes")
    final = trajectory.final_state
    return float(np.linalg.norm(final[:3] - target)), final, trajectory


def run_demo(out: str | Path = "results/demo", seed: int = SEED,
             progress: Callable[[str], None] | None = None,
             design: Callable[..., tuple[Schedule, dict]] = design_schedule,
             vehicle: Vehicle | None = None) -> DemoResult:
    """Run the whole loop and write its files into ``out`` (replaced only when complete).

    Parameters
    ----------
    out : path-like
        A new directory, or one holding only the demo's files
        (:data:`odin_ocp.common.outputs.DEMO`).
    seed : int
        Noise seed of the pool run.
    progress : callable, optional
        Called with a line of text after each stage.
    design : callable
        ``design(vehicle, initial_velocity) -> (schedule, report)``; default the
        minimum-time solver (:func:`design_schedule`).
    vehicle : Vehicle, optional
        The model the loop starts from (the hidden truth adds :data:`HIDDEN` to it);
        the shipped ODIN when omitted.
    """
    from .validation.comparison.compare import comparison_figures, compare_run
    from .validation.diagnosis.diagnose import diagnose
    from .validation.diagnosis.figures import write_diagnosis
    from .common.fileio import staged_directory, write_json, write_text
    from .common.outputs import DEMO
    from .validation.fitting.effect_fitter import fitted_vehicle
    from .common.plots import save_figure
    from .validation.runs.run_file import write_run
    from .validation.runs.synthetic import synthesize

    say = progress or (lambda text: None)
    started = time.perf_counter()
    stages: dict[str, float] = {}

    def stage(name: str, t0: float) -> float:
        stages[name] = time.perf_counter() - t0
        return time.perf_counter()

    vehicle = vehicle if vehicle is not None else load_vehicle()
    truth = vehicle.with_effects(HIDDEN)
    target = np.array([DEMO_PROBLEM["final"]["x"], 0.0, 0.0])
    out = Path(out)
    with staged_directory(out, DEMO) as d:
        t0 = time.perf_counter()
        original = _design_into(d, "original", design, vehicle, None)
        say(f"1. design: minimum-time surge of 4 m with the nominal model: T = {original.total_duration:.3f} s, "
            f"{len(original.arcs)} arcs; exported original_upload.csv")
        t0 = stage("design", t0)

        pool = pool_schedule(original, vehicle)
        pool.save(d / "pool_schedule.yaml")  # what synth reproduces the run from (docs/tutorial.md step 2)
        run, hidden = synthesize(pool, vehicle=vehicle, effects=HIDDEN, seed=seed, name="pool_run")
        write_run(run, d / "pool_run.csv")
        truth_doc = {k: v for k, v in hidden.items() if k != "true_states"}
        write_text(d / "pool_run.truth.json", json.dumps(truth_doc, indent=2, default=str) + "\n")
        say(f"2. pool run: {run.duration:.1f} s through the hidden truth (kept apart in pool_run.truth.json)")
        t0 = stage("pool run", t0)

        comparison = compare_run(run, vehicle)
        (d / "compare").mkdir()
        write_json(d / "compare" / "compare.json", comparison.to_dict())
        comparison_figures(comparison, d / "compare")
        post = comparison.rmse("post")
        signatures = [s.effect for s in comparison.signatures]
        say(f"3. compare: post-theoretical RMSE x {post.get('x', float('nan')):.3f} m"
            + (f"; signatures: {', '.join(signatures)}" if signatures else ""))
        t0 = stage("compare", t0)

        diagnosis = diagnose([run], vehicle)
        (d / "diagnosis").mkdir()
        write_diagnosis(diagnosis, [run], d / "diagnosis")
        verdict = diagnosis.details()
        say(f"4. diagnose: {verdict}")
        t0 = stage("diagnose", t0)

        fitted = fitted_vehicle(vehicle, diagnosis.final)
        fitted.save(d / "fitted_vehicle.yaml")
        say(f"5. fit: wrote fitted_vehicle.yaml ({', '.join(diagnosis.selected) or 'no effect'})")
        t0 = stage("fit", t0)

        redesigned = _design_into(d, "redesigned", design, fitted, at_rest_in_water(fitted),
                                  written=(d / "fitted_vehicle.yaml", out))
        say(f"6. redesign with the fitted vehicle: T = {redesigned.total_duration:.3f} s")
        t0 = stage("redesign", t0)

        miss_before, final_before, traj_before = truth_miss(original, truth, target)
        miss_after, final_after, traj_after = truth_miss(redesigned, truth, target)
        plan = simulate(OdinModel(vehicle), original, method="cvodes")
        say(f"7. through the hidden truth: the original schedule stops {miss_before:.3f} m from the target, "
            f"the redesigned one {miss_after:.3f} m ({miss_before / max(miss_after, 1e-12):.0f} times closer)")
        t0 = stage("verify", t0)

        result = DemoResult(original=original, redesigned=redesigned, miss_before=miss_before,
                            miss_after=miss_after, verdict=verdict, fitted=diagnosis.final.values(),
                            final_time_before=original.total_duration,
                            final_time_after=redesigned.total_duration,
                            seconds=time.perf_counter() - started, stages=stages)
        save_figure(summary_figure(result, plan, traj_before, traj_after, run, target), d / "summary.png")
        result.seconds = time.perf_counter() - started
        write_json(d / "summary.json", result.to_dict())
        write_text(d / "summary.txt", summary_text(result) + "\n")
        result.files = sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file())
    return result


def _design_into(directory: Path, stem: str, design: Callable[..., tuple[Schedule, dict]], vehicle: Vehicle,
                 initial_velocity: np.ndarray | None, written: tuple[Path, Path] | None = None) -> Schedule:
    """Design a schedule for ``vehicle`` and write ``STEM_schedule.yaml``, the upload
    file ``STEM_upload.csv`` and the solve report ``STEM_solve.json``.

    ``written``: ``(vehicle file in directory, directory's final place)`` for a vehicle
    written beside the schedule (the fitted one): the schedule's ``designed_for`` then names
    that file where it will be, with the initial state the schedule was designed from, so
    that ``simulate`` of it reproduces the design."""
    from .design.export import export_schedule
    from .common.fileio import write_json

    schedule, report = design(vehicle, initial_velocity)
    schedule = dataclasses.replace(schedule, name=f"{stem}_schedule")
    if written is not None:
        initial = schedule.initial_state
        if initial is None:  # a design callable that records none: the demo's start
            initial = np.zeros(12)
            initial[6:9] = 0.0 if initial_velocity is None else initial_velocity
        schedule = schedule.with_design(vehicle, initial=initial, vehicle_file=written[0],
                                        moved=(directory, written[1]))
    schedule.save(directory / f"{stem}_schedule.yaml")
    export_schedule(schedule, vehicle).save(directory / f"{stem}_upload.csv")
    write_json(directory / f"{stem}_solve.json", report)
    return schedule


def summary_text(result: DemoResult) -> str:
    """The demo's outcome in a few lines."""
    return "\n".join([
        f"hidden truth: {json.dumps(HIDDEN)}",
        f"diagnosis: {result.verdict}",
        f"original schedule (nominal model): T = {result.final_time_before:.3f} s, "
        f"stops {result.miss_before:.3f} m from the target",
        f"redesigned schedule (fitted model): T = {result.final_time_after:.3f} s, "
        f"stops {result.miss_after:.3f} m from the target",
        f"miss reduced {result.improvement:.0f} times; demo took {result.seconds:.0f} s",
    ])


def summary_figure(result: DemoResult, plan, before, after, run, target):
    """One figure: surge position over time (plan, pool run, truth before/after), and the misses."""
    from .common.plots import plt

    fig, (ax, bar) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [2.3, 1]})
    ax.plot(plan.time, plan.states[:, 0], ":", color="grey", label="plan (nominal model)")
    x = run.measured.get("x")
    if x is not None:
        keep = np.isfinite(x)
        ax.plot(run.time[keep], x[keep], ".", markersize=3, color="tab:blue",
                alpha=0.6, label="pool run, measured x (original schedule)")
    ax.plot(before.time, before.states[:, 0], "-", color="tab:red", label="hidden truth, original schedule")
    ax.plot(after.time, after.states[:, 0], "-", color="tab:green", label="hidden truth, redesigned schedule")
    ax.axhline(target[0], color="k", linewidth=0.8)
    ax.annotate("target", (0.3, target[0]), textcoords="offset points", xytext=(0, 4), fontsize=8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("x (m)")
    ax.set_title("surge 4 m: before and after the validation loop")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    labels = ["original\n(nominal model)", "redesigned\n(fitted model)"]
    values = [result.miss_before, result.miss_after]
    bars = bar.bar(labels, values, color=["tab:red", "tab:green"])
    for b, v in zip(bars, values):
        bar.annotate(f"{v * 100:.1f} cm", (b.get_x() + b.get_width() / 2, v), ha="center",
                     textcoords="offset points", xytext=(0, 3), fontsize=9)
    bar.set_ylabel("miss at the target (m)")
    bar.set_title(f"{result.improvement:.0f} times closer")
    bar.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------- chapter 2: a user effect
#: The second chapter's problem: a dive of 2.3 m from the 1.5 m where pool runs start.
DIVE_PROBLEM = {
    "kind": "problem",
    "name": "demo_dive_2p3m",
    "description": "Pure heave from 1.5 m to 3.8 m deep, rest to rest, |F3| <= 30 N.",
    "initial": {"z": 1.5},
    "final": {"z": 3.8},
    "pure": "heave",
    "controls": {"type": "wrench", "box": {"F3": [-30, 30]}},
    "transcription": {"intervals": 100, "substeps": 1},
}
#: The user effect of the second chapter, and its hidden size: the hull loses 3 N of
#: buoyancy per metre below 1.5 m, physics that no built-in effect has.
USER_EFFECT_FILE = "compressible_hull.py"
USER_HIDDEN = {"compressible_hull": {"k": 3.0}}
#: Rest after the dive in the pool run, s (the vehicle keeps sinking when it should hold).
DIVE_REST = 10.0


def _example(name: str) -> Path:
    """A shipped example file: ``odin_ocp.examples`` when installed, else the checkout's problems/."""
    from importlib import resources

    try:
        return Path(str(resources.files("odin_ocp.examples").joinpath(name)))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "problems" / name


def _dive_design(vehicle: Vehicle) -> tuple[Schedule, dict]:
    from .common.errors import SolverError
    from .design.pipeline import solve_single
    from .design.problem import problem_from_dict

    problem = problem_from_dict(DIVE_PROBLEM, "<demo>", vehicle)
    report, _, switching = solve_single(problem, OdinModel(vehicle))
    if report["status"] != "solved" or switching is None:
        raise SolverError(f"demo: the design of '{problem.name}' failed: {report.get('failure', 'no schedule')}")
    return switching.schedule, report


def _dive_miss(schedule: Schedule, truth: Vehicle) -> tuple[float, object]:
    x0 = np.zeros(12)
    x0[2] = DIVE_PROBLEM["initial"]["z"]
    trajectory = simulate(OdinModel(truth), schedule, x0=x0, method="cvodes")
    return float(np.linalg.norm(trajectory.final_state[:3] - [0.0, 0.0, DIVE_PROBLEM["final"]["z"]])), trajectory


def run_user_effect_demo(out: str | Path = "results/demo_user_effect", seed: int = SEED,
                         progress: Callable[[str], None] | None = None) -> dict:
    """The tutorial's second chapter: a run no built-in effect explains, a user effect, the redesign.

    1. design the 2.3 m dive with the nominal model; 2. a pool run of it through a
    truth with a compressible hull (:data:`USER_HIDDEN`, physics no built-in has);
    3. diagnose with the built-in effects: "does not explain", and where; 4. the user
    effect file (``problems/compressible_hull.py``, copied beside the results);
    5. diagnose again with it: found, explained; 6. redesign with the fitted vehicle
    (which records the effect file) and run both designs through the truth.

    Returns the summary written to ``summary.json``.
    """
    import shutil

    from .common.fileio import staged_directory, write_json, write_text
    from .common.outputs import DEMO
    from .validation.diagnosis.diagnose import diagnose
    from .validation.diagnosis.figures import write_diagnosis
    from .validation.fitting.effect_fitter import fitted_vehicle
    from .validation.runs.run_file import write_run
    from .validation.runs.synthetic import synthesize

    say = progress or (lambda text: None)
    started = time.perf_counter()
    shipped = load_vehicle()
    out = Path(out)
    with staged_directory(out, DEMO) as d:
        original = _design_into(d, "original", lambda v, _: _dive_design(v), shipped, None)
        say(f"1. design: minimum-time dive of 2.3 m with the nominal model: T = {original.total_duration:.3f} s")
        shutil.copyfile(_example(USER_EFFECT_FILE), d / USER_EFFECT_FILE)
        effect_file = d / USER_EFFECT_FILE
        # The truth and the run: the hull loses buoyancy as it dives.
        with_file = shipped.with_effect_files([effect_file])
        pool = pool_schedule(original, shipped, DIVE_REST)
        pool.save(d / "pool_schedule.yaml")
        run, hidden = synthesize(pool, vehicle=with_file, effects=USER_HIDDEN, seed=seed, name="pool_run")
        write_run(run, d / "pool_run.csv")
        truth_doc = {k: v for k, v in hidden.items() if k != "true_states"}
        write_text(d / "pool_run.truth.json", json.dumps(truth_doc, indent=2, default=str) + "\n")
        say(f"2. pool run: {run.duration:.1f} s through a hidden truth the built-in effects do not have")

        blind = diagnose([run], shipped)
        (d / "diagnosis").mkdir()
        write_diagnosis(blind, [run], d / "diagnosis")
        say(f"3. diagnose (built-in effects): {blind.details()}")

        seeing = diagnose([run], with_file)
        (d / "diagnosis_with_effect").mkdir()
        write_diagnosis(seeing, [run], d / "diagnosis_with_effect")
        say(f"4. diagnose --effect-file {USER_EFFECT_FILE}: {seeing.details()}")

        fitted = fitted_vehicle(with_file, seeing.final)
        fitted.save(d / "fitted_vehicle.yaml")
        redesigned = _design_into(d, "redesigned", lambda v, _: _dive_design(v), fitted, None,
                                  written=(d / "fitted_vehicle.yaml", out))
        say(f"5. redesign with the fitted vehicle: T = {redesigned.total_duration:.3f} s")

        truth = with_file.with_effects(USER_HIDDEN)
        miss_before, before = _dive_miss(original, truth)
        miss_after, after = _dive_miss(redesigned, truth)
        say(f"6. through the hidden truth: the original dive stops {miss_before:.3f} m from the target, "
            f"the redesigned one {miss_after:.3f} m ({miss_before / max(miss_after, 1e-12):.0f} times closer)")
        summary = {
            "problem": DIVE_PROBLEM["name"], "hidden_effects": USER_HIDDEN, "effect_file": USER_EFFECT_FILE,
            "builtin": {"explained": blind.explained, "selected": blind.selected,
                        "unexplained": blind.adequacy.report(), "verdict": blind.details(),
                        "position_rmse": {"before": blind.baseline.position_rmse,
                                          "after": blind.final.position_rmse}},
            "with_effect": {"explained": seeing.explained, "selected": seeing.selected,
                            "fitted": seeing.final.values(),
                            "stderr": {n: seeing.final.stderr[e][s] for n, (e, s, _) in
                                       seeing.final.parameters.items()},
                            "verdict": seeing.details(),
                            "position_rmse": {"before": seeing.baseline.position_rmse,
                                              "after": seeing.final.position_rmse},
                            "z_rmse": {"builtin": blind.final.rmse["z"], "user": seeing.final.rmse["z"],
                                       "noise": next(c.noise for c in seeing.adequacy.channels
                                                     if c.channel == "z")}},
            "original": {"final_time": original.total_duration, "miss_m": miss_before},
            "redesigned": {"final_time": redesigned.total_duration, "miss_m": miss_after},
            "miss_ratio": miss_before / max(miss_after, 1e-12),
            "seconds": time.perf_counter() - started,
        }
        from .common.plots import save_figure

        save_figure(_dive_figure(run, before, after, blind, seeing), d / "summary.png")
        write_json(d / "summary.json", summary)
        write_text(d / "summary.txt", "\n".join(
            [f"hidden truth: {json.dumps(USER_HIDDEN)} (user effect {USER_EFFECT_FILE})",
             f"built-in effects: {blind.details()}", f"with {USER_EFFECT_FILE}: {seeing.details()}",
             f"original dive: T = {original.total_duration:.3f} s, stops {miss_before:.3f} m from the target",
             f"redesigned dive: T = {redesigned.total_duration:.3f} s, stops {miss_after:.3f} m from the target"])
            + "\n")
    return summary


def _dive_figure(run, before, after, blind, seeing):
    """Depth over time: the run against both diagnoses' models, and both dives through the truth."""
    from .common.plots import plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.2))
    t = run.time - run.time[0]
    z = run.measured["z"]
    keep = np.isfinite(z)
    noise = next(c.noise for c in seeing.adequacy.channels if c.channel == "z") / 100.0
    ax.axhspan(-2 * noise * 100, 2 * noise * 100, color="0.85", label="+-2 noise levels")
    for fit, style, color, label in ((blind.final, ".", "tab:red", "best built-in effects: not explained"),
                                     (seeing.final, ".", "tab:green", "with the user effect: explained")):
        residual = (z[keep] - fit.predictions[run.name][keep, 2]) * 100
        ax.plot(t[keep], residual, style, markersize=2, color=color, label=label)
    ax.axhline(0, color="k", linewidth=0.5)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("depth residual, measured - model (cm)")
    ax.set_title("the pool run against each diagnosis's model")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    bx.plot(before.time, before.states[:, 2], color="tab:red", label="original dive (nominal model)")
    bx.plot(after.time, after.states[:, 2], color="tab:green", label="redesigned dive (fitted model)")
    bx.axhline(DIVE_PROBLEM["final"]["z"], color="k", linewidth=0.8)
    bx.invert_yaxis()
    bx.set_xlabel("t (s)")
    bx.set_ylabel("z (m, down)")
    bx.set_title("both dives through the hidden truth")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8)
    fig.tight_layout()
    return fig
