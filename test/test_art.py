"""aRT as COCO defines it, on traces small enough to count by hand."""
import math

import numpy as np
import pytest

from throw_learner.art import Trace, average_runtime, ecdf, format_art


def traces():
    # R* = 0 here; regret of a batch's best = -best.
    return [Trace.of_batches([10, 10, 10], [-5.0, -0.5, -0.05]),   # reaches 1 at 20, 0.1 at 30
            Trace.of_batches([10, 10, 10, 10], [-50.0, -3.0, -2.0, -0.9]),  # 1 at 40, 0.1 never
            Trace.of_batches([25, 25], [-0.01, -0.2])]             # both at 25 (best so far)


def test_art_sums_every_trial_and_divides_by_the_successes():
    t1, t01 = (average_runtime(traces(), target, r_star=0.0) for target in (1.0, 0.1))
    assert (t1.successes, t1.trials) == (3, 3)
    assert t1.art_evaluations == (20 + 40 + 25) / 3
    assert t1.art_batches == (2 + 4 + 1) / 3
    assert t1.runtimes == (20, 40, 25)
    # the unsuccessful trial counts with all it spent (40 evaluations, 4 batches)
    assert (t01.successes, t01.runtimes) == (2, (30, None, 25))
    assert t01.art_evaluations == (30 + 40 + 25) / 2
    assert t01.art_batches == (3 + 4 + 1) / 2


def test_no_success_is_infinite_and_printed_as_a_dash():
    none = average_runtime(traces(), 1e-6, r_star=0.0)
    assert none.successes == 0 and math.isinf(none.art_evaluations)
    assert format_art(none.art_evaluations, 0, 3) == '– (0/3)'
    assert format_art(1011.4, 15, 15) == '1011 (15/15)'


def test_the_target_is_reached_at_the_boundary_and_non_finite_returns_are_no_progress():
    trace = Trace.of_batches([5, 5], [float('-inf'), -1.0])
    assert trace.best == (-math.inf, -1.0)
    assert average_runtime([trace], 1.0, r_star=0.0).runtimes == (10,)
    with pytest.raises(ValueError):
        Trace.of_batches([5, 0], [-1.0, -1.0])
    with pytest.raises(ValueError):
        average_runtime([], 1.0)


def test_ecdf_counts_trial_target_pairs():
    rts = [average_runtime(traces(), t, r_star=0.0) for t in (1.0, 0.1)]  # 6 pairs, 5 reached
    np.testing.assert_allclose(ecdf(rts, [10, 20, 25, 30, 40, 1000]),
                               np.array([0, 1, 3, 4, 5, 5]) / 6)


def write(tmp_path, text):
    path = tmp_path / 'art.yaml'
    path.write_text(text)
    return path


SMALL = '''
name: small
trials: 2
seed: 3
budget: 60
configurations:
  dmore: {algorithm: dmore, num_samples: 10}
  pycma: {algorithm: pycma, params: {sigma: 100.0}}
  lq: {algorithm: lq_cma}
'''


def test_a_small_benchmark_is_deterministic_and_writes_its_tables(tmp_path):
    from throw_learner.benchmark import load_art, run_all
    from throw_learner.experiments import main

    config = load_art(write(tmp_path, SMALL))
    once, again = run_all(config, jobs=1), run_all(config, jobs=2)
    assert once == again
    for key, traces in once.items():
        assert len(traces) == 2 and all(t.spent <= 60 for t in traces), key
        assert all(t.spent >= 60 - (10 if key != 'lq' else 0) for t in traces), key
    assert once['lq'][0].evaluations[:3] == (1, 2, 3)  # one evaluation per call
    assert main([str(write(tmp_path, SMALL)), '--out', str(tmp_path / 'out'), '--jobs', '1']) == 0
    table = (tmp_path / 'out' / 'small' / 'summary.md').read_text()
    assert '| dmore |' in table and 'Iterations' in table
    assert (tmp_path / 'out' / 'small' / 'ecdf.png').stat().st_size > 1000
    rows = (tmp_path / 'out' / 'small' / 'summary.csv').read_text().splitlines()
    assert rows[0].startswith('configuration,target,successes') and len(rows) == 1 + 3 * 5


@pytest.mark.parametrize('text, says', [
    (SMALL + 'extra: 1\n', 'unknown key(s) extra'),
    (SMALL.replace('num_samples: 10', 'num_samples: 10, lam: 3'), 'unknown key(s) lam'),
    (SMALL.replace('num_samples: 10', 'num_samples: 10, params: {lam: 3}'),
     'dmore takes no parameter(s) lam'),
    (SMALL.replace('{sigma: 100.0}', '{popsize: 4}'), 'pycma takes only sigma'),
    (SMALL.replace('budget: 60', 'budget: 1'), 'budget must be an integer'),
    (SMALL.replace('name: small', 'name: ../x'), 'plain folder name'),
    (SMALL + 'targets: [0]\n', 'targets must be a list of positive regrets'),
])
def test_bad_benchmark_configs_are_refused_by_name(tmp_path, capsys, text, says):
    from throw_learner.experiments import main

    assert main([str(write(tmp_path, text)), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count('\n') == 1, err
    assert not (tmp_path / 'out').exists()


def test_grid_only_options_are_refused_for_a_benchmark_and_trials_apply(tmp_path, capsys):
    from throw_learner.experiments import main

    config = str(write(tmp_path, SMALL))
    for extra in (['--backend', 'ros'], ['--sweep', '3'], ['--max-iterations', '5']):
        assert main([config, '--out', str(tmp_path / 'out'), *extra]) == 2
        err = capsys.readouterr().err
        assert 'is a benchmark config' in err and extra[0] in err and err.count('\n') == 1
    assert not (tmp_path / 'out').exists()
    assert main([config, '--out', str(tmp_path / 'out'), '--jobs', '1', '--trials', '1']) == 0
    assert '(seeds 3–3)' in (tmp_path / 'out' / 'small' / 'summary.md').read_text()
