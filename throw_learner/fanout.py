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


def chunk_rows(rows: int, servers: int) -> int:
    """Rows per chunk: the whole batch for one server; else about two chunks per server,
    so that a fast server takes more of them than a slow one."""
    return rows if servers <= 1 else max(1, math.ceil(rows / (2 * servers)))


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
    """One batch of `rows` vectors in chunks of `size`; the caller sends and reports."""

    def __init__(self, rows: int, size: int, seconds_per_row: list[float] | None = None,
                 first_deadline: float = 30.0):
        self.chunks = [Chunk(i, min(i + size, rows)) for i in range(0, rows, size)]
        # Observed seconds per row, shared across batches by the caller, so that the
        # deadline is learned from the answers so far.
        self.seconds_per_row = seconds_per_row if seconds_per_row is not None else []
        self.first_deadline = first_deadline

    def done(self) -> bool:
        return all(c.answer is not None for c in self.chunks)

    def deadline(self, chunk: Chunk) -> float:
        """How long a chunk may be out before it is sent again: four times the median
        observed time for its rows, and at least 50 ms; first_deadline before any."""
        if not self.seconds_per_row:
            return self.first_deadline
        return max(0.05, 4.0 * statistics.median(self.seconds_per_row) * chunk.rows)

    def next_for(self, server, now: float, most: int | None = None) -> int | None:
        """The index of the chunk `server` should evaluate next, or None; `most`: the
        largest chunk it takes."""
        for i, c in enumerate(self.chunks):
            if c.answer is None and not c.sent and (most is None or c.rows <= most):
                return i
        overdue = [(min(c.sent.values()), i) for i, c in enumerate(self.chunks)
                   if c.answer is None and server not in c.sent and c.sent
                   and (most is None or c.rows <= most)
                   and now - max(c.sent.values()) > self.deadline(c)]
        return min(overdue)[1] if overdue else None

    def sent(self, index: int, server, now: float) -> None:
        self.chunks[index].sent[server] = now

    def answered(self, index: int, server, now: float, rewards, ball) -> bool:
        """Record an answer; False (ignored) when another server's came first."""
        chunk = self.chunks[index]
        started = chunk.sent.get(server)
        if started is not None:
            self.seconds_per_row.append((now - started) / chunk.rows)
            del self.seconds_per_row[:-50]  # the deadline looks at the last 50 only
        if chunk.answer is not None:
            return False
        rewards, ball = np.asarray(rewards, dtype=float), np.asarray(ball, dtype=float)
        if rewards.shape != (chunk.rows,) or ball.shape != (chunk.rows, 2):
            raise ValueError(f'an answer for rows {chunk.start}..{chunk.stop - 1} has '
                             f'{rewards.size} rewards')
        chunk.answer = (rewards, ball)
        return True

    def forget(self, server) -> list[int]:
        """A server is gone: its chunks are no longer counted as sent to it."""
        lost = []
        for i, c in enumerate(self.chunks):
            if c.sent.pop(server, None) is not None and c.answer is None:
                lost.append(i)
        return lost

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.concatenate([c.answer[0] for c in self.chunks]),
                np.concatenate([c.answer[1] for c in self.chunks]))
