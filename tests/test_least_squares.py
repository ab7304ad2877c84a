"""The Broyden Levenberg-Marquardt solver and its Gram-matrix linear algebra."""

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import least_squares as scipy_least_squares

from odin_ocp.validation.fitting import least_squares


def exponential_problem(seed=0, noise=0.05):
    """y = a exp(-b t) + c sampled with noise: a classic nonlinear least-squares fit."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 4, 200)
    truth = np.array([2.0, 1.3, 0.5])
    y = truth[0] * np.exp(-truth[1] * t) + truth[2] + noise * rng.standard_normal(len(t))
    counts = {"plain": 0, "exact": 0}

    def residual(x):
        counts["plain"] += 1
        return (x[0] * np.exp(-x[1] * t) + x[2] - y) / noise, None

    def jacobian(x):
        counts["exact"] += 1
        e = np.exp(-x[1] * t)
        return (residual(x)[0], np.column_stack([e, -x[0] * t * e, np.ones_like(t)]) / noise, None)

    return residual, jacobian, counts, truth


def test_bounded_step_solves_the_quadratic_and_respects_active_bounds():
    rng = np.random.default_rng(3)
    jac = rng.standard_normal((50, 4))
    res = rng.standard_normal(50)
    gram, gradient = jac.T @ jac, jac.T @ res
    free = least_squares.bounded_step(gram, gradient, np.full(4, np.inf), np.full(4, np.inf))
    np.testing.assert_allclose(free, np.linalg.lstsq(jac, -res, rcond=None)[0], atol=1e-12)
    # A bound that cuts the free step: the variable sits on it and the rest is optimal.
    room = np.full(4, np.inf)
    j = int(np.argmax(np.abs(free)))
    room[j] = abs(free[j]) / 4
    step = least_squares.bounded_step(gram, gradient, room, room)
    assert step[j] == pytest.approx(np.sign(free[j]) * room[j])
    others = [i for i in range(4) if i != j]
    expected = np.linalg.lstsq(jac[:, others], -(res + jac[:, j] * step[j]), rcond=None)[0]
    np.testing.assert_allclose(step[others], expected, atol=1e-12)


def test_solver_reaches_the_least_squares_optimum_with_few_exact_jacobians():
    residual, jacobian, counts, _ = exponential_problem()
    x0 = np.array([1.0, 0.5, 0.0])
    res0, jac0, _ = jacobian(x0)
    solution = least_squares.solve(residual, jacobian, x0, res0, jac0, True, None,
                                   np.full(3, -np.inf), np.full(3, np.inf), np.array([0.1, 0.1, 0.1]))
    ours = dict(counts)
    reference = scipy_least_squares(lambda x: residual(x)[0], x0, jac=lambda x: jacobian(x)[1],
                                    xtol=1e-14, ftol=1e-14, gtol=1e-14)
    assert solution.success and solution.exact
    covariance = least_squares.covariance(solution.jac, solution.res)
    stderr = np.sqrt(np.diag(covariance))
    # Within a tenth of a standard error of scipy's tightly converged optimum.
    assert np.all(np.abs(solution.x - reference.x) < 0.1 * stderr)
    # Fewer exact Jacobians than a Gauss-Newton method with one per iterate needs.
    default = scipy_least_squares(lambda x: residual(x)[0], x0, jac=lambda x: jacobian(x)[1])
    assert ours["exact"] < default.njev
    # The covariance is the one of the exact Jacobian at the solution.
    exact = least_squares.covariance(jacobian(solution.x)[1], solution.res)
    np.testing.assert_allclose(covariance, exact, rtol=0.02)


def test_solver_stops_on_a_bound_that_holds_the_optimum():
    residual, jacobian, _, truth = exponential_problem(seed=1)
    x0 = np.array([1.0, 0.5, 0.0])
    res0, jac0, _ = jacobian(x0)
    upper = np.array([np.inf, 1.0, np.inf])  # the decay rate 1.3 is not allowed
    solution = least_squares.solve(residual, jacobian, x0, res0, jac0, True, None,
                                   np.full(3, -np.inf), upper, np.array([0.1, 0.1, 0.1]))
    assert solution.success
    assert solution.x[1] == pytest.approx(1.0, abs=1e-9)
    reference = scipy_least_squares(lambda x: residual(x)[0], x0, jac=lambda x: jacobian(x)[1],
                                    bounds=(np.full(3, -np.inf), upper), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    np.testing.assert_allclose(solution.x, reference.x, atol=2e-3)


@pytest.mark.parametrize("seed", [0, 2], ids=["seed0", "seed2"])
def test_the_gram_matrix_kept_through_broyden_updates_is_the_updated_jacobians(seed, monkeypatch):
    # The solver updates J^T J with each rank-one change instead of forming it again: every
    # Gram matrix a step is computed from must be J^T J of the Jacobian it stands for.
    residual, jacobian, counts, _ = exponential_problem(seed=seed)
    jacobians, grams = [], []
    dger = least_squares.dger
    bounded_step = least_squares.bounded_step

    def recording_dger(alpha, x, y, a, overwrite_a):
        out = dger(alpha, x, y, a=a, overwrite_a=overwrite_a)
        jacobians.append(np.array(out))
        return out

    def recording_step(gram, *args):
        grams.append((len(jacobians), counts["exact"], np.array(gram)))
        return bounded_step(gram, *args)

    monkeypatch.setattr(least_squares, "dger", recording_dger)
    monkeypatch.setattr(least_squares, "bounded_step", recording_step)
    x0 = np.array([1.0, 0.5, 0.0])
    scale = np.array([0.01, 0.01, 0.01])
    res0, jac0, _ = jacobian(x0)
    solution = least_squares.solve(residual, jacobian, x0, res0, jac0, True, None,
                                   np.full(3, -np.inf), np.full(3, np.inf), scale, final="chord")
    assert solution.success
    checked = 0
    for updates, exact, gram in grams:
        if updates and exact == 1:  # after a rank-one update and before any fresh Jacobian
            scaled = jacobians[updates - 1]
            np.testing.assert_allclose(gram, scaled.T @ scaled, rtol=1e-10, atol=1e-8 * np.abs(gram).max())
            checked += 1
    assert checked >= 2


def test_chord_result_is_flagged_as_not_exact_when_the_parameters_moved():
    residual, jacobian, counts, _ = exponential_problem(seed=2)
    x0 = np.array([1.0, 0.5, 0.0])
    res0, jac0, _ = jacobian(x0)
    solution = least_squares.solve(residual, jacobian, x0, res0, jac0, True, None,
                                   np.full(3, -np.inf), np.full(3, np.inf), np.array([0.01, 0.01, 0.01]),
                                   final="chord")
    assert solution.success
    moved = np.max(np.abs(solution.x - x0) / 0.01)
    assert moved > 1.0 and not solution.exact


def test_pivoted_cholesky_matches_lapack_pivoted_qr():
    rng = np.random.default_rng(7)
    jac = rng.standard_normal((300, 6)) * np.array([1, 10, 0.1, 3, 1e-3, 5])
    jac[:, 4] = jac[:, 0] + 1e-7 * rng.standard_normal(300)   # nearly dependent
    diag, order = least_squares.pivoted_cholesky(jac.T @ jac)
    _, r, piv = scipy.linalg.qr(jac, mode="economic", pivoting=True)
    np.testing.assert_array_equal(order[:5], piv[:5])
    np.testing.assert_allclose(diag[:5], np.abs(np.diag(r))[:5], rtol=1e-6)


def test_projector_decrease_is_the_least_squares_gain_of_added_columns():
    rng = np.random.default_rng(11)
    jac = rng.standard_normal((400, 7))
    res = rng.standard_normal(400)
    fixed, free = np.array([0, 5, 6]), np.array([2, 3])
    projector = least_squares.Projector(jac.T @ jac, jac.T @ res, fixed)

    def rss(columns):
        coef = np.linalg.lstsq(jac[:, columns], res, rcond=None)[0]
        return float(np.sum((res - jac[:, columns] @ coef) ** 2))

    assert projector.fixed_decrease == pytest.approx(res @ res - rss(fixed), rel=1e-10)
    assert projector.decrease(free) == pytest.approx(rss(fixed) - rss(np.r_[fixed, free]), rel=1e-10)


def test_psd_inverse_of_a_singular_gram_matrix_gives_the_least_squares_projection():
    rng = np.random.default_rng(5)
    a = rng.standard_normal((20, 3))
    jac = np.column_stack([a, a[:, 0] + a[:, 1]])       # rank 3 of 4
    gram = jac.T @ jac
    inverse = least_squares.pinv_psd(gram)
    np.testing.assert_allclose(gram @ inverse @ gram, gram, atol=1e-9)   # a generalised inverse
    projection = jac @ inverse @ jac.T
    np.testing.assert_allclose(projection, jac @ np.linalg.pinv(gram) @ jac.T, atol=1e-9)
