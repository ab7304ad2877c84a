"""The fit's distribution of a fitted vehicle: the last ``fitted:`` record of its file.

``odin-ocp fit`` appends to the vehicle file's ``fitted:`` list one record per fit, with the
fitted ``values``, their ``stderr`` and their ``correlation`` (by full parameter name,
docs/spec.md section 10; effect parameters such as ``current.cx`` and grey-box vehicle
parameters such as ``drag.linear.surge`` alike). The covariance is
``stderr_i stderr_j correlation_ij``. :func:`fitted_distribution` reads the newest record
as the Gaussian the fit estimated: its mean is the vehicle's own value of each parameter
(what the fit wrote), its covariance that one. A record without ``correlation`` (written
before it was recorded) gives independent parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..common.errors import VehicleFileError


@dataclass(frozen=True)
class FittedDistribution:
    """The Gaussian a fit estimated for its parameters.

    Attributes
    ----------
    names : tuple of str
        Full parameter names (docs/spec.md section 10), the order of every array.
    mean : numpy.ndarray (k,)
        The vehicle's values of those parameters.
    stderr : numpy.ndarray (k,)
    correlation : numpy.ndarray (k, k)
    """

    names: tuple[str, ...]
    mean: np.ndarray
    stderr: np.ndarray
    correlation: np.ndarray

    @property
    def covariance(self) -> np.ndarray:
        """``stderr_i stderr_j correlation_ij``."""
        return self.correlation * np.outer(self.stderr, self.stderr)

    def square_root(self) -> np.ndarray:
        """``L`` with ``L L^T`` = the covariance, from the correlation's eigenvectors (scale free;
        a correlation that is not positive semi-definite by round-off is clipped at zero)."""
        values, vectors = np.linalg.eigh(self.correlation)
        return self.stderr[:, None] * (vectors * np.sqrt(np.clip(values, 0.0, None)))

    def sample(self, n: int, seed: int) -> np.ndarray:
        """``n`` parameter samples (n, k), standard normals of ``numpy.random.default_rng(seed)``
        through :meth:`square_root`: a zero standard error keeps its parameter exactly at its mean."""
        normals = np.random.default_rng(seed).standard_normal((int(n), len(self.names)))
        return self.mean + normals @ self.square_root().T


def fitted_distribution(vehicle) -> FittedDistribution:
    """The distribution of the newest ``fitted:`` record of ``vehicle``'s file.

    Raises
    ------
    VehicleFileError
        The file has no ``fitted:`` record with standard errors, or a record names a parameter
        the vehicle's model does not have or holds a number that is not finite.
    """
    where = vehicle.source or "<vehicle>"
    history = vehicle.document.get("fitted")
    record = history[-1] if isinstance(history, list) and history else history
    if not isinstance(record, dict) or not isinstance(record.get("stderr"), dict) or not record["stderr"]:
        raise VehicleFileError(f"{where}: field 'fitted' has no fit with standard errors: --uncertainty "
                               f"needs a vehicle file written by odin-ocp fit")
    names = tuple(record["stderr"])
    index = {n: i for i, n in enumerate(vehicle.parameter_names)}
    vector = vehicle.parameter_vector()
    for name in names:
        if name not in index:
            raise VehicleFileError(f"{where}: field 'fitted.stderr.{name}' is not a parameter of the vehicle's "
                                   f"model (docs/spec.md section 10)")
    stderr = np.array([_finite(record["stderr"][n], f"{where}: field 'fitted.stderr.{n}'") for n in names])
    if np.any(stderr < 0):
        raise VehicleFileError(f"{where}: field 'fitted.stderr': a standard error is negative")
    correlation = np.eye(len(names))
    table = record.get("correlation") or {}
    if not isinstance(table, dict):
        raise VehicleFileError(f"{where}: field 'fitted.correlation' must map parameter names to rows")
    for i, a in enumerate(names):
        row = table.get(a) or {}
        for j, b in enumerate(names):
            if i != j and b in row:
                correlation[i, j] = _finite(row[b], f"{where}: field 'fitted.correlation.{a}.{b}'")
    if np.any(np.abs(correlation) > 1 + 1e-9) or not np.allclose(correlation, correlation.T, atol=1e-9):
        raise VehicleFileError(f"{where}: field 'fitted.correlation' is not a symmetric matrix within [-1, 1]")
    mean = np.array([vector[index[n]] for n in names])
    return FittedDistribution(names, mean, stderr, (correlation + correlation.T) / 2)


def _finite(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise VehicleFileError(f"{what} must be a finite number, got {value!r}")
    return float(value)


__all__ = ["FittedDistribution", "fitted_distribution"]
