"""The learner node: runs an ask/tell algorithm against the simulator's service.

It publishes one LearningProgress per iteration on ~/progress, logs a line per
iteration, and writes the run folder (result.json and two figures) at the end,
also when it is interrupted or the run diverges.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from ball_throw_interfaces.msg import LearningProgress
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from msg_utils.batch import to_float64_array
from msg_utils.node_main import EXIT_FAILED, EXIT_OK, run_node
from msg_utils.params import ParameterError, declare_all
from throw_learner import interface as names
from throw_learner.algorithms import run
from throw_learner.interface import PARAMS, algorithm_from, services_of
from throw_learner.results import default_run_name, new_run_dir, result_record, write_run
from throw_learner.ros_evaluator import EvaluationError, FanOutEvaluator, Interrupted
from throw_sim.model import NUM_PARAMS


class RecorderGone(EvaluationError):
    """The recorder this run was started with stopped subscribing to ~/progress."""


class ThrowLearnerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(names.NODE, **kwargs)
        # Read once at start: a run's settings cannot change under it.
        self.values = v = declare_all(self, PARAMS, read_only=True)
        try:
            self.algorithm = algorithm_from(v, NUM_PARAMS)
            self.evaluate_services = [self.resolve_service_name(name) for name in services_of(v)]
            if not self.evaluate_services and not v['discover_simulators']:
                raise ValueError('evaluate_services is empty: name a service, or set '
                                 'discover_simulators')
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.progress_pub = self.create_publisher(LearningProgress, names.PROGRESS.name,
                                                  names.PROGRESS.qos)
        self.spinner = SingleThreadedExecutor()
        self.spinner.add_node(self)
        self.evaluator = None

    def publish_progress(self, algo) -> None:
        h = algo.history[-1]
        msg = LearningProgress(algorithm=algo.name, trial=0, iteration=h.iteration,
                               evaluations=h.evaluations, mean_return=h.mean_return,
                               min_return=h.min_return, max_return=h.max_return,
                               converged=algo.converged)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.mean = to_float64_array(algo.mean)
        msg.std = to_float64_array(algo.std)
        self.progress_pub.publish(msg)

    def on_iteration(self, algo) -> None:
        h = algo.history[-1]
        self.get_logger().info(f'iteration {h.iteration:3d}: average return {h.mean_return:.6g}, '
                               f'best {h.max_return:.6g}, evaluations {h.evaluations}')
        self.publish_progress(algo)
        if self.values['recorder'] and not self.recorder_subscribed():
            raise RecorderGone(f'the recorder {self.values["recorder"]} no longer subscribes to '
                               f'{self.progress_pub.topic_name}; stopping, so that the run is '
                               'not left half recorded')
        if self.values['publish_mean'] and np.all(np.isfinite(algo.mean)):
            self.evaluator.evaluate(algo.mean, publish=True)

    def run(self, flag) -> int:
        """Learn, write the run folder, and return the process exit code.

        flag is raised on SIGINT/SIGTERM: the run then ends at the next safe point
        and its results are still written.
        """
        self.evaluator = FanOutEvaluator(self, self.spinner, self.evaluate_services,
                                         self.values['call_timeout'],
                                         self.values['reconnect_timeout'], interrupted=flag.raised,
                                         discover=self.values['discover_simulators'])
        try:
            return self._run(flag)
        except Interrupted:
            return EXIT_OK

    def _run(self, flag) -> int:
        v, log = self.values, self.get_logger()
        service = ', '.join(self.evaluate_services)
        log.info(f'waiting up to {v["service_timeout"]} s for {service}')
        # Every listed simulator gets service_timeout to come up, so that a run starts
        # on all of them; it goes on with those that came, and fails with none.
        listed = set(self.evaluate_services)
        self.evaluator.wait_until(lambda: self.evaluator.candidates() and (
            v['discover_simulators'] or listed <= set(self.evaluator.candidates())),
            v['service_timeout'])
        self.evaluator.wait_until(self.evaluator.settle, 2.0)
        ready = self.evaluator.ready()
        if not ready:
            log.error(f'{service} did not appear within {v["service_timeout"]} s: '
                      'is throw_sim running, in the same ROS_DOMAIN_ID?')
            return EXIT_FAILED
        missing = sorted(listed - set(ready))
        if missing and not v['discover_simulators']:
            log.warning(f'starting without {", ".join(missing)}: not there within '
                        f'{v["service_timeout"]} s')
        if v['recorder'] and not self.evaluator.wait_until(self.recorder_subscribed,
                                                           v['service_timeout']):
            log.error(f'the recorder {v["recorder"]} did not subscribe to '
                      f'{self.progress_pub.topic_name} within {v["service_timeout"]} s')
            return EXIT_FAILED
        dim = self.evaluator.num_params()
        if dim is None:
            log.error(f'the server of {service} declares no integer parameter num_params, so '
                      'the length of a parameter vector is unknown')
            return EXIT_FAILED
        if dim != self.algorithm.dim:
            self.algorithm = algorithm_from(v, dim)
        model = self.evaluator.model_config()
        if model is None:
            log.info(f'the server of {service} has no throw model: no throw figure')
        algo = self.algorithm
        log.info(f'{algo.name} {algo.params()} seed {algo.seed}')
        start = time.perf_counter()
        failure, interrupted = '', ''
        try:
            run(algo, self.evaluator, self.on_iteration, should_stop=flag.raised)
            if flag.raised():
                interrupted = 'stopped by a signal'
        except EvaluationError as exc:
            failure = str(exc)
        except Interrupted:
            interrupted = 'stopped by a signal'
        wall = time.perf_counter() - start
        final_return = self.final_policy_return(algo, interrupted or failure)
        record = result_record(algo, backend='ros', model=model, wall_time=wall,
                               final_policy_return=final_return,
                               interrupted=interrupted or failure,
                               extra={'evaluate_services': self.evaluate_services,
                                      'bag': v['bag'] or None})
        run_dir = new_run_dir(v['output_dir'], v['run_name'] or default_run_name(algo.name, algo.seed))
        path = write_run(run_dir, record, algo.mean, model)
        # hand the last progress messages over before exiting
        self.progress_pub.wait_for_all_acked(Duration(seconds=5))
        summary = (f'{record["status"]} after {record["iterations"]} iterations, '
                   f'{record["evaluations"]} evaluations in {wall:.3f} s; final average return '
                   f'{algo.history[-1].mean_return if algo.history else float("nan"):.6g}')
        if failure:
            log.error(f'{failure}; partial results in {path}')
            return EXIT_FAILED
        if algo.diverged_reason:
            log.warning(f'diverged: {algo.diverged_reason}')
        log.info(f'{summary}; results in {run_dir}')
        print(f'final average return: {record["final_mean_return"]}', flush=True)
        return EXIT_OK

    def recorder_subscribed(self) -> bool:
        """True while the node named by `recorder` subscribes to ~/progress."""
        wanted = '/' + self.values['recorder'].lstrip('/')
        return any(f'{i.node_namespace.rstrip("/")}/{i.node_name}' == wanted
                   for i in self.get_subscriptions_info_by_topic(self.progress_pub.topic_name))

    def final_policy_return(self, algo, broken: str) -> float:
        if broken or not np.all(np.isfinite(algo.mean)):
            return math.nan
        try:
            return float(self.evaluator.evaluate(algo.mean)[0][0])
        except (EvaluationError, Interrupted):
            return math.nan


def main(args=None, flag=None):
    return run_node(names.NODE, ThrowLearnerNode, ThrowLearnerNode.run, args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
