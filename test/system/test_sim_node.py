"""The simulator node in its own process, called over DDS: the service contract."""
import signal

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from msg_utils.arrays import to_float64_array
from support import answer, assert_throw_is_the_oracles, output_of, served_model, set_parameters
from throw_sim.messages import JOINT_NAMES
from throw_sim.model import BatchEvaluator, ThrowConfig

pytestmark = pytest.mark.ros


@pytest.fixture
def sim(start_node, ros_client):
    proc = start_node('throw_sim', {'max_batch': 500, 'max_publish_batch': 3})
    assert ros_client.wait_for_service(15.0), output_of(proc)
    return proc


def request(thetas, num_params=0, publish=False):
    req = EvaluatePolicy.Request(num_params=num_params, publish=publish)
    req.thetas = to_float64_array(np.ravel(thetas))
    return req


def test_rewards_are_bit_identical_to_the_in_process_evaluator(sim, ros_client):
    thetas = np.random.default_rng(0).normal(0, 300, size=(25, 10))
    rewards, ball = ros_client.evaluate(thetas)
    expected, expected_ball = BatchEvaluator().evaluate(thetas)
    assert np.array_equal(rewards, expected)
    assert np.array_equal(ball, expected_ball)


def test_spec_vector_over_the_service(sim, ros_client):
    rewards, ball = ros_client.evaluate(np.arange(10, 101, 10, dtype=float))
    assert rewards[0] == pytest.approx(-214620.26931855275, rel=1e-12)
    np.testing.assert_allclose(ball[0], [-0.0700369524, -3.1444988102], atol=1e-9)


@pytest.mark.parametrize('thetas, num_params, words', [
    ([], 0, 'empty'),
    (np.zeros(15), 0, 'not a multiple'),
    (np.zeros(10), 5, 'num_params is 5'),
    (np.r_[np.zeros(9), np.nan], 0, 'non-finite'),
    (np.r_[np.inf, np.zeros(9)], 0, 'non-finite'),
    (np.zeros(10 * 501), 0, 'max_batch'),
])
def test_bad_requests_get_success_false_and_the_node_goes_on(sim, ros_client, thetas,
                                                             num_params, words):
    response = answer(ros_client, request(thetas, num_params))
    assert response.success is False
    assert words in response.message
    assert len(response.rewards) == 0
    rewards, _ = ros_client.evaluate(np.zeros(10))  # still serving
    assert rewards[0] == pytest.approx(-210403.84)
    assert sim.proc.poll() is None


def test_publish_over_cap_is_refused(sim, ros_client):
    response = answer(ros_client, request(np.zeros((4, 10)), publish=True))
    assert not response.success and 'max_publish_batch' in response.message


def test_overflowing_theta_gives_minus_inf(sim, ros_client):
    rewards, _ = ros_client.evaluate(np.full((2, 10), 1e300))
    assert np.all(rewards == -np.inf)


def test_published_rollouts_stream_the_oracles_values(sim, ros_client):
    node = ros_client.node
    joints, poses = [], []
    subs = [node.create_subscription(JointState, '/joint_states', joints.append,
                                     qos.ROLLOUT_STREAM),
            node.create_subscription(PoseStamped, '/ball_pose', poses.append,
                                     qos.ROLLOUT_STREAM)]
    try:
        assert ros_client.spinner.wait_until(lambda: node.count_publishers('/joint_states') > 0, 10.0)
        ros_client.spinner.wait_until(lambda: False, 0.5)  # let discovery match both ways
        thetas = np.array([[0, -200, -900, -1400, -2700, 0, -150, -750, -1050, -2050],
                           np.arange(10, 101, 10)], dtype=float)
        ros_client.evaluate(thetas, publish=True)
        assert ros_client.spinner.wait_until(lambda: len(joints) >= 200 and len(poses) >= 200, 10.0)
        ros_client.spinner.wait_until(lambda: False, 0.3)
        assert len(joints) == len(poses) == 200
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in joints]
        assert np.all(np.diff(stamps) > 0)
        np.testing.assert_array_equal(np.diff(stamps)[:99], 10_000_000)  # dt = 0.01 s
        for i, theta in enumerate(thetas):
            js, ps = joints[100 * i:100 * (i + 1)], poses[100 * i:100 * (i + 1)]
            assert all(tuple(m.name) == JOINT_NAMES for m in js)
            assert_throw_is_the_oracles(theta, js, ps)
            assert [p.header.stamp for p in ps] == [m.header.stamp for m in js]
    finally:
        for s in subs:
            node.destroy_subscription(s)


def set_params(ros_client, **values):
    return set_parameters(ros_client, '/throw_sim', **values)


def test_runtime_parameter_changes_are_validated_and_applied(sim, ros_client):
    refused = set_params(ros_client, kp=-5.0, release_step=99, steps=2, target=[1.0])
    assert [r.successful for r in refused] == [False] * 4
    assert 'release_step' in refused[1].reason
    theta = np.random.default_rng(1).normal(0, 300, size=(3, 10))
    assert np.array_equal(ros_client.evaluate(theta)[0], BatchEvaluator().evaluate(theta)[0])
    accepted = set_params(ros_client, target=[1.5, 0.5], kp=900.0)
    assert all(r.successful for r in accepted)
    cfg = ThrowConfig(target=(1.5, 0.5), kp=900.0)
    assert np.array_equal(ros_client.evaluate(theta)[0], BatchEvaluator(cfg).evaluate(theta)[0])
    assert served_model(ros_client) == (cfg, 10)


@pytest.mark.parametrize('params, words', [
    ({'steps': 2}, 'steps'),
    ({'release_step': 99}, 'release_step'),
    ({'dt': -0.01}, 'dt'),
    ({'kp': 'abc'}, 'kp'),
    ({'target': [1.0]}, 'target'),
    ({'max_batch': 0}, 'max_batch'),
])
def test_bad_start_parameters_exit_non_zero_with_a_message(start_node, params, words):
    proc = start_node('throw_sim', params)
    assert proc.wait(timeout=20) == 2
    out = output_of(proc)
    assert words in out and 'Traceback' not in out


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_clean_exit_on_signals(sim, ros_client, sig):
    ros_client.evaluate(np.zeros(10))
    assert sim.end(sig, timeout=10) == 0
    assert 'Traceback' not in output_of(sim)


def test_a_simulator_in_a_namespace_serves_and_publishes_there(start_node, ros_client, tmp_path):
    from throw_contract.client import EvaluateClient

    start_node('throw_sim', {'target': [1.5, 0.5]}, extra_args=['-r', '__ns:=/sim_3'])
    node = ros_client.node
    joints = []
    node.create_subscription(JointState, '/sim_3/joint_states', joints.append, qos.ROLLOUT_STREAM)
    there = EvaluateClient(node, ros_client.spinner, '/sim_3/throw_sim/evaluate', 10.0)
    assert there.wait_for_service(15.0)
    assert served_model(ros_client, '/sim_3/throw_sim') == (ThrowConfig(target=(1.5, 0.5)), 10)
    assert ros_client.spinner.wait_until(lambda: node.count_publishers('/sim_3/joint_states') > 0, 10.0)
    ros_client.spinner.wait_until(lambda: False, 0.5)
    there.evaluate(np.zeros(10), publish=True)
    assert ros_client.spinner.wait_until(lambda: len(joints) >= 100, 10.0)
    assert node.count_publishers('/joint_states') == 0  # nothing in the root namespace
    assert '/sim_3/throw_sim/markers' in dict(node.get_topic_names_and_types())


def test_real_time_factor_makes_each_rollout_take_its_model_time(start_node, ros_client):
    import time

    start_node('throw_sim', {'real_time_factor': 10.0})  # 100 steps of 0.01 s: 0.1 s each
    assert ros_client.wait_for_service(15.0)
    thetas = np.random.default_rng(3).normal(0, 300, size=(4, 10))
    start = time.monotonic()
    rewards, _ = ros_client.evaluate(thetas)
    assert time.monotonic() - start >= 0.4
    assert np.array_equal(rewards, BatchEvaluator().evaluate(thetas)[0])


@pytest.mark.parametrize('value', [-1.0, float('nan')])
def test_bad_real_time_factor_and_num_params_are_refused(start_node, value):
    proc = start_node('throw_sim', {'real_time_factor': value})
    assert proc.wait(timeout=20) == 2 and 'real_time_factor' in output_of(proc)
    proc = start_node('throw_sim', {'num_params': 5})
    assert proc.wait(timeout=20) == 2 and 'num_params' in output_of(proc)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_a_throw_streams_is_a_clean_exit(start_node, ros_client, sig):
    import time

    # 3 throws at real time (1 s each): the stream is still going when the signal comes
    sim = start_node('throw_sim', {'real_time_factor': 1.0})
    assert ros_client.wait_for_service(15.0), output_of(sim)
    future = ros_client.client.call_async(request(np.zeros((3, 10)), publish=True))
    ros_client.spinner.wait_until(lambda: False, 1.0)
    assert not future.done()
    start = time.monotonic()
    assert sim.end(sig, timeout=10) == 0, output_of(sim)
    assert time.monotonic() - start < 5 and 'Traceback' not in output_of(sim), output_of(sim)
    ros_client.client.remove_pending_request(future)
