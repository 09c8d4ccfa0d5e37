"""A contextual run over ROS, each node a process: the in-process run of the same seed
over 1 and 3 simulators, its region the simulators' own, through a learner's kill and
resume; a run whose region the simulators do not take is refused naming both."""
import json
import signal

import pytest

from support import REGION, learner_over, output_of, resume_to_the_end, sims_in_namespaces, wait_for_iteration

pytestmark = pytest.mark.ros
SIMS = {'context_region': REGION}
SETTINGS = dict(algorithm='cgn', seed=5, num_samples=3, max_iterations=8, tolerance=0.0,
                anchors=3)


def in_process():
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    algo = make_algorithm('cgn', dim=10, region=REGION, seed=5, num_samples=3,
                          max_iterations=8, tolerance=0.0, anchors=3)
    run(algo, BatchEvaluator())
    return algo


def assert_is_the_run(run_dir, algo):
    result = json.loads((run_dir / 'result.json').read_text())
    assert result['mean_returns'] == [h.mean_return for h in algo.history]
    assert result['policy']['W'] == algo.W.tolist() and result['policy']['region'] == REGION
    assert result['params']['region'] == REGION and result['params']['num_samples'] == 3
    assert result['final_mean'] == algo.final_policy.tolist()
    assert result['evaluations'] == 8 * 27
    return result


@pytest.mark.parametrize('k', [1, 3])
def test_a_contextual_run_is_its_in_process_run_over_1_and_3_simulators(start_node, tmp_path, k):
    sims_in_namespaces(start_node, k, SIMS)
    proc = learner_over(start_node, tmp_path, k, f'c{k}', SETTINGS)  # its region: the simulators'
    assert proc.wait(timeout=120) == 0, output_of(proc)
    assert_is_the_run(tmp_path / f'c{k}', in_process())


def test_a_contextual_run_is_the_same_through_a_learners_kill_and_resume(start_node, tmp_path):
    sims_in_namespaces(start_node, 3, SIMS)
    proc = learner_over(start_node, tmp_path, 3, 'killed', SETTINGS, region=REGION)
    wait_for_iteration(proc, 3)
    proc.end(signal.SIGKILL)
    resume_to_the_end(start_node, tmp_path, 'killed')
    assert_is_the_run(tmp_path / 'killed', in_process())


def test_a_region_the_simulators_do_not_take_fails_naming_both(start_node, tmp_path):
    sims_in_namespaces(start_node, 1, SIMS)
    proc = learner_over(start_node, tmp_path, 1, 'wide', SETTINGS, region=[0.0, 0.0, 3.0, 3.0])
    assert proc.wait(timeout=60) == 1
    said = output_of(proc)
    assert 'does not hold the run\'s region [0.0, 0.0, 3.0, 3.0]' in said, said
    assert str(REGION) in said and 'Traceback' not in said


def ask(node, executor, target, throw=False, timeout=30.0):
    """throw_policy's answer for `target`, the request sent again every 2 s until one
    is answered (Fast DDS can drop the first answers to a new client)."""
    import time

    from ball_throw_interfaces.srv import ThrowAt

    client = node.create_client(ThrowAt, '/throw_policy/throw_at')
    assert client.wait_for_service(timeout_sec=timeout)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        future = client.call_async(ThrowAt.Request(target=list(map(float, target)),
                                                   throw_on_simulator=throw))
        executor.spin_until_future_complete(future, timeout_sec=2.0)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f'throw_policy did not answer within {timeout} s')


def test_the_served_policy_lands_where_it_predicted_at_a_held_out_target(start_node, tmp_path,
                                                                         make_nodes):
    import numpy as np

    from throw_learner.algorithms.contextual import context_features

    sims_in_namespaces(start_node, 1, SIMS)
    proc = learner_over(start_node, tmp_path, 1, 'learnt', SETTINGS)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    start_node('throw_policy', {'output_dir': str(tmp_path), 'run': 'learnt',
                                'evaluate_service': '/sim_0/throw_sim/evaluate',
                                'call_timeout': 5.0})
    node, executor = make_nodes('policy_test')
    policy = json.loads((tmp_path / 'learnt' / 'result.json').read_text())['policy']
    target = [2.13, 0.87]  # on none of the 3 x 3 anchors
    got = ask(node, executor, target, throw=True)
    assert got.success, got.message
    phi = context_features(np.array([target]), REGION, policy['features'])
    assert np.array_equal(np.asarray(got.theta), (phi @ np.array(policy['W']).T)[0])
    # the homework engine, in the policy node and in the simulator: the same rollout
    assert len(got.landing) == 2 and np.array_equal(got.landing, got.predicted_landing)
    assert np.isfinite(got.reward) and np.linalg.norm(np.asarray(got.landing) - target) < 0.5
    outside = ask(node, executor, [4.0, 1.0])
    assert not outside.success and 'outside the region the policy was learned over' in \
        outside.message and len(outside.theta) == 0
    short = ask(node, executor, [2.0])
    assert not short.success and 'a target has 2 numbers' in short.message


@pytest.mark.parametrize('run, says', [('missing', "there is no run folder 'missing'"),
                                       ('em_run', 'holds no contextual policy')])
def test_a_run_folder_without_a_policy_is_one_line_and_exit_2(start_node, tmp_path, run, says):
    (tmp_path / 'em_run').mkdir()
    (tmp_path / 'em_run' / 'result.json').write_text(json.dumps({'algorithm': 'em'}))
    proc = start_node('throw_policy', {'output_dir': str(tmp_path), 'run': run})
    assert proc.wait(timeout=30) == 2
    said = output_of(proc)
    assert says in said and 'Traceback' not in said and len(said.strip().splitlines()) == 1, said


def test_the_contextual_demo_throws_at_targets_it_never_trained_on(tmp_path):
    import re

    from support import demo

    proc = demo(tmp_path, '--contextual')
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, out + err
    thrown = re.findall(r'target \(([\d.]+), ([\d.]+)\): landed \(([\d.]+), ([\d.]+)\), '
                        r'([\d.]+) mm from it; predicted \(([\d.]+), ([\d.]+)\)', out)
    from throw_system.demo import HELD_OUT

    assert [(float(t[0]), float(t[1])) for t in thrown] == \
        [tuple(map(float, t.split(','))) for t in HELD_OUT], out
    for _tx, _ty, lx, ly, mm, px, py in thrown:
        assert (lx, ly) == (px, py)  # where the service said, to the printed digits
        assert float(mm) < 20.0  # within 2 cm after 40 iterations (1920 rollouts)
    result = json.loads(next((tmp_path / 'results').glob('cgn_*/result.json')).read_text())
    assert result['policy']['region'] == [1.5, 0.5, 2.5, 1.5]


@pytest.mark.parametrize('args, says', [
    (['2,x'], 'a target is numbers joined by commas'), (['2,nan'], 'a target is finite'),
    (['2,1', '--service', 'a b'], 'is not a service name'), (['2,1', '--wait', '0'], 'positive')])
def test_the_policy_client_refuses_bad_arguments_with_exit_2(args, says):
    import subprocess

    from throw_system.processes import executable

    done = subprocess.run([executable('throw_at'), *args], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and says in done.stderr and 'Traceback' not in done.stderr
    assert done.stderr.startswith('usage: throw_at'), done.stderr


def test_throw_policys_help_names_its_client_command():
    import subprocess

    from throw_system.processes import executable

    shown = subprocess.run([executable('throw_policy'), '--help'], capture_output=True,
                           text=True, timeout=60).stdout
    assert 'throw_at X,Y' in ' '.join(shown.split()), shown
