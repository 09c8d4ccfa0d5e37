"""EM and REPS (throw_learner/algorithms/weighted_ml.py): each update against its formula and
docs/theory.md 1 and 5."""
import numpy as np
import pytest
from scipy.optimize import minimize

from throw_learner.algorithms import EM, REPS, make_algorithm, run
from throw_learner.algorithms.weighted_ml import reps_dual, reps_temperature
from throw_sim.model import BatchEvaluator
from support import fixed_batch, random_batch


def test_em_update_is_the_weighted_maximum_likelihood_with_plus_identity():
    thetas, rewards = fixed_batch()
    em = EM(dim=10, lam=7.0)
    em.tell(thetas, rewards)
    beta = 7.0 / (rewards.max() - rewards.min())
    w = np.exp((rewards - rewards.max()) * beta)
    w /= w.sum()
    mu = sum(wi * t for wi, t in zip(w, thetas))
    sigma = sum(wi * np.outer(t - mu, t - mu) for wi, t in zip(w, thetas)) + np.eye(10)
    np.testing.assert_allclose(em.mean, mu, rtol=1e-12)
    np.testing.assert_allclose(em.cov, sigma, rtol=1e-10, atol=1e-10)


def test_em_weights_degenerate_batches():
    em = EM(dim=10)
    np.testing.assert_allclose(em.weights(np.full(4, -3.0)), 0.25)
    w = em.weights(np.array([-1.0, -np.inf, -2.0, -np.inf]))
    assert w[1] == w[3] == 0 and w.sum() == pytest.approx(1)
    np.testing.assert_allclose(em.weights(np.full(3, -np.inf)), 1 / 3)


def test_em_starts_from_the_spec_distribution():
    em = make_algorithm('em', dim=10)
    np.testing.assert_array_equal(em.mean, np.zeros(10))
    np.testing.assert_array_equal(em.cov, 1e6 * np.eye(10))
    assert em.ask().shape == (25, 10)


def test_em_improves_by_orders_of_magnitude_in_process():
    em = make_algorithm('em', dim=10, seed=0)
    run(em, BatchEvaluator())
    assert em.history[0].mean_return < -1e5
    assert em.history[-1].mean_return > em.history[0].mean_return / 100


def test_tolerance_rule_stops_em():
    em = make_algorithm('em', dim=10, seed=3, max_iterations=1000)
    stop = run(em, BatchEvaluator())
    assert 'tolerance' in stop and em.converged
    h = em.history
    assert abs(h[-1].mean_return - h[-2].mean_return) < 1e-3
    assert all(abs(x.mean_return - y.mean_return) >= 1e-3 for x, y in zip(h[:-2], h[1:-1]))


def test_weighted_ml_update_is_the_numerical_maximiser():
    thetas, rewards = random_batch(6, n=40, dim=3, scale=5.0)
    em = EM(dim=3, lam=7.0, reg=0.0)
    w = em.weights(rewards)
    em.tell(thetas, rewards)

    def neg_loglik(x):
        mean, chol = x[:3], np.zeros((3, 3))
        chol[np.tril_indices(3)] = x[3:]
        cov = chol @ chol.T + 1e-12 * np.eye(3)
        d = thetas - mean
        sol = np.linalg.solve(cov, d.T).T
        return float(np.sum(w * 0.5 * (np.sum(d * sol, axis=1) + np.linalg.slogdet(cov)[1])))

    x0 = np.r_[np.zeros(3), np.eye(3)[np.tril_indices(3)] * 5]
    best = minimize(neg_loglik, x0, method='BFGS', options={'gtol': 1e-9, 'maxiter': 10000})
    chol = np.zeros((3, 3))
    chol[np.tril_indices(3)] = best.x[3:]
    np.testing.assert_allclose(em.mean, best.x[:3], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(em.cov, chol @ chol.T, rtol=1e-3, atol=1e-3)


def test_reps_temperature_meets_its_kl_bound():
    for seed in range(5):
        _, rewards = random_batch(seed)
        for epsilon in (0.1, 0.5, 1.0):
            eta = reps_temperature(rewards, epsilon)
            w = np.exp((rewards - rewards.max()) / eta)
            w /= w.sum()
            kl = float(np.sum(w * np.log(len(w) * w + 1e-300)))  # KL(weights || uniform)
            assert kl == pytest.approx(epsilon, rel=1e-3, abs=1e-4)
            # and eta is the dual's minimiser
            for factor in (0.9, 1.1):
                assert reps_dual(eta, rewards, epsilon) <= reps_dual(eta * factor, rewards, epsilon)


def test_reps_survives_degenerate_covariances():
    algo = REPS(dim=10, epsilon=0.5)
    rng = np.random.default_rng(0)
    for _ in range(60):  # rewards that single out one sample collapse the ML covariance
        thetas = algo.ask()
        rewards = np.full(25, -1e6)
        rewards[rng.integers(25)] = 0.0
        algo.tell(thetas, rewards)
        assert np.all(np.isfinite(algo.mean)) and np.all(np.isfinite(algo.cov))
    assert algo.ask().shape == (25, 10)
