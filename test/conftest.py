"""Test isolation: every test process gets a ROS domain of its own, on this host only.

The domain is reserved with domain_coordinator (a bound port per domain id), so
parallel test runs on one machine never see each other's nodes, nor a user's; each
pytest-xdist worker (`make test` runs four) is a test process of its own. The
domains are taken from 1-100, or from the range BALL_THROW_TEST_DOMAINS names
(`BALL_THROW_TEST_DOMAINS=150-170 make test`: a shared machine's assigned ones). Every
process of a test has one BLAS thread: the matrices are small, and the nodes a test
starts share the cores with it (threads spinning for each other made a learner's
least squares five times slower on 2 busy cores).
"""
import msg_utils.process_setup  # noqa: F401  (before numpy)

import contextlib
import itertools
import os
import re
import subprocess

import pytest

from support import SIM_EVALUATE

_domain = contextlib.ExitStack()


DOMAINS = 'BALL_THROW_TEST_DOMAINS'
# The highest domain id Fast DDS's port formula allows on one host (ROS 2's docs).
MOST_DOMAIN = 232


def domain_range(text: str) -> range | str:
    """The domain ids BALL_THROW_TEST_DOMAINS names ('lo-hi', or one id), or why not."""
    found = re.fullmatch(r'\s*(\d+)(?:\s*-\s*(\d+))?\s*', text)
    low, high = (int(found[1]), int(found[2] or found[1])) if found else (1, 0)
    if not found or not 0 <= low <= high <= MOST_DOMAIN:
        return (f'{DOMAINS}={text!r}: give the ROS domain ids the tests may take as LOW-HIGH '
                f'(or one id), within 0-{MOST_DOMAIN}')
    return range(low, high + 1)


def pytest_configure(config):
    from domain_coordinator import domain_id

    text = os.environ.get(DOMAINS, '')
    ids = domain_range(text) if text else range(1, 101)
    if isinstance(ids, str):
        raise pytest.UsageError(ids)
    turn = itertools.cycle(ids)
    try:
        os.environ['ROS_DOMAIN_ID'] = str(_domain.enter_context(domain_id(turn.__next__)))
    except RuntimeError:
        raise pytest.UsageError(f'every ROS domain of {ids.start}-{ids.stop - 1} is taken by '
                                f'another test run on this machine (set {DOMAINS})') from None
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
    from throw_system.processes import NodeProcess

    started = []

    def start(name, params=None, **kw):
        log = open(tmp_path / f'{name}-{len(started)}.log', 'w+')
        proc = NodeProcess(name, params, stdout=log, stderr=subprocess.STDOUT, **kw)
        proc.log = log
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.end(timeout=5)
        proc.log.close()


@pytest.fixture
def ros_client(rclpy_context):
    """A client-side node and executor in the test process, and an EvaluateClient of the
    root simulator on it."""
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    node = rclpy_context.create_node(f'test_client_{os.getpid()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    evaluator = EvaluateClient(node, Spinner(executor), SIM_EVALUATE, call_timeout=10.0)
    yield evaluator
    executor.shutdown()
    node.destroy_node()


@pytest.fixture
def make_nodes(rclpy_context):
    """make_nodes(*names, spun=None) -> (node, ..., executor): nodes in this process, their
    names stamped so that no two tests share one, and an executor that spins those of
    `spun` (default: all); everything is destroyed at teardown, pass or fail."""
    import time

    from rclpy.executors import SingleThreadedExecutor

    made = []

    def make(*names, spun=None):
        stamp = time.monotonic_ns()
        nodes = [rclpy_context.create_node(f'{name}_{stamp}') for name in names]
        executor = SingleThreadedExecutor()
        for i, node in enumerate(nodes):
            if spun is None or i in spun:
                executor.add_node(node)
        made.append((nodes, executor))
        return (*nodes, executor)

    yield make
    for nodes, executor in made:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
