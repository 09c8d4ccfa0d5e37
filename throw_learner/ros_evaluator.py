"""The simulator's evaluate service behind the same evaluate() as the in-process model."""
from __future__ import annotations

import time

import numpy as np
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from msg_utils.answers import ONCE, first_answer
from msg_utils.batch import from_float64_array, to_float64_array
from msg_utils.params import ParameterError
from throw_learner.fanout import FanOut, chunk_rows
from throw_sim.interface import MODEL_PARAMS, config_from
from throw_sim.model import ThrowConfig


class EvaluationError(RuntimeError):
    """The simulator refused a request, vanished, or did not answer in time."""


class Interrupted(Exception):
    """interrupted() turned true (SIGINT/SIGTERM) while waiting."""


def server_node(service: str) -> str:
    """The node that serves a service: its namespace (/sim_1/throw_sim/evaluate ->
    /sim_1/throw_sim), as ~/evaluate puts it there."""
    return service.rsplit('/', 1)[0] or '/'


# What every server a run uses must agree on.
SERVER_MODEL = ('num_params', *MODEL_PARAMS)
EVALUATE_TYPE = 'ball_throw_interfaces/srv/EvaluatePolicy'


def request_of(thetas: np.ndarray, publish: bool = False):
    request = EvaluatePolicy.Request(num_params=thetas.shape[1], publish=publish)
    request.thetas = to_float64_array(thetas.ravel())
    return request


def unpack(response, server: str, rows: int):
    """(rewards, ball_final) of a response, or EvaluationError for a refusal or a wrong size."""
    if not response.success:
        raise EvaluationError(f'{server} refused the request: {response.message}')
    rewards = from_float64_array(response.rewards)
    if rewards.size != rows or len(response.ball_final) != 2 * rows:
        raise EvaluationError(f'{server} answered {rewards.size} rewards for {rows} vectors')
    return rewards, from_float64_array(response.ball_final).reshape(-1, 2)


class RosEvaluator:
    """Calls <service> (ball_throw_interfaces/srv/EvaluatePolicy) synchronously.

    Waiting is done by spinning the caller's executor once at a time until the
    future completes: the notes measured this at ~0.3 ms a call, where
    spin_until_future_complete costs 20-100x more.
    """

    def __init__(self, node, executor, service_name: str, call_timeout: float,
                 interrupted=lambda: False):
        self.node = node
        self.interrupted = interrupted
        self.executor = executor
        self.service_name = node.resolve_service_name(service_name)
        self.call_timeout = float(call_timeout)
        self.client = node.create_client(EvaluatePolicy, service_name, qos_profile=qos.SERVICE)

    def wait_for_service(self, timeout: float) -> bool:
        """True once the service is discovered and has answered a probe."""
        deadline = time.monotonic() + timeout
        return self.wait_until(self.client.service_is_ready, timeout) and \
            self.answers(self.client, max(0.0, deadline - time.monotonic()))

    def answers(self, client, timeout: float) -> bool:
        """Whether the server of `client` gets answers back to us: an empty request, which
        the simulator refuses at once (and that refusal is the answer we wait for)."""
        return self.ask(client, EvaluatePolicy.Request(), timeout) is not None

    def wait_until(self, condition, timeout: float) -> bool:
        """Spin until condition() holds (True) or timeout passes (False)."""
        deadline = time.monotonic() + timeout
        while not condition():
            if self.interrupted():
                raise Interrupted()
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def call(self, client, request, what: str):
        """Send request on client once and spin until the answer comes, or raise after
        call_timeout."""
        response = self.ask(client, request, self.call_timeout, every=ONCE)
        if response is None:
            raise EvaluationError(f'{what} got no answer within {self.call_timeout} s')
        return response

    def ask(self, client, request, timeout: float, every: float = 0.5):
        """Send request on client and spin until an answer comes (None after timeout).
        A request that may be answered twice (a probe, a parameter read) is sent again
        every `every` s (msg_utils.answers says why); call() sends once."""
        def poll():
            if self.interrupted():
                raise Interrupted()

        return first_answer(lambda: client.call_async(request),
                            lambda seconds: self.executor.spin_once(timeout_sec=seconds),
                            timeout, every, withdraw=client.remove_pending_request, poll=poll)

    def evaluate(self, thetas, publish: bool = False):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        response = self.call(self.client, request_of(thetas, publish), self.service_name)
        return unpack(response, self.service_name, len(thetas))

    def server_parameters(self, names, timeout: float = 2.0, service: str = '') -> dict | None:
        """Parameters of the server node of `service` (default: the first; None if they
        cannot be read); a name the node does not declare reads as None."""
        server = server_node(service or self.service_name)
        client = self.node.create_client(GetParameters, f'{server}/get_parameters')
        try:
            if not self.wait_until(client.service_is_ready, timeout):
                return None
            response = self.ask(client, GetParameters.Request(names=list(names)),
                                self.call_timeout)
            if response is None:
                return None
            return dict(zip(names, (parameter_value_to_python(v) for v in response.values)))
        finally:
            self.node.destroy_client(client)

    def num_params(self) -> int | None:
        """The length of one parameter vector, as the server declares it (num_params)."""
        value = (self.server_parameters(['num_params']) or {}).get('num_params')
        return value if isinstance(value, int) and not isinstance(value, bool) and value > 0 \
            else None

    def model_config(self) -> ThrowConfig | None:
        """The simulator's model, read from its parameters (None if it has none)."""
        values = self.server_parameters(MODEL_PARAMS)
        try:
            return config_from(values) if values else None
        except ParameterError:
            return None


class FanOutEvaluator(RosEvaluator):
    """The same evaluate() over several EvaluatePolicy servers (throw_learner.fanout).

    Each server has at most one request out. A request not answered within
    call_timeout is given up (a killed server never answers) and its chunk goes to
    whoever is free, the same server included once it is back; the batch fails only
    when no server has answered for call_timeout + reconnect_timeout. A refusal
    (success=false) fails at once: another server would refuse it too. A publish
    request goes to one server, the first that is ready.
    """

    def __init__(self, node, executor, service_names, call_timeout: float,
                 reconnect_timeout: float = 10.0, interrupted=lambda: False,
                 discover: bool = False):
        super().__init__(node, executor, service_names[0] if service_names else '/_none',
                         call_timeout, interrupted)
        self.clients = {} if not service_names else {self.service_name: self.client}
        for name in service_names[1:]:
            self.add(node.resolve_service_name(name))
        self.reconnect_timeout = float(reconnect_timeout)
        self.seconds_per_row = []  # learned across batches, for the hedging deadline
        self.discover = discover
        self._looked = 0.0
        # Every server is vetted once before use: its model must be the first one's.
        self.reference = None
        self.fingerprint = None
        self.verdicts = {}  # service -> '' (usable) or why not
        self._watching = False

    def close(self) -> None:
        """Destroy what this evaluator made on its node (a served learner makes one
        evaluator per goal, on the same node)."""
        for client in {self.client, *self.clients.values()}:
            self.node.destroy_client(client)
        self.clients.clear()
        if self._watching:
            self.node.destroy_subscription(self._watching)
            self._watching = False

    def add(self, service: str) -> None:
        if service not in self.clients:
            self.clients[service] = self.node.create_client(EvaluatePolicy, service,
                                                            qos_profile=qos.SERVICE)
            if len(self.clients) == 1:
                self.service_name, self.client = service, self.clients[service]

    def look_for_servers(self) -> None:
        """Discovery mode: every EvaluatePolicy service on the graph, by type."""
        now = time.monotonic()
        if not self.discover or now - self._looked < 0.5:
            return
        self._looked = now
        for name, types in self.node.get_service_names_and_types():
            if EVALUATE_TYPE in types and name not in self.clients:
                self.node.get_logger().info(f'found a simulator: {name}')
                self.add(name)

    def watch_parameters(self) -> None:
        """For servers whose answers carry no model fingerprint: their parameter events.
        (Only then: one more subscription in the wait set costs each call ~0.2 ms.)"""
        from rcl_interfaces.msg import ParameterEvent

        self._watching = self.node.create_subscription(
            ParameterEvent, '/parameter_events', self._on_parameters, qos.PARAMETER_EVENTS)

    def _on_parameters(self, event) -> None:
        """A server whose model changes during the run is not used again for it; one that
        (re)starts, declaring its parameters anew, is vetted again before use."""
        for service in self.clients:
            if server_node(service) != event.node:
                continue
            if any(p.name in SERVER_MODEL for p in event.new_parameters) and \
                    self.verdicts.get(service) == '':
                del self.verdicts[service]
            changed = [p.name for p in event.changed_parameters if p.name in SERVER_MODEL]
            if changed and self.verdicts.get(service) == '':
                self.exclude(service, 'its model parameters changed during the run '
                             f'({", ".join(changed)})')

    def exclude(self, service: str, why: str) -> None:
        self.verdicts[service] = why
        self.node.get_logger().warning(f'not using {service}: {why}')

    def usable(self, service: str) -> bool:
        """Vet a server once (its model against the first server's), then remember."""
        if service not in self.verdicts:
            if not self.answers(self.clients[service], 2.0):
                return False  # its answers do not reach us yet: ask again later
            values = self.server_parameters(SERVER_MODEL, service=service)
            if values is None:
                return False  # not answering parameter requests yet: ask again later
            if self.reference is None:
                self.reference = values
            self.verdicts[service] = ''
            # a name the server does not declare may be missing from the reply: None
            differ = [f'{k} {values.get(k)!r} (not {self.reference.get(k)!r})'
                      for k in SERVER_MODEL if values.get(k) != self.reference.get(k)]
            if differ:
                self.exclude(service, 'it serves another model: ' + ', '.join(differ))
        return not self.verdicts[service]

    def evaluate_on_one(self, thetas):
        """The one-server case of evaluate(), without the scheduler's bookkeeping (it cost
        each call about a quarter more): the same give-up-and-resend rule."""
        name, since = self.service_name, time.monotonic()
        while True:
            try:
                response = self.call(self.client, request_of(thetas), name)
            except EvaluationError:  # no answer within call_timeout: send it again
                if time.monotonic() - since > self.call_timeout + self.reconnect_timeout:
                    raise self.nobody_answered() from None
                continue
            rewards, ball = unpack(response, name, len(thetas))
            if not self.same_model(name, response.message):
                raise EvaluationError(f'{name} answered with another model; no other '
                                      'simulator to use')
            return rewards, ball

    def nobody_answered(self) -> EvaluationError:
        return EvaluationError(
            f'no simulator answered for {self.call_timeout + self.reconnect_timeout:g} s '
            f'(call_timeout + reconnect_timeout); tried {", ".join(self.clients)}')

    def same_model(self, service: str, fingerprint: str) -> bool:
        """An answer counts only if it comes from the run's model: the first answer's
        fingerprint (throw_sim puts one in `message`) is the run's."""
        if self.fingerprint is None:
            self.fingerprint = fingerprint
        if not fingerprint and not self._watching:
            self.watch_parameters()
        if fingerprint == self.fingerprint:
            return True
        if not self.verdicts.get(service):
            self.exclude(service, f'it answered with another model ({fingerprint or "none"}, '
                         f'not {self.fingerprint or "none"})')
        return False

    def candidates(self) -> list[str]:
        """Servers that are up and not excluded, in the order listed (then found)."""
        self.look_for_servers()
        return [name for name, client in self.clients.items()
                if not self.verdicts.get(name) and client.service_is_ready()]

    def settle(self) -> bool:
        """Take the run's model from the first candidate (in the order listed); True once
        there is one. Call it once the servers have had time to come up: until then,
        ready() is empty."""
        candidates = self.candidates()
        if self.reference is None and candidates:
            self.usable(candidates[0])
        return self.reference is not None

    def ready(self) -> list[str]:
        """The usable servers that are up (vetted against the run's model)."""
        if self.reference is None:
            return []
        return [name for name in self.candidates() if self.usable(name)]

    def wait_for_service(self, timeout: float) -> bool:
        return self.wait_until(lambda: bool(self.candidates()) and self.settle(), timeout)

    def server_parameters(self, names, timeout: float = 2.0, service: str = '') -> dict | None:
        # The first usable server speaks for the run (num_params, the model).
        usable = [n for n, v in self.verdicts.items() if not v]
        return super().server_parameters(names, timeout, service or (usable or [''])[0])

    def evaluate(self, thetas, publish: bool = False):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if publish:
            name = (self.ready() or [self.service_name])[0]
            return unpack(self.call(self.clients[name], request_of(thetas, True), name), name,
                          len(thetas))
        if len(self.clients) == 1 and not self.discover:
            return self.evaluate_on_one(thetas)
        fan = FanOut(len(thetas), chunk_rows(len(thetas), len(self.clients)),
                     self.seconds_per_row, first_deadline=self.call_timeout)
        busy = {}  # server -> (future, chunk index, time sent)
        last_answer = time.monotonic()
        try:
            while True:
                if self.interrupted():
                    raise Interrupted()
                now = time.monotonic()
                for name, (future, index, sent) in list(busy.items()):
                    if future.done():
                        del busy[name]
                        chunk = fan.chunks[index]
                        response = future.result()
                        rewards, ball = unpack(response, name, chunk.rows)
                        if self.same_model(name, response.message):
                            fan.answered(index, name, now, rewards, ball)
                            last_answer = now
                        else:
                            fan.forget(name)
                    elif now - sent > self.call_timeout:
                        self.clients[name].remove_pending_request(future)
                        del busy[name]
                        fan.forget(name)
                if fan.done():
                    break
                if now - last_answer > self.call_timeout + self.reconnect_timeout:
                    raise self.nobody_answered()
                if len(busy) < len(self.clients):  # someone may be free: look for work
                    for name in self.ready():
                        index = None if name in busy else fan.next_for(name, now)
                        if index is None:
                            continue
                        chunk = fan.chunks[index]
                        future = self.clients[name].call_async(
                            request_of(thetas[chunk.start:chunk.stop]))
                        busy[name] = (future, index, now)
                        fan.sent(index, name, now)
                self.executor.spin_once(timeout_sec=0.05)
        finally:
            for name, (future, _index, _sent) in busy.items():
                self.clients[name].remove_pending_request(future)
        return fan.result()
