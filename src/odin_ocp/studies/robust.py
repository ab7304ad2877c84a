"""``solve --robust P``: a schedule that still arrives, with probability P, under the fit's distribution.

The scenarios are the nominal model and the points ``mean +- r L v_i`` on the fit's
covariance ellipsoid (``L L^T = S``, :meth:`~odin_ocp.studies.fitted.FittedDistribution.square_root`),
where ``v_i`` are the right singular vectors of ``W J L``: ``J`` the first-order end-state
derivative of the nominal schedule on the target's fixed components (of the NLP's states: a
pure motion's two), ``W`` one over their
tolerance. Only the directions whose singular value is at least :data:`SEEN` are kept: one
standard deviation along the others moves the end state by less than 5 % of the tolerance,
and their scenarios would nearly repeat the nominal one and make the NLP degenerate (on the
demo's fit one direction of three is kept: singular values 1.82, 0.011, 0). They all share one schedule
(:func:`odin_ocp.design.robust.solve_scenarios`): every scenario ends within the problem's
tolerance. The radius starts at ``r = Phi^-1((1 + P) / 2)`` (the two-sided quantile of one
normal: enough when one direction dominates the miss). The back-off: a Monte Carlo of the
design on its own samples (seed ``seed + 1``); while fewer than P of them arrive the radius
grows by a quarter and the scenarios are solved again (at most :data:`MAX_ROUNDS` rounds, and
only while the share grows: the best round is kept),
each warm from the last (when the NLP stalls from the nominal optimum it walks out to the
radius in four steps). The NLP is not convex: its local optima differ by seconds.
The price is then measured on fresh samples (seed ``seed + 2``), the same ones for the robust
and the nominal schedule.

A distribution with no variance gives the nominal schedule itself, and so does a scenario
design that arrives in no more of the design samples than the nominal schedule (the report's
``note`` says so, ``scenario_final_time`` keeps its time): a longer schedule can miss more,
when part of the miss grows with the time and no scenario can remove it (a pure motion's
held components drift with an uncertain cross current).
"""

from __future__ import annotations

import time

import numpy as np

from .uncertainty import monte_carlo, monte_carlo_summary

#: Most scenario solves of one robust design (the radius grows by GROWTH between them).
MAX_ROUNDS = 5
GROWTH = 1.25
#: Wall seconds after which no further round starts (the best so far is kept); each scenario
#: NLP has CPU_BUDGET CPU seconds.
BUDGET, CPU_BUDGET = 240.0, 60.0
#: Smallest singular value (end-state move per standard deviation, in tolerances) of a scenario direction.
SEEN = 0.05
#: Monte Carlo samples the design checks itself on (not those of the report).
DESIGN_SAMPLES = 300


def seen_directions(problem, jacobian: np.ndarray, distribution) -> np.ndarray:
    """Columns ``L v_i`` (k, m) of the parameter directions the end state sees (see the module)."""
    from ..design.problem import DOF_STATES

    target = np.asarray(problem.final, float)
    reduced = DOF_STATES[problem.pure] if problem.pure else range(len(target))
    rows = [i for i in reduced if np.isfinite(target[i])]
    width = _full_widths(problem)[rows]
    root = distribution.square_root()
    whitened = (jacobian[rows] / width[:, None]) @ root
    _, singular, vt = np.linalg.svd(whitened, full_matrices=False)
    keep = singular >= SEEN
    return root @ vt[keep].T


def _full_widths(problem) -> np.ndarray:
    tol = problem.tolerance
    return np.array([tol.position] * 3 + [np.radians(tol.attitude)] * 3 + [tol.velocity] * 3 + [tol.velocity] * 3)


def held_share(problem, finals: np.ndarray) -> float | None:
    """Share of the end states ``finals`` (n, 12) whose components a pure motion holds (all but
    its own position and velocity) are within the tolerance, its own set to the target; None
    for a problem that is not a pure motion.

    The held components take the nominal model's hold commands whatever the parameters, so no
    shared schedule can steer them: their miss (a cross current drifts a pure surge sideways)
    only grows with the time, and this share of the nominal schedule's samples bounds what any
    schedule at least as long can reach.
    """
    from ..design.acceptance import final_error, within_tolerance
    from ..design.problem import DOF_STATES

    if not problem.pure:
        return None
    own = list(DOF_STATES[problem.pure])
    target = np.asarray(problem.final, float)
    held = np.array(finals, float, copy=True)
    held[:, own] = target[own]
    return float(np.mean([within_tolerance(problem, final_error(problem, f)) for f in held]))


def _ceiling_note(problem, finals: np.ndarray, ceiling: float | None, probability: float) -> str | None:
    if ceiling is None or ceiling >= probability:
        return None
    from ..design.problem import DOF_STATES, STATE_NAMES

    own = DOF_STATES[problem.pure]
    spread = np.std(finals, axis=0) / _full_widths(problem)
    held = [STATE_NAMES[i] for i in range(len(problem.final))
            if i not in own and np.isfinite(problem.final[i]) and spread[i] >= SEEN]
    return (f"what a pure {problem.pure} holds ({', '.join(held)}) ends within the tolerance in only "
            f"{ceiling:.1%} of the nominal schedule's samples whatever the {problem.pure} thrusts: no schedule "
            f"of this problem's controls at least as long reaches P = {probability:g} (a looser tolerance, "
            f"a fit with smaller errors, or feedback)")


def scenario_vectors(model, p: np.ndarray, distribution, radius: float, directions: np.ndarray) -> np.ndarray:
    """The nominal ``p`` and ``p`` with the distribution's parameters at ``mean +- radius d`` for
    every column ``d`` of ``directions``."""
    index = [model.index[n] for n in distribution.names]
    vectors = [np.array(p, float)]
    for d in np.asarray(directions).T:
        for sign in (1.0, -1.0):
            q = np.array(p, float)
            q[index] = distribution.mean + sign * radius * d
            vectors.append(q)
    return np.array(vectors)


def robust_design(problem, model, result, nominal_schedule, distribution, probability: float,
                  samples: int = 1000, seed: int = 0, workers=1, client=None) -> tuple[dict, object, dict]:
    """The ``robust`` block, the robust schedule, and the fresh samples' end states of both schedules
    (``{"nominal", "robust"}``; ``{"nominal", "scenario design (not kept)"}`` when the nominal is kept).

    Parameters
    ----------
    problem, model
    result : DirectResult
        The nominal direct optimum (the guess of every scenario).
    nominal_schedule : Schedule
        The nominal design the price is measured against.
    distribution : FittedDistribution
    probability : float
        P in (0, 1).
    samples : int
        Fresh Monte Carlo samples of the report.

    Raises
    ------
    SolverError
        A scenario NLP does not converge.
    """
    from scipy.stats import norm

    from .uncertainty import end_state_sensitivity

    started = time.perf_counter()
    radius = float(norm.ppf((1 + probability) / 2))
    rounds, design_p, solution, note, scenario_schedule = 0, None, None, None, None
    schedule, scenarios, status = nominal_schedule, 1, "nominal (no variance)"
    directions = np.zeros((len(distribution.names), 0))
    if np.any(distribution.stderr > 0):
        at = end_state_sensitivity(problem, model, nominal_schedule, distribution, result.p).evaluate()
        directions = seen_directions(problem, at.jacobian, distribution)
    if directions.shape[1]:
        best = None
        while rounds < MAX_ROUNDS and (best is None or time.perf_counter() - started < BUDGET):
            rounds += 1
            solution = _solve_at(problem, model, result, distribution, radius, directions, solution)
            candidate = solution.schedule.with_design(problem.vehicle)
            finals, _ = monte_carlo(problem, model, candidate, distribution, result.p, DESIGN_SAMPLES, seed + 1,
                                    workers, client)
            share = monte_carlo_summary(problem, finals, 0.0)["p_within_tolerance"]
            if best is not None and share <= best[0]:
                break  # a wider radius no longer helps: the miss it leaves is not the scenarios'
            best = (share, candidate, solution, radius)
            if share >= probability:
                break
            radius *= GROWTH
        design_p, schedule, solution, radius = best
        scenarios, status = solution.scenarios, solution.ipopt_status
        finals, _ = monte_carlo(problem, model, nominal_schedule, distribution, result.p, DESIGN_SAMPLES, seed + 1,
                                workers, client)
        nominal_share = monte_carlo_summary(problem, finals, 0.0)["p_within_tolerance"]
        if design_p <= nominal_share:
            note = (f"the scenario design ({solution.final_time:.4g} s) arrives in no more of the design samples "
                    f"({design_p:.1%}) than the nominal schedule ({nominal_share:.1%}): the nominal schedule is kept")
            scenario_schedule, schedule, status = schedule, nominal_schedule, f"nominal kept ({status})"
    solve_seconds = time.perf_counter() - started
    fresh_robust, info = monte_carlo(problem, model, schedule, distribution, result.p, samples, seed + 2,
                                     workers, client)
    fresh_nominal, _ = monte_carlo(problem, model, nominal_schedule, distribution, result.p, samples, seed + 2,
                                   workers, client)
    points = {"nominal": fresh_nominal, "robust": fresh_robust}
    if scenario_schedule is not None:
        points = {"nominal": fresh_nominal, "scenario design (not kept)": monte_carlo(
            problem, model, scenario_schedule, distribution, result.p, samples, seed + 2, workers, client)[0]}
    robust = monte_carlo_summary(problem, fresh_robust, info["seconds"])
    nominal = monte_carlo_summary(problem, fresh_nominal, 0.0)
    ceiling = held_share(problem, fresh_nominal)
    bound = _ceiling_note(problem, fresh_nominal, ceiling, probability)
    note = "; ".join(n for n in (note, bound) if n) or None
    block = {"probability": float(probability), "final_time": float(schedule.total_duration),
             "nominal_final_time": float(nominal_schedule.total_duration),
             "p_within_tolerance": robust["p_within_tolerance"],
             "nominal_p_within_tolerance": nominal["p_within_tolerance"], "samples": int(samples),
             "scenarios": int(scenarios), "solve_seconds": float(solve_seconds), "radius": radius if rounds else 0.0,
             "rounds": rounds, "design_p_within_tolerance": design_p, "ipopt_status": status,
             "arcs": len(schedule.arcs), "position_std": robust["position_std"],
             "nominal_position_std": nominal["position_std"], "seed": int(seed + 2),
             **({"held_p_within_tolerance": ceiling} if ceiling is not None else {}),
             **({"scenario_final_time": float(solution.final_time)} if solution is not None else {}),
             **({"note": note} if note else {})}
    return block, schedule, points


def _solve_at(problem, model, result, distribution, radius, directions, last):
    """The scenario NLP at ``radius``: warm from the last round's solution, or from the nominal
    optimum; when that stalls, walked out from the nominal in quarters of the radius."""
    from ..common.errors import SolverError
    from ..design.robust import solve_scenarios

    options = {"ipopt.max_iter": 3000, "ipopt.max_cpu_time": CPU_BUDGET}
    try:
        return solve_scenarios(problem, model, result, scenario_vectors(model, result.p, distribution, radius,
                                                                        directions), options, warm=last)
    except SolverError:
        solution = None
        for step in (0.25, 0.5, 0.75, 1.0):
            vectors = scenario_vectors(model, result.p, distribution, step * radius, directions)
            solution = solve_scenarios(problem, model, result, vectors, options, warm=solution)
        return solution


def uncertainty_report(problem, model, result, switching, samples: int, seed: int = 0, robust: float | None = None,
                       workers=1, client=None) -> tuple[dict, object, dict]:
    """What ``solve --uncertainty`` / ``--robust P`` add to the report of a solved problem.

    Returns ``({"uncertainty": ...[, "robust": ...]}, the schedule to write, end points)``:
    the schedule is the robust one with ``robust``, else the nominal; the end points
    (``{"nominal": (n, 12)[, "robust": (n, 12)]}``) are what :func:`end_points_figure` draws.

    Raises
    ------
    VehicleFileError
        The vehicle file has no fit with standard errors.
    SolverError
        A scenario NLP does not converge.
    """
    from ..design.direct.transcription import DirectTranscription
    from ..design.pipeline import settled_problem
    from .fitted import fitted_distribution
    from .uncertainty import design_uncertainty

    distribution = fitted_distribution(problem.vehicle)
    problem = settled_problem(problem, model)
    block, finals = design_uncertainty(problem, model, DirectTranscription(problem, model), result, switching,
                                       distribution, samples, seed, workers, client)
    out, schedule, points = {"uncertainty": block}, switching.schedule, {"nominal": finals}
    if robust is not None:
        robust_block, schedule, fresh = robust_design(problem, model, result, switching.schedule, distribution,
                                                      robust, samples, seed, workers, client)
        out["robust"] = robust_block
        points = fresh
    return out, schedule, points


def end_points_figure(problem, points: dict, title: str):
    """End positions of the Monte Carlo samples (x, y about the target) and their distances,
    for each schedule in ``points``, with the position tolerance; and the largest angle's miss
    when the target fixes an attitude the samples spread over (a turn)."""
    from ..common.plots import plt
    from ..design.acceptance import final_error

    target = np.nan_to_num(np.asarray(problem.final, float)[:3])
    tol = problem.tolerance.position
    angles = {name: np.array([final_error(problem, f)["attitude"] for f in finals]) for name, finals in points.items()}
    turned = any(np.std(a) >= SEEN * problem.tolerance.attitude for a in angles.values())
    fig, axes = plt.subplots(1, 3 if turned else 2, figsize=(16 if turned else 11, 4.4))
    ax, bx = axes[0], axes[1]
    colours = {"nominal": "tab:red", "robust": "tab:green", "scenario design (not kept)": "tab:blue"}
    for name, finals in points.items():
        offset = finals[:, :3] - target
        distance = np.linalg.norm(offset, axis=1)
        share = np.mean(distance <= tol)
        ax.scatter(100 * offset[:, 0], 100 * offset[:, 1], s=6, alpha=0.5, color=colours.get(name),
                   label=f"{name} schedule ({share:.0%} within {100 * tol:g} cm)")
        bx.hist(100 * distance, bins=40, alpha=0.5, color=colours.get(name), label=f"{name} schedule")
        if turned:
            axes[2].hist(angles[name], bins=40, alpha=0.5, color=colours.get(name),
                         label=f"{name} ({np.mean(angles[name] <= problem.tolerance.attitude):.0%} within "
                               f"{problem.tolerance.attitude:g} deg)")
    circle = np.linspace(0, 2 * np.pi, 200)
    ax.plot(100 * tol * np.cos(circle), 100 * tol * np.sin(circle), "k--", lw=1, label="tolerance")
    ax.set_xlabel("end x - target (cm)")
    ax.set_ylabel("end y - target (cm)")
    bx.axvline(100 * tol, color="k", ls="--", lw=1)
    bx.set_xlabel("distance of the end point from the target (cm)")
    bx.set_ylabel("samples")
    if turned:
        axes[2].axvline(problem.tolerance.attitude, color="k", ls="--", lw=1)
        axes[2].set_xlabel("largest angle's miss (deg)")
        axes[2].set_ylabel("samples")
    for axis in axes:
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


__all__ = ["uncertainty_report", "end_points_figure", "robust_design", "scenario_vectors", "seen_directions", "held_share", "MAX_ROUNDS", "DESIGN_SAMPLES"]
