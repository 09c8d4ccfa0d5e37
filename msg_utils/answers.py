"""Requests sent again until one of them is answered.

The first requests to a server just discovered can go unanswered for good: Fast DDS
drops a response when the server has not yet matched the client's response reader
within the writer's max_blocking_time (100 ms, rmw_fastrtps's rmw_response.cpp), and a
loaded machine exceeds that. Once one answer has come back, the reader is matched for
good. So a client sends something that is safe to answer twice (a probe, a read) again
until an answer comes, and only then sends what must be sent once.
"""
from __future__ import annotations

import math
import time
from typing import Callable

# every= for a request that must be sent only once.
ONCE = math.inf


def first_answer(send: Callable, spin_once: Callable[[float], None], timeout: float,
                 every: float = 0.5, withdraw: Callable | None = None,
                 poll: Callable[[], None] | None = None):
    """The result of the first future that send() returned to complete, sending again
    every `every` s (ONCE: never); None after `timeout` s. spin_once(seconds) serves
    the futures; withdraw(future) is called on the ones left unanswered; poll() is called
    between spins and may raise to give up."""
    start = time.monotonic()
    deadline, resend = start + timeout, start + every
    futures = [send()]
    try:
        while True:
            for future in futures:
                if future.done():
                    return future.result()
            if poll is not None:
                poll()
            now = time.monotonic()
            if now >= deadline:
                return None
            if now >= resend:
                futures.append(send())
                resend = now + every
            spin_once(min(deadline, resend, now + 0.5) - now)
    finally:
        if withdraw is not None:
            for future in futures:
                if not future.done():
                    withdraw(future)

