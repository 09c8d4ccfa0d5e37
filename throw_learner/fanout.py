"""Fanning one batch of parameter vectors out over several servers, with no transport
in it: which server does which chunk, when a chunk is sent again, and the answers
put back in order.

A batch is split into chunks of consecutive rows, in order. A free server takes the
first chunk nobody has been sent; once every chunk has been sent, a free server takes
a chunk that has been out longer than its deadline on another server (a hedged
request, as in Dean and Barroso's "The Tail at Scale"): a dead server's request is
never answered, and DDS reports it gone only when its lease runs out. The first
answer for a chunk wins; a late or duplicate one is ignored. Since each row's return
does not depend on the batch it came in, the result is the same whichever servers
answered, in whatever order.
"""
from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field

import numpy as np

from throw_protocols import Evaluated


# A server whose time per row (the median of its last answers) is within this factor
# of the fleet's typical one counts as alike: the variation of a shared 2-core machine
# stays inside it, a server half as fast does not.
ALIKE = 2.0


def chunk_rows(rows: int, servers: int, alike: bool = False) -> int:
    """Rows per chunk: the whole batch for one server; one chunk per server when they
    are alike (the batch costs one round trip); else about two chunks per server, so
    that a fast server takes more of them than a slow one."""
    return rows if servers <= 1 else max(1, math.ceil(rows / chunks_for(servers, alike)))


def chunks_for(servers: int, alike: bool) -> int:
    return servers if alike else 2 * servers


def alike(seconds_per_row: list[float | None]) -> bool:
    """Whether servers with these times per row (None: not known yet) are alike: none
    slower than ALIKE times the typical (lower median) one. One not known yet is taken
    to be: a straggler's chunk is sent again at its deadline."""
    known = [s for s in seconds_per_row if s is not None]
    return not known or max(known) <= ALIKE * max(statistics.median_low(known), 1e-9)


@dataclass
class Chunk:
    start: int
    stop: int
    sent: dict = field(default_factory=dict)  # server -> time sent
    answer: tuple | None = None

    @property
    def rows(self) -> int:
        return self.stop - self.start


class FanOut:
    """One batch of `rows` vectors in chunks of at most `size` rows (and at least
    `count` chunks); the caller sends and reports.

    Its work per call does not grow with the number of chunks: the next unsent chunk
    is kept, and chunks are searched for an overdue one only once one can be."""

    def __init__(self, rows: int, size: int, seconds_per_row: list[float] | None = None,
                 first_deadline: float = 30.0, count: int = 0):
        # as few chunks as `size` and `count` allow, their sizes differing by one at
        # most, so that no server waits on a short last chunk and times per row
        # compare; the longer ones first, since they go out first and end the batch
        count = min(rows, max(count, math.ceil(rows / size) if rows else 0))
        longer = rows % count if count else 0
        bounds = ([i * (rows // count) + min(i, longer) for i in range(count + 1)] if count
                  else [0])
        self.chunks = [Chunk(a, b) for a, b in zip(bounds, bounds[1:])]
        # Observed seconds per row, shared across batches by the caller, so that the
        # deadline is learned from the answers so far.
        self.seconds_per_row = seconds_per_row if seconds_per_row is not None else []
        self.first_deadline = first_deadline
        self._median = statistics.median(self.seconds_per_row) if self.seconds_per_row else None
        self._answered = 0
        self._unsent = 0  # no chunk before this one is unsent
        self._hedge_after = -math.inf  # no chunk is overdue before this time

    def done(self) -> bool:
        return self._answered == len(self.chunks)

    def deadline(self, chunk: Chunk) -> float:
        """How long a chunk may be out before it is sent again: four times the median
        observed time for its rows, and at least 50 ms; first_deadline before any."""
        if self._median is None:
            return self.first_deadline
        return max(0.05, 4.0 * self._median * chunk.rows)

    def next_for(self, server, now: float, most: int | None = None) -> int | None:
        """The index of the chunk `server` should evaluate next, or None; `most`: the
        largest chunk it takes."""
        chunks = self.chunks
        while self._unsent < len(chunks) and (chunks[self._unsent].sent or
                                               chunks[self._unsent].answer is not None):
            self._unsent += 1
        for i in range(self._unsent, len(chunks)):
            c = chunks[i]
            if c.answer is None and not c.sent and (most is None or c.rows <= most):
                return i
        if now < self._hedge_after:
            return None
        overdue, soonest = [], math.inf
        for i, c in enumerate(chunks):
            if c.answer is not None or not c.sent:
                continue
            due = max(c.sent.values()) + self.deadline(c)
            if now <= due:
                soonest = min(soonest, due)
            elif server not in c.sent and (most is None or c.rows <= most):
                overdue.append((min(c.sent.values()), i))
            else:
                soonest = -math.inf  # overdue, for another server
        # none overdue at all: look again when the first one can be
        self._hedge_after = soonest if not overdue else -math.inf
        return min(overdue)[1] if overdue else None

    def sent(self, index: int, server, now: float) -> None:
        self.chunks[index].sent[server] = now

    def answered(self, index: int, server, now: float, rewards, ball, status=None,
                 why=None) -> bool:
        """Record an answer (and each row's status); False (ignored) when another
        server's came first."""
        chunk = self.chunks[index]
        started = chunk.sent.get(server)
        if started is not None:
            self.seconds_per_row.append((now - started) / chunk.rows)
            del self.seconds_per_row[:-50]  # the deadline looks at the last 50 only
            self._median = statistics.median(self.seconds_per_row)
            self._hedge_after = -math.inf  # the deadlines moved
        if chunk.answer is not None:
            return False
        rewards, ball = np.asarray(rewards, dtype=float), np.asarray(ball, dtype=float)
        if rewards.shape != (chunk.rows,) or ball.shape != (chunk.rows, 2):
            raise ValueError(f'an answer for rows {chunk.start}..{chunk.stop - 1} has '
                             f'{rewards.size} rewards')
        chunk.answer = Evaluated(rewards, ball, status, why)
        self._answered += 1
        return True

    def forget(self, server) -> list[int]:
        """A server is gone: its chunks are no longer counted as sent to it."""
        lost = []
        for i, c in enumerate(self.chunks):
            if c.sent.pop(server, None) is not None and c.answer is None:
                lost.append(i)
                self._unsent = min(self._unsent, i)
        return lost

    def result(self) -> Evaluated:
        return Evaluated.joined(c.answer for c in self.chunks)
