"""The EvaluatePolicy servers a run may use: listed or found by discovery, each vetted
against the run's model (throw_learner.vetting) between a batch's sends and receives,
watched for parameter changes where its answers carry no fingerprint, and judged by
each answer it gives.

A vetting is done between the batch's sends and receives, never waited for, so a
server that is up but never answers costs the run nothing. An answer that breaks the
contract takes its server out of the run; one of another model too.
"""
from __future__ import annotations

import statistics
import time
from collections import deque
from dataclasses import dataclass

from msg_utils import qos
from msg_utils.parameter_client import ParameterClient
from msg_utils.spinner import Spinner
from throw_contract.client import EvaluateClient, EvaluationError
from throw_contract.evaluate import answer_problem, unpack
from throw_contract.names import NUM_PARAMS, SERVICE_TYPE, server_node
from throw_learner.vetting import Backoff, ModelVetting, VettingAttempt

# How long one vetting attempt waits at each stage before it is given up (and tried
# again after a pause): the first answers to a fresh client can take a second on a
# loaded machine.
VETTING_LIMIT = 2.0
ROOT_SERVICE = 'a service at the root namespace, which no node owns'


@dataclass
class Request:
    """A server's one request out: its future, the batch and chunk it is for, when sent."""

    future: object
    batch: int
    chunk: int
    sent: float


class Server:
    """One EvaluatePolicy server as the pool sees it."""

    def __init__(self, client: EvaluateClient):
        self.client = client
        self.name = client.service
        self.parameters: ParameterClient | None = None
        self.attempt: VettingAttempt | None = None
        self.out: Request | None = None
        self.asked: list[str] = []  # the parameters its node declares, of those vetting reads
        self.why = ''  # why its last vetting failed, for the run's start messages
        self.times = deque(maxlen=5)  # seconds per row of its last answers
        self.rows = 0  # rows its answers gave the run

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


# How often a run looks at the graph for a second node of a server's name (a
# simulator left running by hand): a graph query costs microseconds.
TWINS_EVERY = 1.0


class LimitsChanged(Exception):
    """A server refused a request of the run that was within the limits it declared when
    it was vetted (its max_batch lowered under the run, say): it is being vetted again,
    and the batch is to be cut anew to what it declares now."""

    def __init__(self, server: str, message: str):
        super().__init__(f'{server} refused the request: {message}')
        self.server = server


class ParameterWatch:
    """/parameter_events of the pool's servers' nodes, for servers whose answers carry no
    model fingerprint (only then: one more subscription in the wait set costs each call
    ~0.2 ms): a node that declares its model anew restarted, one whose model changed is
    not used again."""

    def __init__(self, node, servers, vetting: ModelVetting):
        from rcl_interfaces.msg import ParameterEvent

        self.node, self.servers, self.vetting = node, servers, vetting
        self.subscription = node.create_subscription(ParameterEvent, '/parameter_events',
                                                     self.on_event, qos.PARAMETER_EVENTS)

    def on_event(self, event) -> None:
        for name in self.servers:
            if server_node(name) == event.node:
                self.vetting.parameters_changed(name, [p.name for p in event.new_parameters],
                                                [p.name for p in event.changed_parameters])

    def close(self) -> None:
        self.node.destroy_subscription(self.subscription)


class ServerPool:
    """The servers of one run, their vetting and the run's model facts; the batch
    evaluator (fanout_evaluator) sends to them and hands their answers to take()."""

    def __init__(self, node, executor, service_names, call_timeout: float,
                 interrupted=lambda: False, discover: bool = False):
        self.node = node
        self.spinner = Spinner(executor, interrupted)
        self.call_timeout = float(call_timeout)
        self.discover = discover
        self.log = node.get_logger()
        self.vetting = ModelVetting(warn=self.log.warning)
        self.backoff = Backoff()
        self.servers: dict[str, Server] = {}
        self.skipped: set[str] = set()  # found by discovery, and not usable
        for name in service_names:
            self.add(node.resolve_service_name(name))
        self.listed = list(self.servers)
        self._looked = -1e9
        self._held: dict[str, dict] | None = None  # start(): values read, judged in order
        self.watch: ParameterWatch | None = None
        self.revetted: set[str] = set()  # vetted again after a refusal, not answered since
        self._twins_looked = time.monotonic()  # when the graph was last looked at for twins
        self.twins_heard: dict[str, frozenset] = {}  # server -> its ~/model publishers heard

    # ---- the servers ----

    def add(self, service: str) -> None:
        if service not in self.servers:
            self.servers[service] = Server(EvaluateClient(self.node, self.spinner, service,
                                                          self.call_timeout))

    def close(self) -> None:
        """Destroy what this pool made on its node (a served learner makes one pool per
        goal, on the same node)."""
        for server in self.servers.values():
            server.close()
        self.servers.clear()
        if self.watch is not None:
            self.watch.close()
            self.watch = None

    def look_for_servers(self, now: float) -> None:
        """Discovery mode: every EvaluatePolicy service on the graph, by type."""
        if not self.discover or now - self._looked < 0.5:
            return
        self._looked = now
        for name, types in self.node.get_service_names_and_types():
            if SERVICE_TYPE in types and name not in self.servers and name not in self.skipped:
                if server_node(name) == '/':  # no node's namespace holds it: no num_params
                    self.skipped.add(name)
                    self.log.warning(f'not using {name}: {ROOT_SERVICE}')
                    continue
                self.log.info(f'found a simulator: {name}')
                self.add(name)

    def usable(self) -> list[str]:
        return [name for name in self.servers if self.vetting.usable(name)]

    def excluded(self, name: str) -> bool:
        return self.vetting.excluded(name)

    def is_up(self) -> bool:
        """Some server is on the graph (discovery included)."""
        self.look_for_servers(time.monotonic())
        return any(s.client.is_up() for s in self.servers.values())

    def wait_until(self, condition, timeout: float) -> bool:
        """Spin the executor until condition() holds (True) or timeout passes (False)."""
        return self.spinner.wait_until(condition, timeout)

    def report(self) -> dict[str, dict]:
        """{server: {rows, dropped}} of every server that served the run or was dropped
        from it: the rows its answers gave, and why it was left out ('' if it was not)."""
        out = {name: {'rows': s.rows, 'dropped': self.vetting.verdicts.get(name, '')}
               for name, s in self.servers.items()}
        out.update({name: {'rows': 0, 'dropped': ROOT_SERVICE} for name in sorted(self.skipped)})
        return {name: facts for name, facts in out.items() if facts['rows'] or facts['dropped']}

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
            if state != VettingAttempt.PENDING:
                server.attempt = None
                self.vetted(server, state, found, now)

    def vetted(self, server: Server, state: str, found, now: float) -> None:
        """A vetting attempt ended: tried again later, or its values judged (held, while
        start() waits, so that the first listed server sets the model)."""
        name = server.name
        if state == VettingAttempt.FAILED:
            pause = self.backoff.failed(name, now)
            server.why = found
            self.log.debug(f'{name}: {found}; trying again in {pause:g} s')
            return
        self.backoff.succeeded(name)
        server.why = ''
        server.parameters.close()
        server.parameters = None
        values = ParameterClient.values(server.asked, server.asked, found)
        if self._held is not None:
            self._held[name] = values
        elif not self.vetting.judge(name, values):
            twin_models(self, name)

    def begin_vetting(self, server: Server, now: float) -> None:
        if server.parameters is None:
            server.parameters = ParameterClient(self.node, self.spinner, server_node(server.name))
        parameters = server.parameters

        def get_declared(listed):
            server.asked = list(listed.result.names)  # all: the server says which are its model
            return parameters.get_request(server.asked)

        def withdraw(future):
            # a probe's future belongs to the evaluate client, a read's to the parameter
            # client; each ignores a future it does not hold
            server.client.withdraw(future)
            parameters.withdraw(future)

        server.attempt = VettingAttempt(
            [lambda _none: server.client.probe(), parameters.list_request, get_declared],
            withdraw, now, limit=VETTING_LIMIT, node=parameters.server)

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
            if not self.vetting.judge(name, held[name]):
                twin_models(self, name)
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

    def busy(self) -> bool:
        """A vetting's reads or a parameter watch is on: both are served by the
        executor alone, so waits spin it."""
        return self.watch is not None or any(s.attempt is not None for s in self.servers.values())

    # ---- what the run reads off its reference server ----

    def num_params(self) -> int | None:
        """The length of one parameter vector, as the run's servers declare it."""
        value = (self.vetting.reference or {}).get(NUM_PARAMS)
        return value if isinstance(value, int) and not isinstance(value, bool) and value > 0 \
            else None

    def fingerprint(self) -> str | None:
        """The model fingerprint the run's servers declare (None if they do not)."""
        value = self.vetting.declared_fingerprint
        return value if isinstance(value, str) and value else None

    def model_facts(self) -> dict | None:
        """The run's model as its servers declare it ({parameter: value} of those their
        model_parameters names), or None for servers that declare none."""
        reference = self.vetting.reference or {}
        facts = {k: v for k, v in reference.items() if k != NUM_PARAMS}
        return facts or None

    # ---- answers ----

    def take(self, server: Server, response, rows: int):
        """(rewards, ball_final) of an answer that counts; None for one that does not (its
        server was taken out meanwhile, broke the contract or serves another model).
        A refusal fails the batch (every server would refuse it), unless it is the
        server's first since it last answered: then it is vetted again (LimitsChanged),
        for its limits may have changed under the run."""
        if not self.vetting.usable(server.name):
            return None
        now = time.monotonic()
        if now - self._twins_looked > TWINS_EVERY:  # a node of its name may have joined
            self._twins_looked = now
            twin_models(self, server.name)
            if not self.vetting.usable(server.name):
                return None
        if not response.success:
            if server.name not in self.revetted:
                self.revetted.add(server.name)
                self.vetting.forget(server.name)
                raise LimitsChanged(server.name, response.message)
            raise EvaluationError(f'{server.name} refused the request: {response.message}')
        self.revetted.discard(server.name)
        problem = answer_problem(response, rows)
        if problem:
            self.vetting.exclude(server.name, f'{problem}: its answer was dropped and its '
                                              'rows sent elsewhere')
            return None
        if not response.message and self.watch is None:
            self.watch = ParameterWatch(self.node, self.servers, self.vetting)
        if not self.vetting.same_model(server.name, response.message,
                                       lambda: two_models(self, server.name, response.message)):
            return None
        return unpack(response)

    @staticmethod
    def gave(server: Server, rows: int) -> None:
        """A server's answer gave the run `rows` rows."""
        server.rows += rows


def twin_models(pool: ServerPool, name: str) -> None:
    """Leave out a server whose node's name two nodes of the ROS domain have (one left
    running by hand), when their models differ: their answers would mix."""
    node = server_node(name)
    count = sum(f'{ns.rstrip("/")}/{n}' == node for n, ns in pool.node.get_node_names_and_namespaces())
    if count < 2:
        return
    # a node killed stays on the graph until its lease ends (Fast DDS: 20 s) and its
    # restart beside it says the same model: the publishers heard once are not asked again
    publishers = frozenset(bytes(info.endpoint_gid)
                           for info in pool.node.get_publishers_info_by_topic(f'{node}/model'))
    if pool.twins_heard.get(name) == publishers:
        return
    models = models_at(pool, name)
    if len(models) < 2:
        pool.twins_heard[name] = publishers
    else:
        mine = pool.vetting.declared_fingerprint
        other = next((f for f in models if f != mine), None)
        pool.vetting.exclude(name, f'{count} nodes named {node} are in this ROS domain, of '
                                   f'{len(models)} models' + two_models(pool, name, other, models))


def two_models(pool: ServerPool, name: str, fingerprint: str, models=None) -> str:
    """What to say of a server that answered with another model than the run's: most
    often, two nodes of one name in the ROS domain (one left running by hand), each
    answering; their latched ~/model messages say how their models differ."""
    models = models_at(pool, name) if models is None else models
    mine = models.get(pool.vetting.fingerprint or pool.vetting.declared_fingerprint)
    theirs = models.get(fingerprint)
    how = 'give each a namespace of its own (-r __ns:=/sim_1) or a ROS_DOMAIN_ID of its own'
    if isinstance(mine, dict) and isinstance(theirs, dict):
        differ = ', '.join(f'{k} {theirs.get(k)!r} (not {v!r})' for k, v in mine.items()
                           if theirs.get(k) != v) or 'the same constants'
        return f': two servers answer at {name}, the other\'s model of {differ}; {how}'
    return f'; if two servers answer at {name} (another node of its name in this domain), {how}'


def models_at(pool: ServerPool, name: str, seconds: float = 3.0, after_first: float = 1.0) -> dict:
    """{fingerprint: model} of the servers at `name` that say their model on their node's
    latched ~/model topic (throw_sim does), heard within `seconds`, and at most
    `after_first` s after the first: the latched messages of the nodes on the graph come
    together, and a node killed never sends one."""
    import json

    from std_msgs.msg import String

    found, first = {}, []

    def heard(msg) -> None:
        if not first:
            first.append(time.monotonic())
        try:
            facts = json.loads(msg.data)
            found[facts['fingerprint']] = facts['model']
        except (ValueError, KeyError, TypeError):
            pass
    # a history of more than one: the nodes' latched messages come at once
    subscription = pool.node.create_subscription(String, f'{server_node(name)}/model', heard,
                                                 qos.reliable(10, latched=True))
    try:
        pool.spinner.wait_until(lambda: len(found) >= 2 or bool(first) and
                                time.monotonic() - first[0] > after_first, seconds)
    finally:
        pool.node.destroy_subscription(subscription)
    return found
