"""A second EvaluatePolicy server, of another dimension and with no throw model: what a
user's own robot or simulator looks like to the learner. Run as a process:
    python test/tiny_server.py [num_params]
Reward: -|theta - (1, 2, ..., n)|^2, which tiny_rewards computes in-process too."""
import sys

import numpy as np
from rclpy.node import Node

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils.batch import BadRequest, parse_batch, to_float64_array
from msg_utils.node_main import run_node


def tiny_rewards(thetas):
    thetas = np.atleast_2d(thetas)
    return -np.sum((thetas - np.arange(1, thetas.shape[1] + 1)) ** 2, axis=1)


class TinyServer(Node):
    def __init__(self, n):
        super().__init__('tiny')
        self.n = n
        self.declare_parameter('num_params', n)
        self.create_service(EvaluatePolicy, '~/evaluate', self.on_evaluate)

    def on_evaluate(self, request, response):
        try:
            thetas = parse_batch(request.thetas, request.num_params, self.n, 10_000)
        except BadRequest as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success = True
        response.rewards = to_float64_array(tiny_rewards(thetas))
        response.ball_final = to_float64_array(np.zeros(2 * len(thetas)))
        return response


if __name__ == '__main__':
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    sys.exit(run_node('tiny', lambda: TinyServer(n)))
