"""The registry, the one factory and run() (throw_learner/algorithms/__init__.py), over every
algorithm."""
import json

import numpy as np
import pytest

from throw_learner.algorithms import ALGORITHMS, make_algorithm, run
from throw_sim.model import BatchEvaluator
from support import own


@pytest.mark.parametrize('kwargs', [
    dict(name='xx'), dict(name='em', lam=0.0), dict(name='pg', baseline='median'),
    dict(name='pg', alpha=-1.0), dict(name='em', num_samples=1), dict(name='em', max_iterations=0),
    dict(name='em', tolerance=-1.0),
])
def test_bad_hyperparameters_are_refused(kwargs):
    with pytest.raises(ValueError):
        make_algorithm(kwargs.pop('name'), dim=10, **kwargs)


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_every_algorithm_shapes_determinism_stop_rules_and_rebuild(name):
    ev = BatchEvaluator()
    a, b = (make_algorithm(name, dim=10, seed=11, max_iterations=5, tolerance=0.0, **own(name))
            for _ in range(2))
    thetas = a.ask()
    rows = a.num_samples  # 25 but for cgn, whose 25 are per anchor
    assert thetas.shape == (rows, 10) and np.all(np.isfinite(thetas))
    # a contextual learner's rows at their contexts, as run() evaluates them
    a.tell(thetas, *ev.evaluate(thetas, **({'targets': a.asked_contexts} if own(name) else {})))
    assert a.mean.shape == (10,) and a.cov.shape == (10, 10) and a.std.shape == (10,)
    assert run(a, ev) == {'max_iterations': 5} and a.evaluations == 5 * rows
    run(b, ev)
    assert [h.mean_return for h in a.history] == [h.mean_return for h in b.history]
    assert np.array_equal(a.mean, b.mean)
    # result.json's parameters rebuild the same algorithm
    again = make_algorithm(name, seed=11, **json.loads(json.dumps(a.params())))
    run(again, ev)
    assert [h.mean_return for h in again.history] == [h.mean_return for h in a.history]
    assert again.params() == a.params()
    with pytest.raises(ValueError, match=f'{name} takes no parameter.s. bogus .it takes'):
        make_algorithm(name, dim=10, bogus=1.0)


class Vanished(RuntimeError):
    pass


class Submitting:
    """An evaluator that logs when each batch goes out and is waited for."""

    def __init__(self, log, fail_at=None):
        self.inner, self.log, self.fail_at, self.sent = BatchEvaluator(), log, fail_at, 0

    def submit(self, thetas, seeds=None, targets=None):
        self.sent += 1
        if self.sent == self.fail_at:
            raise Vanished('the simulators vanished')
        self.log.append(('sent', self.sent))
        outer = self

        class Batch:
            def result(self):
                outer.log.append(('waited', outer.sent))
                return outer.inner.evaluate(thetas)
        return Batch()


class LateWork:
    """An observer whose work of each iteration waits for the next batch to be out."""

    def __init__(self, log):
        self.log, self.due = log, None

    def told(self, algo):
        self.due = len(algo.history)

    def sent(self):
        if self.due is not None:
            self.log.append(('late work of iteration', self.due))
            self.due = None


def test_an_iterations_late_work_is_done_while_the_next_batch_is_out_and_always_done():
    log = []
    algo = make_algorithm('em', dim=10, seed=0, max_iterations=3, tolerance=0.0)
    run(algo, Submitting(log), LateWork(log))
    assert log == [('sent', 1), ('waited', 1),
                   ('sent', 2), ('late work of iteration', 1), ('waited', 2),
                   ('sent', 3), ('late work of iteration', 2), ('waited', 3),
                   ('late work of iteration', 3)]
    same = make_algorithm('em', dim=10, seed=0, max_iterations=3, tolerance=0.0)
    run(same, BatchEvaluator())
    assert np.array_equal(same.mean, algo.mean)
    log.clear()
    with pytest.raises(Vanished):
        run(make_algorithm('em', dim=10, seed=0), Submitting(log, fail_at=2), LateWork(log))
    assert log[-1] == ('late work of iteration', 1)
