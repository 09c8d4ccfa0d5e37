"""Services and clients waited on outside rclpy's executor, for the hot path of a run.

Every wake of rclpy's Python executor (Jazzy) rebuilds its wait set from all of a
node's entities, creates an rcl timer for a timed spin_once, and resumes every
coroutine callback still waiting; measured here, one round costs ~0.6 ms of CPU. A
paced simulator answering through a coroutine took three such rounds a request;
a learner waiting on 32 clients one. On 2 cores that CPU is what the fleet's
iterations wait for, so an evaluate service is served, and a learner's answers
waited for, on a wait set of just those handles (rcl's own wait, through the same
_rclpy.WaitSet the executor and rclpy.wait_for_message use). The node keeps the
entities (graph, names, remapping, introspection and destruction as ever); the
executor only leaves them alone.
"""
from __future__ import annotations

import heapq
import itertools
import threading
import time
from contextlib import ExitStack

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


class NotOnExecutor(CallbackGroup):
    """A callback group that no executor runs: its entities are waited on elsewhere."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def _nanoseconds(timeout: float | None) -> int:
    return -1 if timeout is None else max(0, int(timeout * 1e9))


class ThreadedService:
    """A node's service whose requests one thread of its own takes, in order, and hands
    to on_request(request, reply); reply(response) sends the answer, at once or later
    from any thread, and any thread may have the service's thread call something at a
    given time (later()). The executor spinning the node never sees the service.

    on_request must not block: the thread takes no other request meanwhile. A
    request it raises on is answered by on_error(request, exc) (a response, or None
    for no answer), and the thread goes on."""

    def __init__(self, node, srv_type, name: str, on_request, qos_profile, on_error=None):
        self.service = node.create_service(srv_type, name, lambda _req, res: res,
                                           qos_profile=qos_profile,
                                           callback_group=NotOnExecutor())
        self._context = node.context
        self._on_request = on_request
        self._on_error = on_error or (lambda _request, _exc: None)
        self._wake = GuardCondition(None, None, context=node.context)
        self._stopping = False
        self._order = itertools.count()
        self._lock = threading.Lock()
        self._due = []  # heap of (monotonic time, order, call)
        self._thread = threading.Thread(target=self._serve, name=f'service {name}', daemon=True)
        self._thread.start()

    def reply_for(self, header):
        def reply(response) -> None:
            try:
                self.service.send_response(response, header)
            except _rclpy.InvalidHandle:
                pass  # destroyed meanwhile: the node is going away
        return reply

    def later(self, when: float, call) -> None:
        """Have the service thread call call() at time.monotonic() `when`: no thread of
        its own waits to answer (each would cost a wake-up)."""
        with self._lock:
            heapq.heappush(self._due, (when, next(self._order), call))
        if threading.current_thread() is not self._thread:
            self._wake.trigger()

    def _call_due(self) -> float | None:
        """Make the calls that are due; the seconds until the next one (None: none)."""
        while not self._stopping:
            with self._lock:
                if not self._due:
                    return None
                left = self._due[0][0] - time.monotonic()
                if left > 0:
                    return left
                call = heapq.heappop(self._due)[2]
            call()
        return None

    def _serve(self) -> None:
        service, request_type = self.service, self.service.srv_type.Request
        with self._context.handle:
            wait_set = _rclpy.WaitSet(0, 1, 0, 0, 1, 0, self._context.handle)
        try:
            while not self._stopping:
                left = self._call_due()
                with service.handle, self._wake.handle:
                    wait_set.clear_entities()
                    wait_set.add_service(service.handle)
                    wait_set.add_guard_condition(self._wake.handle)
                    wait_set.wait(_nanoseconds(left))
                while not self._stopping:
                    with service.handle:
                        request, header = service.handle.service_take_request(request_type)
                    if header is None:
                        break
                    reply = self.reply_for(header)
                    try:
                        self._on_request(request, reply)
                    except Exception as exc:  # noqa: BLE001 - the service outlives a request
                        response = self._on_error(request, exc)
                        if response is not None:
                            reply(response)
        except _rclpy.InvalidHandle:
            pass  # the node was destroyed under us
        finally:
            wait_set.destroy_when_not_in_use()

    def close(self) -> None:
        """Stop taking requests (before the node is destroyed)."""
        self._stopping = True
        self._wake.trigger()
        self._thread.join(timeout=5.0)
        self._wake.destroy()


class ClientWait:
    """Waits, outside the executor, until one of some clients has an answer to take."""

    def __init__(self, context):
        self._context = context
        self._wait_set = None
        self._size = 0

    def wait(self, clients, timeout: float | None) -> list:
        """Block until an answer reaches one of `clients` or timeout s pass: those of
        `clients` with an answer to take."""
        if not clients:
            return []
        if len(clients) > self._size:  # room for fewer is fine: the rest stays empty
            self.close()
            with self._context.handle:
                self._wait_set = _rclpy.WaitSet(0, 0, 0, len(clients), 0, 0,
                                                self._context.handle)
            self._size = len(clients)
        wait_set = self._wait_set
        with ExitStack() as held:  # a handle is not destroyed while it is waited on
            handles = [client.handle for client in clients]
            for handle in handles:
                held.enter_context(handle)
            wait_set.clear_entities()
            for handle in handles:
                wait_set.add_client(handle)
            wait_set.wait(_nanoseconds(timeout))
            ready = set(wait_set.get_ready_entities('client'))
        return [client for client, handle in zip(clients, handles) if handle.pointer in ready]

    def close(self) -> None:
        if self._wait_set is not None:
            self._wait_set.destroy_when_not_in_use()
            self._wait_set = None
            self._size = 0
