"""throw_policy as a process under load and against the wrong simulator: a burst of
requests all answered, a request for theta answered while throws wait for a simulator
that is down, and a simulator of another model refused, naming the difference."""
import json
import time
from dataclasses import asdict

import numpy as np
import pytest

from support import REGION, output_of

pytestmark = pytest.mark.ros


def policy_folder(tmp_path, name='learnt'):
    """A run folder as cgn leaves it (a short in-process run of the default model)."""
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.engines import engine_for
    from throw_sim.model import BatchEvaluator, ThrowConfig

    algo = make_algorithm('cgn', dim=10, region=REGION, anchors=3, num_samples=3, seed=1,
                          max_iterations=4, tolerance=0.0)
    run(algo, BatchEvaluator())
    cfg = ThrowConfig()
    (tmp_path / name).mkdir()
    (tmp_path / name / 'result.json').write_text(json.dumps({
        'algorithm': 'cgn', 'policy': algo.result(), 'model': asdict(cfg),
        'model_fingerprint': engine_for(cfg).fingerprint}))


def serve(start_node, tmp_path, call_timeout=2.0):
    policy_folder(tmp_path)
    return start_node('throw_policy', {'output_dir': str(tmp_path), 'run': 'learnt',
                                       'call_timeout': call_timeout})


def client_of(node, timeout=30.0):
    from ball_throw_interfaces.srv import ThrowAt

    from msg_utils import qos

    client = node.create_client(ThrowAt, '/throw_policy/throw_at', qos_profile=qos.SERVICE)
    assert client.wait_for_service(timeout_sec=timeout)
    return client


def request(throw=False, target=(2.0, 1.0)):
    from ball_throw_interfaces.srv import ThrowAt

    return ThrowAt.Request(target=list(map(float, target)), throw_on_simulator=throw)


def first_answer(client, executor, timeout=30.0):
    """Probe until the server's answers reach this client (Fast DDS can drop the first)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        future = client.call_async(request())
        executor.spin_until_future_complete(future, timeout_sec=1.0)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError('throw_policy never answered')


def wait_all(executor, futures, timeout):
    deadline = time.monotonic() + timeout
    while not all(f.done() for f in futures) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return [f.done() for f in futures]


def test_a_burst_of_a_hundred_requests_is_answered_whole(start_node, tmp_path, make_nodes):
    proc = serve(start_node, tmp_path)
    node, executor = make_nodes('burst')
    client = client_of(node)
    first_answer(client, executor)
    futures = [client.call_async(request(target=(1.6 + 0.008 * i, 1.0))) for i in range(100)]
    done = wait_all(executor, futures, 30.0)
    assert all(done), f'{done.count(False)} of 100 not answered; {output_of(proc)}'
    assert all(f.result().success for f in futures)


def test_a_request_for_theta_is_answered_while_throws_wait_for_a_simulator_that_is_down(
        start_node, tmp_path, make_nodes):
    proc = serve(start_node, tmp_path, call_timeout=2.0)  # no simulator is running
    node, executor = make_nodes('waiting')
    client = client_of(node)
    first_answer(client, executor)
    start = time.monotonic()
    throws = [client.call_async(request(throw=True)) for _ in range(5)]
    time.sleep(0.2)
    plain = client.call_async(request())
    assert wait_all(executor, [plain], 5.0) == [True], output_of(proc)
    assert plain.result().success and time.monotonic() - start < 2.0
    # each throw has call_timeout from its arrival in all, its turn at the client included
    assert all(wait_all(executor, throws, 8.0)), output_of(proc)
    assert time.monotonic() - start < 2.0 * 2 + 2.0
    assert not any(f.result().success for f in throws)
    assert all('the throw failed' in f.result().message for f in throws)


def test_a_simulator_of_another_model_is_refused_naming_the_difference(
        start_node, tmp_path, make_nodes):
    start_node('throw_sim', {'kp': 1000.0, 'release_step': 40, 'context_region': REGION})
    proc = serve(start_node, tmp_path, call_timeout=10.0)
    node, executor = make_nodes('other_model')
    client = client_of(node)
    first_answer(client, executor)
    future = client.call_async(request(throw=True))
    assert wait_all(executor, [future], 30.0) == [True], output_of(proc)
    got = future.result()
    assert not got.success and 'serves another model than the run learnt on' in got.message
    assert 'kp 1000.0 (not 1400.0)' in got.message and 'release_step 40 (not 50)' in got.message
    assert np.isnan(got.reward) and 'Traceback' not in output_of(proc)
