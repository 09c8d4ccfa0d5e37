"""docs/plugins.md: its example is a plugin that passes the checks a plugin meets when it
is installed, learns on the homework's model, and resumes from its checkpoint as the
run that never stopped."""
import re

import numpy as np

from support import ROOT


def example_class():
    text = (ROOT / 'docs' / 'plugins.md').read_text()
    (code,) = re.findall(r'```python\n(.*?)```', text, re.S)
    scope = {}
    exec(compile(code, 'docs/plugins.md', 'exec'), scope)  # noqa: S102 - the doc's own example
    return scope['MomentumCEM']


def test_the_docs_example_passes_a_plugins_checks_and_learns(tmp_path):
    from throw_learner.algorithms import BUILT_IN, run
    from throw_learner.algorithms.plugins import interface_problem
    from throw_sim.model import BatchEvaluator

    cls = example_class()
    assert interface_problem(cls, 'momentum_cem', BUILT_IN) == ''
    algo = cls(dim=10, seed=1, max_iterations=40, tolerance=0.0)
    run(algo, BatchEvaluator())
    assert algo.history[-1].mean_return > 100 * algo.history[0].mean_return


def test_the_docs_example_resumes_bit_for_bit_with_its_own_state(tmp_path, monkeypatch):
    from throw_learner import checkpoint
    from throw_learner.algorithms import ALGORITHMS, make_algorithm, run
    from throw_sim.model import BatchEvaluator

    cls = example_class()
    monkeypatch.setitem(ALGORITHMS, cls.name, cls)
    whole = make_algorithm(cls.name, dim=10, seed=3, max_iterations=12, tolerance=0.0)
    run(whole, BatchEvaluator())
    half = make_algorithm(cls.name, dim=10, seed=3, max_iterations=12, tolerance=0.0)
    run(half, BatchEvaluator(), should_stop=lambda: len(half.history) >= 5)
    checkpoint.save(tmp_path, half)
    resumed, _meta = checkpoint.load(tmp_path)
    assert np.array_equal(resumed.velocity, half.velocity) and resumed.velocity.any()
    run(resumed, BatchEvaluator())
    assert [h.mean_return for h in resumed.history] == [h.mean_return for h in whole.history]
    assert np.array_equal(resumed.mean, whole.mean)
