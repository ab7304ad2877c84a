"""The result of one weighted least-squares fit of effects to runs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np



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
        Channel -> RMSE over all runs (m, deg, m/s, deg/s).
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
        lower the BIC (see :func:`odin_ocp.validation.fitting.screening.sparse_subset`).
    predictions : dict
        Run name -> (n_samples, 6) predicted pose.
    initial_poses : dict
        Run name -> fitted initial pose (6,).
    fitted_names, covariance, correlation
        Every fitted parameter (``run:initial.x`` for the nuisance ones), their
        covariance and correlation matrices.
    evaluations : int
        Simulations with sensitivities the fit ran.
    parameters : dict
        Full name of every fitted effect parameter -> (effect, short name, neutral value).
    jacobian : str
        ``"exact"``: the covariance uses the exact Jacobian at the solution;
        ``"chord"``: the quasi-Newton one (see :meth:`odin_ocp.validation.fitting.effect_fitter.EffectFitter.fit`).
    fit_percent : dict
        Channel -> MATLAB ``compare``'s fit % over all runs (docs/spec.md section 7).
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
    parameters: dict[str, tuple[str, str, float]] = field(default_factory=dict)
    fit_percent: dict[str, float] = field(default_factory=dict)

    @property
    def position_rmse(self) -> float:
        """RMS of the 3-D position error (the measured position channels), m."""
        return position_rmse(self.rmse)

    def values(self) -> dict[str, float]:
        """Fitted effect parameters by full name (``current.cx``)."""
        return {name: self.params[effect][short] for name, (effect, short, _) in self.parameters.items()}

    def parameter_correlation(self) -> dict[str, dict[str, float]]:
        """Correlations of the fitted effect and vehicle parameters by full name (the nuisance
        initial poses marginalised out: the submatrix), as the ``fitted:`` record holds them."""
        names = list(self.parameters)
        if self.covariance is None or not names:
            return {}
        index = [self.fitted_names.index(n) for n in names]
        cov = np.asarray(self.covariance, float)[np.ix_(index, index)]
        se = np.sqrt(np.clip(np.diag(cov), 0, None))
        with np.errstate(all="ignore"):
            corr = np.where(np.outer(se, se) > 0, cov / np.outer(se, se), 0.0)
        np.fill_diagonal(corr, 1.0)
        corr = np.clip((corr + corr.T) / 2, -1.0, 1.0)
        return {a: {b: float(corr[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}

    def wald(self, effects: Sequence[str] | None = None) -> float:
        """Wald statistic of the fitted parameters of ``effects`` (default: all) against neutral."""
        names = [n for n in self.fitted_names
                 if ":" not in n and (effects is None or self.parameters[n][0] in effects)]
        if not names or self.covariance is None:
            return 0.0
        index = [self.fitted_names.index(n) for n in names]
        cov = self.covariance[np.ix_(index, index)]
        values = self.values()
        delta = np.array([values[n] - self.parameters[n][2] for n in names])
        try:
            return float(delta @ np.linalg.solve(cov, delta))
        except np.linalg.LinAlgError:
            return 0.0

    def n_fitted(self, effects: Sequence[str]) -> int:
        """Number of fitted parameters of ``effects``."""
        return sum(1 for n in self.fitted_names if ":" not in n and self.parameters[n][0] in effects)


def position_rmse(rmse: Mapping[str, float]) -> float:
    """sqrt of the sum of the squared x, y, z RMSE present (3-D position error), m."""
    present = [rmse[c] ** 2 for c in ("x", "y", "z") if c in rmse]
    return float(math.sqrt(sum(present))) if present else float("nan")



def bic(rss: float, n: int, k: int) -> float:
    """Bayesian information criterion n ln(RSS / n) + k ln(n)."""
    return float(n * math.log(max(rss, 1e-300) / n) + k * math.log(n))

