"""The policy node (throw_policy): serves a run's learned contextual policy on ~/throw_at.

A request names a target: the answer holds the policy's theta for it and where the
run's model throws it (policy.py), and with throw_on_simulator=true the simulator's landing and
return of that theta thrown at that target, streamed and recorded as any published
throw. The throw's evaluate call is made on a client node of its own, spun by its own
executor while the service's callback waits, as the learner's action server makes its
rollouts. Exit codes (msg_utils.node_main): 0 at a signal, 2 for bad parameters (a run
folder without a policy among them).
"""
from __future__ import annotations

import math
import sys

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from ball_throw_interfaces.srv import ThrowAt
from msg_utils.arrays import to_float64_array
from msg_utils.node_main import run_node
from msg_utils.params import ParameterError, declare_all
from msg_utils.spinner import Spinner
from throw_contract.client import EvaluateClient, EvaluationError
from throw_learner import interface
from throw_learner.policy import PolicyError, load_policy

PARAMS = interface.POLICY_PARAMS


class ThrowPolicyNode(Node):
    def __init__(self, **kwargs):
        super().__init__(interface.POLICY_NODE, **kwargs)
        self.values = v = declare_all(self, PARAMS, read_only=True)
        try:
            self.policy = load_policy(v['output_dir'], v['run'])
        except PolicyError as exc:
            raise ParameterError(str(exc)) from None
        self.thrower = Node(f'{interface.POLICY_NODE}_throws', namespace=self.get_namespace(),
                            context=self.context, use_global_arguments=False,
                            start_parameter_services=False)
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self.thrower)
        self.simulator = EvaluateClient(self.thrower, Spinner(executor),
                                        self.resolve_service_name(v['evaluate_service']),
                                        v['call_timeout'])
        self.reached = False  # whether the simulator's answers have reached us
        self.create_service(ThrowAt, interface.THROW_AT, self.throw_at)
        p = self.policy
        self.get_logger().info(
            f'serving the {p.algorithm} policy of {v["run"]} on '
            f'{self.resolve_service_name(interface.THROW_AT)}: targets in '
            f'{p.region.ravel().tolist()}, throws on {self.simulator.service}')

    def throw_at(self, request, response):
        target = np.asarray(request.target, dtype=float)
        problem = self.policy.target_problem(target)
        response.reward = math.nan
        if problem:
            response.success, response.message = False, problem
            return response
        theta = self.policy.theta(target)
        response.theta = to_float64_array(theta)
        predicted = self.policy.predicted_landing(theta, target)
        if predicted is not None:
            response.predicted_landing = to_float64_array(predicted)
        response.success = True
        if request.throw_on_simulator:
            try:
                self.throw(theta, target, response)
            except EvaluationError as exc:
                response.success, response.message = False, f'the throw failed: {exc}'
        return response

    def throw(self, theta, target, response) -> None:
        """Throw theta at target on the simulator, published; its landing and return."""
        sim = self.simulator
        # a published throw must be sent once: first learn that the answers reach us
        # (Fast DDS can drop the first answers to a new client)
        if not self.reached and not sim.wait_for_service(sim.call_timeout):
            raise EvaluationError(f'{sim.service} did not answer within {sim.call_timeout} s')
        self.reached = True
        got = sim.evaluate(theta[None], publish=True, contexts=target[None])
        response.landing = to_float64_array(np.asarray(got[1], dtype=float)[0])
        response.reward = float(got[0][0])
        if got.failed[0]:
            response.success = False
            response.message = f'the throw did not end well: {got.why[0]}'

    def destroy_node(self):
        self.thrower.destroy_node()
        return super().destroy_node()


def main(args=None, flag=None):
    return run_node(interface.POLICY_NODE, ThrowPolicyNode, args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
