"""The two examples against the real nodes: a simulator of one's own, and a client of
the Learn action."""
import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

from support import ROOT, output_of

pytestmark = pytest.mark.ros
EXAMPLES = ROOT / 'examples'


def example(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f'{name}.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_simulator_of_its_own_dimension_and_no_throw_model_is_learned_against(
        start_node, tmp_path):
    from throw_learner.algorithms import make_algorithm, run
    from throw_learner.run_folder import CURVE_FILE, THROW_FILE

    my_sim = example('my_simulator')
    start_node('my_simulator', program=[sys.executable, str(EXAMPLES / 'my_simulator.py')])
    learner = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'mine',
                                           'evaluate_service': '/my_sim/evaluate',
                                           'algorithm': 'cmaes', 'sigma': 1.0,
                                           'max_iterations': 20, 'tolerance': 0.0})
    assert learner.wait(timeout=60) == 0, output_of(learner)
    result = json.loads((tmp_path / 'mine' / 'result.json').read_text())
    assert len(result['final_mean']) == 3 and result['model'] is None
    assert not (tmp_path / 'mine' / THROW_FILE).exists()
    assert (tmp_path / 'mine' / CURVE_FILE).read_bytes()[:4] == b'\x89PNG'

    from throw_protocols import EvaluatesAtOnce, Evaluated

    class InProcess(EvaluatesAtOnce):
        def evaluate(self, thetas, seeds=None, targets=None):
            return Evaluated(my_sim.returns(thetas), np.zeros((len(thetas), 2)))

    local = make_algorithm('cmaes', dim=3, seed=0, max_iterations=20, tolerance=0.0, sigma=1.0)
    run(local, InProcess())
    assert [h.mean_return for h in local.history] == result['mean_returns']
    assert result['mean_returns'][-1] > 0.01 * result['mean_returns'][0]  # it learned


def test_send_goal_probes_follows_each_iteration_and_prints_the_result(start_node, tmp_path):
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    start_node('throw_sim')
    start_node('throw_learner', {'serve': True, 'output_dir': str(tmp_path)})
    done = subprocess.run([sys.executable, str(EXAMPLES / 'send_goal.py'), '--algorithm', 'gn',
                           '--seed', '3', '--iterations', '8', '--run-name', 'g'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    local = make_algorithm('gn', dim=10, seed=3, max_iterations=8)
    run(local, BatchEvaluator())
    assert lines[:-1] == [f'iteration {h.iteration}: average return {h.mean_return:.6g}'
                          for h in local.history]
    assert lines[-1].startswith(f'max_iterations: 8 iterations, {local.evaluations} rollouts')
    assert f'run folder {tmp_path}/g' in lines[-1]


@pytest.mark.parametrize('args, says', [
    (['--seed', '99999999999999999999'], 'seed must be in [0, 2.14748e+09]'),
    (['--iterations', '99999999999999999999'], 'max_iterations must be in'),
    (['--server', 'bad name!'], "--server 'bad name!' is not an action name"),
    (['--run-name', '../x'], 'plain folder name'),
])
def test_send_goal_refuses_bad_arguments_in_one_line(args, says):
    done = subprocess.run([sys.executable, str(EXAMPLES / 'send_goal.py'), *args],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and says in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr


def test_my_simulator_refuses_a_request_of_another_length(start_node, rclpy_context):
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    start_node('my_simulator', program=[sys.executable, str(EXAMPLES / 'my_simulator.py')])
    node = rclpy_context.create_node('my_sim_client')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    client = EvaluateClient(node, Spinner(executor), '/my_sim/evaluate', call_timeout=10.0)
    try:
        assert client.wait_for_service(20.0)
        refused = client.call(np.arange(1.0, 7.0).reshape(3, 2))  # rows of 2, not 3
        assert not refused.success and 'num_params is 2; this simulator takes 3' in refused.message
        assert client.call(np.arange(1.0, 7.0).reshape(2, 3)).success
    finally:
        client.close()
        executor.shutdown()
        node.destroy_node()
