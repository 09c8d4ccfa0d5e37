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
from rclpy.executors import SingleThreadedExecutor
from rclpy.duration import Duration
from rclpy.node import Node

from ball_throw_interfaces.msg import LearningProgress
from msg_utils import qos
from msg_utils.batch import to_float64_array
from msg_utils.node_main import run_node
from msg_utils.params import ParameterError, ParamSpec, declare_all
from throw_learner.algorithms import ALGORITHMS, PolicyGradient, make_algorithm, run
from throw_learner.results import default_run_name, new_run_dir, result_record, write_run
from throw_learner.ros_evaluator import EvaluationError, Interrupted, RosEvaluator
from throw_sim.model import NUM_PARAMS, ThrowConfig

PARAMS = (
    ParamSpec('algorithm', 'em', 'Policy-search algorithm.', choices=tuple(sorted(ALGORITHMS))),
    ParamSpec('num_samples', 25, 'Rollouts N per iteration.', 2, 100_000),
    ParamSpec('max_iterations', 100, 'Iteration budget.', 1, 1_000_000),
    ParamSpec('tolerance', 1e-3, 'Stop when |R̄_k - R̄_(k-1)| falls below this (0: never).',
              0.0, 1e12),
    ParamSpec('seed', 0, 'Seed of the sampling generator; the same seed gives the same run.',
              0, 2**31 - 1),
    ParamSpec('lambda', 7.0, 'em: the temperature scale, beta = lambda / (max R - min R).',
              1e-9, 1e6),
    ParamSpec('alpha', 0.1, 'pg, pg_sigma: learning rate of the mean.', 1e-12, 1e6),
    ParamSpec('baseline', 'mean', 'pg: reward baseline b.', choices=PolicyGradient.BASELINES),
    ParamSpec('sigma', 0.0, 'Initial (fixed for pg) standard deviation per parameter; '
              '0 picks the algorithm default (em, reps: 1000, so Sigma0 = 1e6 I; pg, pg_sigma: '
              'sqrt(10), so Sigma = 10 I; npg, cmaes, more: 100).', 0.0, 1e9),
    ParamSpec('alpha_sigma', 0.1, 'pg_sigma: step size of log sigma.', 1e-12, 1e6),
    ParamSpec('sigma_min', 0.05, 'pg_sigma, npg: lower bound on sigma.', 1e-12, 1e9),
    ParamSpec('kl', 0.5, 'npg: KL size of each natural-gradient step.', 1e-12, 1e6),
    ParamSpec('epsilon', 0.5, 'reps, more: KL bound of each update.', 1e-12, 1e6),
    ParamSpec('entropy_loss', 0.5, 'more: largest entropy decrease per update (nats).',
              1e-12, 1e6),
    ParamSpec('output_dir', 'results', 'Folder under which the run folder is written.',
              nonempty=True),
    ParamSpec('run_name', '', 'Name of the run folder (empty: <algorithm>_seed<seed>_<time>).'),
    ParamSpec('bag', '', 'The bag that records this run, if any (kept in result.json).'),
    ParamSpec('evaluate_service', '/throw_sim/evaluate', 'The simulator\'s EvaluatePolicy '
              'service.', nonempty=True),
    ParamSpec('service_timeout', 10.0, 'Seconds to wait for the service to appear.', 0.0, 3600.0),
    ParamSpec('call_timeout', 30.0, 'Seconds to wait for one evaluate call.', 0.01, 3600.0),
    ParamSpec('publish_mean', False, 'Ask the simulator to stream the current mean policy\'s '
              'throw once per iteration (not counted as an evaluation).'),
)


class ThrowLearnerNode(Node):
    def __init__(self, **kwargs):
        super().__init__('throw_learner', **kwargs)
        # Read once at start: a run's settings cannot change under it.
        self.values = v = declare_all(self, PARAMS, read_only=True)
        try:
            self.algorithm = make_algorithm(
                v['algorithm'], num_samples=v['num_samples'], max_iterations=v['max_iterations'],
                tolerance=v['tolerance'], seed=v['seed'], lam=v['lambda'], alpha=v['alpha'],
                baseline=v['baseline'], sigma=v['sigma'], alpha_sigma=v['alpha_sigma'],
                sigma_min=v['sigma_min'], kl=v['kl'], epsilon=v['epsilon'],
                entropy_loss=v['entropy_loss'], dim=NUM_PARAMS)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.progress_pub = self.create_publisher(LearningProgress, '~/progress', qos.PROGRESS)
        self.spinner = SingleThreadedExecutor()
        self.spinner.add_node(self)
        self.evaluator = RosEvaluator(self, self.spinner, v['evaluate_service'], v['call_timeout'])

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
        if self.values['publish_mean'] and np.all(np.isfinite(algo.mean)):
            self.evaluator.evaluate(algo.mean, publish=True)

    def run(self, stop=lambda: False) -> int:
        """Learn, write the run folder, and return the process exit code.

        stop() turns true on SIGINT/SIGTERM: the run then ends at the next safe point
        and its results are still written.
        """
        self.evaluator.stop = stop
        try:
            return self._run()
        except Interrupted:
            return 0

    def _run(self) -> int:
        v, log = self.values, self.get_logger()
        service = self.evaluator.service_name
        log.info(f'waiting up to {v["service_timeout"]} s for {service}')
        if not self.evaluator.wait_for_service(v['service_timeout']):
            log.error(f'{service} did not appear within {v["service_timeout"]} s: '
                      'is throw_sim running, in the same ROS_DOMAIN_ID?')
            return 1
        if v['bag'] and not self.wait_for_recorder(v['service_timeout']):
            log.warning(f'no subscriber on {self.progress_pub.topic_name} within '
                        f'{v["service_timeout"]} s: the bag {v["bag"]} may miss progress')
        model = self.evaluator.model_config()
        if model is None:
            log.warning('could not read the simulator\'s model parameters; '
                        'figures use the default model')
            model = ThrowConfig()
        algo = self.algorithm
        log.info(f'{algo.name} {algo.params()} seed {algo.seed}')
        start = time.perf_counter()
        failure, interrupted = '', ''
        try:
            run(algo, self.evaluator, self.on_iteration, should_stop=self.evaluator.stop)
            if self.evaluator.stop():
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
                               extra={'evaluate_service': service, 'bag': v['bag'] or None})
        run_dir = new_run_dir(v['output_dir'], v['run_name'] or default_run_name(algo.name, algo.seed))
        path = write_run(run_dir, record, algo.mean, model)
        # hand the last progress messages over before exiting
        self.progress_pub.wait_for_all_acked(Duration(seconds=5))
        summary = (f'{record["status"]} after {record["iterations"]} iterations, '
                   f'{record["evaluations"]} evaluations in {wall:.3f} s; final average return '
                   f'{algo.history[-1].mean_return if algo.history else float("nan"):.6g}')
        if failure:
            log.error(f'{failure}; partial results in {path}')
            return 1
        if algo.diverged_reason:
            log.warning(f'diverged: {algo.diverged_reason}')
        log.info(f'{summary}; results in {run_dir}')
        print(f'final average return: {record["final_mean_return"]}', flush=True)
        return 0

    def wait_for_recorder(self, timeout: float) -> bool:
        """Wait until someone (the recorder) subscribes to ~/progress."""
        return self.evaluator.wait_until(lambda: self.progress_pub.get_subscription_count() > 0,
                                         timeout)

    def final_policy_return(self, algo, broken: str) -> float:
        if broken or not np.all(np.isfinite(algo.mean)):
            return math.nan
        try:
            return float(self.evaluator.evaluate(algo.mean)[0][0])
        except (EvaluationError, Interrupted):
            return math.nan


def main(args=None):
    return run_node('throw_learner', ThrowLearnerNode, ThrowLearnerNode.run, args=args)


if __name__ == '__main__':
    sys.exit(main())
