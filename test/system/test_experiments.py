"""throw_experiments --backend ros against simulator processes."""
import json
import subprocess
import sys

import pytest

from throw_experiments.grid import run_grid
from throw_experiments.grid_config import load_grid
from support import ROOT, TINY, write_config


def experiments(*args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'throw_experiments', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.mark.ros
def test_ros_backend_gives_the_same_numbers(tmp_path, start_node, ros_client):
    start_node('throw_sim')
    start_node('throw_sim', extra_args=['-r', '__ns:=/second'])  # found by discovery
    assert ros_client.wait_for_service(15.0)
    path = write_config(tmp_path, TINY)
    done = experiments(str(path), '--backend', 'ros', '--out', str(tmp_path), '--quiet')
    assert done.returncode == 0, done.stderr
    ros = json.loads((tmp_path / 'tiny_ros' / 'runs.json').read_text())
    local = run_grid(load_grid(path), jobs=1, progress=False)
    assert [(r['returns'], r['final_mean']) for r in ros] == \
        [([v for v in r['returns']], r['final_mean']) for r in local]
    assert {r['engine'] for r in ros} == {'hw4'}
    assert 'engine hw4, backend ros' in (tmp_path / 'tiny_ros' / 'summary.md').read_text()


@pytest.mark.ros
def test_a_grid_of_another_engine_than_the_simulators_is_refused_before_it_runs(
        tmp_path, start_node, ros_client):
    start_node('throw_sim')
    assert ros_client.wait_for_service(15.0)
    path = write_config(tmp_path, {**TINY, 'engine': 'mujoco'})
    done = experiments(str(path), '--backend', 'ros', '--out', str(tmp_path), '--quiet')
    assert done.returncode == 2 and done.stderr.count('\n') == 1, done.stderr
    assert 'runs on engine mujoco' in done.stderr and 'serves engine hw4' in done.stderr
    assert not (tmp_path / 'tiny_ros' / 'runs.json').exists()
