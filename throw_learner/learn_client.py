"""A client of the learner's Learn action (throw_learner serve:=true): rclpy's
ActionClient, spun by an executor of its own, that first makes sure the server can
answer it (msg_utils.answers says why that is needed)."""
from __future__ import annotations

import time

from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor

from ball_throw_interfaces.action import Learn
from msg_utils import qos
from msg_utils.answers import ONCE, first_answer
from throw_learner.interface import LEARN, NAMES, PROBE_ALGORITHM


class LearnClient:
    def __init__(self, node, name: str = NAMES.resolved_service(LEARN)):
        self.node = node
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self.action = ActionClient(node, Learn, name, feedback_sub_qos_profile=qos.ACTION_FEEDBACK)

    def close(self) -> None:
        self.action.destroy()
        self.executor.remove_node(self.node)
        self.executor.shutdown()

    def spin(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=max(0.0, seconds))

    def wait(self, future, timeout: float):
        """The future's result, or None after timeout s."""
        return first_answer(lambda: future, self.spin, timeout, every=ONCE)

    def ready(self, timeout: float) -> bool:
        """Whether the server is up and has answered each of the action's three services
        (goal, result, cancel) within timeout s. A probe goal, its result and its cancel
        are each sent again until answered; none of them runs anything."""
        deadline = time.monotonic() + timeout

        def left():
            return max(0.0, deadline - time.monotonic())

        if not self.action.wait_for_server(timeout_sec=timeout):
            return False
        probe = first_answer(
            lambda: self.action.send_goal_async(Learn.Goal(algorithm=PROBE_ALGORITHM)),
            self.spin, left())
        if probe is None:
            return False
        return (first_answer(probe.get_result_async, self.spin, left()) is not None
                and first_answer(probe.cancel_goal_async, self.spin, left()) is not None)

    def send(self, goal, feedback_callback=None, timeout: float = 10.0):
        """The goal handle (sent once: a goal runs), or None if no answer came."""
        return self.wait(self.action.send_goal_async(goal, feedback_callback=feedback_callback),
                         timeout)

    def result(self, handle, timeout: float):
        """The GetResult answer (status, result), or None after timeout s."""
        return self.wait(handle.get_result_async(), timeout)

    def cancel(self, handle, timeout: float = 10.0):
        return self.wait(handle.cancel_goal_async(), timeout)

