"""One simulator shared by many clients at once, each a node over DDS: streaming and
batches side by side on MuJoCo, a crowd of clients, a probe during a long batch, the
bound on queued streams, a model changed under a request, and settings or model files
a simulator cannot use."""
import os
import time

import numpy as np
import pytest

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from msg_utils.arrays import from_float64_array, to_float64_array
from support import SIM_EVALUATE, output_of, set_parameters

pytestmark = pytest.mark.ros
MUJOCO = {'engine': 'mujoco'}


class Clients:
    """Client nodes of one service in this process, spun by one executor (make_nodes'):
    each sends requests asynchronously and the answers are collected as they come."""

    def __init__(self, made, service=SIM_EVALUATE):
        *self.nodes, self.executor = made
        self.clients = [node.create_client(EvaluatePolicy, service, qos_profile=qos.SERVICE)
                        for node in self.nodes]

    def ready(self, timeout=20.0):
        """Every client's probe answered (sent again until it is: msg_utils.answers)."""
        deadline = time.monotonic() + timeout
        for client in self.clients:
            while not client.service_is_ready():
                assert time.monotonic() < deadline, 'the service never appeared'
                self.executor.spin_once(timeout_sec=0.05)
            while True:
                future = client.call_async(EvaluatePolicy.Request())
                resend = time.monotonic() + 0.5
                while not future.done() and time.monotonic() < resend:
                    self.executor.spin_once(timeout_sec=0.05)
                if future.done():
                    break
                client.remove_pending_request(future)
                assert time.monotonic() < deadline, 'a probe was never answered'

    def spin_until(self, condition, timeout):
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
        return condition()


@pytest.fixture
def clients(make_nodes):
    def make(count, service=SIM_EVALUATE):
        return Clients(make_nodes(*[f'shared_{i}' for i in range(count)]), service)

    return make


def request(thetas, publish=False):
    req = EvaluatePolicy.Request(num_params=10, publish=publish)
    req.thetas = to_float64_array(np.asarray(thetas, dtype=float).ravel())
    return req


def answers_of(response):
    return (from_float64_array(response.rewards),
            from_float64_array(response.ball_final).reshape(-1, 2))


def idle_answers(thetas, **cfg):
    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    return engine_for(ThrowConfig(**cfg)).evaluate(thetas)


def test_a_streaming_client_beside_a_batch_client_on_mujoco_changes_no_answer(start_node,
                                                                             clients):
    sim = start_node('throw_sim', MUJOCO)
    pair = clients(2)
    pair.ready()
    streamer, batcher = pair.clients
    rng = np.random.default_rng(8)
    singles = rng.normal(0, 300, (70, 10))
    batches = [rng.normal(0, 300, (60, 10)) for _ in range(40)]
    got_singles, got_batches = [], []
    out = {'single': None, 'batch': None}

    def step():
        for kind, client, todo, got in (('single', streamer, singles, got_singles),
                                        ('batch', batcher, batches, got_batches)):
            future = out[kind]
            if future is not None and future.done():
                got.append(future.result())
                out[kind] = future = None
            if future is None and len(got) < len(todo):
                item = todo[len(got)]
                out[kind] = client.call_async(request(item[None] if item.ndim == 1 else item,
                                                      publish=kind == 'single'))
        return len(got_singles) == len(singles) and len(got_batches) == len(batches)

    assert pair.spin_until(step, 240), (len(got_singles), len(got_batches), output_of(sim))
    assert all(r.success for r in got_singles + got_batches)
    fingerprints = {r.message for r in got_singles + got_batches}
    assert len(fingerprints) == 1 and fingerprints.pop().startswith('model ')
    ideal = idle_answers(np.vstack([singles, *batches]), engine='mujoco')
    got = [answers_of(r) for r in got_singles + got_batches]
    assert np.array_equal(np.concatenate([g[0] for g in got]), ideal[0])
    assert np.array_equal(np.concatenate([g[1] for g in got]), ideal[1])
    assert sim.proc.poll() is None and 'Traceback' not in output_of(sim)


def test_twenty_clients_of_forty_requests_each_get_all_eight_hundred_answers(start_node,
                                                                            clients):
    start_node('throw_sim')
    crowd = clients(20)
    crowd.ready()
    rng = np.random.default_rng(9)
    todo = [[rng.normal(0, 300, (25, 10)) for _ in range(40)] for _ in crowd.clients]
    got = [[] for _ in crowd.clients]
    out = [None] * len(crowd.clients)

    def step():
        for i, client in enumerate(crowd.clients):
            if out[i] is not None and out[i].done():
                got[i].append(out[i].result())
                out[i] = None
            if out[i] is None and len(got[i]) < len(todo[i]):
                out[i] = client.call_async(request(todo[i][len(got[i])]))
        return all(len(g) == len(t) for g, t in zip(got, todo))

    assert crowd.spin_until(step, 120), sum(map(len, got))
    for mine, answers in zip(todo, got):
        for thetas, response in zip(mine, answers):
            assert response.success
            rewards, balls = answers_of(response)
            ideal = idle_answers(thetas)
            assert np.array_equal(rewards, ideal[0]) and np.array_equal(balls, ideal[1])


def test_a_probe_and_a_small_batch_are_answered_while_a_long_batch_is_computed(start_node,
                                                                               clients):
    start_node('throw_sim', MUJOCO)
    pair = clients(2)
    pair.ready()
    long_client, other = pair.clients
    long = long_client.call_async(request(np.random.default_rng(1).normal(0, 300, (3000, 10))))
    pair.spin_until(lambda: False, 0.5)  # under way
    start = time.monotonic()
    probe = other.call_async(EvaluatePolicy.Request())
    assert pair.spin_until(probe.done, 5.0)
    probe_s = time.monotonic() - start
    small = np.random.default_rng(2).normal(0, 300, (5, 10))
    start = time.monotonic()
    batch = other.call_async(request(small))
    assert pair.spin_until(batch.done, 10.0)
    small_s = time.monotonic() - start
    assert not long.done(), 'the long batch ended first: the test proves nothing'
    assert probe_s < 2.0 and small_s < 3.0, (probe_s, small_s)
    ideal = idle_answers(small, engine='mujoco')
    assert np.array_equal(answers_of(batch.result())[0], ideal[0])
    assert pair.spin_until(long.done, 120) and long.result().success


def test_streams_beyond_max_queued_streams_are_refused_at_once_with_the_reason(start_node,
                                                                            clients):
    start_node('throw_sim', {'max_queued_streams': 3, 'real_time_factor': 2.0})
    one = clients(1)
    one.ready()
    client = one.clients[0]
    futures = [client.call_async(request(np.zeros((1, 10)), publish=True)) for _ in range(6)]
    assert one.spin_until(lambda: sum(f.done() for f in futures) >= 3, 3.0)
    refused = [f.result() for f in futures if f.done()]
    assert len(refused) == 3 and not any(r.success for r in refused)
    assert all('max_queued_streams=3' in r.message for r in refused)
    # each stream takes its throw's model time (1 s) at half of it: the three accepted
    # end one after the other, answered
    assert one.spin_until(lambda: all(f.done() for f in futures), 20.0)
    assert sum(f.result().success for f in futures) == 3


def test_an_answer_carries_the_fingerprint_of_the_model_that_computed_it(start_node, clients,
                                                                        ros_client):
    start_node('throw_sim', MUJOCO)
    one = clients(1)
    one.ready()
    client = one.clients[0]
    thetas = np.random.default_rng(4).normal(0, 300, (1200, 10))
    first = client.call_async(request(thetas[:1]))
    assert one.spin_until(first.done, 20)
    before = first.result().message
    future = client.call_async(request(thetas))
    one.spin_until(lambda: False, 0.5)
    assert set_parameters(ros_client, '/throw_sim', kp=900.0)[0].successful
    assert one.spin_until(future.done, 120)
    response = future.result()
    assert response.message == before
    assert np.array_equal(answers_of(response)[0], idle_answers(thetas, engine='mujoco')[0])
    after = client.call_async(request(thetas[:2]))
    assert one.spin_until(after.done, 20)
    assert after.result().message != before
    assert np.array_equal(answers_of(after.result())[0],
                          idle_answers(thetas[:2], engine='mujoco', kp=900.0)[0])


def test_settings_whose_rollouts_cannot_fit_are_refused_and_the_service_goes_on(
        start_node, ros_client):
    sim = start_node('throw_sim', {**MUJOCO, 'steps': 100_000, 'substeps': 1000})
    assert sim.wait(timeout=30) == 2
    assert 'GiB' in output_of(sim) and 'Traceback' not in output_of(sim)
    sim = start_node('throw_sim', MUJOCO)
    assert ros_client.wait_for_service(20)
    result = set_parameters(ros_client, '/throw_sim', substeps=1000, steps=100_000)
    assert result[0].successful and not result[1].successful and 'GiB' in result[1].reason
    response = ros_client.call(np.zeros((2, 10)))
    assert response.success
    assert sim.end() == 0 and 'Traceback' not in output_of(sim)


@pytest.mark.parametrize('special', ['/dev/zero', 'fifo'])
def test_a_model_file_that_is_not_a_regular_file_is_refused_and_signals_still_end_the_node(
        start_node, ros_client, tmp_path, special):
    path = special
    if special == 'fifo':
        path = str(tmp_path / 'fifo')
        os.mkfifo(path)
    sim = start_node('throw_sim', {**MUJOCO, 'model_file': path})
    assert sim.wait(timeout=30) == 2
    log = output_of(sim)
    assert 'not a regular file' in log and log.count('\n') == 1 and 'Traceback' not in log
    sim = start_node('throw_sim', MUJOCO)
    assert ros_client.wait_for_service(20)
    result = set_parameters(ros_client, '/throw_sim', model_file=path)[0]
    assert not result.successful and 'not a regular file' in result.reason
    assert ros_client.call(np.zeros((1, 10))).success
    assert sim.end() == 0
