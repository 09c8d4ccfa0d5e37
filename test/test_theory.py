"""docs/theory.md, checked numerically: each derivation against an independent computation."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from throw_learner.algorithms import (EM, MORE, REPS, LearnedSigmaPG, NaturalPG, fit_quadratic,
                                      quadratic_features, reps_dual, reps_temperature)


def batch(seed=0, n=25, dim=10, scale=30.0):
    rng = np.random.default_rng(seed)
    return rng.normal(0, scale, size=(n, dim)), -rng.uniform(1, 1e3, size=n)


def diag_log_density(thetas, mean, sigma):
    return np.sum(-0.5 * ((thetas - mean) / sigma) ** 2 - np.log(sigma)
                  - 0.5 * math.log(2 * math.pi), axis=1)


def test_score_of_a_diagonal_gaussian_matches_finite_differences():
    algo = LearnedSigmaPG()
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
    algo = LearnedSigmaPG()
    thetas, rewards = batch(2, scale=3.0)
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
    algo = NaturalPG(num_samples=200_000)
    algo.mean, algo.sigma = rng.normal(size=10), rng.uniform(0.5, 2.0, size=10)
    g_mean, g_sigma = algo.scores(algo.ask())
    empirical = np.r_[np.mean(g_mean ** 2, axis=0), np.mean(g_sigma ** 2, axis=0)]
    np.testing.assert_allclose(empirical, algo.fisher_diagonal(), rtol=0.03)
    off = np.mean(g_mean[:, 0] * g_sigma[:, 0])  # E[score_mu score_sigma] = 0
    assert abs(off) < 0.05 / algo.sigma[0] ** 2


def test_natural_step_moves_by_the_kl_bound():
    algo = NaturalPG(kl=0.3)
    algo.sigma = np.full(10, 2.0)
    thetas, rewards = batch(5, scale=2.0)
    step = algo.natural_step(thetas, rewards)
    fisher = algo.fisher_diagonal()
    assert 0.5 * step @ (fisher * step) == pytest.approx(0.3)   # quadratic KL of the step
    old_mean, old_sigma = algo.mean.copy(), algo.sigma.copy()
    new_mean, new_sigma = old_mean + step[:10], old_sigma + step[10:]
    kl = np.sum(np.log(old_sigma / new_sigma) + (new_sigma ** 2 + (new_mean - old_mean) ** 2)
                / (2 * old_sigma ** 2) - 0.5)
    assert kl == pytest.approx(0.3, rel=0.5)  # the exact KL, to second order


def test_weighted_ml_update_is_the_numerical_maximiser():
    thetas, rewards = batch(6, n=40, dim=3, scale=5.0)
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
        _, rewards = batch(seed)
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


def test_quadratic_fit_recovers_a_quadratic():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(4, 4))
    quad, lin = -(a @ a.T) / 2, rng.normal(size=4)
    z = rng.normal(size=(200, 4))
    y = np.einsum('ni,ij,nj->n', z, quad, z) + z @ lin + 3.0
    q, l, c = fit_quadratic(z, y, ridge=0.0)
    np.testing.assert_allclose(q, quad, atol=1e-9)
    np.testing.assert_allclose(l, lin, atol=1e-9)
    assert c == pytest.approx(3.0)
    assert quadratic_features(z).shape == (200, 4 * 5 // 2 + 4 + 1)


def updates_on_a_quadratic(algo, seed, steps=8):
    """(old mean, old covariance) before each of `steps` updates on -|theta - target|^2;
    algo holds the new ones after each."""
    rng = np.random.default_rng(seed)
    target = rng.normal(size=algo.dim) * 20
    for _ in range(steps):
        old = algo.mean.copy(), algo.cov.copy()
        thetas = algo.ask()
        algo.tell(thetas, -np.sum((thetas - target) ** 2, axis=1))
        yield old
    assert np.linalg.norm(algo.mean - target) < np.linalg.norm(target)


def test_more_update_respects_its_kl_and_entropy_bounds():
    algo = MORE(dim=10, epsilon=0.4, entropy_loss=0.5, sigma=5.0)
    for old_mean, old_cov in updates_on_a_quadratic(algo, 8):
        inv_old = np.linalg.inv(old_cov)
        d = algo.mean - old_mean
        kl = 0.5 * (np.trace(inv_old @ algo.cov) + d @ inv_old @ d - 10
                    + np.linalg.slogdet(old_cov)[1] - np.linalg.slogdet(algo.cov)[1])
        entropy_drop = 0.5 * (np.linalg.slogdet(old_cov)[1] - np.linalg.slogdet(algo.cov)[1])
        assert kl <= 0.4 * 1.01
        assert entropy_drop <= 0.5 * 1.01


def random_model(rng, d=6, concave=True):
    b = rng.normal(size=(d, d))
    quad = -(b @ b.T) / 2 - 0.1 * np.eye(d) if concave else (b + b.T) / 2
    return quad, rng.normal(size=d) * 3


@pytest.mark.parametrize('concave', [True, False])
def test_dmore_mean_step_is_the_best_mean_within_its_kl_bound(concave):
    from throw_learner.algorithms import DecoupledMORE

    rng = np.random.default_rng(11)
    for trial in range(20):
        quad, lin = random_model(rng, concave=concave)
        algo = DecoupledMORE(dim=6, epsilon_mean=float(rng.uniform(0.05, 2.0)))
        mean, _cov = algo.step(quad, lin)
        kl = 0.5 * mean @ mean
        assert kl <= algo.epsilon_mean * (1 + 1e-9)
        newton = np.linalg.solve(-2 * quad, lin) if concave else None
        inside = newton is not None and 0.5 * newton @ newton <= algo.epsilon_mean
        if inside:
            np.testing.assert_allclose(mean, newton, rtol=1e-9, atol=1e-12)
        else:
            assert kl == pytest.approx(algo.epsilon_mean, rel=1e-6)

        def value(m):
            return m @ quad @ m + lin @ m

        # no feasible mean does better: random points inside the KL ball, and its surface
        radius = np.sqrt(2 * algo.epsilon_mean)
        for _ in range(300):
            u = rng.normal(size=6)
            u *= radius * rng.uniform() ** (1 / 6) / np.linalg.norm(u)
            assert value(u) <= value(mean) + 1e-9 * (1 + abs(value(mean)))


def test_dmore_covariance_step_meets_its_kl_and_entropy_bounds():
    from throw_learner.algorithms import DecoupledMORE

    rng = np.random.default_rng(12)
    for _ in range(20):
        quad, lin = random_model(rng, concave=bool(rng.integers(2)))
        algo = DecoupledMORE(dim=6, epsilon_cov=float(rng.uniform(0.05, 0.5)),
                             entropy_loss=float(rng.uniform(0.1, 1.0)))
        _mean, cov = algo.step(quad, lin)
        assert np.all(np.linalg.eigvalsh(cov) > 0)
        logdet = np.linalg.slogdet(cov)[1]
        kl = 0.5 * (np.trace(cov) - 6 - logdet)
        assert kl <= algo.epsilon_cov * 1.01
        assert -0.5 * logdet <= algo.entropy_loss * 1.01


def test_dmore_update_moves_the_mean_within_epsilon_mean():
    from throw_learner.algorithms import DecoupledMORE

    algo = DecoupledMORE(dim=10, epsilon_mean=0.7, epsilon_cov=0.2, sigma=5.0)
    for old_mean, old_cov in updates_on_a_quadratic(algo, 13):
        d = algo.mean - old_mean
        assert 0.5 * d @ np.linalg.solve(old_cov, d) <= 0.7 * (1 + 1e-6)


def test_dmore_weighted_fit_solves_its_normal_equations_and_tends_to_mores():
    from throw_learner.algorithms import DecoupledMORE, fit_quadratic, quadratic_features

    rng = np.random.default_rng(14)
    d = 4
    z = rng.normal(size=(60, d)) * rng.uniform(0.5, 3.0, size=(60, 1))
    quad, lin = random_model(rng, d=d)
    exact = np.einsum('ni,ij,nj->n', z, quad, z) + z @ lin + 0.3
    w = DecoupledMORE(dim=d, fit_width=0.7).fit_weights(z)
    assert w.mean() == pytest.approx(1.0) and np.all(np.diff(w[np.argsort((z ** 2).sum(1))]) <= 0)
    # an exact quadratic is recovered whatever the weights
    got = fit_quadratic(z, exact, 0.0, w)
    np.testing.assert_allclose(got[0], quad, atol=1e-8)
    np.testing.assert_allclose(got[1], lin, atol=1e-8)
    # otherwise the weighted residual is orthogonal to every feature (the normal equations)
    y = exact + np.sin(z).sum(1)
    a, b, c = fit_quadratic(z, y, 0.0, w)
    residual = y - (np.einsum('ni,ij,nj->n', z, a, z) + z @ b + c)
    phi = quadratic_features(z)
    assert np.abs(phi.T @ (w * residual)).max() < 1e-8 * np.abs(phi.T @ (w * y)).max()
    # a very wide kernel is MORE's unweighted fit
    wide = DecoupledMORE(dim=d, fit_width=1e6).fit_weights(z)
    for mine, mores in zip(fit_quadratic(z, y, 1e-6, wide), fit_quadratic(z, y, 1e-6)):
        np.testing.assert_allclose(mine, mores, rtol=1e-6, atol=1e-9)


def test_dmore_weighted_fit_is_better_where_the_next_gaussian_samples():
    """A pool of six Gaussians drifting towards the current one, N(0, I), on a return with
    a quartic term: the weighted model's error under N(0, I) is the smaller."""
    from throw_learner.algorithms import DecoupledMORE, fit_quadratic

    rng = np.random.default_rng(15)
    d = 10

    def f(z):
        return -(z ** 2).sum(1) + 0.05 * (z[:, 0] + z[:, 1]) ** 4 - 0.5 * z[:, 2] ** 3

    def error(coef, z):
        a, b, c = coef
        return np.mean((f(z) - (np.einsum('ni,ij,nj->n', z, a, z) + z @ b + c)) ** 2)

    algo = DecoupledMORE(dim=d)
    wins = 0
    for _ in range(10):
        drift = rng.normal(size=d)
        drift *= 2.0 / np.linalg.norm(drift)
        pool = np.vstack([rng.normal(size=(25, d)) * 1.15 ** k + k * drift for k in range(6)])
        y = f(pool)
        test = rng.normal(size=(4000, d))
        weighted = error(fit_quadratic(pool, y, 1e-6, algo.fit_weights(pool)), test)
        plain = error(fit_quadratic(pool, y, 1e-6), test)
        wins += weighted < plain
    assert wins >= 9


# ---- gn: Gauss-Newton on the landing point (docs/theory.md, 6c) ----

from throw_learner.art import R_STAR  # noqa: E402  the default model's optimum

def effort_and_landing(thetas):
    """(sum of u^2, landing point) of each row, from the model's return and landing."""
    from throw_sim.model import BatchEvaluator, ThrowConfig

    cfg = ThrowConfig()
    rewards, landing = BatchEvaluator(cfg).evaluate(thetas)
    miss = ((np.asarray(cfg.target) - landing) ** 2).sum(1)
    return -(rewards + cfg.target_weight * miss) / cfg.control_weight, landing


def test_the_effort_is_exactly_a_quadratic_of_theta():
    """The closed loop is linear, so u is affine in theta: a quadratic fitted to 80 random
    policies predicts the effort of 20 others to rounding."""
    rng = np.random.default_rng(3)
    fit, fresh = rng.normal(0, 500, size=(80, 10)), rng.normal(0, 500, size=(20, 10))
    effort, _ = effort_and_landing(fit)
    quad, lin, const = fit_quadratic(fit / 500, effort, ridge=0.0)
    predicted = np.einsum('ni,ij,nj->n', fresh / 500, quad, fresh / 500) + fresh / 500 @ lin \
        + const
    np.testing.assert_allclose(predicted, effort_and_landing(fresh)[0], rtol=1e-7)
    # the landing point is not a quadratic of theta: the same fit misses it by far more
    _, landing = effort_and_landing(fit)
    q2, l2, c2 = fit_quadratic(fit / 500, landing[:, 0], ridge=0.0)
    guess = np.einsum('ni,ij,nj->n', fresh / 500, q2, fresh / 500) + fresh / 500 @ l2 + c2
    assert np.max(np.abs(guess - effort_and_landing(fresh)[1][:, 0])) > 1e-3


def test_gn_reward_model_recovers_the_returns_constants():
    """R = -w_u E - w_x |t - b|^2 with E quadratic: alpha = -w_x and beta = 2 w_x t,
    which gn is never told."""
    from throw_sim.model import BatchEvaluator, ThrowConfig

    from throw_learner.algorithms import LandingGaussNewton

    cfg = ThrowConfig()
    algo, thetas = LandingGaussNewton(), np.random.default_rng(2).normal(0, 100, size=(80, 10))
    algo._samples, algo._returns, algo._landings = thetas, *BatchEvaluator().evaluate(thetas)
    _, _, alpha, beta = algo.reward_model()
    assert alpha == pytest.approx(-cfg.target_weight, rel=1e-6)
    np.testing.assert_allclose(beta / (-2.0 * alpha), cfg.target, rtol=1e-6)


def test_gn_landing_model_is_second_order_near_the_mean():
    """Four batches of 25 draws of spread 20 around the spec's third test vector: the
    quadratic landing model predicts fresh draws far better than its linear part alone,
    and a model from one batch (too few for a quadratic) is linear."""
    from throw_learner.algorithms import LandingGaussNewton

    rng = np.random.default_rng(4)
    centre = np.array([0, -200, -900, -1400, -2700, 0, -150, -750, -1050, -2050], float)
    algo = LandingGaussNewton()
    algo.mean = centre
    draws = centre + 20 * rng.normal(size=(100, 10))
    algo._samples, algo._landings = draws, effort_and_landing(draws)[1]
    algo._batch_sizes = np.array([25, 25, 25, 25])
    curv, jac, at = algo.landing_model()
    steps = 20 * rng.normal(size=(50, 10))
    landing = effort_and_landing(centre + steps)[1]
    linear = at + steps @ jac.T
    quadratic = linear + np.einsum('ni,kij,nj->nk', steps, curv, steps)
    assert np.abs(quadratic - landing).max() < 0.05 * np.abs(linear - landing).max()
    algo.pool = 1
    assert not np.any(algo.landing_model()[0])


def test_gn_steps_stay_within_the_radius_from_the_best_mean_so_far():
    """Every step is at most the trust radius long, and starts from the best mean so far:
    a step that lost return was taken back."""
    from throw_learner.algorithms import LandingGaussNewton
    from throw_sim.model import BatchEvaluator

    algo, ev = LandingGaussNewton(seed=5, max_iterations=30, tolerance=0.0), BatchEvaluator()
    starts, taken_back = [], 0
    while not algo.stop():
        thetas = algo.ask()
        rewards, landing = ev.evaluate(thetas)
        algo.tell(thetas, rewards, landing)
        if algo._pending.size:
            start, length = algo._pending[3:], algo._pending[2]
            assert np.linalg.norm(algo.mean - start) == pytest.approx(length, rel=1e-12)
            assert length <= algo.radius * (1 + 1e-12)
            assert algo._pending[0] == ev.evaluate(start[None])[0][0]
            taken_back += bool(starts) and not np.array_equal(start, thetas[0])
            starts.append(algo._pending[0])
    assert starts == sorted(starts) and len(starts) == 28 and taken_back >= 1
    assert starts[-1] > R_STAR - 1e-3  # this seed gets there within 30 iterations


def test_gn_best_step_is_the_trust_region_solution_of_a_quadratic():
    """On a concave quadratic model the step is the exact trust-region step: the root
    eta of |(eta I - 2A)^-1 g| = radius in A's eigenbasis."""
    from throw_learner.algorithms import LandingGaussNewton, eta_for_bound

    rng = np.random.default_rng(8)
    b = rng.normal(size=(10, 10))
    quad, grad = -(b @ b.T) / 2 - 0.1 * np.eye(10), rng.normal(size=10) * 50

    def model(step):
        return step @ quad @ step + grad @ step, 2 * quad @ step + grad

    algo = LandingGaussNewton()
    for radius in (0.05, 1.0, 1e3):
        algo.radius = radius
        step, gain = algo.best_step(model)
        lam, vecs = np.linalg.eigh(2 * quad)
        g_e = vecs.T @ grad
        eta = eta_for_bound(lambda e: 0.5 * float(((g_e / (e - lam)) ** 2).sum()),
                            0.5 * radius ** 2, 0.0)
        exact = vecs @ (g_e / (eta - lam))
        np.testing.assert_allclose(step, exact, rtol=1e-5, atol=1e-8 * radius)
        assert gain == pytest.approx(model(exact)[0], rel=1e-8)
        assert np.linalg.norm(step) <= radius * (1 + 1e-12)


def test_gn_needs_the_landing_points_and_the_mean_first():
    from throw_learner.algorithms import LandingGaussNewton

    algo = LandingGaussNewton()
    thetas = algo.ask()
    assert np.array_equal(thetas[0], algo.mean)
    with pytest.raises(ValueError, match='landing point of each rollout'):
        algo.tell(thetas, np.zeros(25))
    with pytest.raises(ValueError, match='one landing point per return'):
        algo.tell(thetas, np.zeros(25), np.zeros((24, 2)))
    with pytest.raises(ValueError, match='first row of thetas must be the mean'):
        algo.tell(thetas[::-1], np.zeros(25), np.zeros((25, 2)))
    assert algo.evaluations == 0 and not algo.history
