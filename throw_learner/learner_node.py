"""The learner node: runs an ask/tell algorithm against the simulators' service.

The node declares its parameters and its progress topic, and hands the work to one
of two front ends over the same LearningRun (run.py): one run from its parameters
(oneshot.py, the default), or the Learn action on ~/learn with serve:=true
(action_server.py). Either way a run publishes one LearningProgress per iteration
on ~/progress, writes a checkpoint into its run folder after every iteration, and
writes result.json and two figures at the end.
"""
from __future__ import annotations

import sys

from rclpy.node import Node

from ball_throw_interfaces.msg import LearningProgress
from msg_utils.fast_log import FastLogger
from msg_utils.node_main import run_node
from msg_utils.params import ParameterError, declare_all
from throw_learner import interface
from throw_learner.action_server import LearnServer
from throw_learner.checkpoint import CheckpointError
from throw_learner.clients import server_node
from throw_learner.fanout_evaluator import FanOutEvaluator
from throw_learner.interface import PARAMS, services_of
from throw_learner.oneshot import OneShot
from throw_learner.run import LearningRun, job_from, progress_message


class ThrowLearnerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(interface.NODE, **kwargs)
        # Read once at start: a run's settings cannot change under it.
        self.values = v = declare_all(self, PARAMS, read_only=True)
        try:
            self.evaluate_services = [self.resolve_service_name(name) for name in services_of(v)]
            for name in self.evaluate_services:
                if server_node(name) == '/':
                    raise ValueError(f'{name} is at the root namespace, where no node owns it: '
                                     'the learner reads num_params and the model from the '
                                     'node whose namespace holds the service (serve it as '
                                     '~/evaluate, e.g. /my_sim/evaluate)')
            if not self.evaluate_services and not v['discover_simulators']:
                raise ValueError('evaluate_services is empty: name a service, or set '
                                 'discover_simulators')
            if v['serve'] and v['resume']:
                raise ValueError('resume is a field of each goal when serve is true, not a '
                                 'parameter')
            # One-shot: the job is built now, so a bad value exits 2 before any waiting.
            job = None if v['serve'] else job_from(v, v['output_dir'])
        except (ValueError, CheckpointError) as exc:
            raise ParameterError(str(exc)) from None
        self.progress_pub = self.create_publisher(LearningProgress, interface.PROGRESS.name,
                                                  interface.PROGRESS.qos)
        self.front_end = LearnServer(self) if v['serve'] else OneShot(self, job)

    def work(self, flag) -> int:
        return self.front_end.work(flag)

    def evaluator_on(self, node, executor, interrupted) -> FanOutEvaluator:
        """The evaluator of one run, its clients on `node`, spun by `executor`."""
        v = self.values
        return FanOutEvaluator(node, executor, self.evaluate_services, v['call_timeout'],
                               v['reconnect_timeout'], interrupted=interrupted,
                               discover=v['discover_simulators'])

    def learning_run(self, job, evaluator, **kw) -> LearningRun:
        # a line per iteration: rclpy's own logger costs more than a round trip a line
        return LearningRun(job, evaluator, self.values, FastLogger(self.get_logger()),
                           self.progress_of, self.progress_pub, self.recorder_subscribed, **kw)

    def progress_of(self, algo) -> LearningProgress:
        return progress_message(algo, self.get_clock().now().to_msg())

    def recorder_subscribed(self) -> bool:
        """True while the node named by `recorder` subscribes to ~/progress."""
        wanted = '/' + self.values['recorder'].lstrip('/')
        return any(f'{i.node_namespace.rstrip("/")}/{i.node_name}' == wanted
                   for i in self.get_subscriptions_info_by_topic(self.progress_pub.topic_name))


def main(args=None, flag=None):
    return run_node(interface.NODE, ThrowLearnerNode, ThrowLearnerNode.work, args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
