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


HEAVY = ('scipy.optimize', 'cma')

RUN_AFTER_LOADING = """
import json, sys
from throw_learner.algorithms import make_algorithm, run
from throw_learner.algorithms.base import load_solvers
from throw_sim.model import BatchEvaluator
from support import own
algo = make_algorithm(sys.argv[1], dim=10, seed=1, max_iterations=6, tolerance=0.0,
                      **own(sys.argv[1]))
load_solvers(algo)
before = {m for m in %r if m in sys.modules}
run(algo, BatchEvaluator())
print(json.dumps(sorted({m for m in %r if m in sys.modules} - before)))
""" % (HEAVY, HEAVY)


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_a_learners_solvers_are_loaded_before_its_run_not_during_it(name):
    """A learner that imports scipy's solvers or cma on first use names them in SOLVERS,
    which a served run loads before its clock starts: none is first imported by the run."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    test_dir = Path(__file__).resolve().parents[2]
    path = os.pathsep.join([str(test_dir), os.environ.get('PYTHONPATH', '')])
    out = subprocess.run([sys.executable, '-c', RUN_AFTER_LOADING, name], capture_output=True,
                         text=True, timeout=120, cwd=test_dir.parent,
                         env={**os.environ, 'PYTHONPATH': path})
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [], (name, ALGORITHMS[name].SOLVERS)


def _same_state(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for name in a:
        x, y = a[name], b[name]
        if isinstance(x, list):
            if len(x) != len(y) or not all(np.array_equal(u, v) for u, v in zip(x, y)):
                return False
        elif isinstance(x, np.ndarray):
            if not np.array_equal(x, y, equal_nan=True):
                return False
        elif x != y and not (x != x and y != y):  # nan is nan's own
            return False
    return True


@pytest.mark.parametrize('name', sorted(n for n, cls in ALGORITHMS.items() if cls.ASK_DRAWS_ONLY))
def test_a_learner_whose_ask_only_draws_changes_nothing_else_when_it_asks(name):
    """ASK_DRAWS_ONLY lets a run copy the state for its checkpoint after the next ask()
    (throw_learner/run.py): the state then must be the tell's but for the generator."""
    import copy

    algo = make_algorithm(name, dim=10, seed=2, num_samples=25, tolerance=0.0)
    evaluator = BatchEvaluator()
    for _ in range(8):
        before = copy.deepcopy(algo.state())
        thetas = algo.ask()
        after = algo.state()
        assert after['rng'] != before['rng']
        del before['rng'], after['rng']
        assert _same_state(before, after)
        got = evaluator.evaluate(thetas)
        algo.tell(thetas, got[0], got[1])
