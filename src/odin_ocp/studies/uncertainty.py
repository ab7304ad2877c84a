"""Error bars on a designed schedule from the fit's covariance (the ``uncertainty`` block, docs/spec.md section 8).

The parameters a fit estimated are Gaussian with the covariance of the vehicle file's
newest ``fitted:`` record (:func:`odin_ocp.studies.fitted.fitted_distribution`). To first order:

* the schedule's optimal time moves by ``g^T dp`` with ``g = dT/dp`` from the multipliers of
  its switching-time NLP (``-lam_p``, its switching structure held), so its standard
  deviation is ``sqrt(g^T S g)``;
* every switching time moves by the derivative of the structure-held optimum: the arc NLP
  re-solved at ``p +- h e_j`` (``h`` a hundredth of the parameter's standard error, warm
  from the same direct optimum), a central difference of exact optima; their sum is
  checked against ``g`` (tests/test_uncertainty.py);
* the end state of the schedule held (the implemented commands, replayed whatever the
  parameters) moves by ``J dp`` with ``J`` the CVODES forward sensitivity of the end
  state (:class:`~odin_ocp.studies.sensitivity.ScheduleSensitivity`), so its covariance is
  ``J S J^T``.

The Monte Carlo re-simulates the schedule held for ``N`` samples of the distribution
(:mod:`odin_ocp.studies.monte_carlo`). For position (attitude, velocity: the same), the
``mean`` is the distance of the (first-order: nominal) mean end point from the target and
``std`` the square root of the trace of the end point's covariance, over the target's fixed
components. The ranking splits the first-order position variance ``a^T S a`` summed over the
position rows into the parameters' shares ``a_j (S a)_j`` (Euler allocation: they add up to
one; a negative share is a parameter whose correlation with the others cancels part of theirs).
"""

from __future__ import annotations

import numpy as np

from ..design.acceptance import final_error, within_tolerance
from ..model.dynamics import N_STATES
from .monte_carlo import final_states, prime, spec_for
from .sensitivity import ScheduleSensitivity

#: Default Monte Carlo samples of ``solve --uncertainty``.
DEFAULT_SAMPLES = 300
#: An attitude miss at least this share of its tolerance (first order) gets its own ranking.
TURN_SHARE = 0.05
#: Rows of the end state per miss channel (the attitude's are angles, reported in degrees).
CHANNELS = {"position": slice(0, 3), "attitude": slice(3, 6), "velocity": slice(6, 9)}


def fixed_rows(problem, channel: str) -> list[int]:
    """The end-state rows of ``channel`` that the problem's target fixes."""
    rows = range(N_STATES)[CHANNELS[channel]]
    return [i for i in rows if np.isfinite(problem.final[i])]


def _scale(channel: str) -> float:
    return float(np.degrees(1.0)) if channel == "attitude" else 1.0


def first_order_miss(problem, final_state: np.ndarray, jacobian: np.ndarray, covariance: np.ndarray) -> dict:
    """``{channel: {"mean", "std"}}`` of the end-state miss to first order (see the module)."""
    nominal = final_error(problem, final_state)
    out = {}
    for channel in CHANNELS:
        rows = fixed_rows(problem, channel)
        block = jacobian[rows] @ covariance @ jacobian[rows].T if rows else np.zeros((0, 0))
        out[channel] = {"mean": nominal[channel], "std": _scale(channel) * float(np.sqrt(max(np.trace(block), 0)))}
    return out


def monte_carlo_summary(problem, finals: np.ndarray, seconds: float) -> dict:
    """The ``monte_carlo`` block of end states ``finals`` (n, 12)."""
    errors = [final_error(problem, f) for f in finals]
    distance = np.array([e["position"] for e in errors])
    out = {}
    for channel in CHANNELS:
        rows = fixed_rows(problem, channel)
        # About the first sample (the covariance does not change): identical samples give 0 exactly.
        spread = np.cov((finals[:, rows] - finals[0, rows]).T, ddof=1).reshape(len(rows), len(rows)) if rows and len(finals) > 1 \
            else np.zeros((0, 0))
        out[f"{channel}_std"] = _scale(channel) * float(np.sqrt(max(np.trace(spread), 0.0)))
    out["position_rms"] = float(np.sqrt(np.mean(distance ** 2)))
    out["position_quantiles"] = {q: float(np.quantile(distance, float(q))) for q in ("0.05", "0.5", "0.95")}
    out["p_within_tolerance"] = float(np.mean([within_tolerance(problem, e) for e in errors]))
    out["seconds"] = float(seconds)
    return out


def variance_ranking(names, problem, jacobian: np.ndarray, covariance: np.ndarray,
                     channel: str = "position") -> list[dict]:
    """Parameters by their share of the first-order variance of ``channel``'s miss, largest first."""
    rows = fixed_rows(problem, channel)
    a = jacobian[rows]
    total = float(np.trace(a @ covariance @ a.T))
    shares = np.einsum("ij,ij->j", a, a @ covariance) / total if total > 0 else np.zeros(len(names))
    order = np.argsort(-np.abs(shares), kind="stable")
    return [{"parameter": names[j], "share": float(shares[j])} for j in order]


def switch_time_jacobian(direct, result, switching, distribution) -> np.ndarray | None:
    """``d (switch_times, T) / d parameter`` (n_switches + 1, k) of the structure-held optimum
    (central differences of re-solved arc NLPs; the last row is the final time's, which the
    multipliers give exactly); None when a re-solve changes the arc count."""
    from ..design.switching.schedule import optimise

    model = direct.model
    base = switching.delivered_schedule or switching.schedule
    jac = np.zeros((len(base.arcs), len(distribution.names)))
    for j, (name, se) in enumerate(zip(distribution.names, distribution.stderr)):
        if se == 0:
            continue
        step = 0.01 * se
        times = []
        for sign in (1.0, -1.0):
            p = np.array(result.p, float)
            p[model.index[name]] += sign * step
            schedule, _ = optimise(direct, result, switching.structure, p)
            if len(schedule.arcs) != len(base.arcs):
                return None
            times.append(np.append(schedule.start_times[1:], schedule.total_duration))
        jac[:, j] = (times[0] - times[1]) / (2 * step)
    return jac


def _value_std(value: float, gradient: np.ndarray, covariance: np.ndarray) -> dict:
    return {"value": float(value), "std": float(np.sqrt(max(gradient @ covariance @ gradient, 0.0)))}


def end_state_sensitivity(problem, model, schedule, distribution, p: np.ndarray) -> ScheduleSensitivity:
    """The end state of ``schedule`` as a differentiable function of the distribution's parameters."""
    x0 = np.where(np.isfinite(problem.initial), problem.initial, 0.0)
    return ScheduleSensitivity(model, schedule, distribution.names, p=p, x0=x0,
                               initial_thrust=getattr(problem, "initial_thrust", None))


def monte_carlo(problem, model, schedule, distribution, p, samples: int, seed: int, workers=1, client=None,
                integrator=None):
    """(end states (samples, 12), run info) of ``schedule`` held under ``samples`` draws (``seed``)."""
    integrator = integrator or end_state_sensitivity(problem, model, schedule, distribution, p)
    x0 = np.where(np.isfinite(problem.initial), problem.initial, 0.0)
    spec = spec_for(problem.vehicle, schedule, distribution.names, p, x0, getattr(problem, "initial_thrust", None))
    prime(spec, integrator)
    return final_states(spec, distribution.sample(samples, seed), workers=workers, client=client)


def design_uncertainty(problem, model, direct, result, switching, distribution, samples: int = DEFAULT_SAMPLES,
                       seed: int = 0, workers=1, client=None) -> tuple[dict, np.ndarray]:
    """The ``uncertainty`` block of a solved problem, and the Monte Carlo end states.

    Parameters
    ----------
    problem, model
        The problem solved and its model.
    direct : DirectTranscription
        A transcription of ``problem`` (the arc NLP of the switching times is re-solved on it).
    result : DirectResult
        The direct optimum the schedule was read off.
    switching : SwitchingResult
        The implemented schedule.
    distribution : FittedDistribution
    samples, seed : int
        Monte Carlo samples and the seed of their normals.
    workers, client
        As :func:`odin_ocp.studies.monte_carlo.final_states`.
    """
    covariance = distribution.covariance
    index = [model.index[n] for n in distribution.names]
    schedule = switching.schedule
    integrator = end_state_sensitivity(problem, model, schedule, distribution, result.p)
    at = integrator.evaluate()
    gradient = np.asarray(switching.time_sensitivity if switching.time_sensitivity is not None
                          else result.time_sensitivity, float)[index]
    block = {"parameters": list(distribution.names), "samples": int(samples),
             "tolerance": dict(vars(problem.tolerance)),
             "stderr": {n: float(s) for n, s in zip(distribution.names, distribution.stderr)},
             "final_time": _value_std(schedule.total_duration, gradient, covariance)}
    switches = switch_time_jacobian(direct, result, switching, distribution)
    times = schedule.start_times[1:]
    if switches is not None and len(switches) == len(times) + 1:
        block["switch_times"] = [_value_std(t, row, covariance) for t, row in zip(times, switches[:-1])]
    else:
        block["switch_times"] = [{"value": float(t), "std": None} for t in times]
        block["notes"] = ["a switching time's derivative is not defined here: a re-solve near the optimum "
                          "changes the number of arcs"]
    block["miss"] = first_order_miss(problem, at.final_state, at.jacobian, covariance)
    finals, info = monte_carlo(problem, model, schedule, distribution, result.p, samples, seed, workers, client,
                               integrator)
    block["monte_carlo"] = {**monte_carlo_summary(problem, finals, info["seconds"]),
                            "executor": info["executor"], "workers": info["workers"], "seed": int(seed)}
    block["ranking"] = variance_ranking(distribution.names, problem, at.jacobian, covariance)
    if block["miss"]["attitude"]["std"] >= TURN_SHARE * problem.tolerance.attitude:
        # A turn misses in heading first: which parameters to fit better for that.
        block["attitude_ranking"] = variance_ranking(distribution.names, problem, at.jacobian, covariance,
                                                     "attitude")
    return block, finals


__all__ = ["DEFAULT_SAMPLES", "design_uncertainty", "first_order_miss", "monte_carlo_summary",
           "variance_ranking", "switch_time_jacobian", "monte_carlo", "end_state_sensitivity"]
