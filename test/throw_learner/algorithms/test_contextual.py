"""Contextual policy search in-process (throw_learner/algorithms/contextual.py): the
features, contextual REPS's dual and its weighted fit against their formulas, cgn's
shared models against the return's known form, and cgn's policy on held-out targets."""
import math

import numpy as np
import pytest

from throw_learner.algorithms import EachIteration, make_algorithm, run
from throw_learner.algorithms.cgn import ContextualGN
from throw_learner.algorithms.contextual import (ContextualREPS, context_features, creps_dual,
                                                 grid, held_out_errors)
from throw_protocols import EvaluatesAtOnce, Evaluated
from throw_sim.model import BatchEvaluator

REGION = [1.5, 0.5, 2.5, 1.5]


@pytest.mark.parametrize('kind, count', [('linear', 3), ('quadratic', 6), ('cubic', 10)])
def test_features_are_the_monomials_of_the_context_scaled_to_the_box(kind, count):
    corners = np.array([[1.5, 0.5], [2.5, 1.5], [2.0, 1.0]])
    phi = context_features(corners, REGION, kind)
    assert phi.shape == (3, count) and (phi[:, 0] == 1).all()
    assert phi[0, 1:3].tolist() == [-1.0, -1.0] and phi[1, 1:3].tolist() == [1.0, 1.0]
    assert (phi[2, 1:] == 0).all()
    if kind != 'linear':  # x^2, x y, y^2 at (1, 1) and (-1, -1)
        assert phi[0, 3:6].tolist() == [1.0, 1.0, 1.0]


def test_the_creps_dual_gradient_is_its_derivative_and_its_optimum_keeps_the_bounds():
    from scipy.optimize import minimize

    rng = np.random.default_rng(0)
    contexts = rng.uniform([1.5, 0.5], [2.5, 1.5], (200, 2))
    psi = context_features(contexts, REGION, 'quadratic')
    rewards = -np.sum((contexts - 2.0) ** 2, axis=1) - rng.exponential(1.0, 200)
    point = np.array([0.7, 0.1, -0.2, 0.3, 0.0, 0.1, -0.1])
    _, gradient = creps_dual(point, rewards, psi, 0.5)
    for i in range(len(point)):
        h = np.zeros(len(point))
        h[i] = 1e-6
        numeric = (creps_dual(point + h, rewards, psi, 0.5)[0]
                   - creps_dual(point - h, rewards, psi, 0.5)[0]) / 2e-6
        assert numeric == pytest.approx(gradient[i], rel=1e-5, abs=1e-7)
    found = minimize(creps_dual, np.r_[1.0, np.zeros(6)], args=(rewards, psi, 0.5), jac=True,
                     method='L-BFGS-B', bounds=[(1e-6, None)] + [(None, None)] * 6)
    eta, v = found.x[0], found.x[1:]
    p = np.exp((rewards - psi @ v) / eta)
    p /= p.sum()
    kl = float(np.sum(p * np.log(p * len(p))))
    assert kl == pytest.approx(0.5, abs=1e-3)  # the KL bound, active
    assert np.allclose(p @ psi, psi.mean(axis=0), atol=1e-4)  # the contexts' features kept


def test_creps_fits_w_and_sigma_by_weighted_least_squares():
    learner = ContextualREPS(dim=3, region=REGION, features='linear', num_samples=50, seed=1)
    thetas = learner.ask()
    contexts = learner.asked_contexts
    rewards = -np.sum(thetas ** 2, axis=1) * 1e-6
    learner.tell(thetas, rewards)
    w = learner.weights(rewards, contexts)
    phi = context_features(contexts, REGION, 'linear')
    expected = np.linalg.solve((phi * w[:, None]).T @ phi + learner.RIDGE * np.eye(3),
                               (phi * w[:, None]).T @ thetas).T
    assert np.allclose(learner.W, expected, rtol=1e-10, atol=1e-12)
    residual = thetas - phi @ expected.T
    assert np.allclose(learner.cov, (residual * w[:, None]).T @ residual, rtol=1e-6)


def test_cgns_shared_reward_model_finds_the_returns_own_constants():
    """On the exact model R = -E(theta) - w |c - b|^2 with E quadratic: alpha = -w,
    gamma = 2 w, beta = 0, to rounding."""
    learner = ContextualGN(dim=10, region=REGION, seed=0)
    evaluator = BatchEvaluator()
    rng = np.random.default_rng(3)
    thetas = rng.normal(0, 100, (300, 10))
    contexts = rng.uniform([1.5, 0.5], [2.5, 1.5], (300, 2))
    got = evaluator.evaluate(thetas, targets=contexts)
    learner._samples, learner._contexts = thetas, contexts
    learner._returns, learner._landings = got.rewards, got.ball_final
    _, _, _, alpha, beta, gamma = learner.reward_fit()
    w = evaluator.cfg.target_weight
    assert alpha == pytest.approx(-w, rel=1e-6) and gamma == pytest.approx(2 * w, rel=1e-6)
    assert np.allclose(beta, 0.0, atol=1e-6 * w)


def _cgn_with_models(seed=2, iterations=6):
    learner = make_algorithm('cgn', dim=10, region=REGION, seed=seed, num_samples=3,
                             max_iterations=iterations, tolerance=0.0)
    run(learner, BatchEvaluator())
    assert learner.shared_reward is not None
    return learner


def test_cgns_policy_model_is_the_shared_models_return_summed_over_the_anchors():
    """Its value for a step dW from W, less its value at 0, is the sum over the anchors
    of the reward model (with the landing model's b) at W phi_j + dW phi_j less at
    W phi_j, written out here from the fits; its gradient is that of its value."""
    learner = _cgn_with_models()
    W = learner.asked_W
    quad, lin, centre, alpha, beta, gamma = learner.shared_reward
    quads, lins, consts, l_centre, width = learner.shared_landing

    def reward_model(theta, c):
        z = (theta - l_centre) / width
        b = np.array([z @ q @ z for q in quads]) + lins @ z + consts
        x = theta - centre
        return x @ quad @ x + lin @ x + alpha * b @ b + (beta + gamma * c) @ b

    phi = learner.phi(learner.contexts)
    model = learner.policy_model(W)
    rng = np.random.default_rng(0)
    for _ in range(3):
        step = rng.normal(0.0, 1.0, W.size)
        dW = step.reshape(W.shape)
        want = sum(reward_model((W + dW) @ p, c) - reward_model(W @ p, c)
                   for p, c in zip(phi, learner.contexts))
        got = model(step)[0] - model(np.zeros(W.size))[0]
        assert got == pytest.approx(want, rel=1e-9, abs=1e-9 * abs(want))
        gradient, h = model(step)[1], 1e-4
        numeric = [(model(step + h * e)[0] - model(step - h * e)[0]) / (2 * h)
                   for e in np.eye(W.size)[:12]]
        assert np.allclose(gradient[:12], numeric, rtol=1e-6, atol=1e-6 * np.abs(gradient).max())


def test_cgns_batch_is_the_policy_at_each_anchor_and_draws_around_it():
    learner = _cgn_with_models()
    thetas = learner.ask()
    means = learner.phi(learner.contexts) @ learner.asked_W.T
    rows = thetas.reshape(len(learner.contexts), 3, 10)
    assert np.array_equal(rows[:, 0], means)
    assert np.array_equal(learner.asked_contexts, np.repeat(learner.contexts, 3, axis=0))
    spread = np.abs(rows[:, 1:] - means[:, None]).std()
    assert 0.5 * learner.spread < spread < 2.0 * learner.spread


def test_cgn_takes_back_a_step_that_lost_return_and_shrinks_its_radius():
    """gn's ratio test on the summed return at the anchors' policy thetas."""
    learner = _cgn_with_models()
    assert learner._pending.size  # a step was taken after the last batch
    before, radius = learner._pending[3:].copy(), learner.radius
    thetas = learner.ask()
    got = BatchEvaluator().evaluate(thetas, targets=learner.asked_contexts)
    worse = got.rewards.copy()
    worse[::3] = learner._pending[0] / len(learner.contexts) - 1.0  # each first row lost
    learner.tell(thetas, worse, got.ball_final)
    assert learner.radius < radius
    assert np.array_equal(learner.W.ravel(), before)  # the policy is the one before


def test_cgn_lands_within_1_cm_of_held_out_targets_in_a_few_hundred_rollouts():
    evaluator = BatchEvaluator()
    held_out = grid(REGION, 5) * 0.8 + np.array([2.0, 1.0]) * 0.2  # off the anchors
    learner = make_algorithm('cgn', dim=10, region=REGION, seed=4, max_iterations=14, num_samples=3,
                             tolerance=0.0)
    curve = []
    run(learner, evaluator, EachIteration(lambda it: curve.append(
        (it.evaluations, held_out_errors(it, evaluator, held_out).mean()))))
    assert learner.evaluations == 14 * 48 <= 2500
    assert curve[-1][1] < 0.01, curve
    assert curve[0][1] > 0.5  # it learnt it: the first policy misses by metres


def test_a_contextual_run_is_the_same_for_the_same_seed():
    evaluator = BatchEvaluator()
    runs = []
    for _ in range(2):
        learner = make_algorithm('cgn', dim=10, region=REGION, seed=7, max_iterations=5, num_samples=3)
        run(learner, evaluator)
        runs.append(learner.W)
    assert np.array_equal(runs[0], runs[1])
    other = make_algorithm('cgn', dim=10, region=REGION, seed=8, max_iterations=5, num_samples=3)
    run(other, evaluator)
    assert not np.array_equal(runs[0], other.W)


@pytest.mark.parametrize('params, says', [
    (dict(region=[1.0, 2.0, 3.0]), 'even count'),
    (dict(region=[2.0, 0.0, 1.0, 1.0]), 'must be below its high'),
    (dict(region=[1.0, 0.0, 1.0, 1.0]), 'below its high'),
    (dict(region=REGION, features='quintic'), 'features must be one of'),
    (dict(region=REGION, features='cubic', anchors=3), 'cannot fit 10 cubic'),
    (dict(region=REGION, anchors=1), 'anchors must be'),
    (dict(region=REGION, seed=-1), 'seed must be'),
    (dict(region=REGION, per_anchor=3), 'takes no parameter'),
])
def test_bad_settings_are_refused_naming_them(params, says):
    with pytest.raises(ValueError, match=says):
        make_algorithm('cgn', dim=10, **params)


def test_the_result_holds_the_policy():
    learner = make_algorithm('creps', dim=10, region=REGION, seed=0, max_iterations=2)
    run(learner, BatchEvaluator())
    result = learner.result()
    assert np.array_equal(np.array(result['W']), learner.W) and result['features'] == 'quadratic'
    assert result['region'] == REGION and math.isfinite(np.array(result['cov']).sum())


def bowl(seed=5):
    """An evaluator of -|theta - A c|^2: the best theta of context c is A c, linear in c."""
    a = np.random.default_rng(seed).normal(0.0, 1.0, (10, 2))

    class Bowl(EvaluatesAtOnce):
        def evaluate(self, thetas, seeds=None, targets=None):
            rewards = -np.sum((thetas - targets @ a.T) ** 2, axis=1)
            return Evaluated(rewards, np.zeros((len(rewards), 2)))
    return a, Bowl()


def test_ccmaes_fits_w_to_the_better_half_by_advantage_over_the_context_baseline():
    from throw_learner.algorithms.contextual import value_baseline

    learner = make_algorithm('ccmaes', dim=10, region=REGION, features='linear', num_samples=20,
                             seed=2, value_features='quadratic')
    thetas = learner.ask()
    contexts = learner.asked_contexts
    rewards = -np.sum((thetas - 50.0) ** 2, axis=1) + 1e3 * contexts[:, 0]
    learner.tell(thetas, rewards)
    advantage = value_baseline(context_features(contexts, REGION, 'quadratic'), rewards,
                               learner.RIDGE)
    best = np.argsort(-advantage)[:10]
    w = np.log(10.5) - np.log(np.arange(1, 11))
    w /= w.sum()
    phi = context_features(contexts[best], REGION, 'linear')
    expected = np.linalg.solve((phi * w[:, None]).T @ phi + learner.RIDGE * np.eye(3),
                               (phi * w[:, None]).T @ thetas[best]).T
    assert np.allclose(learner.W, expected, rtol=1e-10, atol=1e-10)
    # the baseline takes the context's own share of the return out of the ranking
    assert abs(np.corrcoef(advantage, contexts[:, 0])[0, 1]) < 1e-6


@pytest.mark.parametrize('features', ['linear', 'quadratic'])
def test_ccmaes_step_size_path_is_standard_normal_under_random_selection(features):
    """Whitened by the fit's spread, the path of W's moves has E |p|^2 = its length when
    the returns say nothing (docs/theory.md 9c): the step size neither grows nor
    shrinks on its own."""
    learner = make_algorithm('ccmaes', dim=10, region=[0, 0, 1, 1], features=features,
                             num_samples=30, seed=0, sigma=1.0, max_iterations=10 ** 6)
    rng = np.random.default_rng(1)
    seen = []
    for i in range(400):
        thetas = learner.ask()
        learner.tell(thetas, rng.standard_normal(len(thetas)))
        if i >= 100:
            seen.append(np.sum(learner.path_sigma ** 2) / learner.path_sigma.size)
    assert 0.85 < np.mean(seen) < 1.15


def test_ccmaes_learns_a_policy_linear_in_the_context():
    a, evaluator = bowl()
    learner = make_algorithm('ccmaes', dim=10, region=[0, 0, 1, 1], features='linear',
                             num_samples=30, seed=0, sigma=1.0, max_iterations=150,
                             tolerance=0.0)
    run(learner, evaluator)
    contexts = grid([0, 0, 1, 1], 5)
    assert np.abs(learner.policy(contexts) - contexts @ a.T).max() < 1e-2
