"""The learner's evaluate() over one or more EvaluatePolicy servers: the fan-out
scheduler (fanout.py) and the model vetting (vetting.py) wired to a client per
service (clients.py).

Each server has at most one request out, across batches. A request not answered
within call_timeout is given up (a killed server never answers) and the server is
vetted again before its next one; its chunk goes to whoever is free. Vetting is
done between the batch's sends and receives, never waited for, so a server that is
up but never answers costs the run nothing. An answer that breaks the service's
contract takes its server out of the run and its rows go elsewhere; a refusal
(success=false) fails the batch at once, since every server would refuse it. The
batch fails when no usable server is left, or none has answered for call_timeout +
reconnect_timeout.
"""
from __future__ import annotations

import statistics
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from msg_utils import qos
from throw_learner.clients import (EvaluateClient, EvaluationError, ParameterClient, Spinner,
                                   contract_problem, server_node, unpack)
from throw_learner.fanout import FanOut, alike, chunk_rows, chunks_for
from throw_learner.vetting import READ, Backoff, ModelVetting, VettingAttempt
from throw_sim.interface import config_from
from throw_sim.model import ThrowConfig

EVALUATE_TYPE = 'ball_throw_interfaces/srv/EvaluatePolicy'
# How long one vetting attempt waits at each stage before it is given up (and tried
# again after a pause): the first answers to a fresh client can take a second on a
# loaded machine.
VETTING_LIMIT = 2.0


@dataclass
class Request:
    """A server's one request out: its future, the batch and chunk it is for, when sent."""

    future: object
    batch: int
    chunk: int
    sent: float


class Server:
    """One EvaluatePolicy server as the evaluator sees it."""

    def __init__(self, client: EvaluateClient):
        self.client = client
        self.name = client.service
        self.parameters: ParameterClient | None = None
        self.attempt: VettingAttempt | None = None
        self.out: Request | None = None
        self.asked: list[str] = []  # the parameters its node declares, of those vetting reads
        self.why = ''  # why its last vetting failed, for the run's start messages
        self.times = deque(maxlen=5)  # seconds per row of its last answers

    def seconds_per_row(self) -> float | None:
        return statistics.median(self.times) if self.times else None

    def close(self) -> None:
        if self.attempt is not None:
            self.attempt.close()
        if self.out is not None:
            self.client.withdraw(self.out.future)
        if self.parameters is not None:
            self.parameters.close()
        self.client.close()


class FanOutEvaluator:
    """evaluate(thetas) -> (rewards, ball_final) over every usable server; the same
    answers whatever the number of servers, whichever answered."""

    def __init__(self, node, executor, service_names, call_timeout: float,
                 reconnect_timeout: float = 10.0, interrupted=lambda: False,
                 discover: bool = False):
        self.node = node
        self.spinner = Spinner(executor, interrupted)
        self.call_timeout = float(call_timeout)
        self.reconnect_timeout = float(reconnect_timeout)
        self.discover = discover
        self.log = node.get_logger()
        self.vetting = ModelVetting(warn=self.log.warning)
        self.backoff = Backoff()
        self.servers: dict[str, Server] = {}
        self.skipped: set[str] = set()  # found, and not usable
        self.served: dict[str, int] = {}  # rows each server's answers gave the run
        for name in service_names:
            self.add(node.resolve_service_name(name))
        self.listed = list(self.servers)
        self.seconds_per_row = []  # learned across batches, for the hedging deadline
        self._looked = -1e9
        self._batches = 0
        self._held: dict[str, dict] | None = None  # start(): values read, judged in order
        self._watching = None

    # ---- the servers ----

    def add(self, service: str) -> None:
        if service not in self.servers:
            self.servers[service] = Server(EvaluateClient(self.node, self.spinner, service,
                                                          self.call_timeout))

    def close(self) -> None:
        """Destroy what this evaluator made on its node (a served learner makes one
        evaluator per goal, on the same node)."""
        for server in self.servers.values():
            server.close()
        self.servers.clear()
        if self._watching is not None:
            self.node.destroy_subscription(self._watching)
            self._watching = None

    def look_for_servers(self, now: float) -> None:
        """Discovery mode: every EvaluatePolicy service on the graph, by type."""
        if not self.discover or now - self._looked < 0.5:
            return
        self._looked = now
        for name, types in self.node.get_service_names_and_types():
            if EVALUATE_TYPE in types and name not in self.servers and name not in self.skipped:
                if server_node(name) == '/':  # no node's namespace holds it: no num_params
                    self.skipped.add(name)
                    self.log.warning(f'not using {name}: a service at the root namespace has '
                                     'no node to read num_params and the model from')
                    continue
                self.log.info(f'found a simulator: {name}')
                self.add(name)

    def usable(self) -> list[str]:
        return [name for name in self.servers if self.vetting.usable(name)]

    def report(self) -> dict[str, dict]:
        """{server: {rows, dropped}} of every server that served the run or was dropped
        from it: the rows its answers gave, and why it was left out ('' if it was not)."""
        out = {}
        for name in [*self.servers, *sorted(self.skipped)]:
            rows = self.served.get(name, 0)
            dropped = self.vetting.verdicts.get(name, '') if name in self.servers else \
                'a service at the root namespace, which no node owns'
            if rows or dropped:
                out[name] = {'rows': rows, 'dropped': dropped}
        return out

    def count(self, server: Server, rows: int) -> None:
        self.served[server.name] = self.served.get(server.name, 0) + rows

    # ---- vetting, between sends and receives ----

    def vet(self, now: float) -> None:
        """One step of every vetting in progress; start one for each server that is up,
        not yet judged and due."""
        self.look_for_servers(now)
        for name, server in self.servers.items():
            if name in self.vetting.verdicts or (self._held is not None and name in self._held):
                continue
            if server.attempt is None:
                if server.out is None and self.backoff.due(name, now) and server.client.is_up():
                    self.begin_vetting(server, now)
                continue
            state, found = server.attempt.step(now)
            if state == VettingAttempt.PENDING:
                continue
            server.attempt = None
            if state == VettingAttempt.FAILED:
                pause = self.backoff.failed(name, now)
                server.why = found
                self.log.debug(f'{name}: {found}; trying again in {pause:g} s')
                continue
            self.backoff.succeeded(name)
            server.why = ''
            server.parameters.close()
            server.parameters = None
            values = ParameterClient.values(READ, server.asked, found)
            if self._held is not None:
                self._held[name] = values
            else:
                self.vetting.judge(name, values)

    def begin_vetting(self, server: Server, now: float) -> None:
        if server.parameters is None:
            server.parameters = ParameterClient(self.node, self.spinner, server_node(server.name))
        parameters = server.parameters

        def get_declared(listed):
            server.asked = parameters.declared(READ, listed)
            return parameters.get_request(server.asked)

        server.attempt = VettingAttempt(
            [lambda _none: server.client.probe(), parameters.list_request, get_declared],
            self._withdraw(server), now, limit=VETTING_LIMIT, node=parameters.server)

    @staticmethod
    def _withdraw(server: Server):
        def withdraw(future):
            # a probe's future belongs to the evaluate client, a read's to the parameter
            # client; each ignores a future it does not hold
            server.client.withdraw(future)
            if server.parameters is not None:
                server.parameters.withdraw(future)
        return withdraw

    def start(self, timeout: float) -> dict[str, str]:
        """Vet the servers for up to timeout s: until one has answered and each other
        listed one has answered too or, being up, has failed a vetting attempt (it joins
        the run later if it passes one). The first listed server that answered sets the
        run's model; the others are judged against it. Returns {server: why} of the
        listed servers the run starts without ('' for those it uses)."""
        self._held = {}

        def settled():
            self.vet(time.monotonic())
            return bool(self._held) and all(name in self._held or self.servers[name].why
                                            for name in self.listed)

        try:
            self.spinner.wait_until(settled, timeout)
        finally:
            held, self._held = self._held, None
        for name in [n for n in self.servers if n in held]:
            self.vetting.judge(name, held[name])
        return {name: self.why_not(name) for name in self.listed}

    def why_not(self, name: str) -> str:
        """'' for a usable server, else why the run does not use it."""
        if self.vetting.usable(name):
            return ''
        if self.vetting.excluded(name):
            return self.vetting.verdicts[name]
        server = self.servers[name]
        if server.why:
            return server.why
        return 'not on the graph' if not server.client.is_up() else 'still being vetted'

    def is_up(self) -> bool:
        """Some server is on the graph (discovery included)."""
        self.look_for_servers(time.monotonic())
        return any(s.client.is_up() for s in self.servers.values())

    # ---- what the run reads off its reference server ----

    def num_params(self) -> int | None:
        """The length of one parameter vector, as the run's servers declare it."""
        value = (self.vetting.reference or {}).get('num_params')
        return value if isinstance(value, int) and not isinstance(value, bool) and value > 0 \
            else None

    def fingerprint(self) -> str | None:
        """The model fingerprint the run's reference server declares (None if it does
        not: a server of another task)."""
        value = self.vetting.declared_fingerprint
        return value if isinstance(value, str) and value else None

    def model_config(self) -> ThrowConfig | None:
        """The run's throw model, from the reference server's parameters (None if it has
        none: a server of another task)."""
        values = self.vetting.reference
        try:
            return config_from(values) if values else None
        except ValueError:
            return None

    def watch_parameters(self) -> None:
        """For servers whose answers carry no model fingerprint: their parameter events.
        (Only then: one more subscription in the wait set costs each call ~0.2 ms.)"""
        from rcl_interfaces.msg import ParameterEvent

        self._watching = self.node.create_subscription(
            ParameterEvent, '/parameter_events', self._on_parameters, qos.PARAMETER_EVENTS)

    def _on_parameters(self, event) -> None:
        for name in self.servers:
            if server_node(name) == event.node:
                self.vetting.parameters_changed(name, [p.name for p in event.new_parameters],
                                                [p.name for p in event.changed_parameters])

    def same_model(self, name: str, fingerprint: str) -> bool:
        if not fingerprint and self._watching is None:
            self.watch_parameters()
        return self.vetting.same_model(name, fingerprint)

    # ---- evaluate ----

    def evaluate(self, thetas, publish: bool = False):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if publish:
            return self.publish(thetas)
        return self.submit(thetas).result()

    def submit(self, thetas) -> AloneBatch | ScheduledBatch:
        """A batch sent out: its result() waits for it (algorithms.run overlaps the
        writing of a checkpoint with that wait)."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        alone = self.alone(len(thetas))
        if alone is not None:
            return AloneBatch(self, alone, thetas)
        return ScheduledBatch(self, thetas)

    def alone(self, rows: int) -> Server | None:
        """The server of a run that has no other (listed or to be found), when it is
        usable, free and takes the whole batch: its batches skip the scheduler, whose
        bookkeeping costs a call about a fifth more."""
        if self.discover or len(self.servers) != 1:
            return None
        server = next(iter(self.servers.values()))
        most = self.vetting.max_batch(server.name)
        usable = server.out is None and self.vetting.usable(server.name)
        return server if usable and (most is None or rows <= most) else None

    def chunking(self, rows: int, usable: list[str]) -> tuple[int, int]:
        """(most rows a chunk, fewest chunks) of a batch: one chunk per server when their
        speeds so far are alike (a batch then costs one round trip), two per server when
        they are not, so that a fast one takes more; never more rows than the smallest
        max_batch."""
        most = min((self.vetting.max_batch(n) or rows for n in usable), default=rows)
        same = alike([self.servers[n].seconds_per_row() for n in usable])
        return min(most, chunk_rows(rows, len(usable), same)), chunks_for(len(usable), same)

    def receive(self, server: Server, fan: FanOut, batch: int, now: float) -> bool:
        """Take in the server's answer if it has come (True when it counts for this
        batch), or give its request up after call_timeout."""
        out = server.out
        if not out.future.done():
            server.client.take_waiting()
        if not out.future.done():
            if now - out.sent > self.call_timeout:
                server.client.withdraw(out.future)
                server.out = None
                fan.forget(server.name)
                self.vetting.forget(server.name)  # vet it again: it may have restarted
            return False
        server.out = None
        if out.batch != batch:
            return False  # an answer to an earlier batch, which others completed
        rows = fan.chunks[out.chunk].rows
        answer = self.take(server, out.future.result(), rows)
        if answer is None:
            fan.forget(server.name)
            return False
        server.times.append((now - out.sent) / rows)
        if not fan.answered(out.chunk, server.name, now, *answer):
            return False
        self.count(server, rows)
        return True

    def wait(self, seconds: float, servers=None) -> list[Server] | None:
        """Wait up to `seconds` for an answer of `servers` (default: those with a request
        out): the servers whose answers came, taken into their futures; None when any
        may have (the executor was spun). A vetting's reads and a parameter watch are
        served by the executor alone, so while either is on, it is spun."""
        if self._watching is not None or any(s.attempt is not None
                                             for s in self.servers.values()):
            self.spinner.spin(seconds)
            return None
        if servers is None:
            servers = [s for s in self.servers.values() if s.out is not None]
        by_client = {s.client.client: s for s in servers}
        ready = self.spinner.wait_for(list(by_client), seconds)
        if ready is None:
            return None
        for client in ready:
            by_client[client].client.take_waiting()
        return [by_client[client] for client in ready]

    def take(self, server: Server, response, rows: int):
        """(rewards, ball_final) of an answer that counts; None for one that does not (its
        server was taken out meanwhile, broke the contract or serves another model).
        A refusal fails the batch: every server would refuse it."""
        if not self.vetting.usable(server.name):
            return None
        if not response.success:
            raise EvaluationError(f'{server.name} refused the request: {response.message}')
        problem = contract_problem(response, rows)
        if problem:
            self.vetting.exclude(server.name, f'{problem}: its answer was dropped and its '
                                              'rows sent elsewhere')
            return None
        if not self.same_model(server.name, response.message):
            return None
        return unpack(response)

    def publish(self, thetas):
        """Stream a throw: on one server, the first usable one."""
        usable = self.usable() or list(self.servers)
        if not usable:
            raise EvaluationError('no simulator to stream the throw')
        return self.servers[usable[0]].client.evaluate(thetas, publish=True)

    def nobody_answered(self) -> EvaluationError:
        return EvaluationError(
            f'no simulator answered for {self.call_timeout + self.reconnect_timeout:g} s '
            f'(call_timeout + reconnect_timeout); tried {", ".join(self.servers)}')


class AloneBatch:
    """A batch in one request to a run's only server, waited for as a single client
    waits; when it is not answered within call_timeout or its answer does not count,
    the scheduler takes the batch over, with the same rules."""

    def __init__(self, evaluator: FanOutEvaluator, server: Server, thetas: np.ndarray):
        self.evaluator, self.server, self.thetas = evaluator, server, thetas
        self.future = server.client.send(thetas)
        self.sent = time.monotonic()

    def result(self):
        ev, server = self.evaluator, self.server
        try:
            while not self.future.done():
                ev.spinner.poll()
                left = self.sent + ev.call_timeout - time.monotonic()
                if left <= 0:
                    server.client.withdraw(self.future)
                    ev.vetting.forget(server.name)  # vet it again: it may have restarted
                    return ScheduledBatch(ev, self.thetas).result()
                if ev.wait(min(left, 0.5), [server]) is None:
                    # the executor went round instead: take an answer it left, as
                    # receive() does on a scheduled batch's full look
                    server.client.take_waiting()
        except BaseException:
            server.client.withdraw(self.future)
            raise
        answer = ev.take(server, self.future.result(), len(self.thetas))
        if answer is None:
            return ScheduledBatch(ev, self.thetas).result()
        ev.count(server, len(self.thetas))
        return answer


class ScheduledBatch:
    """A batch in chunks over every usable server (fanout.FanOut decides who does
    what); the first chunks are sent when it is made."""

    def __init__(self, evaluator: FanOutEvaluator, thetas: np.ndarray):
        ev = evaluator
        self.evaluator, self.thetas = ev, thetas
        size, count = ev.chunking(len(thetas), ev.usable())
        self.fan = FanOut(len(thetas), size, ev.seconds_per_row, first_deadline=ev.call_timeout,
                          count=count)
        ev._batches += 1
        self.batch = ev._batches
        self.last_answer = time.monotonic()
        self.send(self.last_answer)

    def send(self, now: float) -> None:
        """A chunk to each usable server that has none out, starting from another server
        each batch: the first sent are the first answered, and a server's times must not
        depend on its place in the order (chunking() compares them)."""
        ev, fan = self.evaluator, self.fan
        servers = list(ev.servers.items())
        turn = self.batch % len(servers) if servers else 0
        for name, server in servers[turn:] + servers[:turn]:
            if server.out is None and ev.vetting.usable(name):
                index = fan.next_for(name, now, ev.vetting.max_batch(name))
                if index is not None:
                    chunk = fan.chunks[index]
                    server.out = Request(server.client.send(self.thetas[chunk.start:chunk.stop]),
                                         self.batch, index, now)
                    fan.sent(index, name, now)

    def result(self):
        ev, fan = self.evaluator, self.fan
        arrived = None  # the servers whose answers came (None: look at every one)
        while True:
            ev.spinner.poll()
            now = time.monotonic()
            for server in ev.servers.values() if arrived is None else arrived:
                if server.out is not None and ev.receive(server, fan, self.batch, now):
                    self.last_answer = now
            if fan.done():
                return fan.result()
            if now - self.last_answer > ev.call_timeout + ev.reconnect_timeout:
                raise ev.nobody_answered()
            if ev.servers and all(ev.vetting.excluded(n) for n in ev.servers) \
                    and not ev.discover:
                raise EvaluationError('no usable simulator is left: ' + '; '.join(
                    f'{n}: {why}' for n, why in ev.vetting.verdicts.items()))
            ev.vet(now)
            self.send(now)
            arrived = ev.wait(0.05)
