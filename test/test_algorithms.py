"""Each algorithm's update against its formula, the stopping rules, and determinism."""
import json
import math

import numpy as np
import pytest

from throw_learner.algorithms import ALGORITHMS, EM, PolicyGradient, make_algorithm, run
from throw_learner.results import json_number, result_record
from throw_sim.model import BatchEvaluator, ThrowConfig


def fixed_batch(seed=0, n=25, dim=10):
    rng = np.random.default_rng(seed)
    return rng.normal(0, 50, size=(n, dim)), -rng.uniform(10, 1e4, size=n)


def test_em_update_is_the_weighted_maximum_likelihood_with_plus_identity():
    thetas, rewards = fixed_batch()
    em = EM(lam=7.0)
    em.tell(thetas, rewards)
    beta = 7.0 / (rewards.max() - rewards.min())
    w = np.exp((rewards - rewards.max()) * beta)
    w /= w.sum()
    mu = sum(wi * t for wi, t in zip(w, thetas))
    sigma = sum(wi * np.outer(t - mu, t - mu) for wi, t in zip(w, thetas)) + np.eye(10)
    np.testing.assert_allclose(em.mean, mu, rtol=1e-12)
    np.testing.assert_allclose(em.cov, sigma, rtol=1e-10, atol=1e-10)


def test_em_weights_degenerate_batches():
    em = EM()
    np.testing.assert_allclose(em.weights(np.full(4, -3.0)), 0.25)
    w = em.weights(np.array([-1.0, -np.inf, -2.0, -np.inf]))
    assert w[1] == w[3] == 0 and w.sum() == pytest.approx(1)
    np.testing.assert_allclose(em.weights(np.full(3, -np.inf)), 1 / 3)


def test_em_starts_from_the_spec_distribution():
    em = make_algorithm('em')
    np.testing.assert_array_equal(em.mean, np.zeros(10))
    np.testing.assert_array_equal(em.cov, 1e6 * np.eye(10))
    assert em.ask().shape == (25, 10)


@pytest.mark.parametrize('baseline', ['none', 'mean'])
def test_pg_update_is_the_likelihood_ratio_gradient(baseline):
    thetas, rewards = fixed_batch(1)
    pg = PolicyGradient(alpha=0.1, baseline=baseline)
    np.testing.assert_array_equal(pg.cov, 10 * np.eye(10))
    b = rewards.mean() if baseline == 'mean' else 0.0
    grad = np.mean([(t - 0.0) / 10.0 * (r - b) for t, r in zip(thetas, rewards)], axis=0)
    pg.tell(thetas, rewards)
    np.testing.assert_allclose(pg.mean, 0.1 * grad, rtol=1e-12)
    np.testing.assert_array_equal(pg.cov, 10 * np.eye(10))  # fixed


def test_pg_gradient_matches_finite_difference_of_the_surrogate():
    # The estimator is the gradient of (1/N) sum log pi(theta_i; mu) (R_i - b).
    thetas, rewards = fixed_batch(2)
    pg = PolicyGradient(baseline='mean')
    pg.mean = np.full(10, 3.0)
    adv = rewards - rewards.mean()

    def surrogate(mu):
        return np.mean(-0.5 * np.sum((thetas - mu) ** 2, axis=1) / 10.0 * adv)

    eps = 1e-5
    numeric = [(surrogate(pg.mean + eps * e) - surrogate(pg.mean - eps * e)) / (2 * eps)
               for e in np.eye(10)]
    np.testing.assert_allclose(pg.gradient(thetas, rewards), numeric, rtol=1e-6)


def test_same_seed_same_run_other_seed_other_run():
    ev = BatchEvaluator()
    a, b, c = (make_algorithm('em', seed=s) for s in (5, 5, 6))
    for algo in (a, b, c):
        run(algo, ev)
    assert [h.mean_return for h in a.history] == [h.mean_return for h in b.history]
    assert np.array_equal(a.mean, b.mean)
    assert [h.mean_return for h in a.history] != [h.mean_return for h in c.history]


def test_em_improves_by_orders_of_magnitude_in_process():
    em = make_algorithm('em', seed=0)
    run(em, BatchEvaluator())
    assert em.history[0].mean_return < -1e5
    assert em.history[-1].mean_return > em.history[0].mean_return / 100


def test_tolerance_rule_stops_em():
    em = make_algorithm('em', seed=3, max_iterations=1000)
    stop = run(em, BatchEvaluator())
    assert 'tolerance' in stop and em.converged
    h = em.history
    assert abs(h[-1].mean_return - h[-2].mean_return) < 1e-3
    assert all(abs(x.mean_return - y.mean_return) >= 1e-3 for x, y in zip(h[:-2], h[1:-1]))


def test_max_iterations_rule():
    pg = make_algorithm('pg', max_iterations=7, tolerance=0.0)
    assert run(pg, BatchEvaluator()) == {'max_iterations': 7}
    assert len(pg.history) == 7 and pg.evaluations == 7 * 25


def test_pg_without_baseline_diverges_and_says_so():
    pg = make_algorithm('pg', baseline='none', alpha=0.1, seed=0)
    stop = run(pg, BatchEvaluator())
    assert 'diverged' in stop
    assert pg.history[-1].mean_return < 1e6 * pg.history[0].mean_return
    record = result_record(pg, backend='in-process', model=ThrowConfig(), wall_time=0.0,
                           final_policy_return=math.nan)
    assert record['status'] == 'diverged'
    json.loads(json.dumps(record, allow_nan=False))  # strict JSON: no NaN/inf tokens


def test_overflow_to_inf_is_divergence_not_an_exception():
    pg = make_algorithm('pg', baseline='none')
    thetas = pg.ask()
    pg.tell(thetas, np.full(25, -np.inf))
    assert 'diverged' in pg.stop()


def test_pg_with_baseline_learns():
    pg = make_algorithm('pg', baseline='mean', alpha=0.4, seed=0)
    run(pg, BatchEvaluator())
    assert not pg.diverged_reason
    assert pg.history[-1].mean_return > -100


@pytest.mark.parametrize('kwargs', [
    dict(name='xx'), dict(name='em', lam=0.0), dict(name='pg', baseline='median'),
    dict(name='pg', alpha=-1.0), dict(name='em', num_samples=1), dict(name='em', max_iterations=0),
    dict(name='em', tolerance=-1.0),
])
def test_bad_hyperparameters_are_refused(kwargs):
    with pytest.raises(ValueError):
        make_algorithm(kwargs.pop('name'), **kwargs)


def test_tell_checks_shapes():
    em = make_algorithm('em')
    with pytest.raises(ValueError, match='shape'):
        em.tell(np.zeros((3, 10)), np.zeros(4))


def test_json_number():
    assert json_number(-np.inf) is None and json_number(np.nan) is None
    assert json_number(np.float64(-2.5)) == -2.5


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_every_algorithm_shapes_determinism_stop_rules_and_rebuild(name):
    ev = BatchEvaluator()
    a, b = (make_algorithm(name, seed=11, max_iterations=5, tolerance=0.0) for _ in range(2))
    thetas = a.ask()
    assert thetas.shape == (25, 10) and np.all(np.isfinite(thetas))
    a.tell(thetas, *ev.evaluate(thetas))
    assert a.mean.shape == (10,) and a.cov.shape == (10, 10) and a.std.shape == (10,)
    assert run(a, ev) == {'max_iterations': 5} and a.evaluations == 125
    run(b, ev)
    assert [h.mean_return for h in a.history] == [h.mean_return for h in b.history]
    assert np.array_equal(a.mean, b.mean)
    # result.json's parameters rebuild the same algorithm
    again = make_algorithm(name, seed=11, **json.loads(json.dumps(a.params())))
    run(again, ev)
    assert [h.mean_return for h in again.history] == [h.mean_return for h in a.history]
    assert again.params() == a.params()
    with pytest.raises(ValueError, match=f'{name} takes no parameter.s. bogus .it takes'):
        make_algorithm(name, bogus=1.0)


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
@pytest.mark.parametrize('sigma', [1e-200, 1e200, -1.0, float('nan'), float('inf')])
def test_initial_sigma_whose_square_is_not_a_normal_float_is_refused(name, sigma):
    with pytest.raises(ValueError, match='sigma'):
        make_algorithm(name, sigma=sigma)


@pytest.mark.parametrize('name', ['em', 'pg'])
def test_smallest_accepted_sigma_runs_without_a_linear_algebra_error(name):
    algo = make_algorithm(name, sigma=1.5e-154, max_iterations=3, tolerance=0.0)
    stop = run(algo, BatchEvaluator())
    # a step of 1/sigma^2 on PG's mean overflows: that is divergence, reported, not a crash
    assert len(algo.history) == 3 or 'diverged' in stop


@pytest.mark.parametrize('seed', [-1, 2**31, 2**40, 1.5, True])
def test_seeds_outside_the_range_are_refused(seed):
    with pytest.raises(ValueError, match='seed'):
        make_algorithm('cmaes', seed=seed)
