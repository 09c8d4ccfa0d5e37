"""The grid's ROS backend: a fan-out evaluator on a node of its own, for the duration of
a grid."""
from __future__ import annotations

from throw_experiments.config_file import ConfigError
from throw_sim.model import NUM_PARAMS


class RosBackend:
    """A fan-out evaluator on its own node, for the duration of a grid: over `service`
    and every other EvaluatePolicy service it finds (the grid's trials run one after
    the other, each batch over every simulator)."""

    def __init__(self, service, timeout: float = 15.0):
        self.service = service
        self.timeout = timeout

    def __enter__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from throw_learner.fanout_evaluator import FanOutEvaluator

        rclpy.init()
        self.node = rclpy.create_node('throw_experiments')
        executor = SingleThreadedExecutor()
        executor.add_node(self.node)
        evaluator = FanOutEvaluator.over(self.node, executor, [self.service], call_timeout=30.0,
                                         discover=True)
        evaluator.pool.start(self.timeout)
        if not evaluator.pool.usable():
            self.__exit__()
            raise ConfigError(f'{self.service} did not appear within {self.timeout:g} s: start '
                              'throw_sim (same ROS_DOMAIN_ID) or use --backend in-process')
        if evaluator.pool.num_params() != NUM_PARAMS:
            self.__exit__()
            raise ConfigError(f'{self.service} does not take {NUM_PARAMS} parameters per vector, '
                              'as the grid\'s algorithms do')
        return evaluator

    def __exit__(self, *exc):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown()
