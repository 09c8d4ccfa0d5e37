"""A simulator with more DMP weights, each node a process: it declares num_params = 2 x
basis and answers as the in-process model of that size; a request of the homework's
length is refused; a learner over two of them sizes its policy from them and runs as
its in-process run of that size; a basis the model cannot take stops the node."""
import json

import numpy as np
import pytest

from support import answer, learner_over, output_of, served_model, set_parameters, sims_in_namespaces

pytestmark = pytest.mark.ros
BASIS = 15


def test_a_simulator_of_15_weights_a_joint_takes_30_parameters(start_node, ros_client):
    from throw_sim.model import BatchEvaluator, ThrowConfig

    start_node('throw_sim', {'basis': BASIS})
    assert ros_client.wait_for_service(15.0)
    assert served_model(ros_client) == (ThrowConfig(basis=BASIS), 2 * BASIS)
    thetas = np.random.default_rng(4).normal(0, 300, (6, 2 * BASIS))
    rewards, balls = ros_client.evaluate(thetas)
    want = BatchEvaluator(ThrowConfig(basis=BASIS)).evaluate(thetas)
    assert np.array_equal(rewards, want.rewards) and np.array_equal(balls, want.ball_final)
    from ball_throw_interfaces.srv import EvaluatePolicy
    from msg_utils.arrays import to_float64_array

    refused = answer(ros_client, EvaluatePolicy.Request(num_params=10,
                                                        thetas=to_float64_array(np.zeros(10))))
    assert not refused.success and '30' in refused.message, refused.message
    said = set_parameters(ros_client, '/throw_sim', basis=5)
    assert not said[0].successful  # read only: a learner sized itself by it


@pytest.mark.parametrize('value', [1, 101])
def test_a_basis_count_the_model_cannot_take_stops_the_node(start_node, value):
    proc = start_node('throw_sim', {'basis': value})
    assert proc.wait(timeout=20) == 2
    said = output_of(proc)
    assert 'basis' in said and 'Traceback' not in said


def test_a_learner_sizes_its_policy_from_the_simulators_and_runs_as_in_process(start_node,
                                                                             tmp_path):
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator, ThrowConfig

    sims_in_namespaces(start_node, 2, {'basis': BASIS})
    settings = dict(algorithm='gn', seed=3, num_samples=20, max_iterations=6, tolerance=0.0)
    proc = learner_over(start_node, tmp_path, 2, 'wide', settings)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    result = json.loads((tmp_path / 'wide' / 'result.json').read_text())
    algo = make_algorithm('gn', dim=2 * BASIS, seed=3, num_samples=20, max_iterations=6,
                          tolerance=0.0)
    run(algo, BatchEvaluator(ThrowConfig(basis=BASIS)))
    assert len(result['final_mean']) == 2 * BASIS
    assert result['final_mean'] == algo.final_policy.tolist()
    assert result['mean_returns'] == [h.mean_return for h in algo.history]


def test_gns_blocks_are_checked_against_the_simulators_parameters(start_node, tmp_path):
    """blocks = 7 does not divide the homework's 10 parameters but divides a 70-parameter
    simulator's, so a run of it is not refused before the servers are asked, and runs;
    blocks = 3 divides neither, and the run fails naming it."""
    sims_in_namespaces(start_node, 1, {'basis': 35})
    settings = dict(algorithm='gn', seed=1, num_samples=10, max_iterations=2, tolerance=0.0)
    ran = learner_over(start_node, tmp_path, 1, 'seven', {**settings, 'blocks': 7})
    assert ran.wait(timeout=120) == 0, output_of(ran)
    result = json.loads((tmp_path / 'seven' / 'result.json').read_text())
    assert len(result['final_mean']) == 70 and result['params']['blocks'] == 7
    refused = learner_over(start_node, tmp_path, 1, 'three', {**settings, 'blocks': 3})
    assert refused.wait(timeout=120) != 0
    said = output_of(refused)
    assert 'blocks must be a whole number that divides the 70 parameters' in said, said
    assert 'Traceback' not in said


def test_gn_at_35_weights_a_joint_lands_within_1_cm_in_4_of_5_seeds_over_ros(
        start_node, ros_client, tmp_path):
    """The homework's throw at ℝ⁷⁰, learned over ROS by gn (the best learner there,
    docs/experiments.md) in 5000 rollouts (200 batches of 25): its final policy, thrown
    on the simulator, lands within 1 cm of the target in at least 4 of 5 seeds never
    looked at before."""
    from throw_sim.model import ThrowConfig

    cfg = ThrowConfig(basis=35)
    start_node('throw_sim', {'basis': 35})
    settings = dict(algorithm='gn', num_samples=25, max_iterations=200, tolerance=0.0)
    misses = []
    for seed in range(40, 45):
        proc = learner_over(start_node, tmp_path, 1, f'gn{seed}', {**settings, 'seed': seed},
                            evaluate_services=['/throw_sim/evaluate'])
        assert proc.wait(timeout=300) == 0, output_of(proc)
        result = json.loads((tmp_path / f'gn{seed}' / 'result.json').read_text())
        assert result['evaluations'] <= 5000 and len(result['final_mean']) == 70
        _, balls = ros_client.evaluate(np.array([result['final_mean']]))
        misses.append(float(np.linalg.norm(balls[0] - np.array(cfg.target))))
    assert sum(m <= 0.01 for m in misses) >= 4, misses
