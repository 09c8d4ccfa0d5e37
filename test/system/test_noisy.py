"""A robot's rollouts over ROS, each node a process: a noisy run with failures is the
in-process run of the same seed over 1 and 3 simulators, through a simulator's SIGKILL
and restart and a learner's kill and resume; limits answered row by row."""
import json
import signal

import numpy as np
import pytest

from support import learner_over, output_of, resume_to_the_end, sims_in_namespaces, wait_for_iteration

pytestmark = pytest.mark.ros
ROBOT = {'landing_noise': 0.01, 'action_noise': 1.0, 'failure_rate': 0.2}
SETTINGS = dict(algorithm='dmore', seed=6, max_iterations=14, tolerance=0.0)


def in_process():
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator, ThrowConfig

    algo = make_algorithm('dmore', dim=10, seed=6, max_iterations=14, tolerance=0.0, noisy=True)
    run(algo, BatchEvaluator(ThrowConfig(**ROBOT)))
    return algo


def assert_is_the_run(run_dir, algo):
    result = json.loads((run_dir / 'result.json').read_text())
    assert result['mean_returns'] == [h.mean_return for h in algo.history]
    assert result['failures'] == [h.failures for h in algo.history] and sum(result['failures'])
    assert result['final_mean'] == algo.final_policy.tolist()
    assert result['params']['noisy'] is True
    assert result['final_policy_evaluations'] == 20 and result['final_policy_ci95'] > 0
    return result


@pytest.mark.parametrize('k', [1, 3])
def test_a_noisy_run_is_its_in_process_run_over_1_and_3_simulators(start_node, tmp_path, k):
    sims_in_namespaces(start_node, k, ROBOT)
    proc = learner_over(start_node, tmp_path, k, f'n{k}', SETTINGS)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    assert 'failures ' in output_of(proc)  # said on the iterations' lines
    assert_is_the_run(tmp_path / f'n{k}', in_process())


def test_a_noisy_run_is_the_same_through_a_simulators_kill_and_restart_and_a_resume(
        start_node, tmp_path):
    running = sims_in_namespaces(start_node, 3, {**ROBOT, 'real_time_factor': 100.0})
    proc = learner_over(start_node, tmp_path, 3, 'faults', SETTINGS)
    wait_for_iteration(proc, 4)
    running[1].end(signal.SIGKILL)
    start_node('throw_sim', {**ROBOT, 'real_time_factor': 100.0}, extra_args=['-r', '__ns:=/sim_1'])
    wait_for_iteration(proc, 8)
    proc.end(signal.SIGKILL)
    resume_to_the_end(start_node, tmp_path, 'faults')
    assert_is_the_run(tmp_path / 'faults', in_process())


def test_a_limit_is_answered_row_by_row_with_the_joint_and_the_step(start_node, ros_client):
    from throw_sim.model import BatchEvaluator, ThrowConfig

    start_node('throw_sim', {'torque_limit': 500.0, 'joint_limits': [-4.0, 0.5, -2.5, 2.5]})
    assert ros_client.wait_for_service(20)
    thetas = np.random.default_rng(5).normal(0, 300, (24, 10))
    got = ros_client.evaluate(thetas, seeds=np.arange(24, dtype=np.uint64))
    ideal = BatchEvaluator(ThrowConfig(torque_limit=500.0,
                                       joint_limits=(-4.0, 0.5, -2.5, 2.5))).evaluate(thetas)
    assert got.status.tolist() == ideal.status.tolist() and got.why == ideal.why
    assert (got.status != 0).sum() >= 3 and np.array_equal(got[0], ideal[0])
    assert any('safety stop at step' in w for w in got.why)


def test_a_noisy_demos_bag_re_simulates_every_answer_it_recorded(tmp_path):
    from support import demo, finish, replay

    code, out, err = finish(demo(tmp_path, '--sim', 'landing_noise:=0.01', '--sim',
                                 'failure_rate:=0.2', '--sim', 'torque_limit:=900.0', '-p',
                                 'run_name:=noisy', '-p', 'max_iterations:=5', '-p',
                                 'tolerance:=0.0'), timeout=120)
    assert code == 0, out + err
    done = replay('resimulate', str(tmp_path / 'bags' / 'noisy'))
    assert done.returncode == 0, done.stdout + done.stderr
    # 5 batches, 5 streamed throws and the final policy's evaluations
    assert done.stdout.startswith('11 answers in ') and ': 11 re-simulated bit for bit' in \
        done.stdout, done.stdout


def test_the_demo_refuses_a_bad_simulator_parameter_before_starting_anything(tmp_path):
    from support import demo, finish

    for arg, says in (('failure_rate:=2', 'failure_rate must be in [0, 1]'),
                      ('fingerprint:=x', "'fingerprint' is not a throw_sim parameter"),
                      ('joint_limits:=[1.0, 0.0, 0.0, 1.0]', 'each low below its high')):
        code, out, err = finish(demo(tmp_path, '--sim', arg), timeout=30)
        assert code == 2 and says in err and err.count('\n') == 1, err
    assert not (tmp_path / 'bags').exists()
