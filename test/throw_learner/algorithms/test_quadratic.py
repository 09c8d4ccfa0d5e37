"""The quadratic models (throw_learner/algorithms/quadratic.py)."""
import numpy as np
import pytest

from throw_learner.algorithms.quadratic import fit_quadratic, quadratic_features


def test_quadratic_fit_recovers_a_quadratic():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(4, 4))
    quad, lin = -(a @ a.T) / 2, rng.normal(size=4)
    z = rng.normal(size=(200, 4))
    y = np.einsum('ni,ij,nj->n', z, quad, z) + z @ lin + 3.0
    q, a, c = fit_quadratic(z, y, ridge=0.0)
    np.testing.assert_allclose(q, quad, atol=1e-9)
    np.testing.assert_allclose(a, lin, atol=1e-9)
    assert c == pytest.approx(3.0)
    assert quadratic_features(z).shape == (200, 4 * 5 // 2 + 4 + 1)


@pytest.mark.parametrize('d, n, weighted', [(10, 25, False), (30, 100, True), (70, 100, True)])
def test_a_fit_with_fewer_samples_than_terms_solves_the_ridge_problem(d, n, weighted):
    """Solved in sample space (n x n), it is the p x p normal equations' solution: the
    gradient of the weighted, ridged squared error vanishes, the constant unshrunk."""
    from throw_learner.algorithms.quadratic import quadratic_size

    rng = np.random.default_rng(d)
    z, y = rng.normal(size=(n, d)), rng.normal(size=n)
    w = rng.uniform(0.1, 2.0, n) if weighted else None
    ridge = 1e-3
    quad, lin, c = fit_quadratic(z, y, ridge, w)
    rows, cols = np.triu_indices(d)
    coef = np.concatenate([np.where(rows == cols, 1.0, 2.0) * quad[rows, cols], lin, [c]])
    phi = quadratic_features(z)
    assert n < quadratic_size(d) == phi.shape[1]
    penalty = np.full(phi.shape[1], ridge)
    penalty[-1] = 0.0
    weights = np.ones(n) if w is None else w
    gradient = phi.T @ (weights * (phi @ coef - y)) + penalty * coef
    assert np.abs(gradient).max() < 1e-10 * max(1.0, np.abs(phi.T @ (weights * y)).max())
