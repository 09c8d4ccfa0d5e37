"""A service served from its own thread and clients waited on outside the executor
(msg_utils/off_executor.py), and a signal waking a wait (msg_utils/signals.py): nodes
in this process, over DDS."""
import subprocess
import sys
import textwrap
import time

import pytest

from msg_utils import qos
from msg_utils.off_executor import ClientWait, ThreadedService

pytestmark = pytest.mark.ros


@pytest.fixture
def nodes(make_nodes):
    return make_nodes('off_server', 'off_client', spun=(1,))  # the server's node is never spun


def test_answers_come_from_the_service_thread_at_once_or_at_their_time(nodes):
    from ball_throw_interfaces.srv import EvaluatePolicy

    server, client_node, _ = nodes
    sent = time.monotonic()

    def on_request(request, reply):
        response = EvaluatePolicy.Response(success=True, message=str(request.num_params))
        if request.num_params == 0:
            reply(response)  # at once, though the one before waits
        else:
            service.later(sent + 0.05 * request.num_params, lambda: reply(response))

    service = ThreadedService(server, EvaluatePolicy, '~/evaluate', on_request, qos.SERVICE)
    try:
        client = client_node.create_client(EvaluatePolicy,
                                           server.resolve_service_name('~/evaluate'))
        wait = ClientWait(client_node.context)
        deadline = time.monotonic() + 10
        while not client.service_is_ready():
            assert time.monotonic() < deadline, 'the service never appeared'
            time.sleep(0.05)
        futures = [client.call_async(EvaluatePolicy.Request(num_params=n)) for n in (4, 2, 0)]
        answered = []
        while len(answered) < 3:
            assert time.monotonic() < deadline, answered
            if wait.wait([client], 1.0) == [client]:
                while True:
                    header, response = client.handle.take_response(EvaluatePolicy.Response)
                    if header is None:
                        break
                    answered.append((response.message, time.monotonic() - sent))
        wait.close()
        assert [m for m, _ in answered] == ['0', '2', '4'], answered
        assert answered[1][1] >= 0.1 and answered[2][1] >= 0.2, answered
        assert all(not f.done() for f in futures)  # taken here, not by an executor
    finally:
        service.close()


def test_a_wait_with_nothing_to_take_ends_at_its_timeout(nodes):
    from ball_throw_interfaces.srv import EvaluatePolicy

    _, client_node, _ = nodes
    client = client_node.create_client(EvaluatePolicy, '/off_executor_test/nobody')
    wait = ClientWait(client_node.context)
    start = time.monotonic()
    assert wait.wait([client], 0.2) == [] and time.monotonic() - start >= 0.19
    assert wait.wait([], 5.0) == []
    wait.close()


def test_a_signal_calls_the_trigger_from_a_thread_of_its_own():
    # its own process: it replaces the signal handlers and the wake-up fd
    script = textwrap.dedent('''
        import os, signal, threading
        from msg_utils.signals import SignalFlag
        woken = threading.Event()
        flag = SignalFlag().install()
        flag.wake_on_signal(woken.set)
        os.kill(os.getpid(), signal.SIGTERM)
        print(woken.wait(5.0), flag.raised(), flush=True)
    ''')
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 0 and done.stdout.split() == ['True', 'True'], done
