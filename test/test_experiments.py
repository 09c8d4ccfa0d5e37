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


def test_shipped_config_loads_and_covers_every_algorithm():
    grid = load_grid(ROOT / 'config' / 'hw4.yaml')
    assert grid.trials == 10 and grid.num_samples == 25 and grid.max_iterations == 100
    assert {c.algorithm for c in grid.configurations.values()} == set(ALGORITHMS)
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
                       '/nobody/evaluate', '--quiet', '--out', str(tmp_path))
    assert done.returncode == 2
    assert '/nobody/evaluate did not appear' in done.stderr and 'Traceback' not in done.stderr
