"""Waiting on an executor spun once at a time by the thread that waits.

Spinning the caller's executor once at a time until a future completes costs a
fraction of what rclpy.spin_until_future_complete costs a call (make bench measures the
two side by side). Answers on the hot path are waited for on a wait set of their
clients alone (msg_utils.off_executor says why), with the executor spun in between so
that the node's other callbacks still run.
"""
from __future__ import annotations

import math
import time

from msg_utils.answers import first_answer
from msg_utils.off_executor import ClientWait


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
