"""The learner's serving front end: the Learn action on ~/learn, one goal at a time,
until SIGINT/SIGTERM.

The execute callback blocks its thread for the whole run, so the action's other
callbacks (cancel, a second goal, result requests) need threads of their own: a
multi-threaded executor and a reentrant group (ros2/examples#271). The run's
evaluate calls go through a node of their own on a single-threaded executor, which
the run's thread spins itself, as in the one-shot mode (rclpy's multi-threaded
executor costs each call about three times as much); nothing calls
spin_until_future_complete (ros2/ros2#1609).

Every goal is accepted at the protocol level, since a protocol-level rejection
carries no reason; a goal the server cannot run ends at once, ABORTED, with
status `rejected` and the reason in its result.
"""
from __future__ import annotations

import math
import threading
import time

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

from ball_throw_interfaces.action import Learn
from msg_utils import qos
from msg_utils.arrays import to_float64_array
from msg_utils.node_main import EXIT_OK
from throw_learner import interface
from throw_learner.checkpoint import CheckpointError
from msg_utils.params import defaults
from throw_learner.interface import (FLAT_PARAMS, GOAL_PARAMS, LEARNER_PARAMS, PLUGIN_PARAMS,
                                     goal_value, with_flat_names, with_params)
from throw_learner.run import PROBED, Outcome, Wiring, job_from, run_job


class LearnServer:
    """The Learn action on `node`, each goal run over the simulators of `wiring`."""

    def __init__(self, node, wiring: Wiring):
        self.node, self.wiring = node, wiring
        self.busy = ''  # the goal being run, if any
        self.lock = threading.Lock()
        self.flag = None
        self.executor = MultiThreadedExecutor(num_threads=4, context=node.context)
        self.executor.add_node(node)
        self.rollout_node = Node(interface.ROLLOUT_CLIENT, namespace=node.get_namespace(),
                                 context=node.context, use_global_arguments=False,
                                 start_parameter_services=False)
        self.rollout_executor = SingleThreadedExecutor(context=node.context)
        self.rollout_executor.add_node(self.rollout_node)
        self.action = ActionServer(
            node, Learn, interface.LEARN, self.execute, callback_group=ReentrantCallbackGroup(),
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            feedback_pub_qos_profile=qos.ACTION_FEEDBACK)

    def work(self, flag) -> int:
        """Serve goals until flag is raised; a running goal then ends (interrupted) and
        its result goes out before the server exits 0."""
        self.node.get_logger().info(f'serving {self.node.resolve_topic_name(interface.LEARN)} '
                                    f'({interface.LEARN_TYPE}); one goal at a time')
        self.flag = flag
        while not flag.raised():
            self.executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + 10.0
        while self.busy and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        self.executor.shutdown(timeout_sec=2.0)
        self.rollout_node.destroy_node()
        return EXIT_OK

    def execute(self, goal_handle):
        goal = bytes(goal_handle.goal_id.uuid).hex()[:8]
        log = self.node.get_logger()
        try:
            outcome = self.run_goal(goal, goal_handle)
        except Exception as exc:  # noqa: BLE001 - a bug in one goal must not end the server
            log.error(f'goal {goal} failed: {exc!r}')
            outcome = Outcome('failed', f'the server failed: {exc!r}')
        if outcome.status == 'interrupted' and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif outcome.status in ('failed', 'rejected', 'interrupted'):
            # rclpy allows canceled() only after an accepted cancel request; a stop the
            # server decided (a signal, a failure, a refusal) is an abort.
            goal_handle.abort()
        else:
            goal_handle.succeed()
        said = f'goal {goal}: {outcome.status}' + (f': {outcome.message}' if outcome.message else '')
        if outcome.message == PROBED:
            log.debug(said)
        elif outcome.status in ('failed', 'rejected'):
            log.error(said)
        else:
            log.info(said)
        return self.result_of(outcome)

    def run_goal(self, goal: str, goal_handle) -> Outcome:
        request = goal_handle.request
        if request.algorithm == interface.PROBE_ALGORITHM:
            return Outcome('rejected', PROBED)
        with self.lock:
            if self.busy:
                return Outcome('rejected', f'goal {self.busy} is running, and this server runs '
                               'one goal at a time: send this one again when it has ended')
            values = {**defaults(LEARNER_PARAMS), **defaults(PLUGIN_PARAMS),
                      **{spec.name: goal_value(request, spec) for spec in GOAL_PARAMS}}
            problems = [p for p in (spec.check(values[spec.name]) for spec in GOAL_PARAMS) if p]
            if problems:
                return Outcome('rejected', '; '.join(problems))
            # a flat hyperparameter field set (not at its default) is the learner's own
            values, notices = with_flat_names(values, [
                spec.name for spec in FLAT_PARAMS if values[spec.name] != spec.default])
            for notice in notices:
                self.node.get_logger().warning(f'goal {goal}: {notice}')
            try:
                values = with_params(values, request.params)
                job = job_from(values, self.wiring.settings['output_dir'])
            except (ValueError, CheckpointError) as exc:
                return Outcome('rejected', str(exc))
            self.busy = goal
        try:
            def stop():
                return self.flag.raised() or goal_handle.is_cancel_requested

            def stopped_by():
                return 'cancelled by the client' if goal_handle.is_cancel_requested else \
                    'the server was stopped'

            return run_job(job, self.wiring, self.rollout_node, self.rollout_executor, stop,
                           stopped_by, feedback=lambda msg: goal_handle.publish_feedback(
                               Learn.Feedback(progress=msg)))
        finally:
            with self.lock:
                self.busy = ''

    @staticmethod
    def result_of(outcome: Outcome) -> Learn.Result:
        result = Learn.Result(status=outcome.status, message=outcome.message,
                              final_policy_return=math.nan, final_mean_return=math.nan,
                              run_dir=str(outcome.run_dir or ''))
        if outcome.algo is not None:
            algo, record = outcome.algo, outcome.record
            result.mean = to_float64_array(algo.final_policy)
            result.std = to_float64_array(algo.std)
            result.iterations = len(algo.history)
            result.evaluations = algo.evaluations
            result.final_policy_return = float(record['final_policy_return']
                                               if record['final_policy_return'] is not None
                                               else math.nan)
            if algo.history:
                result.final_mean_return = float(algo.history[-1].mean_return)
        return result
