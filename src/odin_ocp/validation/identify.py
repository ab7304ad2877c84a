"""Fitting missing effects to measured runs: weighted least squares with exact Jacobians.

The engine simulates every run on its own sample grid with fixed-step RK4 (the
thrust command held over each sample interval, the thruster lag carried across
command changes in closed form) and propagates, in the same pass, the forward
sensitivities of the state with respect to every effect parameter and every
initial pose coordinate (CasADi forward mode, one ``mapaccum`` per run length).
One evaluation therefore gives the predicted channels *and* the exact Jacobian
of all of them, and every candidate effect is fitted from the same function.

Fitting (:func:`fit_effects`):

- residuals ``(predicted - measured) / sigma`` per channel, NaN samples skipped,
  sigma the sensor noise (:data:`SENSOR_NOISE`, overridable);
- bounded Levenberg-Marquardt (:meth:`Problem._solve`) on Jacobians kept current by
  Broyden updates between exact ones, so that most iterations cost a plain simulation;
- the initial pose of every run is a nuisance parameter, fitted in every model
  (the nominal one too), started from the first samples; runs start at rest;
- standard errors ``cov = s^2 (J^T J)^-1`` with ``s^2 = 2 cost / (n - k)``;
  ``BIC = n ln(RSS / n) + k ln(n)``;
- only parameters the runs determine are fitted: after projecting out the
  nuisance (and already-accepted) columns, a pivoted QR of the Jacobian columns
  scaled by each parameter's resolution (:data:`RESOLUTION`) keeps a parameter
  only if the runs fix it to a third of its resolution or better. An effect with
  no such parameter raises :class:`~odin_ocp.common.errors.IdentifiabilityError`.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Iterable, Mapping, Sequence

import casadi as ca
import numpy as np

from . import least_squares
from ..model.dynamics import LAG_FLOOR, OdinModel
from ..common.errors import IdentifiabilityError, OdinError
from ..model.parameters import DOFS, EFFECTS, INDEX, effect_of
from ..model.parameters import neutral_value as neutral
from .run_simulation import (BLOCK, BLOCK_SIZES, N_AUG, StepGrid, drifting_velocity, integration_grid, march,
                             model_cached)
from .runs import POSE_CHANNELS, Run, display_scale
from .synth import DEFAULT_SENSORS
from ..model.thrusters import allocation_matrix
from ..model.vehicle import N_THRUSTERS, Vehicle

#: Sensor noise (one standard deviation) per channel, SI / radians: the pool's
#: sensors as the synthetic runs model them (video x, y 3 cm, depth 1 cm, attitude 0.2 deg).
SENSOR_NOISE: dict[str, float] = {channel: float(sensor.sigma) for channel, sensor in DEFAULT_SENSORS.items()}

#: Parameters each effect fits by default (``current.cz`` only when asked for).
FIT_PARAMETERS: dict[str, tuple[str, ...]] = {
    "drag": DOFS,
    "current": ("cx", "cy"),
    "thruster_gain": tuple(f"g{i}" for i in range(1, N_THRUSTERS + 1)),
    "thruster_lag": ("tau",),
    "buoyancy": ("delta",),
    "yaw_moment": ("n",),
}

#: The resolution each parameter must be known to for it to count as identified
#: (and the size a departure from neutral must reach to matter in practice).
RESOLUTION: dict[str, float] = {
    "drag": 0.10, "current": 0.005, "thruster_gain": 0.05, "thruster_lag": 0.10,
    "buoyancy": 0.5, "yaw_moment": 0.02,
}

#: Effects fitted with the fewest parameters that explain the runs (see Problem._sparse_subset).
SPARSE_EFFECTS = ("thruster_gain",)

#: Bounds of every effect parameter (physically plausible ranges).
BOUNDS: dict[str, tuple[float, float]] = {
    "drag": (0.2, 5.0), "current": (-0.5, 0.5), "thruster_gain": (0.3, 1.7),
    "thruster_lag": (0.01, 3.0), "buoyancy": (-40.0, 40.0), "yaw_moment": (-3.0, 3.0),
}

#: Where a fit starts when the vehicle has no value yet. The lag starts away from
#: zero: at tau = 0 the delivered thrust does not depend on tau (zero gradient).
START: dict[str, float] = {"thruster_lag.tau": 0.3}

#: Initial-pose coordinates fitted as nuisance parameters of every run.
NUISANCE_CHANNELS = ("x", "y", "z", "psi")

#: Longest integration step, s: sample intervals longer than this are split.
MAX_STEP = 0.1
#: Samples averaged for the initial-pose estimate.
_INITIAL_SAMPLES = 5


def resolution(name: str) -> float:
    """Resolution of a parameter (see :data:`RESOLUTION`); initial poses: 1 cm / 0.2 deg."""
    effect = effect_of(name)
    if effect == "initial":
        return 0.01 if name[-1] in "xyz" else math.radians(0.2)
    return RESOLUTION[effect]


def check_effects(effects: Iterable[str]) -> list[str]:
    """Validate effect names and return them as a list (order kept, duplicates dropped)."""
    out: list[str] = []
    for effect in effects:
        if effect not in EFFECTS:
            raise OdinError(f"unknown effect '{effect}' (known: {', '.join(EFFECTS)})")
        if effect not in out:
            out.append(effect)
    return out


# ---------------------------------------------------------------- BLAS threads
@lru_cache(maxsize=1)
def _openblas_handles() -> list:
    """(get, set) thread-count functions of every OpenBLAS numpy and scipy loaded."""
    import ctypes

    handles = []
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line and line.rstrip().endswith(".so")}
    except OSError:
        return handles
    for path in sorted(paths):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix in ("64_", ""):
            getter = getattr(library, f"scipy_openblas_get_num_threads{suffix}", None)
            setter = getattr(library, f"scipy_openblas_set_num_threads{suffix}", None)
            if getter is not None and setter is not None:
                handles.append((getter, setter))
                break
    return handles


@contextlib.contextmanager
def single_threaded_blas():
    """Run the block with one BLAS thread.

    The fits factor tall, thin Jacobians (thousands x ten) hundreds of times: on a
    small shared machine, OpenBLAS's thread pool makes each SVD ten times slower
    than one thread does. The previous thread counts are restored afterwards.
    """
    handles = _openblas_handles()
    previous = []
    for getter, setter in handles:
        previous.append(getter())
        setter(1)
    try:
        yield
    finally:
        for (getter, setter), count in zip(handles, previous):
            setter(count)


# ---------------------------------------------------------------- the model
_GEOMETRY_MODELS: dict[tuple, OdinModel] = {}


def _geometry_model(vehicle: Vehicle) -> OdinModel:
    """A model with ``vehicle``'s thruster geometry, shared by every fit of that geometry.

    The fits pass every parameter in explicitly (:attr:`Problem.p_base`), and the
    compiled steps are keyed by the allocation matrix: only the geometry of the
    model matters here, and building the symbolic model again costs more than a
    simulation.
    """
    key = (np.asarray(allocation_matrix(vehicle), float).tobytes(), vehicle.user_effects)
    model = _GEOMETRY_MODELS.get(key)
    if model is None:
        model = _GEOMETRY_MODELS[key] = OdinModel(vehicle)
    return model


# ---------------------------------------------------------------- initial state
@model_cached
def _initial_function(model: OdinModel, block: int = BLOCK) -> ca.Function:
    """``init(pose0[6], command0[8], p, pdir[np x B], qdir[6 x B]) -> a0``.

    A run starts at rest in the water (the vehicle was holding station, so it drifts
    with any current): body velocity ``R^T v_c``, no rotation, thrusters already
    delivering the first command (docs/spec.md section 6). The sensitivities start along the
    parameter directions ``pdir`` and the initial-pose directions ``qdir``.
    """
    from ..model.dynamics import rotation_matrix

    pose = ca.SX.sym("pose0", 6)
    command = ca.SX.sym("command0", N_THRUSTERS)
    p = ca.SX.sym("p", model.n_params)
    pdir = ca.SX.sym("pdir", model.n_params, block)
    qdir = ca.SX.sym("qdir", 6, block)
    current = ca.vertcat(*[p[INDEX[f"current.c{a}"]] for a in "xyz"])
    nu0 = rotation_matrix(pose[3], pose[4], pose[5]).T @ current
    z0 = ca.vertcat(pose, nu0, ca.SX.zeros(3), command)
    sens0 = ca.jacobian(z0, p) @ pdir + ca.jacobian(z0, pose) @ qdir
    return ca.Function("odin_sens_init", [pose, command, p, pdir, qdir], [z0, ca.densify(ca.vertcat(z0, ca.vec(sens0)))],
                       ["pose0", "command0", "p", "pdir", "qdir"], ["z0", "a0"])


@model_cached
def _initial_buffer(model: OdinModel, block: int):
    function = _initial_function(model, block)
    buffer, trigger = function.buffer()
    return function, buffer, trigger, np.zeros(function.size1_out(1))


def _initial_state(model: OdinModel, block: int, pose0, command0, p, pdir, qdir) -> np.ndarray:
    """:func:`_initial_function`'s ``a0``, evaluated in place (no ``DM`` conversions)."""
    _, buffer, trigger, out = _initial_buffer(model, block)
    # Column-major CasADi matrices are the transposed C-order arrays.
    arrays = [np.ascontiguousarray(pose0, float), np.ascontiguousarray(command0, float),
              np.ascontiguousarray(p, float), np.ascontiguousarray(pdir.T), np.ascontiguousarray(qdir.T)]
    for i, array in enumerate(arrays):
        buffer.set_arg(i, memoryview(array))
    buffer.set_res(1, memoryview(out))
    trigger()
    return out.copy()


# ---------------------------------------------------------------- runs prepared for fitting
@dataclass
class PreparedRun:
    """A run on its integration grid, with the measurements as weighted residual targets.

    Attributes
    ----------
    run : Run
    channels : tuple of str
        Measured pose channels.
    grid : StepGrid
        Integration grid: every sample interval split into steps of at most :data:`MAX_STEP`.
    rows, cols : numpy.ndarray
        Pose row (0..5) and sample index of each finite measurement.
    targets, sigma : numpy.ndarray
        Measured value and its noise, per finite measurement.
    initial_pose : numpy.ndarray, (6,)
        Initial pose estimated from the first samples (0 for unmeasured channels).
    """

    run: Run
    channels: tuple[str, ...]
    grid: StepGrid
    rows: np.ndarray
    cols: np.ndarray
    targets: np.ndarray
    sigma: np.ndarray
    initial_pose: np.ndarray
    first_command: np.ndarray

    @property
    def n_residuals(self) -> int:
        return len(self.targets)

    @property
    def sample_step(self) -> np.ndarray:
        """Integration-grid index of each sample."""
        return self.grid.sample_step


def prepare_run(run: Run, vehicle: Vehicle, noise: Mapping[str, float] | None = None) -> PreparedRun:
    """Turn a :class:`Run` into the arrays the fit needs.

    Raises
    ------
    IdentifiabilityError
        If the run has fewer than two samples or no measured pose channel.
    """
    time = np.asarray(run.time, float) - float(run.time[0])
    if len(time) < 2:
        raise IdentifiabilityError(f"run '{run.name}': a fit needs at least two samples, got {len(time)}")
    channels = run.channels
    if not channels:
        raise IdentifiabilityError(f"run '{run.name}': no measured pose channel to fit")
    # Without applied thrusts or volts the plan is all there is (its minimum-norm thrusts).
    source = "applied" if run.thrusts is not None or run.volts is not None else "wrench"
    if source == "wrench" and run.wrench is None:
        raise IdentifiabilityError(f"run '{run.name}': no input (thrusts, volts or wrench) to simulate")
    thrusts = np.asarray(run.inputs(vehicle, source), float)
    sigma_of = dict(SENSOR_NOISE)
    sigma_of.update(noise or {})


    rows, cols, targets, sigma = [], [], [], []
    initial = np.zeros(6)
    for channel in channels:
        row = POSE_CHANNELS.index(channel)
        values = np.asarray(run.measured[channel], float).copy()
        finite = np.flatnonzero(np.isfinite(values))
        if channel == "psi" and len(finite) > 1:
            values[finite] = np.unwrap(values[finite])
        initial[row] = float(np.mean(values[finite[:_INITIAL_SAMPLES]])) if len(finite) else 0.0
        rows.append(np.full(len(finite), row))
        cols.append(finite)
        targets.append(values[finite])
        sigma.append(np.full(len(finite), float(sigma_of[channel])))
    return PreparedRun(
        run=run, channels=channels, grid=integration_grid(time, thrusts, MAX_STEP), rows=np.concatenate(rows), cols=np.concatenate(cols),
        targets=np.concatenate(targets), sigma=np.concatenate(sigma), initial_pose=initial,
        first_command=np.asarray(thrusts[0], float))


def predict(model: OdinModel, prepared: PreparedRun, p: np.ndarray, pose0: np.ndarray,
            directions: Sequence[tuple[str, int]] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Simulate one prepared run, with forward sensitivities along ``directions``.

    Parameters
    ----------
    directions : sequence of (kind, index)
        ``("p", i)``: derivative with respect to parameter vector entry ``i``;
        ``("pose", j)``: with respect to initial pose coordinate ``j``.

    Returns
    -------
    poses : numpy.ndarray, (n_samples, 6)
        Predicted pose at every sample (SI, radians).
    sens : numpy.ndarray, (n_samples, 6, len(directions))
        d pose / d direction.
    """
    if not directions:
        current = [p[INDEX[f"current.c{a}"]] for a in "xyz"]
        z0 = np.concatenate([pose0, drifting_velocity(pose0[3:6], current), np.zeros(3), prepared.first_command])
        out = march(model, prepared.grid, z0, p)[prepared.sample_step, :6]
        return out, np.zeros((len(out), 6, 0))
    poses = None
    sens = np.empty((len(prepared.sample_step), 6, len(directions)))
    first = 0
    while first < len(directions):
        remaining = len(directions) - first
        width = next(b for b in BLOCK_SIZES if b >= min(remaining, BLOCK))
        block = directions[first:first + width]
        pdir, qdir = np.zeros((model.n_params, width)), np.zeros((6, width))
        for j, (kind, index) in enumerate(block):
            (pdir if kind == "p" else qdir)[index, j] = 1.0
        a0 = _initial_state(model, width, pose0, prepared.first_command, p, pdir, qdir)
        # CasADi matrices are column-major: pdir (np x B) is the C-order (B, np) array.
        out = march(model, prepared.grid, a0, p, np.ascontiguousarray(pdir.T))[prepared.sample_step]
        poses = out[:, :6]
        block_sens = out[:, N_AUG:].reshape(len(out), width, N_AUG)[:, :len(block), :6]
        sens[:, :, first:first + len(block)] = np.transpose(block_sens, (0, 2, 1))
        first += len(block)
    return poses, sens


# ---------------------------------------------------------------- fit results
@dataclass
class Fit:
    """Result of one weighted least-squares fit over a set of runs.

    Attributes
    ----------
    effects : list of str
        Effects fitted (empty: the nominal model).
    params : dict
        Effect -> {parameter: fitted value} (only the fitted parameters).
    stderr : dict
        Effect -> {parameter: standard error}.
    rmse : dict
        Channel -> RMSE over all runs (m, deg).
    run_rmse : dict
        Run name -> {channel: RMSE}.
    bic, rss : float
        Bayesian information criterion and weighted residual sum of squares.
    n, k : int
        Number of residuals and of fitted parameters (nuisance included).
    success : bool
        Whether the optimiser converged.
    dropped : dict
        Effect -> parameters not fitted because the runs do not determine them.
    not_needed : dict
        Sparse effect -> identifiable parameters left at neutral because they do not
        lower the BIC (see :meth:`Problem._sparse_subset`).
    predictions : dict
        Run name -> (n_samples, 6) predicted pose.
    initial_poses : dict
        Run name -> fitted initial pose (6,).
    fitted_names, covariance, correlation
        Every fitted parameter (``run:initial.x`` for the nuisance ones), their
        covariance and correlation matrices.
    evaluations : int
        Simulations with sensitivities the fit ran.
    jacobian : str
        ``"exact"``: the covariance uses the exact Jacobian at the solution;
        ``"chord"``: the quasi-Newton one (see :meth:`Problem._solve`).
    """

    effects: list[str]
    params: dict[str, dict[str, float]]
    stderr: dict[str, dict[str, float]]
    rmse: dict[str, float]
    run_rmse: dict[str, dict[str, float]]
    bic: float
    rss: float
    n: int
    k: int
    success: bool
    message: str = ""
    dropped: dict[str, list[str]] = field(default_factory=dict)
    not_needed: dict[str, list[str]] = field(default_factory=dict)
    predictions: dict[str, np.ndarray] = field(default_factory=dict)
    initial_poses: dict[str, np.ndarray] = field(default_factory=dict)
    correlation: np.ndarray | None = None
    fitted_names: list[str] = field(default_factory=list)
    evaluations: int = 0
    covariance: np.ndarray | None = None
    jacobian: str = "exact"

    @property
    def position_rmse(self) -> float:
        """RMS of the 3-D position error (the measured position channels), m."""
        return position_rmse(self.rmse)

    def values(self) -> dict[str, float]:
        """Fitted effect parameters by full name (``current.cx``)."""
        return {f"{e}.{p}": v for e, ps in self.params.items() for p, v in ps.items()}

    def wald(self, effects: Sequence[str] | None = None) -> float:
        """Wald statistic of the fitted parameters of ``effects`` (default: all) against neutral."""
        names = [n for n in self.fitted_names
                 if ":" not in n and (effects is None or effect_of(n) in effects)]
        if not names or self.covariance is None:
            return 0.0
        index = [self.fitted_names.index(n) for n in names]
        cov = self.covariance[np.ix_(index, index)]
        values = self.values()
        delta = np.array([values[n] - neutral(n) for n in names])
        try:
            return float(delta @ np.linalg.solve(cov, delta))
        except np.linalg.LinAlgError:
            return 0.0

    def n_fitted(self, effects: Sequence[str]) -> int:
        """Number of fitted parameters of ``effects``."""
        return sum(1 for n in self.fitted_names if ":" not in n and effect_of(n) in effects)


def position_rmse(rmse: Mapping[str, float]) -> float:
    """sqrt of the sum of the squared x, y, z RMSE present (3-D position error), m."""
    present = [rmse[c] ** 2 for c in ("x", "y", "z") if c in rmse]
    return float(math.sqrt(sum(present))) if present else float("nan")


class Problem:
    """Fitting problem over a set of runs for one vehicle (nominal effects held fixed).

    Parameters
    ----------
    runs : sequence of Run
    vehicle : Vehicle
        The model to start from: its own effects stay in and are held fixed unless refitted.
    noise : mapping, optional
        Channel -> noise standard deviation (SI, radians), overriding :data:`SENSOR_NOISE`.
    """

    def __init__(self, runs: Sequence[Run], vehicle: Vehicle, noise: Mapping[str, float] | None = None):
        if not runs:
            raise OdinError("no run to fit")
        self.runs = list(runs)
        self.vehicle = vehicle
        self.model = _geometry_model(vehicle)
        self.prepared = [prepare_run(run, vehicle, noise) for run in self.runs]
        self.p_base = vehicle.parameter_vector()
        #: Simulations with sensitivities, and plain simulations, run so far.
        self.evaluations = 0
        self.plain_evaluations = 0
        # Exact evaluations (residuals, Jacobian columns) and plain ones, by point.
        self._exact: dict[bytes, dict] = {}
        self._plain: dict[bytes, tuple] = {}
        #: The latest exact Jacobian column of every parameter (any point): the
        #: starting Jacobian of the quasi-Newton fits (see :meth:`_solve`).
        self._pool: dict[str, np.ndarray] = {}
        self._pool_nuisance: np.ndarray | None = None
        self._linear: dict = {}

    @property
    def n_residuals(self) -> int:
        return sum(pr.n_residuals for pr in self.prepared)

    @property
    def names(self) -> str:
        return ", ".join(f"'{r.name}'" for r in self.runs)

    # -- parameter vector layout: effect parameters, then the initial pose of each run
    def nuisance_names(self) -> list[tuple[int, str]]:
        """(run index, ``initial.<channel>``) of every nuisance parameter.

        The initial position and heading of each run are fitted; roll and pitch are
        taken from the first samples (the restoring moment makes their start matter
        for a second or two only).
        """
        return [(r, f"initial.{c}") for r, pr in enumerate(self.prepared)
                for c in pr.channels if c in NUISANCE_CHANNELS]

    def _unpack(self, effect_names, theta, base):
        p = self.p_base.copy()
        for name, value in (base or {}).items():
            p[INDEX[name]] = value
        for name, value in zip(effect_names, theta[:len(effect_names)]):
            p[INDEX[name]] = value
        pose0 = [pr.initial_pose.copy() for pr in self.prepared]
        for (r, name), value in zip(self.nuisance_names(), theta[len(effect_names):]):
            pose0[r][POSE_CHANNELS.index(name.split(".")[1])] = value
        return p, pose0

    def evaluate(self, effect_names: Sequence[str], theta: np.ndarray, jacobian: bool = True,
                 base: Mapping[str, float] | None = None):
        """Weighted residuals, their Jacobian (or None) and the predicted poses.

        ``theta`` holds the values of ``effect_names`` then the nuisance parameters.
        The initial position enters the prediction as a pure translation (the
        dynamics do not depend on position), so its Jacobian columns are exact
        indicators; every other column comes from the forward sensitivities.
        """
        p, pose0 = self._unpack(effect_names, theta, base)
        nuisance = self.nuisance_names()
        n_eff = len(effect_names)
        # The Jacobian column of a parameter does not depend on which others are
        # fitted: a point already evaluated (the identifiability screen, the end of
        # a fit) is reused instead of simulated again.
        key = self._key(p, pose0)
        memo = self._exact.get(key)
        if memo is not None and (not jacobian or all(n in memo["columns"] for n in effect_names)):
            jac = None
            if jacobian:
                jac = np.column_stack([memo["columns"][n] for n in effect_names] + [memo["nuisance"]])
            return memo["res"], jac, memo["poses"]
        if not jacobian and key in self._plain:
            res, poses = self._plain[key]
            return res, None, poses
        residuals, blocks, poses = [], [], []
        for r, pr in enumerate(self.prepared):
            directions: list[tuple[str, int]] = []
            if jacobian:
                directions = [("p", INDEX[n]) for n in effect_names]
                if "psi" in pr.channels:
                    directions.append(("pose", POSE_CHANNELS.index("psi")))
                self.evaluations += 1
            else:
                self.plain_evaluations += 1
            pose, sens = predict(self.model, pr, p, pose0[r], directions)
            poses.append(pose)
            residuals.append((pose[pr.cols, pr.rows] - pr.targets) / pr.sigma)
            if jacobian:
                jac = np.zeros((pr.n_residuals, len(theta)))
                weighted = sens[pr.cols, pr.rows, :] / pr.sigma[:, None]
                jac[:, :n_eff] = weighted[:, :n_eff]
                for j, (rr, name) in enumerate(nuisance):
                    if rr != r:
                        continue
                    channel = name.split(".")[1]
                    if channel == "psi":
                        jac[:, n_eff + j] = weighted[:, n_eff]
                    else:
                        jac[:, n_eff + j] = (pr.rows == POSE_CHANNELS.index(channel)) / pr.sigma
                blocks.append(jac)
        res = np.concatenate(residuals)
        if not np.all(np.isfinite(res)):
            res = np.where(np.isfinite(res), res, 1e6)
        jac = np.vstack(blocks) if jacobian else None
        if jacobian:
            columns = {n: jac[:, j] for j, n in enumerate(effect_names)}
            self._remember(self._exact, key, {"res": res, "poses": poses, "nuisance": jac[:, n_eff:],
                                              "columns": columns})
            self._pool.update(columns)
            self._pool_nuisance = jac[:, n_eff:]
        else:
            self._remember(self._plain, key, (res, poses))
        return res, jac, poses

    @staticmethod
    def _key(p: np.ndarray, pose0: Sequence[np.ndarray]) -> bytes:
        return p.tobytes() + b"".join(x.tobytes() for x in pose0)

    @staticmethod
    def _remember(memo: dict, key: bytes, value, size: int = 64) -> None:
        memo.pop(key, None)
        memo[key] = value
        while len(memo) > size:
            memo.pop(next(iter(memo)))

    def linearisation(self, effect_names: Sequence[str], theta: np.ndarray,
                      base: Mapping[str, float] | None = None):
        """Residuals, a Jacobian and the poses at ``theta``, simulating as little as possible.

        The Jacobian is exact when this point was evaluated with the columns needed;
        otherwise each column is the latest exact one of that parameter (from another
        point), and only a parameter never differentiated makes an exact evaluation.

        Returns
        -------
        res, jac, poses, exact : the last True when ``jac`` is exact at ``theta``.
        """
        p, pose0 = self._unpack(effect_names, theta, base)
        memo = self._exact.get(self._key(p, pose0))
        if memo is not None and all(n in memo["columns"] for n in effect_names):
            res, jac, poses = self.evaluate(effect_names, theta, True, base)
            return res, jac, poses, True
        known = memo["columns"] if memo is not None else {}
        if self._pool_nuisance is None or any(n not in known and n not in self._pool for n in effect_names):
            res, jac, poses = self.evaluate(effect_names, theta, True, base)
            return res, jac, poses, True
        res, _, poses = self.evaluate(effect_names, theta, False, base)
        nuisance = memo["nuisance"] if memo is not None else self._pool_nuisance
        jac = np.column_stack([known.get(n, self._pool.get(n)) for n in effect_names] + [nuisance])
        return res, jac, poses, False

    def prime(self, effects: Sequence[str], warm: "Fit | None" = None) -> None:
        """Evaluate, once, the Jacobian of every parameter of ``effects`` at ``warm``.

        Candidate fits that start from ``warm`` (the reference model, new effects at
        neutral), or near it, then screen identifiability and take their first steps
        without a simulation with sensitivities of their own.
        """
        names = list(warm.values()) if warm is not None else []
        for effect in check_effects(effects):
            # Parameters started away from neutral (the lag) move the point: not primed.
            names += [f"{effect}.{p}" for p in FIT_PARAMETERS[effect]
                      if f"{effect}.{p}" not in names and f"{effect}.{p}" not in START]
        with single_threaded_blas():
            self.evaluate(names, self.start(names, warm=warm))

    def start(self, effect_names: Sequence[str], base: Mapping[str, float] | None = None,
              warm: "Fit | None" = None) -> np.ndarray:
        """Starting point: ``warm``'s values where it has them, else the vehicle's (or START)."""
        known = warm.values() if warm is not None else {}
        values = []
        for name in effect_names:
            value = known.get(name, (base or {}).get(name, self.p_base[INDEX[name]]))
            if name in START and value <= LAG_FLOOR:
                value = START[name]
            values.append(value)
        nuisance = []
        for r, n in self.nuisance_names():
            pr = self.prepared[r]
            pose = warm.initial_poses.get(pr.run.name, pr.initial_pose) if warm is not None else pr.initial_pose
            nuisance.append(pose[POSE_CHANNELS.index(n.split(".")[1])])
        return np.array(values + nuisance, float)

    def identifiable(self, effect_names: Sequence[str], keep: Sequence[str] = (),
                     base: Mapping[str, float] | None = None, warm: "Fit | None" = None) -> tuple[list[str], dict[str, float]]:
        """Which of ``effect_names`` the runs determine, given ``keep`` (always fitted).

        Returns the identifiable names and, for every candidate, its conditional
        standard error (the spread left after the nuisance, ``keep`` and the
        better-determined candidates are fitted).
        """
        names = list(keep) + [n for n in effect_names if n not in keep]
        theta = self.start(names, base, warm)
        res, jac, _, _ = self.linearisation(names, theta, base)
        n_keep, n_eff = len(keep), len(names)
        gram, rhs = jac.T @ jac, jac.T @ res
        self._linear = {"names": names, "gram": gram, "rhs": rhs, "rss": float(res @ res), "n": len(res)}
        fixed = np.r_[np.arange(n_keep), np.arange(n_eff, jac.shape[1])]
        free = np.arange(n_keep, n_eff)
        if len(free) == 0:
            return list(keep), {}
        # The pivoted QR of the candidate columns (scaled by their resolutions) after
        # the fixed ones are projected out, done on their Gram matrix.
        projected = least_squares.Projector(gram, rhs, fixed).gram(free)
        scales = np.array([resolution(n) for n in names[n_keep:]])
        diag, piv = least_squares.pivoted_cholesky(projected * np.outer(scales, scales))
        spreads: dict[str, float] = {}
        chosen: list[str] = []
        for i, j in enumerate(piv):
            name = names[n_keep + j]
            spread = scales[j] / diag[i] if diag[i] > 0 else math.inf
            spreads[name] = spread
            # Identified when the runs fix it to a third of its resolution or better.
            if spread <= scales[j] / 3.0:
                chosen.append(name)
        # A sparse effect's parameters are screened one by one: which few of them
        # explain the run is decided afterwards (Problem._sparse_subset).
        for j, name in enumerate(names[n_keep:]):
            if effect_of(name) in SPARSE_EFFECTS and name not in chosen:
                norm = math.sqrt(max(float(projected[j, j]), 0.0))
                spread = 1.0 / norm if norm > 0 else math.inf
                spreads[name] = spread
                if spread <= scales[j] / 3.0:
                    chosen.append(name)
        ordered = [n for n in names[n_keep:] if n in chosen]
        return list(keep) + ordered, spreads

    def score_screen(self, candidates: Sequence[str], reference: Fit) -> dict[str, float]:
        """Rao's score test of each candidate effect on top of ``reference``, without fitting.

        The reference residual is projected on each candidate's Jacobian columns
        (after the reference's own and the nuisance columns are projected out): the
        decrease of the residual sum of squares one Gauss-Newton step from the
        reference would give, and from it the BIC drop the candidate would bring,
        ``n ln(RSS / (RSS - decrease)) - k ln n``. A sparse effect
        (:data:`SPARSE_EFFECTS`) is screened by its best single parameter. No
        simulation runs when the reference point and the candidates' columns are
        known (the reference fit's last exact Jacobian and :meth:`linearisation`).

        Effects whose fit starts away from neutral (:data:`START`, the lag: its
        Jacobian vanishes at neutral) cannot be screened this way and are left out.

        Returns
        -------
        dict
            Effect -> estimated BIC drop (positive: the candidate would help).
        """
        reference_names = [n for n in reference.fitted_names if ":" not in n]
        columns_of = {e: [f"{e}.{q}" for q in FIT_PARAMETERS[e] if f"{e}.{q}" not in reference_names]
                      for e in check_effects(candidates)}
        columns_of = {e: c for e, c in columns_of.items() if c and not any(n in START for n in c)}
        names = reference_names + [n for c in columns_of.values() for n in c]
        with single_threaded_blas():
            res, jac, _, _ = self.linearisation(names, self.start(names, warm=reference))
        n_ref = len(reference_names)
        projector = least_squares.Projector(jac.T @ jac, jac.T @ res,
                                            np.r_[np.arange(n_ref), np.arange(len(names), jac.shape[1])])
        rss, n = float(res @ res), len(res)
        out: dict[str, float] = {}
        for effect, cols in columns_of.items():
            index = [names.index(c) for c in cols]
            groups = [[j] for j in index] if effect in SPARSE_EFFECTS else [index]
            best = -math.inf
            for group in groups:
                decrease = projector.decrease(np.array(group))
                remaining = max(rss - decrease, 1e-300)
                best = max(best, n * math.log(max(rss, 1e-300) / remaining) - len(group) * math.log(n))
            out[effect] = best
        return out

    def fit(self, effects: Sequence[str] = (), parameters: Mapping[str, Sequence[str]] | None = None,
            base: Mapping[str, float] | None = None, check: bool = True, max_nfev: int = 40,
            warm: Fit | None = None, final_jacobian: str = "exact") -> Fit:
        """Fit ``effects`` (each with its :data:`FIT_PARAMETERS` or ``parameters[effect]``).

        Parameters
        ----------
        base : mapping, optional
            Parameter values held fixed (not fitted) on top of the vehicle.
        check : bool
            Fit only the parameters the runs determine (see :meth:`identifiable`).
        warm : Fit, optional
            An earlier fit: its parameters start this one and, with ``check``, its
            fitted effects are accepted first (only the new ones are screened).
        final_jacobian : {"exact", "moved", "chord"}
            Where the standard errors come from (see :meth:`_solve`): the exact
            Jacobian at the solution; the exact one only if the effect parameters moved
            by more than half their resolution from the start (otherwise the starting
            Jacobian, equal to first order); or the quasi-Newton one.

        Raises
        ------
        IdentifiabilityError
            If an effect has no parameter the runs determine.
        """
        if final_jacobian not in ("exact", "moved", "chord"):
            raise ValueError(f"final_jacobian must be exact, moved or chord, not {final_jacobian!r}")
        with single_threaded_blas():
            return self._fit(effects, parameters, base, check, max_nfev, warm, final_jacobian)

    def refine(self, fit: Fit, base: Mapping[str, float] | None = None, max_nfev: int = 40) -> Fit:
        """``fit`` continued to the exact Jacobian at its solution (same parameters)."""
        if fit.jacobian == "exact":
            return fit
        names = [n for n in fit.fitted_names if ":" not in n]
        with single_threaded_blas():
            refined = self._solve(fit.effects, names, fit.dropped, base, max_nfev, warm=fit,
                                  final_jacobian="exact")
        refined.not_needed = fit.not_needed
        return refined

    def _fit(self, effects, parameters, base, check, max_nfev, warm, final_jacobian) -> Fit:
        effects = check_effects(effects)
        requested: list[str] = []
        for effect in effects:
            if warm is not None and effect in warm.params and parameters is None:
                # An accepted effect keeps the parameters it was fitted with.
                params = list(warm.params[effect])
            else:
                params = (parameters or {}).get(effect, FIT_PARAMETERS[effect])
            requested += [f"{effect}.{p}" for p in params]
        dropped: dict[str, list[str]] = {}
        names = requested
        if check and requested:
            keep = [n for n in (warm.values() if warm is not None else {}) if n in requested]
            names, spreads = self.identifiable(requested, keep=keep, base=base, warm=warm)
            for effect in effects:
                mine = [n for n in requested if effect_of(n) == effect]
                kept = [n for n in names if effect_of(n) == effect]
                dropped[effect] = [n.split(".", 1)[1] for n in mine if n not in kept]
                if not kept:
                    best = min(mine, key=lambda n: spreads.get(n, math.inf) / resolution(n))
                    spread = spreads.get(best, math.inf)
                    known = "not at all" if not math.isfinite(spread) else f"only to +-{spread:.3g}"
                    raise IdentifiabilityError(
                        f"effect '{effect}' cannot be identified from run(s) {self.names}: "
                        f"the measured channels fix {best} {known}, it needs +-{resolution(best) / 3:.3g} "
                        f"(run too short or without the motion that excites it)")
            not_needed: dict[str, list[str]] = {}
            for effect in effects:
                kept = [n for n in names if effect_of(n) == effect]
                accepted = any(effect_of(n) == effect for n in keep)
                if effect in SPARSE_EFFECTS and len(kept) > 1 and not accepted:
                    others = [n for n in names if effect_of(n) != effect]
                    chosen = self._sparse_subset(kept, others)
                    names = [n for n in names if effect_of(n) != effect or n in chosen]
                    not_needed[effect] = [n.split(".", 1)[1] for n in kept if n not in chosen]
            if warm is not None:
                for effect, params in warm.dropped.items():
                    dropped.setdefault(effect, list(params))
            fit = self._solve(effects, names, dropped, base, max_nfev, warm, final_jacobian)
            fit.not_needed = not_needed
            return fit
        return self._solve(effects, names, dropped, base, max_nfev, warm, final_jacobian)

    def _sparse_subset(self, candidates: list[str], fixed_names: list[str]) -> list[str]:
        """The fewest of ``candidates`` that explain the residual (forward selection by BIC).

        Uses the Jacobian of the identifiability screen (linearised at the start): a
        thruster gain is added only while it lowers the BIC, so one weak thruster is
        fitted as one gain, not as a compensating pattern over every thruster (a surge
        run, for instance, determines only three combinations of four gains).
        """
        linear = self._linear
        names, gram, rhs, n = linear["names"], linear["gram"], linear["rhs"], linear["n"]
        nuisance = np.arange(len(names), len(gram))
        fixed = np.r_[[names.index(f) for f in fixed_names], nuisance].astype(int)
        index = np.array([names.index(c) for c in candidates])
        # |target|^2: the residual after the fixed columns are projected out.
        rss = linear["rss"] - least_squares.Projector(gram, rhs, fixed).fixed_decrease
        chosen: list[int] = []
        while len(chosen) < len(candidates):
            # With the chosen columns projected out too, adding column c lowers the
            # residual by b_c^2 / G_cc (its projected rhs and Gram diagonal).
            projector = least_squares.Projector(gram, rhs, np.r_[fixed, index[chosen]].astype(int))
            others = [j for j in range(len(candidates)) if j not in chosen]
            columns = index[others]
            g_diag = np.diag(projector.gram(columns))
            b = projector.rhs(columns)
            with np.errstate(divide="ignore", invalid="ignore"):
                gains = np.where(g_diag > 1e-12 * np.diag(gram)[columns], b ** 2 / g_diag, 0.0)
            pick = int(np.argmax(gains))
            best_rss = rss - float(gains[pick])
            if chosen and n * math.log(max(rss, 1e-300) / max(best_rss, 1e-300)) <= math.log(n):
                break
            chosen.append(others[pick])
            rss = best_rss
        chosen_names = [candidates[j] for j in chosen]
        return [c for c in candidates if c in chosen_names]

    def _solve(self, effects, names, dropped, base, max_nfev, warm=None, final_jacobian="exact") -> Fit:
        """Bounded Levenberg-Marquardt with Broyden-updated Jacobians (:func:`least_squares.solve`).

        A simulation with sensitivities costs four to eight plain ones, so the
        Jacobian is not recomputed at every iterate: the fit starts from the exact
        Jacobian columns already known (:meth:`linearisation`), takes each step with
        plain simulations only and corrects the Jacobian by Broyden's update. An
        exact Jacobian is computed again only when a step fails to lower the
        residual, and, with ``final_jacobian="exact"``, once at the solution, where
        one more Gauss-Newton step must predict no improvement: the answer is then
        the exact least-squares optimum, and the covariance ``s^2 (J^T J)^-1`` uses
        the exact Jacobian there. Converged when the Gauss-Newton step predicts a
        decrease below a hundredth of the residual variance (the parameters are
        then within about a tenth of a standard error of the optimum).
        """
        theta0 = self.start(names, base, warm)
        nuisance = self.nuisance_names()
        lower, upper = [], []
        for name in names:
            lo, hi = BOUNDS[effect_of(name)]
            lower.append(lo)
            upper.append(hi)
        for _ in nuisance:
            lower.append(-np.inf)
            upper.append(np.inf)
        lower, upper = np.array(lower), np.array(upper)
        margin = np.where(np.isfinite(upper - lower), 1e-9 * (upper - lower), 0.0)
        lower, upper = lower + margin, upper - margin
        theta = np.clip(theta0, lower, upper)
        scale = np.array([resolution(n) for n in names] + [resolution(n) for _, n in nuisance])
        start_evals = self.evaluations
        res, jac, poses, exact = self.linearisation(names, theta, base)

        def plain(x):
            r, _, pose = self.evaluate(names, x, jacobian=False, base=base)
            return r, pose

        def exact_jacobian(x):
            return self.evaluate(names, x, jacobian=True, base=base)

        # The initial position enters as a pure translation (the Jacobian does not
        # depend on it); the heading turns the whole run (its Jacobian changes over
        # degrees, not over the 0.2 deg resolution).
        jacobian_scale = np.array([resolution(n) for n in names]
                                  + [np.inf if n[-1] in "xyz" else 5 * resolution(n) for _, n in nuisance])
        solution = least_squares.solve(plain, exact_jacobian, theta, res, jac, exact, poses, lower, upper,
                                       scale, final=final_jacobian, moved_rows=len(names),
                                       max_iterations=max_nfev, jacobian_scale=jacobian_scale)
        theta, res, jac, poses, exact = solution.x, solution.res, solution.jac, solution.payload, solution.exact
        success, message = solution.success, solution.message
        n, k = len(res), len(theta)
        rss = float(res @ res)
        cov = least_squares.covariance(jac, res)
        se = np.sqrt(np.clip(np.diag(cov), 0, None))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov / np.outer(se, se)
        params: dict[str, dict[str, float]] = {e: {} for e in effects}
        stderr: dict[str, dict[str, float]] = {e: {} for e in effects}
        for name, value, error in zip(names, theta, se):
            effect, pname = name.split(".", 1)
            params[effect][pname] = float(value)
            stderr[effect][pname] = float(error)
        predictions = {pr.run.name: pose for pr, pose in zip(self.prepared, poses)}
        initial = {pr.run.name: pr.initial_pose.copy() for pr in self.prepared}
        for (r, name), value in zip(nuisance, theta[len(names):]):
            initial[self.prepared[r].run.name][POSE_CHANNELS.index(name.split(".")[1])] = value
        rmse, run_rmse = self._rmse(poses)
        fitted_names = list(names) + [f"{self.prepared[r].run.name}:{n}" for r, n in nuisance]
        return Fit(effects=list(effects), params=params, stderr=stderr, rmse=rmse, run_rmse=run_rmse,
                   bic=bic(rss, n, k), rss=rss, n=n, k=k, success=success,
                   message=message, dropped=dropped, predictions=predictions,
                   initial_poses=initial, correlation=corr, fitted_names=fitted_names,
                   evaluations=self.evaluations - start_evals, covariance=cov,
                   jacobian="exact" if exact else "chord")

    def _rmse(self, poses) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
        squares: dict[str, float] = {}
        counts: dict[str, int] = {}
        per_run: dict[str, dict[str, float]] = {}
        for pr, pose in zip(self.prepared, poses):
            errors = pose[pr.cols, pr.rows] - pr.targets
            per_run[pr.run.name] = {}
            for channel in pr.channels:
                row = POSE_CHANNELS.index(channel)
                e = errors[pr.rows == row] * display_scale(channel)
                total = float(e @ e)
                per_run[pr.run.name][channel] = math.sqrt(total / len(e)) if len(e) else float("nan")
                squares[channel] = squares.get(channel, 0.0) + total
                counts[channel] = counts.get(channel, 0) + len(e)
        rmse = {c: math.sqrt(squares[c] / counts[c]) if counts[c] else float("nan")
                for c in POSE_CHANNELS if c in squares}
        return rmse, per_run


def bic(rss: float, n: int, k: int) -> float:
    """Bayesian information criterion n ln(RSS / n) + k ln(n)."""
    return float(n * math.log(max(rss, 1e-300) / n) + k * math.log(n))


def fit_effects(runs: Sequence[Run], vehicle: Vehicle, effects: Sequence[str],
                noise: Mapping[str, float] | None = None) -> Fit:
    """Fit ``effects`` to ``runs`` on top of ``vehicle`` (see :class:`Problem`)."""
    return Problem(runs, vehicle, noise).fit(effects)


def fitted_vehicle(vehicle: Vehicle, fit: Fit) -> Vehicle:
    """``vehicle`` with the fitted effects added and the fit recorded in its file."""
    provenance = {
        "values": {f"{e}.{p}": v for e, ps in fit.params.items() for p, v in ps.items()},
        "stderr": {f"{e}.{p}": v for e, ps in fit.stderr.items() for p, v in ps.items()},
        "runs": list(fit.run_rmse),
        "rmse": fit.rmse,
    }
    return vehicle.with_effects(fit.params, fitted=provenance)
