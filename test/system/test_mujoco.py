"""The MuJoCo engine behind the same service, each node a process: every learner over
ROS, fan-out through a kill and a restart, resume, one simulator of each engine, the
demo's bag, replay and live view, experiments over ROS, and bad input."""
import json
import signal
import sys

import numpy as np
import pytest

from support import ROOT, demo, finish, output_of, own, wait_for_iteration

pytestmark = pytest.mark.ros
MUJOCO = {'engine': 'mujoco'}


def in_process(name, **settings):
    """(the algorithm after the run, its final policy's return) on the MuJoCo engine."""
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    engine = engine_for(ThrowConfig(engine='mujoco'))
    algo = make_algorithm(name, dim=10, **settings)
    run(algo, engine)
    return algo, float(engine.evaluate(algo.final_policy[None])[0][0])


def assert_is_the_run(result: dict, algo, final_return):
    assert result['mean_returns'] == [h.mean_return for h in algo.history]
    assert result['final_mean'] == algo.final_policy.tolist()
    assert result['final_policy_return'] == final_return
    assert result['model']['engine'] == 'mujoco'


def test_every_learner_as_a_goal_is_its_in_process_run_on_mujoco(start_node, tmp_path,
                                                                    rclpy_context):
    from ball_throw_interfaces.action import Learn

    from throw_learner.algorithms import ALGORITHMS
    from throw_learner.learn_client import LearnClient

    start_node('throw_sim', MUJOCO)
    server = start_node('throw_learner', {'serve': True, 'output_dir': str(tmp_path)})
    node = rclpy_context.create_node('mujoco_goals')
    client = LearnClient(node)
    try:
        assert client.ready(30), output_of(server)
        for name in sorted(ALGORITHMS):
            handle = client.send(Learn.Goal(algorithm=name, seed=2, max_iterations=3,
                                            num_samples=6, tolerance=0.0, run_name=name,
                                            **own(name)))  # a contextual one's region
            result = client.result(handle, timeout=120).result
            assert result.status == 'max_iterations', (name, result.message)
            record = json.loads((tmp_path / name / 'result.json').read_text())
            assert_is_the_run(record, *in_process(name, seed=2, max_iterations=3,
                                                  num_samples=6, tolerance=0.0, **own(name)))
    finally:
        client.close()
        node.destroy_node()



def test_fan_out_over_two_mujoco_simulators_through_a_kill_and_a_restart_then_resume(
        start_node, tmp_path):
    sims = [start_node('throw_sim', MUJOCO, extra_args=['-r', f'__ns:=/sim_{i}'])
            for i in range(2)]
    settings = dict(algorithm='dmore', seed=4, max_iterations=12, tolerance=0.0)
    learner = start_node('throw_learner', {
        'output_dir': str(tmp_path), 'run_name': 'fan', 'call_timeout': 5.0, **settings,
        'evaluate_services': [f'/sim_{i}/throw_sim/evaluate' for i in range(2)]})
    wait_for_iteration(learner, 3)
    sims[1].end(signal.SIGKILL)
    start_node('throw_sim', MUJOCO, extra_args=['-r', '__ns:=/sim_1'])  # back, same name
    wait_for_iteration(learner, 6)
    learner.end(signal.SIGKILL)  # and the learner dies: the run resumes from its checkpoint
    resumed = start_node('throw_learner', {'output_dir': str(tmp_path), 'resume': 'fan',
                                           'evaluate_services': ['/sim_0/throw_sim/evaluate']})
    assert resumed.wait(timeout=120) == 0, output_of(resumed)
    record = json.loads((tmp_path / 'fan' / 'result.json').read_text())
    assert record['resumed_at'] and record['iterations'] == 12
    assert_is_the_run(record, *in_process(settings.pop('algorithm'), **settings))


def test_with_one_simulator_of_each_engine_the_learner_uses_only_the_first(start_node,
                                                                           tmp_path):
    from support import em_reference

    start_node('throw_sim', extra_args=['-r', '__ns:=/sim_0'])
    start_node('throw_sim', MUJOCO, extra_args=['-r', '__ns:=/sim_1'])
    learner = start_node('throw_learner', {
        'output_dir': str(tmp_path), 'run_name': 'mixed', 'max_iterations': 8,
        'tolerance': 0.0, 'evaluate_services': [f'/sim_{i}/throw_sim/evaluate' for i in range(2)]})
    assert learner.wait(timeout=60) == 0, output_of(learner)
    record = json.loads((tmp_path / 'mixed' / 'result.json').read_text())
    assert (record['mean_returns'], record['final_mean']) == em_reference(8)
    assert "not using /sim_1/throw_sim/evaluate: it serves another model: engine 'mujoco' " \
           "(not 'hw4')" in output_of(learner)


def test_the_demo_on_mujoco_is_recorded_replayed_and_watched_live(tmp_path):
    from ball_throw_interfaces.msg import LearningProgress
    from rclpy.serialization import deserialize_message

    from throw_bag.reader import Bag
    from throw_bag.replay import progress_rows, throws_of
    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig
    from throw_viz.client import FoxgloveViewer

    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    proc = demo(tmp_path, '--engine', 'mujoco', '--live', '--wait-for-viewer', '--live-port',
                str(port), '-p', 'algorithm:=gn', '-p', 'max_iterations:=4', '-p', 'run_name:=mj')
    try:
        for line in proc.stdout:
            if line.startswith('demo: waiting for a viewer'):
                break
        viewer = FoxgloveViewer(f'ws://127.0.0.1:{port}')
        code, out, err = finish(proc, timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 0, out + err
    seen = [deserialize_message(payload, LearningProgress).iteration
            for _t, payload in viewer.of('/throw_learner/progress')]
    viewer.close()
    assert seen == [1, 2, 3, 4]
    # every streamed throw is the engine's own for that iteration's mean
    engine = engine_for(ThrowConfig(engine='mujoco'))
    bag = Bag(tmp_path / 'bags' / 'mj')
    progress = progress_rows(bag)
    throws = throws_of(bag, progress)
    assert len(throws) == 4
    for (_t, msg), throw in zip(progress, throws):
        expected = engine.rollout(np.array(msg.mean))
        np.testing.assert_array_equal(throw.arrays()[1], expected.ball)
    import subprocess
    done = subprocess.run([sys.executable, '-m', 'throw_bag.replay', 'render',
                           str(tmp_path / 'bags' / 'mj'), '--out', str(tmp_path / 'r')],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and (tmp_path / 'r' / 'throw_iteration004.gif').exists(), \
        done.stderr
    assert json.loads((tmp_path / 'results' / 'mj' / 'result.json').read_text())['model'][
        'engine'] == 'mujoco'


def test_experiments_over_ros_on_mujoco_are_the_in_process_ones(start_node, tmp_path):
    import subprocess

    import yaml

    from support import TINY, write_config

    grid = {**TINY, 'engine': 'mujoco', 'trials': 2, 'max_iterations': 3}
    path = write_config(tmp_path, yaml.safe_dump(grid))
    start_node('throw_sim', MUJOCO)
    runs = {}
    for backend in ('in-process', 'ros'):
        done = subprocess.run([sys.executable, '-m', 'throw_experiments', str(path), '--backend',
                               backend, '--out', str(tmp_path / backend), '--quiet', '--jobs',
                               '1'], cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        name = 'tiny_ros' if backend == 'ros' else 'tiny'
        runs[backend] = [(r['returns'], r['final_mean']) for r in
                         json.loads((tmp_path / backend / name / 'runs.json').read_text())]
    assert runs['ros'] == runs['in-process']


@pytest.mark.parametrize('params, says', [
    ({'engine': 'bullet'}, "engine must be one of hw4, mujoco; got 'bullet'"),
    ({'substeps': 5}, 'substeps applies only to engine mujoco'),
    ({'engine': 'mujoco', 'model_file': '/nowhere/arm.xml'}, 'cannot load the MuJoCo model'),
])
def test_bad_engine_parameters_exit_2_with_the_reason(start_node, params, says):
    proc = start_node('throw_sim', params)
    assert proc.wait(timeout=30) == 2
    assert says in output_of(proc) and 'Traceback' not in output_of(proc)
