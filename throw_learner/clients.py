"""A small client per service the learner calls, all waiting through one Spinner.

Waiting is done by spinning the caller's executor once at a time until a future
completes: a fraction of what rclpy.spin_until_future_complete costs a call (make
bench measures the two side by side). Evaluate answers, the hot path, are waited for
on a wait set of their clients alone (msg_utils.off_executor says why), with the
executor spun in between so that the node's other callbacks still run. Requests that
are safe to answer twice (a probe, a parameter read) are sent again until one is
answered (msg_utils.answers says why).
"""
from __future__ import annotations

import math
import time

import numpy as np
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from msg_utils.answers import ONCE, first_answer
from msg_utils.batch import from_float64_array, to_float64_array
from msg_utils.off_executor import ClientWait


class EvaluationError(RuntimeError):
    """The simulators refused a request, vanished, broke the service's contract, or did
    not answer in time."""


class Interrupted(Exception):
    """interrupted() turned true (SIGINT/SIGTERM, a cancelled goal) while waiting."""


class Spinner:
    """An executor spun once at a time by the thread that waits, with the flag that
    breaks every wait off."""

    # While answers are waited for outside the executor, it is still spun this often:
    # the node's parameter services and subscriptions wait at most this long.
    EXECUTOR_EVERY = 0.05

    def __init__(self, executor, interrupted=lambda: False):
        self.executor = executor
        self.interrupted = interrupted
        self._direct = ClientWait(executor.context)
        self._spun = -math.inf

    def spin(self, seconds: float) -> None:
        self._spun = time.monotonic()
        self.executor.spin_once(timeout_sec=max(0.0, seconds))

    def wait_for(self, clients, seconds: float) -> list | None:
        """Wait up to `seconds` for an answer to one of `clients` (rclpy clients): those
        with an answer to take; None when the executor was spun instead (it may have
        taken answers itself, into their futures)."""
        now = time.monotonic()
        if not clients:
            self.spin(seconds)
            return None
        if now - self._spun >= self.EXECUTOR_EVERY:
            self.spin(0.0)
            return None
        return self._direct.wait(clients, min(max(0.0, seconds),
                                              self._spun + self.EXECUTOR_EVERY - now))

    def poll(self) -> None:
        if self.interrupted():
            raise Interrupted()

    def wait_until(self, condition, timeout: float) -> bool:
        """Spin until condition() holds (True) or timeout passes (False)."""
        deadline = time.monotonic() + timeout
        while not condition():
            self.poll()
            if time.monotonic() > deadline:
                return False
            self.spin(0.05)
        return True

    def ask(self, client, request, timeout: float, every: float = 0.5):
        """Send request on client and spin until an answer comes (None after timeout),
        sending it again every `every` s (ONCE: never)."""
        return first_answer(lambda: client.call_async(request), self.spin, timeout, every,
                            withdraw=client.remove_pending_request, poll=self.poll)


def server_node(service: str) -> str:
    """The node that serves a service: its namespace (/sim_1/throw_sim/evaluate ->
    /sim_1/throw_sim), as ~/evaluate puts it there."""
    return service.rsplit('/', 1)[0] or '/'


def request_of(thetas: np.ndarray, publish: bool = False):
    request = EvaluatePolicy.Request(num_params=thetas.shape[1], publish=publish)
    request.thetas = to_float64_array(thetas.ravel())
    return request


def contract_problem(response, rows: int) -> str:
    """How a successful answer breaks the service's contract for `rows` vectors ('' if it
    keeps it): one reward per vector, each finite or -inf (an overflow), and two
    landing coordinates per vector."""
    rewards = from_float64_array(response.rewards)
    if rewards.size != rows:
        return f'it answered {rewards.size} rewards for {rows} vectors'
    if len(response.ball_final) != 2 * rows:
        return f'it answered {len(response.ball_final)} ball_final entries for {rows} vectors'
    bad = np.isnan(rewards) | (rewards == np.inf)
    if bad.any():
        return f'it answered a reward of {rewards[bad][0]} (only finite values and -inf are returns)'
    return ''


def unpack(response):
    """(rewards, ball_final) of an answer that keeps the contract."""
    return (from_float64_array(response.rewards),
            from_float64_array(response.ball_final).reshape(-1, 2))


class EvaluateClient:
    """One EvaluatePolicy service (ball_throw_interfaces/srv/EvaluatePolicy)."""

    def __init__(self, node, spinner: Spinner, service: str, call_timeout: float = 30.0):
        self.node = node
        self.spinner = spinner
        self.service = node.resolve_service_name(service)
        self.call_timeout = float(call_timeout)
        self.client = node.create_client(EvaluatePolicy, self.service, qos_profile=qos.SERVICE)

    def close(self) -> None:
        self.node.destroy_client(self.client)

    def is_up(self) -> bool:
        """On the graph (DDS says so until a dead server's lease runs out)."""
        return self.client.service_is_ready()

    def send(self, thetas: np.ndarray, publish: bool = False):
        """The future of one request (sent once: withdraw() it if it is given up)."""
        return self.client.call_async(request_of(thetas, publish))

    def probe(self):
        """The future of an empty request, which a server refuses at once: its answer
        says that the server's answers reach this client."""
        return self.client.call_async(EvaluatePolicy.Request())

    def withdraw(self, future) -> None:
        self.client.remove_pending_request(future)

    def take_waiting(self) -> None:
        """Take the answers already here straight from the client, as msg_utils.follow
        takes queued messages: through the executor, each costs a round of its own and
        another for its future's done callback."""
        client = self.client
        while True:
            with client.handle:
                header, response = client.handle.take_response(client.srv_type.Response)
            if header is None:
                return
            try:
                future = client.get_pending_request(header.request_id.sequence_number)
            except KeyError:
                continue  # withdrawn
            future.set_result(response)

    def answers(self, timeout: float) -> bool:
        """Whether the server's answers reach us within timeout s (probes sent again
        until one is answered)."""
        return first_answer(self.probe, self.spinner.spin, timeout, withdraw=self.withdraw,
                            poll=self.spinner.poll) is not None

    def wait_for_service(self, timeout: float) -> bool:
        """True once the service is discovered and has answered a probe."""
        deadline = time.monotonic() + timeout
        return self.spinner.wait_until(self.is_up, timeout) and \
            self.answers(max(0.0, deadline - time.monotonic()))

    def wait(self, seconds: float) -> None:
        """Wait up to `seconds` for an answer, and take the answers here."""
        self.spinner.wait_for([self.client], seconds)
        self.take_waiting()  # also after an executor round, which may leave it

    def call(self, thetas: np.ndarray, publish: bool = False):
        """The answer to one request, sent once (EvaluationError after call_timeout)."""
        response = first_answer(lambda: self.send(thetas, publish), self.wait,
                                self.call_timeout, ONCE, withdraw=self.withdraw,
                                poll=self.spinner.poll)
        if response is None:
            raise EvaluationError(f'{self.service} got no answer within {self.call_timeout} s')
        return response

    def evaluate(self, thetas, publish: bool = False):
        """(rewards, ball_final) of a batch, or EvaluationError for a refusal, a broken
        contract or no answer."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        response = self.call(thetas, publish)
        if not response.success:
            raise EvaluationError(f'{self.service} refused the request: {response.message}')
        problem = contract_problem(response, len(thetas))
        if problem:
            raise EvaluationError(f'{self.service}: {problem}')
        return unpack(response)


class ParameterClient:
    """The parameter services of one node: which names it declares, and their values.

    rclpy answers a GetParameters request that names an undeclared parameter with no
    values at all, so a read of names a node may lack lists the declared ones first.
    """

    def __init__(self, node, spinner: Spinner, server: str):
        self.node = node
        self.spinner = spinner
        self.server = server
        self.lister = node.create_client(ListParameters, f'{server}/list_parameters')
        self.getter = node.create_client(GetParameters, f'{server}/get_parameters')

    def close(self) -> None:
        self.node.destroy_client(self.lister)
        self.node.destroy_client(self.getter)

    def list_request(self, _previous=None):
        """The future of the names the node declares (safe to send again)."""
        return self.lister.call_async(ListParameters.Request())

    def get_request(self, names):
        """The future of the values of `names`, all declared (safe to send again)."""
        return self.getter.call_async(GetParameters.Request(names=list(names)))

    def withdraw(self, future) -> None:
        self.lister.remove_pending_request(future)
        self.getter.remove_pending_request(future)

    @staticmethod
    def declared(names, listed) -> list[str]:
        """Those of `names` that a ListParameters answer holds."""
        have = set(listed.result.names)
        return [name for name in names if name in have]

    @staticmethod
    def values(names, asked, response) -> dict:
        """{name: value} of each of `names`: the values of a read of `asked`, and None for
        a name the node does not declare."""
        got = dict(zip(asked, (parameter_value_to_python(v) for v in response.values)))
        return {name: got.get(name) for name in names}

    def read(self, names, timeout: float) -> dict | None:
        """{name: value or None} of `names` (None if the node does not answer within
        timeout s)."""
        deadline = time.monotonic() + timeout

        def ask(send):
            return first_answer(send, self.spinner.spin, max(0.0, deadline - time.monotonic()),
                                withdraw=self.withdraw, poll=self.spinner.poll)

        listed = ask(self.list_request)
        if listed is None:
            return None
        asked = self.declared(names, listed)
        response = ask(lambda: self.get_request(asked))
        return None if response is None else self.values(names, asked, response)
