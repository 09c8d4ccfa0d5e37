"""throw_experiments: config checking, outputs, determinism, the seeds sweep, the ROS backend."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from throw_learner.algorithms import ALGORITHMS
from throw_learner.experiments import ConfigError, load_grid, run_grid

ROOT = Path(__file__).resolve().parent.parent

TINY = {
    'name': 'tiny', 'trials': 3, 'seed': 4, 'num_samples': 25, 'max_iterations': 6,
    'configurations': {
        'em': {'label': 'EM', 'algorithm': 'em', 'params': {'lam': 7.0}, 'tolerance': 1e-3},
        'pg_none': {'algorithm': 'pg', 'params': {'alpha': 0.1, 'baseline': 'none'}},
        'more': {'algorithm': 'more', 'params': {'epsilon': 0.5}},
        'cmaes': {'algorithm': 'cmaes'},
    },
    'figures': {'f': {'title': 'tiny', 'configurations': ['em', 'pg_none', 'more']}},
}


def write(tmp_path, data, name='grid.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, allow_unicode=True) if not isinstance(data, str) else data)
    return path


def experiments(*args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'throw_learner.experiments', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def test_shipped_configs_load_and_cover_every_algorithm():
    from throw_learner.benchmark import BASELINES, load_art

    grid = load_grid(ROOT / 'config' / 'hw4.yaml')
    art = load_art(ROOT / 'config' / 'art.yaml')
    assert grid.trials == 10 and grid.num_samples == 25 and grid.max_iterations == 100
    assert art.trials == 15 and art.budget == 2500 and set(BASELINES) <= {
        e.algorithm for e in art.entries}
    # the homework's grid has the homework's learners (issue 11 added dmore and gn); the
    # aRT benchmark has them all
    assert {c.algorithm for c in grid.configurations.values()} == set(ALGORITHMS) - {'dmore',
                                                                                      'gn'}
    assert set(ALGORITHMS) <= {e.algorithm for e in art.entries}
    assert {'q1_em_lambda', 'q2_pg_no_baseline', 'q3_pg_baseline', 'q4_pg_alpha',
            'q5_learned_sigma', 'all_algorithms'} <= set(grid.figures)


@pytest.mark.parametrize('change, words', [
    (lambda d: d['configurations']['em'].update(algorithm='sgd'), "algorithm 'sgd' is not one of"),
    (lambda d: d['configurations']['em']['params'].update(lamda=3), 'takes no parameter(s) lamda'),
    (lambda d: d['configurations']['em']['params'].update(lam=-1.0), 'lam must be positive'),
    (lambda d: d['configurations']['em'].update(tolerance=-1), '`tolerance` must be'),
    (lambda d: d['configurations']['em'].update(colour='red'), 'unknown key(s) colour'),
    (lambda d: d.update(trials=1), '`trials` must be at least 2'),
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
    (lambda d: d.update(seed=2**32), '`seed` must be at most'),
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
        load_grid(write(tmp_path, data))
    assert words in str(err.value)


def test_bad_config_files_exit_2_with_one_line(tmp_path):
    for path, words in ((tmp_path / 'missing.yaml', 'cannot read'),
                        (write(tmp_path, 'name: [unclosed', 'broken.yaml'), 'not valid YAML'),
                        (write(tmp_path, '- a list', 'list.yaml'), 'mapping at the top')):
        done = experiments(str(path), '--quiet')
        assert done.returncode == 2
        assert done.stderr.count('\n') == 1 and words in done.stderr, done.stderr


def test_a_grid_writes_figures_tables_and_throws(tmp_path):
    done = experiments(str(write(tmp_path, TINY)), '--out', str(tmp_path / 'out'), '--jobs', '2')
    assert done.returncode == 0, done.stderr
    out = tmp_path / 'out' / 'tiny'
    for name in ('f.png', 'f.csv', 'summary.md', 'summary.csv', 'runs.json', 'throw_em.png',
                 'throw_more.png'):
        assert (out / name).stat().st_size > 0, name
    rows = {r['configuration']: r for r in csv.DictReader(open(out / 'summary.csv'))}
    assert set(rows) == set(TINY['configurations'])
    assert int(rows['more']['trials']) == 3 and float(rows['more']['evaluations']) == 150
    runs = json.loads((out / 'runs.json').read_text())
    assert len(runs) == 12 and not any(r['status'] == 'crashed' for r in runs)
    with open(out / 'f.csv') as f:
        header = next(csv.reader(f))
    assert header[:5] == ['iteration', 'em_mean', 'em_ci95_low', 'em_ci95_high', 'em_trials']
    assert 'nan' not in (out / 'f.csv').read_text().lower()
    assert '## Checks' in (out / 'summary.md').read_text()


def test_grid_results_do_not_depend_on_the_number_of_workers(tmp_path):
    grid = load_grid(write(tmp_path, TINY))
    one = run_grid(grid, jobs=1, progress=False)
    two = run_grid(grid, jobs=2, progress=False)
    strip = [[(r['configuration'], r['seed'], r['returns'], r['final_mean']) for r in rs]
             for rs in (one, two)]
    assert strip[0] == strip[1]


def test_seed_sweep_runs_every_configuration_without_crashing(tmp_path):
    done = experiments(str(ROOT / 'config' / 'hw4.yaml'), '--sweep', '4', '--max-iterations', '8',
                       '--out', str(tmp_path), '--quiet')
    assert done.returncode == 0, done.stderr
    runs = json.loads((tmp_path / 'hw4_sweep4' / 'runs.json').read_text())
    assert len(runs) == 4 * 12
    assert [r for r in runs if r['status'] == 'crashed'] == []
    assert 'PASS: crashed runs: 0' in done.stdout


@pytest.mark.ros
def test_ros_backend_gives_the_same_numbers(tmp_path, start_node, ros_client):
    start_node('throw_sim')
    start_node('throw_sim', extra_args=['-r', '__ns:=/second'])  # found by discovery
    assert ros_client.wait_for_service(15.0)
    path = write(tmp_path, TINY)
    done = experiments(str(path), '--backend', 'ros', '--out', str(tmp_path), '--quiet')
    assert done.returncode == 0, done.stderr
    ros = json.loads((tmp_path / 'tiny_ros' / 'runs.json').read_text())
    local = run_grid(load_grid(path), jobs=1, progress=False)
    assert [(r['returns'], r['final_mean']) for r in ros] == \
        [([v for v in r['returns']], r['final_mean']) for r in local]


def test_ros_backend_without_a_simulator_fails_clearly(tmp_path):
    done = experiments(str(write(tmp_path, TINY)), '--backend', 'ros', '--service',
                       '/nobody/evaluate', '--service-timeout', '1', '--quiet',
                       '--out', str(tmp_path))
    assert done.returncode == 2
    assert '/nobody/evaluate did not appear' in done.stderr and 'Traceback' not in done.stderr


@pytest.mark.parametrize('text, words', [
    ('name: a\nname: b\ntrials: 2\n', "duplicate key 'name'"),
    ('name: x\ntrials: 2\nconfigurations:\n  a: {algorithm: em}\n  a: {algorithm: pg}\n',
     "duplicate key 'a'"),
    ('a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n'
     'c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nname: *c\n', 'aliases'),
])
def test_duplicate_keys_and_aliases_are_refused(tmp_path, text, words):
    with pytest.raises(ConfigError) as err:
        load_grid(write(tmp_path, text))
    assert words in str(err.value)


def test_a_file_that_is_not_utf8_and_an_unwritable_out_exit_2_at_once(tmp_path):
    latin = tmp_path / 'latin.yaml'
    latin.write_bytes('name: caf\xe9\n'.encode('latin-1'))
    done = experiments(str(latin), '--quiet')
    assert done.returncode == 2 and 'not UTF-8' in done.stderr and done.stderr.count('\n') == 1
    a_file = tmp_path / 'file'
    a_file.write_text('')
    done = experiments(str(write(tmp_path, TINY)), '--quiet', '--out', str(a_file))
    assert done.returncode == 2 and '--out: cannot write into' in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr and not (tmp_path / 'file' / 'tiny').exists()


def test_runs_json_is_strict_json_even_with_an_overflowed_mean():
    from throw_learner.grid_report import runs_json

    text = runs_json([{'configuration': 'x', 'returns': [-1.0, float('-inf')],
                       'final_mean': [float('nan'), 1.0, float('inf')]}])
    assert 'NaN' not in text and 'Infinity' not in text
    assert json.loads(text)[0]['final_mean'] == [None, 1.0, None]


def test_checks_are_declared_in_the_config_and_can_fail(tmp_path):
    from throw_learner.grid_stats import check_results, summary_rows

    data = json.loads(json.dumps(TINY))
    data['checks'] = [{'label': 'em median {value}', 'configuration': 'em',
                       'stat': 'final_median', 'min': 0.0},
                      {'label': 'pg diverges', 'configuration': 'pg_none',
                       'stat': 'diverged_fraction', 'min': 0.5},
                      {'label': 'order {values}', 'increasing': ['em', 'more'],
                       'stat': 'final_median'}]
    grid = load_grid(write(tmp_path, data))
    results = run_grid(grid, jobs=1, progress=False)
    verdicts = check_results(grid, summary_rows(grid, results))
    assert verdicts[0][0].startswith('em median -') and verdicts[0][1] is False
    assert verdicts[-1] == ('crashed runs: 0', True)


def test_curves_hold_a_converged_run_and_end_a_diverged_one():
    from scipy import stats

    from throw_learner.grid_stats import curves, mean_and_band

    results = [{'configuration': 'a', 'returns': [-4.0, -2.0], 'status': 'converged'},
               {'configuration': 'a', 'returns': [-6.0, float('-inf')], 'status': 'diverged'},
               {'configuration': 'a', 'returns': [-5.0, -3.0, -1.0], 'status': 'max_iterations'},
               {'configuration': 'b', 'returns': [-1.0], 'status': 'converged'}]
    rows = curves(results, 'a', 3)
    assert rows.tolist()[0] == [-4.0, -2.0, -2.0] and rows[1, 0] == -6.0
    assert all(v != v for v in rows[1, 1:])  # NaN after divergence
    mean, half, n = mean_and_band(rows)
    assert n.tolist() == [3, 2, 2] and mean[0] == pytest.approx(-5.0)
    assert half[0] == pytest.approx(stats.t.ppf(0.975, 2) * 1.0 / 3 ** 0.5)
