"""Your own simulator (or robot) behind the learner: an EvaluatePolicy server of a
3-parameter task, with nothing of ball_throw but its interface package.

    python examples/my_simulator.py      # serves /my_sim/evaluate
    throw_learner --ros-args -p evaluate_service:=/my_sim/evaluate -p algorithm:=cmaes -p cmaes.sigma:=1.0

The task: reach theta = (1, 2, 3). The return is -|theta - (1, 2, 3)|^2, best 0.
"""
import numpy as np
import rclpy
from ball_throw_interfaces.srv import EvaluatePolicy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

GOAL = np.array([1.0, 2.0, 3.0])


def returns(thetas):
    return -np.sum((np.atleast_2d(thetas) - GOAL) ** 2, axis=1)


class MySimulator(Node):
    def __init__(self):
        super().__init__('my_sim')
        # The learner sizes its search from num_params of the node whose namespace holds
        # the service (/my_sim for /my_sim/evaluate).
        self.declare_parameter('num_params', len(GOAL))
        self.create_service(EvaluatePolicy, '~/evaluate', self.evaluate)

    def evaluate(self, request, response):
        thetas = np.asarray(request.thetas, dtype=float)
        if request.num_params not in (0, len(GOAL)):  # 0: this simulator's own length
            response.success = False
            response.message = f'num_params is {request.num_params}; this simulator takes {len(GOAL)}'
            return response
        if thetas.size == 0 or thetas.size % len(GOAL) or not np.isfinite(thetas).all():
            # refused, with the reason; an empty request is a client's probe
            response.success, response.message = False, f'send rows of {len(GOAL)} finite numbers'
            return response
        thetas = thetas.reshape(-1, len(GOAL))
        response.success = True
        response.rewards = returns(thetas).tolist()  # one per row, in order
        response.ball_final = [0.0] * (2 * len(thetas))  # the outcome (x, y) of each row
        return response


if __name__ == '__main__':
    rclpy.init()
    node = MySimulator()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    node.destroy_node()
    rclpy.try_shutdown()
