"""The simulator node: serves the throwing model's returns over ~/evaluate.

Thin by design: parameters become a ThrowConfig, requests go through
msg_utils.batch.parse_batch to the BatchEvaluator, and published rollouts come
from the oracle simulator.
"""
from __future__ import annotations

import sys

from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult

from ball_throw_interfaces.srv import EvaluatePolicy
from geometry_msgs.msg import PoseStamped
from rclpy.service_introspection import ServiceIntrospectionState
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from msg_utils import qos
from msg_utils.batch import BadRequest, parse_batch, to_float64_array
from msg_utils.node_main import run_node
from msg_utils.params import ParameterError, ParamSpec, declare_all
from msg_utils.rollout_msgs import rollout_messages
from throw_sim.model import NUM_PARAMS, BatchEvaluator, ThrowConfig, simulate

_DEFAULT = ThrowConfig()

PARAMS = (
    ParamSpec('target', list(_DEFAULT.target), 'Target (x, y) in metres that the ball should hit '
              'at the last step.'),
    ParamSpec('release_step', _DEFAULT.release_step, 'The ball stays in the hand for steps '
              '0..release_step and leaves with the hand state of step release_step+1.', 0, 100_000),
    ParamSpec('kp', _DEFAULT.kp, 'Proportional gain of each joint\'s PD controller.', 0.0, 1e9),
    ParamSpec('kd', _DEFAULT.kd, 'Derivative gain of each joint\'s PD controller '
              '(the spec\'s default is 2*sqrt(1400)).', 0.0, 1e9),
    ParamSpec('dt', _DEFAULT.dt, 'Model time step in seconds.', 1e-6, 1.0),
    ParamSpec('steps', _DEFAULT.steps, 'Number of model steps T of a throw.', 3, 100_000),
    ParamSpec('max_batch', 10_000, 'Most parameter vectors one evaluate request may carry.',
              1, 10_000_000),
    ParamSpec('introspection', 'contents', 'Service introspection of ~/evaluate on '
              '~/evaluate/_service_event: off, metadata, or contents (every theta and reward, '
              'so a bag holds the whole run).', choices=('off', 'metadata', 'contents')),
    ParamSpec('max_publish_batch', 100, 'Most vectors one request with publish=true may carry '
              '(each streams one message per model step on every topic).', 1, 100_000),
)
MODEL_PARAMS = ('target', 'release_step', 'kp', 'kd', 'dt', 'steps')


def config_from(values: dict) -> ThrowConfig:
    target = tuple(float(v) for v in values['target'])
    if len(target) != 2:
        raise ParameterError(f'target must have 2 entries (x, y), got {len(target)}')
    cfg = ThrowConfig(target=target, release_step=int(values['release_step']),
                      kp=float(values['kp']), kd=float(values['kd']), dt=float(values['dt']),
                      steps=int(values['steps']))
    problems = cfg.problems()
    if problems:
        raise ParameterError('; '.join(problems))
    return cfg


class ThrowSimNode(Node):
    def __init__(self, **kwargs):
        super().__init__('throw_sim', **kwargs)
        self._values = declare_all(self, PARAMS)
        self._set_model(config_from(self._values))
        self.add_on_set_parameters_callback(self._check_parameters)
        self.joint_pub = self.create_publisher(JointState, '/joint_states', qos.ROLLOUT_STREAM)
        self.ball_pub = self.create_publisher(PoseStamped, '/ball_pose', qos.ROLLOUT_STREAM)
        self.marker_pub = self.create_publisher(MarkerArray, '~/markers', qos.ROLLOUT_STREAM)
        self.service = self.create_service(EvaluatePolicy, '~/evaluate', self._on_evaluate,
                                           qos_profile=qos.SERVICE)
        state = getattr(ServiceIntrospectionState, self._values['introspection'].upper())
        self.service.configure_introspection(self.get_clock(), qos.SERVICE_EVENTS, state)
        self._next_stamp_ns = 0
        self.get_logger().info(
            f'serving {self.resolve_service_name("~/evaluate")}: {NUM_PARAMS} parameters per vector, '
            f'target {self.cfg.target}, {self.cfg.steps} steps of {self.cfg.dt} s')

    def _set_model(self, cfg: ThrowConfig) -> None:
        self.cfg = cfg
        self.evaluator = BatchEvaluator(cfg)

    def _check_parameters(self, params) -> SetParametersResult:
        """Validate a change as a whole and swap the model in only if it is sound."""
        values = dict(self._values)
        for p in params:
            values[p.name] = p.value
        try:
            for spec in PARAMS:
                problem = spec.problem(values[spec.name])
                if problem:
                    raise ParameterError(problem)
            cfg = config_from(values)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._values = values
        if any(p.name in MODEL_PARAMS for p in params):
            self._set_model(cfg)
            self.get_logger().info(f'model parameters changed: {cfg}')
        return SetParametersResult(successful=True)

    def _on_evaluate(self, request, response):
        try:
            thetas = parse_batch(request.thetas, request.num_params, NUM_PARAMS,
                                 self._values['max_batch'])
            if request.publish and len(thetas) > self._values['max_publish_batch']:
                raise BadRequest(f'publish=true with {len(thetas)} vectors is over '
                                 f'max_publish_batch={self._values["max_publish_batch"]}')
        except BadRequest as exc:
            response.success = False
            response.message = str(exc)
            self.get_logger().warning(f'refused an evaluate request: {exc}')
            return response
        rewards, ball_final = self.evaluator.evaluate(thetas)
        response.success = True
        response.rewards = to_float64_array(rewards)
        response.ball_final = to_float64_array(ball_final.ravel())
        if request.publish:
            for theta in thetas:
                self.publish_rollout(theta)
        return response

    def publish_rollout(self, theta) -> None:
        """Stream one throw, one message per model step, stamped in model time.

        Each throw starts after the previous one ended, so stamps only increase
        even when throws are published faster than real time.
        """
        now_ns = self.get_clock().now().nanoseconds
        start_ns = max(now_ns, self._next_stamp_ns)
        rollout = simulate(theta, self.cfg)
        stamps, joints, poses, markers = rollout_messages(rollout, start_ns, self.cfg.dt,
                                                          self.cfg.target)
        for js, pose, marker in zip(joints, poses, markers):
            self.joint_pub.publish(js)
            self.ball_pub.publish(pose)
            self.marker_pub.publish(marker)
        self._next_stamp_ns = stamps[-1] + round(self.cfg.dt * 1e9)


def main(args=None):
    return run_node('throw_sim', ThrowSimNode, args=args)


if __name__ == '__main__':
    sys.exit(main())
