"""The learner's evaluate() over the servers of a pool (server_pool.py): the fan-out
scheduler (fanout.py) deciding which server computes which rows.

Each server has at most one request out, across batches. A request not answered
within call_timeout is given up (a killed server never answers) and the server is
vetted again before its next one; its chunk goes to whoever is free. An answer that
breaks the contract takes its server out of the run and its rows go elsewhere; a
refusal (success=false) fails the batch at once, since every server would refuse it.
The batch fails when no usable server is left, or none has answered for call_timeout
+ reconnect_timeout.
"""
from __future__ import annotations

import time

import numpy as np

from throw_contract.client import EvaluationError
from throw_learner.fanout import FanOut, alike, chunk_rows, chunks_for
from throw_learner.server_pool import LimitsChanged, Request, Server, ServerPool


class FanOutEvaluator:
    """evaluate(thetas) -> (rewards, ball_final) over every usable server of `pool`; the
    same answers whatever the number of servers, whichever answered."""

    def __init__(self, pool: ServerPool, reconnect_timeout: float = 10.0):
        self.pool = pool
        self.call_timeout = pool.call_timeout
        self.reconnect_timeout = float(reconnect_timeout)
        self.seconds_per_row = []  # learned across batches, for the hedging deadline
        self._batches = 0

    @classmethod
    def over(cls, node, executor, service_names, call_timeout: float,
             reconnect_timeout: float = 10.0, interrupted=lambda: False,
             discover: bool = False) -> FanOutEvaluator:
        """An evaluator over a pool of its own: `service_names` (and, with discover,
        every EvaluatePolicy service found), clients on `node`, spun by `executor`."""
        return cls(ServerPool(node, executor, service_names, call_timeout, interrupted,
                              discover), reconnect_timeout)

    def close(self) -> None:
        self.pool.close()

    def evaluate(self, thetas, publish: bool = False, seeds=None, targets=None):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if publish:
            return self.publish(thetas, seeds, targets)
        return self.submit(thetas, seeds, targets).result()

    def submit(self, thetas, seeds=None, targets=None) -> AloneBatch | ScheduledBatch:
        """A batch sent out (with its rows' seeds and targets, if any): its result()
        waits for it (algorithms.run overlaps the writing of a checkpoint with that wait)."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        rows = {'seeds': seeds, 'contexts': None if targets is None else
                np.asarray(targets, dtype=float).reshape(len(thetas), -1)}
        return self.batch(thetas, rows)

    def batch(self, thetas: np.ndarray, rows: dict) -> AloneBatch | ScheduledBatch:
        alone = self.alone(len(thetas))
        if alone is not None:
            return AloneBatch(self, alone, thetas, rows)
        return ScheduledBatch(self, thetas, rows)

    def cut_anew(self, changed: LimitsChanged, thetas: np.ndarray, rows: dict):
        """The answers of a batch a server refused, sent again once that server is vetted
        anew (within call_timeout), in chunks of what the servers declare then."""
        pool, deadline = self.pool, time.monotonic() + self.call_timeout
        while not (pool.vetting.usable(changed.server) or pool.vetting.excluded(changed.server)) \
                and time.monotonic() < deadline:
            pool.spinner.poll()
            pool.vet(time.monotonic())
            self.wait(0.05)
        return self.batch(thetas, rows).result()

    def alone(self, rows: int) -> Server | None:
        """The server of a run that has no other (listed or to be found), when it is
        usable, free and takes the whole batch: its batches skip the scheduler, whose
        bookkeeping costs a call about a fifth more."""
        pool = self.pool
        if pool.discover or len(pool.servers) != 1:
            return None
        server = next(iter(pool.servers.values()))
        most = pool.vetting.max_batch(server.name)
        usable = server.out is None and pool.vetting.usable(server.name)
        return server if usable and (most is None or rows <= most) else None

    def chunking(self, rows: int, usable: list[str]) -> tuple[int, int]:
        """(most rows a chunk, fewest chunks) of a batch: one chunk per server when their
        speeds so far are alike (a batch then costs one round trip), two per server when
        they are not, so that a fast one takes more; never more rows than the smallest
        max_batch."""
        most = min((self.pool.vetting.max_batch(n) or rows for n in usable), default=rows)
        same = alike([self.pool.servers[n].seconds_per_row() for n in usable])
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
                self.pool.vetting.forget(server.name)  # vet it again: it may have restarted
            return False
        server.out = None
        if out.batch != batch:
            return False  # an answer to an earlier batch, which others completed
        rows = fan.chunks[out.chunk].rows
        answer = self.pool.take(server, out.future.result(), rows)
        if answer is None:
            fan.forget(server.name)
            return False
        server.times.append((now - out.sent) / rows)
        if not fan.answered(out.chunk, server.name, now, *answer, answer.status, answer.why):
            return False
        self.pool.gave(server, rows)
        return True

    def wait(self, seconds: float, servers=None) -> list[Server] | None:
        """Wait up to `seconds` for an answer of `servers` (default: those with a request
        out): the servers whose answers came, taken into their futures; None when any
        may have (the executor was spun). A vetting's reads and a parameter watch are
        served by the executor alone, so while either is on, it is spun."""
        pool = self.pool
        if servers is None:
            servers = [s for s in pool.servers.values() if s.out is not None]
        by_client = {s.client.client: s for s in servers}
        if pool.busy():
            pool.spinner.spin(seconds)
            ready = None
        else:
            ready = pool.spinner.wait_for(list(by_client), seconds)
        if ready is None:
            # the executor went round: it took answers into futures, or left some for us
            for server in servers:
                server.client.take_waiting()
            return None
        for client in ready:
            by_client[client].client.take_waiting()
        return [by_client[client] for client in ready]

    def publish(self, thetas, seeds=None, targets=None):
        """Stream a throw: on one server, the first usable one."""
        usable = self.pool.usable() or list(self.pool.servers)
        if not usable:
            raise EvaluationError('no simulator to stream the throw')
        return self.pool.servers[usable[0]].client.evaluate(thetas, publish=True, seeds=seeds,
                                                             contexts=targets)

    def nobody_answered(self) -> EvaluationError:
        return EvaluationError(
            f'no simulator answered for {self.call_timeout + self.reconnect_timeout:g} s '
            f'(call_timeout + reconnect_timeout); tried {", ".join(self.pool.servers)}')


class AloneBatch:
    """A batch in one request to a run's only server, waited for as a single client
    waits; when it is not answered within call_timeout or its answer does not count,
    the scheduler takes the batch over, with the same rules."""

    def __init__(self, evaluator: FanOutEvaluator, server: Server, thetas: np.ndarray,
                 rows: dict):
        self.evaluator, self.server, self.thetas, self.rows = evaluator, server, thetas, rows
        self.future = server.client.send(thetas, **rows)
        self.sent = time.monotonic()

    def result(self):
        ev, server = self.evaluator, self.server
        try:
            while not self.future.done():
                ev.pool.spinner.poll()
                left = self.sent + ev.call_timeout - time.monotonic()
                if left <= 0:
                    server.client.withdraw(self.future)
                    ev.pool.vetting.forget(server.name)  # vet it again: it may have restarted
                    return ScheduledBatch(ev, self.thetas, self.rows).result()
                ev.wait(min(left, 0.5), [server])
        except BaseException:
            server.client.withdraw(self.future)
            raise
        try:
            answer = ev.pool.take(server, self.future.result(), len(self.thetas))
        except LimitsChanged as changed:
            return ev.cut_anew(changed, self.thetas, self.rows)
        if answer is None:
            return ScheduledBatch(ev, self.thetas, self.rows).result()
        ev.pool.gave(server, len(self.thetas))
        return answer


class ScheduledBatch:
    """A batch in chunks over every usable server (fanout.FanOut decides who does
    what); the first chunks are sent when it is made."""

    def __init__(self, evaluator: FanOutEvaluator, thetas: np.ndarray, rows: dict):
        ev = evaluator
        # rows: what each row carries besides its vector ({'seeds': ..., 'contexts': ...},
        # None where not given), cut with it into chunks
        self.evaluator, self.thetas, self.rows = ev, thetas, rows
        size, count = ev.chunking(len(thetas), ev.pool.usable())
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
        servers = list(ev.pool.servers.items())
        turn = self.batch % len(servers) if servers else 0
        for name, server in servers[turn:] + servers[:turn]:
            if server.out is None and ev.pool.vetting.usable(name):
                index = fan.next_for(name, now, ev.pool.vetting.max_batch(name))
                if index is not None:
                    chunk = fan.chunks[index]
                    rows = slice(chunk.start, chunk.stop)
                    server.out = Request(server.client.send(self.thetas[rows], **{
                        k: None if v is None else v[rows] for k, v in self.rows.items()}),
                        self.batch, index, now)
                    fan.sent(index, name, now)

    def result(self):
        ev, fan = self.evaluator, self.fan
        arrived = None  # the servers whose answers came (None: look at every one)
        while True:
            ev.pool.spinner.poll()
            now = time.monotonic()
            try:
                for server in ev.pool.servers.values() if arrived is None else arrived:
                    if server.out is not None and ev.receive(server, fan, self.batch, now):
                        self.last_answer = now
            except LimitsChanged as changed:
                return ev.cut_anew(changed, self.thetas, self.rows)
            if fan.done():
                return fan.result()
            if now - self.last_answer > ev.call_timeout + ev.reconnect_timeout:
                raise ev.nobody_answered()
            if ev.pool.servers and all(ev.pool.vetting.excluded(n) for n in ev.pool.servers) \
                    and not ev.pool.discover:
                raise EvaluationError('no usable simulator is left: ' + '; '.join(
                    f'{n}: {why}' for n, why in ev.pool.vetting.verdicts.items()))
            ev.pool.vet(now)
            self.send(time.monotonic())  # a vetting may have waited: a request's clock starts now
            arrived = ev.wait(0.05)
