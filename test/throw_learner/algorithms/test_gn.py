"""gn (throw_learner/algorithms/gn.py) against docs/theory.md 6c."""
import numpy as np
import pytest

from throw_protocols import EvaluatesAtOnce, Evaluated
from throw_sim.model import OPTIMUM
from throw_learner.algorithms.quadratic import fit_quadratic


def effort_and_landing(thetas, cfg=None):
    """(sum of u^2, landing point) of each row, from the model's return and landing (of
    cfg, the homework's if None)."""
    from throw_sim.model import BatchEvaluator, ThrowConfig

    cfg = cfg or ThrowConfig()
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
    from throw_learner.algorithms import LandingGaussNewton
    from throw_sim.model import BatchEvaluator, ThrowConfig

    cfg = ThrowConfig()
    algo, thetas = LandingGaussNewton(dim=10), np.random.default_rng(2).normal(0, 100, size=(80, 10))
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
    algo = LandingGaussNewton(dim=10)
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

    algo, ev = LandingGaussNewton(dim=10, seed=5, max_iterations=30, tolerance=0.0), BatchEvaluator()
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
    assert starts[-1] > OPTIMUM - 1e-3  # this seed gets there within 30 iterations


def test_gn_best_step_is_the_trust_region_solution_of_a_quadratic():
    """On a concave quadratic model the step is the exact trust-region step: the root
    eta of |(eta I - 2A)^-1 g| = radius in A's eigenbasis."""
    from throw_learner.algorithms import LandingGaussNewton
    from throw_learner.algorithms.more import eta_for_bound

    rng = np.random.default_rng(8)
    b = rng.normal(size=(10, 10))
    quad, grad = -(b @ b.T) / 2 - 0.1 * np.eye(10), rng.normal(size=10) * 50

    def model(step):
        return step @ quad @ step + grad @ step, 2 * quad @ step + grad

    algo = LandingGaussNewton(dim=10)
    algo.MODEL_HAS_HESSIAN = False  # a model of its value and gradient alone, as cgn's
    for radius in (0.05, 1.0, 1e3):
        algo.radius = radius
        step, gain = algo.best_step(model)
        lam, vecs = np.linalg.eigh(2 * quad)
        g_e = vecs.T @ grad
        eta = eta_for_bound(lambda e, g_e=g_e, lam=lam: 0.5 * float(((g_e / (e - lam)) ** 2).sum()),
                            0.5 * radius ** 2, 0.0)
        exact = vecs @ (g_e / (eta - lam))
        np.testing.assert_allclose(step, exact, rtol=1e-5, atol=1e-8 * radius)
        assert gain == pytest.approx(model(exact)[0], rel=1e-8)
        assert np.linalg.norm(step) <= radius * (1 + 1e-12)


def test_gn_needs_the_landing_points_and_the_mean_first():
    from throw_learner.algorithms import LandingGaussNewton

    algo = LandingGaussNewton(dim=10)
    thetas = algo.ask()
    assert np.array_equal(thetas[0], algo.mean)
    with pytest.raises(ValueError, match='landing point of each rollout'):
        algo.tell(thetas, np.zeros(25))
    with pytest.raises(ValueError, match='one landing point per return'):
        algo.tell(thetas, np.zeros(25), np.zeros((24, 2)))
    with pytest.raises(ValueError, match='first row of thetas must be the mean'):
        algo.tell(thetas[::-1], np.zeros(25), np.zeros((25, 2)))
    assert algo.evaluations == 0 and not algo.history


class Recording(EvaluatesAtOnce):
    """The model's evaluator, keeping the first row of each batch and its return."""

    def __init__(self, cfg):
        from throw_sim.model import BatchEvaluator

        self.model, self.judged = BatchEvaluator(cfg), []

    def evaluate(self, thetas, seeds=None, targets=None):
        got = self.model.evaluate(np.atleast_2d(thetas))
        self.judged.append((np.array(thetas[0]), float(got.rewards[0])))
        return got


@pytest.mark.parametrize('changes', [{'target': (50.0, -20.0)}, {'release_step': 10}])
def test_the_final_policy_is_the_last_mean_the_run_judged_not_an_untested_step(changes):
    from throw_learner.algorithms import LandingGaussNewton, run
    from throw_sim.model import ThrowConfig

    cfg = ThrowConfig(**changes)
    untested = 0
    for seed in range(4):
        algo = LandingGaussNewton(dim=10, seed=seed, max_iterations=40, tolerance=0.0)
        evaluator = Recording(cfg)
        run(algo, evaluator)
        judged = [r for theta, r in evaluator.judged if np.array_equal(theta, algo.final_policy)]
        assert judged, seed  # it was evaluated, as a batch's mean
        assert judged[-1] == evaluator.model.evaluate(algo.final_policy[None])[0][0]
        untested += not np.array_equal(algo.mean, algo.final_policy)
    assert untested  # the last step is the model's proposal, and the result is not it


def test_gn_models_hessian_is_its_gradients_derivative():
    from throw_learner.algorithms.gn_models import ModelReturn

    rng = np.random.default_rng(1)
    a, curv = rng.normal(size=(6, 6)), rng.normal(size=(2, 6, 6))
    model = ModelReturn(a + a.T, rng.normal(size=6), -3.0, rng.normal(size=2),
                        curv + curv.transpose(0, 2, 1), rng.normal(size=(2, 6)), rng.normal(size=2))
    s, h = rng.normal(size=6), 1e-5
    for k, e in enumerate(np.eye(6)):
        assert (model(s + h * e)[0] - model(s - h * e)[0]) / (2 * h) \
            == pytest.approx(model(s)[1][k], rel=1e-7)
        np.testing.assert_allclose((model(s + h * e)[1] - model(s - h * e)[1]) / (2 * h),
                                   model.hessian(s)[k], rtol=1e-6, atol=1e-6)
    # Gauss-Newton's leaves out the landing's own curvature, and only that
    weights = 2 * model.alpha * model.landing(s)[0] + model.beta
    np.testing.assert_allclose(model.hessian(s) - model.hessian(s, gauss_newton=True),
                               2 * np.tensordot(weights, model.curv, axes=1), atol=1e-9)


def fit_of_every_sample(algo, frame_rows=None):
    """(A, alpha, beta) of one least-squares fit of the reward model's terms (gn's blocks)
    to every sample algo holds, in the frame of its first frame_rows samples (all if
    None): the model gn's folds must give."""
    from throw_learner.algorithms.quadratic import block_features, block_quadratic_of, block_size

    x, r, b = algo._samples, algo._returns, algo._landings
    centre, scale = x[:frame_rows].mean(axis=0), float(x[:frame_rows].std())
    terms = np.hstack([block_features((x - centre) / scale, algo.blocks),
                       np.einsum('ij,ij->i', b, b)[:, None], b])
    coef = np.linalg.lstsq(terms, r, rcond=None)[0]
    d, k = algo.dim, block_size(algo.dim, algo.blocks)
    quad = block_quadratic_of(coef[:k] / np.r_[np.full(k - d - 1, scale ** 2), np.full(d, scale), 1.0],
                              d, algo.blocks)[0]
    return quad, coef[k], coef[k + 1:]


def test_gns_reward_fit_batch_by_batch_is_the_least_squares_of_every_sample():
    """The QR factor folded a batch at a time, in the frame of the first batches, gives
    the model that one least-squares fit of every sample gives."""
    from throw_learner.algorithms import LandingGaussNewton, run
    from throw_sim.model import BatchEvaluator

    algo = LandingGaussNewton(dim=10, seed=3, max_iterations=12, tolerance=0.0)
    run(algo, BatchEvaluator())
    assert len(algo._batch_sizes) == 12 and algo._fit.batches == 12
    quad, alpha, beta = fit_of_every_sample(algo)
    got = algo.reward_model()
    np.testing.assert_allclose(got[0], quad, rtol=1e-6, atol=1e-9 * np.abs(quad).max())
    assert got[2] == pytest.approx(alpha, rel=1e-8)
    np.testing.assert_allclose(got[3], beta, rtol=1e-8)


@pytest.mark.parametrize('basis, stop_after', [(5, 3), (5, 4), (5, 9), (15, 11), (15, 14)])
def test_a_gn_restored_from_its_state_refits_its_models_bit_for_bit(basis, stop_after):
    """At R^10, and at R^30 (its model in blocks, folded by QR updates, batches it
    explains left out) before and after its first model."""
    from throw_learner.algorithms import LandingGaussNewton, run
    from throw_sim.model import BatchEvaluator, ThrowConfig

    cfg = ThrowConfig(basis=basis)
    settings = dict(dim=cfg.num_params, seed=4, max_iterations=14 + 3 * (basis > 5),
                    tolerance=0.0)
    whole = LandingGaussNewton(**settings)
    run(whole, BatchEvaluator(cfg))
    part = LandingGaussNewton(**settings)
    run(part, BatchEvaluator(cfg), should_stop=lambda: len(part.history) >= stop_after)
    resumed = LandingGaussNewton(**settings)
    resumed.restore(part.state())
    run(resumed, BatchEvaluator(cfg))
    assert [h.mean_return for h in resumed.history] == [h.mean_return for h in whole.history]
    np.testing.assert_array_equal(resumed.mean, whole.mean)
    np.testing.assert_array_equal(resumed._fit.factor, whole._fit.factor)


@pytest.mark.parametrize('basis', [5, 35])
def test_the_effort_of_one_joints_weights_does_not_depend_on_the_others(basis):
    """Each joint's DMP drives its own PD loop on its own double integrator, so the effort
    is a sum of one quadratic a joint: its second difference across two joints' weights
    is zero, to rounding, and within a joint it is not. gn's blocks rest on this."""
    from throw_sim.model import ThrowConfig

    cfg = ThrowConfig(basis=basis)
    base = np.random.default_rng(basis).normal(0, 100, cfg.num_params)

    def second_difference(i, j, h=50.0):
        steps = np.zeros((4, cfg.num_params))
        steps[[1, 3], i] += h
        steps[[2, 3], j] += h
        e = effort_and_landing(base + steps, cfg)[0]
        return e[3] - e[1] - e[2] + e[0], np.abs(e).max()

    for i, j in ((0, basis), (basis - 1, basis), (1, 2 * basis - 2)):
        across, size = second_difference(i, j)
        assert abs(across) < 1e-9 * size, (i, j, across)
    within = [abs(second_difference(i, i + 1)[0]) for i in (0, basis)]
    assert min(within) > 1e-3


@pytest.mark.parametrize('noise', [0.0, 1e-3])
def test_gns_model_in_blocks_is_the_least_squares_of_every_sample_with_batches_left_out(
        noise, monkeypatch):
    """At R^30 the reward model is one quadratic a joint, folded by QR updates; a batch
    the model explains to rounding is left out, which leaves the least squares where it
    is, and a batch it does not explain (returns with noise) is folded. Either way the
    model is the least squares of every sample."""
    from throw_learner.algorithms import gn_models as module
    from throw_learner.algorithms import LandingGaussNewton, run
    from throw_sim.model import BatchEvaluator, ThrowConfig

    folds = []
    fold = module.fold_rows
    monkeypatch.setattr(module, 'fold_rows', lambda factor, rows: folds.append(1) or fold(factor, rows))
    exact = BatchEvaluator(ThrowConfig(basis=15))
    rng = np.random.default_rng(8)

    class Noisy(EvaluatesAtOnce):
        def evaluate(self, thetas, seeds=None, targets=None):
            rewards, landing = exact.evaluate(thetas)
            return Evaluated(rewards + noise * rng.normal(size=len(rewards)), landing)

    algo = LandingGaussNewton(dim=30, seed=5, max_iterations=20, tolerance=0.0)
    run(algo, Noisy())
    assert algo.blocks == 2 and algo.reward_terms() == 2 * 120 + 30 + 1 + 3
    first, later = algo._fit.first, len(algo._batch_sizes) - algo._fit.first
    assert first == 12 and later == 8
    assert (len(folds) == later) if noise else (len(folds) < later)
    quad, alpha, beta = fit_of_every_sample(algo, first * 25)
    got = algo.reward_model()
    np.testing.assert_allclose(got[0], quad, rtol=1e-6, atol=1e-7 * np.abs(quad).max())
    assert got[2] == pytest.approx(alpha, rel=1e-7)
    np.testing.assert_allclose(got[3], beta, rtol=1e-7)


@pytest.mark.parametrize('blocks', [3, -1, 2.0, True])
def test_gns_blocks_must_divide_theta(blocks):
    from throw_learner.algorithms import make_algorithm

    with pytest.raises(ValueError, match='blocks must be a whole number that divides the 10'):
        make_algorithm('gn', dim=10, blocks=blocks)


@pytest.mark.parametrize('dim, blocks, want', [(10, 0, 1), (30, 0, 2), (70, 0, 2), (31, 0, 1),
                                               (10, 2, 2), (70, 1, 1), (70, 7, 7)])
def test_gns_default_blocks_follow_the_size_of_theta(dim, blocks, want):
    from throw_learner.algorithms import make_algorithm

    assert make_algorithm('gn', dim=dim, blocks=blocks).blocks == want
