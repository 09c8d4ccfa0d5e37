"""Test isolation: every test process gets a ROS domain of its own, on this host only.

The domain is reserved with domain_coordinator (a bound port per domain id), so
parallel test runs on one machine never see each other's nodes, nor a user's.
"""
import contextlib
import subprocess
import os

import pytest

_domain = contextlib.ExitStack()


def pytest_configure(config):
    from domain_coordinator import domain_id

    os.environ['ROS_DOMAIN_ID'] = str(_domain.enter_context(domain_id()))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)


def pytest_unconfigure(config):
    _domain.close()


@pytest.fixture(scope='session')
def rclpy_context():
    """rclpy initialised once for the test process (nodes inside tests are clients only)."""
    import rclpy
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


@pytest.fixture
def start_node(tmp_path):
    """start_node(name, params) runs an installed node in its own process, with its
    output in tmp_path/<name>.log; every node is stopped at teardown, pass or fail."""
    from throw_learner.processes import NodeProcess

    started = []

    def start(name, params=None, **kw):
        log = open(tmp_path / f'{name}-{len(started)}.log', 'w+')
        proc = NodeProcess(name, params, stdout=log, stderr=subprocess.STDOUT, **kw)
        proc.log = log
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop(timeout=5)
        proc.log.close()


def output_of(proc) -> str:
    proc.log.flush()
    proc.log.seek(0)
    return proc.log.read()


@pytest.fixture
def ros_client(rclpy_context):
    """A client-side node and executor in the test process, and a RosEvaluator on it."""
    from rclpy.executors import SingleThreadedExecutor

    from throw_learner.ros_evaluator import RosEvaluator

    node = rclpy_context.create_node(f'test_client_{os.getpid()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    evaluator = RosEvaluator(node, executor, '/throw_sim/evaluate', call_timeout=10.0)
    yield evaluator
    executor.shutdown()
    node.destroy_node()


def spin_until(evaluator, condition, timeout=10.0):
    """Spin the client's executor until condition() holds; False on timeout."""
    import time

    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        evaluator.executor.spin_once(timeout_sec=0.05)
    return True


def assert_throw_is_the_oracles(theta, joint_states, ball_poses):
    """One throw's JointState and PoseStamped messages (any decoder's objects) hold
    exactly what the oracle simulator computes for theta."""
    import numpy as np

    from throw_sim.model import simulate

    ref = simulate(theta)
    assert len(joint_states) == len(ball_poses) == len(ref.time)
    np.testing.assert_array_equal([list(m.name) for m in joint_states],
                                  [['shoulder', 'elbow']] * len(ref.time))
    np.testing.assert_array_equal([m.position for m in joint_states], ref.q)
    np.testing.assert_array_equal([m.velocity for m in joint_states], ref.q_dot)
    np.testing.assert_array_equal([m.effort for m in joint_states], ref.u)
    np.testing.assert_array_equal([[p.pose.position.x, p.pose.position.y] for p in ball_poses],
                                  ref.ball)
    assert all(p.header.frame_id == 'world' for p in ball_poses)
