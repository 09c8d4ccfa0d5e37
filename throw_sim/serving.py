"""How the simulator computes the evaluate requests of many clients at once, with no
ROS in it.

Requests are checked and queued by the service's thread, which goes straight back to
taking requests: a probe or a refusal is answered at once whatever is being computed.
One worker thread computes the queued requests a slice of rows at a time (the
engine's `chunk`), taking turns between them, so a request of ten thousand MuJoCo
rollouts delays another client's batch by one slice, not by its whole length. A
request's rows are computed by the engine it was queued with, so its answer is that
model's even when a parameter changes meanwhile; since a row's answer does not
depend on its batch, the slices give the answers an idle simulator gives. A request
that cannot be computed (the machine's memory, say) fails alone, with the reason,
and the worker goes on.
"""
from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from throw_protocols import Engine, Evaluated


@dataclass(frozen=True)
class Answering:
    """How a request's answer goes back, and when: reply(response); after its throws'
    streaming from `start` (publish), or at time.monotonic() `end` (a paced robot)."""

    reply: Callable
    step_s: float = 0.0  # wall time of one model step (0: as fast as computed)
    start: float = 0.0
    end: float = 0.0


@dataclass
class Job:
    """One evaluate request to compute: its rows, the engine that computes them, how
    its answer goes back, and what to call with the finished job (from the worker
    thread)."""

    engine: Engine
    thetas: np.ndarray
    finish: Callable[['Job'], None]
    publish: bool = False
    seeds: np.ndarray | None = None  # each row's, if the request carried them
    targets: np.ndarray | None = None  # each row's own target, if the request named them
    answering: Answering | None = None
    parts: list = field(default_factory=list)
    done: int = 0  # rows computed so far
    error: str = ''  # why it could not be computed

    def result(self) -> Evaluated:
        return Evaluated.joined(self.parts)


class Evaluations:
    """The worker that computes jobs, a slice each in turn; warn(text) hears of every job
    that failed."""

    def __init__(self, warn: Callable[[str], None] = lambda text: None):
        self.warn = warn
        self._jobs: deque[Job] = deque()
        self._ready = threading.Condition()
        self._stopping = False
        self._thread = threading.Thread(target=self._work, name='evaluations', daemon=True)
        self._thread.start()

    def submit(self, job: Job) -> None:
        with self._ready:
            self._jobs.append(job)
            self._ready.notify()

    def queued(self) -> int:
        with self._ready:
            return len(self._jobs)

    def close(self) -> None:
        """Stop after the slice being computed; jobs left are not finished."""
        with self._ready:
            self._stopping = True
            self._ready.notify()
        self._thread.join(timeout=10.0)

    def _next(self) -> Job | None:
        with self._ready:
            while not self._jobs and not self._stopping:
                self._ready.wait()
            return None if self._stopping else self._jobs.popleft()

    def _work(self) -> None:
        while True:
            job = self._next()
            if job is None:
                return
            if self.step(job):
                job.finish(job)
            else:
                with self._ready:  # its turn is over: to the back of the queue
                    self._jobs.append(job)

    def step(self, job: Job) -> bool:
        """Compute the job's next slice; True once it is finished (computed or failed)."""
        stop = job.done + job.engine.chunk
        seeds = None if job.seeds is None else job.seeds[job.done:stop]
        targets = None if job.targets is None else job.targets[job.done:stop]
        try:
            got = job.engine.evaluate(job.thetas[job.done:stop], seeds, targets)
        except Exception as exc:  # noqa: BLE001 - one request's failure is its own
            job.error = f'{type(exc).__name__}: {exc}'
            self.warn(f'could not compute a request of {len(job.thetas)} vectors: {job.error}')
            return True
        job.parts.append(got)
        job.done = min(stop, len(job.thetas))
        return job.done >= len(job.thetas)


class StreamQuota:
    """How many published requests may wait or stream at once: beyond `most`, a
    request is refused (a queue without a bound held every other client up)."""

    def __init__(self, most: int):
        self.most = most
        self._count = 0
        self._lock = threading.Lock()

    def take(self) -> bool:
        with self._lock:
            if self._count >= self.most:
                return False
            self._count += 1
            return True

    def give_back(self) -> None:
        with self._lock:
            self._count -= 1

    @property
    def count(self) -> int:
        return self._count
