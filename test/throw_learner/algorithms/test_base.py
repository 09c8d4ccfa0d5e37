"""What every algorithm shares (throw_learner/algorithms/base.py): the stopping rules,
divergence, tell()'s checks, seeding and the initial sigma."""
import numpy as np
import pytest

from throw_learner.algorithms import ALGORITHMS, make_algorithm, run
from throw_sim.model import BatchEvaluator


def test_same_seed_same_run_other_seed_other_run():
    ev = BatchEvaluator()
    a, b, c = (make_algorithm('em', dim=10, seed=s) for s in (5, 5, 6))
    for algo in (a, b, c):
        run(algo, ev)
    assert [h.mean_return for h in a.history] == [h.mean_return for h in b.history]
    assert np.array_equal(a.mean, b.mean)
    assert [h.mean_return for h in a.history] != [h.mean_return for h in c.history]


def test_max_iterations_rule():
    pg = make_algorithm('pg', dim=10, max_iterations=7, tolerance=0.0)
    assert run(pg, BatchEvaluator()) == {'max_iterations': 7}
    assert len(pg.history) == 7 and pg.evaluations == 7 * 25


def test_overflow_to_inf_is_divergence_not_an_exception():
    pg = make_algorithm('pg', dim=10, baseline='none')
    thetas = pg.ask()
    pg.tell(thetas, np.full(25, -np.inf))
    assert 'diverged' in pg.stop()


def test_tell_checks_shapes():
    em = make_algorithm('em', dim=10)
    with pytest.raises(ValueError, match='shape'):
        em.tell(np.zeros((3, 10)), np.zeros(4))


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
@pytest.mark.parametrize('sigma', [1e-200, 1e200, -1.0, float('nan'), float('inf')])
def test_initial_sigma_whose_square_is_not_a_normal_float_is_refused(name, sigma):
    with pytest.raises(ValueError, match='sigma'):
        make_algorithm(name, dim=10, sigma=sigma)


@pytest.mark.parametrize('name', ['em', 'pg'])
def test_smallest_accepted_sigma_runs_without_a_linear_algebra_error(name):
    algo = make_algorithm(name, dim=10, sigma=1.5e-154, max_iterations=3, tolerance=0.0)
    stop = run(algo, BatchEvaluator())
    # a step of 1/sigma^2 on PG's mean overflows: that is divergence, reported, not a crash
    assert len(algo.history) == 3 or 'diverged' in stop


@pytest.mark.parametrize('seed', [-1, 2**31, 2**40, 1.5, True])
def test_seeds_outside_the_range_are_refused(seed):
    with pytest.raises(ValueError, match='seed'):
        make_algorithm('cmaes', dim=10, seed=seed)
