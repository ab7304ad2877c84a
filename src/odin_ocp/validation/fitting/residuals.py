"""The residuals of a set of runs as a function of the fitted parameters, evaluated sparingly.

:class:`RunResiduals` is the evaluator every fit and screen of a diagnosis shares:
the weighted residuals ``(predicted - measured) / sigma`` of all runs at a point
(effect parameters, then the initial pose of every run as nuisance parameters),
with or without their exact Jacobian (:func:`odin_ocp.validation.fitting.sensitivities.predict`).
Points already evaluated are remembered, and the latest exact Jacobian column of
every parameter is pooled: a fit or screen that needs a Jacobian near a known
point takes it from there instead of simulating again (:meth:`RunResiduals.linearisation`).
"""

from __future__ import annotations

import math
import weakref
from contextlib import contextmanager
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ...common.blas import single_threaded_blas
from ...common.errors import OdinError
from ...model.dynamics import LAG_FLOOR, OdinModel
from ...model.thrusters import allocation_matrix
from ...model.vehicle import Vehicle
from .parameters import ATTITUDE_NUISANCE, NUISANCE_CHANNELS, START, FitSettings
from .pieces import SPLIT_WORK, SplitEvaluator, estimated_work, simulate_piece
from .sensitivities import prepare_run
from ..runs.run_file import MEASURED_CHANNELS, POSE_CHANNELS, Run, display_scale

if TYPE_CHECKING:
    from .result import Fit

_GEOMETRY_MODELS: dict[tuple, OdinModel] = {}
#: Evaluations remembered (per kind) on short runs, and the memory they may take on long ones.
MEMO_ENTRIES = 64
MEMO_BYTES = 300_000_000
#: Most measured samples (all runs, all channels) a fit takes: about 2 GB of memory at the
#: widest Jacobian a diagnosis forms.
MAX_FIT_SAMPLES = 800_000
#: The losses a fit may minimise (see :class:`RunResiduals`).
LOSSES = ("l2", "huber")
#: Huber's threshold, in units of a residual's noise: beyond it a residual weighs linearly.
HUBER_K = 3.0


def huber(res: np.ndarray, jac: np.ndarray | None, k: float = HUBER_K, overwrite: bool = False):
    """Residuals (and Jacobian) whose sum of squares is Huber's loss of ``res``.

    ``r -> sign(r) sqrt(2 k |r| - k^2)`` beyond ``k`` (identity within), the Jacobian's
    rows scaled by the derivative ``k / sqrt(2 k |r| - k^2)``. ``overwrite``: scale
    ``jac``'s rows in place (a caller's own Jacobian; a long run's is hundreds of MB,
    and copying it took a fifth of a diagnosis of sixteen runs).
    """
    size = np.abs(res)
    outer = np.flatnonzero(size > k)
    if not len(outer):
        return res, jac
    root = np.sqrt(2 * k * size[outer] - k * k)
    out = res.copy()
    out[outer] = np.sign(res[outer]) * root
    if jac is not None:
        weight = np.ones(len(res))
        weight[outer] = k / root
        # One pass over the whole matrix: on a real run's residuals most rows may be beyond k,
        # and indexing them gathers and scatters the matrix twice.
        jac = np.multiply(jac, weight[:, None], out=jac if overwrite else None)
    return out, jac


def _geometry_model(vehicle: Vehicle) -> OdinModel:
    """A model with ``vehicle``'s thruster geometry, shared by every fit of that geometry.

    The fits pass every parameter in explicitly (:attr:`RunResiduals.p_base`), and the
    compiled steps are keyed by the allocation matrix: only the geometry of the
    model matters here, and building the symbolic model again costs more than a
    simulation.
    """
    key = (np.asarray(allocation_matrix(vehicle), float).tobytes(), vehicle.user_effects)
    model = _GEOMETRY_MODELS.get(key)
    if model is None:
        model = _GEOMETRY_MODELS[key] = OdinModel(vehicle)
    return model


def _point_key(p: np.ndarray, pose0: Sequence[np.ndarray]) -> bytes:
    return p.tobytes() + b"".join(x.tobytes() for x in pose0)


def _remember(memo: dict, key: bytes, value, size: int = 64) -> None:
    memo.pop(key, None)
    memo[key] = value
    while len(memo) > size:
        memo.pop(next(iter(memo)))


def _rmse(prepared, poses) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """:meth:`RunResiduals.rmse` of the prepared runs ``prepared``."""
    squares: dict[str, float] = {}
    counts: dict[str, int] = {}
    per_run: dict[str, dict[str, float]] = {}
    for pr, pose in zip(prepared, poses):
        errors = pr.difference(pose[pr.cols, pr.rows])
        per_run[pr.run.name] = {}
        for channel in pr.channels:
            row = MEASURED_CHANNELS.index(channel)
            e = errors[pr.rows == row] * display_scale(channel)
            total = float(e @ e)
            per_run[pr.run.name][channel] = math.sqrt(total / len(e)) if len(e) else float("nan")
            squares[channel] = squares.get(channel, 0.0) + total
            counts[channel] = counts.get(channel, 0) + len(e)
    rmse = {c: math.sqrt(squares[c] / counts[c]) if counts[c] else float("nan")
            for c in MEASURED_CHANNELS if c in squares}
    return rmse, per_run


class RunResiduals:
    """Weighted residuals of ``runs`` for one vehicle, with exact Jacobians on request.

    Parameters
    ----------
    runs : sequence of Run
    vehicle : Vehicle
        The model to start from: its own effects stay in and are held fixed unless fitted.
    noise : mapping, optional
        Channel -> noise standard deviation (SI, radians), overriding
        :data:`odin_ocp.validation.runs.sensors.SENSOR_NOISE`.
    model : OdinModel, optional
        The vehicle's model, built once by the caller; by default one shared by
        every vehicle of the same thruster geometry.
    channels : sequence of str, optional
        The measured channels fitted (default: every one the runs have). A pose channel
        left out still gives each run's initial pose (the mean of its first samples,
        then not fitted): ``("p", "q", "r")`` fits the body rates of a vehicle whose
        fused attitude is not trusted, started from that attitude.
    loss : {"l2", "huber"}
        ``"huber"``: each weighted residual ``r`` enters as ``sign(r) sqrt(rho(r))`` with
        Huber's ``rho`` (``r^2`` up to :data:`HUBER_K`, then ``2 k |r| - k^2``), so that
        the least-squares machinery minimises Huber's loss: outliers (a fused-state kick,
        a model error in one window) weigh linearly, not quadratically.
    joined : bool
        Runs faster than the fit grid on the nodes a fit needs
        (:data:`~odin_ocp.validation.fitting.sensitivities.MIN_STEP`); False: every sample.
    parallel : bool
        Simulate half the runs of a large evaluation in a forked process that stays
        (:class:`~odin_ocp.validation.fitting.pieces.SplitEvaluator`): the same numbers.
    """

    def __init__(self, runs: Sequence[Run], vehicle: Vehicle, noise: Mapping[str, float] | None = None,
                 model: OdinModel | None = None, channels: Sequence[str] | None = None, loss: str = "l2",
                 joined: bool = True, parallel: bool = False):
        if not runs:
            raise OdinError("no run to fit")
        if loss not in LOSSES:
            raise OdinError(f"unknown loss '{loss}' (known: {', '.join(LOSSES)})")
        self.loss = loss
        self.parallel = parallel
        self._splitter: SplitEvaluator | None = None
        self.runs = list(runs)
        self.vehicle = vehicle
        self.model = model if model is not None else _geometry_model(vehicle)
        #: How each of the model's effects is fitted.
        self.settings = FitSettings(self.model, vehicle)
        self._index = self.model.index
        self.prepared = [prepare_run(run, vehicle, noise, channels, joined) for run in self.runs]
        if self.n_residuals > MAX_FIT_SAMPLES:
            raise OdinError(f"run(s) {self.names}: {self.n_residuals:,} measured samples; a fit takes at most "
                            f"{MAX_FIT_SAMPLES:,} (about 2 GB of memory): shorten the runs or thin the "
                            f"fastest channels")
        self.p_base = vehicle.parameter_vector()
        #: Simulations with sensitivities, and plain simulations, run so far.
        self.evaluations = 0
        self.plain_evaluations = 0
        # Exact evaluations (residuals, Jacobian columns) and plain ones, by point.
        self._exact: dict[bytes, dict] = {}
        self._plain: dict[bytes, tuple] = {}
        #: The latest exact Jacobian column of every parameter (any point): the
        #: starting Jacobian of the quasi-Newton fits (see :meth:`linearisation`).
        self._pool: dict[str, np.ndarray] = {}
        self._pool_nuisance: np.ndarray | None = None

    @property
    def simulations(self) -> int:
        """Every simulation of the runs so far, with and without sensitivities."""
        return self.evaluations + self.plain_evaluations

    def checkpoint(self) -> tuple:
        """The evaluations remembered and the Jacobian columns pooled now (see :meth:`restore`)."""
        return dict(self._exact), dict(self._plain), dict(self._pool), self._pool_nuisance

    def restore(self, state: tuple) -> None:
        """Back to a :meth:`checkpoint`: a fit started now starts from the same Jacobian as then,
        whatever ran since (fits run in any order, or in two processes, give the same numbers)."""
        exact, plain, pool, nuisance = state
        self._exact, self._plain, self._pool, self._pool_nuisance = dict(exact), dict(plain), dict(pool), nuisance

    @contextmanager
    def one_process(self):
        """Every run simulated in this process while inside (for work already dealt to two processes)."""
        parallel, self.parallel = self.parallel, False
        try:
            yield
        finally:
            self.parallel = parallel

    def forget_plain(self) -> None:
        """Drop the remembered plain evaluations (finite-difference checks need fresh ones)."""
        self._plain.clear()

    @property
    def n_residuals(self) -> int:
        return sum(pr.n_residuals for pr in self.prepared)

    @property
    def names(self) -> str:
        return ", ".join(f"'{r.name}'" for r in self.runs)

    # -- parameter vector layout: effect parameters, then the initial pose of each run
    def nuisance_names(self) -> list[tuple[int, str]]:
        """(run index, ``initial.<channel>``) of every nuisance parameter.

        The initial position and attitude of each run are fitted. Roll and pitch are
        fitted too, not taken from the first (noisy) samples: on a vehicle without
        linear roll damping and with a Munk moment (the BlueROV2), a 0.04 deg start
        error rings on and grows to most of a degree of model roll error.
        """
        return [(r, f"initial.{c}") for r, pr in enumerate(self.prepared)
                for c in pr.channels if c in NUISANCE_CHANNELS]

    def unpack(self, effect_names, theta, base):
        """Parameter vector and initial poses of every run at ``theta``."""
        p = self.p_base.copy()
        for name, value in (base or {}).items():
            p[self._index[name]] = value
        for name, value in zip(effect_names, theta[:len(effect_names)]):
            p[self._index[name]] = value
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
        p, pose0 = self.unpack(effect_names, theta, base)
        nuisance = self.nuisance_names()
        n_eff = len(effect_names)
        # The Jacobian column of a parameter does not depend on which others are
        # fitted: a point already evaluated (the identifiability screen, the end of
        # a fit) is reused instead of simulated again.
        key = _point_key(p, pose0)
        memo = self._exact.get(key)
        if memo is not None and (not jacobian or all(n in memo["columns"] for n in effect_names)):
            jac = None
            if jacobian:
                jac = np.column_stack([memo["columns"][n] for n in effect_names] + [memo["nuisance"]])
            return memo["res"], jac, memo["poses"]
        if not jacobian and key in self._plain:
            res, poses = self._plain[key]
            return res, None, poses
        # One matrix filled piece by piece (stacking the pieces' blocks copied it once more), in
        # the column order the least squares keep it in (:func:`~.least_squares.solve`).
        full = np.zeros((self.n_residuals, len(theta)), order="F") if jacobian else None
        offsets = np.concatenate([[0], np.cumsum([pr.n_residuals for pr in self.prepared])]).astype(int)
        owns: list[list[tuple[int, str]]] = [[] for _ in self.prepared]
        for j, (r, name) in enumerate(nuisance):
            owns[r].append((n_eff + j, name.split(".")[1]))
        if jacobian:
            self.evaluations += len(self.prepared)
        else:
            self.plain_evaluations += len(self.prepared)
        split = self._split(n_eff + len(ATTITUDE_NUISANCE) if jacobian else 0)
        if split is not None:
            poses, residuals = split.evaluate(p, pose0, effect_names, owns, full, offsets)
        else:
            poses, residuals = [], []
            for r, pr in enumerate(self.prepared):
                pose, residual = simulate_piece(self.model, pr, p, pose0[r], effect_names, owns[r],
                                                full[offsets[r]:offsets[r + 1]] if jacobian else None)
                poses.append(pose)
                residuals.append(residual)
        res = np.concatenate(residuals)
        if not np.all(np.isfinite(res)):
            res = np.where(np.isfinite(res), res, 1e6)
        jac = full
        if self.loss == "huber":
            res, jac = huber(res, jac, overwrite=True)
        if jacobian:
            columns = {n: jac[:, j] for j, n in enumerate(effect_names)}
            _remember(self._exact, key, {"res": res, "poses": poses, "nuisance": jac[:, n_eff:],
                                         "columns": columns}, self._memo_size(jac.shape[1]))
            # Copies: a view would keep the whole Jacobian of that point alive.
            self._pool.update({n: c.copy() for n, c in columns.items()})
            self._pool_nuisance = jac[:, n_eff:]
        else:
            _remember(self._plain, key, (res, poses), self._memo_size(0))
        return res, jac, poses

    def _split(self, directions: int) -> SplitEvaluator | None:
        """The two-process evaluator when parallel and worth it (made at the first such evaluation)."""
        if not self.parallel or estimated_work(self.prepared, directions) < SPLIT_WORK:
            return None
        if self._splitter is None:
            self._splitter = SplitEvaluator(self.model, self.prepared)
            weakref.finalize(self, self._splitter.close)
        if not self._splitter.forked:
            self.parallel = False  # no fork here (or the child died): one process from now on
            return None
        return self._splitter

    def _memo_size(self, columns: int) -> int:
        """How many evaluations with ``columns`` Jacobian columns the memory budget keeps.

        Short runs keep :data:`MEMO_ENTRIES` (the fits revisit points often); a long
        run's Jacobian is hundreds of MB, so fewer are kept within :data:`MEMO_BYTES`.
        """
        samples = sum(len(pr.run.time) for pr in self.prepared)
        entry = 8 * (self.n_residuals * (1 + columns) + samples * 12)
        return int(max(2, min(MEMO_ENTRIES, MEMO_BYTES // max(entry, 1))))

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
        p, pose0 = self.unpack(effect_names, theta, base)
        memo = self._exact.get(_point_key(p, pose0))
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
        for effect in self.settings.check(effects):
            # Parameters started away from neutral (the lag) move the point: not primed.
            names += [n for n in self.settings.fit_parameters(effect) if n not in names and n not in START]
        with single_threaded_blas():
            self.evaluate(names, self.start(names, warm=warm))

    def start(self, effect_names: Sequence[str], base: Mapping[str, float] | None = None,
              warm: "Fit | None" = None) -> np.ndarray:
        """Starting point: ``warm``'s values where it has them, else the vehicle's (or START)."""
        known = warm.values() if warm is not None else {}
        values = []
        for name in effect_names:
            value = known.get(name, (base or {}).get(name, self.p_base[self._index[name]]))
            if name in START and value <= LAG_FLOOR:
                value = START[name]
            values.append(value)
        nuisance = []
        for r, n in self.nuisance_names():
            pr = self.prepared[r]
            pose = warm.initial_poses.get(pr.run.name, pr.initial_pose) if warm is not None else pr.initial_pose
            nuisance.append(pose[POSE_CHANNELS.index(n.split(".")[1])])
        return np.array(values + nuisance, float)


    def rmse(self, poses) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
        """RMSE per channel over all runs and per run (m, deg) of predicted ``poses``."""
        return _rmse(self.prepared, poses)

    def fit_percent(self, poses) -> dict[str, float]:
        """MATLAB ``compare``'s fit % per channel over all runs: 100 (1 - |y - yhat| / |y - mean(y)|).

        Each run's own mean is the reference of its samples (one run: exactly MATLAB's).
        A channel that never moves has no fit % (NaN).
        """
        errors: dict[str, float] = {}
        spread: dict[str, float] = {}
        for pr, pose in zip(self.prepared, poses):
            difference = pr.difference(pose[pr.cols, pr.rows])
            for channel in pr.channels:
                mine = pr.rows == MEASURED_CHANNELS.index(channel)
                if not mine.any():
                    continue
                y = pr.targets[mine]
                errors[channel] = errors.get(channel, 0.0) + float(difference[mine] @ difference[mine])
                spread[channel] = spread.get(channel, 0.0) + float(np.sum((y - y.mean()) ** 2))
        return {c: 100.0 * (1.0 - math.sqrt(errors[c] / spread[c])) if spread[c] > 1e-18 else float("nan")
                for c in MEASURED_CHANNELS if c in errors}

