"""The learner node: runs an ask/tell algorithm against the simulators' service.

The node declares its parameters and its progress topic, and hands the work to one
of two front ends over the same run_job (run.py), with the Wiring a run needs: one
run from its parameters (oneshot.py, the default), or the Learn action on ~/learn
with serve:=true (action_server.py). Either way a run publishes one LearningProgress
per iteration on ~/progress, writes a checkpoint into its run folder after its
iterations, and writes result.json and two figures at the end.
"""
from __future__ import annotations

import sys

from rclpy.node import Node

from ball_throw_interfaces.msg import LearningProgress
from msg_utils.fast_log import FastLogger
from msg_utils.node_main import run_node
from msg_utils.params import ParameterError, declare_all, given
from throw_contract.names import server_node
from throw_learner import interface
from throw_learner.algorithms import REFUSED
from throw_learner.action_server import LearnServer
from throw_learner.checkpoint import CheckpointError
from throw_learner.interface import PARAMS, services_of, with_flat_names
from throw_learner.model_view import ModelView
from throw_learner.oneshot import OneShot
from throw_learner.run import Wiring, job_from


class ThrowLearnerNode(Node):
    def __init__(self, view: ModelView | None = None, **kwargs):
        super().__init__(interface.NODE, **kwargs)
        # Read once at start: a run's settings cannot change under it.
        v, notices = with_flat_names(declare_all(self, PARAMS, read_only=True), given(self))
        self.values = v
        for name, why in sorted(REFUSED.items()):
            self.get_logger().warning(f'plugin learner {name} skipped: {why}')
        for notice in notices:
            self.get_logger().warning(notice)
        try:
            services = [self.resolve_service_name(name) for name in services_of(v)]
            for name in services:
                if server_node(name) == '/':
                    raise ValueError(f'{name} is at the root namespace, where no node owns it: '
                                     'the learner reads num_params and the model from the '
                                     'node whose namespace holds the service (serve it as '
                                     '~/evaluate, e.g. /my_sim/evaluate)')
            if not services and not v['discover_simulators']:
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
        # a line per iteration: rclpy's own logger costs more than a round trip a line
        wiring = Wiring(v, FastLogger(self.get_logger()), self.progress_pub,
                        lambda: self.get_clock().now().to_msg(), self.recorder_listens, view)
        self.front_end = LearnServer(self, wiring) if v['serve'] else OneShot(self, job, wiring)

    def work(self, flag) -> int:
        return self.front_end.work(flag)

    def recorder_listens(self) -> bool:
        """True while the node named by `recorder` subscribes to ~/progress."""
        wanted = '/' + self.values['recorder'].lstrip('/')
        return any(f'{i.node_namespace.rstrip("/")}/{i.node_name}' == wanted
                   for i in self.get_subscriptions_info_by_topic(self.progress_pub.topic_name))


def main(args=None, flag=None, view: ModelView | None = None):
    """view: what a layer that knows the models can tell of the run's (its best return,
    its final throw drawn); the console entry (throw_system) gives one."""
    return run_node(interface.NODE, lambda: ThrowLearnerNode(view), ThrowLearnerNode.work,
                    args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
