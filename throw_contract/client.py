"""A client of one EvaluatePolicy server, whose answers are held to the contract."""
from __future__ import annotations

import time

import numpy as np

from msg_utils import qos
from msg_utils.answers import ONCE, first_answer
from throw_contract.evaluate import answer_problem, probe, request_of, request_type, unpack


class EvaluationError(RuntimeError):
    """The servers refused a request, vanished, broke the contract, or did not answer in
    time."""


class EvaluateClient:
    """One EvaluatePolicy service, waited on through a msg_utils.spinner.Spinner."""

    def __init__(self, node, spinner, service: str, call_timeout: float = 30.0):
        self.node = node
        self.spinner = spinner
        self.service = node.resolve_service_name(service)
        self.call_timeout = float(call_timeout)
        self.client = node.create_client(request_type(), self.service, qos_profile=qos.SERVICE)

    def close(self) -> None:
        self.node.destroy_client(self.client)

    def is_up(self) -> bool:
        """On the graph (DDS says so until a dead server's lease runs out)."""
        return self.client.service_is_ready()

    def send(self, thetas: np.ndarray, publish: bool = False, seeds=None, contexts=None):
        """The future of one request (sent once: withdraw() it if it is given up)."""
        return self.client.call_async(request_of(thetas, publish, seeds, contexts))

    def send_request(self, request):
        """The future of a request as it is (a checker's, that may break the contract)."""
        return self.client.call_async(request)

    def probe(self):
        """The future of an empty request, which a server refuses at once: its answer
        says that the server's answers reach this client."""
        return self.client.call_async(probe())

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

    def call_request(self, request, timeout: float | None = None):
        """The answer to a request, sent once (None after timeout, default call_timeout)."""
        return first_answer(lambda: self.send_request(request), self.wait,
                            self.call_timeout if timeout is None else timeout, ONCE,
                            withdraw=self.withdraw, poll=self.spinner.poll)

    def call(self, thetas: np.ndarray, publish: bool = False, seeds=None, contexts=None):
        """The answer to one request, sent once (EvaluationError after call_timeout)."""
        response = self.call_request(request_of(thetas, publish, seeds, contexts))
        if response is None:
            raise EvaluationError(f'{self.service} got no answer within {self.call_timeout} s')
        return response

    def evaluate(self, thetas, publish: bool = False, seeds=None, contexts=None):
        """(rewards, ball_final), with each row's status, of a batch (at its rows'
        contexts, if given), or EvaluationError for a refusal, a broken contract or no
        answer."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        response = self.call(thetas, publish, seeds, contexts)
        if not response.success:
            raise EvaluationError(f'{self.service} refused the request: {response.message}')
        problem = answer_problem(response, len(thetas))
        if problem:
            raise EvaluationError(f'{self.service}: {problem}')
        return unpack(response)
