"""Grid configs, loaded strictly (throw_experiments/grid_config.py, config_file.py)."""
import json

import pytest

from throw_experiments.config_file import ConfigError
from throw_experiments.grid_config import load_grid
from throw_learner.algorithms import ALGORITHMS, CONTEXTUAL_NAMES
from support import ROOT, TINY, write_config


def test_the_homework_grid_runs_ten_seeds_of_each_learner_and_its_findings_hold():
    """config/hw4.yaml as the homework asks: every homework learner on seeds 0-9 with
    batches of 25, at most 100 iterations, and every finding it declares holds."""
    from throw_experiments.grid import run_grid
    from throw_experiments.grid_stats import check_results, summary_rows

    grid = load_grid(ROOT / 'config' / 'hw4.yaml')
    results = run_grid(grid, jobs=2, progress=False)
    by_learner = {}
    for r in results:
        by_learner.setdefault(grid.configurations[r['configuration']].algorithm, set()).add(
            r['seed'])
        assert r['evaluations'] == 25 * r['iterations'] and r['iterations'] <= 100
    assert set(by_learner) == set(ALGORITHMS) - {'dmore', 'gn'} - CONTEXTUAL_NAMES
    assert all(seeds == set(range(10)) for seeds in by_learner.values())
    verdicts = check_results(grid, summary_rows(grid, results))
    assert [text for text, passed in verdicts if passed is False] == []


def test_the_benchmark_config_runs_every_learner_and_every_baseline():
    from throw_experiments.benchmark import BASELINES, load_art, trial

    art = load_art(ROOT / 'config' / 'art.yaml')
    assert (set(ALGORITHMS) - CONTEXTUAL_NAMES) | set(BASELINES) == \
        {e.algorithm for e in art.entries}
    for entry in art.entries:
        trace = trial(entry, seed=art.seed, budget=60)
        assert 60 <= trace.evaluations[-1] < 60 + 25, entry.key


@pytest.mark.parametrize('change, words', [
    (lambda d: d['configurations']['em'].update(algorithm='sgd'), "algorithm 'sgd' is not one of"),
    (lambda d: d['configurations']['em'].update(algorithm='cgn'), 'cgn is a contextual learner'),
    (lambda d: d['configurations']['em']['params'].update(lamda=3), 'takes no parameter(s) lamda'),
    (lambda d: d['configurations']['em']['params'].update(lam=-1.0), 'lam must be positive'),
    (lambda d: d['configurations']['em'].update(tolerance=-1), '`tolerance` must be'),
    (lambda d: d['configurations']['em'].update(colour='red'), 'unknown key(s) colour'),
    (lambda d: d.update(trials=1), '`trials` must be an integer in [2, 100000], got 1'),
    (lambda d: d.update(trials='ten'), '`trials` must be an integer'),
    (lambda d: d['figures']['f'].update(configurations=['nope']), 'unknown configuration(s) nope'),
    (lambda d: d.pop('configurations'), '`configurations` must map'),
    (lambda d: d.update(max_iteration=5), 'unknown key(s) max_iteration'),
    (lambda d: d.update(num_sample=5), 'unknown key(s) num_sample'),
    (lambda d: d.update(extras={'a': 1}), 'unknown key(s) extras'),
    (lambda d: d['figures']['f'].update(titel='x'), 'unknown key(s) titel'),
    (lambda d: d['figures']['f'].update(configurations=[{'em': 1}]), 'named by strings'),
    (lambda d: d['figures']['f'].update(configurations=[['em']]), 'named by strings'),
    (lambda d: d.update(name='..'), 'plain folder name'),
    (lambda d: d.update(name='a/b'), 'plain folder name'),
    (lambda d: d.update(seed=2**32), '`seed` must be an integer in [0, 2147483647]'),
    (lambda d: d.update(seed=2**31 - 2), 'go past the largest seed'),
    (lambda d: d['configurations']['em'].update(label=['x'] * 3), '`label` must be a string'),
    (lambda d: d.update(checks=[{'stat': 'final_median', 'configuration': 'nope'}]),
     'unknown configuration(s) nope'),
    (lambda d: d.update(checks=[{'stat': 'speed', 'best': True}]), '`stat` must be one of'),
])
def test_bad_configs_are_refused_with_the_reason(tmp_path, change, words):
    data = json.loads(json.dumps(TINY))
    change(data)
    with pytest.raises(ConfigError) as err:
        load_grid(write_config(tmp_path, data))
    assert words in str(err.value)


@pytest.mark.parametrize('text, words', [
    ('name: a\nname: b\ntrials: 2\n', "duplicate key 'name'"),
    ('name: x\ntrials: 2\nconfigurations:\n  a: {algorithm: em}\n  a: {algorithm: pg}\n',
     "duplicate key 'a'"),
    ('a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n'
     'c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nname: *c\n', 'aliases'),
])
def test_duplicate_keys_and_aliases_are_refused(tmp_path, text, words):
    with pytest.raises(ConfigError) as err:
        load_grid(write_config(tmp_path, text))
    assert words in str(err.value)
