"""MORE and dmore (throw_learner/algorithms/more.py) against docs/theory.md 6 and 6b."""
import numpy as np
import pytest

from throw_learner.algorithms import MORE
from throw_learner.algorithms.quadratic import fit_quadratic, quadratic_features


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
    for _trial in range(20):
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

        def value(m, quad=quad, lin=lin):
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
    from throw_learner.algorithms import DecoupledMORE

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
    from throw_learner.algorithms import DecoupledMORE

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


def more_dual_value(eta, omega, lam, lin2, epsilon, beta):
    """MORE's dual (docs/theory.md 6), written out."""
    import math

    d = lam.size
    m, s = eta - 2.0 * lam, eta + omega
    logdet = d * (math.log(2 * math.pi) + math.log(s)) - np.log(m).sum()
    return eta * epsilon - omega * beta + 0.5 * (
        (lin2 / m).sum() - eta * d * math.log(2 * math.pi) + s * logdet)


def test_mores_dual_solver_is_never_worse_than_a_general_one():
    """more_dual (Brent on eta, omega in closed form) against L-BFGS-B on both variables:
    its dual value is never above the general solver's, on models of every curvature."""
    import math

    from scipy.optimize import minimize

    from throw_learner.algorithms.more import more_dual

    rng = np.random.default_rng(5)
    for _ in range(60):
        d = int(rng.choice([2, 10, 70]))
        lam = rng.normal(size=d) * 10 ** rng.uniform(-3, 3)
        lin2 = (rng.normal(size=d) * 10 ** rng.uniform(-3, 3)) ** 2
        epsilon = rng.uniform(0.05, 1.0)
        beta = 0.5 * d * math.log(2 * math.pi * math.e) - rng.uniform(0.1, 2.0)
        eta_min = max(0.0, 2.0 * lam.max()) + 1e-6
        problem = (lam, lin2, epsilon, beta)
        general = minimize(lambda x, e=eta_min, p=problem: more_dual_value(
            e + math.exp(x[0]), math.exp(x[1]), *p), np.array([0.0, -3.0]), method='L-BFGS-B',
            bounds=[(-30.0, 30.0), (-30.0, 30.0)])
        eta, omega = more_dual(*problem)
        assert eta > eta_min - 1e-6 and omega > 0
        found = more_dual_value(eta, omega, *problem)
        assert found <= general.fun + 1e-9 * max(1.0, abs(general.fun))


@pytest.mark.parametrize('name, basis', [('more', 5), ('dmore', 5), ('dmore', 15)])
def test_an_update_precomputed_while_the_batch_is_out_is_bit_for_bit_the_same(name, basis):
    """precompute() (called by run() while a batch is evaluated) does the update's work
    that needs no returns; the learner told the same batches without it ends at the
    same bits, through failed rows (not precomputed for) and a precompute for a batch
    that is never told. At ℝ¹⁰ the fit is in sample space from the features, at ℝ³⁰
    from their kernel, its Cholesky factor precomputed."""
    from throw_learner.algorithms import make_algorithm
    from throw_sim.model import BatchEvaluator, ThrowConfig

    evaluator = BatchEvaluator(ThrowConfig(basis=basis))
    twins = [make_algorithm(name, dim=evaluator.cfg.num_params, seed=3, num_samples=25, pool=2,
                            tolerance=0.0) for _ in range(2)]
    used = 0
    for i in range(30):
        thetas = twins[0].ask()
        assert np.array_equal(thetas, twins[1].ask())
        rewards, landings = evaluator.evaluate(thetas)[:2]
        failed = np.zeros(len(thetas), dtype=bool)
        failed[:3] = i % 7 == 5
        stale = i % 11 == 4  # precomputed for other rows than those told: not used
        twins[0].precompute(thetas + 1.0 if stale else thetas)
        used += not stale and failed.sum() == 0
        for algo in twins:
            algo.tell(thetas, rewards, landings, failed=failed)
        assert twins[0]._prepared is None
        assert np.array_equal(twins[0].mean, twins[1].mean)
        assert np.array_equal(twins[0].cov, twins[1].cov)
    assert used > 20


def test_dmores_default_pool_grows_with_the_dimension():
    """Six batches at ℝ¹⁰ (the runs as they were), 7 samples a parameter above, at most
    500 samples; a pool given is the pool used, and a checkpoint's pool is held to it."""
    from throw_learner.algorithms import make_algorithm

    def pool(name, dim, **kw):
        return make_algorithm(name, dim=dim, seed=0, **kw).pool

    assert [pool('dmore', d) for d in (10, 30, 70, 200)] == [6, 9, 20, 20]
    assert pool('dmore', 70, num_samples=100) == 6 and pool('dmore', 70, num_samples=7) == 70
    assert pool('dmore', 70, pool=3) == 3
    assert [pool('more', d) for d in (10, 70)] == [4, 4]
    algo = make_algorithm('dmore', dim=30, seed=0, num_samples=25)
    state = algo.state_values()
    state['_samples'] = [np.zeros((25, 30))] * 10
    state['_returns'] = [np.zeros(25)] * 10
    assert 'sample pool' in algo.state_problem(state)
