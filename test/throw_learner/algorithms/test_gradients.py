"""The policy gradients (throw_learner/algorithms/gradients.py) against their formulas and
docs/theory.md 2 to 4."""
import json
import math

import numpy as np
import pytest

from throw_learner.algorithms import (LearnedSigmaPG, NaturalPG, PolicyGradient, make_algorithm,
                                      run)
from throw_learner.record import result_record
from throw_sim.model import BatchEvaluator
from support import declared_model, fixed_batch, random_batch


@pytest.mark.parametrize('baseline', ['none', 'mean'])
def test_pg_update_is_the_likelihood_ratio_gradient(baseline):
    thetas, rewards = fixed_batch(1)
    pg = PolicyGradient(dim=10, alpha=0.1, baseline=baseline)
    np.testing.assert_array_equal(pg.cov, 10 * np.eye(10))
    b = rewards.mean() if baseline == 'mean' else 0.0
    grad = np.mean([(t - 0.0) / 10.0 * (r - b) for t, r in zip(thetas, rewards)], axis=0)
    pg.tell(thetas, rewards)
    np.testing.assert_allclose(pg.mean, 0.1 * grad, rtol=1e-12)
    np.testing.assert_array_equal(pg.cov, 10 * np.eye(10))  # fixed


def test_pg_gradient_matches_finite_difference_of_the_surrogate():
    # The estimator is the gradient of (1/N) sum log pi(theta_i; mu) (R_i - b).
    thetas, rewards = fixed_batch(2)
    pg = PolicyGradient(dim=10, baseline='mean')
    pg.mean = np.full(10, 3.0)
    adv = rewards - rewards.mean()

    def surrogate(mu):
        return np.mean(-0.5 * np.sum((thetas - mu) ** 2, axis=1) / 10.0 * adv)

    eps = 1e-5
    numeric = [(surrogate(pg.mean + eps * e) - surrogate(pg.mean - eps * e)) / (2 * eps)
               for e in np.eye(10)]
    np.testing.assert_allclose(pg.gradient(thetas, rewards), numeric, rtol=1e-6)


def test_pg_without_baseline_diverges_and_says_so():
    pg = make_algorithm('pg', dim=10, baseline='none', alpha=0.1, seed=0)
    stop = run(pg, BatchEvaluator())
    assert 'diverged' in stop
    assert pg.history[-1].mean_return < 1e6 * pg.history[0].mean_return
    record = result_record(pg, backend='in-process', model=declared_model(), wall_time=0.0,
                           final_policy_return=math.nan)
    assert record['status'] == 'diverged'
    json.loads(json.dumps(record, allow_nan=False))  # strict JSON: no NaN/inf tokens


def test_pg_with_baseline_learns():
    pg = make_algorithm('pg', dim=10, baseline='mean', alpha=0.4, seed=0)
    run(pg, BatchEvaluator())
    assert not pg.diverged_reason
    assert pg.history[-1].mean_return > -100


def diag_log_density(thetas, mean, sigma):
    return np.sum(-0.5 * ((thetas - mean) / sigma) ** 2 - np.log(sigma)
                  - 0.5 * math.log(2 * math.pi), axis=1)


def test_score_of_a_diagonal_gaussian_matches_finite_differences():
    algo = LearnedSigmaPG(dim=10)
    rng = np.random.default_rng(1)
    algo.mean, algo.sigma = rng.normal(size=10), rng.uniform(0.5, 3.0, size=10)
    thetas = algo.ask()
    g_mean, g_sigma = algo.scores(thetas)
    eps = 1e-6
    for j in range(10):
        e = np.eye(10)[j] * eps
        num_mean = (diag_log_density(thetas, algo.mean + e, algo.sigma)
                    - diag_log_density(thetas, algo.mean - e, algo.sigma)) / (2 * eps)
        num_sigma = (diag_log_density(thetas, algo.mean, algo.sigma + e)
                     - diag_log_density(thetas, algo.mean, algo.sigma - e)) / (2 * eps)
        np.testing.assert_allclose(g_mean[:, j], num_mean, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(g_sigma[:, j], num_sigma, rtol=1e-6, atol=1e-8)
    # the doc's closed form: -1/sigma + (theta - mu)^2 / sigma^3
    np.testing.assert_allclose(g_sigma, -1 / algo.sigma + (thetas - algo.mean) ** 2 / algo.sigma ** 3)


def test_learned_sigma_gradient_is_the_surrogates_gradient():
    algo = LearnedSigmaPG(dim=10)
    thetas, rewards = random_batch(2, scale=3.0)
    adv = rewards - rewards.mean()
    g_mean, g_sigma = algo.gradient(thetas, rewards)
    eps = 1e-6

    def surrogate(mean, sigma):
        return np.mean(diag_log_density(thetas, mean, sigma) * adv)

    for j in range(10):
        e = np.eye(10)[j] * eps
        assert g_mean[j] == pytest.approx((surrogate(algo.mean + e, algo.sigma)
                                           - surrogate(algo.mean - e, algo.sigma)) / (2 * eps),
                                          rel=1e-5, abs=1e-6)
        assert g_sigma[j] == pytest.approx((surrogate(algo.mean, algo.sigma + e)
                                            - surrogate(algo.mean, algo.sigma - e)) / (2 * eps),
                                           rel=1e-5, abs=1e-6)


def test_baseline_is_unbiased_and_lowers_variance():
    # E[score * b] = 0 for a constant b, so the expected gradient does not change;
    # for R = -|theta - c|^2 + large offset the variance falls sharply.
    rng = np.random.default_rng(3)
    sigma, c = 2.0, np.full(3, 1.0)
    grads = {'none': [], 'mean': []}
    for _ in range(4000):
        theta = rng.normal(0, sigma, size=(25, 3))
        r = -np.sum((theta - c) ** 2, axis=1) - 1e3
        score = theta / sigma ** 2
        grads['none'].append((score * r[:, None]).mean(axis=0))
        grads['mean'].append((score * (r - r.mean())[:, None]).mean(axis=0))
    none, mean = np.array(grads['none']), np.array(grads['mean'])
    true = 2 * c  # d/dmu E[-(theta - c)^2] at mu = 0
    assert np.allclose(none.mean(axis=0), true, atol=4 * none.std(axis=0).max() / math.sqrt(4000))
    # the batch mean baseline has a small O(1/N) bias; it is well inside the noise here
    assert np.allclose(mean.mean(axis=0), true * 24 / 25, atol=0.1)
    assert mean.var(axis=0).max() < none.var(axis=0).min() / 100


def test_fisher_information_of_the_diagonal_gaussian():
    rng = np.random.default_rng(4)
    algo = NaturalPG(dim=10, num_samples=200_000)
    algo.mean, algo.sigma = rng.normal(size=10), rng.uniform(0.5, 2.0, size=10)
    g_mean, g_sigma = algo.scores(algo.ask())
    empirical = np.r_[np.mean(g_mean ** 2, axis=0), np.mean(g_sigma ** 2, axis=0)]
    np.testing.assert_allclose(empirical, algo.fisher_diagonal(), rtol=0.03)
    off = np.mean(g_mean[:, 0] * g_sigma[:, 0])  # E[score_mu score_sigma] = 0
    assert abs(off) < 0.05 / algo.sigma[0] ** 2


def test_natural_step_moves_by_the_kl_bound():
    algo = NaturalPG(dim=10, kl=0.3)
    algo.sigma = np.full(10, 2.0)
    thetas, rewards = random_batch(5, scale=2.0)
    step = algo.natural_step(thetas, rewards)
    fisher = algo.fisher_diagonal()
    assert 0.5 * step @ (fisher * step) == pytest.approx(0.3)   # quadratic KL of the step
    old_mean, old_sigma = algo.mean.copy(), algo.sigma.copy()
    new_mean, new_sigma = old_mean + step[:10], old_sigma + step[10:]
    kl = np.sum(np.log(old_sigma / new_sigma) + (new_sigma ** 2 + (new_mean - old_mean) ** 2)
                / (2 * old_sigma ** 2) - 0.5)
    assert kl == pytest.approx(0.3, rel=0.5)  # the exact KL, to second order
