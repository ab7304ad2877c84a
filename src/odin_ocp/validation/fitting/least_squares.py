"""Bounded nonlinear least squares for costly residuals: Levenberg-Marquardt on Broyden Jacobians.

A fit's residual is a simulation of the runs; its exact Jacobian is a simulation
with forward sensitivities, four to eight times dearer. :func:`solve` therefore
takes each step with plain residual evaluations and keeps the Jacobian current
by Broyden's rank-one secant update, recomputing the exact one only when a step
fails, and (on request) once at the solution, where the covariance is formed.

The fits have thousands of residuals and at most a few tens of parameters: every
linear-algebra step works on the Gram matrix ``J^T J`` (k x k), not on ``J``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.linalg.blas import dger

#: Convergence: the Gauss-Newton step predicts a decrease of the residual sum of
#: squares below this fraction of the residual variance ``max(1, RSS / (n - k))``
#: (the parameters are then within about a tenth of a standard error of the optimum).
TOLERANCE = 1e-2
#: Convergence of :func:`polish`: the parameters within about a millionth of a
#: standard error of the optimum, so that two fits from different starts agree to
#: far better than 1e-6 relative.
POLISH_TOLERANCE = 1e-12
#: Why a fit stopped on a residual or Jacobian beyond floating point.
OVERFLOW = "the residuals or their Jacobian overflowed"
#: A Jacobian computed exactly stands for the exact one while the variables stay
#: within this fraction of their scales of where it was computed (Broyden-updated).
FRESH = 0.2


@dataclass
class LeastSquaresSolution:
    """Result of :func:`solve`.

    Attributes
    ----------
    x : numpy.ndarray
        Solution.
    res : numpy.ndarray
        Residuals at ``x``.
    jac : numpy.ndarray
        Jacobian the covariance is to be formed from.
    exact : bool
        Whether ``jac`` is the exact Jacobian at ``x``, or one computed exactly within
        :data:`FRESH` of each variable's scale of ``x`` and Broyden-updated since.
    payload : object
        What the residual function returned with the residuals at ``x``.
    success : bool
    message : str
    """

    x: np.ndarray
    res: np.ndarray
    jac: np.ndarray
    exact: bool
    payload: object
    success: bool
    message: str


#: The earlier name (the API's :class:`odin_ocp.Solution` is a solved minimum-time problem).
Solution = LeastSquaresSolution


def bounded_step(gram: np.ndarray, gradient: np.ndarray, room_below: np.ndarray,
                 room_above: np.ndarray, damping: float = 0.0) -> np.ndarray:
    """Minimiser of ``s^T G s + 2 g^T s + damping s^T diag(G) s`` with ``-room_below <= s <= room_above``.

    ``G = J^T J`` and ``g = J^T r`` of the linearised residual ``r + J s``. A
    variable whose step would cross its bound is held on it and the others are
    solved for again (an active set built in one pass). Rank-deficient directions
    get no step (minimum-norm solution).
    """
    k = len(gradient)
    diagonal = np.maximum(np.diag(gram), 1e-300)
    # Most steps touch no bound: one solve.
    step = _psd_solve(gram + damping * np.diag(diagonal) if damping > 0 else gram, -gradient)
    if np.all(step >= -room_below) and np.all(step <= room_above):
        return step
    step = np.zeros(k)
    free = np.ones(k, bool)
    for _ in range(k + 1):
        if not free.any():
            return step
        sub = gram[np.ix_(free, free)] + damping * np.diag(diagonal[free])
        rhs = -(gradient[free] + gram[np.ix_(free, ~free)] @ step[~free])
        trial = step.copy()
        trial[free] = _psd_solve(sub, rhs)
        below = free & (trial < -room_below)
        above = free & (trial > room_above)
        if not (below.any() or above.any()):
            return trial
        step[below] = -room_below[below]
        step[above] = room_above[above]
        free &= ~(below | above)
    return step


def _psd_solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """A solution of a symmetric positive semi-definite system (minimum norm in Jacobi-scaled variables)."""
    d = np.sqrt(np.maximum(matrix.diagonal(), 1e-300))
    scaled = matrix / d[:, None] / d[None, :]
    try:
        factor = np.linalg.cholesky(scaled)
        if factor.diagonal().min() ** 2 > 1e-10:
            return np.linalg.solve(scaled, rhs / d) / d
    except np.linalg.LinAlgError:
        pass
    return pinv_psd(matrix) @ rhs


def solve(residual: Callable[[np.ndarray], tuple[np.ndarray, object]],
          jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, object]],
          x0: np.ndarray, res0: np.ndarray, jac0: np.ndarray, exact0: bool, payload0: object,
          lower: np.ndarray, upper: np.ndarray, scale: np.ndarray, final: str = "exact",
          moved_rows: int | None = None, max_iterations: int = 40,
          jacobian_scale: np.ndarray | None = None) -> LeastSquaresSolution:
    """Minimise ``|r(x)|^2`` within ``lower <= x <= upper``.

    Parameters
    ----------
    residual : callable
        ``residual(x) -> (r, payload)``: a plain evaluation.
    jacobian : callable
        ``jacobian(x) -> (r, J, payload)``: an exact evaluation.
    x0, res0, jac0, exact0, payload0
        The start, its residuals, a Jacobian there (exact or not, says ``exact0``)
        and the residual function's payload.
    lower, upper : numpy.ndarray
        Bounds (infinite for none); ``x0`` must lie within them.
    scale : numpy.ndarray
        Typical size of each variable's change (steps and damping are scaled by it).
    final : {"exact", "moved", "chord"}
        The Jacobian at the solution: always exact; exact only when one of the first
        ``moved_rows`` variables moved by more than half its ``scale`` from ``x0``
        (else the starting Jacobian, equal to first order); or the Broyden one.
    jacobian_scale : numpy.ndarray, optional
        How far each variable moves before the Jacobian changes appreciably (default
        ``scale``; infinite for a variable the Jacobian does not depend on).

    Notes
    -----
    An exact Jacobian is computed when a step on a Broyden Jacobian fails or gains
    less than a quarter of what it predicted; on an exact Jacobian a failed step is
    retried with Levenberg-Marquardt damping (on Marquardt's diagonal), four times
    larger per failure.
    """
    x, res, payload = x0.copy(), res0, payload0
    # The Jacobian is kept in scaled variables (column j times scale[j]), Fortran
    # order for the in-place rank-one updates.
    scaled = np.asfortranarray(jac0 * scale)
    # J^T J, kept through the rank-one updates (a product of the whole Jacobian each
    # iteration was a fifth of a diagnosis of sixteen long runs); formed anew with each
    # exact Jacobian.
    gram = _gram(scaled)
    anchor = x0.copy() if exact0 else None
    reach = FRESH * (scale if jacobian_scale is None else np.asarray(jacobian_scale, float))
    n_moved = len(x) if moved_rows is None else moved_rows
    rss = float(res @ res)
    damping = 0.0

    def refresh():
        nonlocal res, scaled, gram, payload, anchor, rss, damping
        res, jac, payload = jacobian(x)
        scaled = np.asfortranarray(jac * scale)
        gram = _gram(scaled)
        anchor, rss, damping = x.copy(), float(res @ res), 0.0

    def fresh() -> bool:
        # Exact where it was computed, and Broyden-updated since over less than a fifth
        # of each variable's scale (Jacobians change over the scale, not over the
        # standard error): it stands for the exact Jacobian here.
        return anchor is not None and bool(np.all(np.abs(x - anchor) <= reach))

    for _ in range(max(max_iterations, 1)):
        tolerance = TOLERANCE * max(1.0, rss / max(len(res) - len(x), 1))
        with np.errstate(over="ignore", invalid="ignore"):
            gradient = scaled.T @ res
        if not (np.all(np.isfinite(gram)) and np.all(np.isfinite(gradient))):
            # Never a result from an overflow: the caller says which fit stopped.
            return LeastSquaresSolution(x, res, scaled / scale, False, payload, False, OVERFLOW)
        room = ((x - lower) / scale, (upper - x) / scale)
        scaled_step = bounded_step(gram, gradient, *room, damping)
        predicted = -float(2 * gradient @ scaled_step + scaled_step @ gram @ scaled_step)
        current = fresh()
        if predicted <= tolerance and damping > 0:
            # The full step failed and a shorter one would gain nothing: on a
            # Broyden Jacobian, compute the exact one; on the exact one, this is the
            # optimum (to rounding).
            if not current:
                refresh()
                continue
            return LeastSquaresSolution(x, res, scaled / scale, True, payload, True,
                            "converged: no step lowers the residual further")
        if predicted <= tolerance:
            moved = n_moved > 0 and float(np.max(np.abs(x - x0)[:n_moved] / scale[:n_moved])) > 0.5
            if not current and (final == "exact" or final == "moved" and moved):
                refresh()
                continue
            return LeastSquaresSolution(x, res, scaled / scale, current, payload, True,
                            "converged: the Gauss-Newton step predicts no further decrease")
        trial = x + scaled_step * scale
        res_trial, payload_trial = residual(trial)
        with np.errstate(over="ignore", invalid="ignore"):  # a wild trial step: rejected below as inf
            rss_trial = float(res_trial @ res_trial)
        if not math.isfinite(rss_trial):
            rss_trial = math.inf
        if rss_trial < rss:
            # Broyden's update: the new Jacobian maps the step onto the residual change.
            secant = res_trial - res - scaled @ scaled_step
            # (J + c s^T)^T (J + c s^T) = J^T J + g s^T + s g^T + |c|^2 s s^T, g = J^T c.
            change = secant / float(scaled_step @ scaled_step)
            with np.errstate(over="ignore", invalid="ignore"):
                cross = np.outer(scaled.T @ change, scaled_step)
                gram = gram + cross + cross.T + float(change @ change) * np.outer(scaled_step, scaled_step)
            scaled = dger(1.0, change, scaled_step, a=scaled, overwrite_a=True)
            poor = not current and rss - rss_trial < 0.25 * predicted
            x, res, rss, payload = trial, res_trial, rss_trial, payload_trial
            damping = damping / 4 if damping > 1e-3 else 0.0
            if poor:
                # A Broyden Jacobian that predicted the step this badly will not
                # converge fast: an exact one will.
                refresh()
        elif not current:
            refresh()
        else:
            damping = max(4 * damping, 1.0)
    return LeastSquaresSolution(x, res, scaled / scale, fresh(), payload, False, "iteration limit reached")


def _gram(scaled: np.ndarray) -> np.ndarray:
    """``J^T J`` of a scaled Jacobian (inf or NaN where it overflows: the caller checks)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return scaled.T @ scaled


def polish(jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, object]], x0: np.ndarray,
           lower: np.ndarray, upper: np.ndarray, scale: np.ndarray, max_iterations: int = 8,
           start: tuple[np.ndarray, np.ndarray, object] | None = None) -> LeastSquaresSolution:
    """Gauss-Newton on exact Jacobians from a converged ``x0`` to :data:`POLISH_TOLERANCE`.

    :func:`solve` stops within about a tenth of a standard error of the optimum, where
    it stops depending on where it started; a model reported by two commands (the
    final model of a diagnosis, the same effects fitted by ``fit``) is polished from
    there so that both give the optimum itself, and the covariance of the exact
    Jacobian at it. Each iteration costs one evaluation with sensitivities; from a
    converged start two or three suffice (``start``: the residuals, exact Jacobian and
    payload at ``x0`` when already known). ``success`` is False when the tolerance was
    not reached (the best point is returned).
    """
    x = np.array(x0, float)
    res, jac, payload = start if start is not None else jacobian(x)
    rss = float(res @ res)
    damping = 0.0
    for _ in range(max(max_iterations, 1)):
        variance = max(1.0, rss / max(len(res) - len(x), 1))
        with np.errstate(over="ignore", invalid="ignore"):
            scaled = jac * scale
            gram, gradient = scaled.T @ scaled, scaled.T @ res
        if not (np.all(np.isfinite(gram)) and np.all(np.isfinite(gradient))):
            return LeastSquaresSolution(x, res, jac, True, payload, False, OVERFLOW)
        step = bounded_step(gram, gradient, (x - lower) / scale, (upper - x) / scale, damping)
        predicted = -float(2 * gradient @ step + step @ gram @ step)
        if predicted <= POLISH_TOLERANCE * variance:
            return LeastSquaresSolution(x, res, jac, True, payload, True, "converged: polished to the optimum")
        trial = np.clip(x + step * scale, lower, upper)
        res_trial, jac_trial, payload_trial = jacobian(trial)
        with np.errstate(over="ignore", invalid="ignore"):
            rss_trial = float(res_trial @ res_trial)
        if math.isfinite(rss_trial) and rss_trial < rss:
            x, res, jac, payload, rss = trial, res_trial, jac_trial, payload_trial, rss_trial
            damping = damping / 4 if damping > 1e-3 else 0.0
        elif damping > 0 and predicted <= TOLERANCE * variance:
            # Even a damped step gains nothing: the optimum to rounding.
            return LeastSquaresSolution(x, res, jac, True, payload, True, "converged: polished to rounding")
        else:
            damping = max(4 * damping, 1.0)
    return LeastSquaresSolution(x, res, jac, True, payload, False, "polish: iteration limit reached")


def covariance(jac: np.ndarray, res: np.ndarray) -> np.ndarray:
    """``s^2 (J^T J)^-1`` with ``s^2 = RSS / (n - k)`` (pseudo-inverse when singular)."""
    n, k = jac.shape
    s2 = float(res @ res) / max(n - k, 1)
    gram = jac.T @ jac
    if not (math.isfinite(s2) and np.all(np.isfinite(gram))):
        return np.full((k, k), np.nan)  # an overflowed fit: no standard errors
    try:
        return s2 * np.linalg.inv(gram)
    except np.linalg.LinAlgError:
        return s2 * np.linalg.pinv(gram)


class Projector:
    """Least squares on Gram matrices with some columns always in (projected out once).

    Parameters
    ----------
    gram, rhs : numpy.ndarray
        ``J^T J`` and ``J^T r`` of every column.
    fixed : numpy.ndarray
        Indices of the columns always fitted (nuisance, accepted effects).
    """

    def __init__(self, gram: np.ndarray, rhs: np.ndarray, fixed: np.ndarray):
        self.full_gram, self.full_rhs = gram, rhs
        self.fixed = np.asarray(fixed, int)
        if len(self.fixed):
            self._inverse = pinv_psd(gram[np.ix_(self.fixed, self.fixed)])
            #: Decrease of the residual sum of squares the fixed columns alone give.
            self.fixed_decrease = float(rhs[self.fixed] @ self._inverse @ rhs[self.fixed])
        else:
            self._inverse = np.zeros((0, 0))
            self.fixed_decrease = 0.0

    def gram(self, free: np.ndarray) -> np.ndarray:
        """Gram matrix of the ``free`` columns after the fixed ones are projected out."""
        g_ff = self.full_gram[np.ix_(free, free)]
        if not len(self.fixed):
            return g_ff
        g_xf = self.full_gram[np.ix_(self.fixed, free)]
        return g_ff - g_xf.T @ self._inverse @ g_xf

    def rhs(self, free: np.ndarray) -> np.ndarray:
        """``C^T r`` of the ``free`` columns, both with the fixed columns projected out."""
        if not len(self.fixed):
            return self.full_rhs[free]
        g_xf = self.full_gram[np.ix_(self.fixed, free)]
        return self.full_rhs[free] - g_xf.T @ self._inverse @ self.full_rhs[self.fixed]

    def decrease(self, free: np.ndarray) -> float:
        """Further decrease of the residual sum of squares when the ``free`` columns are added."""
        b = self.rhs(free)
        return float(b @ pinv_psd(self.gram(free)) @ b)


def pinv_psd(matrix: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive semi-definite (Gram) matrix, generalised when singular.

    A well-conditioned matrix (the usual case) is inverted once its Cholesky factor has
    shown it definite; a near-singular one gets the pseudo-inverse of its Jacobi-scaled
    form (eigenvalues below ``1e-12`` of the largest dropped), a generalised inverse: the
    least-squares fits and projections it gives are those of the Moore-Penrose inverse.
    """
    if matrix.size == 0:
        return np.zeros_like(matrix)
    d = np.sqrt(np.maximum(np.diag(matrix), 1e-300))
    scaled = matrix / np.outer(d, d)
    try:
        factor = np.linalg.cholesky(scaled)
        if np.min(np.diag(factor)) ** 2 > 1e-10:
            return np.linalg.inv(scaled) / np.outer(d, d)
    except np.linalg.LinAlgError:
        pass
    values, vectors = np.linalg.eigh(scaled)
    keep = values > max(values[-1], 0.0) * 1e-12
    inverse = (vectors[:, keep] / values[keep]) @ vectors[:, keep].T
    return inverse / np.outer(d, d)


def pivoted_cholesky(gram: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal of ``R`` and the pivot order of a pivoted QR of ``J``, from ``G = J^T J``.

    The column with the largest remaining norm is taken first, as LAPACK's
    ``geqp3`` does; ``|R_ii|`` is the norm of the pivot column after the earlier
    ones are projected out.
    """
    schur = np.array(gram, float, copy=True)
    k = len(schur)
    order = list(range(k))
    diag_r = np.zeros(k)
    for i in range(k):
        remaining = np.diag(schur)[i:]
        j = i + int(np.argmax(remaining))
        if j != i:
            schur[[i, j], :] = schur[[j, i], :]
            schur[:, [i, j]] = schur[:, [j, i]]
            order[i], order[j] = order[j], order[i]
        pivot = schur[i, i]
        if pivot <= 0:
            break
        diag_r[i] = math.sqrt(pivot)
        column = schur[i + 1:, i] / pivot
        schur[i + 1:, i + 1:] -= np.outer(column, schur[i, i + 1:])
        schur[i + 1:, i] = 0.0
        schur[i, i + 1:] = 0.0
    return diag_r, np.array(order)
