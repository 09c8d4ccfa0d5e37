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
