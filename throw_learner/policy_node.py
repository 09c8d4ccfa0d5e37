"""The policy node (throw_policy): serves a run's learned contextual policy on
~/throw_at; `throw_at X,Y ...` asks it for targets and throws each on the simulator.

A request names a target: the answer holds the policy's theta for it and where the
run's model throws it (policy.py), and with throw_on_simulator=true the simulator's landing and
return of that theta thrown at that target, streamed and recorded as any published
throw. The throw's evaluate call is made on a client node of its own, spun by its own
executor while the service's callback waits, as the learner's action server makes its
rollouts. Requests are served on several threads, so that one that only asks for theta
is answered at once while throws wait for the simulator; the throws go one at a time,
each given call_timeout from its arrival in all. Before its first throw the node reads
the simulator's model and refuses to throw on another model than the run's. Exit
codes (msg_utils.node_main): 0 at a signal, 2 for bad parameters (a run folder without
a usable policy among them).
"""
from __future__ import annotations

import math
import sys
import threading
import time

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

from ball_throw_interfaces.srv import ThrowAt
from msg_utils.arrays import to_float64_array
from msg_utils import qos
from msg_utils.node_main import EXIT_OK, run_node, spin_until_signalled
from msg_utils.parameter_client import ParameterClient
from msg_utils.params import ParameterError, declare_all
from msg_utils.spinner import Spinner
from throw_contract.client import EvaluateClient, EvaluationError
from throw_contract.names import FINGERPRINT, MODEL_PARAMETERS, NUM_PARAMS, server_node
from throw_learner import interface
from throw_learner.model_view import ModelView
from throw_learner.policy import PolicyError, load_policy
from throw_learner.vetting import model_names

PARAMS = interface.POLICY_PARAMS
# Requests served at once: those beyond wait for a thread (a throw holds one while it
# waits its turn at the simulator).
THREADS = 8


class ThrowPolicyNode(Node):
    def __init__(self, view: ModelView | None = None, **kwargs):
        super().__init__(interface.POLICY_NODE, **kwargs)
        self.values = v = declare_all(self, PARAMS, read_only=True)
        try:
            self.policy = load_policy(v['output_dir'], v['run'], view)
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
        self.throwing = threading.Lock()  # one throw at a time on the simulator's client
        self.create_service(ThrowAt, interface.THROW_AT, self.throw_at, qos_profile=qos.SERVICE,
                            callback_group=ReentrantCallbackGroup())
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
            deadline = time.monotonic() + self.simulator.call_timeout
            try:
                if not self.throwing.acquire(timeout=self.simulator.call_timeout):
                    raise EvaluationError(f'the throws before it on {self.simulator.service} '
                                          f'took its {self.simulator.call_timeout} s')
                try:
                    self.throw(theta, target, response, deadline)
                finally:
                    self.throwing.release()
            except EvaluationError as exc:
                response.success, response.message = False, f'the throw failed: {exc}'
        return response

    def throw(self, theta, target, response, deadline: float) -> None:
        """Throw theta at target on the simulator, published; its landing and return."""
        sim = self.simulator
        left = max(0.0, deadline - time.monotonic())
        # a published throw must be sent once: first learn that the answers reach us
        # (Fast DDS can drop the first answers to a new client), and that the model
        # served is the run's
        if not self.reached:
            if not sim.wait_for_service(left):
                raise EvaluationError(f'{sim.service} did not answer within {sim.call_timeout} s')
            self.check_model(max(0.0, deadline - time.monotonic()))
        self.reached = True
        got = sim.evaluate(theta[None], publish=True, contexts=target[None])
        if self.policy.model_difference(None, got.fingerprint):
            self.reached = False
            raise EvaluationError(f'{sim.service} answered with another model than the run\'s: '
                                  f'{self.policy.model_difference(None, got.fingerprint)}')
        response.landing = to_float64_array(np.asarray(got[1], dtype=float)[0])
        response.reward = float(got[0][0])
        if got.failed[0]:
            response.success = False
            response.message = f'the throw did not end well: {got.why[0]}'

    def check_model(self, timeout: float) -> None:
        """EvaluationError naming the difference if the simulator serves another model
        than the one the policy was learned on (as its parameters say)."""
        sim = self.simulator
        deadline = time.monotonic() + timeout
        reader = ParameterClient(self.thrower, sim.spinner, server_node(sim.service))
        try:
            values = reader.read((MODEL_PARAMETERS, FINGERPRINT), timeout)
            model = None if values is None else \
                reader.read(model_names(values), max(0.0, deadline - time.monotonic()))
        finally:
            reader.close()
        if values is None or model is None:
            raise EvaluationError(f'{server_node(sim.service)} did not say its model within '
                                  f'{sim.call_timeout} s')
        served = {k: v for k, v in model.items() if k != NUM_PARAMS} \
            if values.get(MODEL_PARAMETERS) else None
        differ = self.policy.model_difference(served, values.get(FINGERPRINT) or None)
        if differ:
            raise EvaluationError(f'{sim.service} serves another model than the run learnt on '
                                  f'({differ}): start it with the run\'s model, or throw on '
                                  'one that has it (evaluate_service)')

    def work(self, flag) -> int:
        executor = MultiThreadedExecutor(num_threads=THREADS, context=self.context)
        executor.add_node(self)
        spin_until_signalled(self, flag, executor)
        return EXIT_OK

    def destroy_node(self):
        self.thrower.destroy_node()
        return super().destroy_node()


def main(args=None, flag=None, view: ModelView | None = None):
    """view: what a layer that knows the models can tell of the run's (its prediction of
    where a throw lands); the console entry (throw_system) gives one."""
    return run_node(interface.POLICY_NODE, lambda: ThrowPolicyNode(view), ThrowPolicyNode.work,
                    args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
