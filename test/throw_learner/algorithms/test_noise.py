"""Learners under noise and failures (base.py, algorithms.run): each algorithm's rule for
failed samples (docs/theory.md, "Noise and failed rollouts"), a batch of failures, the stop rule
under noise, re-evaluation, and each row's seed."""
import math

import numpy as np
import pytest

from throw_protocols import EvaluatesAtOnce, Evaluated
from throw_learner.algorithms import ALGORITHMS, make_algorithm, row_seeds, run
from throw_sim.model import BatchEvaluator, ThrowConfig
from support import own

FAILING = [1, 4, 9, 16]


def told(name, failed_rows, seed=3):
    """The algorithm after one tell of a batch whose failed_rows failed."""
    algo = make_algorithm(name, dim=10, seed=seed, num_samples=25, **own(name))
    thetas = algo.ask()
    rewards, landings = BatchEvaluator().evaluate(thetas)
    failed = np.isin(np.arange(25), failed_rows)
    algo.tell(thetas, np.where(failed, -np.inf, rewards), np.where(failed[:, None], np.nan,
                                                                    landings), failed)
    return algo, thetas, rewards, landings, failed


@pytest.mark.parametrize('name', sorted(n for n in ALGORITHMS if ALGORITHMS[n].FAILED_ROWS == 'drop'))
def test_a_dropping_learner_learns_from_a_batch_as_if_its_failed_samples_were_not_in_it(name):
    algo, thetas, rewards, landings, failed = told(name, FAILING)
    alone = make_algorithm(name, dim=10, seed=3, num_samples=25, **own(name))
    alone.ask()
    if own(name):  # a contextual learner learns at the contexts of the rows it is told
        alone._told = alone.asked_contexts[~failed]
    alone._learn(thetas[~failed], rewards[~failed], landings[~failed], np.zeros(21, bool))
    assert np.array_equal(algo.mean, alone.mean) and np.array_equal(algo.cov, alone.cov)
    h = algo.history[-1]
    assert h.failures == 4 and algo.evaluations == 25
    assert h.mean_return == pytest.approx(np.mean(rewards[~failed]), rel=1e-12)


@pytest.mark.parametrize('name', ['cmaes', 'gn'])
def test_a_keeping_learner_ranks_a_failed_sample_below_every_other(name):
    algo, thetas, rewards, _landings, failed = told(name, FAILING)
    worst = make_algorithm(name, dim=10, seed=3, num_samples=25, **own(name))
    worst.ask()
    # the same as a batch whose failed samples returned -inf (an overflow) with no landing
    worst.tell(thetas, np.where(failed, -np.inf, rewards), np.full((25, 2), np.nan) * failed[:, None]
               + np.where(failed[:, None], 0.0, BatchEvaluator().evaluate(thetas)[1]))
    assert np.array_equal(algo.mean, worst.mean)
    assert algo.history[-1].failures == 4


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_a_batch_where_every_sample_failed_is_counted_and_reported_and_changes_nothing(name):
    algo = make_algorithm(name, dim=10, seed=1, num_samples=6, **own(name))
    thetas = algo.ask()
    rows = len(thetas)  # 6 but for cgn, whose 6 are per anchor
    before = (algo.mean.copy(), algo.cov.copy())
    algo.tell(thetas, np.full(rows, -np.inf), np.full((rows, 2), np.nan), np.ones(rows, bool))
    h = algo.history[-1]
    assert math.isnan(h.mean_return) and h.failures == rows and algo.evaluations == rows
    assert np.array_equal(algo.mean, before[0]) and np.array_equal(algo.cov, before[1])
    assert not algo.diverged_reason and algo.stop() == {}


def test_under_noise_two_averages_that_happen_to_agree_do_not_stop_a_run():
    for noisy, stops in ((False, True), (True, False)):
        algo = make_algorithm('em', dim=10, seed=0, noisy=noisy, tolerance=1e-3)
        for offset in (0.0, 1e-4):  # averages 1e-4 apart, of samples spread by ~100
            algo.tell(np.zeros((25, 10)), -1000.0 + offset + np.linspace(-100, 100, 25))
        assert ('tolerance' in algo.stop()) == stops


def test_re_evaluation_averages_each_samples_rollouts_and_counts_them_all():
    cfg = ThrowConfig(landing_noise=0.01)
    algo = make_algorithm('em', dim=10, seed=0, reevaluate=4, max_iterations=2, tolerance=0.0)
    seen = []

    class Recording(EvaluatesAtOnce):
        def __init__(self):
            self.model = BatchEvaluator(cfg)

        def evaluate(self, thetas, seeds=None, targets=None):
            seen.append((thetas.copy(), seeds.copy()))
            return self.model.evaluate(thetas, seeds)

    run(algo, Recording())
    assert algo.evaluations == 2 * 25 * 4 and [len(t) for t, _s in seen] == [100, 100]
    thetas, seeds = seen[0]
    assert np.array_equal(thetas[::4], thetas[1::4])  # each sample four times
    got = BatchEvaluator(cfg).evaluate(thetas, seeds)
    assert algo.history[0].mean_return == pytest.approx(got[0].mean(), rel=1e-12)


def test_each_rows_seed_is_its_own_however_a_run_is_cut_into_batches():
    whole = row_seeds(7, 0, 100)
    assert np.array_equal(np.concatenate([row_seeds(7, 0, 40), row_seeds(7, 40, 60)]), whole)
    assert len(set(whole.tolist())) == 100
    assert not set(whole.tolist()) & set(row_seeds(8, 0, 100).tolist())
    assert not set(whole.tolist()) & set(row_seeds(7, 0, 100, stream=1).tolist())


def test_every_batch_goes_out_with_its_rows_seeds_and_no_targets_of_one_target():
    from throw_protocols import Done

    sent = []

    class Seen:
        def submit(self, thetas, seeds=None, targets=None):
            sent.append((len(thetas), seeds, targets))
            return Done(BatchEvaluator().evaluate(thetas, seeds, targets))

    a, b = (make_algorithm('em', dim=10, seed=2, max_iterations=5) for _ in range(2))
    run(a, Seen())
    run(b, BatchEvaluator())
    assert [h.mean_return for h in a.history] == [h.mean_return for h in b.history]
    assert [(n, t) for n, _s, t in sent] == [(25, None)] * 5
    assert all(np.array_equal(s, row_seeds(2, 25 * i, 25)) for i, (_n, s, _t) in enumerate(sent))


def test_a_noisy_run_in_process_is_the_same_run_again_and_counts_its_failures():
    cfg = ThrowConfig(landing_noise=0.01, failure_rate=0.3)
    runs = []
    for _ in range(2):
        algo = make_algorithm('dmore', dim=10, seed=4, max_iterations=15, tolerance=0.0, noisy=True)
        run(algo, BatchEvaluator(cfg))
        runs.append(algo)
    assert [h.mean_return for h in runs[0].history] == [h.mean_return for h in runs[1].history]
    failures = sum(h.failures for h in runs[0].history)
    assert 0.2 * 375 < failures < 0.4 * 375
    assert runs[0].history[-1].mean_return > runs[0].history[0].mean_return  # it learns


def test_an_answer_that_carries_no_status_has_none_failed():
    got = Evaluated(np.zeros(3), np.zeros((3, 2)))
    assert not got.failed.any() and got.why == ('', '', '')


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_every_learner_completes_and_learns_with_30_percent_of_its_rollouts_failing(name):
    from throw_sim.engines import engine_for

    algo = make_algorithm(name, dim=10, seed=2, max_iterations=30, tolerance=0.0, noisy=True,
                          **own(name))
    stopped = run(algo, engine_for(ThrowConfig(failure_rate=0.3)))
    assert stopped == {'max_iterations': 30} and algo.evaluations == 30 * algo.num_samples
    share = sum(h.failures for h in algo.history) / algo.evaluations
    assert 0.25 < share < 0.35, share
    first, last = algo.history[0].mean_return, algo.history[-1].mean_return
    assert last > first + 0.2 * abs(first), (first, last)  # a fifth of the way, at least


def test_gn_whose_first_mean_rollout_failed_still_judges_its_steps_and_learns():
    """Seed 1's first batch at failure_rate 0.2 loses the mean's own rollout: the ratio
    test then has no return to compare with, and takes the model's."""
    from throw_sim.engines import engine_for

    evaluator = engine_for(ThrowConfig(failure_rate=0.2))
    algo = make_algorithm('gn', dim=10, seed=1, max_iterations=40, tolerance=0.0, noisy=True)
    run(algo, evaluator)
    assert algo.history[0].failures
    clean = engine_for(ThrowConfig()).evaluate(algo.final_policy[None])[0][0]
    assert clean > -10.0
