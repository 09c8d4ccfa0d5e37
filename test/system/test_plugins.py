"""A learner of one's own, installed from a folder of its own as a plugin
(examples/my_learner.py), run from the node, a goal, a grid and a benchmark config,
listed by --help and the reference; and one that breaks the ask/tell interface,
refused everywhere with the reason."""
import json
import os
import shutil
import subprocess
import sys

import pytest

from support import ROOT, output_of, write_config

pytestmark = pytest.mark.ros

BROKEN = '''
from throw_learner.algorithms import EpisodicSearch


class Broken(EpisodicSearch):
    """Forgets _update()."""

    name = 'broken'

    def __init__(self, dim, **kw):
        import numpy as np
        super().__init__(np.zeros(dim), np.eye(dim), **kw, given=dict(dim=dim))
'''
BROKEN_PROJECT = '''
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "broken-learner"
version = "0.1.0"

[project.entry-points."ball_throw.algorithms"]
broken = "broken_learner:Broken"

[tool.setuptools]
py-modules = ["broken_learner"]
'''
# A plugin that takes a built-in's name, and one whose defaults no ROS parameter holds:
# each is skipped with one line, and neither stops any other learner.
ODD = '''
import numpy as np
from throw_learner.algorithms import EpisodicSearch


class Impostor(EpisodicSearch):
    name = 'gn'

    def __init__(self, dim, **kw):
        super().__init__(np.zeros(dim), np.eye(dim), **kw, given=dict(dim=dim))

    def _update(self, thetas, rewards, landings):
        pass


class Unheld(Impostor):
    name = 'unheld'

    def __init__(self, dim, rate=float('nan'), count=2 ** 70, **kw):
        super().__init__(dim, **kw)
'''
ODD_PROJECT = BROKEN_PROJECT.replace('broken-learner', 'odd-learners').replace(
    'broken = "broken_learner:Broken"', 'gn = "odd_learners:Impostor"\nunheld = "odd_learners:Unheld"'
).replace('"broken_learner"', '"odd_learners"')


def pip_install(folder, site):
    done = subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                           '--no-build-isolation', '--disable-pip-version-check', '--target',
                           str(site), str(folder)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope='module')
def plugin_env(tmp_path_factory):
    """The environment of a process that has both plugins installed (in a folder on its
    PYTHONPATH, as pip --target leaves them)."""
    root = tmp_path_factory.mktemp('plugins')
    good, bad, odd, site = root / 'good', root / 'bad', root / 'odd', root / 'site'
    good.mkdir()
    for name in ('my_learner.py', 'pyproject.toml'):
        shutil.copy(ROOT / 'examples' / name, good / name)
    bad.mkdir()
    (bad / 'broken_learner.py').write_text(BROKEN)
    (bad / 'pyproject.toml').write_text(BROKEN_PROJECT)
    odd.mkdir()
    (odd / 'odd_learners.py').write_text(ODD)
    (odd / 'pyproject.toml').write_text(ODD_PROJECT)
    for folder in (good, bad, odd):
        pip_install(folder, site)
    path = os.pathsep.join(p for p in (str(site), os.environ.get('PYTHONPATH', '')) if p)
    return {**os.environ, 'PYTHONPATH': path}


def in_process(**settings):
    """The mean returns of the cem learner, run in this process on the homework model."""
    import importlib.util

    from throw_learner.algorithms import run
    from throw_sim.model import BatchEvaluator

    spec = importlib.util.spec_from_file_location('my_learner', ROOT / 'examples' / 'my_learner.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    algo = module.CrossEntropy(dim=10, **settings)
    run(algo, BatchEvaluator())
    return [h.mean_return for h in algo.history]


def test_a_plugin_runs_from_the_node_with_its_own_parameters(start_node, tmp_path, plugin_env):
    start_node('throw_sim')
    learner = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'cem',
                                           'algorithm': 'cem', 'cem.elite': 0.3, 'seed': 4,
                                           'max_iterations': 12, 'tolerance': 0.0},
                         env=plugin_env)
    assert learner.wait(timeout=60) == 0, output_of(learner)
    result = json.loads((tmp_path / 'cem' / 'result.json').read_text())
    assert result['algorithm'] == 'cem' and result['params']['elite'] == 0.3
    assert result['mean_returns'] == in_process(elite=0.3, seed=4, max_iterations=12,
                                                tolerance=0.0)
    # and resumes from its checkpoint as a built-in one does
    again = start_node('throw_learner', {'output_dir': str(tmp_path), 'resume': 'cem'},
                       env=plugin_env)
    assert again.wait(timeout=60) == 0 and 'left as it was' in output_of(again)


def test_a_plugin_runs_from_a_goal_whose_params_carry_its_settings(start_node, tmp_path,
                                                                  plugin_env, rclpy_context):
    from ball_throw_interfaces.action import Learn

    from throw_learner.learn_client import LearnClient

    start_node('throw_sim')
    server = start_node('throw_learner', {'serve': True, 'output_dir': str(tmp_path)},
                        env=plugin_env)
    node = rclpy_context.create_node('plugin_goals')
    client = LearnClient(node)
    try:
        assert client.ready(30), output_of(server)
        results = {}
        for name, params in (('cem', '{"elite": 0.5, "floor": 2.0}'), ('broken', ''),
                             ('cem', '{"elitism": 1}')):
            handle = client.send(Learn.Goal(algorithm=name, seed=2, max_iterations=5,
                                            tolerance=0.0, params=params, run_name=f'g{len(results)}'))
            results[(name, params)] = client.result(handle, timeout=60).result
    finally:
        client.close()
        node.destroy_node()
    ran = results[('cem', '{"elite": 0.5, "floor": 2.0}')]
    assert ran.status == 'max_iterations', ran.message
    record = json.loads((tmp_path / 'g0' / 'result.json').read_text())
    assert record['mean_returns'] == in_process(elite=0.5, floor=2.0, seed=2, max_iterations=5,
                                                tolerance=0.0)
    refused = results[('broken', '')]
    assert refused.status == 'rejected' and 'it does not implement _update' in refused.message
    wrong = results[('cem', '{"elitism": 1}')]
    assert wrong.status == 'rejected' and 'cem takes no elitism (it takes: elite, sigma, floor)' \
        in wrong.message


def test_a_plugin_in_a_grid_and_a_benchmark_config(tmp_path, plugin_env):
    grid = write_config(tmp_path, {
        'name': 'plug', 'trials': 2, 'seed': 0, 'num_samples': 25, 'max_iterations': 4,
        'configurations': {'cem': {'algorithm': 'cem', 'params': {'elite': 0.3}}},
        'figures': {'f': {'title': 'cem', 'configurations': ['cem']}}}, 'grid.yaml')
    art = write_config(tmp_path, 'name: plugart\ntrials: 2\nseed: 0\nbudget: 100\n'
                       'configurations:\n  cem: {algorithm: cem, params: {elite: 0.3}}\n', 'art.yaml')
    for config in (grid, art):
        done = subprocess.run([sys.executable, '-m', 'throw_experiments', str(config), '--out',
                               str(tmp_path / 'out'), '--jobs', '1', '--quiet'], env=plugin_env,
                              cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
    runs = json.loads((tmp_path / 'out' / 'plug' / 'runs.json').read_text())
    assert [r['returns'] for r in runs] == [in_process(elite=0.3, seed=s, max_iterations=4,
                                                       tolerance=0.0) for s in (0, 1)]
    assert 'cem' in (tmp_path / 'out' / 'plugart' / 'summary.md').read_text()
    broken = write_config(tmp_path, 'name: b\ntrials: 2\nseed: 0\nbudget: 100\n'
                          'configurations:\n  x: {algorithm: broken}\n', 'broken.yaml')
    done = subprocess.run([sys.executable, '-m', 'throw_experiments', str(broken), '--out',
                           str(tmp_path / 'out')], env=plugin_env, cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2 and 'breaks the ask/tell interface' in done.stderr, done.stderr


def test_help_and_the_reference_list_a_plugins_parameters_and_a_broken_one_is_refused(
        tmp_path, plugin_env, start_node):
    from throw_system.processes import executable

    shown = subprocess.run([executable('throw_learner'), '--help'], env=plugin_env,
                           capture_output=True, text=True, timeout=60).stdout
    assert 'cem.elite (number, default 0.25)' in shown and 'One of: ccmaes, cem, cgn' in shown, shown
    done = subprocess.run([sys.executable, '-m', 'throw_system.reference', str(tmp_path / 'n.md')],
                          env=plugin_env, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and '`cem.elite`' in (tmp_path / 'n.md').read_text(), done.stderr
    proc = start_node('throw_learner', {'algorithm': 'broken', 'output_dir': str(tmp_path)},
                      env=plugin_env)
    assert proc.wait(timeout=30) == 2
    log = output_of(proc)
    assert "algorithm 'broken' is refused: the learner broken (broken_learner:Broken) breaks " \
           'the ask/tell interface: it does not implement _update' in log, log


def test_a_plugin_named_like_a_built_in_or_with_unheld_defaults_is_skipped_with_one_line(
        tmp_path, plugin_env, start_node):
    from throw_system.processes import executable

    shown = subprocess.run([executable('throw_learner'), '--help'], env=plugin_env,
                           capture_output=True, text=True, timeout=60)
    assert shown.returncode == 0 and 'Traceback' not in shown.stderr, shown.stderr
    start_node('throw_sim')
    runs = start_node('throw_learner', {'algorithm': 'gn', 'output_dir': str(tmp_path),
                                        'run_name': 'gn', 'max_iterations': 2}, env=plugin_env)
    assert runs.wait(timeout=60) == 0, output_of(runs)
    log = output_of(runs)
    assert log.count('plugin learner gn skipped: ') == 1 and 'taken by a built-in' in log, log
    assert json.loads((tmp_path / 'gn' / 'result.json').read_text())['algorithm'] == 'gn'
    proc = start_node('throw_learner', {'algorithm': 'unheld', 'output_dir': str(tmp_path)},
                      env=plugin_env)
    assert proc.wait(timeout=30) == 2
    log = output_of(proc)
    assert "its hyperparameter rate needs a default that is a finite float (got nan)" in log, log
    assert 'Traceback' not in log
