"""The result of a direct multiple-shooting solve, and what can be read off it.

Post-processing lives on the solution object (as in rockit's ``solution.py``): the
schedule of its piecewise-constant controls, the report block, the node CSV.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np

from ...model.schedule import Schedule
from ...model.simulate import Trajectory
from ..problem import Problem


@dataclass
class DirectResult:
    """A direct multiple-shooting solution.

    Attributes
    ----------
    time : numpy.ndarray (N+1,)
        Node times, s.
    states : numpy.ndarray (N+1, 12)
        Node states (SI, radians), full 12-state even for pure motions.
    controls : numpy.ndarray (N, n_u)
        Decision controls per interval: the thrusts (``thrusters``) or six wrench
        components (``wrench``), N / N m.
    thrusts : numpy.ndarray (N, n_thrusters)
        Thrusts per interval (wrench controls: minimum-norm allocation).
    wrench : numpy.ndarray (N, 6)
        Body wrench per interval.
    final_time : float
        s.
    success : bool
        Ipopt converged AND the accurate re-simulation met the tolerance.
    ipopt_status : str
    iterations : int
    solve_seconds : float
        Wall time of the Ipopt call.
    objective : float
    lam_p : numpy.ndarray
        CasADi's multiplier of the parameter vector (``-d objective / d p``).
    time_sensitivity : numpy.ndarray
        d T* / d p (= ``-lam_p`` for the time objective), one entry per parameter.
    raw : dict
        ``x``, ``lam_x``, ``lam_g`` of the NLP solution (warm starts).
    p : numpy.ndarray
        Parameter vector solved for.
    problem : Problem
    resim : Trajectory or None
        Accurate re-simulation.
    resim_final_error : dict
        ``position`` (m), ``attitude`` (deg), ``velocity`` (m/s), ``angular_rate`` (deg/s).
    max_bound_violation : dict
        Largest excess of |phi|, |theta| over their bounds between nodes (deg) and of the
        controls over their bounds (N).
    within_tolerance : bool
        The re-simulated miss is within the problem's tolerance.
    max_gap : float
        Largest constraint residual of the NLP solution.
    method : str
        How Ipopt got there (Hessian, phases).
    thrust_maps_neutral : bool
        The built-in thrust maps of ``p`` are the identity: wrench controls are written as
        wrench arcs (else as the commands that deliver them, see :meth:`schedule`).
    thruster_delay : float
        ``thruster_delay.d`` of ``p``, s. The controls are the thrust the thrusters receive;
        ``resim`` integrates them without the delay (the grid's first interval is usually
        shorter than it, so the grid cannot be advanced; the switching-time schedule is).
    thruster_lag : float
        ``thruster_lag.tau`` of ``p``, s. The direct NLP does not model the lag: ``resim``
        integrates the controls without it (the switching-time schedule models it).
    """

    time: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    thrusts: np.ndarray
    wrench: np.ndarray
    final_time: float
    success: bool
    ipopt_status: str
    iterations: int
    solve_seconds: float
    objective: float
    lam_p: np.ndarray
    time_sensitivity: np.ndarray
    raw: dict
    p: np.ndarray
    problem: Problem
    resim: Trajectory | None = None
    resim_final_error: dict = field(default_factory=dict)
    max_bound_violation: dict = field(default_factory=dict)
    within_tolerance: bool = False
    max_gap: float = 0.0
    method: str = "exact Hessian"
    thrust_maps_neutral: bool = True
    thruster_delay: float = 0.0
    thruster_lag: float = 0.0

    @property
    def interval(self) -> float:
        """Length of one interval, s."""
        return self.final_time / (len(self.time) - 1)

    def schedule(self, name: str | None = None) -> Schedule:
        """The piecewise-constant controls as a schedule of N equal arcs.

        Wrench controls become wrench arcs, or, when thrust maps (gains, reverse gain) make
        the commands differ from the wrench's plain allocation, the commands themselves.
        """
        durations = np.full(len(self.controls), self.interval)
        meta = {"problem": self.problem.name, "source": "direct multiple shooting"}
        name = name or f"{self.problem.name}_direct"
        if self.problem.controls.type == "wrench" and self.thrust_maps_neutral:
            return Schedule.from_wrenches(durations, self.wrench, name=name, metadata=meta)
        return Schedule.from_thrusts(durations, self.thrusts, name=name, metadata=meta)

    @property
    def unmodelled_lag_warning(self) -> str | None:
        """With a thruster lag, the one line that says the direct stage does not model it (None without)."""
        if self.thruster_lag <= 0:
            return None
        return (f"the direct stage does not model the thruster lag (thruster_lag.tau = {self.thruster_lag:g} s): "
                f"its controls are checked without it; the switching-time schedule (without --no-schedule) "
                f"is designed and checked with it")

    @property
    def report(self) -> dict:
        """The ``direct`` block of the solve report (docs/spec.md section 8)."""
        return {
            "final_time": self.final_time,
            "ipopt_status": self.ipopt_status,
            "acceptable_level_only": self.ipopt_status == "Solved_To_Acceptable_Level",
            "method": self.method,
            "iterations": self.iterations,
            "solve_seconds": self.solve_seconds,
            "resim_final_error": self.resim_final_error,
            "intervals": len(self.controls),
            "substeps": self.problem.substeps,
            "objective": self.objective,
            "max_bound_violation": self.max_bound_violation,
            "max_constraint_violation": self.max_gap,
            "within_tolerance": self.within_tolerance,
            "success": self.success,
            **({"thruster_delay": {"d": self.thruster_delay, "resim": "without the delay (the thrust the "
                                   "thrusters receive; the schedule stage advances its arcs by the delay)"}}
               if self.thruster_delay > 0 else {}),
            **({"thruster_lag": {"tau": self.thruster_lag, "modelled": False,
                                 "resim": "without the lag (the direct stage does not model it; the "
                                          "switching-time schedule does and is re-simulated with it)"}}
               if self.thruster_lag > 0 else {}),
        }

    def to_csv(self) -> str:
        """Node times, states (angles in degrees) and the controls of the interval each node
        starts (the last node has none), as CSV text (``nodes.csv``)."""
        from ...model.dynamics import ANGLE_STATES, STATE_NAMES
        from ...model.thrusters import WRENCH_NAMES

        states = self.states.copy()
        states[:, ANGLE_STATES] = np.degrees(states[:, ANGLE_STATES])
        n = len(self.controls)
        inputs = np.hstack([self.thrusts, self.wrench])
        inputs = np.vstack([inputs, np.full((1, inputs.shape[1]), np.nan)])
        thrust_names = [f"thrust_{i}" for i in range(1, self.thrusts.shape[1] + 1)]
        buffer = io.StringIO()
        buffer.write(",".join(["t", *STATE_NAMES, *thrust_names, *WRENCH_NAMES]) + "\n")
        np.savetxt(buffer, np.hstack([self.time[:, None], states, inputs[: n + 1]]), delimiter=",",
                   fmt="%.10g")
        return buffer.getvalue().replace("nan", "")


__all__ = ["DirectResult"]
