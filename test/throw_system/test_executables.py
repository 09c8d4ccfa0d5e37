"""Every installed executable answers -h and --help at once: usage, exit 0, no node."""
import subprocess
import sys
import time

import pytest

from throw_system.processes import executable

NODES = {'throw_sim': 'throw_sim.sim_node', 'throw_learner': 'throw_learner.learner_node',
         'throw_record': 'throw_bag.record_node', 'throw_viz': 'throw_viz.viz_node'}
TOOLS = ('throw_replay', 'throw_experiments', 'throw_check')


@pytest.mark.parametrize('flag', ['-h', '--help'])
@pytest.mark.parametrize('name', [*NODES, *TOOLS])
def test_help_is_usage_and_exit_0_without_starting_anything(name, flag):
    import importlib

    start = time.monotonic()
    done = subprocess.run([executable(name), flag], capture_output=True, text=True, timeout=30,
                          stdin=subprocess.DEVNULL)
    took = time.monotonic() - start
    assert done.returncode == 0 and done.stdout.startswith(f'usage: {name}'), done.stderr
    assert done.stderr == '' and '[INFO]' not in done.stdout
    assert took < 10  # a hang (a node waiting for its peers) would be seconds more
    if name in NODES:
        table = importlib.import_module(NODES[name]).PARAMS
        listed = [line.split(' (')[0].strip() for line in done.stdout.splitlines()
                  if line.startswith('  ') and not line.startswith('      ')]
        assert listed == [spec.name for spec in table]


def test_the_demo_answers_help_too():
    done = subprocess.run([sys.executable, '-m', 'throw_system.demo', '--help'],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 0 and '--wait-for-viewer' in done.stdout
